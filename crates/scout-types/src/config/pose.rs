//! `[pose]`: the pose estimator's noise figures, gates and outage limit. Owned by
//! `scout-pose`; `docs/pose.md` explains each value.

use super::{ConfigIssue, ParamSpec};
use serde::{Deserialize, Serialize};

/// How the pose estimator weighs its inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PoseParams {
    /// Random error of the real speed about the slip-corrected wheel speed, m/√s: while the
    /// wheels turn, the position's standard deviation grows by this after one second, on each
    /// axis (lateral skid included).
    pub speed_noise: f64,
    /// Random error of the real turn rate about the slip-corrected one, deg/√s, while the
    /// wheels turn.
    pub turn_noise_deg: f64,
    /// How fast the slip factors may change while driving (a random walk), 1/√s: the ground
    /// changes along the way.
    pub slip_walk: f64,
    /// Standard deviation of the slip factors before anything was learned (both start at 1).
    pub slip_initial_sd: f64,
    /// How fast the compass offset may change while driving (a random walk), deg/√s.
    pub bias_walk_deg: f64,
    /// How fast the compass bias per ampere may change while driving, deg/A/√s.
    pub bias_per_amp_walk_deg: f64,
    /// Standard deviation of the compass offset before anything was learned, deg (it starts
    /// at 0; `gps.declination_deg` and `gps.mount_offset_deg` are applied first). What is
    /// left after those is a few degrees; a wider prior makes the heading follow the fixes'
    /// track over its first metres, which is worse than the compass.
    pub bias_initial_deg: f64,
    /// Standard deviation of the compass bias per ampere before anything was learned, deg/A
    /// (times the motor current, it widens the heading's prior as much as the offset does).
    pub bias_per_amp_initial_deg: f64,
    /// Noise of one compass reading, standard deviation, deg.
    pub compass_noise_deg: f64,
    /// Noise of one GPS fix at HDOP 1 and plain GPS quality, standard deviation per axis, m.
    /// It scales with the HDOP; DGPS and RTK fixes are weighted more.
    pub gps_noise_m: f64,
    /// Standard deviation per axis of the fixes' slowly wandering error (multipath: signals
    /// reflected off buildings, trees and the ground), m. The filter holds it as a state, a
    /// first-order Gauss–Markov bias, so it trusts the fixes' direction over a few metres no
    /// more than that wander allows. 0 models the fixes as white noise alone.
    pub gps_bias_sd_m: f64,
    /// Correlation time of that bias, s.
    pub gps_bias_tau_s: f64,
    /// Noise of the receiver's speed over ground (RMC; a Doppler measurement, free of the
    /// position's wandering bias), standard deviation, m/s. It teaches the forward slip,
    /// which then carries dead reckoning through an outage. 0: not used; 0.1 (the default)
    /// suits a consumer receiver.
    pub gps_speed_noise_mps: f64,
    /// Innovation gate of a fix: one whose squared Mahalanobis distance exceeds this is left
    /// out and counted (χ² with 2 degrees of freedom; 13.8 passes 99.9 % of good fixes).
    pub gps_gate_chi2: f64,
    /// Innovation gate of a compass reading (χ² with 1 degree of freedom; 10.8 passes 99.9 %).
    pub compass_gate_chi2: f64,
    /// After every fix (or every compass reading) of this long a time was gated, the next one
    /// is taken as the truth, s: the estimate had drifted, not the sensor.
    pub gate_reset_s: f64,
    /// An input that arrives this much later than the newest one is refused as too late, s;
    /// a later one is applied at its own time.
    pub history_s: f64,
    /// A compass reading is stale after this long, s.
    pub compass_stale_s: f64,
    /// A fix is stale after this long, s.
    pub gps_stale_s: f64,
    /// The no-fix policy: with GPS out, the robot goes on while the semi-major axis of the
    /// 95 % position ellipse is below this, m.
    pub outage_ellipse_m: f64,
}

impl Default for PoseParams {
    fn default() -> Self {
        Self {
            speed_noise: 0.05,
            turn_noise_deg: 2.0,
            slip_walk: 0.01,
            slip_initial_sd: 0.3,
            bias_walk_deg: 0.05,
            bias_per_amp_walk_deg: 0.02,
            bias_initial_deg: 3.0,
            bias_per_amp_initial_deg: 1.0,
            compass_noise_deg: 2.0,
            gps_noise_m: 1.0,
            gps_bias_sd_m: 0.5,
            gps_bias_tau_s: 60.0,
            gps_speed_noise_mps: 0.1,
            gps_gate_chi2: 13.8,
            compass_gate_chi2: 10.8,
            gate_reset_s: 5.0,
            history_s: 2.0,
            compass_stale_s: 1.0,
            gps_stale_s: 2.0,
            outage_ellipse_m: 3.0,
        }
    }
}

impl PoseParams {
    pub(super) fn check(&self, issues: &mut Vec<ConfigIssue>) {
        // A run of gated inputs shorter than the gap between two of them would reset on the
        // first outlier after a pause, and the gate would never hold.
        if self.gate_reset_s.partial_cmp(&self.gps_stale_s) != Some(std::cmp::Ordering::Greater) {
            issues.push(ConfigIssue::Inconsistent {
                keys: "pose.gate_reset_s, pose.gps_stale_s".into(),
                message: format!(
                    "gate_reset_s ({} s) must be longer than gps_stale_s ({} s)",
                    self.gate_reset_s, self.gps_stale_s
                ),
            });
        }
    }
}

