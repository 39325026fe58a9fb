//! Subsumption arbiter, footprint safety layer and drive shaping (spec §6, issue 8).
//!
//! # Layout
//! - [`arbiter`]: the sans-I/O core. [`Arbiter::step`] takes [`ArbiterInputs`] (the latest
//!   scan, avoidance, goal direction, sensors, link and laser state, e-stop) and the time, and
//!   returns the [`DriveCommand`](scout_types::DriveCommand) and the
//!   [`DecisionTrace`](scout_types::DecisionTrace). Layers, highest first: emergency stop,
//!   safety stop (stale or missing inputs), the footprint safety layer with back-off and
//!   boxed-in, pocket escape, collision avoidance, goal seeking, goal reached, no-fix policy,
//!   idle. `nav.mode = "seed"` runs only the seed's layers.
//! - [`geometry`]: poses, the footprint rectangle, constant-curvature sweeps and the swept
//!   footprint check (sampled densely enough to be exact within a stated tolerance).
//! - [`memory`]: dead reckoning (commanded motion, compass heading) and the short memory of
//!   obstacle points in the odometry frame.
//! - [`shaping`]: acceleration and turn-rate limits, skid-steer mixing, wheel saturation.
//! - [`actor`]: [`ArbiterHandle::spawn`], the thin Tokio shell: decides on every new avoidance
//!   output and on a periodic tick, publishes drive and trace, stops on cancellation.
//!
//! The geometry and the parameters are described in `docs/safety.md`.

pub mod actor;
pub mod arbiter;
pub mod geometry;
pub mod memory;
pub mod shaping;

pub use actor::{ArbiterChannels, ArbiterHandle};
pub use arbiter::{Arbiter, ArbiterInputs, EscapeState, Handover};

/// What can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ArbiterError {
    /// The configuration does not pass `Config::check`; the arbiter would not start on it.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
}

impl Arbiter {
    /// Like [`Arbiter::new`], but refuses a configuration that fails `Config::check`.
    pub fn try_new(config: &scout_types::config::Config) -> Result<Self, ArbiterError> {
        let issues = config.check();
        if issues.is_empty() {
            Ok(Self::new(config))
        } else {
            Err(ArbiterError::InvalidConfig(
                issues
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join("; "),
            ))
        }
    }
}
