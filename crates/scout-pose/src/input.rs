//! The estimator's inputs, checked: each built from the message it comes in, refused with a
//! [`PoseError`] naming what was wrong.

use crate::error::PoseError;
use crate::params::EstimatorParams;
use scout_types::angle::true_heading_deg;
use scout_types::{DriveCommand, GeoPoint, GpsFix, Sensors, Stamp};

/// The wheel motion in force from `stamp` on: the process model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveInput {
    pub stamp: Stamp,
    /// Forward speed the wheels give, m/s.
    pub linear: f64,
    /// Turn rate the wheels give, rad/s, counter-clockwise positive.
    pub angular: f64,
}

impl DriveInput {
    /// From left and right wheel speeds (commanded, or measured where the board reports
    /// them), m/s forward positive, on a skid-steer of track `track_m`.
    pub fn from_wheels(
        stamp: Stamp,
        left: f64,
        right: f64,
        track_m: f64,
    ) -> Result<Self, PoseError> {
        let left = finite("drive", "left wheel speed", left, "a finite speed in m/s")?;
        let right = finite("drive", "right wheel speed", right, "a finite speed in m/s")?;
        if !track_m.is_finite() || track_m <= 0.0 {
            return Err(PoseError::Invalid {
                input: "drive",
                field: "robot.track_m",
                value: track_m,
                valid: "a positive track width in m",
            });
        }
        Ok(Self {
            stamp,
            linear: 0.5 * (left + right),
            angular: (right - left) / track_m,
        })
    }

    /// From the arbiter's command: its wheel speeds, which are what the board drives (after
    /// the mixer's saturation, unlike its body speeds).
    pub fn from_command(cmd: &DriveCommand, params: &EstimatorParams) -> Result<Self, PoseError> {
        Self::from_wheels(cmd.stamp, cmd.left.0, cmd.right.0, params.track_m)
    }
}

/// A compass reading with the motor current of the same sensor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompassInput {
    pub stamp: Stamp,
    /// True bearing the compass gives, rad clockwise from north (declination and mount offset
    /// applied; the bias the estimator learns is what is left).
    pub bearing: f64,
    /// The six motors' current, A.
    pub motor_amps: f64,
}

impl CompassInput {
    /// From a sensor frame, with the magnetic variation the receiver last reported
    /// (`gps.declination_source` decides whether it applies); `Ok(None)` when the board
    /// reports the compass as failed.
    pub fn from_sensors(
        s: &Sensors,
        params: &EstimatorParams,
        receiver_variation_deg: Option<f64>,
    ) -> Result<Option<Self>, PoseError> {
        let Some(heading) = s.heading else {
            return Ok(None);
        };
        let magnetic = finite("compass", "heading", heading.magnetic_deg, "0 to 360 deg")?;
        let amps = finite(
            "compass",
            "motor current",
            s.currents.motors.0,
            "a finite current in A",
        )?;
        Ok(Some(Self {
            stamp: s.stamp,
            bearing: true_heading_deg(
                magnetic,
                params.declination(receiver_variation_deg),
                params.mount_offset_deg,
            )
            .to_radians(),
            motor_amps: amps,
        }))
    }
}

/// A fix the acceptance stage trusted, with the variance it is weighted by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixInput {
    pub stamp: Stamp,
    pub position: GeoPoint,
    /// Variance per axis, m².
    pub var: f64,
    /// The receiver's speed over ground, m/s, when it gave a usable one.
    pub speed: Option<f64>,
}

impl FixInput {
    /// From a judged fix: only a trusted fix with a measured position enters.
    pub fn from_fix(fix: &GpsFix, params: &EstimatorParams) -> Result<Self, PoseError> {
        if !fix.trusted {
            return Err(PoseError::Untrusted {
                reason: fix
                    .distrust
                    .clone()
                    .unwrap_or_else(|| "no reason given".into()),
            });
        }
        let Some(position) = fix.position else {
            return Err(PoseError::NoPosition {
                what: "no position",
            });
        };
        if !fix.quality.is_measured() {
            return Err(PoseError::NoPosition {
                what: "a quality that is not a measurement (estimated, manual or simulated)",
            });
        }
        if GeoPoint::new(position.lat_deg, position.lon_deg).is_none() {
            return Err(PoseError::Invalid {
                input: "gps",
                field: "latitude/longitude",
                value: if position.lat_deg.is_finite() {
                    position.lon_deg
                } else {
                    position.lat_deg
                },
                valid: "latitude −90 to 90, longitude −180 to 180 deg",
            });
        }
        if let Some(h) = fix.hdop
            && !(h > 0.0 && h.is_finite())
        {
            return Err(PoseError::Invalid {
                input: "gps",
                field: "HDOP",
                value: h,
                valid: "a positive HDOP",
            });
        }
        Ok(Self {
            stamp: fix.stamp,
            position,
            var: params.gps_var(fix.hdop, fix.quality),
            speed: fix
                .speed
                .map(|s| s.0)
                .filter(|s| s.is_finite() && *s >= 0.0),
        })
    }
}

fn finite(
    input: &'static str,
    field: &'static str,
    value: f64,
    valid: &'static str,
) -> Result<f64, PoseError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PoseError::Invalid {
            input,
            field,
            value,
            valid,
        })
    }
}
