//! The search grid: a square window of the map around the robot, each cell with its distance
//! to the nearest obstacle and what crossing it costs.
//!
//! The distance is exact (Euclidean, between cell centres) up to the outer edge of the soft
//! band, and "far" beyond it. It is computed in two separable passes: along each row, the
//! distance to the nearest obstacle cell of that row; then for each cell the minimum of
//! `row_distance² + dy²` over the rows within the band. Both passes are plain loops over
//! rows, which the compiler vectorises, so the cost is fixed per cell and independent of
//! how many obstacles there are. A cell closer than the inflation radius to an occupied cell
//! is *lethal*: the robot's centre may not be there. Beyond it a soft band makes cells near
//! obstacles dearer, falling quadratically to zero at its outer edge, so that a path keeps
//! to the middle of a gap. Unknown cells cost extra but are allowed.

use crate::map::{CellState, LocalMap};

/// How cells are costed, in the grid's own units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostParams {
    /// Inflation radius, m: cell centres closer than this to an occupied cell are lethal.
    pub lethal_m: f64,
    /// Width of the soft band beyond the inflation radius, m.
    pub soft_band_m: f64,
    /// Extra cost per metre at the inner edge of the soft band.
    pub soft_cost: f64,
    /// Extra cost per metre through an unknown cell.
    pub unknown_cost: f64,
}

/// The window's distances and costs, rebuilt on every plan into the same buffers.
#[derive(Debug, Clone)]
pub struct CostGrid {
    n: usize,
    cell: f64,
    origin: (i64, i64),
    /// The band in whole cells: distances are exact up to it.
    band: usize,
    /// "Far": the squared distance stored beyond the band, `(band + 1)²`.
    far2: u16,
    /// Per cell: the squared distance to the nearest obstacle cell, in cells², at most `far2`.
    dist2: Vec<u16>,
    /// Per cell: whether it is unknown (1) while building; scratch otherwise.
    unknown: Vec<u8>,
    /// Per cell of the window grown by the band on every side: the squared distance along
    /// its row to the nearest obstacle cell. The band around the window is read too, so a
    /// wall just outside the window still makes the cells beside it lethal (a search could
    /// otherwise run along the window's border right under a wall it does not see).
    row2: Vec<u16>,
    /// Per cell: cost per metre (≥ 1), `f32::INFINITY` for lethal cells.
    cost: Vec<f32>,
    /// Cost per metre by squared distance, `0 ..= far2`, for a known cell.
    by_dist2: Vec<f32>,
    /// Scratch: one map row.
    row: Vec<i8>,
    lethal2: u16,
    params: CostParams,
}

impl CostGrid {
    /// A grid of `n × n` cells of `cell` m.
    pub fn new(n: usize, cell: f64, params: CostParams) -> Self {
        let n = n.max(4);
        let lethal_cells = (params.lethal_m / cell).max(0.0);
        let outer_cells = lethal_cells + (params.soft_band_m / cell).max(0.0);
        // Squared distances must fit in u16: 180 cells (9 m at 5 cm) is far more than needed.
        let band = (outer_cells.ceil() as usize).clamp(1, 180);
        let far2 = ((band + 1) * (band + 1)) as u16;
        let lethal2 = ((lethal_cells * lethal_cells).ceil() as u16).min(far2);
        let by_dist2 = (0..=far2)
            .map(|d2| {
                if d2 < lethal2 {
                    return f32::INFINITY;
                }
                let d = f64::from(d2).sqrt();
                let soft = outer_cells - lethal_cells;
                if d < outer_cells && soft > 0.0 {
                    let f = (outer_cells - d) / soft;
                    (1.0 + params.soft_cost * f * f) as f32
                } else {
                    1.0
                }
            })
            .collect();
        Self {
            n,
            cell,
            origin: (0, 0),
            band,
            far2,
            dist2: vec![far2; n * n],
            unknown: vec![0; n * n],
            row2: vec![far2; (n + 2 * band) * (n + 2 * band)],
            cost: vec![1.0; n * n],
            by_dist2,
            row: vec![0; n + 2 * band],
            lethal2,
            params,
        }
    }

    /// Cells per side.
    pub fn side(&self) -> usize {
        self.n
    }

    /// Cell side, m.
    pub fn cell(&self) -> f64 {
        self.cell
    }

    /// Global map index of the window's lower-left cell.
    pub fn origin(&self) -> (i64, i64) {
        self.origin
    }

    /// The squared distance (cells²) below which a cell is lethal.
    pub fn lethal_d(&self) -> u16 {
        self.lethal2
    }

