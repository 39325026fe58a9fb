//! Stream framers for CoLa A (`STX … ETX`) and CoLa B (`02 02 02 02`, u32 length, payload,
//! XOR), keeping state across reads.
//!
//! Why one framer with three modes: the driver knows its dialect, but the emulator must
//! accept either from a host, and `scout tim decode` reads captures of unknown dialect.
//! Bytes are appended with [`Framer::push`] and frames taken with [`Framer::next_frame`]
//! until it returns `None`; the frame borrows the framer's buffer, so a steady stream is
//! framed without allocating. An error is returned *after* the framer has resynchronised:
//! garbage is skipped up to the next frame start, a frame with a bad checksum is dropped
//! alone (the next magic is searched right after it, not after the whole buffer).

use crate::error::FrameError;
use serde::{Deserialize, Serialize};

/// Start of a CoLa A telegram, and every byte of the CoLa B magic.
pub const STX: u8 = 0x02;
/// End of a CoLa A telegram.
pub const ETX: u8 = 0x03;
/// The CoLa B frame start.
pub const MAGIC: [u8; 4] = [STX; 4];
/// Largest telegram accepted. A TiM781S scan is 3.4 kB; an LMS5xx with five echoes and
/// RSSI stays well below this. A longer "frame" is a corrupted length or a lost ETX.
pub const MAX_FRAME: usize = 64 * 1024;

/// The two SOPAS wire dialects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Dialect {
    /// ASCII: STX, tokens separated by one space, ETX. No checksum.
    A,
    /// Binary: magic, u32 BE payload length, payload, XOR of the payload.
    B,
}

impl From<scout_types::config::ColaDialect> for Dialect {
    fn from(d: scout_types::config::ColaDialect) -> Self {
        match d {
            scout_types::config::ColaDialect::A => Self::A,
            scout_types::config::ColaDialect::B => Self::B,
        }
    }
}

/// One complete telegram as found in the stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<'a> {
    pub dialect: Dialect,
    /// CoLa A: the text between STX and ETX. CoLa B: the payload (without length and XOR).
    pub payload: &'a [u8],
    /// Where `payload` starts inside the frame: 0 for CoLa A (offsets count from the text),
    /// 8 for CoLa B (offsets count from the magic, as in `docs/laser.md`).
    pub base: usize,
    /// Offset of the frame's first byte (STX or magic) in the whole stream.
    pub stream_offset: u64,
}

/// XOR of every byte: the CoLa B checksum of a payload.
#[inline]
pub fn xor(payload: &[u8]) -> u8 {
    // Eight bytes at a time (a scan is 3.4 kB), then the eight lanes folded together.
    let mut words = payload.chunks_exact(8);
    let mut acc = 0u64;
    for w in &mut words {
        let mut b = [0u8; 8];
        b.copy_from_slice(w);
        acc ^= u64::from_le_bytes(b);
    }
    acc ^= acc >> 32;
    acc ^= acc >> 16;
    acc ^= acc >> 8;
    words.remainder().iter().fold(acc as u8, |a, &b| a ^ b)
}

/// Wraps a CoLa B payload in magic, length and checksum.
pub fn wrap_b(payload: &[u8], out: &mut Vec<u8>) {
    out.extend_from_slice(&MAGIC);
    // A payload longer than 4 GiB cannot be built by this crate; saturate rather than wrap.
    out.extend_from_slice(
        &u32::try_from(payload.len())
            .unwrap_or(u32::MAX)
            .to_be_bytes(),
    );
    out.extend_from_slice(payload);
    out.push(xor(payload));
}

/// Wraps a CoLa A text in STX and ETX.
pub fn wrap_a(text: &[u8], out: &mut Vec<u8>) {
    out.push(STX);
    out.extend_from_slice(text);
    out.push(ETX);
}

/// A stateful framer. See the module documentation.
#[derive(Debug, Clone)]
pub struct Framer {
    /// `None`: detect the dialect of every frame (captures, the emulator's input).
    mode: Option<Dialect>,
    buf: Vec<u8>,
    /// Start of the unconsumed bytes in `buf`.
    pos: usize,
    /// Stream offset of `buf[0]`.
    base: u64,
    /// CoLa A: how far past `pos` the search for ETX has already looked.
    scanned: usize,
}

impl Framer {
    /// A framer for one dialect.
    pub fn new(dialect: Dialect) -> Self {
        Self::with_mode(Some(dialect))
    }

    /// A framer that accepts both dialects, frame by frame.
    pub fn auto() -> Self {
        Self::with_mode(None)
    }

    fn with_mode(mode: Option<Dialect>) -> Self {
        Self {
            mode,
            buf: Vec::with_capacity(16 * 1024),
            pos: 0,
            base: 0,
            scanned: 0,
        }
    }

