//! NMEA framing of our own: bytes in, checksummed sentences (or errors with their position) out.
//!
//! Rules (docs/gps.md, Framing):
//! - A sentence starts at **every** `$`. That resynchronises after binary (UBX, CASIC),
//!   handles the `$$GNGGA` prefix of the ST Teseo and splits glued sentences.
//! - It ends at `\r` or `\n`. A sentence cut short by the next `$` is an error.
//! - A byte outside printable ASCII, or more than [`MAX_SENTENCE_LEN`] bytes before the end,
//!   rejects the chunk; bytes are then skipped until the next `$` or line end.
//! - It must end in `*hh`, and the XOR of the bytes between `$` and `*` must equal `hh`.
//! - Bytes outside any sentence (gpsd's `#` comment lines, binary frames, `!AIVDM`) are not
//!   NMEA sentences and are skipped without an error.
//!
//! Sans-I/O: [`NmeaFramer::feed`] takes any slice of the stream (chunks may split sentences
//! anywhere) and calls back once per sentence or error.

use std::fmt;

/// The longest sentence accepted, `$` to checksum (the `nmea` crate's limit; NMEA itself says 82).
pub const MAX_SENTENCE_LEN: usize = nmea::SENTENCE_MAX_LEN;

/// Where in the stream something starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Position {
    /// Byte offset from the start of the stream.
    pub offset: u64,
    /// Line number (1-based; lines end at `\n`).
    pub line: u64,
}

impl fmt::Display for Position {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}, byte {}", self.line, self.offset)
    }
}

/// What was wrong with a chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameErrorKind {
    /// A byte that is not printable ASCII (binary data, line noise).
    NonAscii { byte: u8, at: u64 },
    /// No line end within [`MAX_SENTENCE_LEN`] bytes.
    TooLong,
    /// Cut short by the next `$` before its line end.
    Truncated { len: usize },
    /// No `*hh` checksum at the end.
    NoChecksum,
    /// The checksum does not match.
    Checksum { calculated: u8, found: u8 },
}

impl FrameErrorKind {
    /// A short name for counters (`ErrorCounts` keys).
    pub fn name(&self) -> &'static str {
        match self {
            Self::NonAscii { .. } => "non_ascii",
            Self::TooLong => "too_long",
            Self::Truncated { .. } => "truncated",
            Self::NoChecksum => "no_checksum",
            Self::Checksum { .. } => "checksum",
        }
    }
}

/// A rejected chunk and where it started.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameError {
    pub kind: FrameErrorKind,
    /// Start of the rejected chunk (its `$`).
    pub at: Position,
    /// The first bytes of the chunk, printable ASCII only, for the message.
    pub head: String,
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind {
            FrameErrorKind::NonAscii { byte, at } => write!(
                f,
                "{}: non-ASCII byte 0x{byte:02x} at byte {at} in sentence {:?}",
                self.at, self.head
            ),
            FrameErrorKind::TooLong => write!(
                f,
                "{}: sentence {:?}… longer than {MAX_SENTENCE_LEN} bytes",
                self.at, self.head
            ),
            FrameErrorKind::Truncated { len } => write!(
                f,
                "{}: sentence {:?} cut off by a new '$' after {len} bytes",
                self.at, self.head
            ),
            FrameErrorKind::NoChecksum => write!(
                f,
                "{}: sentence {:?} does not end in a '*hh' checksum",
                self.at, self.head
            ),
            FrameErrorKind::Checksum { calculated, found } => write!(
                f,
                "{}: checksum of {:?} is {calculated:02X}, sentence says {found:02X}",
                self.at, self.head
            ),
        }
    }
}

impl std::error::Error for FrameError {}

/// What the framer hands out.
#[derive(Debug, PartialEq, Eq)]
pub enum Framed<'a> {
    /// A complete sentence with a verified checksum, `$` to the checksum digits, without the
    /// line end.
    Sentence {
        text: &'a str,
        at: Position,
    },
    Error(FrameError),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Between sentences: skip until `$`.
    Idle,
    /// Collecting a sentence into `buf`.
    Sentence,
    /// After a rejected chunk: skip until `$` or a line end.
    Skip,
}

/// The sans-I/O NMEA framer.
#[derive(Debug, Clone)]
pub struct NmeaFramer {
    buf: Vec<u8>,
    state: State,
    offset: u64,
    line: u64,
    start: Position,
}

