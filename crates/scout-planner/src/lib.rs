//! The local planner: a rolling occupancy map in the odometry frame, built from every scan,
//! and a look-ahead search on it from the robot toward the goal, so that the robot gets out
//! of every trap it has seen. Sans-I/O: scans and poses go in, a
//! [`Plan`] comes out; no channels, clocks or sockets. The method,
//! its costs and its figures are in `docs/planner.md`.
//!
//! # Layout
//! - [`planner`]: the facade [`Planner`]: `observe(scan, pose)` updates the map,
//!   `plan(pose, goal_rel, goal_dist, stamp)` searches and returns the path and the carrot,
//!   `map_image()` draws the map.
//! - [`map`]: [`LocalMap`], the rolling log-odds grid (torus storage recentred by whole
//!   cells, beam traversal, clamping).
//! - [`costmap`]: [`CostGrid`], the search window: the distance to the nearest obstacle,
//!   the lethal inflation, the soft band and the unknown cost.
//! - [`search`]: [`Search`], A* on the cost grid with exits at the window's border, the
//!   escape from a lethal start, and its reusable buffers.
//! - [`params`]: [`PlannerParams`], with defaults and ranges.

pub mod costmap;
pub mod map;
pub mod params;
pub mod planner;
pub mod search;

pub use costmap::CostGrid;
pub use map::{CellState, LocalMap};
pub use params::PlannerParams;
pub use planner::Planner;
pub use scout_types::plan::{MapImage, OdomPose, Plan, PlanState};
pub use search::Search;

/// What can be wrong with the planner's parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlannerError {
    /// A value outside its range (or not a number).
    #[error("planner.{key} = {value} is outside {low}..={high}")]
    OutOfRange {
        key: &'static str,
        value: f64,
        low: f64,
        high: f64,
    },
    /// Values that do not fit together.
    #[error("planner parameters: {0}")]
    Inconsistent(String),
}