    /// The dialect this framer is fixed to, if any.
    pub fn mode(&self) -> Option<Dialect> {
        self.mode
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.pos > 0 {
            self.buf.drain(..self.pos);
            self.base += self.pos as u64;
            self.pos = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// Bytes held that do not form a complete frame yet.
    pub fn pending(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// Forgets everything held (after a reconnect).
    pub fn clear(&mut self) {
        self.base += self.buf.len() as u64;
        self.buf.clear();
        self.pos = 0;
        self.scanned = 0;
    }

    /// The next complete frame, an error about skipped bytes, or `None` when more bytes are
    /// needed.
    pub fn next_frame(&mut self) -> Option<Result<Frame<'_>, FrameError>> {
        match self.step() {
            Step::Need => None,
            Step::Err(e) => Some(Err(e)),
            Step::Frame {
                dialect,
                start,
                end,
                base,
                offset,
            } => Some(Ok(Frame {
                dialect,
                payload: &self.buf[start..end],
                base,
                stream_offset: offset,
            })),
        }
    }

    fn at(&self) -> u64 {
        self.base + self.pos as u64
    }

    fn skip(&mut self, n: usize) {
        self.pos += n;
        self.scanned = 0;
    }

    fn step(&mut self) -> Step {
        let data = &self.buf[self.pos..];
        if data.is_empty() {
            return Step::Need;
        }
        if data[0] != STX {
            let n = data.iter().position(|&b| b == STX).unwrap_or(data.len());
            let offset = self.at();
            self.skip(n);
            return Step::Err(FrameError::Garbage { offset, len: n });
        }
        let dialect = match self.mode {
            Some(d) => d,
            None => match data.get(1..4) {
                Some(m) if m == &MAGIC[1..] => Dialect::B,
                Some(_) => Dialect::A,
                // `02 02` or `02 02 02` could still become a magic.
                None if data.iter().all(|&b| b == STX) => return Step::Need,
                None => Dialect::A,
            },
        };
        match dialect {
            Dialect::A => self.step_a(),
            Dialect::B => self.step_b(),
        }
    }

    fn step_a(&mut self) -> Step {
        let data = &self.buf[self.pos..];
        let mut from = self.scanned.max(1);
        while let Some(i) = find_control(data, from) {
            let b = data[i];
            from = i + 1;
            if b == ETX {
                let offset = self.at();
                let start = self.pos + 1;
                let end = self.pos + i;
                self.skip(i + 1);
                return Step::Frame {
                    dialect: Dialect::A,
                    start,
                    end,
                    base: 0,
                    offset,
                };
            }
            if b == STX {
                let offset = self.at();
                self.skip(i);
                return Step::Err(FrameError::BadFrame {
                    offset,
                    len: i,
                    reason: "a new STX came before ETX (telegram cut off)",
                });
            }
        }
        if data.len() > MAX_FRAME {
            let offset = self.at();
            let n = data.len();
            self.skip(n);
            return Step::Err(FrameError::BadFrame {
                offset,
                len: n,
                reason: "no ETX within the longest telegram accepted",
            });
        }
        self.scanned = data.len();
        Step::Need
    }

    fn step_b(&mut self) -> Step {
        let data = &self.buf[self.pos..];
        if data.len() < 4 {
            return Step::Need;
        }
        if data[..4] != MAGIC {
            // A lone STX (or two, three) that is not a magic: skip it as garbage.
            let n = data
                .iter()
                .take(4)
                .take_while(|&&b| b == STX)
                .count()
                .max(1);
            let n = n + data[n..]
                .iter()
                .position(|&b| b == STX)
                .unwrap_or(data.len() - n);
            let offset = self.at();
            self.skip(n);
            return Step::Err(FrameError::Garbage { offset, len: n });
        }
        if data.len() < 8 {
            return Step::Need;
        }
        let len = u32::from_be_bytes([data[4], data[5], data[6], data[7]]) as usize;
        if len == 0 || len > MAX_FRAME {
            let offset = self.at();
            self.skip(1);
            return Step::Err(FrameError::BadFrame {
                offset,
                len: 8,
                reason: "CoLa B length field is 0 or implausibly large",
            });
        }
        let total = len + 9;
        if data.len() < total {
            return Step::Need;
        }
        let payload = &data[8..8 + len];
        let expected = data[8 + len];
        let actual = xor(payload);
        let offset = self.at();
        if expected != actual {
            // Drop only this frame. If its length was wrong, the next magic is not right
            // behind it: then search again from the byte after this magic.
            let rest = &data[total..];
            let length_looks_right =
                rest.is_empty() || rest.starts_with(&MAGIC[..rest.len().min(4)]);
            self.skip(if length_looks_right { total } else { 1 });
            return Step::Err(FrameError::Checksum {
                offset,
                expected,
                actual,
            });
        }
        let start = self.pos + 8;
        let end = start + len;
        self.skip(total);
        Step::Frame {
            dialect: Dialect::B,
            start,
            end,
            base: 8,
            offset,
        }
    }
}

/// The index of the first byte < 4 (NUL, SOH, STX, ETX) at or after `from`, eight bytes at a
/// time: CoLa A text is long and these bytes are rare, so this is the framer's hot loop.
#[inline]
fn find_control(data: &[u8], from: usize) -> Option<usize> {
    const ONES: u64 = 0x0101_0101_0101_0101;
    let mut i = from;
    while i + 8 <= data.len() {
        let mut w = [0u8; 8];
        w.copy_from_slice(&data[i..i + 8]);
        let x = u64::from_le_bytes(w);
        // Sets the high bit of the lowest byte below 4 (bits above it may be false hits).
        let t = x.wrapping_sub(4 * ONES) & !x & (0x80 * ONES);
        if t != 0 {
            return Some(i + (t.trailing_zeros() / 8) as usize);
        }
        i += 8;
    }
    data.get(i..)?.iter().position(|&b| b < 4).map(|p| p + i)
}

enum Step {
    Need,
    Err(FrameError),
    Frame {
        dialect: Dialect,
        start: usize,
        end: usize,
        base: usize,
        offset: u64,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(f: &mut Framer) -> Vec<Result<(Dialect, Vec<u8>), FrameError>> {
        let mut v = Vec::new();
        while let Some(r) = f.next_frame() {
            v.push(r.map(|fr| (fr.dialect, fr.payload.to_vec())));
        }
        v
    }

    fn b_frame(payload: &[u8]) -> Vec<u8> {
        let mut v = Vec::new();
        wrap_b(payload, &mut v);
        v
    }

    #[test]
    fn cola_a_split_merged_and_garbage() {
        let mut f = Framer::new(Dialect::A);
        f.push(b"xx\x02sEA LMD");
        assert_eq!(
            frames(&mut f),
            vec![Err(FrameError::Garbage { offset: 0, len: 2 })]
        );
        f.push(b"scandata 1\x03\x02sRA A 1\x03\x02sRA");
        assert_eq!(
            frames(&mut f),
            vec![
                Ok((Dialect::A, b"sEA LMDscandata 1".to_vec())),
                Ok((Dialect::A, b"sRA A 1".to_vec()))
            ]
        );
        f.push(b" B\x03");
        assert_eq!(frames(&mut f), vec![Ok((Dialect::A, b"sRA B".to_vec()))]);
        assert_eq!(f.pending(), 0);
    }

    #[test]
    fn cola_a_cut_off_telegram_is_dropped_alone() {
        let mut f = Framer::new(Dialect::A);
        f.push(b"\x02sSN LMDscandata 1 2\x02sEA LMDscandata 0\x03");
        let v = frames(&mut f);
        assert!(matches!(
            v[0],
            Err(FrameError::BadFrame {
                offset: 0,
                len: 20,
                ..
            })
        ));
        assert_eq!(v[1], Ok((Dialect::A, b"sEA LMDscandata 0".to_vec())));
    }

    #[test]
    fn cola_b_bad_checksum_drops_only_that_frame() {
        let good = b_frame(b"sRA SCdevicestate \x01");
        let mut bad = b_frame(b"sRA SCdevicestate \x02");
        *bad.last_mut().unwrap() ^= 0xFF;
        let mut f = Framer::new(Dialect::B);
        let mut all = bad.clone();
        all.extend_from_slice(&good);
        // Byte by byte: the framer keeps state across reads.
        for b in &all {
            f.push(std::slice::from_ref(b));
        }
        let v = frames(&mut f);
        assert!(matches!(v[0], Err(FrameError::Checksum { offset: 0, .. })));
        assert_eq!(v[1], Ok((Dialect::B, b"sRA SCdevicestate \x01".to_vec())));
        assert_eq!(v.len(), 2);
    }

    #[test]
    fn cola_b_corrupt_length_resyncs_on_next_magic() {
        let good = b_frame(b"sEA LMDscandata \x01");
        let mut bad = b_frame(b"sEA LMDscandata \x00");
        bad[7] = 3; // too short
        let mut f = Framer::new(Dialect::B);
        f.push(&bad);
        f.push(&good);
        let v = frames(&mut f);
        assert!(v.iter().any(|r| r.is_err()));
        assert_eq!(
            v.last().unwrap(),
            &Ok((Dialect::B, b"sEA LMDscandata \x01".to_vec()))
        );
    }

    #[test]
    fn xor_matches_the_bytewise_fold() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i * 37 % 251) as u8).collect();
        for n in 0..data.len() {
            let slow = data[..n].iter().fold(0, |a, &b| a ^ b);
            assert_eq!(xor(&data[..n]), slow, "length {n}");
        }
    }

    #[test]
    fn auto_mode_takes_both() {
        let mut f = Framer::auto();
        let mut bytes = b"\x02sRN A\x03".to_vec();
        bytes.extend(b_frame(b"sRN B"));
        bytes.extend(b"\x02sRN C\x03");
        f.push(&bytes);
        let v = frames(&mut f);
        assert_eq!(
            v,
            vec![
                Ok((Dialect::A, b"sRN A".to_vec())),
                Ok((Dialect::B, b"sRN B".to_vec())),
                Ok((Dialect::A, b"sRN C".to_vec()))
            ]
        );
    }
}
