//! The rolling local map: log-odds occupancy on a square grid in the odometry frame, kept
//! centred on the robot by whole cells.
//!
//! Cells are addressed by their global index (`floor(x / cell)`, `floor(y / cell)`), which
//! never changes while the map rolls. The storage is a torus: global cell (gx, gy) lives at
//! (gx mod n, gy mod n), so recentring by d cells only forgets the d rows or columns that
//! leave on one side (they are reused for those that enter on the other) and moves nothing.
//! Bounded memory: n² bytes, whatever the robot does.
//!
//! Each cell holds a clamped log-odds value in units of [`L_HIT`]: a hit adds [`L_HIT`], a beam
//! passing through adds [`L_MISS`]. The clamps bound how long a cell takes to change its mind
//! (a moving obstacle's ghost is gone after 15 beams through it), and a cell
//! the scanner no longer sees keeps its value: there is no decay, so a dead end seen once
//! stays known until the robot sees it again or it leaves the map.
//!
//! The map records where cells changed [`CellState`]: per stretch of [`CHUNK`] storage
//! columns of a row, the update (a counter, [`LocalMap::epoch`]) that last turned a cell of
//! it occupied or not, and the one that last changed any cell's state. The cost grid reads
//! these to recompute only what an update changed ([`LocalMap::changes_in_row`]).
//!
//! It also counts, per block of 8 × 8 cells, the cells not at the free clamp. Around the
//! scanner in open ground every cell is at the clamp, where a miss changes nothing, so a
//! scan's beams cross that stretch without visiting its cells ([`LocalMap::free_sectors`]):
//! the same cells change, to the same values, as with a cell-by-cell walk.

use crate::sectors::{FREE_MARGIN_M, RINGS, SECTORS, Shade, block_shades, sector_of};
use scout_types::Scan;
use std::sync::atomic::{AtomicU64, Ordering};

/// Added to a cell by a hit in it. One hit on an unknown cell makes it occupied.
pub const L_HIT: i8 = 24;
/// Added to a cell by a beam that passes through it. Smaller than a hit, so that the beams
/// grazing a thin post (a 15 cm cylinder spans a few 1° beams at 2 m) do not erase it.
pub const L_MISS: i8 = -6;
/// The occupied clamp: 15 beams through a certain obstacle make it no longer one.
pub const L_MAX: i8 = 96;
/// The free clamp: 3 hits turn a certainly free cell occupied.
pub const L_MIN: i8 = -48;
/// At or above this a cell is an obstacle for the planner.
pub const L_OCCUPIED: i8 = 12;
/// At or below this a cell counts as seen free; between the two, as unknown.
pub const L_FREE: i8 = -6;

/// Poses and points farther than this from the odometry origin are refused, m. It keeps cell
/// indices far from overflow; a rover does not dead-reckon a thousand kilometres.
pub const MAX_COORD_M: f64 = 1.0e6;
/// A beam counts as a miss of an occupied cell only when it passes this close to the cell's
/// centre, as a fraction of the cell side.
const OCCUPIED_MISS_FRACTION: f64 = 0.25;
/// Storage columns per change stamp. A beam update changes states in few places (the new
/// obstacles, the edge of what was seen), so stamps per 16 cells of a row keep what the cost
/// grid recomputes small while checking them costs a few dozen reads per row.
pub const CHUNK: usize = 16;
/// Cells per side of the blocks whose cells the map counts off the free clamp: a beam's walk
/// skips the stretch near the scanner where every block is at the clamp (see
/// [`LocalMap::free_sectors`]).
const BLOCK: usize = 8;
/// A scan skips only where some sector is open this far, m.
const SKIP_WORTH_M: f64 = 0.5;

/// Each map gets its own identity, so that a cost grid never takes the change stamps of one
/// map for those of another (or of a clone that has since gone its own way).
static NEXT_ID: AtomicU64 = AtomicU64::new(1);

fn next_id() -> u64 {
    NEXT_ID.fetch_add(1, Ordering::Relaxed)
}

/// `s` after one step of ±1 from a value in `0..n`, wrapped back into `0..n`.
#[inline]
fn wrap_step(s: i64, n: i64) -> i64 {
    if s >= n {
        s - n
    } else if s < 0 {
        s + n
    } else {
        s
    }
}

/// What a cell is, for the search and the tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellState {
    Free,
    Unknown,
    Occupied,
}

impl CellState {
    /// The state of a log-odds value.
    pub fn of(l: i8) -> Self {
        if l >= L_OCCUPIED {
            Self::Occupied
        } else if l <= L_FREE {
            Self::Free
        } else {
            Self::Unknown
        }
    }
}

/// The rolling log-odds grid.
#[derive(Debug)]
pub struct LocalMap {
    cell: f64,
    /// Cells per side.
    n: usize,
    /// Global index of the lower-left cell of the window.
    origin: (i64, i64),
    /// Torus storage, `n * n`.
    cells: Vec<i8>,
    /// This map's identity (a clone gets a new one).
    id: u64,
    /// Counts the updates: every call that may change cells first advances it.
    epoch: u64,
    /// Stamps per storage row.
    chunks: usize,
    /// Per (storage row, chunk of [`CHUNK`] storage columns): the epoch that last turned a
    /// cell of it occupied or not occupied.
    occ_stamp: Vec<u64>,
    /// Likewise for any change of a cell's [`CellState`] (so never older than `occ_stamp`).
    state_stamp: Vec<u64>,
    /// Lethal discs known from elsewhere than the scanner (a stall's spot: an obstacle the
    /// scanner looks over), centre and radius in the odometry frame: held occupied whatever
    /// the beams say, at most [`PINNED_MAX`].
    pinned: Vec<([f64; 2], f64)>,
    /// Per storage block of [`BLOCK`]² cells: how many of its cells are not at [`L_MIN`].
    /// Empty where the side is not a whole number of blocks (then no beam skips).
    off_clamp: Vec<u16>,
    /// [`block_shades`] for this map's block side.
    shades: Vec<Option<Shade>>,
    /// Blocks per side.
    blocks: usize,
}

