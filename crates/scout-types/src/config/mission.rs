//! `[mission]`: what a goal or a mission may ask of the robot before someone confirms it. Read
//! by the dashboard (it asks before sending a far goal).

use super::ParamSpec;
use serde::{Deserialize, Serialize};

/// Limits on the goals a user sets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MissionParams {
    /// A goal or mission farther than this from the robot asks for confirmation before it is
    /// sent, m. Catches a typo in a coordinate (a goal in another city) before the robot
    /// sets off toward it.
    pub max_leg_m: f64,
}

impl Default for MissionParams {
    fn default() -> Self {
        Self { max_leg_m: 1000.0 }
    }
}

pub(super) const SPECS: &[ParamSpec] = &[ParamSpec {
    key: "mission.max_leg_m",
    min: 1.0,
    max: 100_000.0,
    unit: "m",
    doc: "a goal farther than this from the robot asks for confirmation",
    live: true,
}];
