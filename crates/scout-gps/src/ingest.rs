//! The whole NMEA ingestion as one sans-I/O core: bytes → framer → `nmea::parse_str` →
//! epoch assembler → acceptance, with the health counters. The actor, `scout nmea check`, the
//! fuzz target and the benchmark all run this same code.

use crate::GpsError;
use crate::acceptance::{FixAcceptance, Rejection};
use crate::assembler::{Data, Epoch, EpochFlags, FixAssembler, Parsed};
use crate::fallback::{FallbackFix, parse_gga_sbas, parse_gns, parse_leap_second};
use crate::fields;
use crate::framer::{Framed, NmeaFramer, Position};
use nmea::{ParseResult, SentenceType};
use scout_types::config::GpsParams;
use scout_types::health::GpsHealth;
use scout_types::{GpsFix, Stamp};

/// What ingestion reports, in stream order.
#[derive(Debug)]
pub enum IngestEvent<'a> {
    /// A sentence with a good checksum, as received (for the recorder). Includes sentences of
    /// types we do not interpret.
    Sentence(&'a str),
    /// Input that was rejected (already counted in the health).
    Error(&'a GpsError),
    /// A judged epoch: `fix.trusted` says whether to navigate by it.
    Fix {
        fix: &'a GpsFix,
        flags: EpochFlags,
        rejection: Option<&'a Rejection>,
    },
}

/// Framer, parser, assembler and acceptance in one.
#[derive(Debug, Clone)]
pub struct GpsIngest {
    framer: NmeaFramer,
    assembler: FixAssembler,
    acceptance: FixAcceptance,
    health: GpsHealth,
    ignored: u64,
}

impl GpsIngest {
    pub fn new(params: &GpsParams) -> Self {
        Self {
            framer: NmeaFramer::new(),
            assembler: FixAssembler::new(),
            acceptance: FixAcceptance::new(params),
            health: GpsHealth::default(),
            ignored: 0,
        }
    }

    /// New acceptance parameters (live config); the hysteresis state is kept.
    pub fn set_params(&mut self, params: &GpsParams) {
        self.acceptance.set_params(params);
    }

    /// Counters so far.
    pub fn health(&self) -> &GpsHealth {
        &self.health
    }

    /// Sentences with a good checksum whose type the `nmea` crate does not know (proprietary
    /// `$P…`, `$SNRSTAT`, ...): valid NMEA, not an error, not interpreted.
    pub fn ignored(&self) -> u64 {
        self.ignored
    }

    /// Whether an epoch is open and not yet reported (the actor flushes after a quiet gap).
    pub fn pending(&self) -> bool {
        self.assembler.pending()
    }

    /// Feeds received bytes (any split); `on` sees every sentence, error and judged fix.
    pub fn feed(&mut self, bytes: &[u8], stamp: Stamp, mut on: impl FnMut(IngestEvent<'_>)) {
        let Self {
            framer,
            assembler,
            acceptance,
            health,
            ignored,
        } = self;
        framer.feed(bytes, |framed| {
            take(
                framed, stamp, assembler, acceptance, health, ignored, &mut on,
            )
        });
    }

    /// The input has ended (a log file): frames a last line without a newline, then closes
    /// the open epoch. A live stream never ends; it is flushed after a quiet gap instead.
    pub fn end_of_input(&mut self, stamp: Stamp, mut on: impl FnMut(IngestEvent<'_>)) {
        let Self {
            framer,
            assembler,
            acceptance,
            health,
            ignored,
        } = self;
        framer.end(|framed| {
            take(
                framed, stamp, assembler, acceptance, health, ignored, &mut on,
            )
        });
        self.flush(on);
    }

    /// Closes the open epoch (end of a log, or the stream went quiet).
    pub fn flush(&mut self, mut on: impl FnMut(IngestEvent<'_>)) {
        if let Some(epoch) = self.assembler.flush() {
            judge(epoch, &mut self.acceptance, &mut self.health, &mut on);
        }
    }
}

/// One framed sentence or framing error through parsing, assembly and acceptance.
fn take(
    framed: Framed<'_>,
    stamp: Stamp,
    assembler: &mut FixAssembler,
    acceptance: &mut FixAcceptance,
    health: &mut GpsHealth,
    ignored: &mut u64,
    mut on: &mut impl FnMut(IngestEvent<'_>),
) {
    match framed {
        Framed::Error(e) => {
            let err = GpsError::Frame(e);
            health.errors.record(err.kind(), err.to_string());
            on(IngestEvent::Error(&err));
        }
        Framed::Sentence { text, at } => {
            let Some(owned) = parse(text, at, health, ignored, &mut on) else {
                return;
            };
            let data = match &owned {
                Owned::Nmea(r) => Data::Nmea(r),
                Owned::Gns(g) => Data::Gns(g),
                Owned::Gga(g) => Data::Gga(g),
            };
            on(IngestEvent::Sentence(text));
            let b = text.as_bytes();
            let talker = [
                b.get(1).copied().unwrap_or(0),
                b.get(2).copied().unwrap_or(0),
            ];
            assembler.push(
                Parsed {
                    talker,
                    data,
                    stamp,
                },
                |epoch| judge(epoch, acceptance, health, &mut on),
            );
        }
    }
}

fn parse(
    text: &str,
    at: Position,
    health: &mut GpsHealth,
    ignored: &mut u64,
    on: &mut impl FnMut(IngestEvent<'_>),
) -> Option<Owned> {
    // Sentence types the crate does not know are valid NMEA we do not read, not errors.
    let known = text.get(3..6).is_some_and(|id| {
        SentenceType::try_from(id).is_ok() && text.as_bytes().get(6) == Some(&b',')
    });
    if !known {
        *ignored += 1;
        on(IngestEvent::Sentence(text));
        return None;
    }
    let head = || text.get(..text.len().min(24)).unwrap_or(text).to_owned();
    if let Err(f) = fields::check(text) {
        let err = GpsError::OutOfRange {
            at,
            sentence: head(),
            field: f.field,
            value: f.value,
            valid: f.valid,
        };
        health.errors.record(err.kind(), err.to_string());
        on(IngestEvent::Error(&err));
        return None;
    }
    match nmea::parse_str(text) {
        Ok(data) => {
            health.sentences += 1;
            Some(Owned::Nmea(data))
        }
        Err(e) => {
            // Where the crate fails on real sentences (GNS with per-constellation modes, GGA
            // quality 9, the leap second), read them ourselves (docs/gps.md, Fallback parser).
            let own = match text.get(3..6) {
                Some("GNS") => parse_gns(text).map(Owned::Gns),
                Some("GGA") => parse_gga_sbas(text).map(Owned::Gga),
                _ => None,
            }
            .or_else(|| parse_leap_second(text).map(Owned::Nmea));
            if own.is_some() {
                health.sentences += 1;
                return own;
            }
            let err = GpsError::Parse {
                at,
                sentence: head(),
                message: e.to_string(),
            };
            health.errors.record(err.kind(), err.to_string());
            on(IngestEvent::Error(&err));
            None
        }
    }
}

/// A sentence as read, by the crate or by us.
// A stack temporary for one sentence: boxing the big variant would allocate per sentence.
#[allow(clippy::large_enum_variant)]
enum Owned {
    Nmea(ParseResult),
    Gns(FallbackFix),
    Gga(FallbackFix),
}

fn judge(
    epoch: Epoch,
    acceptance: &mut FixAcceptance,
    health: &mut GpsHealth,
    on: &mut impl FnMut(IngestEvent<'_>),
) {
    let flags = epoch.flags;
    let (fix, rejection) = acceptance.judge(epoch);
    health.fixes += 1;
    if fix.trusted {
        health.trusted_fixes += 1;
    }
    if let Some(r) = &rejection {
        health.rejected.record(r.kind, r.message.clone());
    }
    health.trusted = fix.trusted;
    on(IngestEvent::Fix {
        fix: &fix,
        flags,
        rejection: rejection.as_ref(),
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use scout_types::FixQuality;

    fn sentence(body: &str) -> String {
        let cs = body.bytes().fold(0u8, |c, b| c ^ b);
        format!("${body}*{cs:02X}\r\n")
    }

    fn gga(t: u32, quality: u8) -> String {
        let (h, m, s) = (t / 3600, t / 60 % 60, t % 60);
        sentence(&format!(
            "GNGGA,{h:02}{m:02}{s:02}.00,5100.0000,N,00700.0000,E,{quality},10,0.8,60.0,M,47.0,M,,"
        ))
    }

    #[test]
    fn good_stream_becomes_trusted_and_counts() {
        let mut ing = GpsIngest::new(&GpsParams::default());
        let mut log = String::new();
        for t in 0..6 {
            log += &gga(36000 + t, 1);
            log += &sentence("GNGSA,A,3,01,02,03,04,05,06,,,,,,,1.5,0.8,1.2,1");
            log += &sentence("PUBX,00,ignored");
        }
        log += "$GNGGA,bad*00\r\n\u{1}junk\n";
        let mut fixes = Vec::new();
        let mut sentences = 0;
        ing.feed(log.as_bytes(), Stamp::now(), |e| match e {
            IngestEvent::Fix { fix, .. } => fixes.push(fix.trusted),
            IngestEvent::Sentence(_) => sentences += 1,
            IngestEvent::Error(_) => {}
        });
        ing.flush(|e| {
            if let IngestEvent::Fix { fix, .. } = e {
                fixes.push(fix.trusted)
            }
        });
        // trust_after_s = 3: the fourth second is the first trusted one.
        assert_eq!(fixes, [false, false, false, true, true, true]);
        let h = ing.health();
        assert_eq!(h.sentences, 12);
        assert_eq!(sentences, 18);
        assert_eq!(ing.ignored(), 6);
        assert_eq!(h.fixes, 6);
        assert_eq!(h.trusted_fixes, 3);
        assert_eq!(h.rejected.counts.get("hysteresis"), Some(&3));
        assert_eq!(h.errors.counts.get("checksum"), Some(&1));
        assert!(h.trusted);
    }

    #[test]
    fn quality_9_is_read_despite_the_crate_but_not_trusted() {
        let mut ing = GpsIngest::new(&GpsParams {
            trust_after_s: 0.0,
            ..GpsParams::default()
        });
        let mut fixes = Vec::new();
        for t in 0..2 {
            let s = sentence(&format!(
                "GPGGA,12000{t}.00,5100.0000,N,00700.0000,E,9,10,0.8,60.0,M,47.0,M,,"
            ));
            ing.feed(s.as_bytes(), Stamp::now(), |e| {
                if let IngestEvent::Fix { fix, .. } = e {
                    fixes.push((fix.quality, fix.trusted));
                }
            });
        }
        ing.flush(|e| {
            if let IngestEvent::Fix { fix, .. } = e {
                fixes.push((fix.quality, fix.trusted));
            }
        });
        assert_eq!(ing.health().errors.total(), 0);
        assert_eq!(ing.health().sentences, 2);
        // Shown as the differential fix NovAtel means by 9, but never steered by.
        assert_eq!(
            fixes,
            [(FixQuality::Dgps, false), (FixQuality::Dgps, false)]
        );
        assert_eq!(ing.health().rejected.counts.get("quality"), Some(&2));
        assert_eq!(ing.health().trusted_fixes, 0);
    }

    /// Ten good epochs, each GGA with `edit` applied to its body, through `check_bytes`.
    fn check_edited(edit: impl Fn(String) -> String) -> crate::NmeaSummary {
        let mut log = String::new();
        for t in 0..10 {
            log += &sentence(&edit(format!(
                "GNGGA,1200{t:02}.00,5100.0000,N,00700.0000,E,1,10,0.8,60.0,M,47.0,M,,"
            )));
        }
        let params = GpsParams {
            trust_after_s: 0.0,
            ..GpsParams::default()
        };
        crate::check_bytes("x.log", log.as_bytes(), &params)
    }

    #[test]
    fn impossible_fields_are_counted_and_never_trusted() {
        assert_eq!(check_edited(|b| b).trusted, 10);
        for (from, to) in [
            ("5100.0000,N", "5160.0000,N"),
            ("5100.0000,N", "5199.5000,N"),
            ("00700.0000,E", "00760.0000,E"),
            (",60.0,M", ",1e308,M"),
            (",60.0,M", ",inf,M"),
            (",60.0,M", ",NaN,M"),
            (",60.0,M", ",99999.0,M"),
            (",1,10,", ",1,999,"),
        ] {
            let s = check_edited(|b| b.replace(from, to));
            assert_eq!((s.fixes, s.trusted), (0, 0), "{to}: {s}");
            assert_eq!(s.errors.get("out_of_range"), Some(&10), "{to}: {s}");
        }
        // Quality 9: read, counted as fixes, not trusted, with the reason.
        let s = check_edited(|b| b.replace(",E,1,", ",E,9,"));
        assert_eq!((s.fixes, s.trusted), (10, 0), "{s}");
        assert_eq!(s.rejected.get("quality"), Some(&10), "{s}");
    }

    #[test]
    fn the_message_names_field_value_and_place() {
        let mut ing = GpsIngest::new(&GpsParams::default());
        let bad = sentence("GPGGA,120000.00,5100.0,N,00765.0,E,1,10,0.8,60.0,M,47.0,M,,");
        let mut msgs = Vec::new();
        ing.feed(format!("\n{bad}").as_bytes(), Stamp::now(), |e| {
            if let IngestEvent::Error(e) = e {
                msgs.push(e.to_string());
            }
        });
        assert_eq!(msgs.len(), 1);
        assert!(
            msgs[0].contains("line 2")
                && msgs[0].contains("longitude \"00765.0\"")
                && msgs[0].contains("minutes below 60"),
            "{}",
            msgs[0]
        );
    }

    #[test]
    fn a_last_line_without_newline_is_read() {
        let s = check_edited(|b| b);
        let mut log = String::new();
        for t in 0..3 {
            log += &sentence(&format!(
                "GNGGA,1200{t:02}.00,5100.0000,N,00700.0000,E,1,10,0.8,60.0,M,47.0,M,,"
            ));
        }
        let cut = log.trim_end();
        let s2 = crate::check_bytes("x.log", cut.as_bytes(), &GpsParams::default());
        assert_eq!((s2.lines, s2.sentences, s2.fixes), (3, 3, 3), "{s2}");
        // A last line cut off inside the sentence is reported, not dropped silently.
        let cut = &log[..log.len() - 6];
        let s3 = crate::check_bytes("x.log", cut.as_bytes(), &GpsParams::default());
        assert_eq!((s3.sentences, s3.fixes), (2, 2), "{s3}");
        assert_eq!(s3.errors.values().sum::<u64>(), 1, "{s3}");
        assert_eq!(s.fixes, 10);
    }

    #[test]
    fn fixes_are_distinct_utc_times() {
        // 100 epochs, the whole log repeated ten times: 100 fixes, not 1000.
        let mut one = String::new();
        for t in 0..100 {
            let (m, sec) = (t / 60, t % 60);
            one += &sentence(&format!(
                "GNGGA,12{m:02}{sec:02}.00,5100.0000,N,00700.0000,E,1,10,0.8,60.0,M,47.0,M,,"
            ));
        }
        let log = one.repeat(10);
        let s = crate::check_bytes("x.log", log.as_bytes(), &GpsParams::default());
        assert_eq!(s.sentences, 1000);
        assert_eq!(s.fixes, 100, "{s}");
        assert_eq!(s.max_rate_hz, 1.0);
    }

    #[test]
    fn the_leap_second_is_accepted() {
        let mut log = String::new();
        for t in [
            "235958.00",
            "235959.00",
            "235960.00",
            "000000.00",
            "000001.00",
        ] {
            log += &sentence(&format!(
                "GNGGA,{t},5100.0000,N,00700.0000,E,1,10,0.8,60.0,M,47.0,M,,"
            ));
            log += &sentence(&format!(
                "GNRMC,{t},A,5100.0000,N,00700.0000,E,0.0,0.0,311216,,,A"
            ));
        }
        let params = GpsParams {
            trust_after_s: 0.0,
            ..GpsParams::default()
        };
        let s = crate::check_bytes("x.log", log.as_bytes(), &params);
        assert_eq!(s.errors.values().sum::<u64>(), 0, "{s}");
        // Every epoch advances: 23:59:60 after :59, and the next 00:00:00 after it.
        assert_eq!((s.fixes, s.trusted), (5, 5), "{s}");
        assert_eq!(s.last_trusted.as_deref(), Some("00:00:01.00"));
        // Second 60 in any other minute is still refused.
        let bad = sentence("GNGGA,120060.00,5100.0000,N,00700.0000,E,1,10,0.8,60.0,M,47.0,M,,");
        let s = crate::check_bytes("x.log", bad.as_bytes(), &params);
        assert_eq!(s.errors.get("parse"), Some(&1), "{s}");
    }

    #[test]
    fn parse_errors_name_the_sentence() {
        let mut ing = GpsIngest::new(&GpsParams::default());
        let bad = sentence("GPGGA,120000.00,5100.0,N,00700.0,E,X,10,0.8,60.0,M,47.0,M,,");
        let mut msgs = Vec::new();
        ing.feed(format!("\n{bad}").as_bytes(), Stamp::now(), |e| {
            if let IngestEvent::Error(e) = e {
                msgs.push((e.kind(), e.to_string()));
            }
        });
        assert_eq!(msgs.len(), 1);
        assert_eq!(msgs[0].0, "parse");
        assert!(
            msgs[0].1.contains("line 2") && msgs[0].1.contains("$GPGGA,120000"),
            "{}",
            msgs[0].1
        );
    }

    proptest! {
        #[test]
        fn never_panics_on_random_bytes(chunks in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..300), 0..10)) {
            let mut ing = GpsIngest::new(&GpsParams::default());
            for c in &chunks {
                ing.feed(c, Stamp::now(), |_| {});
            }
            ing.flush(|_| {});
        }

        #[test]
        fn never_panics_on_nmea_like_text(lines in proptest::collection::vec(
            "(\\$(GN|GP|GL|BD|GA|PQ)(GGA|RMC|GSA|VTG|HDT|GSV|GLL|GNS),[0-9A-Z.,\\-]{0,80})", 0..30))
        {
            let mut ing = GpsIngest::new(&GpsParams::default());
            for l in &lines {
                // Half with a correct checksum, so the parser sees them.
                let body = l.trim_start_matches('$');
                ing.feed(sentence(body).as_bytes(), Stamp::now(), |_| {});
                ing.feed(format!("{l}*00\n").as_bytes(), Stamp::now(), |_| {});
            }
            ing.flush(|_| {});
        }
    }
}