/// Lethal discs a map holds at most (the oldest goes first).
pub const PINNED_MAX: usize = 32;

impl Clone for LocalMap {
    fn clone(&self) -> Self {
        Self {
            cell: self.cell,
            n: self.n,
            origin: self.origin,
            cells: self.cells.clone(),
            id: next_id(),
            epoch: self.epoch,
            chunks: self.chunks,
            occ_stamp: self.occ_stamp.clone(),
            state_stamp: self.state_stamp.clone(),
            pinned: self.pinned.clone(),
            off_clamp: self.off_clamp.clone(),
            shades: self.shades.clone(),
            blocks: self.blocks,
        }
    }
}

impl LocalMap {
    /// An unknown map of `n × n` cells of `cell` m, centred on the odometry origin.
    pub fn new(cell: f64, n: usize) -> Self {
        let n = n.max(4);
        let half = (n / 2) as i64;
        let chunks = n.div_ceil(CHUNK);
        Self {
            cell,
            n,
            origin: (-half, -half),
            cells: vec![0; n * n],
            id: next_id(),
            epoch: 0,
            chunks,
            occ_stamp: vec![0; n * chunks],
            state_stamp: vec![0; n * chunks],
            pinned: Vec::new(),
            off_clamp: if n.is_multiple_of(BLOCK) {
                vec![(BLOCK * BLOCK) as u16; (n / BLOCK) * (n / BLOCK)]
            } else {
                Vec::new()
            },
            shades: block_shades(cell * BLOCK as f64),
            blocks: n / BLOCK,
        }
    }

    /// This map's identity: no two maps (a clone included) share one.
    pub fn id(&self) -> u64 {
        self.id
    }

    /// The update counter: a cell that changes state after this is read gets a higher stamp.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// Where row `gy` changed state within the global columns `gx_from .. gx_to` since
    /// `since` (an earlier [`epoch`](Self::epoch)), at chunk granularity: calls
    /// `changed(from, to, occupied)` for global column spans that hold every cell that
    /// changed state (they may hold unchanged cells too), `occupied` when a cell of the span
    /// turned occupied or not. A cell outside the window reads as unknown; it left the window
    /// by a recentring, which cleared and stamped its slot, so its change is seen too.
    pub fn changes_in_row(
        &self,
        gy: i64,
        (gx_from, gx_to): (i64, i64),
        since: u64,
        mut changed: impl FnMut(i64, i64, bool),
    ) {
        if gx_from >= gx_to {
            return;
        }
        let n = self.n as i64;
        let row = gy.rem_euclid(n) as usize * self.chunks;
        let stamps = row..row + self.chunks;
        if gx_to - gx_from >= n {
            // The range covers every slot of the row (some twice): any change counts for all.
            if self.state_stamp[stamps.clone()].iter().any(|&s| s > since) {
                let occupied = self.occ_stamp[stamps].iter().any(|&s| s > since);
                changed(gx_from, gx_to, occupied);
            }
            return;
        }
        let mut gx = gx_from;
        let mut s = gx.rem_euclid(n) as usize;
        while gx < gx_to {
            let c = s / CHUNK;
            let end = ((c + 1) * CHUNK).min(self.n);
            let to = (gx + (end - s) as i64).min(gx_to);
            let k = row + c;
            // An occupancy change is a state change: its stamp is never newer.
            if self.state_stamp[k] > since {
                changed(gx, to, self.occ_stamp[k] > since);
            }
            gx = to;
            s = if end == self.n { 0 } else { end };
        }
    }

    /// Writes `v` into storage slot (`sx`, `sy`), stamping its chunk when the cell's state
    /// changes.
    #[inline]
    fn write(&mut self, sx: usize, sy: usize, v: i8) {
        let slot = sy * self.n + sx;
        let old = self.cells[slot];
        if old == v {
            return;
        }
        self.cells[slot] = v;
        if (old == L_MIN) != (v == L_MIN) && !self.off_clamp.is_empty() {
            let k = (sy / BLOCK) * self.blocks + sx / BLOCK;
            if v == L_MIN {
                self.off_clamp[k] -= 1;
            } else {
                self.off_clamp[k] += 1;
            }
        }
        let (was, now) = (CellState::of(old), CellState::of(v));
        if was != now {
            let k = sy * self.chunks + sx / CHUNK;
            self.state_stamp[k] = self.epoch;
            if (was == CellState::Occupied) != (now == CellState::Occupied) {
                self.occ_stamp[k] = self.epoch;
            }
        }
    }

    /// The storage slot (column, row) of global cell (gx, gy).
    #[inline]
    fn slot_xy(&self, gx: i64, gy: i64) -> (usize, usize) {
        let n = self.n as i64;
        (gx.rem_euclid(n) as usize, gy.rem_euclid(n) as usize)
    }

    /// Cell side, m.
    pub fn cell(&self) -> f64 {
        self.cell
    }

    /// Cells per side.
    pub fn side(&self) -> usize {
        self.n
    }

    /// Global index of the lower-left cell.
    pub fn origin(&self) -> (i64, i64) {
        self.origin
    }

    /// The global index of the cell holding (x, y), if the point is usable.
    pub fn index_of(&self, x: f64, y: f64) -> Option<(i64, i64)> {
        if !(x.abs() <= MAX_COORD_M && y.abs() <= MAX_COORD_M) {
            return None;
        }
        Some((
            (x / self.cell).floor() as i64,
            (y / self.cell).floor() as i64,
        ))
    }

