//! The SOPAS telegram codec: command type, command name, arguments; in CoLa A (ASCII, hex
//! numbers without leading zeros, strings by length prefix) and CoLa B (big-endian binary).

use crate::cola::{self, Dialect, Frame};
use crate::error::{DecodeError, Snippet};
use std::fmt::Write as _;

/// One decoded telegram, borrowing the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Telegram<'a> {
    pub dialect: Dialect,
    /// `sRN`, `sRA`, `sWN`, `sWA`, `sMN`, `sAN`, `sMA`, `sEN`, `sEA`, `sSN`, `sFA`, `sRI`, ...
    pub command_type: &'a str,
    /// `LMDscandata`, `SCdevicestate`, ... For by-index commands (`sRI0`) the index (`0`).
    /// Empty for `sFA`.
    pub name: &'a str,
    /// Everything after the name and its separating space.
    pub args: &'a [u8],
    /// Offset of `args` in the frame (see [`DecodeError`] for how offsets count).
    pub args_offset: usize,
}

impl<'a> Telegram<'a> {
    /// Splits a framed telegram into type, name and arguments.
    pub fn parse(frame: &Frame<'a>) -> Result<Self, DecodeError> {
        Self::parse_payload(frame.payload, frame.dialect, frame.base)
    }

    /// Splits a payload (CoLa A text without STX/ETX, or a CoLa B payload) whose first byte
    /// is at frame offset `base`.
    pub fn parse_payload(p: &'a [u8], dialect: Dialect, base: usize) -> Result<Self, DecodeError> {
        let ty = p.get(..3).unwrap_or(p);
        let valid_type = ty.len() == 3
            && ty[0] == b's'
            && ty[1].is_ascii_uppercase()
            && ty[2].is_ascii_uppercase();
        if !valid_type {
            return Err(DecodeError::NotATelegram {
                offset: base,
                problem: format!("command type {} is not `s` and two capitals", Snippet(ty)),
            });
        }
        let command_type = ascii(ty);
        let rest = &p[3..];
        if ty == b"sFA" {
            // CoLa A: `sFA 3`; CoLa B: `sFA` + u16 without a space.
            let skip = match dialect {
                Dialect::A => usize::from(rest.first() == Some(&b' ')),
                Dialect::B => usize::from(rest.len() == 3 && rest[0] == b' '),
            };
            return Ok(Self {
                dialect,
                command_type,
                name: "",
                args: &rest[skip..],
                args_offset: base + 3 + skip,
            });
        }
        // `sRI0` has its index right after the type; everything else a space.
        let (skip, rest) = match rest.first() {
            Some(b' ') => (1, &rest[1..]),
            _ => (0, rest),
        };
        let name_len = rest.iter().position(|&b| b == b' ').unwrap_or(rest.len());
        let name_bytes = &rest[..name_len];
        if let Some(i) = name_bytes.iter().position(|b| !b.is_ascii_graphic()) {
            return Err(DecodeError::NotATelegram {
                offset: base + 3 + skip + i,
                problem: format!(
                    "command name {} has a non-printable byte",
                    Snippet(name_bytes)
                ),
            });
        }
        let args_start = (name_len + 1).min(rest.len());
        Ok(Self {
            dialect,
            command_type,
            name: ascii(name_bytes),
            args: &rest[args_start..],
            args_offset: base + 3 + skip + args_start,
        })
    }

    /// `"sSN LMDscandata"`, for messages and JSON.
    pub fn command(&self) -> String {
        if self.name.is_empty() {
            self.command_type.to_owned()
        } else {
            format!("{} {}", self.command_type, self.name)
        }
    }

    /// Whether this is a scan (`sSN LMDscandata` streamed, `sRA LMDscandata` polled).
    pub fn is_scandata(&self) -> bool {
        self.name == "LMDscandata"
            && (self.command_type == "sSN" || self.command_type == "sRA")
            && !self.args.is_empty()
    }

    /// For an `sFA` telegram, its error code and name.
    pub fn sopas_error(&self) -> Option<Result<SopasError, DecodeError>> {
        if self.command_type != "sFA" {
            return None;
        }
        Some(
            self.args_reader()
                .u16("error code")
                .map(SopasError::from_code),
        )
    }

    /// A reader over the arguments.
    pub fn args_reader(&self) -> ArgReader<'a> {
        ArgReader::new(self.args, self.dialect, self.args_offset)
    }
}

fn ascii(b: &[u8]) -> &str {
    // Callers only pass bytes they checked to be ASCII.
    std::str::from_utf8(b).unwrap_or("")
}

/// An `sFA` error reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SopasError {
    pub code: u16,
    pub name: &'static str,
}

