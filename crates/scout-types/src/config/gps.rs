//! `[gps]`: GPS input, fix acceptance and the goal navigator. Owned by `scout-gps`.

use super::{ConfigIssue, ParamSpec};
use serde::{Deserialize, Serialize};

/// Where NMEA comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GpsSource {
    /// Passed through by the ARM board on its link.
    #[default]
    Link,
    /// A receiver on a serial port of the main computer.
    Serial,
}

/// How bearing and distance are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Geodesy {
    /// Geodesic on the WGS84 ellipsoid (exact at any distance).
    #[default]
    Ellipsoid,
    /// Local east-north plane around the robot (fast; fine below a few km).
    Plane,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GpsParams {
    pub source: GpsSource,
    /// Serial port of the receiver (source = "serial").
    pub serial_path: String,
    pub serial_baud: u32,
    pub geodesy: Geodesy,
    /// Magnetic declination, degrees, east positive.
    pub declination_deg: f64,
    /// Compass mount offset, degrees, added to the heading.
    pub mount_offset_deg: f64,
    /// A waypoint is reached within this radius, m.
    pub arrival_radius_m: f64,
    /// Fewest satellites for a fix to count.
    pub min_satellites: u32,
    /// Highest HDOP for a fix to count.
    pub max_hdop: f64,
    /// Good fixes in a row (seconds of epochs) before the position is trusted, s.
    pub trust_after_s: f64,
    /// Bad epochs in a row before trust is withdrawn, s.
    pub distrust_after_s: f64,
    /// A jump implying more than this speed is rejected, m/s.
    pub max_jump_speed_mps: f64,
    /// A fix older than this is no longer used for navigation, s.
    pub max_fix_age_s: f64,
}

impl Default for GpsParams {
    fn default() -> Self {
        Self {
            source: GpsSource::Link,
            serial_path: "/dev/ttyACM0".into(),
            serial_baud: 9600,
            geodesy: Geodesy::Ellipsoid,
            declination_deg: 0.0,
            mount_offset_deg: 0.0,
            arrival_radius_m: 1.5,
            min_satellites: 6,
            max_hdop: 2.5,
            trust_after_s: 3.0,
            distrust_after_s: 2.0,
            max_jump_speed_mps: 5.0,
            max_fix_age_s: 2.0,
        }
    }
}

impl GpsParams {
    pub(super) fn check(&self, _issues: &mut Vec<ConfigIssue>) {}
}

pub(super) const SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "gps.serial_baud",
        min: 1200.0,
        max: 921600.0,
        unit: "baud",
        doc: "receiver baud rate",
        live: false,
    },
    ParamSpec {
        key: "gps.declination_deg",
        min: -180.0,
        max: 180.0,
        unit: "deg",
        doc: "magnetic declination, east positive",
        live: true,
    },
    ParamSpec {
        key: "gps.mount_offset_deg",
        min: -180.0,
        max: 180.0,
        unit: "deg",
        doc: "compass mount offset",
        live: true,
    },
    ParamSpec {
        key: "gps.arrival_radius_m",
        min: 0.1,
        max: 100.0,
        unit: "m",
        doc: "waypoint reached within this radius",
        live: true,
    },
    ParamSpec {
        key: "gps.min_satellites",
        min: 0.0,
        max: 64.0,
        unit: "",
        doc: "fewest satellites for a usable fix",
        live: true,
    },
    ParamSpec {
        key: "gps.max_hdop",
        min: 0.5,
        max: 50.0,
        unit: "",
        doc: "highest HDOP for a usable fix",
        live: true,
    },
    ParamSpec {
        key: "gps.trust_after_s",
        min: 0.0,
        max: 60.0,
        unit: "s",
        doc: "good epochs in a row before trusting",
        live: true,
    },
    ParamSpec {
        key: "gps.distrust_after_s",
        min: 0.0,
        max: 60.0,
        unit: "s",
        doc: "bad epochs in a row before distrusting",
        live: true,
    },
    ParamSpec {
        key: "gps.max_jump_speed_mps",
        min: 0.5,
        max: 100.0,
        unit: "m/s",
        doc: "reject jumps implying a faster speed",
        live: true,
    },
    ParamSpec {
        key: "gps.max_fix_age_s",
        min: 0.1,
        max: 60.0,
        unit: "s",
        doc: "oldest fix still used",
        live: true,
    },
];