    /// The odometry-frame centre of global cell (gx, gy).
    pub fn centre(&self, gx: i64, gy: i64) -> [f64; 2] {
        [(gx as f64 + 0.5) * self.cell, (gy as f64 + 0.5) * self.cell]
    }

    /// Whether global cell (gx, gy) is in the window.
    #[inline]
    pub fn contains(&self, gx: i64, gy: i64) -> bool {
        let (ox, oy) = self.origin;
        let n = self.n as i64;
        gx >= ox && gx < ox + n && gy >= oy && gy < oy + n
    }

    #[inline]
    fn slot(&self, gx: i64, gy: i64) -> usize {
        let n = self.n as i64;
        (gy.rem_euclid(n) * n + gx.rem_euclid(n)) as usize
    }

    /// The log-odds of global cell (gx, gy); 0 (unknown) outside the window.
    #[inline]
    pub fn log_odds(&self, gx: i64, gy: i64) -> i8 {
        if self.contains(gx, gy) {
            self.cells[self.slot(gx, gy)]
        } else {
            0
        }
    }

    /// The log-odds of the cell holding (x, y); 0 (unknown) outside the window.
    pub fn log_odds_at(&self, x: f64, y: f64) -> i8 {
        self.index_of(x, y)
            .map_or(0, |(gx, gy)| self.log_odds(gx, gy))
    }

    /// Whether a cell of the disc around global cell (gx, gy) is occupied. `rows[k]` is the
    /// half width, in cells, of the disc's row dy = k − rows.len() / 2 (negative: an empty
    /// row). Cells outside the window are unknown. Reads each row as one or two slices of
    /// the torus, not cell by cell: the plan follower asks this for every cell of a path.
    pub fn occupied_in(&self, (gx, gy): (i64, i64), rows: &[i64]) -> bool {
        let r = (rows.len() / 2) as i64;
        let (ox, oy) = self.origin;
        let n = self.n as i64;
        let occupied = |cells: &[i8]| cells.iter().any(|&l| l >= L_OCCUPIED);
        for (k, &w) in rows.iter().enumerate() {
            let y = gy + k as i64 - r;
            if w < 0 || y < oy || y >= oy + n {
                continue;
            }
            let (x0, x1) = ((gx - w).max(ox), (gx + w).min(ox + n - 1));
            if x0 > x1 {
                continue;
            }
            let row = (y.rem_euclid(n) * n) as usize;
            let cells = &self.cells[row..row + self.n];
            let start = x0.rem_euclid(n) as usize;
            let len = (x1 - x0 + 1) as usize;
            let first = len.min(self.n - start);
            if occupied(&cells[start..start + first]) || occupied(&cells[..len - first]) {
                return true;
            }
        }
        false
    }

    /// The state of the cell holding (x, y); unknown outside the window.
    pub fn state_at(&self, x: f64, y: f64) -> CellState {
        match self.index_of(x, y) {
            Some((gx, gy)) => CellState::of(self.log_odds(gx, gy)),
            None => CellState::Unknown,
        }
    }

    /// Sets the cell holding (x, y) to the clamp of `state` (for tests, tools and fixtures).
    pub fn set_at(&mut self, x: f64, y: f64, state: CellState) {
        self.epoch += 1;
        if let Some((gx, gy)) = self.index_of(x, y)
            && self.contains(gx, gy)
        {
            let (sx, sy) = self.slot_xy(gx, gy);
            let v = match state {
                CellState::Free => L_MIN,
                CellState::Unknown => 0,
                CellState::Occupied => L_MAX,
            };
            self.write(sx, sy, v);
        }
    }

    /// Marks the disc of `radius` m around `centre` (odometry frame) lethal, and keeps it so:
    /// the beams of later scans do not clear it (they pass over what they cannot see), and it
    /// comes back when the map rolls over it again. Every cell whose centre lies in the disc,
    /// and the cell holding the centre, is occupied. Does nothing for an unusable disc.
    pub fn mark_lethal_disc(&mut self, centre: [f64; 2], radius: f64) {
        let usable = centre
            .iter()
            .all(|c| c.is_finite() && c.abs() <= MAX_COORD_M)
            && radius.is_finite()
            && radius >= 0.0
            && radius <= 100.0 * self.cell.max(0.01);
        if !usable {
            return;
        }
        if self.pinned.len() >= PINNED_MAX {
            self.pinned.remove(0);
        }
        self.pinned.push((centre, radius));
        self.epoch += 1;
        self.write_disc(centre, radius);
    }

    /// The lethal discs held (centre, radius), oldest first.
    pub fn pinned(&self) -> &[([f64; 2], f64)] {
        &self.pinned
    }

    /// Writes the held discs into the cells again (after beams or a roll).
    fn repin(&mut self) {
        for k in 0..self.pinned.len() {
            let (c, r) = self.pinned[k];
            self.write_disc(c, r);
        }
    }

    fn write_disc(&mut self, centre: [f64; 2], radius: f64) {
        let Some((cx, cy)) = self.index_of(centre[0], centre[1]) else {
            return;
        };
        let span = (radius / self.cell).ceil() as i64 + 1;
        for gy in cy - span..=cy + span {
            for gx in cx - span..=cx + span {
                let c = self.centre(gx, gy);
                let inside = (c[0] - centre[0]).hypot(c[1] - centre[1]) <= radius;
                if (inside || (gx, gy) == (cx, cy)) && self.contains(gx, gy) {
                    let (sx, sy) = self.slot_xy(gx, gy);
                    self.write(sx, sy, L_MAX);
                }
            }
        }
    }

    #[inline]
    fn add(&mut self, gx: i64, gy: i64, delta: i8) {
        if self.contains(gx, gy) {
            let (sx, sy) = self.slot_xy(gx, gy);
            let v = self.cells[sy * self.n + sx];
            self.write(sx, sy, v.saturating_add(delta).clamp(L_MIN, L_MAX));
        }
    }

