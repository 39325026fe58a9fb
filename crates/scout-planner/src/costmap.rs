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
//!
//! The grid is kept from plan to plan: each build recomputes only what the map's changes
//! and the window's move touched, with exactly the full build's result (see
//! [`CostGrid::build`] and `docs/planner.md`, "Keeping the window up to date").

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

/// The window's distances and costs, kept across plans and brought up to date on each.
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
    /// Per cell: whether it is unknown (1).
    unknown: Vec<u8>,
    /// Per row of the window grown by the band above and below, for the window's columns:
    /// the squared distance along the row to the nearest obstacle cell. The rows and columns
    /// of the band around the window are read too, so a wall just outside the window still
    /// makes the cells beside it lethal (a search could otherwise run along the window's
    /// border right under a wall it does not see).
    row2: Vec<u16>,
    /// Per cell: cost per metre (≥ 1), `f32::INFINITY` for lethal cells.
    cost: Vec<f32>,
    /// Cost per metre by squared distance, `0 ..= far2`, for a known cell.
    by_dist2: Vec<f32>,
    /// Scratch: one map row, and its distances.
    row: Vec<i8>,
    run: Vec<u16>,
    /// Scratch, per grown row: the blocks of [`Self::block`] window columns whose row
    /// distances the build recomputed because cells of the map changed (bit k: block k).
    changed: Vec<u64>,
    /// Scratch: the spans of a row whose cells changed state.
    spans: Vec<(usize, usize)>,
    /// Window columns per bit of `changed`: 8, or more for a window over 512 cells wide.
    block: usize,
    lethal2: u16,
    params: CostParams,
    /// The map (its id) and its epoch at the last build; `None` before the first.
    built: Option<(u64, u64)>,
    /// What the last build recomputed.
    last: BuildStats,
}

/// What one [`CostGrid::build`] recomputed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BuildStats {
    /// Whether it rebuilt the whole window (the first build, another map, a jump).
    pub full: bool,
    /// Cells whose distance it recomputed (the window has `side()²`).
    pub cells: usize,
}

/// The empty span.
const NONE: (usize, usize) = (0, 0);

/// Moves the contents of a row-major buffer so that `new[i] = old[i + k]`; what has no
/// source keeps stale values (the caller recomputes it).
fn shift<T: Copy>(buf: &mut [T], k: isize) {
    let len = buf.len();
    let a = k.unsigned_abs();
    if a == 0 || a >= len {
        return;
    }
    if k > 0 {
        buf.copy_within(a.., 0);
    } else {
        buf.copy_within(..len - a, a);
    }
}

/// The bits of the blocks of `w` columns that hold a column of `span` (at most 64 blocks).
fn blocks((from, to): (usize, usize), w: usize) -> u64 {
    if from >= to {
        return 0;
    }
    let (a, z) = (from / w, (to - 1) / w);
    let upto = |k: usize| {
        if k >= 63 {
            u64::MAX
        } else {
            (1u64 << (k + 1)) - 1
        }
    };
    upto(z) & !(if a == 0 { 0 } else { upto(a - 1) })
}