impl SopasError {
    pub fn from_code(code: u16) -> Self {
        Self {
            code,
            name: sopas_error_name(code),
        }
    }
}

/// The name of an `sFA` error code (after sick_scan_xd; meanings in `docs/laser.md`).
pub fn sopas_error_name(code: u16) -> &'static str {
    match code {
        0 => "Sopas_Ok",
        1 => "METHODIN_ACCESSDENIED",
        2 => "METHODIN_UNKNOWNINDEX",
        3 => "VARIABLE_UNKNOWNINDEX",
        4 => "LOCALCONDITIONFAILED",
        5 => "INVALID_DATA",
        6 => "UNKNOWN_ERROR",
        7 => "BUFFER_OVERFLOW",
        8 => "BUFFER_UNDERFLOW",
        9 => "ERROR_UNKNOWN_TYPE",
        0x0A => "VARIABLE_WRITE_ACCESSDENIED",
        0x0B => "UNKNOWN_CMD_FOR_NAMESERVER",
        0x0C => "UNKNOWN_COLA_COMMAND",
        0x0D => "METHODIN_SERVER_BUSY",
        0x0E => "FLEX_OUT_OF_BOUNDS",
        0x0F => "EVENTREG_UNKNOWNINDEX",
        0x10 => "COLA_A_VALUE_OVERFLOW",
        0x11 => "COLA_A_INVALID_CHARACTER",
        0x12 => "OSAI_NO_MESSAGE",
        0x13 => "OSAI_NO_ANSWER_MESSAGE",
        0x14 => "INTERNAL",
        0x15 => "HubAddressCorrupted",
        0x16 => "HubAddressDecoding",
        0x17 => "HubAddressAddressExceeded",
        0x18 => "HubAddressBlankExpected",
        0x19 => "AsyncMethodsAreSuppressed",
        // The sources disagree (sick_scan_xd 0x20, pysicktim's list position 0x1A).
        0x1A | 0x20 => "ComplexArraysNotSupported",
        _ => "unknown sFA code",
    }
}

/// Reads typed fields from telegram arguments, counting fields and bytes for error messages.
///
/// CoLa A: one token per number (hex without leading zeros; a leading `+`/`-` means decimal,
/// as hosts write signed parameters), strings as `<len hex> <chars>` (the chars may contain
/// spaces). CoLa B: big-endian binary, strings as u16 length + bytes.
#[derive(Debug, Clone)]
pub struct ArgReader<'a> {
    data: &'a [u8],
    pos: usize,
    dialect: Dialect,
    base: usize,
    /// Index of the next field; starts at 2 (after command type and name).
    index: usize,
}

impl<'a> ArgReader<'a> {
    pub fn new(data: &'a [u8], dialect: Dialect, base: usize) -> Self {
        Self {
            data,
            pos: 0,
            dialect,
            base,
            index: 2,
        }
    }

    /// Frame offset of the next byte.
    #[inline]
    pub fn offset(&self) -> usize {
        self.base + self.pos
    }

    /// Index of the next field.
    #[inline]
    pub fn index(&self) -> usize {
        self.index
    }

    pub fn dialect(&self) -> Dialect {
        self.dialect
    }

    /// Whether every byte has been read.
    pub fn is_empty(&self) -> bool {
        self.pos >= self.data.len()
    }

    #[inline]
    fn truncated(&self, field: &'static str) -> DecodeError {
        DecodeError::Truncated {
            offset: self.offset(),
            index: self.index,
            field,
        }
    }

    #[inline]
    fn bad(&self, at: usize, field: &'static str, problem: String) -> DecodeError {
        DecodeError::BadField {
            offset: self.base + at,
            index: self.index,
            field,
            problem,
        }
    }

    /// CoLa A: the next space-separated token.
    #[inline]
    fn token(&mut self, field: &'static str) -> Result<(usize, &'a [u8]), DecodeError> {
        let rest = &self.data[self.pos.min(self.data.len())..];
        if rest.is_empty() {
            return Err(self.truncated(field));
        }
        let len = rest.iter().position(|&b| b == b' ').unwrap_or(rest.len());
        if len == 0 {
            return Err(self.bad(self.pos, field, "empty field (two spaces in a row)".into()));
        }
        let at = self.pos;
        self.pos += len;
        if self.pos < self.data.len() {
            self.pos += 1; // the separating space
            if self.pos == self.data.len() {
                // A trailing space promises another field.
                self.index += 1;
                return Err(self.truncated("field after the trailing space"));
            }
        }
        Ok((at, &rest[..len]))
    }

