//! The BARN benchmark's world layout: its constants, its grid files, and the reference path
//! of a layout.
//!
//! A BARN world is a 30 × 64 grid of 0.15 m cells over x −4.5…0 m, y 0…9.6 m; each occupied
//! cell holds a cylinder of radius 0.075 m at its centre. Side walls fill columns 0 and 29,
//! a back wall row 0, an empty entry corridor rows 1–33 (y < 5.1 m), and the obstacle
//! field rows 34–63. A run starts at (−2.25, 3.0) facing +y and has arrived
//! within 1 m of (−2.25, 13.0), 3.4 m past the field.
//!
//! The reference path is the shortest 8-connected path over cells whose centre keeps 3 cells
//! (Chebyshev) from every cylinder, as BARN's own paths do, from the start to the top row and
//! on straight to the goal. BARN's A* paths detour more (their planner's cost is not the
//! length), so ours is a lower bound of theirs and optimal times from it are strict.

use crate::geo::Datum;
use crate::geom::{Pose, Vec2, yaw_from_heading_deg};
use crate::world::{Course, Lattice, Obstacle, Origin, World, WorldError};
use std::collections::BinaryHeap;

/// Cell size of BARN grids, m.
pub const BARN_CELL: f64 = 0.15;
/// Columns (x) of a BARN grid.
pub const BARN_COLS: usize = 30;
/// Rows (y) of a BARN grid.
pub const BARN_ROWS: usize = 64;
/// x of the grid's left edge.
pub const BARN_X0: f64 = -4.5;
/// Start of a BARN run (2024+ rule), facing +y.
pub const BARN_START: Vec2 = Vec2::new(-2.25, 3.0);
/// Goal of a BARN run.
pub const BARN_GOAL: Vec2 = Vec2::new(-2.25, 13.0);

/// Centre of BARN cell (column i, row j).
pub fn barn_cell_centre(i: usize, j: usize) -> Vec2 {
    Vec2::new(
        BARN_X0 + BARN_CELL * (i as f64 + 0.5),
        BARN_CELL * (j as f64 + 0.5),
    )
}

/// First row of the obstacle field.
pub(crate) const FIELD_ROW0: usize = 34;

impl World {
    /// Parses a BARN grid file (64 lines × 30 of `#`/`.`, top line = largest y; see
    /// `docs/simulator.md` and `../shared/fixtures/barn/README.md`).
    pub fn from_barn_grid(
        text: &str,
        path: &str,
        name: &str,
        index: Option<u32>,
    ) -> Result<Self, WorldError> {
        let bad = |line: usize, message: String| WorldError::BadGrid {
            path: path.to_owned(),
            line,
            message,
        };
        let lines: Vec<&str> = text
            .lines()
            .map(str::trim_end)
            .filter(|l| !l.is_empty())
            .collect();
        if lines.len() != BARN_ROWS {
            return Err(bad(
                lines.len().min(BARN_ROWS) + 1,
                format!(
                    "a BARN grid has {BARN_ROWS} lines of {BARN_COLS} characters, this has {} lines",
                    lines.len()
                ),
            ));
        }
        let mut occ = vec![false; BARN_ROWS * BARN_COLS];
        for (k, l) in lines.iter().enumerate() {
            if l.chars().count() != BARN_COLS {
                return Err(bad(
                    k + 1,
                    format!("expected {BARN_COLS} characters, got {}", l.chars().count()),
                ));
            }
            let j = BARN_ROWS - 1 - k;
            for (i, ch) in l.chars().enumerate() {
                match ch {
                    '#' => occ[j * BARN_COLS + i] = true,
                    '.' => {}
                    other => {
                        return Err(bad(
                            k + 1,
                            format!("column {}: expected '#' or '.', got {other:?}", i + 1),
                        ));
                    }
                }
            }
        }
        Ok(world_from_cells(name, Origin::Barn { index }, &occ))
    }
}

/// A BARN-layout world from its 30 × 64 occupancy (row-major, row 0 = smallest y).
pub(crate) fn world_from_cells(name: &str, origin: Origin, occ: &[bool]) -> World {
    let obstacles = occ
        .iter()
        .enumerate()
        .filter(|(_, o)| **o)
        .map(|(k, _)| {
            let (i, j) = (k % BARN_COLS, k / BARN_COLS);
            Obstacle::Circle {
                c: barn_cell_centre(i, j),
                r: BARN_CELL / 2.0,
            }
        })
        .collect();
    let course = Course {
        start: Pose::new(BARN_START.x, BARN_START.y, yaw_from_heading_deg(0.0)),
        goal: BARN_GOAL,
        goal_radius: 1.0,
    };
    let lattice = Lattice {
        cell: BARN_CELL,
        align: Vec2::new(BARN_X0, 0.0),
    };
    let mut w = World::on_lattice(
        name,
        origin,
        Datum::new(51.0, 7.0),
        course,
        obstacles,
        lattice,
    );
    w.reference_path_m = reference_path(occ);
    w
}

/// Cells whose centre keeps `k` cells (Chebyshev) from every occupied cell.
fn free_cells(occ: &[bool], k: usize) -> Vec<bool> {
    let k = k as i32;
    let mut free = vec![true; occ.len()];
    for (idx, _) in occ.iter().enumerate().filter(|(_, o)| **o) {
        let (i, j) = ((idx % BARN_COLS) as i32, (idx / BARN_COLS) as i32);
        for dj in -(k - 1)..k {
            for di in -(k - 1)..k {
                let (ii, jj) = (i + di, j + dj);
                if ii >= 0 && jj >= 0 && (ii as usize) < BARN_COLS && (jj as usize) < BARN_ROWS {
                    free[jj as usize * BARN_COLS + ii as usize] = false;
                }
            }
        }
    }
    free
}