    /// Rolls the window so that the cell holding (x, y) is its centre cell. The rows and
    /// columns that leave are forgotten (they become unknown); every other cell keeps its
    /// value. Does nothing for an unusable point.
    pub fn recentre(&mut self, x: f64, y: f64) {
        let Some((cx, cy)) = self.index_of(x, y) else {
            return;
        };
        let half = (self.n / 2) as i64;
        let (nx, ny) = (cx - half, cy - half);
        let (ox, oy) = self.origin;
        if (nx, ny) == (ox, oy) {
            return;
        }
        self.epoch += 1;
        let n = self.n as i64;
        if (nx - ox).abs() >= n || (ny - oy).abs() >= n {
            self.cells.fill(0);
            self.off_clamp.fill((BLOCK * BLOCK) as u16);
            self.occ_stamp.fill(self.epoch);
            self.state_stamp.fill(self.epoch);
            self.origin = (nx, ny);
            self.repin();
            return;
        }
        // Columns entering: clear their slots (the slots of the columns leaving).
        let (x_from, x_to) = if nx > ox { (ox + n, nx + n) } else { (nx, ox) };
        for gx in x_from..x_to {
            let col = gx.rem_euclid(n) as usize;
            for row in 0..self.n {
                self.write(col, row, 0);
            }
        }
        let (y_from, y_to) = if ny > oy { (oy + n, ny + n) } else { (ny, oy) };
        for gy in y_from..y_to {
            let row = gy.rem_euclid(n) as usize;
            for col in 0..self.n {
                self.write(col, row, 0);
            }
        }
        self.origin = (nx, ny);
        self.repin();
    }

    /// Takes one beam from `from` along unit direction `dir`: the cells it passes through
    /// before `range` lose [`L_MISS`], and with `hit` the cell at `range` gains [`L_HIT`].
    /// The last cell before the hit is not cleared when the beam enters it less than a cell
    /// short of the hit: range noise and the beam's width would otherwise wear off the
    /// front of every obstacle.
    pub fn beam(&mut self, from: [f64; 2], dir: [f64; 2], range: f64, hit: bool) {
        self.walk(from, dir, range, hit, 0.0);
    }

    /// [`beam`](Self::beam), told that every cell within `free` m of `from` along `dir` is at
    /// the free clamp ([`free_sectors`](Self::free_sectors)): a miss leaves such a cell as it is, so the
    /// walk crosses that stretch without looking at its cells. It still adds up the same
    /// distances to the cell edges, one axis at a time: the walk crosses the edges in the
    /// order of their distances, so the edges nearer than the stretch's end are exactly the
    /// ones it would have crossed by then, and it goes on from there as the cell-by-cell
    /// walk would.
    fn walk(&mut self, from: [f64; 2], dir: [f64; 2], range: f64, hit: bool, free: f64) {
        let Some((mut gx, mut gy)) = self.index_of(from[0], from[1]) else {
            return;
        };
        if !(range.is_finite() && range > 0.0 && dir[0].is_finite() && dir[1].is_finite()) {
            return;
        }
        self.epoch += 1;
        let cell = self.cell;
        // Amanatides–Woo traversal: t is the distance along the beam.
        let step_x: i64 = if dir[0] >= 0.0 { 1 } else { -1 };
        let step_y: i64 = if dir[1] >= 0.0 { 1 } else { -1 };
        let next_edge = |g: i64, step: i64| (g + i64::from(step > 0)) as f64 * cell;
        let inv = |d: f64| {
            if d.abs() > 1e-12 {
                1.0 / d.abs()
            } else {
                f64::INFINITY
            }
        };
        let (dtx, dty) = (cell * inv(dir[0]), cell * inv(dir[1]));
        let mut tx = (next_edge(gx, step_x) - from[0]).abs() * inv(dir[0]);
        let mut ty = (next_edge(gy, step_y) - from[1]).abs() * inv(dir[1]);
        let clear_until = if hit { range - cell } else { range };
        let mut t_enter = 0.0;
        // A bound on the cells a beam can cross, whatever the floats do.
        let max_steps = 2 * (range / cell) as usize + 4;
        let mut steps = 0;
        let skip_to = free.min(clear_until);
        if skip_to > 0.0 {
            // The edges nearer than `skip_to` along each axis, and the last one of each.
            let (mut nx, mut last_x, mut x) = (0usize, 0.0, tx);
            while x < skip_to && nx <= max_steps {
                last_x = x;
                x += dtx;
                nx += 1;
            }
            let (mut ny, mut last_y, mut y) = (0usize, 0.0, ty);
            while y < skip_to && ny <= max_steps {
                last_y = y;
                y += dty;
                ny += 1;
            }
            if nx + ny <= max_steps && nx + ny > 0 {
                (tx, ty) = (x, y);
                gx += nx as i64 * step_x;
                gy += ny as i64 * step_y;
                t_enter = f64::max(last_x, last_y);
                steps = nx + ny;
            }
        }
        // The storage slot follows the cell by whole steps, wrapping round the torus, so
        // the walk does no division per cell (`slot` takes two).
        let n = self.n as i64;
        let (mut sx, mut sy) = (gx.rem_euclid(n), gy.rem_euclid(n));
        for _ in steps..max_steps {
            if t_enter >= range {
                break;
            }
            if t_enter < clear_until && self.contains(gx, gy) {
                let v = self.cells[(sy * n + sx) as usize];
                if v <= 0 || self.passes_centre(gx, gy, from, dir) {
                    self.write(
                        sx as usize,
                        sy as usize,
                        v.saturating_add(L_MISS).clamp(L_MIN, L_MAX),
                    );
                }
            }
            if tx < ty {
                t_enter = tx;
                tx += dtx;
                gx += step_x;
                sx = wrap_step(sx + step_x, n);
            } else {
                t_enter = ty;
                ty += dty;
                gy += step_y;
                sy = wrap_step(sy + step_y, n);
            }
            if !self.contains(gx, gy) {
                return;
            }
        }
        if hit {
            let end = [from[0] + dir[0] * range, from[1] + dir[1] * range];
            if let Some((hx, hy)) = self.index_of(end[0], end[1]) {
                self.add(hx, hy, L_HIT);
            }
        }
    }

