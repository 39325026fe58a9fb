//! The directions around the laser in sectors, and the shade a block of cells casts on them:
//! how [`LocalMap::free_sectors`](crate::map::LocalMap::free_sectors) finds, per scan, how far
//! the map is at the free clamp in each direction, so that a beam can cross that stretch
//! without visiting its cells (`docs/planner.md`, "The map").

/// What the skipped stretch stays short of the nearest block off the clamp, m: far more than
/// the rounding of a walk's distances, far less than a cell.
pub(crate) const FREE_MARGIN_M: f64 = 1e-6;

/// Sectors of directions for [`LocalMap::free_sectors`](crate::map::LocalMap::free_sectors): equal steps of the pseudo-angle
/// [`pseudo_angle`], not of the angle, which only costs their widths being a little uneven.
pub const SECTORS: usize = 64;

/// A number in `[0, 4)` that grows with the direction of (x, y) counter-clockwise from +x,
/// as the angle does, without a trigonometric call.
#[inline]
pub(crate) fn pseudo_angle(x: f64, y: f64) -> f64 {
    let p = if y >= 0.0 {
        if x >= 0.0 {
            y / (x + y)
        } else {
            1.0 + -x / (-x + y)
        }
    } else if x < 0.0 {
        2.0 + -y / (-x - y)
    } else {
        3.0 + x / (x - y)
    };
    if p.is_finite() {
        p.min(3.999_999_999)
    } else {
        0.0
    }
}

/// The sector of direction (x, y).
#[inline]
pub fn sector_of(x: f64, y: f64) -> usize {
    ((pseudo_angle(x, y) * (SECTORS / 4) as f64) as usize).min(SECTORS - 1)
}

/// The sectors that a rectangle (relative to the point the distances are from) reaches
/// into, and its distance: `(first, last, distance)`, where `first > last` when the range
/// wraps past the last sector to the first. `None` when it holds the point (every
/// direction starts in it).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shade {
    first: u8,
    last: u8,
    dist: f64,
}

impl Shade {
    /// Of the rectangle `xs` × `ys`, grown by [`FREE_MARGIN_M`].
    pub(crate) fn of(xs: [f64; 2], ys: [f64; 2]) -> Option<Self> {
        let m = FREE_MARGIN_M;
        let (x0, x1, y0, y1) = (xs[0] - m, xs[1] + m, ys[0] - m, ys[1] + m);
        let dx = x0.max(-x1).max(0.0);
        let dy = y0.max(-y1).max(0.0);
        let dist = (dx * dx + dy * dy).sqrt();
        if dist == 0.0 {
            return None;
        }
        let c = [
            sector_of(x0, y0),
            sector_of(x1, y0),
            sector_of(x0, y1),
            sector_of(x1, y1),
        ];
        let (first, last) = if x0 > 0.0 && y0 < 0.0 && y1 >= 0.0 {
            // Across the +x axis, where the pseudo-angle wraps from 4 to 0: the lower
            // corners lie just below 4, the upper ones from 0.
            (c[0].min(c[1]), c[2].max(c[3]))
        } else {
            // A convex shape without the point: its directions run between two corners.
            (
                c[0].min(c[1]).min(c[2]).min(c[3]),
                c[0].max(c[1]).max(c[2]).max(c[3]),
            )
        };
        Some(Self {
            first: first as u8,
            last: last as u8,
            dist,
        })
    }

    /// Lowers the free distance of its sectors to its distance.
    #[inline]
    pub(crate) fn cast(shade: Option<Self>, free: &mut [f64; SECTORS]) {
        let Some(Self { first, last, dist }) = shade else {
            free.fill(0.0);
            return;
        };
        let lower = |range: &mut [f64]| {
            for f in range {
                *f = f.min(dist);
            }
        };
        let (first, last) = (usize::from(first), usize::from(last));
        if first <= last {
            lower(&mut free[first..=last]);
        } else {
            lower(&mut free[first..]);
            lower(&mut free[..=last]);
        }
    }
}

/// Rings of blocks [`LocalMap::free_sectors`](crate::map::LocalMap::free_sectors) looks at, at most: beyond, a sector counts as
/// closed.
pub(crate) const RINGS: i64 = 16;

/// The shades of the blocks around the one holding a point, by offset in blocks within
/// [`RINGS`], wherever the point lies in its block: each is the shade of the rectangle that
/// the block's cells can take relative to any such point, a block side grown on each side.
pub(crate) fn block_shades(side: f64) -> Vec<Option<Shade>> {
    let w = 2 * RINGS + 1;
    (0..w * w)
        .map(|k| {
            let (dx, dy) = ((k % w - RINGS) as f64, (k / w - RINGS) as f64);
            Shade::of(
                [(dx - 1.0) * side, (dx + 1.0) * side],
                [(dy - 1.0) * side, (dy + 1.0) * side],
            )
        })
        .collect()
}
