//! A uniform grid over the world's primitives (circles and segments), for the two questions
//! the simulator asks hundreds of times a second: "where does this ray first hit?" (the laser,
//! the ultrasonic cones) and "what is near this rectangle?" (collision, clearance).
//!
//! Every obstacle is reduced to circles and segments (a box or polygon is its edges; its
//! inside is handled by the world's containment test). A primitive is copied into every cell
//! its bounding box touches, so a ray walks the cells in order (Amanatides–Woo) and stops at
//! the first cell whose exit lies beyond the nearest hit found so far.

use crate::geom::{Obb, Vec2, clip_slab, ray_circle, ray_segment};

/// One primitive, stored inline in each cell it touches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Prim {
    Circle { c: Vec2, r: f64 },
    Segment { a: Vec2, b: Vec2 },
}

impl Prim {
    fn bbox(&self) -> (Vec2, Vec2) {
        match *self {
            Prim::Circle { c, r } => (Vec2::new(c.x - r, c.y - r), Vec2::new(c.x + r, c.y + r)),
            Prim::Segment { a, b } => (
                Vec2::new(a.x.min(b.x), a.y.min(b.y)),
                Vec2::new(a.x.max(b.x), a.y.max(b.y)),
            ),
        }
    }

    #[inline]
    fn ray(&self, o: Vec2, d: Vec2) -> Option<f64> {
        match *self {
            Prim::Circle { c, r } => ray_circle(o, d, c, r),
            Prim::Segment { a, b } => ray_segment(o, d, a, b),
        }
    }

    /// Whether the rectangle touches the primitive.
    pub fn hits(&self, obb: &Obb) -> bool {
        match *self {
            Prim::Circle { c, r } => obb.hits_circle(c, r),
            Prim::Segment { a, b } => obb.hits_segment(a, b),
        }
    }

    /// Distance from the rectangle to the primitive (0 when touching).
    pub fn dist(&self, obb: &Obb) -> f64 {
        match *self {
            Prim::Circle { c, r } => (obb.dist_point(c) - r).max(0.0),
            Prim::Segment { a, b } => obb.dist_segment(a, b),
        }
    }
}

/// The grid.
#[derive(Debug, Clone)]
pub struct Grid {
    origin: Vec2,
    cell: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    /// Cell `k`'s primitives are `items[starts[k]..starts[k + 1]]`.
    starts: Vec<u32>,
    items: Vec<Prim>,
    /// `ids[j]`: which primitive `items[j]` is (a primitive may sit in several cells).
    ids: Vec<u32>,
    count: usize,
}

/// Most cells a grid may have; a larger world gets coarser cells.
const MAX_CELLS: f64 = 1.0e6;

