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
//! The buffers are sized once; a generation counter marks what this search has touched, so
//! nothing is cleared or allocated per search.

use crate::costmap::CostGrid;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Cost per metre of a move that leaves a lethal start region.
pub const ESCAPE_COST: f32 = 10.0;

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
    /// by up to 1/factor, which only costs optimality by as much).
    pub fn run(
        &mut self,
        grid: &CostGrid,
        start: (usize, usize),
        (goal, goal_tol): ((f64, f64), f64),
        budget: usize,
        (prefer, factor): (&[bool], f32),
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
                    let step = len * cell * 0.5 * (ci + cj);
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
