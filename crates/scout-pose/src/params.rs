//! What the estimator needs of the configuration: the `[pose]` section, and the keys of other
//! sections it shares (the compass's declination and mount offset, the track width, the
//! board's drive watchdog).

use crate::ekf::{Motion, ProcessNoise};
use scout_types::FixQuality;
use scout_types::config::{Config, DeclinationSource, PoseParams, declination_deg};
use std::time::Duration;

/// A fix without an HDOP is weighted as one of this HDOP: a middling fix, neither trusted
/// like a good one nor thrown away.
const HDOP_UNKNOWN: f64 = 2.0;

/// The slowest commanded speed at which the receiver's speed over ground teaches the slip, m/s.
const SOG_MIN_MPS: f64 = 0.2;
/// The fastest commanded turn at which it does, rad/s.
const SOG_MAX_TURN_RPS: f64 = 0.5;

/// The estimator's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorParams {
    pub pose: PoseParams,
    /// `gps.declination_deg`: magnetic to true north, as configured.
    pub declination_deg: f64,
    /// `gps.declination_source`: whether the receiver's RMC variation replaces it.
    pub declination_source: DeclinationSource,
    /// `gps.mount_offset_deg`: the compass's mounting error.
    pub mount_offset_deg: f64,
    /// `robot.track_m`: turns wheel speeds into a turn rate.
    pub track_m: f64,
    /// `arm.drive_ttl_ms`: a drive input older than this is reported stale (the arbiter, which
    /// commands at every decision, has fallen silent), though the board goes on with it.
    pub drive_stale: Duration,
}

impl Default for EstimatorParams {
    fn default() -> Self {
        Self::from_config(&Config::default())
    }
}

impl EstimatorParams {
    pub fn from_config(c: &Config) -> Self {
        Self {
            pose: c.pose.clone(),
            declination_deg: c.gps.declination_deg,
            declination_source: c.gps.declination_source,
            mount_offset_deg: c.gps.mount_offset_deg,
            track_m: c.robot.track_m,
            drive_stale: Duration::from_millis(u64::from(c.arm.drive_ttl_ms)),
        }
    }

    /// The declination applied to the compass, deg, with the receiver's variation
    /// `receiver_deg` (the same rule as `GpsParams::declination`).
    pub fn declination(&self, receiver_deg: Option<f64>) -> f64 {
        declination_deg(self.declination_source, self.declination_deg, receiver_deg)
    }

    pub(crate) fn process_noise(&self) -> ProcessNoise {
        let p = &self.pose;
        ProcessNoise {
            position: p.speed_noise * p.speed_noise,
            yaw: p.turn_noise_deg.to_radians().powi(2),
            slip: p.slip_walk * p.slip_walk,
            bias: p.bias_walk_deg.to_radians().powi(2),
            bias_per_amp: p.bias_per_amp_walk_deg.to_radians().powi(2),
            gps_bias_var: self.gps_bias_var(),
            gps_bias_tau_s: p.gps_bias_tau_s,
        }
    }

    /// The prior variance per axis of the fixes' wandering bias, m².
    pub(crate) fn gps_bias_var(&self) -> f64 {
        self.pose.gps_bias_sd_m * self.pose.gps_bias_sd_m
    }

    /// The variance of the receiver's speed over ground as a measure of the forward slip,
    /// m²/s², under the wheel motion in force; `None` where it measures something else:
    /// slower than `SOG_MIN_MPS` (a receiver's speed is noise near standstill, and some hold
    /// it at 0 there), reversing (the speed has no sign), or turning faster than
    /// `SOG_MAX_TURN_RPS` (the antenna, off the turning centre, moves with the turn).
    pub(crate) fn speed_var(&self, motion: Motion) -> Option<f64> {
        let sd = self.pose.gps_speed_noise_mps;
        (sd > 0.0 && motion.linear >= SOG_MIN_MPS && motion.angular.abs() <= SOG_MAX_TURN_RPS)
            .then_some(sd * sd)
    }

    pub(crate) fn compass_var(&self) -> f64 {
        self.pose.compass_noise_deg.to_radians().powi(2)
    }

    /// The variance per axis of a fix, m²: the HDOP times the noise at HDOP 1, times what the
    /// fix's quality is worth. The quality factors are typical of the receivers the rover
    /// carries: DGPS (SBAS) about halves the error, an RTK float solution is good to a few
    /// decimetres, a fixed one to centimetres.
    pub(crate) fn gps_var(&self, hdop: Option<f64>, quality: FixQuality) -> f64 {
        let factor = match quality {
            FixQuality::RtkFixed => 0.05,
            FixQuality::RtkFloat => 0.3,
            FixQuality::Dgps => 0.6,
            _ => 1.0,
        };
        let sd = self.pose.gps_noise_m * hdop.unwrap_or(HDOP_UNKNOWN) * factor;
        sd * sd
    }

    pub(crate) fn gate_reset(&self) -> Duration {
        Duration::try_from_secs_f64(self.pose.gate_reset_s).unwrap_or(Duration::from_secs(5))
    }

    pub(crate) fn history(&self) -> Duration {
        Duration::try_from_secs_f64(self.pose.history_s).unwrap_or(Duration::ZERO)
    }

    pub(crate) fn compass_stale(&self) -> Duration {
        Duration::try_from_secs_f64(self.pose.compass_stale_s).unwrap_or(Duration::from_secs(1))
    }

    pub(crate) fn gps_stale(&self) -> Duration {
        Duration::try_from_secs_f64(self.pose.gps_stale_s).unwrap_or(Duration::from_secs(2))
    }
}
