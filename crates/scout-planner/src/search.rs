//! A* over the cost grid, from the robot's cell to the goal or out of the window toward it.
//!
//! Moves go to the 8 neighbours; a move costs its length times the mean cost per metre of
//! the two cells. A diagonal move needs both cells beside it free of lethal cost, so a path
//! never cuts a corner of the inflated obstacles. The heuristic is the straight distance to
//! the goal (free ground costs 1 per metre, so it never overestimates). The goal is reached
//! at its own cell or, since it usually lies beyond the window, at any border cell: leaving
//! there costs the straight distance from that cell to the goal, which is exactly the
//! heuristic, so the first goal or border cell taken from the queue ends an optimal search.
//!
//! A robot whose own cell is lethal (it stands closer to an obstacle than the inflation
//! radius) may still leave: from a lethal cell, a move to a neighbour strictly farther from
//! the obstacles is allowed at [`ESCAPE_COST`] per metre. Only a robot wedged where every
//! neighbour is closer gets no path.
//!
//! With line tracking (`mission.track = "line"`) a move also pays a [`LineCost`] per metre
//! that grows with the cell's distance from the leg's line, so that the cheapest path keeps
//! to the line, goes round an obstacle on it by the side nearer the line, and comes back to
//! it after; the added cost is never negative, so the heuristic stays admissible.
//!
//! The buffers are sized once; a generation counter marks what this search has touched, so
//! nothing is cleared or allocated per search.

use crate::costmap::CostGrid;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Cost per metre of a move that leaves a lethal start region.
pub const ESCAPE_COST: f32 = 10.0;

/// The pull toward the line: extra cost per metre for each metre of distance from it.
pub const LINE_PULL: f64 = 0.3;
/// Beyond `mission.max_xtrack_m` from the line, the extra cost per metre grows this much
/// faster for each metre farther.
pub const LINE_STEEP: f64 = 0.5;
/// The most a cell's distance from the line adds per metre: at most what free ground costs,
/// well below the soft band's `soft_cost` (3), so the line never buys a path closer to an
/// obstacle than it would go without it; pulled harder, the path squeezed through gaps near
/// the line and the robot was caught in them (BARN trap worlds, docs/benchmarks.md
/// "Missions"). A bounded cost also keeps the search small: the heuristic knows nothing of
/// the line, and every cost added to it widens the search.
pub const LINE_CAP: f64 = 1.0;

/// The extra cost per metre of a cell by its distance from the leg's line, in the odometry
/// frame: `LINE_PULL · d` plus `LINE_STEEP · (d − band)` beyond the band
/// (`mission.max_xtrack_m`), at most [`LINE_CAP`]; `d` is the distance from the segment
/// between the leg's start and its waypoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineCost {
    from: [f64; 2],
    /// Unit vector along the line and its length, m.
    unit: [f64; 2],
    len: f64,
    band_m: f64,
}

impl LineCost {
    /// The cost of the line `[from, to]` with a free band of `band_m` (a negative or NaN
    /// band counts as 0). `None` for a line that is not finite.
    pub fn new([from, to]: [[f64; 2]; 2], band_m: f64) -> Option<Self> {
        if !(from.iter().chain(&to).all(|v| v.is_finite())) {
            return None;
        }
        let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
        let len = dx.hypot(dy);
        let unit = if len > 1e-9 {
            [dx / len, dy / len]
        } else {
            [0.0, 0.0]
        };
        Some(Self {
            from,
            unit,
            len,
            band_m: if band_m > 0.0 { band_m } else { 0.0 },
        })
    }

    /// The distance of `p` from the segment, m.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        let (rx, ry) = (p[0] - self.from[0], p[1] - self.from[1]);
        let t = (rx * self.unit[0] + ry * self.unit[1]).clamp(0.0, self.len);
        (rx - t * self.unit[0]).hypot(ry - t * self.unit[1])
    }

    /// The extra cost per metre at `p` (≥ 0).
    pub fn per_m(&self, p: [f64; 2]) -> f32 {
        let d = self.distance(p);
        let extra = LINE_PULL * d + LINE_STEEP * (d - self.band_m).max(0.0);
        extra.min(LINE_CAP) as f32
    }
}

/// How a search ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// The goal's cell or a border cell was reached: the path ends at window cell `end`,
    /// and `cost` includes the straight distance from there to the goal.
    Found { end: usize, cost: f64 },
    /// Every reachable cell was searched: nothing leads to the goal or the border.
    Enclosed { searched: usize },
    /// The start is lethal and no neighbour is farther from the obstacles.
    Wedged,
    /// The expansion budget ran out first.
    Budget { searched: usize },
}

/// The reusable state of the search.
#[derive(Debug, Clone)]
pub struct Search {
    n: usize,
    g: Vec<f32>,
    parent: Vec<u32>,
    /// `seen[i] == generation`: `g[i]` and `parent[i]` are this search's.
    seen: Vec<u32>,
    /// `closed[i] == generation`: expanded in this search.
    closed: Vec<u32>,
    generation: u32,
    /// Keyed `f << 32 | cell`: the order of `(f, cell)` pairs, compared as one integer.
    heap: BinaryHeap<Reverse<u64>>,
    /// Cells expanded by the last search.
    pub expanded: usize,
}

const NEIGHBOURS: [(i64, i64, f32); 8] = [
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 1, std::f32::consts::SQRT_2),
    (1, -1, std::f32::consts::SQRT_2),
    (-1, 1, std::f32::consts::SQRT_2),
    (-1, -1, std::f32::consts::SQRT_2),
];

