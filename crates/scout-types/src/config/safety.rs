//! `[safety]`: the footprint-aware safety layer, behaviour hysteresis and pocket escape.
//! Owned by `scout-arbiter`.

use super::{ConfigIssue, ParamSpec};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyParams {
    /// Check every command against the swept footprint.
    pub footprint_check: bool,
    /// Hysteresis on the avoidance/goal-seeking handover.
    pub hysteresis: bool,
    /// Pocket escape by boundary following.
    pub escape: bool,
    /// Clearance kept between the swept footprint and any hit, m.
    pub margin_m: f64,
    /// Clearance kept, when backing away, to remembered points in the scanner's blind
    /// sector, whose far side was never seen (at least `margin_m`), m.
    pub blind_margin_m: f64,
    /// Extra latency assumed on top of one scan period, s.
    pub latency_s: f64,
    /// Enter avoidance when |γ| exceeds this, deg.
    pub enter_avoid_deg: f64,
    /// Return to goal seeking only below this |γ|, deg.
    pub leave_avoid_deg: f64,
    /// Least time in a behaviour before handing over, s.
    pub min_dwell_s: f64,
    /// How long scans are remembered (dead-reckoned), s.
    pub memory_s: f64,
    /// No progress toward the goal for this long starts an escape, s.
    pub no_progress_s: f64,
    /// Progress smaller than this counts as none, m.
    pub progress_m: f64,
    /// Failed escapes before stopping and reporting, count.
    pub max_escapes: u32,
    /// Speed when backing away, m/s.
    pub backoff_speed_mps: f64,
    /// An escape that has not reached new ground (a 0.5 m cell the robot had not been on for
    /// this waypoint) for this long counts as failed, and the other side is tried; so does
    /// one that ran four times this long in all, s.
    pub escape_timeout_s: f64,
    /// Farthest the robot backs away in one boxed-in episode, m.
    pub backoff_max_m: f64,
    /// Dead reckoning takes heading changes from the compass (when fresh) rather than from
    /// the commanded turn rate.
    pub compass_odometry: bool,
}

impl Default for SafetyParams {
    fn default() -> Self {
        Self {
            footprint_check: true,
            hysteresis: true,
            escape: true,
            margin_m: 0.05,
            blind_margin_m: 0.15,
            latency_s: 0.02,
            enter_avoid_deg: 15.0,
            leave_avoid_deg: 5.0,
            min_dwell_s: 1.0,
            memory_s: 5.0,
            no_progress_s: 8.0,
            progress_m: 1.0,
            max_escapes: 5,
            backoff_speed_mps: 0.1,
            escape_timeout_s: 30.0,
            backoff_max_m: 0.5,
            compass_odometry: true,
        }
    }
}

impl SafetyParams {
    pub(super) fn check(&self, issues: &mut Vec<ConfigIssue>) {
        if self.leave_avoid_deg > self.enter_avoid_deg {
            issues.push(ConfigIssue::Inconsistent {
                keys: "safety.leave_avoid_deg, safety.enter_avoid_deg".into(),
                message: format!(
                    "leave_avoid_deg ({}) must not exceed enter_avoid_deg ({})",
                    self.leave_avoid_deg, self.enter_avoid_deg
                ),
            });
        }
    }
}

pub(super) const SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "safety.margin_m",
        min: 0.0,
        max: 1.0,
        unit: "m",
        doc: "clearance kept around the swept footprint",
        live: true,
    },
    ParamSpec {
        key: "safety.blind_margin_m",
        min: 0.0,
        max: 1.0,
        unit: "m",
        doc: "clearance kept to remembered points in the blind sector",
        live: true,
    },
    ParamSpec {
        key: "safety.latency_s",
        min: 0.0,
        max: 1.0,
        unit: "s",
        doc: "latency assumed on top of one scan period",
        live: true,
    },
    ParamSpec {
        key: "safety.enter_avoid_deg",
        min: 0.0,
        max: 90.0,
        unit: "deg",
        doc: "enter avoidance above this |γ|",
        live: true,
    },
    ParamSpec {
        key: "safety.leave_avoid_deg",
        min: 0.0,
        max: 90.0,
        unit: "deg",
        doc: "back to goal seeking below this |γ|",
        live: true,
    },
    ParamSpec {
        key: "safety.min_dwell_s",
        min: 0.0,
        max: 30.0,
        unit: "s",
        doc: "least time in a behaviour",
        live: true,
    },
    ParamSpec {
        key: "safety.memory_s",
        min: 0.0,
        max: 60.0,
        unit: "s",
        doc: "how long scans are remembered",
        live: true,
    },
    ParamSpec {
        key: "safety.no_progress_s",
        min: 1.0,
        max: 600.0,
        unit: "s",
        doc: "no progress for this long starts an escape",
        live: true,
    },
    ParamSpec {
        key: "safety.progress_m",
        min: 0.0,
        max: 100.0,
        unit: "m",
        doc: "progress below this counts as none",
        live: true,
    },
    ParamSpec {
        key: "safety.max_escapes",
        min: 0.0,
        max: 100.0,
        unit: "",
        doc: "failed escapes before stopping",
        live: true,
    },
    ParamSpec {
        key: "safety.backoff_speed_mps",
        min: 0.0,
        max: 1.0,
        unit: "m/s",
        doc: "speed when backing away",
        live: true,
    },
    ParamSpec {
        key: "safety.escape_timeout_s",
        min: 1.0,
        max: 600.0,
        unit: "s",
        doc: "an escape that reached no new ground for this long has failed",
        live: true,
    },
    ParamSpec {
        key: "safety.backoff_max_m",
        min: 0.0,
        max: 5.0,
        unit: "m",
        doc: "farthest backing away per boxed-in episode",
        live: true,
    },
];
