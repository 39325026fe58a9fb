//! The whole NMEA ingestion as one sans-I/O core: bytes → framer → `nmea::parse_str` →
//! epoch assembler → acceptance, with the health counters. The actor, `scout nmea check`, the
//! fuzz target and the benchmark all run this same code.

use crate::GpsError;
use crate::acceptance::{FixAcceptance, Rejection};
use crate::assembler::{Data, Epoch, EpochFlags, FixAssembler, Parsed};
use crate::fallback::{FallbackFix, parse_gga_sbas, parse_gns};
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
        framer.feed(bytes, |framed| match framed {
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
        });
    }

    /// Closes the open epoch (end of a log, or the stream went quiet).
    pub fn flush(&mut self, mut on: impl FnMut(IngestEvent<'_>)) {
        if let Some(epoch) = self.assembler.flush() {
            judge(epoch, &mut self.acceptance, &mut self.health, &mut on);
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
    match nmea::parse_str(text) {
        Ok(data) => {
            health.sentences += 1;
            Some(Owned::Nmea(data))
        }
        Err(e) => {
            // Where the crate fails on real sentences (GNS with per-constellation modes, GGA
            // quality 9), read them ourselves (docs/gps.md, Fallback parser).
            let own = match text.get(3..6) {
                Some("GNS") => parse_gns(text).map(Owned::Gns),
                Some("GGA") => parse_gga_sbas(text).map(Owned::Gga),
                _ => None,
            };
            if own.is_some() {
                health.sentences += 1;
                return own;
            }
            let err = GpsError::Parse {
                at,
                sentence: text.get(..text.len().min(24)).unwrap_or(text).to_owned(),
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
    fn sbas_gga_is_read_despite_the_crate() {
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
        assert_eq!(fixes, [(FixQuality::Dgps, true), (FixQuality::Dgps, true)]);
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
