//! The configuration as the behaviours use it, resolved once when it is set.
//!
//! Each value is taken from the [`Config`] in the unit the code computes in (radians, m/s).
//! A value that is not finite falls back to the default `scout-types` owns for it: validation
//! refuses such values at every entry point, and this keeps a value that slipped through
//! from turning a comparison into "never" (a NaN margin would switch collision checking off).

use scout_types::config::{
    ArbiterParams, Config, NavMode, NoFixPolicy, RobotParams, SafetyParams, SpeedParams,
};

/// Every parameter the arbiter's layers read.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    pub mode: NavMode,
    // ---- inputs and their freshness
    /// A scan (and its avoidance output) older than this is stale, s.
    pub stale_scan_s: f64,
    /// A sensor frame older than this is stale, s.
    pub stale_link_s: f64,
    /// One scan period plus the configured latency: how long a command stays in force
    /// before the next decision can change it, s.
    pub reaction_s: f64,
    pub no_fix: NoFixPolicy,
    pub no_fix_timeout_s: f64,
    // ---- steering
    pub goal_gamma_threshold_deg: f64,
    pub avoid_turn_gain: f64,
    pub goal_turn_gain: f64,
    /// Rotation in place, rad/s.
    pub turn_rate: f64,
    /// The robot's turn-rate limit, rad/s.
    pub max_turn: f64,
    pub v_max: f64,
    // ---- the robot
    pub max_decel: f64,
    /// Angular acceleration limit: how fast a turn builds up and brakes, rad/s².
    pub angular_accel: f64,
    pub laser_x: f64,
    pub laser_y: f64,
    pub ultrasonic_x: f64,
    // ---- the layers beyond the seed's (full mode)
    pub footprint_check: bool,
    pub hysteresis: bool,
    pub escape: bool,
    pub compass_odometry: bool,
    pub margin: f64,
    pub blind_margin: f64,
    pub enter_avoid_deg: f64,
    pub leave_avoid_deg: f64,
    pub min_dwell_s: f64,
    /// Remembered points are trusted this long (0: no memory), s.
    pub memory_s: f64,
    pub no_progress_s: f64,
    pub progress_m: f64,
    pub max_escapes: u32,
    pub escape_timeout_s: f64,
    pub backoff_speed: f64,
    pub backoff_max_m: f64,
}

fn finite_or(x: f64, default: f64) -> f64 {
    if x.is_finite() { x } else { default }
}

impl Params {
    pub fn new(config: &Config) -> Self {
        let (a, da) = (&config.arbiter, ArbiterParams::default());
        let (s, ds) = (&config.safety, SafetyParams::default());
        let (r, dr) = (&config.robot, RobotParams::default());
        let (sp, dsp) = (&config.speed, SpeedParams::default());
        let scan_period = finite_or(a.scan_period_s, da.scan_period_s).max(0.0);
        Self {
            mode: config.nav.mode,
            stale_scan_s: a.stale_scan_s(),
            stale_link_s: finite_or(a.stale_link_s, da.stale_link_s),
            reaction_s: scan_period + finite_or(s.latency_s, ds.latency_s).max(0.0),
            no_fix: a.no_fix,
            no_fix_timeout_s: finite_or(a.no_fix_timeout_s, da.no_fix_timeout_s),
            goal_gamma_threshold_deg: finite_or(
                a.goal_gamma_threshold_deg,
                da.goal_gamma_threshold_deg,
            ),
            avoid_turn_gain: finite_or(a.avoid_turn_gain, da.avoid_turn_gain),
            goal_turn_gain: finite_or(a.goal_turn_gain, da.goal_turn_gain),
            turn_rate: finite_or(sp.turn_rate_dps, dsp.turn_rate_dps)
                .abs()
                .to_radians(),
            max_turn: finite_or(r.max_turn_rate_dps, dr.max_turn_rate_dps)
                .abs()
                .to_radians(),
            v_max: finite_or(sp.v_max_mps, dsp.v_max_mps).max(0.0),
            max_decel: finite_or(r.max_decel_mps2, dr.max_decel_mps2).max(1e-3),
            angular_accel: finite_or(r.max_angular_accel_dps2, dr.max_angular_accel_dps2)
                .to_radians()
                .max(1e-3),
            laser_x: finite_or(r.laser_x_m, dr.laser_x_m),
            laser_y: finite_or(r.laser_y_m, dr.laser_y_m),
            ultrasonic_x: finite_or(r.ultrasonic_x_m, dr.ultrasonic_x_m),
            footprint_check: s.footprint_check,
            hysteresis: s.hysteresis,
            escape: s.escape,
            compass_odometry: s.compass_odometry,
            margin: finite_or(s.margin_m, ds.margin_m).max(0.0),
            blind_margin: finite_or(s.blind_margin_m, ds.blind_margin_m).max(0.0),
            enter_avoid_deg: finite_or(s.enter_avoid_deg, ds.enter_avoid_deg),
            leave_avoid_deg: finite_or(s.leave_avoid_deg, ds.leave_avoid_deg),
            min_dwell_s: finite_or(s.min_dwell_s, ds.min_dwell_s).max(0.0),
            memory_s: finite_or(s.memory_s, ds.memory_s).clamp(0.0, 3600.0),
            no_progress_s: finite_or(s.no_progress_s, ds.no_progress_s),
            progress_m: finite_or(s.progress_m, ds.progress_m).max(0.0),
            max_escapes: s.max_escapes,
            escape_timeout_s: finite_or(s.escape_timeout_s, ds.escape_timeout_s),
            backoff_speed: finite_or(s.backoff_speed_mps, ds.backoff_speed_mps).abs(),
            backoff_max_m: finite_or(s.backoff_max_m, ds.backoff_max_m).max(0.0),
        }
    }

    /// Whether the layers beyond the seed's (footprint safety, memory, escape) run.
    pub fn full(&self) -> bool {
        self.mode.layered()
    }
}

#[cfg(test)]
mod tests {
    use super::Params;
    use scout_types::config::Config;

    #[test]
    fn a_value_that_is_not_finite_falls_back_to_its_default() {
        let mut c = Config::default();
        let defaults = Params::new(&c);
        c.safety.margin_m = f64::NAN;
        c.robot.max_turn_rate_dps = f64::INFINITY;
        let p = Params::new(&c);
        assert_eq!(p.margin, defaults.margin);
        assert_eq!(p.max_turn, defaults.max_turn);
    }
}
