//! The messages, in wire units (the units the board measures in: mm, mA, mV, centidegrees).
//!
//! Conversion to SI is the host's job (`scout-arm`), so the firmware never needs floats.
//! postcard encodes an enum as its variant index (varint) followed by the variant's fields in
//! declaration order; integers other than `u8`/`i8` are varints (signed ones zigzag). **The
//! order of variants and fields is therefore the protocol**: append, never reorder, and bump
//! [`PROTOCOL_VERSION`](crate::PROTOCOL_VERSION) on any change. `docs/arm-link.md` lists
//! every byte.

use serde::{Deserialize, Serialize};

/// Most NMEA bytes one [`BoardToHost::Nmea`] message carries. A sentence is at most 82
/// characters, so a chunk holds at least one whole sentence, but chunks may split sentences:
/// the host frames sentences itself.
pub const NMEA_CHUNK_MAX: usize = 128;

/// A bounded chunk of raw NMEA bytes.
pub type NmeaBytes = heapless::Vec<u8, NMEA_CHUNK_MAX>;

/// A firmware version, `major.minor.patch`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
pub struct FirmwareVersion {
    pub major: u8,
    pub minor: u8,
    pub patch: u8,
}

impl core::fmt::Display for FirmwareVersion {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}.{}.{}", self.major, self.minor, self.patch)
    }
}

/// The board's introduction: sent at boot and in answer to every [`HostToBoard::Heartbeat`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Hello {
    /// The protocol the board speaks; the host refuses a board whose version differs from
    /// its own [`PROTOCOL_VERSION`](crate::PROTOCOL_VERSION).
    pub protocol: u16,
    pub firmware: FirmwareVersion,
}

/// One sample of every board sensor. The board sends one every 50 ms (20 Hz).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SensorFrame {
    /// Increments by one per sensor frame (wrapping); a jump means lost frames.
    pub seq: u32,
    /// The board clock, milliseconds since its boot (wrapping).
    pub board_time_ms: u32,
    /// Compass heading, hundredths of a degree clockwise from magnetic north, `0..36000`.
    /// `None` when the compass does not answer.
    pub compass_cdeg: Option<u16>,
    /// Ultrasonic ranges front-left, front, front-right, millimetres; `0` = no echo.
    pub ultrasonic_mm: [u16; 3],
    /// Current of the main computer and the board, milliamperes.
    pub electronics_ma: i32,
    /// Current of the six motors together, milliamperes (negative while braking back).
    pub motors_ma: i32,
    /// Battery voltage, millivolts.
    pub battery_mv: u16,
}

/// Why a received frame was rejected, without the details (the board reports it back in
/// [`Fault::BadHostFrame`]; the host counts errors under [`FrameErrorKind::as_str`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FrameErrorKind {
    /// More bytes than [`MAX_FRAME_LEN`](crate::MAX_FRAME_LEN) before a delimiter.
    TooLong,
    /// Not valid COBS.
    Cobs,
    /// Too short to hold a message and its CRC.
    TooShort,
    /// The CRC does not match.
    Crc,
    /// The CRC matched but the bytes are not a message (unknown variant, bad field).
    Decode,
    /// A valid message followed by extra bytes before the CRC.
    TrailingBytes,
}

impl FrameErrorKind {
    /// A short stable name, used as the key of error counts ("crc", "cobs", ...).
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::TooLong => "too-long",
            Self::Cobs => "cobs",
            Self::TooShort => "too-short",
            Self::Crc => "crc",
            Self::Decode => "decode",
            Self::TrailingBytes => "trailing-bytes",
        }
    }
}