impl Default for NmeaFramer {
    fn default() -> Self {
        Self::new()
    }
}

impl NmeaFramer {
    pub fn new() -> Self {
        Self {
            buf: Vec::with_capacity(MAX_SENTENCE_LEN + 1),
            state: State::Idle,
            offset: 0,
            line: 1,
            start: Position::default(),
        }
    }

    /// Bytes consumed so far.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    /// Feeds the next bytes of the stream; `emit` is called for every sentence and error that
    /// completes within them. A sentence still open at the end waits for the next call.
    pub fn feed(&mut self, bytes: &[u8], mut emit: impl FnMut(Framed<'_>)) {
        let mut i = 0;
        while i < bytes.len() {
            match self.state {
                State::Idle | State::Skip => {
                    // Fast path over comment lines and binary frames.
                    let rest = &bytes[i..];
                    let stop = if self.state == State::Idle {
                        rest.iter().position(|&b| b == b'$')
                    } else {
                        rest.iter()
                            .position(|&b| b == b'$' || b == b'\n' || b == b'\r')
                    };
                    let skipped = stop.unwrap_or(rest.len());
                    self.count(&rest[..skipped]);
                    i += skipped;
                    let Some(&b) = bytes.get(i) else { break };
                    if b == b'$' {
                        self.begin();
                    } else {
                        self.state = State::Idle;
                        self.count(&[b]);
                    }
                    i += 1;
                }
                State::Sentence => {
                    // Fast path: copy the run of ordinary sentence bytes at once.
                    let rest = &bytes[i..];
                    let run = rest
                        .iter()
                        .position(|&b| b == b'$' || !(0x20..=0x7e).contains(&b))
                        .unwrap_or(rest.len());
                    if run > 0 {
                        let room = MAX_SENTENCE_LEN.saturating_sub(self.buf.len());
                        let take = run.min(room);
                        self.buf.extend_from_slice(&rest[..take]);
                        self.offset += take as u64;
                        i += take;
                        if run > room {
                            emit(Framed::Error(self.error(FrameErrorKind::TooLong)));
                            self.state = State::Skip;
                            self.offset += 1;
                            i += 1;
                        }
                        continue;
                    }
                    let b = rest[0];
                    match b {
                        b'$' => {
                            if self.buf.len() > 1 {
                                let len = self.buf.len();
                                emit(Framed::Error(self.error(FrameErrorKind::Truncated { len })));
                            }
                            // A lone '$' before another ('$$GNGGA') is not an error.
                            self.begin();
                        }
                        b'\r' | b'\n' => {
                            self.finish(&mut emit);
                            self.state = State::Idle;
                            self.count(&[b]);
                        }
                        0x20..=0x7e => {
                            if self.buf.len() >= MAX_SENTENCE_LEN {
                                emit(Framed::Error(self.error(FrameErrorKind::TooLong)));
                                self.state = State::Skip;
                            } else {
                                self.buf.push(b);
                            }
                            self.offset += 1;
                        }
                        _ => {
                            let at = self.offset;
                            emit(Framed::Error(
                                self.error(FrameErrorKind::NonAscii { byte: b, at }),
                            ));
                            self.state = State::Skip;
                            self.count(&[b]);
                        }
                    }
                    i += 1;
                }
            }
        }
    }

    /// The end of the input (a log file's end): a sentence still open is framed as if its line
    /// ended here, so that a last line without a newline is read, or reported, not dropped.
    pub fn end(&mut self, mut emit: impl FnMut(Framed<'_>)) {
        if self.state == State::Sentence {
            self.finish(&mut emit);
        }
        self.state = State::Idle;
    }

    fn count(&mut self, skipped: &[u8]) {
        self.offset += skipped.len() as u64;
        self.line += skipped.iter().filter(|&&b| b == b'\n').count() as u64;
    }

    fn begin(&mut self) {
        self.buf.clear();
        self.buf.push(b'$');
        self.state = State::Sentence;
        self.start = Position {
            offset: self.offset,
            line: self.line,
        };
        self.offset += 1;
    }

    fn error(&self, kind: FrameErrorKind) -> FrameError {
        let head: String = self.buf.iter().take(24).map(|&b| b as char).collect();
        FrameError {
            kind,
            at: self.start,
            head,
        }
    }

    fn finish(&mut self, emit: &mut impl FnMut(Framed<'_>)) {
        let buf = &self.buf;
        if buf.len() <= 1 {
            // A bare '$' line carries nothing.
            return;
        }
        let star = buf.iter().position(|&b| b == b'*');
        let found = star.and_then(|s| match buf.get(s + 1..) {
            Some(&[h, l]) => Some((hex(h)? << 4) | hex(l)?),
            _ => None,
        });
        let (Some(star), Some(found)) = (star, found) else {
            emit(Framed::Error(self.error(FrameErrorKind::NoChecksum)));
            return;
        };
        let calculated = buf
            .get(1..star)
            .unwrap_or_default()
            .iter()
            .fold(0u8, |c, &b| c ^ b);
        if calculated != found {
            emit(Framed::Error(
                self.error(FrameErrorKind::Checksum { calculated, found }),
            ));
            return;
        }
        match std::str::from_utf8(buf) {
            Ok(text) => emit(Framed::Sentence {
                text,
                at: self.start,
            }),
            // Unreachable: only printable ASCII is ever pushed. Reported, not panicked on.
            Err(_) => emit(Framed::Error(self.error(FrameErrorKind::NonAscii {
                byte: 0,
                at: self.start.offset,
            }))),
        }
    }
}

fn hex(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'A'..=b'F' => Some(b - b'A' + 10),
        b'a'..=b'f' => Some(b - b'a' + 10),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[derive(Debug, PartialEq)]
    enum Out {
        S(String, Position),
        E(FrameErrorKind, Position),
    }

    fn run(chunks: &[&[u8]]) -> Vec<Out> {
        let mut f = NmeaFramer::new();
        let mut out = Vec::new();
        for c in chunks {
            f.feed(c, |x| {
                out.push(match x {
                    Framed::Sentence { text, at } => Out::S(text.to_owned(), at),
                    Framed::Error(e) => Out::E(e.kind, e.at),
                })
            });
        }
        out
    }

    fn pos(offset: u64, line: u64) -> Position {
        Position { offset, line }
    }

    const GGA: &str = "$GPGGA,092750.000,5321.6802,N,00630.3372,W,1,8,1.03,61.7,M,55.2,M,,*76";

    #[test]
    fn plain_sentences_with_crlf_and_comments() {
        let data = format!("# comment $ not\n{GGA}\r\n{GGA}\n");
        let out = run(&[data.as_bytes()]);
        // The '$' in the comment starts a chunk that has no checksum.
        assert_eq!(
            out,
            vec![
                Out::E(FrameErrorKind::NoChecksum, pos(10, 1)),
                Out::S(GGA.into(), pos(16, 2)),
                Out::S(GGA.into(), pos(16 + GGA.len() as u64 + 2, 3)),
            ]
        );
    }

    #[test]
    fn split_anywhere() {
        let data = format!("{GGA}\r\n{GGA}\r\n");
        let whole = run(&[data.as_bytes()]);
        for cut in 0..data.len() {
            let (a, b) = data.as_bytes().split_at(cut);
            assert_eq!(run(&[a, b]), whole, "cut at {cut}");
        }
        let bytes: Vec<&[u8]> = data.as_bytes().chunks(1).collect();
        assert_eq!(run(&bytes), whole);
    }

    #[test]
    fn double_dollar_and_glued_sentences() {
        let teseo = format!("${GGA}\r\n");
        assert_eq!(
            run(&[teseo.as_bytes()]),
            vec![Out::S(GGA.into(), pos(1, 1))]
        );
        let glued = "$GPGSA,A,3,,,,,,16,18,,22,24,,,3.6,2.1,2.2*3C$GPRMC,092751.000,A,5321.6802,N,00630.3371,W,0.06,31.66,280511,,,A*45\n";
        let out = run(&[glued.as_bytes()]);
        assert_eq!(out.len(), 2);
        assert!(matches!(
            out[0],
            Out::E(FrameErrorKind::Truncated { len: 45 }, _)
        ));
        assert!(matches!(&out[1], Out::S(s, _) if s.starts_with("$GPRMC")));
    }

    #[test]
    fn binary_before_a_sentence_resyncs() {
        let mut data = vec![0xb5, 0x62, 0x01, b'$', 0x07, 0xff, 0x00];
        data.extend_from_slice(GGA.as_bytes());
        data.extend_from_slice(b"\r\n");
        let out = run(&[&data]);
        assert_eq!(out.len(), 2);
        assert_eq!(
            out[0],
            Out::E(FrameErrorKind::NonAscii { byte: 0x07, at: 4 }, pos(3, 1))
        );
        assert_eq!(out[1], Out::S(GGA.into(), pos(7, 1)));
    }

    #[test]
    fn checksum_and_trailer_errors() {
        let bad = GGA.replace("*76", "*77");
        let out = run(&[format!("{bad}\n$GPGGA,1,2\n$GPGGA,1*7\n$GPGGA,1*7G\n").as_bytes()]);
        assert_eq!(
            out.iter()
                .map(|o| match o {
                    Out::E(k, _) => k.name(),
                    Out::S(..) => "ok",
                })
                .collect::<Vec<_>>(),
            ["checksum", "no_checksum", "no_checksum", "no_checksum"]
        );
        assert!(matches!(
            out[0],
            Out::E(
                FrameErrorKind::Checksum {
                    calculated: 0x76,
                    found: 0x77
                },
                _
            )
        ));
        // Lower-case hex is accepted.
        let lower = "$GPTXT,01,01,02,ANTSTATUS=OK*3b\n";
        assert!(matches!(&run(&[lower.as_bytes()])[0], Out::S(..)));
    }

    #[test]
    fn over_long_chunk() {
        let long = format!("$GYOACC,{}*00\n{GGA}\n", "1".repeat(120));
        let out = run(&[long.as_bytes()]);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0], Out::E(FrameErrorKind::TooLong, pos(0, 1)));
        assert_eq!(out[1], Out::S(GGA.into(), pos(132, 2)));
        // Exactly the limit is fine.
        let body = "A".repeat(MAX_SENTENCE_LEN - 3);
        let cs = body.bytes().fold(0u8, |c, b| c ^ b);
        let s = format!("${body}*{cs:02X}");
        assert_eq!(s.len(), MAX_SENTENCE_LEN + 1);
        let out = run(&[format!("{s}\n").as_bytes()]);
        assert!(matches!(out[0], Out::E(FrameErrorKind::TooLong, _)));
        let s = format!(
            "${}*{:02X}",
            &body[1..],
            body[1..].bytes().fold(0u8, |c, b| c ^ b)
        );
        assert!(matches!(
            &run(&[format!("{s}\n").as_bytes()])[0],
            Out::S(..)
        ));
    }

    #[test]
    fn error_messages_name_position_and_content() {
        let mut msgs = Vec::new();
        let mut f = NmeaFramer::new();
        f.feed(
            format!("x\n{}\n", GGA.replace("*76", "*00")).as_bytes(),
            |x| {
                if let Framed::Error(e) = x {
                    msgs.push(e.to_string());
                }
            },
        );
        assert_eq!(msgs.len(), 1);
        assert!(msgs[0].contains("line 2, byte 2"), "{}", msgs[0]);
        assert!(msgs[0].contains("$GPGGA,092750.000"), "{}", msgs[0]);
        assert!(
            msgs[0].contains("76") && msgs[0].contains("00"),
            "{}",
            msgs[0]
        );
    }

    proptest! {
        #[test]
        fn random_bytes_never_panic_and_sentences_are_valid(
            chunks in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..200), 0..20)
        ) {
            let mut f = NmeaFramer::new();
            let mut total = 0u64;
            for c in &chunks {
                total += c.len() as u64;
                f.feed(c, |x| if let Framed::Sentence { text, .. } = x {
                    assert!(text.starts_with('$') && text.len() <= MAX_SENTENCE_LEN);
                    assert!(text.bytes().all(|b| (0x20..0x7f).contains(&b)));
                });
            }
            prop_assert_eq!(f.offset(), total);
        }

        #[test]
        fn a_good_sentence_after_any_garbage_is_found(garbage in proptest::collection::vec(any::<u8>(), 0..300)) {
            let mut data = garbage;
            data.extend_from_slice(b"\n");
            data.extend_from_slice(GGA.as_bytes());
            data.extend_from_slice(b"\r\n");
            let out = run(&[&data]);
            prop_assert!(matches!(out.last(), Some(Out::S(s, _)) if s == GGA));
        }
    }
}