    #[inline]
    fn bytes(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], DecodeError> {
        match self.data.get(self.pos..self.pos + n) {
            Some(b) => {
                self.pos += n;
                Ok(b)
            }
            None => Err(self.truncated(field)),
        }
    }

    /// CoLa A: one number token as u32 (hex, or signed decimal with `+`/`-`).
    #[inline]
    fn number_a(&mut self, field: &'static str) -> Result<(usize, i64), DecodeError> {
        let (at, tok) = self.token(field)?;
        match parse_number_a(tok) {
            Some(v) => Ok((at, v)),
            None => Err(self.bad(
                at,
                field,
                format!("{} is not a hex number of at most 8 digits", Snippet(tok)),
            )),
        }
    }

    fn ranged_a(&mut self, field: &'static str, max: i64) -> Result<i64, DecodeError> {
        let (at, v) = self.number_a(field)?;
        if !(0..=max).contains(&v) {
            return Err(self.bad(at, field, format!("value {v:#X} does not fit in {max:#X}")));
        }
        Ok(v)
    }

    pub fn u8(&mut self, field: &'static str) -> Result<u8, DecodeError> {
        let v = match self.dialect {
            Dialect::A => self.ranged_a(field, 0xFF)? as u8,
            Dialect::B => self.bytes(1, field)?[0],
        };
        self.index += 1;
        Ok(v)
    }

    pub fn u16(&mut self, field: &'static str) -> Result<u16, DecodeError> {
        let v = match self.dialect {
            Dialect::A => self.ranged_a(field, 0xFFFF)? as u16,
            Dialect::B => {
                let b = self.bytes(2, field)?;
                u16::from_be_bytes([b[0], b[1]])
            }
        };
        self.index += 1;
        Ok(v)
    }

    pub fn u32(&mut self, field: &'static str) -> Result<u32, DecodeError> {
        let v = match self.dialect {
            Dialect::A => self.ranged_a(field, 0xFFFF_FFFF)? as u32,
            Dialect::B => self.be4(field)?,
        };
        self.index += 1;
        Ok(v)
    }

    /// A signed 32-bit value: CoLa A writes it as 32-bit two's complement hex (`FFF92230` =
    /// −450000), or as signed decimal.
    pub fn i32(&mut self, field: &'static str) -> Result<i32, DecodeError> {
        let v = match self.dialect {
            Dialect::A => {
                let (at, v) = self.number_a(field)?;
                if (0..=0xFFFF_FFFF).contains(&v) {
                    v as u32 as i32
                } else if let Ok(v) = i32::try_from(v) {
                    v
                } else {
                    return Err(self.bad(at, field, format!("{v} does not fit in 32 bits")));
                }
            }
            Dialect::B => self.be4(field)? as i32,
        };
        self.index += 1;
        Ok(v)
    }

    /// A signed 16-bit value (two's complement in both dialects).
    pub fn i16(&mut self, field: &'static str) -> Result<i16, DecodeError> {
        Ok(self.u16(field)? as i16)
    }

    /// An IEEE-754 single (CoLa A: its bits as hex).
    pub fn f32(&mut self, field: &'static str) -> Result<f32, DecodeError> {
        let v = match self.dialect {
            Dialect::A => f32::from_bits(self.ranged_a(field, 0xFFFF_FFFF)? as u32),
            Dialect::B => f32::from_bits(self.be4(field)?),
        };
        self.index += 1;
        Ok(v)
    }

