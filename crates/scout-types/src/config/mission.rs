//! `[mission]`: how a mission is flown, and what a goal or a mission may ask of the robot
//! before someone confirms it. Read by the GPS navigator (line tracking), the dashboard (it
//! asks before sending a far goal) and `scout run --mission` (it refuses one without `--yes`).

use super::ParamSpec;
use serde::{Deserialize, Serialize};

/// How the robot goes from one waypoint to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackMode {
    /// Along the line from the previous waypoint (the first leg: from where the mission
    /// started) to the next, steering at a point `lookahead_m` ahead on it (as ArduPilot's
    /// L1 controller): the robot drives the route that was planned, and rejoins it after an
    /// avoidance manoeuvre instead of cutting straight to the waypoint. Not yet the default:
    /// with the local planner an obstacle that stands across the line (a cup, a pocket) can
    /// trap it, which "direct" goes round (`planner_goal` and docs/benchmarks.md,
    /// "Missions").
    Line,
    /// Straight at the active waypoint from wherever the robot is (the seed's navigator).
    #[default]
    Direct,
}

/// With line tracking, where the local planner (`nav.mode = "planner"`) is sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlannerGoal {
    /// Toward the point steered at on the line, at least 6 m away: tracks the line closely
    /// (0.28 m on the hedge scenario with exact fixes), but an obstacle across the line (a
    /// cup, a pocket open toward the robot) can hold the robot, the point sitting just
    /// behind its far wall.
    #[default]
    Lookahead,
    /// To the waypoint itself, the search paying for every metre away from the leg's line
    /// (docs/planner.md, "Line tracking"): goes round a cup on the line, but holds the line
    /// less closely (0.51 m on the hedge scenario) and still wanders at a pocket as wide as
    /// the one of `config/worlds/dead_end.toml` (docs/benchmarks.md, "Missions").
    Waypoint,
}

/// Mission flying and the limits on the goals a user sets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MissionParams {
    /// Line tracking or straight at each waypoint.
    pub track: TrackMode,
    /// With `track = "line"` and the local planner: where the planner is sent.
    pub planner_goal: PlannerGoal,
    /// With `track = "line"`: the look-ahead distance along the line, m. The robot steers at
    /// the point this far ahead of its projection on the line, so it closes a cross-track
    /// error at an angle of atan(error / look-ahead): short is tight and twitchy (it chases
    /// every GPS jitter), long is smooth and slow to converge.
    pub lookahead_m: f64,
    /// With `track = "line"`: farther than this from the line the robot counts as off track
    /// (the dashboard says so; without obstacles it should never be), m. With
    /// `planner_goal = "waypoint"` the planner's search makes cells beyond it dearer
    /// (docs/planner.md, "Line tracking").
    pub max_xtrack_m: f64,
    /// A goal or mission farther than this from the robot asks for confirmation before it is
    /// sent, m. Catches a typo in a coordinate (a goal in another city) before the robot
    /// sets off toward it.
    pub max_leg_m: f64,
}

impl Default for MissionParams {
    fn default() -> Self {
        Self {
            track: TrackMode::Direct,
            planner_goal: PlannerGoal::Lookahead,
            lookahead_m: 3.0,
            max_xtrack_m: 1.0,
            max_leg_m: 1000.0,
        }
    }
}

pub(super) const SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "mission.lookahead_m",
        min: 0.5,
        max: 50.0,
        unit: "m",
        doc: "line tracking: steer at the point this far ahead on the line",
        live: true,
    },
    ParamSpec {
        key: "mission.max_xtrack_m",
        min: 0.05,
        max: 100.0,
        unit: "m",
        doc: "line tracking: farther than this from the line counts as off track",
        live: true,
    },
    ParamSpec {
        key: "mission.max_leg_m",
        min: 1.0,
        max: 100_000.0,
        unit: "m",
        doc: "a goal farther than this from the robot asks for confirmation",
        live: true,
    },
];
