//! Framing: `COBS(postcard(message) ‖ CRC-32C little-endian) ‖ 0x00`.
//!
//! Why this shape: COBS makes `0x00` appear only as the frame delimiter, so a receiver that
//! joins mid-stream, or loses bytes, resynchronises at the next `0x00` without any timing
//! assumption; the CRC rejects frames damaged in ways COBS cannot see. Encoding goes through
//! postcard's own flavors (`CrcModifier` inside `Cobs`), so there is one COBS and one CRC
//! implementation for both directions. Decoding checks each layer separately so that every
//! rejected frame says *which* layer failed and where in the stream it started.

use crate::msg::{FrameErrorKind, Message, NMEA_CHUNK_MAX};
use postcard::ser_flavors::{Cobs, Slice, crc::CrcModifier};

/// The CRC of every frame: CRC-32C (Castagnoli; `crc` catalogue `CRC_32_ISCSI`): polynomial
/// `0x1EDC6F41` reflected (`0x82F63B78`), init `0xFFFFFFFF`, xor-out `0xFFFFFFFF`, check
/// value `0xE3069283` for `"123456789"`. Many Cortex-M parts compute it in hardware.
pub const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);

/// Bytes of the CRC appended to each message (before COBS).
pub const CRC_LEN: usize = 4;

/// The longest postcard encoding of any message: an [`BoardToHost::Nmea`](crate::BoardToHost)
/// with a full chunk (variant byte, 2-byte length varint, the bytes).
pub const MAX_MESSAGE_LEN: usize = 1 + 2 + NMEA_CHUNK_MAX;

const fn cobs_max(n: usize) -> usize {
    n + n / 254 + 1
}

/// The longest frame on the wire, delimiter included. A buffer of this size always holds an
/// encoded message; receivers reject anything longer before its delimiter.
pub const MAX_FRAME_LEN: usize = cobs_max(MAX_MESSAGE_LEN + CRC_LEN) + 1;

/// The frame delimiter.
pub const DELIMITER: u8 = 0x00;

/// Why a message could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum LinkError {
    /// The output buffer is too small; [`MAX_FRAME_LEN`] always suffices.
    #[error(
        "output buffer of {capacity} bytes too small for the frame (use MAX_FRAME_LEN = {MAX_FRAME_LEN})"
    )]
    BufferTooSmall { capacity: usize },
    /// postcard refused the value (cannot happen for this crate's messages).
    #[error("cannot encode message: {0}")]
    Encode(postcard::Error),
}

/// Encodes `msg` into `buf` as one complete frame, delimiter included, and returns the frame.
///
/// ```
/// use scout_link::{encode, HostToBoard, MAX_FRAME_LEN};
/// let mut buf = [0u8; MAX_FRAME_LEN];
/// let frame = encode(&HostToBoard::Stop, &mut buf).unwrap();
/// assert_eq!(frame, &[0x06, 0x01, 0x52, 0xd0, 0x16, 0xa0, 0x00]);
/// ```
pub fn encode<'b, M: Message>(msg: &M, buf: &'b mut [u8]) -> Result<&'b [u8], LinkError> {
    let capacity = buf.len();
    let full = |e: postcard::Error| match e {
        postcard::Error::SerializeBufferFull => LinkError::BufferTooSmall { capacity },
        other => LinkError::Encode(other),
    };
    // CrcModifier outside Cobs: the CRC covers the postcard bytes and is itself COBS-encoded.
    let flavor = CrcModifier::new(Cobs::try_new(Slice::new(buf)).map_err(full)?, CRC.digest());
    let frame = postcard::serialize_with_flavor(msg, flavor).map_err(full)?;
    Ok(frame)
}

/// Why one frame was rejected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FrameError {
    #[error("frame too long: {len} bytes without a delimiter (at most {MAX_FRAME_LEN})")]
    TooLong { len: usize },
    #[error("invalid COBS encoding (after {decoded} decoded bytes)")]
    Cobs { decoded: usize },
    #[error("frame too short: {len} decoded bytes, need a message and a {CRC_LEN}-byte CRC")]
    TooShort { len: usize },
    #[error("CRC mismatch: frame says {received:#010x}, bytes give {computed:#010x}")]
    Crc { received: u32, computed: u32 },
    /// A variant index this protocol version does not define: of the message itself
    /// (`enum_name` "message") or of an enum inside it ([`Message::INNER_ENUMS`]).
    #[error(
        "unknown {direction} {enum_name} variant {variant} (this host knows 0 to {})",
        known.saturating_sub(1)
    )]
    UnknownVariant {
        direction: &'static str,
        enum_name: &'static str,
        variant: u32,
        /// How many variants this host knows (indices `0..known`).
        known: u32,
    },
    #[error("CRC good but not a {direction} message: {error}")]
    Decode {
        direction: &'static str,
        error: postcard::Error,
    },
    #[error("{count} bytes after the message, before the CRC")]
    TrailingBytes { count: usize },
}

