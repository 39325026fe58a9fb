//! SICK TiM driver: CoLa A/B, LMDscandata, USB (nusb) and TCP, device emulator.
//!
//! # Layout
//! - [`cola`]: stream framers for CoLa A (`STX … ETX`) and CoLa B (magic, length, XOR) that
//!   keep state across reads and resync after garbage or a bad checksum.
//! - [`telegram`]: the SOPAS telegram codec (command type, name, typed arguments) and the
//!   `sFA` error names.
//! - [`scandata`]: the LMDscandata parser (walks by counts, checks §3.3) and the conversion
//!   to a robot-frame [`scout_types::Scan`].
//! - [`session`]: the device session as a state machine (identify, firmware check, stream
//!   or poll, timeouts, resync, stop), bytes and time in, [`session::Event`]s out.
//! - [`error`]: [`DecodeError`], [`FrameError`], [`LaserError`].
//!
//! Everything above is sans-I/O: plain functions over bytes, used alike by the driver, the
//! emulator, `scout tim decode`, the fuzz targets and the benchmarks.

pub mod cola;
pub mod error;
pub mod scandata;
pub mod session;
pub mod telegram;

pub use cola::{Dialect, Frame, Framer};
pub use error::{DecodeError, FrameError, LaserError};
pub use scandata::{LmdScanData, ScanOptions, decode_scan};
pub use telegram::{Arg, SopasError, Telegram};
