//! What the local planner hands on: the plan (a path and a carrot in the odometry frame) and
//! the rolling map as an image for display.
//!
//! The odometry frame is the one the arbiter dead-reckons: its origin and x axis are the
//! robot's pose when the stack started, y to the left, angles counter-clockwise. It drifts
//! with the odometry, but within the few metres a plan spans it is the robot's best frame.

use crate::Stamp;
use serde::{Deserialize, Serialize};

/// A pose in the odometry frame (x forward at start, y left, theta CCW rad).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct OdomPose {
    /// m.
    pub x: f64,
    /// m.
    pub y: f64,
    /// Heading, rad, counter-clockwise from the x axis.
    pub theta: f64,
}

/// Whether a plan has a path, and why not.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum PlanState {
    /// A path leads from the robot toward the goal.
    Ok,
    /// No path: the robot is enclosed, stands where it does not fit, or the input was unusable.
    NoPath {
        /// What stopped the search, for the trace and the dashboard.
        reason: String,
    },
    /// There is no goal to plan to.
    NoGoal,
}

/// One plan, made on one scan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The stamp of the scan it was planned on.
    #[serde(skip, default = "Stamp::now")]
    pub stamp: Stamp,
    pub state: PlanState,
    /// The path in the odometry frame, from the robot's cell toward the goal, thinned to one
    /// point every ~0.1–0.2 m. Empty without a path.
    pub path: Vec<[f64; 2]>,
    /// The point on the path the robot steers at (odometry frame), if a path exists.
    pub carrot: Option<[f64; 2]>,
    /// The path's cost (m-equivalent: free ground costs 1 per metre, unknown ground and the
    /// ground near obstacles more, and beyond the map the straight distance to the goal).
    /// Infinite without a path: JSON writes that as `null`, which reads back as infinite.
    #[serde(deserialize_with = "null_is_infinite")]
    pub cost: f64,
}

impl Plan {
    /// A plan without a path.
    pub fn without_path(stamp: Stamp, state: PlanState) -> Self {
        Self {
            stamp,
            state,
            path: Vec::new(),
            carrot: None,
            cost: f64::INFINITY,
        }
    }

    /// Whether the plan has a path to steer along.
    pub fn is_ok(&self) -> bool {
        self.state == PlanState::Ok && self.carrot.is_some()
    }

    /// Where the carrot lies seen from `pose` at `now`, if the plan has one and was made on
    /// a scan at most `max_age_s` old. The arbiter steers at it; the fuzzy navigator
    /// centres its preferred direction on it.
    pub fn carrot_from(&self, pose: OdomPose, now: Stamp, max_age_s: f64) -> Option<CarrotView> {
        if !self.is_ok() {
            return None;
        }
        let age = now.saturating_duration_since(self.stamp).as_secs_f64();
        // A NaN age limit lets no plan count.
        if age > max_age_s || max_age_s.is_nan() {
            return None;
        }
        let [cx, cy] = self.carrot?;
        let (dx, dy) = (cx - pose.x, cy - pose.y);
        let distance = dx.hypot(dy);
        let relative = crate::angle::wrap_pi(dy.atan2(dx) - pose.theta);
        (distance.is_finite() && relative.is_finite()).then_some(CarrotView { relative, distance })
    }
}

/// A plan's carrot seen from the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarrotView {
    /// Direction in the robot frame, rad, counter-clockwise positive.
    pub relative: f64,
    /// m.
    pub distance: f64,
}

/// The rolling map as a grey image for display (dashboard, Foxglove grid, recordings).
///
/// `cells[row * width + col]` is the cell whose lower-left corner is
/// `origin + (col, row) · cell_m` in the odometry frame: row 0 is the lowest y, columns grow
/// with x. Values: 0 = certainly free, 255 = certainly occupied, linear in log-odds between
/// them, and [`MapImage::UNKNOWN`] (128, log-odds 0, i.e. p = 0.5) for a cell never seen.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MapImage {
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// Cell side, m.
    pub cell_m: f64,
    /// Odometry-frame position of the lower-left corner of cell (0, 0), m.
    pub origin: [f64; 2],
    /// One byte per cell, row by row from the lowest y.
    pub cells: Vec<u8>,
}

impl MapImage {
    /// The value of a cell never seen (and of one seen as often free as occupied).
    pub const UNKNOWN: u8 = 128;
    /// The value of a cell at the free clamp.
    pub const FREE: u8 = 0;
    /// The value of a cell at the occupied clamp.
    pub const OCCUPIED: u8 = 255;
}

/// A cost that JSON wrote as `null` (it has no infinity) reads back as infinite, so a plan
/// without a path survives a recording.
fn null_is_infinite<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_without_path_is_not_ok() {
        let p = Plan::without_path(
            Stamp::now(),
            PlanState::NoPath {
                reason: "enclosed".into(),
            },
        );
        assert!(!p.is_ok());
        assert!(p.path.is_empty());
    }

    #[test]
    fn plan_state_serialises_with_its_name() {
        let json =
            serde_json::to_string(&PlanState::NoPath { reason: "x".into() }).unwrap_or_default();
        assert_eq!(json, r#"{"state":"no_path","reason":"x"}"#);
    }

    #[test]
    fn a_plan_without_a_path_reads_back_from_json() {
        let plan = Plan::without_path(
            crate::Stamp::now(),
            PlanState::NoPath {
                reason: "enclosed".into(),
            },
        );
        let json = serde_json::to_string(&plan).unwrap_or_default();
        let back: Result<Plan, _> = serde_json::from_str(&json);
        assert!(
            back.as_ref()
                .is_ok_and(|b| b.cost.is_infinite() && b.state == plan.state),
            "{json} -> {back:?}"
        );
    }
}