    /// Rebuilds the window of `map` whose centre cell is global cell `centre`.
    pub fn build(&mut self, map: &LocalMap, centre: (i64, i64)) {
        let n = self.n;
        let half = (n / 2) as i64;
        self.origin = (centre.0 - half, centre.1 - half);
        let b = self.band;
        let m = n + 2 * b;
        let band = self.band as u16;
        let far = band + 1;
        // Pass 1: along each row of the grown window, the distance to the nearest obstacle
        // cell (capped); the unknown cells of the window itself.
        for ey in 0..m {
            map.read_row(
                self.origin.1 + ey as i64 - b as i64,
                self.origin.0 - b as i64,
                &mut self.row,
            );
            let out = &mut self.row2[ey * m..(ey + 1) * m];
            let mut d = far;
            for (o, &l) in out.iter_mut().zip(&self.row) {
                d = if CellState::of(l) == CellState::Occupied {
                    0
                } else {
                    (d + 1).min(far)
                };
                *o = d;
            }
            if (b..b + n).contains(&ey) {
                let y = ey - b;
                let unknown = &mut self.unknown[y * n..(y + 1) * n];
                for (u, &l) in unknown.iter_mut().zip(&self.row[b..b + n]) {
                    *u = u8::from(CellState::of(l) == CellState::Unknown);
                }
            }
            let mut d = far;
            for o in out.iter_mut().rev() {
                d = if *o == 0 { 0 } else { (d + 1).min(far) };
                *o = (*o).min(d);
            }
            for o in out.iter_mut() {
                *o *= *o;
            }
        }
        // Pass 2: the nearest over the rows within the band (window row y is grown row
        // y + b, so the band's rows are y ..= y + 2b).
        let far2 = self.far2;
        for y in 0..n {
            let out = &mut self.dist2[y * n..(y + 1) * n];
            out.fill(far2);
            for yy in y..=y + 2 * b {
                let dy = yy.abs_diff(y + b) as u16;
                let dy2 = dy * dy;
                let src = &self.row2[yy * m + b..yy * m + b + n];
                for (o, &r) in out.iter_mut().zip(src) {
                    *o = (*o).min(r.saturating_add(dy2));
                }
            }
            for o in out.iter_mut() {
                *o = (*o).min(far2);
            }
        }
        let unknown_cost = self.params.unknown_cost as f32;
        for ((c, &d2), &u) in self.cost.iter_mut().zip(&self.dist2).zip(&self.unknown) {
            let base = self.by_dist2[usize::from(d2)];
            *c = if u == 1 { base + unknown_cost } else { base };
        }
    }

    /// The cost per metre of window cell `i` (`y · n + x`); infinite when lethal.
    #[inline]
    pub fn cost(&self, i: usize) -> f32 {
        self.cost[i]
    }

    /// The squared distance (cells²) of window cell (x, y) to the nearest obstacle cell,
    /// capped beyond the soft band.
    #[inline]
    pub fn dist(&self, x: usize, y: usize) -> u16 {
        self.dist2[y * self.n + x]
    }

    /// The distance of window cell (x, y) to the nearest obstacle, m (capped beyond the soft
    /// band).
    pub fn clearance_m(&self, x: usize, y: usize) -> f64 {
        f64::from(self.dist(x, y)).sqrt() * self.cell
    }

    /// The window cell holding odometry-frame point `p`, if inside.
    pub fn cell_of(&self, p: [f64; 2]) -> Option<(usize, usize)> {
        let (fx, fy) = self.to_grid(p);
        let n = self.n as f64;
        if fx >= 0.0 && fy >= 0.0 && fx < n && fy < n {
            Some((fx as usize, fy as usize))
        } else {
            None
        }
    }

    /// Odometry-frame point to continuous window coordinates (cell (x, y) spans [x, x+1)).
    pub fn to_grid(&self, p: [f64; 2]) -> (f64, f64) {
        (
            p[0] / self.cell - self.origin.0 as f64,
            p[1] / self.cell - self.origin.1 as f64,
        )
    }

    /// The odometry-frame centre of window cell (x, y).
    pub fn centre(&self, x: usize, y: usize) -> [f64; 2] {
        [
            (self.origin.0 as f64 + x as f64 + 0.5) * self.cell,
            (self.origin.1 as f64 + y as f64 + 0.5) * self.cell,
        ]
    }

    /// Whether the odometry-frame point lies in a lethal cell (outside the window: no).
    pub fn lethal_at(&self, p: [f64; 2]) -> bool {
        match self.cell_of(p) {
            Some((x, y)) => self.dist(x, y) < self.lethal2,
            None => false,
        }
    }

