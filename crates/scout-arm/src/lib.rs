//! The ARM board link: the actor that connects to the board (serial or TCP), handshakes,
//! publishes its sensors and NMEA, and keeps its motor watchdog fed with drive commands; and
//! an emulated board for the simulator and the tests.
//!
//! # Layout
//! - [`actor`]: [`ArmHandle::spawn`], the connection loop (connect under a timeout, hello
//!   handshake with version check, capped exponential backoff, stop at shutdown).
//! - [`session`]: [`HostSession`], the host side of the protocol without I/O (bytes ->
//!   [`LinkEvent`]s and health counts; drive commands -> messages; once connected, the one
//!   deadline of the timers and what is due at it).
//! - [`timing`]: the link's timers without a clock, from `[arm]`: the drive rule (a command
//!   goes out when it changes and again each repeat period, nothing else), the heartbeat
//!   and the silence limit.
//! - [`bad_frames`]: [`BadFrameLog`], the rate limit of the warnings about bad frames from
//!   the board (the first at once, then one summary per 10 s at most).
//! - [`convert`]: wire units <-> SI (mm -> m, mA -> A, mV -> V, centidegrees -> degrees,
//!   m/s -> mm/s wheel speeds).
//! - [`serial`]: [`SerialConnector`] (tokio-serial); TCP is `scout_types::io::TcpConnector`.
//! - [`mod@probe`]: [`probe()`] for `scout arm probe` and pre-flight checks.
//! - [`emulator`]: [`emulator::BoardEmulator`] (sans-I/O board model) and
//!   [`emulator::serve`] (runs it on any byte stream).
//! - `link` (private): one open connection, shared by the actor and the probe.
//!
//! The wire protocol itself is the `no_std` crate `scout_link`, shared with the firmware;
//! `docs/arm-link.md` describes it byte by byte.

pub mod actor;
pub mod bad_frames;
pub mod convert;
pub mod emulator;
mod error;
mod link;
pub mod probe;
pub mod serial;
pub mod session;
pub mod timing;

pub use actor::{ArmChannels, ArmHandle};
pub use bad_frames::{BadFrameLog, BadFrameWarning};
pub use error::ArmError;
pub use probe::{Probe, probe};
pub use serial::SerialConnector;
pub use session::{BoardIdentity, HostSession, LinkEvent, TimerAction};
pub use timing::Timing;
