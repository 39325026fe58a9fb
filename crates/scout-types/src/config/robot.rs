//! `[robot]`: the platform: footprint, wheel track, limits, sensor mounts.
//! Used by the arbiter (mixing, safety) and the simulator. `config/robots/*.toml` override it.

use super::{ConfigIssue, ParamSpec};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotParams {
    /// Footprint length along x, m.
    pub length_m: f64,
    /// Footprint width along y, m.
    pub width_m: f64,
    /// Offset of the footprint centre ahead of the rotation centre, m.
    pub footprint_offset_x_m: f64,
    /// Effective distance between left and right wheels for skid-steer mixing, m.
    pub track_m: f64,
    /// Fastest wheel speed, m/s.
    pub max_wheel_speed_mps: f64,
    /// Forward acceleration limit, m/s².
    pub max_accel_mps2: f64,
    /// Braking limit, m/s².
    pub max_decel_mps2: f64,
    /// Angular acceleration limit, deg/s².
    pub max_angular_accel_dps2: f64,
    /// Highest turn rate, deg/s.
    pub max_turn_rate_dps: f64,
    /// Laser position ahead of the rotation centre, m.
    pub laser_x_m: f64,
    /// Laser position left of the rotation centre, m.
    pub laser_y_m: f64,
    /// Ultrasonic sensors' position ahead of the rotation centre, m.
    pub ultrasonic_x_m: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        // The seed's six-wheel rover, close to the BARN Jackal in size.
        Self {
            length_m: 0.50,
            width_m: 0.43,
            footprint_offset_x_m: 0.0,
            track_m: 0.38,
            max_wheel_speed_mps: 1.0,
            max_accel_mps2: 1.0,
            max_decel_mps2: 2.0,
            max_angular_accel_dps2: 360.0,
            max_turn_rate_dps: 90.0,
            laser_x_m: 0.12,
            laser_y_m: 0.0,
            ultrasonic_x_m: 0.25,
        }
    }
}

impl RobotParams {
    pub(super) fn check(&self, issues: &mut Vec<ConfigIssue>) {
        if self.track_m > self.width_m + 0.2 {
            issues.push(ConfigIssue::Inconsistent {
                keys: "robot.track_m, robot.width_m".into(),
                message: format!(
                    "track {} m is wider than the robot ({} m)",
                    self.track_m, self.width_m
                ),
            });
        }
    }
}

pub(super) const SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "robot.length_m",
        min: 0.05,
        max: 5.0,
        unit: "m",
        doc: "footprint length",
        live: false,
    },
    ParamSpec {
        key: "robot.width_m",
        min: 0.05,
        max: 5.0,
        unit: "m",
        doc: "footprint width",
        live: false,
    },
    ParamSpec {
        key: "robot.footprint_offset_x_m",
        min: -2.0,
        max: 2.0,
        unit: "m",
        doc: "footprint centre ahead of the rotation centre",
        live: false,
    },
    ParamSpec {
        key: "robot.track_m",
        min: 0.05,
        max: 5.0,
        unit: "m",
        doc: "effective wheel track for skid-steer mixing",
        live: false,
    },
    ParamSpec {
        key: "robot.max_wheel_speed_mps",
        min: 0.01,
        max: 10.0,
        unit: "m/s",
        doc: "fastest wheel speed",
        live: false,
    },
    ParamSpec {
        key: "robot.max_accel_mps2",
        min: 0.01,
        max: 20.0,
        unit: "m/s²",
        doc: "forward acceleration limit",
        live: true,
    },
    ParamSpec {
        key: "robot.max_decel_mps2",
        min: 0.01,
        max: 20.0,
        unit: "m/s²",
        doc: "braking limit",
        live: true,
    },
    ParamSpec {
        key: "robot.max_angular_accel_dps2",
        min: 1.0,
        max: 5000.0,
        unit: "deg/s²",
        doc: "angular acceleration limit",
        live: true,
    },
    ParamSpec {
        key: "robot.max_turn_rate_dps",
        min: 1.0,
        max: 720.0,
        unit: "deg/s",
        doc: "highest turn rate",
        live: true,
    },
    ParamSpec {
        key: "robot.laser_x_m",
        min: -2.0,
        max: 2.0,
        unit: "m",
        doc: "laser ahead of the rotation centre",
        live: false,
    },
    ParamSpec {
        key: "robot.laser_y_m",
        min: -2.0,
        max: 2.0,
        unit: "m",
        doc: "laser left of the rotation centre",
        live: false,
    },
    ParamSpec {
        key: "robot.ultrasonic_x_m",
        min: -2.0,
        max: 2.0,
        unit: "m",
        doc: "ultrasonic sensors ahead of the rotation centre",
        live: false,
    },
];