    /// Whether a beam from `from` along `dir` (unit) passes through the middle of cell
    /// (`gx`, `gy`). A beam sees through a free or unknown cell; through a cell with any
    /// evidence of an echo only when it passes its middle: beams that graze a wall at a
    /// shallow angle clip the corners of its cells on their way to a hit farther along, and
    /// counting those as misses wore holes into thin walls, which plans then ran through.
    fn passes_centre(&self, gx: i64, gy: i64, from: [f64; 2], dir: [f64; 2]) -> bool {
        let c = [
            (gx as f64 + 0.5) * self.cell - from[0],
            (gy as f64 + 0.5) * self.cell - from[1],
        ];
        (c[0] * dir[1] - c[1] * dir[0]).abs() < OCCUPIED_MISS_FRACTION * self.cell
    }

    /// How far from `at` every cell is at the free clamp [`L_MIN`], m, per sector of
    /// directions ([`sector_of`]), up to about `limit`: the distance to the nearest block of
    /// [`BLOCK`]² cells in that sector that holds a cell off the clamp or lies partly outside
    /// the window (outside, cells are unknown). Each block counts as grown by
    /// [`FREE_MARGIN_M`], far more than the rounding of a walk's distances, so a walk that
    /// passes a block's corner in one sector sees the block in it too. Found ring by ring of
    /// blocks around `at`, so it reads only the blocks nearer than the answers. All 0 where
    /// the map keeps no counts.
    pub fn free_sectors(&self, at: [f64; 2], limit: f64) -> [f64; SECTORS] {
        let mut free = [0.0; SECTORS];
        let Some((cx, cy)) = self.index_of(at[0], at[1]) else {
            return free;
        };
        if self.off_clamp.is_empty() || limit.is_nan() || limit <= 0.0 {
            return free;
        }
        let b = BLOCK as i64;
        let side = self.cell * BLOCK as f64;
        let nb = (self.n / BLOCK) as i64;
        let (ox, oy) = self.origin;
        let n = self.n as i64;
        let (bx, by) = (cx.div_euclid(b), cy.div_euclid(b));
        let off = |gx: i64, gy: i64| {
            let inside =
                gx * b >= ox && (gx + 1) * b <= ox + n && gy * b >= oy && (gy + 1) * b <= oy + n;
            !inside || self.off_clamp[(gy.rem_euclid(nb) * nb + gx.rem_euclid(nb)) as usize] > 0
        };
        free = [limit + side; SECTORS];
        let mut farthest = limit + side;
        for k in 0i64.. {
            // Every block of ring k is at least (k - 1) block sides away.
            if (k - 1) as f64 * side - FREE_MARGIN_M >= farthest {
                break;
            }
            if k > RINGS {
                let closed = (k - 1) as f64 * side - FREE_MARGIN_M;
                free.iter_mut().for_each(|f| *f = f.min(closed));
                break;
            }
            for gy in by - k..=by + k {
                let edge = gy == by - k || gy == by + k;
                let mut gx = bx - k;
                while gx <= bx + k {
                    if off(gx, gy) {
                        let w = 2 * RINGS + 1;
                        let k = (gy - by + RINGS) * w + gx - bx + RINGS;
                        Shade::cast(self.shades[k as usize], &mut free);
                    }
                    gx += if edge || k == 0 { 1 } else { 2 * k };
                }
            }
            farthest = free.iter().copied().fold(0.0, f64::max);
        }
        free
    }

    /// Takes a scan taken from the laser at `laser` (odometry frame) with the scanner's
    /// zero direction at `heading` rad. Beams with an echo clear up to it and mark it; beams
    /// without one clear up to the device's maximum range (capped at `clear_max`); a masked
    /// beam (the scanner's own mount) does neither, since nothing is known along it.
    pub fn take_scan(&mut self, scan: &Scan, laser: [f64; 2], heading: f64, clear_max: f64) {
        let max_range = scan.max_range.0;
        let range_known = max_range.is_finite() && max_range > 0.0;
        let no_echo_range = if range_known {
            max_range.min(clear_max)
        } else {
            0.0
        };
        let mut free = self.free_sectors(laser, no_echo_range.max(clear_max));
        // Where the scanner sees little open ground, the skips do not pay for their
        // bookkeeping.
        let skips = free.iter().any(|&f| f > SKIP_WORTH_M);
        for i in 0..scan.ranges_m.len() {
            let a = heading + scan.angle(i).0;
            if !a.is_finite() || scan.is_masked(i) {
                continue;
            }
            let dir = [a.cos(), a.sin()];
            let sector = sector_of(dir[0], dir[1]);
            let open = if skips { free[sector] } else { 0.0 };
            // An echo beyond the device's own range is not believed: it counts as none.
            let hit = scan
                .hit(i)
                .map(|r| r.0)
                .filter(|&r| r <= clear_max && !(range_known && r > max_range));
            match hit {
                Some(r) => {
                    self.walk(laser, dir, r, true, open);
                    // The echo's cell left the clamp, as the next beams must know. Its
                    // points lie within 1.5 cells of the echo, r away: from 40 cells on,
                    // they are seen within 0.04 rad of the beam, less than a sector's
                    // width (at least 1/16 rad), and none is nearer than r - 2 cells. Where
                    // the beam's sector and the two beside it are no farther, nothing changes.
                    let beside = [
                        (sector + SECTORS - 1) % SECTORS,
                        sector,
                        (sector + 1) % SECTORS,
                    ];
                    let known = r >= 40.0 * self.cell
                        && beside.iter().all(|&s| free[s] <= r - 2.0 * self.cell);
                    if skips && !known {
                        let end = [laser[0] + dir[0] * r, laser[1] + dir[1] * r];
                        if let Some((hx, hy)) = self.index_of(end[0], end[1]) {
                            let (x0, y0) = (
                                hx as f64 * self.cell - laser[0],
                                hy as f64 * self.cell - laser[1],
                            );
                            let shade = Shade::of([x0, x0 + self.cell], [y0, y0 + self.cell]);
                            Shade::cast(shade, &mut free);
                        }
                    }
                }
                None if no_echo_range > 0.0 => self.walk(laser, dir, no_echo_range, false, open),
                None => {}
            }
        }
        self.repin();
    }