    fn be4(&mut self, field: &'static str) -> Result<u32, DecodeError> {
        let b = self.bytes(4, field)?;
        Ok(u32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// A fixed-width name without length prefix (channel names: `DIST1`, `RSSI1`).
    pub fn fixed_name(
        &mut self,
        width: usize,
        field: &'static str,
    ) -> Result<&'a str, DecodeError> {
        let (at, b) = match self.dialect {
            Dialect::A => self.token(field)?,
            Dialect::B => (self.pos, self.bytes(width, field)?),
        };
        if b.len() != width || !b.iter().all(u8::is_ascii_alphanumeric) {
            return Err(self.bad(
                at,
                field,
                format!("{} is not a {width}-character name", Snippet(b)),
            ));
        }
        self.index += 1;
        Ok(ascii(b))
    }

    /// A string with its length prefix. It may contain spaces.
    pub fn string(&mut self, field: &'static str) -> Result<&'a str, DecodeError> {
        let len = match self.dialect {
            Dialect::A => self.ranged_a(field, 0xFFFF)? as usize,
            Dialect::B => {
                let b = self.bytes(2, field)?;
                usize::from(u16::from_be_bytes([b[0], b[1]]))
            }
        };
        let at = self.pos;
        if len == 0 {
            self.index += 1;
            return Ok("");
        }
        let b = self.bytes(len, field)?;
        if self.dialect == Dialect::A && self.pos < self.data.len() {
            if self.data[self.pos] != b' ' {
                return Err(self.bad(
                    self.pos,
                    field,
                    format!("string of length {len} is not followed by a space"),
                ));
            }
            self.pos += 1;
            if self.pos == self.data.len() {
                self.index += 1;
                return Err(self.truncated("field after the trailing space"));
            }
        }
        let Ok(s) = std::str::from_utf8(b) else {
            return Err(self.bad(at, field, format!("string {} is not UTF-8", Snippet(b))));
        };
        self.index += 1;
        Ok(s)
    }

    /// `count` values of `bits` (8 or 16) each, checked and kept as a view.
    pub fn values(
        &mut self,
        count: usize,
        bits: u8,
        field: &'static str,
    ) -> Result<Values<'a>, DecodeError> {
        let width = usize::from(bits / 8);
        match self.dialect {
            Dialect::B => {
                let b = self.bytes(count * width, field)?;
                self.index += count;
                Ok(Values {
                    raw: b,
                    count,
                    bits,
                    dialect: Dialect::B,
                })
            }
            Dialect::A => {
                // The hot loop of CoLa A scans: one pass over the bytes, a table per byte.
                let data = self.data;
                let start = self.pos;
                let max_digits = width * 2;
                if let Some(end) = scan_tokens(data, start, count, max_digits) {
                    self.pos = end;
                    self.index += count;
                    if end == data.len() && data.last() == Some(&b' ') {
                        return Err(self.truncated("field after the trailing space"));
                    }
                    return Ok(Values {
                        raw: &data[start..end],
                        count,
                        bits,
                        dialect: Dialect::A,
                    });
                }
                // Something is wrong: find out exactly what, token by token.
                self.tokens_a(count, bits, field, |_| ())
            }
        }
    }

    /// Like [`ArgReader::values`], and appends `f(value)` of every value to `out` (the
    /// driver's hot path: DIST1 straight into the scan's ranges). On error `out` is as it was.
    pub fn values_into(
        &mut self,
        count: usize,
        bits: u8,
        field: &'static str,
        out: &mut Vec<f32>,
        f: impl Fn(u16) -> f32,
    ) -> Result<Values<'a>, DecodeError> {
        match self.dialect {
            Dialect::B => {
                let v = self.values(count, bits, field)?;
                v.map_into(out, f);
                Ok(v)
            }
            Dialect::A => {
                // Check (64 bytes at a time), then decode: two passes over the text, the first
                // fast, beat one byte-by-byte pass that checks and decodes.
                let v = self.values(count, bits, field)?;
                v.map_into(out, f);
                Ok(v)
            }
        }
    }

    /// CoLa A values token by token, each checked (with the exact error) and passed to `emit`.
    fn tokens_a(
        &mut self,
        count: usize,
        bits: u8,
        field: &'static str,
        mut emit: impl FnMut(u16),
    ) -> Result<Values<'a>, DecodeError> {
        let data = self.data;
        let start = self.pos;
        let max_digits = usize::from(bits / 4);
        let mut i = start;
        for k in 0..count {
            let tok = i;
            let mut v = 0u32;
            while let Some(&b) = data.get(i) {
                match HEX[usize::from(b)] {
                    SPACE => break,
                    BAD => {
                        self.index += k;
                        return Err(self.bad(
                            tok,
                            field,
                            format!("byte {:?} in a {bits}-bit hex value", char::from(b)),
                        ));
                    }
                    h => {
                        v = (v << 4) | u32::from(h);
                        i += 1;
                    }
                }
            }
            let len = i - tok;
            if len == 0 || len > max_digits {
                self.index += k;
                let end = data[tok..]
                    .iter()
                    .position(|&b| b == b' ')
                    .map_or(data.len(), |p| p + tok);
                return Err(self.bad(
                    tok,
                    field,
                    format!("{} is not a {bits}-bit hex value", Snippet(&data[tok..end])),
                ));
            }
            emit(v as u16);
            if i < data.len() {
                i += 1;
            } else if k + 1 < count {
                self.pos = i;
                self.index += k + 1;
                return Err(self.truncated(field));
            }
        }
        self.pos = i;
        self.index += count;
        if self.pos == data.len() && data.last() == Some(&b' ') {
            return Err(self.truncated("field after the trailing space"));
        }
        Ok(Values {
            raw: &data[start..i],
            count,
            bits,
            dialect: Dialect::A,
        })
    }

    /// Fails unless every byte has been read.
    pub fn finish(&self) -> Result<(), DecodeError> {
        if self.pos < self.data.len() {
            return Err(DecodeError::Trailing {
                offset: self.offset(),
                count: self.data.len() - self.pos,
            });
        }
        Ok(())
    }
}

