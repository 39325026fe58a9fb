//! The configuration of a BARN run: the robot profile over the config, exact positioning.

use crate::BenchError;
use scout_types::config::Config;
use scout_types::limited::read_string_limited;
use std::path::Path;

/// A robot profile is a few sections of config: a file larger than this is not one.
const MAX_PROFILE_BYTES: u64 = 1 << 20;

/// The robot profile applied to a config: the sections the profile file has.
pub fn apply_profile(config: &Config, profile: &Path) -> Result<Config, BenchError> {
    let text = read_string_limited(profile, "robot profile", MAX_PROFILE_BYTES, None)?;
    scout_sim::profile::apply(config, &text, &profile.display().to_string())
        .map_err(BenchError::Profile)
}

/// The BARN configuration: exact positioning unless `gps_noise`.
pub fn barn_config(config: &Config, gps_noise: bool) -> Config {
    let mut c = config.clone();
    if !gps_noise {
        c.sim.gps_noise = false;
        c.sim.compass_noise_deg = 0.0;
        c.sim.compass_bias_per_amp_deg = 0.0;
        c.gps.declination_deg = c.sim.declination_deg;
    }
    // Stop inside the 1 m success radius.
    c.gps.arrival_radius_m = c.gps.arrival_radius_m.min(0.5);
    c
}