    /// Copies the log-odds of the cells `gx0 .. gx0 + out.len()` of row `gy` into `out`
    /// (0 outside the window), without a division per cell.
    pub fn read_row(&self, gy: i64, gx0: i64, out: &mut [i8]) {
        out.fill(0);
        let (ox, oy) = self.origin;
        let n = self.n as i64;
        if gy < oy || gy >= oy + n {
            return;
        }
        let row = (gy.rem_euclid(n) as usize) * self.n;
        let from = gx0.max(ox);
        let to = (gx0 + out.len() as i64).min(ox + n);
        if from >= to {
            return;
        }
        // At most two slices of the storage row: up to its end, then from its start.
        let cells = &self.cells[row..row + self.n];
        let dst = &mut out[(from - gx0) as usize..(to - gx0) as usize];
        let col = from.rem_euclid(n) as usize;
        let first = dst.len().min(self.n - col);
        let (a, b) = dst.split_at_mut(first);
        a.copy_from_slice(&cells[col..col + first]);
        b.copy_from_slice(&cells[..b.len()]);
    }

    /// The map as a display image (see [`scout_types::plan::MapImage`] for the encoding).
    pub fn image(&self) -> scout_types::plan::MapImage {
        let mut cells = Vec::with_capacity(self.n * self.n);
        let (ox, oy) = self.origin;
        let n = self.n as i64;
        // Row by row through the torus, each row as its two slices (the window's left edge
        // lies at storage column ox mod n): no division per cell, and a 256-entry table
        // instead of the grey formula.
        let table: Vec<u8> = (i8::MIN..=i8::MAX).map(grey).collect();
        let split = ox.rem_euclid(n) as usize;
        for row in 0..n {
            let start = ((oy + row).rem_euclid(n) as usize) * self.n;
            let storage = &self.cells[start..start + self.n];
            for &l in storage[split..].iter().chain(&storage[..split]) {
                cells.push(table[(i16::from(l) - i16::from(i8::MIN)) as usize]);
            }
        }
        scout_types::plan::MapImage {
            width: self.n as u32,
            height: self.n as u32,
            cell_m: self.cell,
            origin: [ox as f64 * self.cell, oy as f64 * self.cell],
            cells,
        }
    }
}

