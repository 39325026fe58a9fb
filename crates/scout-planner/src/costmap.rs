//! The search grid: a square window of the map around the robot, each cell with its distance
//! to the nearest obstacle and what crossing it costs.
//!
//! The distance is a 5-7-11 chamfer transform (two passes over the window, in units of a
//! fifth of a cell; within 2 % of the Euclidean distance), so its cost is fixed per cell and
//! independent of how many obstacles there are. A cell closer than the inflation radius to
//! an occupied cell is *lethal*: the robot's centre may not be there. Beyond it a soft band
//! makes cells near obstacles dearer, falling quadratically to zero at its outer edge, so
//! that a path keeps to the middle of a gap. Unknown cells cost extra but are allowed.

use crate::map::{CellState, LocalMap};

/// The chamfer distance of one cell side.
const UNIT: u16 = 5;
/// "Farther than anything the costs look at". Well below `u16::MAX - 11`.
const FAR: u16 = 30_000;
/// Padding around the window, so the 5 × 5 chamfer masks need no bounds checks.
const PAD: usize = 2;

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
    /// Padded `(n + 2·PAD)²` chamfer distances.
    dist: Vec<u16>,
    /// `n²` cost per metre (≥ 1), `f32::INFINITY` for lethal cells.
    cost: Vec<f32>,
    /// Scratch: one map row.
    row: Vec<i8>,
    lethal_d: u16,
    soft_d: u16,
    params: CostParams,
}

impl CostGrid {
    /// A grid of `n × n` cells of `cell` m.
    pub fn new(n: usize, cell: f64, params: CostParams) -> Self {
        let n = n.max(4);
        let stride = n + 2 * PAD;
        let to_d = |m: f64| {
            let d = (m * f64::from(UNIT) / cell).ceil();
            d.clamp(0.0, f64::from(FAR - 1)) as u16
        };
        let lethal_d = to_d(params.lethal_m);
        let soft_d = to_d(params.lethal_m + params.soft_band_m).max(lethal_d);
        Self {
            n,
            cell,
            origin: (0, 0),
            dist: vec![FAR; stride * stride],
            cost: vec![1.0; n * n],
            row: vec![0; n],
            lethal_d,
            soft_d,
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

    /// The chamfer distance below which a cell is lethal.
    pub fn lethal_d(&self) -> u16 {
        self.lethal_d
    }

    /// Rebuilds the window of `map` whose centre cell is global cell `centre`.
    pub fn build(&mut self, map: &LocalMap, centre: (i64, i64)) {
        let n = self.n;
        let half = (n / 2) as i64;
        self.origin = (centre.0 - half, centre.1 - half);
        let stride = n + 2 * PAD;
        self.dist.fill(FAR);
        // Seed: occupied cells at distance 0; remember unknown ones in the cost for now.
        for y in 0..n {
            map.read_row(self.origin.1 + y as i64, self.origin.0, &mut self.row);
            let base = (y + PAD) * stride + PAD;
            for (x, &l) in self.row.iter().enumerate() {
                let state = CellState::of(l);
                if state == CellState::Occupied {
                    self.dist[base + x] = 0;
                }
                self.cost[y * n + x] = if state == CellState::Unknown {
                    -1.0
                } else {
                    1.0
                };
            }
        }
        self.chamfer();
        let (lethal, soft) = (self.lethal_d, self.soft_d);
        let band = f32::from(soft - lethal).max(1.0);
        let soft_cost = self.params.soft_cost as f32;
        let unknown_cost = self.params.unknown_cost as f32;
        for y in 0..n {
            let base = (y + PAD) * stride + PAD;
            for x in 0..n {
                let d = self.dist[base + x];
                let c = &mut self.cost[y * n + x];
                if d < lethal {
                    *c = f32::INFINITY;
                    continue;
                }
                let mut m = if *c < 0.0 { 1.0 + unknown_cost } else { 1.0 };
                if d < soft {
                    let f = f32::from(soft - d) / band;
                    m += soft_cost * f * f;
                }
                *c = m;
            }
        }
    }

    /// The two chamfer passes over the padded buffer.
    fn chamfer(&mut self) {
        let n = self.n;
        let s = n + 2 * PAD;
        let d = &mut self.dist;
        for y in PAD..PAD + n {
            for x in PAD..PAD + n {
                let p = y * s + x;
                let mut v = d[p];
                if v == 0 {
                    continue;
                }
                v = v
                    .min(d[p - 1] + 5)
                    .min(d[p - s] + 5)
                    .min(d[p - s - 1] + 7)
                    .min(d[p - s + 1] + 7)
                    .min(d[p - s - 2] + 11)
                    .min(d[p - s + 2] + 11)
                    .min(d[p - 2 * s - 1] + 11)
                    .min(d[p - 2 * s + 1] + 11);
                d[p] = v;
            }
        }
        for y in (PAD..PAD + n).rev() {
            for x in (PAD..PAD + n).rev() {
                let p = y * s + x;
                let mut v = d[p];
                if v == 0 {
                    continue;
                }
                v = v
                    .min(d[p + 1] + 5)
                    .min(d[p + s] + 5)
                    .min(d[p + s + 1] + 7)
                    .min(d[p + s - 1] + 7)
                    .min(d[p + s + 2] + 11)
                    .min(d[p + s - 2] + 11)
                    .min(d[p + 2 * s + 1] + 11)
                    .min(d[p + 2 * s - 1] + 11);
                d[p] = v;
            }
        }
    }

    /// The cost per metre of window cell `i` (`y · n + x`); infinite when lethal.
    #[inline]
    pub fn cost(&self, i: usize) -> f32 {
        self.cost[i]
    }

    /// The chamfer distance of window cell (x, y) to the nearest obstacle.
    #[inline]
    pub fn dist(&self, x: usize, y: usize) -> u16 {
        self.dist[(y + PAD) * (self.n + 2 * PAD) + x + PAD]
    }

    /// The distance of window cell (x, y) to the nearest obstacle, m (capped far away).
    pub fn clearance_m(&self, x: usize, y: usize) -> f64 {
        f64::from(self.dist(x, y)) * self.cell / f64::from(UNIT)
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
            Some((x, y)) => self.dist(x, y) < self.lethal_d,
            None => false,
        }
    }

    /// Whether the straight segment between the centres of window cells `a` and `b` only
    /// crosses cells whose chamfer distance is at least `floor` (every cell it touches,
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
    fn chamfer_is_close_to_euclid() {
        let mut map = LocalMap::new(0.05, 100);
        map.set_at(0.01, 0.01, CellState::Occupied);
        let mut g = CostGrid::new(60, 0.05, params());
        g.build(&map, (0, 0));
        let (cx, cy) = (30usize, 30usize);
        for (x, y) in [(40, 30), (30, 45), (37, 37), (50, 41), (31, 33)] {
            let e = (((x - cx) as f64).powi(2) + ((y - cy) as f64).powi(2)).sqrt() * 0.05;
            let c = g.clearance_m(x, y);
            assert!((c - e).abs() <= 0.02 * e + 1e-9, "({x}, {y}): {c} vs {e}");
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