/// The heap entry of cell `i` at a non-negative `f`: sorts by `f`, then by cell.
#[inline]
fn entry(f: f32, i: usize) -> Reverse<u64> {
    Reverse((u64::from(f.max(0.0).to_bits()) << 32) | i as u64)
}

impl Search {
    /// Buffers for an `n × n` grid.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            g: vec![0.0; n * n],
            parent: vec![0; n * n],
            seen: vec![0; n * n],
            closed: vec![0; n * n],
            generation: 0,
            heap: BinaryHeap::with_capacity(4 * n),
            expanded: 0,
        }
    }

    /// The parent of window cell `i` in the last search (itself for the start).
    pub fn parent(&self, i: usize) -> usize {
        self.parent[i] as usize
    }

    /// Searches from window cell `start` toward `goal` (continuous window coordinates, may
    /// lie outside the window), expanding at most `budget` cells. A cell within `goal_tol`
    /// cells of the goal counts as the goal; a border cell is a way out only where `exit_ok`
    /// says so. Moves into a cell marked in `prefer` cost
    /// `factor` times as much (the route the robot is on; the heuristic may then overestimate
    /// by up to 1/factor, which only costs optimality by as much). With a `line`, each move
    /// also pays its [`LineCost`] (the mean of its two cells'), discounted on the route like
    /// the rest: the route's hysteresis holds as without a line.
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &mut self,
        grid: &CostGrid,
        start: (usize, usize),
        (goal, goal_tol): ((f64, f64), f64),
        budget: usize,
        (prefer, factor): (&[bool], f32),
        line: Option<&LineCost>,
        exit_ok: impl Fn(usize, usize) -> bool,
    ) -> Outcome {
        let n = self.n;
        debug_assert_eq!(grid.side(), n);
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            // Wrapped: old marks could look current.
            self.seen.fill(0);
            self.closed.fill(0);
            self.generation = 1;
        }
        let generation = self.generation;
        self.heap.clear();
        self.expanded = 0;
        let cell = grid.cell() as f32;
        let (gx, gy) = (goal.0 as f32, goal.1 as f32);
        let h = |x: usize, y: usize| {
            let (dx, dy) = (x as f32 + 0.5 - gx, y as f32 + 0.5 - gy);
            (dx * dx + dy * dy).sqrt() * cell
        };
        let tol = goal_tol as f32 * cell;
        let s = start.1 * n + start.0;
        self.g[s] = 0.0;
        self.parent[s] = s as u32;
        self.seen[s] = generation;
        self.heap.push(entry(h(start.0, start.1), s));
        let mut escape_moves = 0usize;
        while let Some(Reverse(e)) = self.heap.pop() {
            let i = (e & u64::from(u32::MAX)) as usize;
            if self.closed[i] == generation {
                continue;
            }
            self.closed[i] = generation;
            let (x, y) = (i % n, i / n);
            let hi = h(x, y);
            let gi = self.g[i];
            let border = x == 0 || y == 0 || x == n - 1 || y == n - 1;
            if border && hi > tol && !exit_ok(x, y) {
                // The map knows a wall just beyond: no way out here.
                continue;
            }
            if hi <= tol || border {
                return Outcome::Found {
                    end: i,
                    cost: f64::from(gi + hi),
                };
            }
            self.expanded += 1;
            if self.expanded > budget {
                return Outcome::Budget {
                    searched: self.expanded - 1,
                };
            }
            let ci = grid.cost(i);
            let li = line.map_or(0.0, |l| l.per_m(grid.centre(x, y)));
            let escaping = ci.is_infinite();
            let di = grid.dist(x, y);
            for &(dx, dy, len) in &NEIGHBOURS {
                // x, y are inside the border here, so the neighbours are in the window.
                let (nx, ny) = ((x as i64 + dx) as usize, (y as i64 + dy) as usize);
                let j = ny * n + nx;
                if self.closed[j] == generation {
                    continue;
                }
                let cj = grid.cost(j);
                let step = if escaping {
                    if grid.dist(nx, ny) <= di {
                        continue;
                    }
                    if dx != 0 && dy != 0 && (grid.dist(nx, y) == 0 || grid.dist(x, ny) == 0) {
                        continue;
                    }
                    escape_moves += 1;
                    len * cell * if cj.is_infinite() { ESCAPE_COST } else { cj }
                } else {
                    if cj.is_infinite() {
                        continue;
                    }
                    if dx != 0
                        && dy != 0
                        && (grid.cost(y * n + nx).is_infinite()
                            || grid.cost(ny * n + x).is_infinite())
                    {
                        continue;
                    }
                    let lj = line.map_or(0.0, |l| l.per_m(grid.centre(nx, ny)));
                    let step = len * cell * 0.5 * (ci + cj) + len * cell * 0.5 * (li + lj);
                    if prefer.get(j).copied().unwrap_or(false) {
                        step * factor
                    } else {
                        step
                    }
                };
                let gj = gi + step;
                if self.seen[j] != generation || gj < self.g[j] {
                    self.seen[j] = generation;
                    self.g[j] = gj;
                    self.parent[j] = i as u32;
                    self.heap.push(entry(gj + h(nx, ny), j));
                }
            }
            if escaping && escape_moves == 0 && self.expanded == 1 {
                return Outcome::Wedged;
            }
        }
        Outcome::Enclosed {
            searched: self.expanded,
        }
    }
}