/// Parses a CoLa A number: hex without sign (at most 8 digits), or decimal with a sign.
#[inline]
pub fn parse_number_a(tok: &[u8]) -> Option<i64> {
    match tok.first()? {
        b'+' | b'-' => {
            let neg = tok[0] == b'-';
            let digits = &tok[1..];
            if digits.is_empty() || digits.len() > 10 {
                return None;
            }
            let mut v: i64 = 0;
            for &d in digits {
                if !d.is_ascii_digit() {
                    return None;
                }
                v = v * 10 + i64::from(d - b'0');
            }
            Some(if neg { -v } else { v })
        }
        _ => {
            if tok.len() > 8 {
                return None;
            }
            let mut v: u32 = 0;
            for &d in tok {
                v = (v << 4) | u32::from(hex_digit(d)?);
            }
            Some(i64::from(v))
        }
    }
}

#[inline]
fn hex_digit(d: u8) -> Option<u8> {
    match HEX[usize::from(d)] {
        v @ 0..=15 => Some(v),
        _ => None,
    }
}

const ONES: u64 = 0x0101_0101_0101_0101;
const HIGH: u64 = 0x8080_8080_8080_8080;

/// High bit set in every byte of `x` (all bytes < 0x80) that lies in `lo..=hi` (lo ≥ 1).
#[inline(always)]
fn in_range(x: u64, lo: u8, hi: u8) -> u64 {
    let ge = x.wrapping_add(u64::from(0x80 - lo) * ONES);
    let gt = x.wrapping_add(u64::from(0x7F - hi) * ONES);
    ge & !gt & HIGH
}

/// One bit per byte (bit k = byte k) from the high bits of `m`.
#[inline(always)]
fn movemask(m: u64) -> u32 {
    (((m >> 7).wrapping_mul(0x0102_0408_1020_4080)) >> 56) as u32
}

/// Checks `count` space-separated hex tokens of at most `max_digits` digits from `start`,
/// eight bytes at a time (CoLa A scans are a few kB of such tokens). Returns the position
/// after the last token's separating space (or the end of `data` if the last token ends
/// it), or `None` when anything is wrong: the caller then finds the exact error.
#[inline]
fn scan_tokens(data: &[u8], start: usize, count: usize, max_digits: usize) -> Option<usize> {
    if count == 0 {
        return Some(start);
    }
    let bytes = data.get(start..)?;
    let max = max_digits as u32;
    let mut spaces = 0usize;
    let mut run = 0u32; // digits of the token still open at the end of the last word
    let mut last_space = true; // "after a separator": a space here is an empty token
    let mut i = 0;
    // 64 bytes at a time: a space bit mask per block, then the token checks on the mask.
    while i + 64 <= bytes.len() {
        let mut mask = 0u64;
        let mut bad = 0u64;
        for (w, c) in bytes[i..i + 64].chunks_exact(8).enumerate() {
            let mut word = [0u8; 8];
            word.copy_from_slice(c);
            let x = u64::from_le_bytes(word);
            let sp = in_range(x, b' ', b' ');
            // 'A'-'F' to 'a'-'f'. Digits are tested on `x`: `| 0x20` would make 0x10..=0x19
            // digits too.
            let y = x | (0x20 * ONES);
            let hex = in_range(x, b'0', b'9') | in_range(y, b'a', b'f');
            // One test per block: a byte ≥ 0x80, or one that is neither space nor digit.
            bad |= x | !(sp | hex);
            mask |= u64::from(movemask(sp)) << (8 * w);
        }
        if bad & HIGH != 0 {
            break; // a byte that is neither: it may lie after the last token
        }
        let n = mask.count_ones() as usize;
        if spaces + n >= count {
            break; // the last token ends in this block: finish byte by byte
        }
        if mask & ((mask << 1) | u64::from(last_space)) != 0 {
            return None; // two spaces in a row
        }
        if mask == 0 {
            run += 64;
        } else {
            if run + mask.trailing_zeros() > max {
                return None;
            }
            let digits = !mask;
            let mut long = digits;
            for k in 1..=max {
                long &= digits >> k;
            }
            if long != 0 {
                return None;
            }
            run = mask.leading_zeros();
        }
        if run > max {
            return None;
        }
        last_space = mask >> 63 != 0;
        spaces += n;
        i += 64;
    }
    for (j, &b) in bytes[i..].iter().enumerate() {
        if b == b' ' {
            if last_space {
                return None;
            }
            spaces += 1;
            if spaces == count {
                return Some(start + i + j + 1);
            }
            last_space = true;
            run = 0;
        } else {
            if HEX[usize::from(b)] > 15 {
                return None;
            }
            run += 1;
            if run > max {
                return None;
            }
            last_space = false;
        }
    }
    (spaces + 1 == count && !last_space && run > 0).then_some(data.len())
}