pub(super) const SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "pose.speed_noise",
        min: 0.0,
        max: 5.0,
        unit: "m/√s",
        doc: "random error of the real speed about the wheels'",
        live: true,
    },
    ParamSpec {
        key: "pose.turn_noise_deg",
        min: 0.0,
        max: 90.0,
        unit: "deg/√s",
        doc: "random error of the real turn rate about the wheels'",
        live: true,
    },
    ParamSpec {
        key: "pose.slip_walk",
        min: 0.0,
        max: 1.0,
        unit: "1/√s",
        doc: "random walk of the slip factors while driving",
        live: true,
    },
    ParamSpec {
        key: "pose.slip_initial_sd",
        min: 0.001,
        max: 2.0,
        unit: "",
        doc: "standard deviation of the slip factors at the start",
        live: true,
    },
    ParamSpec {
        key: "pose.bias_walk_deg",
        min: 0.0,
        max: 10.0,
        unit: "deg/√s",
        doc: "random walk of the compass offset while driving",
        live: true,
    },
    ParamSpec {
        key: "pose.bias_per_amp_walk_deg",
        min: 0.0,
        max: 10.0,
        unit: "deg/A/√s",
        doc: "random walk of the compass bias per ampere while driving",
        live: true,
    },
    ParamSpec {
        key: "pose.bias_initial_deg",
        min: 0.01,
        max: 90.0,
        unit: "deg",
        doc: "standard deviation of the compass offset at the start",
        live: true,
    },
    ParamSpec {
        key: "pose.bias_per_amp_initial_deg",
        min: 0.001,
        max: 45.0,
        unit: "deg/A",
        doc: "standard deviation of the compass bias per ampere at the start",
        live: true,
    },
    ParamSpec {
        key: "pose.compass_noise_deg",
        min: 0.01,
        max: 90.0,
        unit: "deg",
        doc: "noise of one compass reading",
        live: true,
    },
    ParamSpec {
        key: "pose.gps_noise_m",
        min: 0.001,
        max: 100.0,
        unit: "m",
        doc: "noise of one fix at HDOP 1, per axis",
        live: true,
    },
    ParamSpec {
        key: "pose.gps_bias_sd_m",
        min: 0.0,
        max: 100.0,
        unit: "m",
        doc: "standard deviation of the fixes' wandering (multipath) bias, per axis",
        live: true,
    },
    ParamSpec {
        key: "pose.gps_speed_noise_mps",
        min: 0.0,
        max: 10.0,
        unit: "m/s",
        doc: "noise of the receiver's speed over ground; 0: not used",
        live: true,
    },
    ParamSpec {
        key: "pose.gps_bias_tau_s",
        min: 1.0,
        max: 3600.0,
        unit: "s",
        doc: "correlation time of the fixes' wandering bias",
        live: true,
    },
    ParamSpec {
        key: "pose.gps_gate_chi2",
        min: 1.0,
        max: 1000.0,
        unit: "",
        doc: "innovation gate of a fix (chi-squared, 2 degrees of freedom)",
        live: true,
    },
    ParamSpec {
        key: "pose.compass_gate_chi2",
        min: 1.0,
        max: 1000.0,
        unit: "",
        doc: "innovation gate of a compass reading (chi-squared, 1 degree of freedom)",
        live: true,
    },
    ParamSpec {
        key: "pose.gate_reset_s",
        min: 0.5,
        max: 600.0,
        unit: "s",
        doc: "after this long of gated inputs the next one is taken as the truth",
        live: true,
    },
    ParamSpec {
        key: "pose.history_s",
        min: 0.0,
        max: 10.0,
        unit: "s",
        doc: "inputs later than this are refused as too late",
        live: false,
    },
    ParamSpec {
        key: "pose.compass_stale_s",
        min: 0.05,
        max: 60.0,
        unit: "s",
        doc: "a compass reading is stale after this long",
        live: true,
    },
    ParamSpec {
        key: "pose.gps_stale_s",
        min: 0.1,
        max: 60.0,
        unit: "s",
        doc: "a fix is stale after this long",
        live: true,
    },
    ParamSpec {
        key: "pose.outage_ellipse_m",
        min: 0.1,
        max: 1000.0,
        unit: "m",
        doc: "with GPS out, go on while the 95 % ellipse's semi-major axis is below this",
        live: true,
    },
];

#[cfg(test)]
mod tests {
    use super::super::Config;
    use super::*;
    use serde_json::Value;

    #[test]
    fn defaults_pass_and_a_reset_shorter_than_staleness_is_refused() {
        assert_eq!(Config::default().check(), vec![]);
        let c = Config::default();
        let r = c.with_param("pose.gate_reset_s", &Value::from(1.0));
        assert!(
            matches!(&r, Err(ConfigIssue::Inconsistent { keys, .. }) if keys.contains("pose.gate_reset_s")),
            "{r:?}"
        );
        let r = c.with_param("pose.gps_gate_chi2", &Value::from(0.5));
        assert!(matches!(r, Err(ConfigIssue::OutOfRange { .. })), "{r:?}");
        let ok = c
            .with_param("pose.outage_ellipse_m", &Value::from(5.0))
            .expect("in range");
        assert_eq!(ok.pose.outage_ellipse_m, 5.0);
    }
}