impl Grid {
    /// Builds the grid with cells of about `cell` metres (`origin` aligns the cell edges, so a
    /// BARN world's 0.15 m lattice can put each cylinder into exactly one cell).
    pub fn build(prims: &[Prim], cell: f64, align: Vec2) -> Self {
        let (mut lo, mut hi) = (
            Vec2::new(f64::INFINITY, f64::INFINITY),
            Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        for p in prims {
            let (a, b) = p.bbox();
            lo = Vec2::new(lo.x.min(a.x), lo.y.min(a.y));
            hi = Vec2::new(hi.x.max(b.x), hi.y.max(b.y));
        }
        if prims.is_empty() {
            lo = align;
            hi = align;
        }
        let area = ((hi.x - lo.x) * (hi.y - lo.y)).max(0.0);
        let cell = cell.max((area / MAX_CELLS).sqrt());
        // Snap the origin to the alignment lattice, one cell outside the bounding box.
        let origin = Vec2::new(
            align.x + ((lo.x - align.x) / cell).floor() * cell - cell,
            align.y + ((lo.y - align.y) / cell).floor() * cell - cell,
        );
        let nx = (((hi.x - origin.x) / cell).ceil() as usize + 2).max(1);
        let ny = (((hi.y - origin.y) / cell).ceil() as usize + 2).max(1);
        let inv_cell = 1.0 / cell;
        let mut buckets: Vec<Vec<(Prim, u32)>> = vec![Vec::new(); nx * ny];
        // Shrinking the box by a hair keeps a cylinder that exactly fills its lattice cell out
        // of its neighbours (the error is 1e-9 m).
        const EPS: f64 = 1e-9;
        for (id, p) in prims.iter().enumerate() {
            let (a, b) = p.bbox();
            let ix0 = (((a.x + EPS - origin.x) * inv_cell).floor() as usize).min(nx - 1);
            let ix1 = (((b.x - EPS - origin.x) * inv_cell).floor() as usize).min(nx - 1);
            let iy0 = (((a.y + EPS - origin.y) * inv_cell).floor() as usize).min(ny - 1);
            let iy1 = (((b.y - EPS - origin.y) * inv_cell).floor() as usize).min(ny - 1);
            for iy in iy0..=iy1.max(iy0) {
                for ix in ix0..=ix1.max(ix0) {
                    if let Prim::Segment { a, b } = p {
                        // Only cells the segment actually crosses.
                        let lo =
                            Vec2::new(origin.x + ix as f64 * cell, origin.y + iy as f64 * cell);
                        if !segment_touches_cell(*a, *b, lo, cell) {
                            continue;
                        }
                    }
                    buckets[iy * nx + ix].push((*p, id as u32));
                }
            }
        }
        let mut starts = Vec::with_capacity(nx * ny + 1);
        let mut items = Vec::new();
        let mut ids = Vec::new();
        for b in buckets {
            starts.push(items.len() as u32);
            for (p, id) in b {
                items.push(p);
                ids.push(id);
            }
        }
        starts.push(items.len() as u32);
        Self {
            ids,
            count: prims.len(),
            origin,
            cell,
            inv_cell,
            nx,
            ny,
            starts,
            items,
        }
    }

    /// The cell size chosen.
    pub fn cell_size(&self) -> f64 {
        self.cell
    }

    #[inline]
    fn cell_items(&self, ix: usize, iy: usize) -> &[Prim] {
        let k = iy * self.nx + ix;
        match (self.starts.get(k), self.starts.get(k + 1)) {
            (Some(&a), Some(&b)) => self.items.get(a as usize..b as usize).unwrap_or(&[]),
            _ => &[],
        }
    }

    /// Distance to the first primitive along the ray from `o` in direction `d` (unit), if one
    /// lies within `max_range`.
    pub fn ray(&self, o: Vec2, d: Vec2, max_range: f64) -> Option<f64> {
        // Clip the ray to the grid's box.
        let w = self.nx as f64 * self.cell;
        let h = self.ny as f64 * self.cell;
        let (mut t0, mut t1) = (0.0f64, max_range);
        for (ok, dk, size) in [(o.x - self.origin.x, d.x, w), (o.y - self.origin.y, d.y, h)] {
            if dk.abs() < 1e-15 {
                if ok < 0.0 || ok > size {
                    return None;
                }
            } else {
                let (mut ta, mut tb) = (-ok / dk, (size - ok) / dk);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
                if t0 > t1 {
                    return None;
                }
            }
        }
        let p = o + d * t0;
        let fx = (p.x - self.origin.x) * self.inv_cell;
        let fy = (p.y - self.origin.y) * self.inv_cell;
        let mut ix = (fx.floor().max(0.0) as usize).min(self.nx - 1);
        let mut iy = (fy.floor().max(0.0) as usize).min(self.ny - 1);
        let step_x: isize = if d.x > 0.0 { 1 } else { -1 };
        let step_y: isize = if d.y > 0.0 { 1 } else { -1 };
        let t_delta_x = if d.x != 0.0 {
            self.cell / d.x.abs()
        } else {
            f64::INFINITY
        };
        let t_delta_y = if d.y != 0.0 {
            self.cell / d.y.abs()
        } else {
            f64::INFINITY
        };
        let next_edge = |i: usize, step: isize, org: f64| {
            org + (i as f64 + if step > 0 { 1.0 } else { 0.0 }) * self.cell
        };
        let mut t_max_x = if d.x != 0.0 {
            (next_edge(ix, step_x, self.origin.x) - o.x) / d.x
        } else {
            f64::INFINITY
        };
        let mut t_max_y = if d.y != 0.0 {
            (next_edge(iy, step_y, self.origin.y) - o.y) / d.y
        } else {
            f64::INFINITY
        };
        let mut best = f64::INFINITY;
        loop {
            for p in self.cell_items(ix, iy) {
                if let Some(t) = p.ray(o, d)
                    && t < best
                {
                    best = t;
                }
            }
            let exit = t_max_x.min(t_max_y);
            if best <= exit || exit > t1 {
                break;
            }
            if t_max_x < t_max_y {
                let n = ix as isize + step_x;
                if n < 0 || n as usize >= self.nx {
                    break;
                }
                ix = n as usize;
                t_max_x += t_delta_x;
            } else {
                let n = iy as isize + step_y;
                if n < 0 || n as usize >= self.ny {
                    break;
                }
                iy = n as usize;
                t_max_y += t_delta_y;
            }
        }
        (best <= max_range).then_some(best)
    }

    /// A fan of `n` rays from one origin, at world angles `a0 + i·step` (|step|·n < 2π): the
    /// distance along each to the first primitive within `max_range`, into `out` (`None` =
    /// nothing). The same answers as [`Grid::ray`] per beam, but each primitive near the
    /// origin is visited once and tested only against the beams its angular extent covers,
    /// which for a laser scan is several times faster than walking every beam.
    pub fn fan(
        &self,
        o: Vec2,
        a0: f64,
        step: f64,
        n: usize,
        max_range: f64,
        out: &mut Vec<Option<f64>>,
    ) {
        use std::f64::consts::TAU;
        out.clear();
        if n == 0 || step == 0.0 || !step.is_finite() {
            return;
        }
        // Work with a positive step; beam `i` of a negative fan is beam `n-1-i` of the mirror.
        let (base, st, flip) = if step > 0.0 {
            (a0, step, false)
        } else {
            (a0 + step * (n - 1) as f64, -step, true)
        };
        // Beam directions by rotation (renormalised now and then), not n sin/cos.
        let mut dirs = Vec::with_capacity(n);
        let (ss, cs) = st.sin_cos();
        let mut d = Vec2::from_angle(base);
        for i in 0..n {
            if i % 32 == 0 {
                d = Vec2::from_angle(base + st * i as f64);
            }
            dirs.push(d);
            d = d.rotate_sc(ss, cs);
        }
        let mut best = vec![f64::INFINITY; n];
        let mut seen = vec![0u64; self.count.div_ceil(64)];
        let r = max_range;
        let cl = |v: f64, m: usize| (v.floor().max(0.0) as usize).min(m - 1);
        let ix0 = cl((o.x - r - self.origin.x) * self.inv_cell, self.nx);
        let ix1 = cl((o.x + r - self.origin.x) * self.inv_cell, self.nx);
        let iy0 = cl((o.y - r - self.origin.y) * self.inv_cell, self.ny);
        let iy1 = cl((o.y + r - self.origin.y) * self.inv_cell, self.ny);
        // Beams whose angle lies in [lo, lo + width] (mod 2π), lo relative to `base`.
        let span = |lo: f64, width: f64, f: &mut dyn FnMut(usize)| {
            let lo = lo.rem_euclid(TAU);
            for shift in [0.0, -TAU] {
                let a = lo + shift;
                let first = (a / st).ceil().max(0.0);
                let last = ((a + width) / st).floor().min((n - 1) as f64);
                if last >= first {
                    for i in first as usize..=last as usize {
                        f(i);
                    }
                }
            }
        };
        for iy in iy0..=iy1 {
            let row = iy * self.nx;
            let (Some(&ra), Some(&rb)) =
                (self.starts.get(row + ix0), self.starts.get(row + ix1 + 1))
            else {
                continue;
            };
            for j in ra as usize..rb as usize {
                let (Some(p), Some(&id)) = (self.items.get(j), self.ids.get(j)) else {
                    continue;
                };
                let (w, bit) = (id as usize / 64, 1u64 << (id % 64));
                match seen.get_mut(w) {
                    Some(s) if *s & bit == 0 => *s |= bit,
                    _ => continue,
                }
                match *p {
                    Prim::Circle { c, r: cr } => {
                        let rel = c - o;
                        let d2 = rel.dot(rel);
                        if d2 > (r + cr) * (r + cr) {
                            continue;
                        }
                        if d2 <= cr * cr {
                            best.iter_mut().for_each(|b| *b = 0.0);
                            continue;
                        }
                        let th = rel.y.atan2(rel.x);
                        let half = (cr / d2.sqrt()).min(1.0).asin();
                        span(th - half - base, 2.0 * half, &mut |i| {
                            if let (Some(dir), Some(b)) = (dirs.get(i), best.get_mut(i))
                                && let Some(t) = ray_circle(o, *dir, c, cr)
                                && t < *b
                            {
                                *b = t;
                            }
                        });
                    }
                    Prim::Segment { a, b } => {
                        if crate::geom::point_segment_dist(o, a, b) > r {
                            continue;
                        }
                        let (ra, rb) = (a - o, b - o);
                        let (ta, tb) = (ra.y.atan2(ra.x), rb.y.atan2(rb.x));
                        let mut delta = (tb - ta).rem_euclid(TAU);
                        let mut start = ta;
                        if delta > std::f64::consts::PI {
                            delta = TAU - delta;
                            start = tb;
                        }
                        // A segment through the origin covers everything (rare).
                        let (lo, width) = if ra.cross(rb).abs() < 1e-12 {
                            (0.0, TAU)
                        } else {
                            (start - base - 1e-12, delta + 2e-12)
                        };
                        span(lo, width, &mut |i| {
                            if let (Some(dir), Some(bb)) = (dirs.get(i), best.get_mut(i))
                                && let Some(t) = ray_segment(o, *dir, a, b)
                                && t < *bb
                            {
                                *bb = t;
                            }
                        });
                    }
                }
            }
        }
        let to_out = |t: f64| (t <= max_range).then_some(t);
        if flip {
            out.extend(best.iter().rev().map(|&t| to_out(t)));
        } else {
            out.extend(best.iter().map(|&t| to_out(t)));
        }
    }

    /// Calls `f` with every primitive whose cell overlaps the square of half-size `r` around
    /// `c` (a primitive may come more than once).
    pub fn near(&self, c: Vec2, r: f64, mut f: impl FnMut(&Prim)) {
        let cl = |v: f64, n: usize| (v.floor().max(0.0) as usize).min(n - 1);
        let ix0 = cl((c.x - r - self.origin.x) * self.inv_cell, self.nx);
        let ix1 = cl((c.x + r - self.origin.x) * self.inv_cell, self.nx);
        let iy0 = cl((c.y - r - self.origin.y) * self.inv_cell, self.ny);
        let iy1 = cl((c.y + r - self.origin.y) * self.inv_cell, self.ny);
        for iy in iy0..=iy1 {
            for ix in ix0..=ix1 {
                self.cell_items(ix, iy).iter().for_each(&mut f);
            }
        }
    }
}

/// Whether segment `a`–`b` touches the axis-aligned cell `[lo, lo + size]²` (with a hair of
/// tolerance, so a ray along a cell edge visits both neighbours).
fn segment_touches_cell(a: Vec2, b: Vec2, lo: Vec2, size: f64) -> bool {
    const EPS: f64 = 1e-9;
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    clip_slab(a.x, d.x, lo.x - EPS, lo.x + size + EPS, &mut t0, &mut t1)
        && clip_slab(a.y, d.y, lo.y - EPS, lo.y + size + EPS, &mut t0, &mut t1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(prims: &[Prim], o: Vec2, d: Vec2, max: f64) -> Option<f64> {
        prims
            .iter()
            .filter_map(|p| p.ray(o, d))
            .filter(|t| *t <= max)
            .min_by(f64::total_cmp)
    }

    fn scene() -> Vec<Prim> {
        let mut v = Vec::new();
        for i in 0..30 {
            for j in 0..20 {
                if (i * 7 + j * 13) % 5 == 0 {
                    v.push(Prim::Circle {
                        c: Vec2::new(-4.425 + 0.15 * i as f64, 0.075 + 0.15 * j as f64),
                        r: 0.075,
                    });
                }
            }
        }
        v.push(Prim::Segment {
            a: Vec2::new(-6.0, -1.0),
            b: Vec2::new(2.0, 5.0),
        });
        v.push(Prim::Segment {
            a: Vec2::new(-5.0, 4.0),
            b: Vec2::new(1.0, 4.0),
        });
        v
    }

    #[test]
    fn a_ray_along_the_axis_finds_the_first_circle() {
        let prims = [
            Prim::Circle {
                c: Vec2::new(2.0, 0.0),
                r: 0.5,
            },
            Prim::Circle {
                c: Vec2::new(5.0, 0.0),
                r: 0.5,
            },
        ];
        let g = Grid::build(&prims, 0.25, Vec2::default());
        let t = g.ray(Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), 10.0);
        assert!((t.unwrap() - 1.5).abs() < 1e-12);
        assert_eq!(g.ray(Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), 1.4), None);
        assert_eq!(g.ray(Vec2::new(0.0, 0.0), Vec2::new(-1.0, 0.0), 10.0), None);
        // From outside the grid.
        let t = g.ray(Vec2::new(-20.0, 0.0), Vec2::new(1.0, 0.0), 30.0);
        assert!((t.unwrap() - 21.5).abs() < 1e-9);
    }

