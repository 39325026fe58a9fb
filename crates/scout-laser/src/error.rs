//! The crate's errors: what went wrong on the wire, in a telegram, or with the device.

use std::fmt;

/// A telegram that could not be decoded, with the place where decoding stopped.
///
/// Offsets: for CoLa A, bytes from the start of the telegram text (the byte after STX, i.e.
/// the first byte of a `.colaa.txt` line); for CoLa B, bytes from the start of the frame
/// (the first magic byte), so that they match the byte-offset table in `docs/laser.md`.
/// Field indexes count the logical fields of the telegram in the order of its field table,
/// starting with 0 for the command type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The telegram ends before a field that its structure says must follow.
    #[error("telegram ends at byte {offset} while reading field {index} ({field})")]
    Truncated {
        offset: usize,
        index: usize,
        field: &'static str,
    },
    /// A field is present but its value is malformed or out of range.
    #[error("field {index} ({field}) at byte {offset}: {problem}")]
    BadField {
        offset: usize,
        index: usize,
        field: &'static str,
        problem: String,
    },
    /// The scan is structurally valid but fails a plausibility check.
    #[error("implausible scan: {problem} (field {index}, byte {offset})")]
    Implausible {
        offset: usize,
        index: usize,
        problem: String,
    },
    /// Bytes remain after the last field of the structure.
    #[error("{count} unexpected bytes after the last field, from byte {offset}")]
    Trailing { offset: usize, count: usize },
    /// The telegram does not start with a known command type (`sRA`, `sSN`, ...).
    #[error("byte {offset}: not a SOPAS telegram: {problem}")]
    NotATelegram { offset: usize, problem: String },
    /// A telegram of another kind where an LMDscandata was expected.
    #[error("not an LMDscandata telegram but `{command}`")]
    NotScandata { command: String },
}

impl DecodeError {
    /// The kind, as counted in [`scout_types::health::ErrorCounts`].
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Truncated { .. } => "truncated",
            Self::BadField { .. } => "bad_field",
            Self::Implausible { .. } => "implausible",
            Self::Trailing { .. } => "trailing_bytes",
            Self::NotATelegram { .. } => "not_a_telegram",
            Self::NotScandata { .. } => "not_scandata",
        }
    }
}

/// A problem found by a framer. The framer has already resynchronised when it reports one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FrameError {
    /// Bytes that do not belong to any frame were skipped.
    #[error("stream byte {offset}: {len} bytes outside any frame skipped")]
    Garbage { offset: u64, len: usize },
    /// A CoLa B frame whose XOR does not match its payload; only that frame was dropped.
    #[error(
        "stream byte {offset}: CoLa B checksum mismatch (frame says {expected:#04x}, payload gives {actual:#04x}), frame dropped"
    )]
    Checksum {
        offset: u64,
        expected: u8,
        actual: u8,
    },
    /// A frame that never ended (no ETX, or a new STX before it) or claims an absurd length.
    #[error("stream byte {offset}: frame of {len} bytes dropped: {reason}")]
    BadFrame {
        offset: u64,
        len: usize,
        reason: &'static str,
    },
}

impl FrameError {
    /// The kind, as counted in the health figures.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Garbage { .. } => "garbage",
            Self::Checksum { .. } => "checksum",
            Self::BadFrame { .. } => "bad_frame",
        }
    }
}

/// Everything that can go wrong with the device or the session.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LaserError {
    /// A transport error (connect, read, write).
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The device did not answer a request in time.
    #[error("no reply to `{request}` within {timeout_ms} ms")]
    ReplyTimeout { request: String, timeout_ms: u64 },
    /// The device answered with an `sFA` error.
    #[error("device refused `{request}`: sFA {code:#04x} {name}")]
    Refused {
        request: String,
        code: u16,
        name: &'static str,
    },
    /// A TiM3xx with detection-only firmware (≥ V2.50): it never sends ranges.
    #[error(
        "{model} with firmware {firmware} cannot be used: TiM3xx firmware V2.50 and later has no ranging output \
         (the device only does field detection; SICK can flash a measuring firmware, SOPAS cannot downgrade). \
         See docs/laser.md, \"The firmware trap\""
    )]
    UnsupportedFirmware { model: String, firmware: String },
    /// The device reports an error state (`SCdevicestate` 2).
    #[error("device reports error state (SCdevicestate 2)")]
    DeviceError,
    /// The device sent something the session cannot use.
    #[error("unexpected reply to `{request}`: {problem}")]
    Protocol { request: String, problem: String },
    /// A telegram could not be decoded.
    #[error(transparent)]
    Decode(#[from] DecodeError),
    /// The connection closed.
    #[error("connection closed by the device")]
    Closed,
}

impl LaserError {
    /// The kind, as counted in the health figures.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Io(_) => "io",
            Self::ReplyTimeout { .. } => "reply_timeout",
            Self::Refused { .. } => "sfa",
            Self::UnsupportedFirmware { .. } => "unsupported_firmware",
            Self::DeviceError => "device_error",
            Self::Protocol { .. } => "protocol",
            Self::Decode(e) => e.kind(),
            Self::Closed => "closed",
        }
    }
}

/// Shorthand for a printable byte snippet in error messages.
pub(crate) struct Snippet<'a>(pub &'a [u8]);

impl fmt::Display for Snippet<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = &self.0[..self.0.len().min(24)];
        write!(f, "'")?;
        for &b in s {
            if b.is_ascii_graphic() || b == b' ' {
                write!(f, "{}", b as char)?;
            } else {
                write!(f, "\\x{b:02x}")?;
            }
        }
        if self.0.len() > 24 {
            write!(f, "…")?;
        }
        write!(f, "'")
    }
}