    /// Whether the straight segment between the centres of window cells `a` and `b` only
    /// crosses cells whose squared distance is at least `floor` (every cell it touches,
    /// found by an exact grid traversal).
    pub fn segment_clear(&self, a: (usize, usize), b: (usize, usize), floor: u16) -> bool {
        let (mut x, mut y) = (a.0 as i64, a.1 as i64);
        let (bx, by) = (b.0 as i64, b.1 as i64);
        let (dx, dy) = ((bx - x).abs(), (by - y).abs());
        let (sx, sy) = ((bx - x).signum(), (by - y).signum());
        // Centre to centre: the crossing parameters of cell edges, compared exactly in
        // integers (an edge at half-cell offsets: 2·k + 1 over 2·d).
        let (mut ex, mut ey) = (1i64, 1i64);
        let n = self.n as i64;
        let free = |x: i64, y: i64| {
            x >= 0 && y >= 0 && x < n && y < n && self.dist(x as usize, y as usize) >= floor
        };
        if !free(x, y) {
            return false;
        }
        while (x, y) != (bx, by) {
            // Next x edge at t = ex / (2·dx), next y edge at t = ey / (2·dy).
            let lhs = ex * dy;
            let rhs = ey * dx;
            if dx != 0 && (dy == 0 || lhs < rhs) {
                x += sx;
                ex += 2;
            } else if dy != 0 && (dx == 0 || rhs < lhs) {
                y += sy;
                ey += 2;
            } else {
                // Through a corner: both neighbours are touched.
                if !free(x + sx, y) || !free(x, y + sy) {
                    return false;
                }
                x += sx;
                y += sy;
                ex += 2;
                ey += 2;
            }
            if !free(x, y) {
                return false;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> CostParams {
        CostParams {
            lethal_m: 0.2,
            soft_band_m: 0.2,
            soft_cost: 2.0,
            unknown_cost: 1.0,
        }
    }

    #[test]
    fn distances_are_euclidean_within_the_band() {
        let mut map = LocalMap::new(0.05, 100);
        map.set_at(0.01, 0.01, CellState::Occupied);
        let mut g = CostGrid::new(60, 0.05, params());
        g.build(&map, (0, 0));
        let (cx, cy) = (30usize, 30usize);
        for (x, y) in [
            (40, 30),
            (30, 45),
            (37, 37),
            (50, 41),
            (31, 33),
            (35, 33),
            (33, 30),
        ] {
            let e = (((x - cx) as f64).powi(2) + ((y - cy) as f64).powi(2)).sqrt() * 0.05;
            let c = g.clearance_m(x, y);
            if e < 0.4 {
                assert!((c - e).abs() < 1e-9, "({x}, {y}): {c} vs {e}");
            } else {
                assert!(c >= 0.4, "({x}, {y}): {c} beyond the band");
            }
        }
    }

    #[test]
    fn lethal_soft_and_unknown_costs() {
        let mut map = LocalMap::new(0.05, 100);
        for k in 0..100 {
            map.set_at(-2.5 + k as f64 * 0.05, 0.01, CellState::Occupied);
            for j in 1..20 {
                map.set_at(
                    -2.5 + k as f64 * 0.05,
                    j as f64 * 0.05 + 0.01,
                    CellState::Free,
                );
            }
        }
        let mut g = CostGrid::new(60, 0.05, params());
        g.build(&map, (0, 0));
        let at = |y: usize| g.cost(y * 60 + 30);
        // Row 30 is the wall; rows 31..33 are within 0.2 m: lethal.
        assert!(at(30).is_infinite() && at(33).is_infinite());
        assert!(at(34).is_finite() && at(34) > at(36));
        assert_eq!(at(40), 1.0, "free and beyond the band");
        assert_eq!(at(55), 2.0, "unknown");
    }

    #[test]
    fn segments_see_walls_and_corners() {
        let mut map = LocalMap::new(0.05, 100);
        map.set_at(0.01, 0.01, CellState::Occupied);
        let mut g = CostGrid::new(20, 0.05, params());
        g.build(&map, (0, 0));
        // The occupied cell is window cell (10, 10).
        assert!(!g.segment_clear((5, 10), (15, 10), 1));
        assert!(g.segment_clear((5, 11), (15, 11), 1));
        assert!(!g.segment_clear((9, 11), (11, 9), 1));
        // Exactly through a corner of (10, 10): touched.
        assert!(!g.segment_clear((10, 11), (11, 10), 1));
        assert!(g.segment_clear((10, 12), (11, 11), 1));
        assert!(g.segment_clear((3, 3), (3, 3), 1));
    }
}