    proptest! {
        /// A fan gives what every single ray gives (to rounding), for either direction.
        #[test]
        fn fan_equals_single_rays(ox in -6.0f64..2.0, oy in -1.0f64..6.0, a0 in -3.2f64..3.2, neg in any::<bool>(), cell in prop::sample::select(vec![0.15, 0.3, 0.7])) {
            let prims = scene();
            let g = Grid::build(&prims, cell, Vec2::new(-4.5, 0.0));
            let o = Vec2::new(ox, oy);
            let step = if neg { -1.0f64 } else { 1.0 }.to_radians();
            let mut out = Vec::new();
            g.fan(o, a0, step, 271, 4.0, &mut out);
            prop_assert_eq!(out.len(), 271);
            for (i, got) in out.iter().enumerate() {
                let want = brute(&prims, o, Vec2::from_angle(a0 + step * i as f64), 4.0);
                match (*got, want) {
                    (Some(x), Some(y)) => prop_assert!((x - y).abs() < 1e-6, "beam {i}: {x} vs {y}"),
                    (None, None) => {}
                    other => prop_assert!(false, "beam {i}: {other:?}"),
                }
            }
        }

        #[test]
        fn grid_ray_equals_brute_force(ox in -6.0f64..2.0, oy in -1.0f64..6.0, a in -3.2f64..3.2, cell in prop::sample::select(vec![0.15, 0.3, 0.7])) {
            let prims = scene();
            let g = Grid::build(&prims, cell, Vec2::new(-4.5, 0.0));
            let o = Vec2::new(ox, oy);
            let d = Vec2::from_angle(a);
            let got = g.ray(o, d, 4.0);
            let want = brute(&prims, o, d, 4.0);
            match (got, want) {
                (Some(x), Some(y)) => prop_assert!((x - y).abs() < 1e-9, "{x} vs {y}"),
                (None, None) => {}
                other => prop_assert!(false, "{other:?}"),
            }
        }
    }
}