/// Something the board wants the host to know about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Fault {
    /// The watchdog stopped the motors: no drive command arrived within its TTL.
    /// `last_seq` is the sequence number of the `Drive` whose time ran out (the last one
    /// received).
    WatchdogStop { last_seq: u32 },
    /// The board rejected a frame from the host.
    BadHostFrame { reason: FrameErrorKind },
    /// The compass stopped answering.
    CompassFailed,
    /// An ultrasonic sensor (0 = front-left, 1 = front, 2 = front-right) stopped answering.
    UltrasonicFailed { sensor: u8 },
    /// The motor current exceeded the board's limit; the board stopped the motors.
    MotorOvercurrent { motors_ma: i32 },
    /// The battery voltage is below the board's limit.
    LowBattery { battery_mv: u16 },
    /// The GPS UART overflowed on the board; `dropped` bytes were lost.
    GpsOverflow { dropped: u16 },
    /// The board restarted after a brown-out.
    BrownOutReset,
    /// A board-specific fault code.
    Other { code: u16 },
}

/// Board -> host.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum BoardToHost {
    /// Variant 0.
    Hello(Hello),
    /// Variant 1.
    Sensors(SensorFrame),
    /// Variant 2: bytes from the GPS receiver as they arrived, at most [`NMEA_CHUNK_MAX`].
    Nmea(NmeaBytes),
    /// Variant 3.
    Fault(Fault),
}

/// A wheel command: both sides of the skid-steer platform, in wire units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Drive {
    /// Increments by one per `Drive` frame sent (repeats included, wrapping; a `Stop` carries
    /// none), so the board can count lost frames. The first `Drive` of each connection has
    /// seq 1: a seq that goes back means the host reconnected, not lost frames.
    pub seq: u32,
    /// Left wheel speed, millimetres per second, forward positive.
    pub left_mm_s: i16,
    /// Right wheel speed, millimetres per second, forward positive.
    pub right_mm_s: i16,
    /// Obey this command for at most this long (see [`Watchdog`](crate::Watchdog)),
    /// milliseconds. The board may shorten it to its own limit, never lengthen it. `0` stops
    /// the motors at once, like `Stop` (no `WatchdogStop` follows: nothing ran out).
    pub ttl_ms: u16,
}

/// Host -> board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum HostToBoard {
    /// Variant 0: drive the wheels for at most `ttl_ms`.
    Drive(Drive),
    /// Variant 1: stop the motors now (and disarm the watchdog) until the next `Drive`.
    Stop,
    /// Variant 2: the host is alive and speaks `protocol`. The board answers every
    /// heartbeat with a [`BoardToHost::Hello`]; this is the handshake. Does **not** feed the
    /// motor watchdog.
    Heartbeat { protocol: u16 },
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for super::BoardToHost {}
    impl Sealed for super::HostToBoard {}
}

/// A message of this protocol (one of the two direction enums).
pub trait Message:
    Serialize + for<'de> Deserialize<'de> + sealed::Sealed + core::fmt::Debug
{
    /// "board-to-host" or "host-to-board", for error messages.
    const DIRECTION: &'static str;
    /// How many variants this protocol version defines (variant indices `0..VARIANTS`).
    const VARIANTS: u32;
    /// The enums inside a message, so that an unknown variant of one is reported by its
    /// number like the message's own.
    const INNER_ENUMS: &'static [InnerEnum];
}

/// An enum inside a message whose variant index comes first in its variant's fields, so it
/// sits right after the indices of `path` (the message variant, then any enclosing enum's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InnerEnum {
    pub path: &'static [u32],
    /// As error messages name it ("Fault").
    pub name: &'static str,
    /// How many variants this protocol version defines.
    pub variants: u32,
}

impl Message for BoardToHost {
    const DIRECTION: &'static str = "board-to-host";
    const VARIANTS: u32 = 4;
    const INNER_ENUMS: &'static [InnerEnum] = &[
        InnerEnum {
            path: &[3],
            name: "Fault",
            variants: 9,
        },
        InnerEnum {
            path: &[3, 1],
            name: "BadHostFrame reason",
            variants: 6,
        },
    ];
}
impl Message for HostToBoard {
    const DIRECTION: &'static str = "host-to-board";
    const VARIANTS: u32 = 3;
    const INNER_ENUMS: &'static [InnerEnum] = &[];
}
