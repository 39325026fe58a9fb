//! `[arbiter]` and `[nav]`: subsumption and drive shaping. Owned by `scout-arbiter`.

use super::{ConfigIssue, ParamSpec};
use serde::{Deserialize, Serialize};

/// What to do without a trusted fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoFixPolicy {
    /// Stop until the fix is trusted again.
    #[default]
    Stop,
    /// Keep avoiding obstacles on the last goal direction for `no_fix_timeout_s`, then stop.
    KeepHeading,
}

/// Which navigator stack runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NavMode {
    /// The seed's navigator alone: fuzzy avoidance, virtual street, goal seeking.
    Seed,
    /// The seed's navigator under the footprint safety layer, with hysteresis and pocket
    /// escape: purely reactive, it decides on what it sees now.
    Reactive,
    /// The reactive stack steered along the local planner's path: while a fresh plan has a
    /// carrot, the robot steers at it (under the footprint safety layer); without one, the
    /// reactive layers decide as in "reactive".
    #[default]
    Planner,
}

impl NavMode {
    /// Whether the layers beyond the seed's run: the footprint safety layer, the memory,
    /// the handover hysteresis and the escape (every mode but `seed`).
    pub fn layered(self) -> bool {
        self != Self::Seed
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArbiterParams {
    /// Goal seeking may take over only when |γ| is below this, deg (the seed's subsumption condition).
    pub goal_gamma_threshold_deg: f64,
    /// A scan older than this many scan periods stops the robot.
    pub stale_scan_periods: f64,
    /// Nominal scan period, s (a TiM310: 1/15 s).
    pub scan_period_s: f64,
    /// Sensor frames from the board older than this stop the robot, s.
    pub stale_link_s: f64,
    /// Periodic decision tick, Hz (notices a missing scan).
    pub tick_hz: f64,
    pub no_fix: NoFixPolicy,
    /// With `no_fix = "keep_heading"`: how long, s.
    pub no_fix_timeout_s: f64,
    /// Gain from goal direction to turn rate when seeking, 1/s.
    pub goal_turn_gain: f64,
    /// Gain from γ to turn rate when avoiding, 1/s.
    pub avoid_turn_gain: f64,
}

impl Default for ArbiterParams {
    fn default() -> Self {
        Self {
            goal_gamma_threshold_deg: 10.0,
            stale_scan_periods: 3.0,
            scan_period_s: 1.0 / 15.0,
            stale_link_s: 0.5,
            tick_hz: 20.0,
            no_fix: NoFixPolicy::Stop,
            no_fix_timeout_s: 5.0,
            goal_turn_gain: 1.5,
            avoid_turn_gain: 2.0,
        }
    }
}

impl ArbiterParams {
    /// How old a scan, and a plan made on one, may be and still count, s
    /// (`stale_scan_periods` × `scan_period_s`, each falling back to its default when not
    /// finite).
    pub fn stale_scan_s(&self) -> f64 {
        let d = Self::default();
        let finite_or = |x: f64, default: f64| if x.is_finite() { x } else { default };
        finite_or(self.stale_scan_periods, d.stale_scan_periods).max(0.0)
            * finite_or(self.scan_period_s, d.scan_period_s).max(0.0)
    }

    pub(super) fn check(&self, _issues: &mut Vec<ConfigIssue>) {}
}

/// `[nav]`: which stack runs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NavParams {
    pub mode: NavMode,
}

pub(super) const SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "arbiter.goal_gamma_threshold_deg",
        min: 0.0,
        max: 90.0,
        unit: "deg",
        doc: "goal seeking only when |γ| is below this",
        live: true,
    },
    ParamSpec {
        key: "arbiter.stale_scan_periods",
        min: 1.0,
        max: 100.0,
        unit: "periods",
        doc: "stop when the scan is older than this many periods",
        live: true,
    },
    ParamSpec {
        key: "arbiter.scan_period_s",
        min: 0.001,
        max: 10.0,
        unit: "s",
        doc: "nominal scan period",
        live: false,
    },
    ParamSpec {
        key: "arbiter.stale_link_s",
        min: 0.01,
        max: 10.0,
        unit: "s",
        doc: "stop when the board's frames are older than this",
        live: true,
    },
    ParamSpec {
        key: "arbiter.tick_hz",
        min: 1.0,
        max: 1000.0,
        unit: "Hz",
        doc: "periodic decision tick",
        live: false,
    },
    ParamSpec {
        key: "arbiter.no_fix_timeout_s",
        min: 0.0,
        max: 600.0,
        unit: "s",
        doc: "keep_heading: how long without a fix",
        live: true,
    },
    ParamSpec {
        key: "arbiter.goal_turn_gain",
        min: 0.0,
        max: 20.0,
        unit: "1/s",
        doc: "turn rate per radian of goal direction",
        live: true,
    },
    ParamSpec {
        key: "arbiter.avoid_turn_gain",
        min: 0.0,
        max: 20.0,
        unit: "1/s",
        doc: "turn rate per radian of γ",
        live: true,
    },
];