/// Log-odds to the display byte: L_MIN → 0, 0 → 128, L_MAX → 255, linear on each side.
fn grey(l: i8) -> u8 {
    let l = i32::from(l);
    let v = if l < 0 {
        128 + l * 128 / -i32::from(L_MIN)
    } else {
        128 + l * 127 / i32::from(L_MAX)
    };
    v.clamp(0, 255) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map() -> LocalMap {
        LocalMap::new(0.05, 200)
    }

    #[test]
    fn a_beam_clears_the_cells_it_crosses_and_marks_its_hit() {
        let mut m = map();
        m.beam([0.01, 0.01], [1.0, 0.0], 2.0, true);
        for k in 0..38 {
            let x = 0.025 + k as f64 * 0.05;
            assert_eq!(m.state_at(x, 0.01), CellState::Free, "cell at {x}");
        }
        assert_eq!(m.state_at(2.01, 0.01), CellState::Occupied);
        assert_eq!(m.state_at(2.2, 0.01), CellState::Unknown);
        assert_eq!(m.state_at(1.0, 0.2), CellState::Unknown);
    }

    #[test]
    fn a_diagonal_beam_clears_every_point_it_passes() {
        let mut m = map();
        let d = std::f64::consts::FRAC_1_SQRT_2;
        let from = [0.013, 0.002];
        m.beam(from, [d, d], 2.0, false);
        for k in 0..40 {
            let t = k as f64 * 0.05;
            assert_eq!(
                m.state_at(from[0] + t * d, from[1] + t * d),
                CellState::Free
            );
        }
    }

    #[test]
    fn a_hit_stays_under_grazing_beams() {
        let mut m = map();
        // Beams that pass through the hit's cell (x 1.50–1.55, y 0–0.05) to hits farther on.
        let a: f64 = 0.0296;
        for _ in 0..20 {
            m.beam([0.0, 0.01], [1.0, 0.0], 1.52, true);
            m.beam([0.0, 0.0], [a.cos(), a.sin()], 3.0, true);
            m.beam([0.0, 0.002], [1.0, 0.0], 3.0, true);
        }
        assert_eq!(m.state_at(1.52, 0.01), CellState::Occupied);
    }

    #[test]
    fn read_row_wraps_like_the_torus() {
        let mut m = LocalMap::new(0.1, 10);
        m.recentre(0.33, 0.0);
        m.set_at(0.15, 0.05, CellState::Occupied);
        m.set_at(0.55, 0.05, CellState::Free);
        let mut row = [0i8; 14];
        let (ox, _) = m.origin();
        m.read_row(0, ox - 2, &mut row);
        for (k, &v) in row.iter().enumerate() {
            let gx = ox - 2 + k as i64;
            assert_eq!(v, m.log_odds(gx, 0), "column {gx}");
        }
        assert_eq!(m.log_odds(1, 0), L_MAX);
        assert_eq!(m.log_odds(5, 0), L_MIN);
    }

    #[test]
    fn recentring_keeps_the_cells_still_inside() {
        let mut m = map();
        m.set_at(1.0, 1.0, CellState::Occupied);
        m.set_at(-4.9, 0.0, CellState::Occupied);
        m.recentre(3.0, 2.0);
        assert_eq!(m.state_at(1.0, 1.0), CellState::Occupied);
        // Left behind: x −4.9 is more than 5 m from x 3.
        assert_eq!(m.state_at(-4.9, 0.0), CellState::Unknown);
        m.recentre(0.0, 0.0);
        assert_eq!(m.state_at(1.0, 1.0), CellState::Occupied);
        assert_eq!(
            m.state_at(-4.9, 0.0),
            CellState::Unknown,
            "forgotten, not restored"
        );
        m.recentre(1.0e5, -1.0e5);
        assert_eq!(m.state_at(1.0, 1.0), CellState::Unknown);
    }

    #[test]
    fn image_encodes_unknown_as_mid_grey() {
        let mut m = LocalMap::new(0.1, 10);
        m.set_at(0.05, 0.05, CellState::Occupied);
        m.set_at(-0.05, 0.05, CellState::Free);
        let img = m.image();
        assert_eq!(img.cells.len(), 100);
        assert_eq!(img.origin, [-0.5, -0.5]);
        assert_eq!(img.cells[5 * 10 + 5], 255);
        assert_eq!(img.cells[5 * 10 + 4], 0);
        assert_eq!(img.cells[0], scout_types::plan::MapImage::UNKNOWN);
    }

    #[test]
    fn image_reads_across_the_torus_as_cell_by_cell() {
        let mut m = LocalMap::new(0.1, 10);
        for (i, (x, y)) in [(0.05, 0.05), (0.35, -0.25), (-0.45, 0.45)]
            .into_iter()
            .enumerate()
        {
            m.set_at(
                x,
                y,
                if i == 1 {
                    CellState::Free
                } else {
                    CellState::Occupied
                },
            );
        }
        // Moved by an odd number of cells both ways: the window's edges lie mid-storage.
        m.recentre(0.33, -0.27);
        m.set_at(0.75, -0.65, CellState::Occupied);
        let img = m.image();
        let (ox, oy) = m.origin();
        for row in 0..10i64 {
            for col in 0..10i64 {
                let want = grey(m.log_odds(ox + col, oy + row));
                assert_eq!(img.cells[(row * 10 + col) as usize], want, "({col}, {row})");
            }
        }
        assert!(img.cells.contains(&255) && img.cells.contains(&0));
    }

    #[test]
    fn a_lethal_disc_stays_under_beams_and_comes_back_after_a_roll() {
        let mut m = map();
        let cell = m.cell();
        m.mark_lethal_disc([1.0, 0.0], 0.25);
        assert_eq!(m.state_at(1.0, 0.0), CellState::Occupied);
        assert_eq!(m.state_at(1.2, 0.0), CellState::Occupied);
        assert_eq!(m.state_at(1.0, 0.5), CellState::Unknown);
        // Twenty scans' worth of beams straight through it (the scanner looks over it).
        for _ in 0..20 {
            m.beam([0.0, 0.0], [1.0, 0.0], 3.0, false);
            m.repin();
        }
        assert_eq!(m.state_at(1.0, 0.0), CellState::Occupied);
        assert_eq!(
            m.state_at(2.0, 0.0),
            CellState::Free,
            "the beams clear beyond it"
        );
        // Rolled away until it left the map, and back: it is there again.
        let far = m.side() as f64 * cell * 2.0;
        m.recentre(far, 0.0);
        assert_eq!(
            m.state_at(1.0, 0.0),
            CellState::Unknown,
            "outside the window"
        );
        m.recentre(0.0, 0.0);
        assert_eq!(m.state_at(1.0, 0.0), CellState::Occupied);
        assert_eq!(m.pinned().len(), 1);
        // Unusable discs are refused.
        m.mark_lethal_disc([f64::NAN, 0.0], 0.2);
        m.mark_lethal_disc([0.0, 0.0], f64::INFINITY);
        m.mark_lethal_disc([0.0, 0.0], -1.0);
        assert_eq!(m.pinned().len(), 1);
        // Bounded.
        for k in 0..(PINNED_MAX + 5) {
            m.mark_lethal_disc([k as f64 * 0.1, 1.0], 0.1);
        }
        assert_eq!(m.pinned().len(), PINNED_MAX);
    }

    /// [`LocalMap::take_scan`] on the cell-by-cell walk.
    fn take_scan_cell_by_cell(
        m: &mut LocalMap,
        scan: &Scan,
        laser: [f64; 2],
        heading: f64,
        clear_max: f64,
    ) {
        let max_range = scan.max_range.0;
        for i in 0..scan.ranges_m.len() {
            let a = heading + scan.angle(i).0;
            let dir = [a.cos(), a.sin()];
            match scan
                .hit(i)
                .map(|r| r.0)
                .filter(|&r| r <= clear_max && r <= max_range)
            {
                Some(r) => m.beam(laser, dir, r, true),
                None => m.beam(laser, dir, max_range.min(clear_max), false),
            }
        }
        m.repin();
    }

    fn xorshift(mut state: u64) -> impl FnMut() -> f64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Along every direction, everything nearer than its sector's free distance is at the
    /// clamp.
    fn assert_free_sectors_hold(m: &LocalMap, at: [f64; 2]) {
        let free = m.free_sectors(at, 5.0);
        for (s, &r) in free.iter().enumerate() {
            for j in 0..8 {
                let p = (s as f64 + (j as f64 + 0.5) / 8.0) / (SECTORS / 4) as f64;
                let (x, y) = match p as usize {
                    0 => (1.0 - p, p),
                    1 => (1.0 - p, 2.0 - p),
                    2 => (p - 3.0, 2.0 - p),
                    _ => (p - 3.0, p - 4.0),
                };
                assert_eq!(sector_of(x, y), s);
                let len = x.hypot(y);
                let mut t = 0.0;
                while t < r {
                    let q = [at[0] + t * x / len, at[1] + t * y / len];
                    let (gx, gy) = m.index_of(q[0], q[1]).unwrap_or_default();
                    assert!(
                        m.contains(gx, gy) && m.log_odds(gx, gy) == L_MIN,
                        "sector {s}: cell ({gx}, {gy}) at {t} m, inside {r} m"
                    );
                    t += 0.004;
                }
            }
        }
    }

    #[test]
    fn scans_walk_as_cell_by_cell_bit_for_bit() {
        // Maps whose side is and is not a whole number of blocks, small enough for beams to
        // cross the torus' seams and leave the window, and BARN-size; a robot driving
        // through open ground with a few obstacles, scans with and without echoes.
        let mut rand = xorshift(0x9e37_79b9_7f4a_7c15);
        let mut skipped = 0;
        for (round, side) in [64usize, 68, 400, 96, 400, 64].into_iter().enumerate() {
            let mut fast = LocalMap::new(0.05, side);
            let extent = side as f64 * 0.05;
            for _ in 0..side / 40 {
                let (x, y) = ((rand() - 0.5) * extent, (rand() - 0.5) * extent);
                let state = if rand() < 0.7 {
                    CellState::Occupied
                } else {
                    CellState::Unknown
                };
                fast.set_at(x, y, state);
            }
            let mut slow = fast.clone();
            let mut pose = [rand() * 0.05, rand() * 0.05, rand() * 6.0];
            for k in 0..120 {
                // Open ground most of the time, now and then echoes from everywhere.
                let echo = if k % 4 == 0 { rand() } else { rand() * 0.05 };
                let ranges: Vec<f32> = (0..271)
                    .map(|_| {
                        if rand() < echo {
                            (0.1 + rand() * 4.2) as f32
                        } else {
                            0.0
                        }
                    })
                    .collect();
                let scan = Scan {
                    stamp: scout_types::Stamp::now(),
                    angle_min: scout_types::Radians::from_deg(-135.0),
                    angle_step: scout_types::Radians::from_deg(1.0),
                    ranges_m: ranges,
                    masked: Vec::new(),
                    max_range: scout_types::Meters(4.0),
                    device: Default::default(),
                };
                let mut laser = [
                    pose[0] + 0.12 * pose[2].cos(),
                    pose[1] + 0.12 * pose[2].sin(),
                ];
                if k % 9 == 0 {
                    // On a corner or the middle of a cell's side: ties between the steps.
                    laser = laser.map(|v| (v / 0.025).round() * 0.025);
                }
                let clear_max = if round % 2 == 0 {
                    4.5
                } else {
                    0.5 * extent - 0.1
                };
                for m in [&mut fast, &mut slow] {
                    m.recentre(pose[0], pose[1]);
                }
                if fast.free_sectors(laser, clear_max).iter().any(|&f| f > 1.0) {
                    skipped += 1;
                }
                assert_free_sectors_hold(&fast, laser);
                fast.take_scan(&scan, laser, pose[2], clear_max);
                take_scan_cell_by_cell(&mut slow, &scan, laser, pose[2], clear_max);
                assert_eq!(fast.epoch, slow.epoch);
                assert!(fast.cells == slow.cells, "side {side}, scan {k}");
                assert!(fast.state_stamp == slow.state_stamp && fast.occ_stamp == slow.occ_stamp);
                assert_eq!(fast.off_clamp, slow.off_clamp);
                pose[0] += 0.04 * pose[2].cos() + (rand() - 0.5) * 0.01;
                pose[1] += 0.04 * pose[2].sin() + (rand() - 0.5) * 0.01;
                pose[2] += (rand() - 0.5) * 0.1;
            }
        }
        assert!(skipped > 100, "the walk skipped on {skipped} scans");
    }

    #[test]
    fn the_block_counts_follow_every_write() {
        let mut m = LocalMap::new(0.05, 80);
        let mut rand = xorshift(7);
        for k in 0..3000 {
            let (x, y) = ((rand() - 0.5) * 5.0, (rand() - 0.5) * 5.0);
            match k % 5 {
                0 => m.set_at(x, y, CellState::Occupied),
                1 => m.recentre(x * 0.5, y * 0.5),
                2 => m.mark_lethal_disc([x, y], 0.1),
                _ => m.beam(
                    [x * 0.3, y * 0.3],
                    [rand().cos(), rand().sin()],
                    3.0,
                    k % 2 == 0,
                ),
            }
        }
        for _ in 0..3 {
            m.recentre(100.0, 0.0);
            m.recentre(100.2, 0.3);
        }
        let nb = m.n / BLOCK;
        for b in 0..nb * nb {
            let (bx, by) = (b % nb * BLOCK, b / nb * BLOCK);
            let off = (0..BLOCK * BLOCK)
                .filter(|i| m.cells[(by + i / BLOCK) * m.n + bx + i % BLOCK] != L_MIN)
                .count();
            assert_eq!(usize::from(m.off_clamp[b]), off, "block {b}");
        }
    }

    #[test]
    fn unusable_points_change_nothing() {
        let mut m = map();
        m.beam([f64::NAN, 0.0], [1.0, 0.0], 1.0, true);
        m.beam([0.0, 0.0], [f64::NAN, 0.0], 1.0, true);
        m.beam([0.0, 0.0], [1.0, 0.0], f64::INFINITY, true);
        m.recentre(f64::INFINITY, 0.0);
        assert!(m.cells.iter().all(|&c| c == 0));
    }
}