fn start_cell() -> usize {
    let i = ((BARN_START.x - BARN_X0) / BARN_CELL) as usize;
    let j = (BARN_START.y / BARN_CELL) as usize;
    j * BARN_COLS + i
}

/// Length of the shortest 8-connected path over the cells that keep `k` cells (Chebyshev) of
/// clearance, from the start to the top row, plus the straight runs from the start and to the
/// goal, m; `None` when there is no such path.
pub(crate) fn shortest(occ: &[bool], k: usize) -> Option<f64> {
    let free = free_cells(occ, k);
    let s = start_cell();
    if !free.get(s).copied().unwrap_or(false) {
        return None;
    }
    let mut dist = vec![f64::INFINITY; occ.len()];
    let mut heap = BinaryHeap::new();
    dist[s] = 0.0;
    heap.push(Entry(0.0, s));
    let mut best = f64::INFINITY;
    while let Some(Entry(d, u)) = heap.pop() {
        if d > dist[u] || d >= best {
            continue;
        }
        let (i, j) = ((u % BARN_COLS) as i32, (u / BARN_COLS) as i32);
        if j as usize == BARN_ROWS - 1 {
            best = best.min(d + barn_cell_centre(i as usize, j as usize).dist(BARN_GOAL));
            continue;
        }
        for (di, dj, w) in [
            (1, 0, 1.0),
            (-1, 0, 1.0),
            (0, 1, 1.0),
            (0, -1, 1.0),
            (1, 1, std::f64::consts::SQRT_2),
            (1, -1, std::f64::consts::SQRT_2),
            (-1, 1, std::f64::consts::SQRT_2),
            (-1, -1, std::f64::consts::SQRT_2),
        ] {
            let (ii, jj) = (i + di, j + dj);
            if ii < 0 || jj < 0 || ii as usize >= BARN_COLS || jj as usize >= BARN_ROWS {
                continue;
            }
            let v = jj as usize * BARN_COLS + ii as usize;
            if !free[v] {
                continue;
            }
            let nd = d + w * BARN_CELL;
            if nd < dist[v] {
                dist[v] = nd;
                heap.push(Entry(nd, v));
            }
        }
    }
    best.is_finite()
        .then(|| best + barn_cell_centre(s % BARN_COLS, s / BARN_COLS).dist(BARN_START))
}

/// Reference path length of a BARN-layout occupancy (for a Jackal-sized robot), m.
pub(crate) fn reference_path(occ: &[bool]) -> Option<f64> {
    shortest(occ, 3)
}

#[derive(PartialEq)]
struct Entry(f64, usize);
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn barn_grid_layout() {
        let mut rows = vec![String::from("#") + &".".repeat(28) + "#"; BARN_ROWS];
        rows[BARN_ROWS - 1] = "#".repeat(30); // row 0 = back wall = last line
        rows[0] = String::from("#") + &".".repeat(13) + "#" + &".".repeat(14) + "#"; // top row, col 14
        let text = rows.join("\n");
        let w = World::from_barn_grid(&text, "world_7.txt", "world_7", Some(7)).unwrap();
        assert_eq!(w.start, Pose::new(-2.25, 3.0, yaw_from_heading_deg(0.0)));
        assert_eq!(w.goal_radius, 1.0);
        // The cylinder in column 14 of the top row (j = 63): centre (-2.325, 9.525).
        let t = w
            .ray(Vec2::new(-2.325, 5.0), Vec2::new(0.0, 1.0), 10.0)
            .unwrap();
        assert!((t - (9.525 - 0.075 - 5.0)).abs() < 1e-9, "{t}");
        // The back wall: from the start straight back.
        let t = w
            .ray(Vec2::new(-2.325, 3.0), Vec2::new(0.0, -1.0), 10.0)
            .unwrap();
        assert!((t - (3.0 - 0.15)).abs() < 1e-9, "{t}");
        let e = World::from_barn_grid("#..\n", "x.txt", "x", None).unwrap_err();
        assert!(e.to_string().contains("64 lines"), "{e}");
        let bad = text.replacen('.', "x", 1);
        let e = World::from_barn_grid(&bad, "x.txt", "x", None).unwrap_err();
        assert!(e.to_string().starts_with("x.txt:1: column 2"), "{e}");
    }

    #[test]
    fn reference_paths_agree_with_the_official_ones() {
        let Some(dir) = scout_types::fixtures::dir("barn") else {
            return;
        };
        let index = std::fs::read_to_string(dir.join("index.csv")).unwrap();
        let mut n = 0;
        for line in index.lines().skip(1).take(20) {
            let f: Vec<&str> = line.split(',').collect();
            let official: f64 = f[4].parse().unwrap();
            let text =
                std::fs::read_to_string(dir.join(format!("worlds/world_{}.txt", f[0]))).unwrap();
            let w = World::from_barn_grid(&text, f[0], f[0], None).unwrap();
            let ours = w.reference_path_m.unwrap();
            // BARN's A* paths detour more than the shortest path that keeps the 3-cell
            // clearance (their planner's cost is not the length): ours is a lower bound.
            eprintln!("world {}: {ours:.2} vs {official:.2}", f[0]);
            assert!(
                ours > official * 0.75 && ours < official * 1.1,
                "world {}: {ours} vs {official}",
                f[0]
            );
            n += 1;
        }
        assert_eq!(n, 20);
    }
}
