//! Property: the cost grid brought up to date incrementally is identical, cell by cell, to
//! one rebuilt from scratch, after random map updates and random robot moves.

use proptest::prelude::*;
use scout_planner::costmap::{CostGrid, CostParams};
use scout_planner::{CellState, LocalMap};

/// One thing that happens between two builds.
#[derive(Debug, Clone)]
enum Step {
    /// A beam from the robot: angle, range, and whether it ends in an echo.
    Beam(f64, f64, bool),
    /// A cell near the robot set to a state: offset in m, state 0 free, 1 unknown, 2 occupied.
    Set(f64, f64, u8),
    /// The robot moves by this much, m (the map recentres on it when the flag is set).
    Move(f64, f64, bool),
    /// A build of the grid at the robot's cell, compared with a full rebuild.
    Build,
}

fn step() -> impl Strategy<Value = Step> {
    prop_oneof![
        6 => (-3.2..3.2f64, 0.05..3.5f64, any::<bool>()).prop_map(|(a, r, h)| Step::Beam(a, r, h)),
        3 => (-2.5..2.5f64, -2.5..2.5f64, 0..3u8).prop_map(|(x, y, s)| Step::Set(x, y, s)),
        3 => (-0.2..0.2f64, -0.2..0.2f64, any::<bool>()).prop_map(|(x, y, r)| Step::Move(x, y, r)),
        1 => (-6.0..6.0f64, -6.0..6.0f64, any::<bool>()).prop_map(|(x, y, r)| Step::Move(x, y, r)),
        4 => Just(Step::Build),
    ]
}

fn params() -> CostParams {
    CostParams {
        lethal_m: 0.215,
        soft_band_m: 0.25,
        soft_cost: 3.0,
        unknown_cost: 1.0,
    }
}

/// Runs `steps` on a map of `map_n` cells and a grid of `grid_n`, comparing after each build.
fn check(steps: &[Step], map_n: usize, grid_n: usize) -> Result<(), TestCaseError> {
    let cell = 0.05;
    let mut map = LocalMap::new(cell, map_n);
    let mut grid = CostGrid::new(grid_n, cell, params());
    let mut at = [0.013, -0.021];
    for (k, s) in steps.iter().enumerate() {
        match *s {
            Step::Beam(a, r, hit) => map.beam(at, [a.cos(), a.sin()], r, hit),
            Step::Set(x, y, s) => {
                let state = [CellState::Free, CellState::Unknown, CellState::Occupied][s as usize];
                map.set_at(at[0] + x, at[1] + y, state);
            }
            Step::Move(x, y, recentre) => {
                at = [at[0] + x, at[1] + y];
                if recentre {
                    map.recentre(at[0], at[1]);
                }
            }
            Step::Build => {
                let Some(centre) = map.index_of(at[0], at[1]) else {
                    continue;
                };
                grid.build(&map, centre);
                let mut full = CostGrid::new(grid_n, cell, params());
                full.build(&map, centre);
                prop_assert!(full.last_build().full);
                prop_assert_eq!(grid.origin(), full.origin());
                let n = grid.side();
                for y in 0..n {
                    for x in 0..n {
                        let i = y * n + x;
                        prop_assert_eq!(
                            grid.dist(x, y),
                            full.dist(x, y),
                            "distance of ({}, {}) after step {}",
                            x,
                            y,
                            k
                        );
                        prop_assert_eq!(
                            grid.cost(i).to_bits(),
                            full.cost(i).to_bits(),
                            "cost of ({}, {}) after step {}",
                            x,
                            y,
                            k
                        );
                    }
                }
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The planner's proportions: the map twice the window.
    #[test]
    fn incremental_equals_full_in_a_larger_map(steps in prop::collection::vec(step(), 1..120)) {
        check(&steps, 120, 60)?;
    }

    /// A window as large as the map (allowed): its band reaches past the map's edge.
    #[test]
    fn incremental_equals_full_when_the_window_fills_the_map(
        steps in prop::collection::vec(step(), 1..120),
    ) {
        check(&steps, 64, 64)?;
    }
}

/// A scan's worth of beams from a moving robot, many builds: the long-running case the
/// random sequences above cover only briefly.
#[test]
fn incremental_equals_full_along_a_drive() {
    let cell = 0.05;
    let mut map = LocalMap::new(cell, 200);
    let mut grid = CostGrid::new(100, cell, params());
    let mut incremental = 0;
    for k in 0..150 {
        let at = [0.031 * k as f64, 0.4 * (k as f64 * 0.05).sin()];
        map.recentre(at[0], at[1]);
        for b in 0..271 {
            let a = -2.36 + b as f64 * 0.01745;
            // Posts and walls of a kind: echoes at ranges varying with angle and place.
            let r = 1.0 + 2.5 * (0.5 + 0.5 * (a * 3.0 + k as f64 * 0.1).sin());
            map.beam(at, [a.cos(), a.sin()], r, b % 7 != 0);
        }
        let centre = map.index_of(at[0], at[1]).expect("a usable point");
        grid.build(&map, centre);
        incremental += usize::from(!grid.last_build().full);
        let mut full = CostGrid::new(100, cell, params());
        full.build(&map, centre);
        let n = grid.side();
        for y in 0..n {
            for x in 0..n {
                assert_eq!(grid.dist(x, y), full.dist(x, y), "({x}, {y}) at step {k}");
                assert_eq!(
                    grid.cost(y * n + x).to_bits(),
                    full.cost(y * n + x).to_bits(),
                    "cost of ({x}, {y}) at step {k}: {} vs {}, distance {}",
                    grid.cost(y * n + x),
                    full.cost(y * n + x),
                    full.dist(x, y)
                );
            }
        }
    }
    assert_eq!(
        incremental, 149,
        "every build after the first is incremental"
    );
}

/// A grid built from one map and then from a clone that has gone its own way takes nothing
/// from the first map's stamps: the clone has its own identity, so the build is a full one.
#[test]
fn a_clone_of_the_map_is_another_map() {
    let cell = 0.05;
    let mut map = LocalMap::new(cell, 120);
    map.beam([0.0, 0.0], [1.0, 0.0], 2.0, true);
    let mut grid = CostGrid::new(60, cell, params());
    grid.build(&map, (0, 0));
    let mut other = map.clone();
    assert_ne!(other.id(), map.id());
    other.set_at(0.525, 0.325, CellState::Occupied);
    grid.build(&other, (0, 0));
    assert!(grid.last_build().full);
    let mut full = CostGrid::new(60, cell, params());
    full.build(&other, (0, 0));
    assert_eq!(grid.dist(30 + 10, 30 + 6), 0);
    for y in 0..60 {
        for x in 0..60 {
            assert_eq!(grid.dist(x, y), full.dist(x, y));
        }
    }
    // Back to the first map: again a full build, and nothing of the clone's wall remains.
    grid.build(&map, (0, 0));
    assert!(grid.last_build().full);
    assert!(grid.dist(40, 36) > 0);
}