/// Calls `f` with each run of set bits of `mask` as a span of columns (blocks of `w`,
/// the last one cut at `n`).
fn for_runs(mut mask: u64, w: usize, n: usize, mut f: impl FnMut((usize, usize))) {
    while mask != 0 {
        let a = mask.trailing_zeros() as usize;
        let len = (mask >> a).trailing_ones() as usize;
        let (from, to) = (a * w, ((a + len) * w).min(n));
        if from < to {
            f((from, to));
        }
        mask = if a + len >= 64 {
            0
        } else {
            mask & !(((1u64 << len) - 1) << a)
        };
    }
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
        let m = n + 2 * band;
        Self {
            n,
            cell,
            origin: (0, 0),
            band,
            far2,
            dist2: vec![far2; n * n],
            unknown: vec![0; n * n],
            row2: vec![far2; m * n],
            cost: vec![1.0; n * n],
            by_dist2,
            row: vec![0; m],
            run: vec![0; m],
            changed: vec![0; m],
            spans: Vec::with_capacity(64),
            block: n.div_ceil(64).max(8),
            lethal2,
            params,
            built: None,
            last: BuildStats::default(),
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

    /// What the last build recomputed.
    pub fn last_build(&self) -> BuildStats {
        self.last
    }

    /// Makes the next build a full one (for benchmarks and tests of the full build).
    pub fn invalidate(&mut self) {
        self.built = None;
    }

    /// Brings the grid to the window of `map` whose centre cell is global cell `centre`.
    ///
    /// Every value is a function of the map's cells near it (a cell's distance, of the
    /// occupied cells within the band; its cost, of that and of its own state), so after
    /// the first build only what changed is recomputed, with exactly the full build's
    /// result: the window's values move with it by whole cells and the cells that enter
    /// are computed; the map's change stamps since the last build say which rows changed
    /// where ([`LocalMap::changes_in_row`]): a change of occupancy recomputes the row
    /// distances within the band of it, then the distances of the rows within the band of
    /// those; a change of state only recomputes the costs of its cells.
    pub fn build(&mut self, map: &LocalMap, centre: (i64, i64)) {
        let n = self.n;
        let half = (n / 2) as i64;
        let origin = (centre.0 - half, centre.1 - half);
        let (dx, dy) = (origin.0 - self.origin.0, origin.1 - self.origin.1);
        let since = match self.built {
            Some((id, epoch))
                if id == map.id()
                    && dx.unsigned_abs() < n as u64
                    && dy.unsigned_abs() < n as u64 =>
            {
                epoch
            }
            _ => {
                self.build_full(map, origin);
                self.built = Some((map.id(), map.epoch()));
                return;
            }
        };
        self.built = Some((map.id(), map.epoch()));
        self.origin = origin;
        let b = self.band;
        let m = n + 2 * b;
        if dx != 0 || dy != 0 {
            let k = dy as isize * n as isize + dx as isize;
            shift(&mut self.row2, k);
            shift(&mut self.dist2, k);
            shift(&mut self.unknown, k);
            shift(&mut self.cost, k);
        }
        // The columns and (grown) rows that entered the window.
        let cols = match dx {
            0 => NONE,
            d if d > 0 => (n - d as usize, n),
            d => (0, d.unsigned_abs() as usize),
        };
        let rows = match dy {
            0 => NONE,
            d if d > 0 => (m - d as usize, m),
            d => (0, d.unsigned_abs() as usize),
        };
        // The window's own rows that entered (they were rows of the band, or new).
        let wrows = match dy {
            0 => NONE,
            d if d > 0 => (n - d as usize, n),
            d => (0, d.unsigned_abs() as usize),
        };
        let mut cells = 0;
        let (gx0, gx1) = (origin.0 - b as i64, origin.0 + (n + b) as i64);
        let (bw, all) = (self.block, self.blocks_of((0, n)));
        // Pass 1, and the states of the window's rows.
        for ey in 0..m {
            let gy = origin.1 - b as i64 + ey as i64;
            let window_row = (b..b + n).contains(&ey).then(|| ey - b);
            if (rows.0..rows.1).contains(&ey) {
                self.pass1(map, ey, (0, n));
                self.changed[ey] = all;
                continue;
            }
            if cols.0 < cols.1 {
                self.pass1(map, ey, cols);
            }
            let entered = window_row.filter(|y| (wrows.0..wrows.1).contains(y));
            if let Some(y) = entered {
                // A row of the band before, with its row distances, but new to the window.
                self.states(map, y, (0, n));
            }
            let mut occupied = 0u64;
            let mut states = std::mem::take(&mut self.spans);
            states.clear();
            map.changes_in_row(gy, (gx0, gx1), since, |f, t, occ| {
                let x = |g: i64| (g - origin.0).clamp(0, n as i64) as usize;
                if occ {
                    // A change of occupancy moves row distances up to the band away from it.
                    let s = (x(f - b as i64), x(t + b as i64));
                    occupied |= blocks(s, bw);
                }
                let s = (x(f), x(t));
                if s.0 < s.1 {
                    states.push(s);
                }
            });
            self.changed[ey] = occupied;
            for_runs(occupied, bw, n, |s| self.pass1(map, ey, s));
            if let (Some(y), None) = (window_row, entered) {
                for &s in &states {
                    self.states(map, y, s);
                    self.costs(y, s);
                }
            }
            self.spans = states;
        }
        // Pass 2 and the costs where row distances changed.
        for y in 0..n {
            let mask = self.changed[y..=y + 2 * b].iter().fold(0, |a, &c| a | c);
            if cols.0 < cols.1 {
                self.pass2(y, cols);
                self.costs(y, cols);
                cells += cols.1 - cols.0;
            }
            for_runs(mask, bw, n, |s| {
                self.pass2(y, s);
                self.costs(y, s);
                cells += s.1 - s.0;
            });
        }
        self.last = BuildStats { full: false, cells };
    }

    /// The blocks of `self.block` columns that hold a cell of `span`.
    fn blocks_of(&self, span: (usize, usize)) -> u64 {
        blocks(span, self.block)
    }

    /// Rebuilds the whole window at `origin`.
    fn build_full(&mut self, map: &LocalMap, origin: (i64, i64)) {
        let n = self.n;
        self.origin = origin;
        for ey in 0..n + 2 * self.band {
            self.pass1(map, ey, (0, n));
        }
        for y in 0..n {
            self.pass2(y, (0, n));
            self.costs(y, (0, n));
        }
        self.last = BuildStats {
            full: true,
            cells: n * n,
        };
    }

    /// Pass 1 on grown row `ey`, window columns `from .. to`: the squared distance along the
    /// row to the nearest obstacle cell (capped), read from the map's row over the span and
    /// the band beside it; for a row of the window, also the cells' states.
    fn pass1(&mut self, map: &LocalMap, ey: usize, (from, to): (usize, usize)) {
        let (n, b) = (self.n, self.band);
        let len = to - from + 2 * b;
        let row = &mut self.row[..len];
        map.read_row(
            self.origin.1 + ey as i64 - b as i64,
            self.origin.0 + from as i64 - b as i64,
            row,
        );
        let far = b as u16 + 1;
        let run = &mut self.run[..len];
        let mut d = far;
        for (o, &l) in run.iter_mut().zip(row.iter()) {
            d = if CellState::of(l) == CellState::Occupied {
                0
            } else {
                (d + 1).min(far)
            };
            *o = d;
        }
        let mut d = far;
        for o in run.iter_mut().rev() {
            d = if *o == 0 { 0 } else { (d + 1).min(far) };
            *o = (*o).min(d);
        }
        // Only the span's own cells are exact: beyond the band an obstacle is "far" anyway.
        let out = &mut self.row2[ey * n + from..ey * n + to];
        for (o, &r) in out.iter_mut().zip(&run[b..len - b]) {
            *o = r * r;
        }
        if (b..b + n).contains(&ey) {
            let y = ey - b;
            let unknown = &mut self.unknown[y * n + from..y * n + to];
            for (u, &l) in unknown.iter_mut().zip(&row[b..len - b]) {
                *u = u8::from(CellState::of(l) == CellState::Unknown);
            }
        }
    }

    /// The states of window row `y`, columns `from .. to`.
    fn states(&mut self, map: &LocalMap, y: usize, (from, to): (usize, usize)) {
        let n = self.n;
        let row = &mut self.row[..to - from];
        map.read_row(self.origin.1 + y as i64, self.origin.0 + from as i64, row);
        let unknown = &mut self.unknown[y * n + from..y * n + to];
        for (u, &l) in unknown.iter_mut().zip(row.iter()) {
            *u = u8::from(CellState::of(l) == CellState::Unknown);
        }
    }

    /// Pass 2 on window row `y`, columns `from .. to`: the nearest over the rows within the
    /// band (window row y is grown row y + b, so the band's rows are y ..= y + 2b).
    fn pass2(&mut self, y: usize, (from, to): (usize, usize)) {
        let (n, b) = (self.n, self.band);
        let far2 = self.far2;
        let out = &mut self.dist2[y * n + from..y * n + to];
        out.fill(far2);
        for yy in y..=y + 2 * b {
            let dy = yy.abs_diff(y + b) as u16;
            let dy2 = dy * dy;
            let src = &self.row2[yy * n + from..yy * n + to];
            for (o, &r) in out.iter_mut().zip(src) {
                *o = (*o).min(r.saturating_add(dy2));
            }
        }
        for o in out.iter_mut() {
            *o = (*o).min(far2);
        }
    }

    /// The costs of window row `y`, columns `from .. to`, from their distances and states.
    fn costs(&mut self, y: usize, (from, to): (usize, usize)) {
        let n = self.n;
        let unknown_cost = self.params.unknown_cost as f32;
        let range = y * n + from..y * n + to;
        for ((c, &d2), &u) in self.cost[range.clone()]
            .iter_mut()
            .zip(&self.dist2[range.clone()])
            .zip(&self.unknown[range])
        {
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
    fn column_blocks_and_their_runs() {
        let runs = |mask: u64, w: usize, n: usize| {
            let mut out = Vec::new();
            for_runs(mask, w, n, |s| out.push(s));
            out
        };
        assert_eq!(blocks((3, 17), 8), 0b111);
        assert_eq!(blocks((8, 16), 8), 0b10);
        assert_eq!(blocks((5, 5), 8), 0);
        assert_eq!(runs(blocks((3, 17), 8), 8, 20), vec![(0, 20)]);
        assert_eq!(runs(0b1101, 8, 200), vec![(0, 8), (16, 32)]);
        assert_eq!(blocks((0, 512), 8), u64::MAX);
        assert_eq!(runs(u64::MAX, 8, 500), vec![(0, 500)]);
        assert_eq!(runs(1 << 63 | 1, 8, 512), vec![(0, 8), (504, 512)]);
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
