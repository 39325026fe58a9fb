//! NMEA ingestion, fix acceptance and the GPS goal navigator (spec §5).
//!
//! # Layout
//! - [`geodesy`]: bearing and distance on the WGS84 ellipsoid or a local east-north plane.
//! - [`navigator`]: [`GoalNavigator`], the sans-I/O goal seeker over an ordered waypoint list.
//! - [`framer`]: [`NmeaFramer`], bytes to checksummed sentences, errors with their position.
//! - [`assembler`]: [`FixAssembler`], parsed sentences of any talker to epochs.
//! - [`acceptance`]: [`FixAcceptance`], the trust rules, hysteresis and jump rejection.

pub mod acceptance;
pub mod assembler;
pub mod framer;
pub mod geodesy;
pub mod navigator;

pub use acceptance::{FixAcceptance, Rejection};
pub use assembler::{Epoch, EpochFlags, FixAssembler};
pub use framer::{FrameError, FrameErrorKind, Framed, NmeaFramer};
pub use navigator::{GoalNavigator, HeadingReading};
