//! The local planner: a rolling occupancy map in the odometry frame, built from every scan,
//! and a look-ahead search on it from the robot toward the goal, so that the robot gets out
//! of every trap it has seen. Sans-I/O: scans and poses go in, a
//! [`Plan`] comes out; no channels, clocks or sockets. The method,
//! its costs and its figures are in `docs/planner.md`.
//!
//! # Layout
//! - [`planner`]: the facade [`Planner`]: `observe(scan, pose)` updates the map,
//!   `plan(pose, goal_rel, goal_dist, stamp)` searches and returns the path and the carrot
//!   (`plan_along` with the leg's line),
//!   `map_image()` draws the map.
//! - [`map`]: [`LocalMap`], the rolling log-odds grid (torus storage recentred by whole
//!   cells, beam traversal, clamping).
//! - [`sectors`]: the sectors of direction around the laser and the shades blocks of cells
//!   cast on them: how far a scan's beams may skip the open ground at the free clamp.
//! - [`costmap`]: [`CostGrid`], the search window: the distance to the nearest obstacle,
//!   the lethal inflation, the soft band and the unknown cost.
//! - [`follow`]: [`Follow`], when to search: between searches (`replan_period_s`) the
//!   robot follows the last path while every new scan leaves it clear.
//! - [`search`]: [`Search`], A* on the cost grid with exits at the window's border, the
//!   escape from a lethal start, the [`LineCost`] that keeps a path near the leg's line
//!   (line tracking), and its reusable buffers.
//! - [`actor`]: [`PlannerHandle::spawn`], the thin Tokio shell.
//!
//! Its parameters are the `[planner]` section of the configuration
//! ([`PlannerParams`](scout_types::config::PlannerParams)).

pub mod actor;
pub mod costmap;
pub mod follow;
pub mod map;
pub mod planner;
pub mod search;
pub mod sectors;

pub use actor::{PlannerChannels, PlannerHandle};
pub use costmap::CostGrid;
pub use follow::Follow;
pub use map::{CellState, LocalMap};
pub use planner::Planner;
pub use scout_types::config::PlannerParams;
pub use scout_types::plan::{MapImage, OdomPose, Plan, PlanState};
pub use search::{LineCost, Search};