impl FrameError {
    /// The kind, for counting and for [`Fault::BadHostFrame`](crate::Fault).
    pub const fn kind(&self) -> FrameErrorKind {
        match self {
            Self::TooLong { .. } => FrameErrorKind::TooLong,
            Self::Cobs { .. } => FrameErrorKind::Cobs,
            Self::TooShort { .. } => FrameErrorKind::TooShort,
            Self::Crc { .. } => FrameErrorKind::Crc,
            Self::UnknownVariant { .. } | Self::Decode { .. } => FrameErrorKind::Decode,
            Self::TrailingBytes { .. } => FrameErrorKind::TrailingBytes,
        }
    }
}

/// A rejected frame and where it was in the byte stream.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bad frame at stream byte {offset} ({len} bytes): {error}")]
pub struct BadFrame {
    /// Stream offset of the frame's first byte (bytes fed to this accumulator so far).
    pub offset: u64,
    /// Bytes of the frame on the wire, delimiter excluded.
    pub len: usize,
    pub error: FrameError,
}

/// Decodes one frame whose delimiter has been stripped, in place (COBS shrinks it).
pub fn decode_frame<M: Message>(frame: &mut [u8]) -> Result<M, FrameError> {
    let len = cobs::decode_in_place(frame).map_err(|e| match e {
        cobs::DecodeError::InvalidFrame { decoded_bytes } => FrameError::Cobs {
            decoded: decoded_bytes,
        },
        _ => FrameError::Cobs { decoded: 0 },
    })?;
    let decoded = frame.get(..len).unwrap_or_default();
    let Some(body_len) = len.checked_sub(CRC_LEN).filter(|&n| n > 0) else {
        return Err(FrameError::TooShort { len });
    };
    let (body, crc_bytes) = decoded.split_at(body_len);
    let mut le = [0u8; CRC_LEN];
    le.copy_from_slice(crc_bytes);
    let received = u32::from_le_bytes(le);
    let computed = CRC.checksum(body);
    if received != computed {
        return Err(FrameError::Crc { received, computed });
    }
    match postcard::take_from_bytes::<M>(body) {
        Ok((msg, [])) => Ok(msg),
        Ok((_, rest)) => Err(FrameError::TrailingBytes { count: rest.len() }),
        // Name the variant when that is what is wrong: the usual symptom of a firmware
        // speaking a newer protocol. postcard itself only says "Serde Deserialization Error".
        Err(error) => Err(unknown_variant::<M>(body).unwrap_or(FrameError::Decode {
            direction: M::DIRECTION,
            error,
        })),
    }
}

/// The unknown variant index in `body`, if that is why it does not decode: the message's
/// own index, or that of one of its [`Message::INNER_ENUMS`] (each a varint right after the
/// indices of its path).
fn unknown_variant<M: Message>(body: &[u8]) -> Option<FrameError> {
    let unknown = |enum_name, variant, known| FrameError::UnknownVariant {
        direction: M::DIRECTION,
        enum_name,
        variant,
        known,
    };
    let (variant, _) = postcard::take_from_bytes::<u32>(body).ok()?;
    if variant >= M::VARIANTS {
        return Some(unknown("message", variant, M::VARIANTS));
    }
    M::INNER_ENUMS.iter().find_map(|inner| {
        let mut rest = body;
        for &want in inner.path {
            match postcard::take_from_bytes::<u32>(rest) {
                Ok((got, r)) if got == want => rest = r,
                _ => return None,
            }
        }
        let (variant, _) = postcard::take_from_bytes::<u32>(rest).ok()?;
        (variant >= inner.variants).then(|| unknown(inner.name, variant, inner.variants))
    })
}

