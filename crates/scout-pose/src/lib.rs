//! The pose estimator: one estimate of where the robot is, which way it faces and how sure
//! that is, from the wheel speeds, the compass (with the motor current that bends it) and the
//! trusted GPS fixes. `docs/pose.md` describes the model.
//!
//! # Layout
//! Sans-I/O cores (no channels, sockets or clocks; the actor, the simulator and the benchmark
//! call these):
//! - [`ekf`]: [`ekf::Ekf`], the extended Kalman filter on `nalgebra`: the state (position,
//!   heading, the slip factors of speed and turn rate, the compass bias as an offset and a
//!   coefficient per ampere, the fixes' wandering bias), the process model, the compass and
//!   GPS updates (position, and the receiver's speed over ground for the forward slip), the
//!   gate.
//! - [`core`]: [`core::Core`], one input applied in time order: the filter's start, the drive
//!   in force, the gate's runs and resets.
//! - [`history`]: [`history::History`], late inputs applied at their own time by re-running
//!   a short, bounded history.
//! - [`input`]: the inputs, checked, built from `DriveCommand`, `Sensors` and `GpsFix`.
//! - [`frame`]: [`frame::LocalFrame`], the east-north frame at the first trusted fix.
//! - [`params`]: [`EstimatorParams`], the `[pose]` section and the keys it shares.
//! - [`estimator`]: [`Estimator`], the above together: inputs in, a
//!   [`PoseEstimate`](scout_types::pose::PoseEstimate) out, the staleness deadline.
//!
//! The actor shell: [`actor`], [`PoseHandle::spawn`] with its [`PoseChannels`].
//!
//! The crate's error type is [`PoseError`] (module `error`).

pub mod actor;
pub mod core;
pub mod ekf;
pub mod error;
pub mod estimator;
pub mod frame;
pub mod history;
pub mod input;
pub mod params;

pub use actor::{PoseChannels, PoseHandle};
pub use core::Outcome;
pub use error::PoseError;
pub use estimator::Estimator;
pub use input::{CompassInput, DriveInput, FixInput};
pub use params::EstimatorParams;
