//! The host <-> ARM board protocol, shared with the board's firmware (`no_std`, no allocation).
//!
//! Every message is a postcard-encoded enum ([`BoardToHost`], [`HostToBoard`]) followed by a
//! CRC-32C, COBS-encoded and ended by a `0x00` delimiter. `docs/arm-link.md` is the byte-by-byte
//! description for a firmware author; this crate is its reference implementation.
//!
//! # Layout
//! - [`msg`]: the messages, in wire units (mm, mA, mV, centidegrees, mm/s).
//! - [`frame`]: [`encode`] a message into a frame; [`FrameAccumulator`], the sans-I/O
//!   receiver that resynchronises at the next delimiter and reports each bad frame.
//! - [`watchdog`]: the [`Watchdog`] rule both ends keep (the board stops the motors when a
//!   drive command's time-to-live runs out).
//!
//! # Features
//! - `std`: [`FrameAccumulator::feed_all`] (collects into a `Vec`). Everything else builds
//!   with `--no-default-features` for the firmware.
#![cfg_attr(not(feature = "std"), no_std)]

pub mod frame;
pub mod msg;
pub mod watchdog;

pub use frame::{
    BadFrame, CRC, CRC_LEN, DELIMITER, Feed, FrameAccumulator, FrameError, LinkError,
    MAX_FRAME_LEN, MAX_MESSAGE_LEN, decode_frame, encode,
};
pub use msg::{
    BoardToHost, Drive, Fault, FirmwareVersion, FrameErrorKind, Hello, HostToBoard, InnerEnum,
    Message, NMEA_CHUNK_MAX, NmeaBytes, SensorFrame,
};
pub use watchdog::Watchdog;

/// The protocol version this crate speaks. Host and board must speak the same one: the host
/// refuses a board whose [`Hello::protocol`] differs. Bump on any change to a message.
pub const PROTOCOL_VERSION: u16 = 1;

/// The default time-to-live of a drive command, ms: the board stops the motors when no new
/// command arrives within it.
pub const DEFAULT_DRIVE_TTL_MS: u16 = 250;

/// The board sends a [`SensorFrame`] this often, ms (20 Hz).
pub const SENSOR_PERIOD_MS: u32 = 50;

/// Whether a board speaking `board_protocol` can be driven by this host.
pub const fn is_compatible(board_protocol: u16) -> bool {
    board_protocol == PROTOCOL_VERSION
}