const SPACE: u8 = 0x10;
const BAD: u8 = 0xFF;
/// Per byte: its hex value, `SPACE`, or `BAD`.
static HEX: [u8; 256] = {
    let mut t = [BAD; 256];
    let mut i = 0;
    while i < 10 {
        t[b'0' as usize + i] = i as u8;
        i += 1;
    }
    let mut i = 0;
    while i < 6 {
        t[b'A' as usize + i] = 10 + i as u8;
        t[b'a' as usize + i] = 10 + i as u8;
        i += 1;
    }
    t[b' ' as usize] = SPACE;
    t
};

/// A checked run of channel values, decoded on iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Values<'a> {
    raw: &'a [u8],
    count: usize,
    bits: u8,
    dialect: Dialect,
}

impl<'a> Values<'a> {
    pub fn len(&self) -> usize {
        self.count
    }
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }
    /// 8 or 16.
    pub fn bits(&self) -> u8 {
        self.bits
    }
    /// Appends `f(value)` for every value to `out`, with one tight loop per encoding (no
    /// allocation when `out` has room).
    #[inline]
    pub fn map_into(&self, out: &mut Vec<f32>, f: impl Fn(u16) -> f32) {
        match (self.dialect, self.bits) {
            (Dialect::B, 16) => {
                // Written in place so that the loop vectorises.
                let base = out.len();
                out.resize(base + self.count, 0.0);
                for (o, c) in out[base..].iter_mut().zip(self.raw.chunks_exact(2)) {
                    *o = f(u16::from_be_bytes([c[0], c[1]]));
                }
            }
            (Dialect::B, _) => {
                out.extend(self.raw.iter().take(self.count).map(|&b| f(u16::from(b))))
            }
            (Dialect::A, _) => {
                let base = out.len();
                out.resize(base + self.count, 0.0);
                // Written into the sized output (no `push` and its capacity test per value).
                // Most values have the same number of digits, so the branch at each token end
                // predicts well: this byte loop beat a decoder driven by a 64-byte space mask.
                let mut slots = out[base..].iter_mut();
                let mut v = 0u16;
                for &b in self.raw {
                    let h = HEX[usize::from(b)];
                    if h == SPACE {
                        if let Some(o) = slots.next() {
                            *o = f(v);
                        }
                        v = 0;
                    } else {
                        v = (v << 4) | u16::from(h);
                    }
                }
                // The last value, when the text ends without a space.
                if let Some(o) = slots.next() {
                    *o = f(v);
                }
            }
        }
    }

    /// The values. They were validated when the telegram was parsed.
    pub fn iter(&self) -> ValuesIter<'a> {
        ValuesIter {
            raw: self.raw,
            left: self.count,
            bits: self.bits,
            dialect: self.dialect,
        }
    }
}

/// Iterator over [`Values`].
#[derive(Debug, Clone)]
pub struct ValuesIter<'a> {
    raw: &'a [u8],
    left: usize,
    bits: u8,
    dialect: Dialect,
}

impl Iterator for ValuesIter<'_> {
    type Item = u16;
    #[inline]
    fn next(&mut self) -> Option<u16> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        match (self.dialect, self.bits) {
            (Dialect::B, 16) => {
                let (v, rest) = self.raw.split_at_checked(2)?;
                self.raw = rest;
                Some(u16::from_be_bytes([v[0], v[1]]))
            }
            (Dialect::B, _) => {
                let (v, rest) = self.raw.split_first()?;
                self.raw = rest;
                Some(u16::from(*v))
            }
            (Dialect::A, _) => {
                let mut v: u16 = 0;
                let mut i = 0;
                while let Some(&d) = self.raw.get(i) {
                    let h = HEX[usize::from(d)];
                    if h > 15 {
                        break;
                    }
                    v = (v << 4) | u16::from(h);
                    i += 1;
                }
                self.raw = self.raw.get(i + 1..).unwrap_or(&[]);
                Some(v)
            }
        }
    }
    fn size_hint(&self) -> (usize, Option<usize>) {
        (self.left, Some(self.left))
    }
}

impl ExactSizeIterator for ValuesIter<'_> {}