/// The outcome of one [`FrameAccumulator::feed`] call.
#[derive(Debug, PartialEq)]
pub enum Feed<'a, M> {
    /// Every input byte was consumed; no frame is complete yet.
    Pending,
    /// A frame was decoded; feed `rest` next.
    Frame { msg: M, rest: &'a [u8] },
    /// A frame was rejected; feed `rest` next (the accumulator is already resynchronised).
    Bad { error: BadFrame, rest: &'a [u8] },
}

/// Sans-I/O receiver: bytes in, messages (or rejected frames) out.
///
/// Collects bytes up to each `0x00`, then decodes. After any corruption it starts afresh at
/// the next delimiter, so one damaged frame costs exactly that frame and is reported once,
/// with its stream offset. Empty frames (consecutive delimiters) are idle fill and ignored:
/// a sender may emit a `0x00` at start-up to end whatever partial frame the receiver holds.
/// Memory is one [`MAX_FRAME_LEN`] buffer; overlong input is discarded, not stored.
#[derive(Debug, Clone)]
pub struct FrameAccumulator {
    buf: [u8; MAX_FRAME_LEN],
    /// Bytes stored in `buf`.
    stored: usize,
    /// Bytes of the current frame seen (may exceed `stored` once overlong).
    seen: usize,
    /// Stream offset of the next byte fed.
    offset: u64,
}

impl Default for FrameAccumulator {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameAccumulator {
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_FRAME_LEN],
            stored: 0,
            seen: 0,
            offset: 0,
        }
    }

    /// Bytes fed so far.
    pub const fn offset(&self) -> u64 {
        self.offset
    }

    /// Whether a partial frame is buffered.
    pub const fn is_mid_frame(&self) -> bool {
        self.seen > 0
    }

    /// Forgets any partial frame (after a reconnect); keeps the stream offset.
    pub fn reset(&mut self) {
        self.stored = 0;
        self.seen = 0;
    }

    /// Consumes `input` up to and including the first delimiter that ends a non-empty frame,
    /// and says what that frame was. Call again with `rest` until [`Feed::Pending`].
    pub fn feed<'a, M: Message>(&mut self, mut input: &'a [u8]) -> Feed<'a, M> {
        loop {
            let Some(pos) = input.iter().position(|&b| b == DELIMITER) else {
                self.store(input);
                return Feed::Pending;
            };
            let (body, rest) = input.split_at(pos);
            let rest = rest.get(1..).unwrap_or_default();
            self.store(body);
            self.offset += 1;
            input = rest;
            if self.seen == 0 {
                continue;
            }
            let len = self.seen;
            let start = self.offset - 1 - len as u64;
            let result = if len > self.stored {
                Err(FrameError::TooLong { len })
            } else {
                decode_frame::<M>(&mut self.buf[..self.stored])
            };
            self.reset();
            return match result {
                Ok(msg) => Feed::Frame { msg, rest },
                Err(error) => Feed::Bad {
                    error: BadFrame {
                        offset: start,
                        len,
                        error,
                    },
                    rest,
                },
            };
        }
    }

    /// Feeds all of `input` and collects every outcome.
    #[cfg(feature = "std")]
    pub fn feed_all<M: Message>(&mut self, mut input: &[u8]) -> Vec<Result<M, BadFrame>> {
        let mut out = Vec::new();
        loop {
            match self.feed::<M>(input) {
                Feed::Pending => return out,
                Feed::Frame { msg, rest } => {
                    out.push(Ok(msg));
                    input = rest;
                }
                Feed::Bad { error, rest } => {
                    out.push(Err(error));
                    input = rest;
                }
            }
        }
    }

    fn store(&mut self, bytes: &[u8]) {
        self.offset += bytes.len() as u64;
        self.seen += bytes.len();
        // The encoded frame (delimiter excluded) is at most MAX_FRAME_LEN - 1 bytes; a frame
        // that outgrows the buffer is counted on but no longer stored.
        let room = (MAX_FRAME_LEN - 1).saturating_sub(self.stored);
        if bytes.len() <= room && self.seen == self.stored + bytes.len() {
            self.buf[self.stored..self.stored + bytes.len()].copy_from_slice(bytes);
            self.stored += bytes.len();
        }
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use crate::HostToBoard;

    #[test]
    fn feed_all_collects_frames_and_errors() {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let mut wire = encode(&HostToBoard::Stop, &mut buf).unwrap().to_vec();
        wire.extend([0x01, 0x00]);
        let got = FrameAccumulator::new().feed_all::<HostToBoard>(&wire);
        assert_eq!(got.len(), 2);
        assert_eq!(got[0], Ok(HostToBoard::Stop));
        assert_eq!(
            got[1].as_ref().map_err(|e| e.error.kind()),
            Err(FrameErrorKind::TooShort)
        );
    }
}