/// One argument of a telegram to send.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Arg<'a> {
    U8(u8),
    U16(u16),
    U32(u32),
    /// Sent as signed decimal in CoLa A (`+1`, `-450000`), as hosts write parameters.
    I32(i32),
    /// Received-style signed value: 32-bit two's complement hex in CoLa A (`FFF92230`).
    I32Hex(i32),
    /// Bits of a float (CoLa A: hex).
    F32(f32),
    /// Length-prefixed string.
    Str(&'a str),
    /// Bytes as they are: CoLa A text or CoLa B binary (emitted with the separator only).
    Raw(&'a [u8]),
}

/// Builds a telegram (framed, ready to send) into `out`.
///
/// CoLa B writes a space after the name only when arguments follow, as in the fixtures
/// (`sRN FirmwareVersion`, `sEN LMDscandata \x01`).
pub fn encode(
    dialect: Dialect,
    command_type: &str,
    name: &str,
    args: &[Arg<'_>],
    out: &mut Vec<u8>,
) {
    let mut payload = Vec::with_capacity(32 + args.len() * 4);
    payload.extend_from_slice(command_type.as_bytes());
    if !name.is_empty() {
        payload.push(b' ');
        payload.extend_from_slice(name.as_bytes());
    }
    match dialect {
        Dialect::A => {
            let mut s = String::new();
            for a in args {
                if matches!(a, Arg::Raw(b) if b.is_empty()) {
                    continue;
                }
                s.push(' ');
                push_arg_a(&mut s, a);
            }
            payload.extend_from_slice(s.as_bytes());
            cola::wrap_a(&payload, out);
        }
        Dialect::B => {
            if !args.is_empty() {
                payload.push(b' ');
            }
            for a in args {
                push_arg_b(&mut payload, a);
            }
            cola::wrap_b(&payload, out);
        }
    }
}

/// Appends one argument in CoLa A form (no leading space).
pub fn push_arg_a(s: &mut String, a: &Arg<'_>) {
    // Writing to a String cannot fail.
    let _ = match *a {
        Arg::U8(v) => write!(s, "{v:X}"),
        Arg::U16(v) => write!(s, "{v:X}"),
        Arg::U32(v) => write!(s, "{v:X}"),
        Arg::I32(v) => write!(s, "{v:+}"),
        Arg::I32Hex(v) => write!(s, "{:X}", v as u32),
        Arg::F32(v) => write!(s, "{:X}", v.to_bits()),
        Arg::Str(v) => write!(s, "{:X} {v}", v.len()),
        Arg::Raw(v) => {
            s.push_str(&String::from_utf8_lossy(v));
            Ok(())
        }
    };
}

/// Appends one argument in CoLa B form.
pub fn push_arg_b(p: &mut Vec<u8>, a: &Arg<'_>) {
    match *a {
        Arg::U8(v) => p.push(v),
        Arg::U16(v) => p.extend_from_slice(&v.to_be_bytes()),
        Arg::U32(v) => p.extend_from_slice(&v.to_be_bytes()),
        Arg::I32(v) | Arg::I32Hex(v) => p.extend_from_slice(&v.to_be_bytes()),
        Arg::F32(v) => p.extend_from_slice(&v.to_bits().to_be_bytes()),
        Arg::Str(v) => {
            let len = u16::try_from(v.len()).unwrap_or(u16::MAX);
            p.extend_from_slice(&len.to_be_bytes());
            p.extend_from_slice(&v.as_bytes()[..usize::from(len)]);
        }
        Arg::Raw(v) => p.extend_from_slice(v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tel(p: &[u8], d: Dialect) -> Telegram<'_> {
        Telegram::parse_payload(p, d, if d == Dialect::B { 8 } else { 0 }).unwrap()
    }

    #[test]
    fn splits_type_name_args() {
        let t = tel(b"sRA LocationName B not defined", Dialect::A);
        assert_eq!((t.command_type, t.name), ("sRA", "LocationName"));
        assert_eq!(t.args_reader().string("name").unwrap(), "not defined");
        let t = tel(b"sRI0", Dialect::A);
        assert_eq!((t.command_type, t.name, t.args), ("sRI", "0", &b""[..]));
        let t = tel(b"sWA EIHstCola ", Dialect::B);
        assert_eq!((t.name, t.args), ("EIHstCola", &b""[..]));
        assert!(Telegram::parse_payload(b"xRA A", Dialect::A, 0).is_err());
    }

    #[test]
    fn sfa_in_both_dialects() {
        let t = tel(b"sFA\x00\x03", Dialect::B);
        assert_eq!(
            t.sopas_error().unwrap().unwrap().name,
            "VARIABLE_UNKNOWNINDEX"
        );
        let t = tel(b"sFA 3", Dialect::A);
        assert_eq!(t.sopas_error().unwrap().unwrap().code, 3);
        let t = tel(b"sFA D", Dialect::A);
        assert_eq!(
            t.sopas_error().unwrap().unwrap().name,
            "METHODIN_SERVER_BUSY"
        );
    }

    proptest::proptest! {
        #[test]
        fn fast_token_scan_agrees_with_the_slow_one(
            toks in proptest::collection::vec("[0-9A-Fa-fG \\x10-\\x19@`]{0,6}", 0..40),
            count in 0usize..45,
            digits in proptest::sample::select(vec![2usize, 4]),
        ) {
            let text = toks.join(" ");
            let data = text.as_bytes();
            let fast = scan_tokens(data, 0, count, digits);
            // The reference: token by token.
            let mut slow = None;
            let mut pos = 0usize;
            let mut ok = true;
            for k in 0..count {
                let rest = &data[pos.min(data.len())..];
                let len = rest.iter().position(|&b| b == b' ').unwrap_or(rest.len());
                let tok = &rest[..len];
                if tok.is_empty() || tok.len() > digits || !tok.iter().all(u8::is_ascii_hexdigit) { ok = false; break; }
                pos += len;
                if pos < data.len() { pos += 1; } else if k + 1 < count { ok = false; break; }
            }
            if ok { slow = Some(if count == 0 { 0 } else { pos }); }
            proptest::prop_assert_eq!(fast, slow, "{:?} count {} digits {}", text, count, digits);
        }
    }

    proptest::proptest! {
        #[test]
        fn fast_decode_agrees_with_the_values(
            vals in proptest::collection::vec(0u16..=0xFFFF, 1..300),
            lower in proptest::bool::ANY,
            head in "[0-9A-F]{0,3}",
            tail in proptest::bool::ANY,
        ) {
            let toks: Vec<String> = vals
                .iter()
                .map(|v| if lower { format!("{v:x}") } else { format!("{v:X}") })
                .collect();
            let mut text = if head.is_empty() { String::new() } else { format!("{head} ") };
            text.push_str(&toks.join(" "));
            if tail {
                text.push_str(" 0");
            }
            let mut r = ArgReader::new(text.as_bytes(), Dialect::A, 0);
            if !head.is_empty() {
                r.u16("head").unwrap();
            }
            let mut out = vec![-1.0f32];
            let v = r.values_into(vals.len(), 16, "v", &mut out, f32::from).unwrap();
            let want: Vec<f32> = vals.iter().map(|&x| f32::from(x)).collect();
            proptest::prop_assert_eq!(&out[1..], &want[..]);
            proptest::prop_assert_eq!(v.iter().collect::<Vec<_>>(), vals);
        }
    }

    #[test]
    fn control_bytes_are_not_digits() {
        // 0x10..=0x19 | 0x20 is '0'..='9': the fast scan must not take them for digits.
        for b in [0x10u8, 0x15, 0x19, 0x00, 0x7F] {
            let mut text = vec![b'1'; 200];
            for i in (1..200).step_by(2) {
                text[i] = b' ';
            }
            text[150] = b;
            let mut r = ArgReader::new(&text, Dialect::A, 0);
            let mut out = Vec::new();
            let e = r
                .values_into(100, 16, "v", &mut out, f32::from)
                .unwrap_err();
            assert!(
                matches!(
                    e,
                    DecodeError::BadField {
                        offset: 150,
                        index: 77,
                        ..
                    }
                ),
                "{b:#x}: {e}"
            );
            assert!(out.is_empty());
        }
    }

    #[test]
    fn numbers_in_cola_a() {
        let mut r = ArgReader::new(b"FFF92230 -450000 5DC 10000", Dialect::A, 0);
        assert_eq!(r.i32("a").unwrap(), -450000);
        assert_eq!(r.i32("b").unwrap(), -450000);
        assert_eq!(r.u16("c").unwrap(), 1500);
        let e = r.u16("d").unwrap_err();
        assert!(
            matches!(
                e,
                DecodeError::BadField {
                    offset: 21,
                    index: 5,
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn encodes_like_the_fixtures() {
        let mut out = Vec::new();
        encode(Dialect::B, "sRN", "LMDscandata", &[], &mut out);
        // TiM781 operating instructions p.41.
        assert_eq!(
            hex::encode(&out),
            "020202020000000f73524e204c4d447363616e6461746105"
        );
        out.clear();
        encode(Dialect::A, "sEN", "LMDscandata", &[Arg::U8(1)], &mut out);
        assert_eq!(out, b"\x02sEN LMDscandata 1\x03");
        out.clear();
        encode(Dialect::B, "sEN", "LMDscandata", &[Arg::U8(1)], &mut out);
        assert_eq!(
            hex::encode(&out),
            "020202020000001173454e204c4d447363616e646174612001".to_owned() + "33"
        );
    }
}
