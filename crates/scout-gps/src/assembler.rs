//! Our own epoch assembler: parsed sentences in, one [`Epoch`] per GNSS epoch out.
//!
//! Why not the `nmea` crate's `Nmea` state machine: it panics on real skies (> 58 satellites),
//! lets RMC overwrite GGA's RTK quality, and fixes only when RMC and GGA share a time stamp,
//! which cuts a 10 Hz GGA stream with 1 Hz RMC down to 1 Hz (docs/gps.md,
//! Parsing: the nmea crate).
//!
//! An epoch is the set of sentences that share a UTC time stamp. It closes when
//! - a sentence with a different time stamp arrives (GGA, RMC, GLL, GNS carry one), or
//! - a sentence of the same type and talker as one already in the epoch arrives (receivers in
//!   cold start send GGA with an empty time field every second), or
//! - the sentence that ended the previous epoch arrives again (the cycle is learned, as gpsd
//!   does, so that an epoch is reported at once and not one epoch late), or
//! - [`FixAssembler::flush`] is called (the actor does so after a quiet gap).
//!
//! GGA is the authority for position and quality (RTK kept); RMC fills in where no GGA came,
//! and gives speed and course (the course only while moving), as does VTG; GSA gives the
//! 2D/3D mode and the used PRNs; HDT a true heading. Any talker counts (GN, GP, GL, GA, GB,
//! BD, QZ, ...); a GN GGA wins over the per-constellation ones.

use crate::fallback::FallbackFix;
use chrono::{NaiveTime, Timelike};
use nmea::sentences::gsa::GsaMode2;
use nmea::sentences::rmc::RmcStatusOfFix;
use nmea::sentences::{FaaMode, FixType};
use nmea::{ParseResult, SentenceType};
use scout_types::{FixQuality, GeoPoint, GpsFix, Meters, MetersPerSecond, Stamp};

/// Below this speed over ground the course is not reported (m/s).
pub const MIN_COURSE_SPEED_MPS: f64 = 0.5;

/// One knot in m/s.
pub const KNOT_MPS: f64 = 1852.0 / 3600.0;

/// What a sentence said: the `nmea` crate's reading, or our own reading of a GNS or GGA
/// where the crate fails (see [`crate::fallback`]).
#[derive(Debug, Clone, Copy)]
pub enum Data<'a> {
    Nmea(&'a ParseResult),
    Gns(&'a FallbackFix),
    Gga(&'a FallbackFix),
}

/// A parsed sentence with its talker, as the assembler takes it.
#[derive(Debug)]
pub struct Parsed<'a> {
    /// The two talker characters (`GN`, `GP`, ...).
    pub talker: [u8; 2],
    pub data: Data<'a>,
    /// When the host received it.
    pub stamp: Stamp,
}

/// What the receiver said about validity in the sentences of an epoch, beyond the [`GpsFix`]
/// fields: the acceptance rules need it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EpochFlags {
    /// An RMC was part of the epoch and said A/D (`Some(true)`) or V (`Some(false)`).
    pub rmc_valid: Option<bool>,
    /// The FAA mode (RMC/GLL) says "not valid", "estimated", "manual" or "simulator".
    pub faa_invalid: bool,
    /// The best GSA mode of the epoch: `Some(3)` for 3D, `Some(2)`, `Some(1)` for no fix.
    pub gsa_mode: Option<u8>,
    /// The position came from a sentence that marks itself valid (GGA quality > 0, RMC A/D,
    /// GLL A) and is in range and not 0/0.
    pub valid_position: bool,
    /// The primary GGA's quality code lies outside NMEA's 0–8 (only 9 is read).
    pub nonstandard_quality: Option<u8>,
}

/// A closed epoch: the combined fix (not yet judged: `trusted` is false) and its flags.
#[derive(Debug, Clone, PartialEq)]
pub struct Epoch {
    pub fix: GpsFix,
    pub flags: EpochFlags,
}

/// A sentence's type and talker.
type Key = (SentenceType, [u8; 2]);

#[derive(Debug, Clone, Default, PartialEq)]
struct Gga {
    talker: [u8; 2],
    position: Option<GeoPoint>,
    quality: FixQuality,
    satellites: Option<u32>,
    hdop: Option<f64>,
    altitude: Option<f64>,
    nonstandard_quality: Option<u8>,
}

#[derive(Debug, Clone, Default)]
struct Current {
    stamp: Option<Stamp>,
    /// Time of day in seconds, `None` until a timed sentence with a time arrives.
    time: Option<f64>,
    /// Every sentence of the epoch so far, in order.
    seen: Vec<Key>,
    gga: Option<Gga>,
    gns: Option<Gga>,
    /// Satellites summed over per-constellation GGAs (SiRF: GPGGA + GLGGA).
    gga_other_sats: u32,
    rmc_position: Option<GeoPoint>,
    rmc_status: Option<bool>,
    rmc_faa: Option<FaaMode>,
    /// The magnetic variation of the latest RMC that gave one, deg east positive. Carried
    /// into the next epochs: a receiver sends GGA at 10 Hz and RMC at 1 Hz, or leaves the
    /// field empty now and then, and the variation changes by degrees over hundreds of km.
    rmc_variation: Option<f64>,
    gll_position: Option<GeoPoint>,
    gll_valid: Option<bool>,
    course_deg: Option<f64>,
    speed_mps: Option<f64>,
    gsa_mode: Option<u8>,
    gsa_hdop: Option<f64>,
    gsa_prns: u32,
    hdt: Option<f64>,
    emitted: bool,
    any: bool,
}

/// Combines sentences of any talker into epochs.
#[derive(Debug, Clone, Default)]
pub struct FixAssembler {
    cur: Current,
    /// The sentence that closed the previous epoch: when it comes again, the epoch is complete.
    /// With how many of that sentence it ended (u-blox sends one GN GSA per constellation).
    end_of_cycle: Option<(Key, usize)>,
}

impl FixAssembler {
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes one parsed sentence; `emit` gets each epoch it completes (the previous one, when
    /// this sentence opens a new epoch, and the current one at its learned end).
    pub fn push(&mut self, s: Parsed<'_>, mut emit: impl FnMut(Epoch)) {
        let key = match s.data {
            Data::Nmea(r) => (SentenceType::from(r), s.talker),
            Data::Gns(_) => (SentenceType::GNS, s.talker),
            Data::Gga(_) => (SentenceType::GGA, s.talker),
        };
        if let Some(time) = timed(s.data) {
            let new_time = matches!((time, self.cur.time), (Some(a), Some(b)) if a != b);
            let repeat = self.cur.seen.contains(&key);
            if self.cur.any && (new_time || repeat) {
                // The previous epoch ended with the last sentence we saw.
                self.end_of_cycle = self
                    .cur
                    .seen
                    .last()
                    .map(|&last| (last, self.cur.seen.iter().filter(|&&k| k == last).count()));
                if let Some(e) = self.close() {
                    emit(e);
                }
            }
            if self.cur.time.is_none() {
                self.cur.time = time;
            }
        }
        self.cur.seen.push(key);
        self.merge(s.talker, s.data);
        self.cur.any = true;
        self.cur.stamp = Some(s.stamp);
        if !self.cur.emitted
            && let Some((end, n)) = self.end_of_cycle
            && end == key
            && self.cur.seen.iter().filter(|&&k| k == key).count() == n
        {
            // Report now; later sentences of this epoch still merge but do not repeat it.
            self.cur.emitted = true;
            if let Some(e) = self.build() {
                emit(e);
            }
        }
    }

    /// Closes the current epoch now (the stream went quiet); `None` when it was already
    /// reported or is empty.
    pub fn flush(&mut self) -> Option<Epoch> {
        if self.cur.any && !self.cur.emitted {
            self.cur.emitted = true;
            self.build()
        } else {
            None
        }
    }

    /// Whether an epoch is open and not yet reported.
    pub fn pending(&self) -> bool {
        self.cur.any && !self.cur.emitted
    }

    fn close(&mut self) -> Option<Epoch> {
        let out = if self.cur.emitted { None } else { self.build() };
        // Keep the allocation of `seen`: this runs once per epoch at up to 10 Hz.
        let mut seen = std::mem::take(&mut self.cur.seen);
        seen.clear();
        self.cur = Current {
            seen,
            rmc_variation: self.cur.rmc_variation,
            ..Current::default()
        };
        out
    }

    fn merge(&mut self, talker: [u8; 2], data: Data<'_>) {
        let c = &mut self.cur;
        let data = match data {
            Data::Gns(g) => return merge_gns(c, talker, g),
            Data::Gga(g) => return merge_gga(c, position_source(talker, g)),
            Data::Nmea(r) => r,
        };
        match data {
            ParseResult::GNS(g) => {
                let gns = FallbackFix {
                    time: g.fix_time.map(seconds),
                    position: point(g.lat, g.lon),
                    quality: quality(FixType::from(g.faa_modes)),
                    satellites: Some(u32::from(g.nsattelites)),
                    hdop: g.hdop.map(f64::from).filter(|h| h.is_finite()),
                    altitude: g.alt.map(f64::from).filter(|a| a.is_finite()),
                    nonstandard_quality: None,
                };
                merge_gns(c, talker, &gns);
            }
            ParseResult::GGA(g) => {
                merge_gga(
                    c,
                    Gga {
                        talker,
                        position: point(g.latitude, g.longitude),
                        quality: g.fix_type.map_or(FixQuality::Invalid, quality),
                        satellites: g.fix_satellites,
                        hdop: g.hdop.map(f64::from).filter(|h| h.is_finite()),
                        altitude: g.altitude.map(f64::from).filter(|a| a.is_finite()),
                        nonstandard_quality: None,
                    },
                );
            }
            ParseResult::RMC(r) => {
                c.rmc_position = point(r.lat, r.lon);
                c.rmc_status = Some(r.status_of_fix != RmcStatusOfFix::Invalid);
                c.rmc_faa = r.faa_mode;
                if let Some(v) = r
                    .magnetic_variation
                    .map(f64::from)
                    .filter(|v| v.is_finite() && v.abs() <= 180.0)
                {
                    c.rmc_variation = Some(v);
                }
                set_course_speed(c, r.true_course, r.speed_over_ground);
            }
            // RMC's course and speed win; VTG fills in when there is no RMC.
            ParseResult::VTG(v) if c.course_deg.is_none() && c.speed_mps.is_none() => {
                set_course_speed(c, v.true_course, v.speed_over_ground);
            }
            ParseResult::GLL(g) => {
                c.gll_position = point(g.latitude, g.longitude);
                c.gll_valid = Some(g.valid && !g.faa_mode.is_some_and(faa_invalid));
            }
            ParseResult::GSA(g) => {
                let mode = match g.mode2 {
                    GsaMode2::NoFix => 1,
                    GsaMode2::Fix2D => 2,
                    GsaMode2::Fix3D => 3,
                };
                c.gsa_mode = Some(c.gsa_mode.map_or(mode, |m| m.max(mode)));
                if mode > 1 {
                    // A no-fix GSA's DOPs are placeholders (99.99) and must not win.
                    c.gsa_prns += g.fix_sats_prn.len() as u32;
                    if let Some(h) = g.hdop.map(f64::from).filter(|h| h.is_finite()) {
                        c.gsa_hdop = Some(c.gsa_hdop.map_or(h, |p: f64| p.min(h)));
                    }
                }
            }
            ParseResult::HDT(h) => {
                c.hdt = h
                    .heading
                    .map(f64::from)
                    .filter(|h| h.is_finite() && (0.0..=360.0).contains(h));
            }
            _ => {}
        }
    }

    fn build(&self) -> Option<Epoch> {
        let c = &self.cur;
        let stamp = c.stamp?;
        let rmc_valid = c.rmc_status;
        let faa_invalid = c.rmc_faa.is_some_and(faa_invalid);
        // GGA (or GNS: a GN one wins over a per-constellation GGA) is the authority on
        // quality; without either, RMC's status and FAA mode stand in.
        let primary = match (&c.gga, &c.gns) {
            (Some(g), Some(n)) if &g.talker != b"GN" && &n.talker == b"GN" => Some(n),
            (Some(g), _) => Some(g),
            (None, n) => n.as_ref(),
        };
        let (position, quality, valid_position) = match primary {
            Some(g) => (g.position, g.quality, g.quality != FixQuality::Invalid),
            None if c.rmc_status.is_some() => {
                let q = match (c.rmc_status, c.rmc_faa) {
                    (Some(false), _) => FixQuality::Invalid,
                    (_, Some(FaaMode::FixedRtk)) => FixQuality::RtkFixed,
                    (_, Some(FaaMode::FloatRtk)) => FixQuality::RtkFloat,
                    (_, Some(FaaMode::Differential | FaaMode::Precise)) => FixQuality::Dgps,
                    (_, Some(FaaMode::Estimated)) => FixQuality::Estimated,
                    (_, Some(FaaMode::Manual)) => FixQuality::Manual,
                    (_, Some(FaaMode::Simulator)) => FixQuality::Simulation,
                    (_, Some(FaaMode::DataNotValid)) => FixQuality::Invalid,
                    _ => FixQuality::Gps,
                };
                (c.rmc_position, q, q != FixQuality::Invalid)
            }
            None => {
                let valid = c.gll_valid.unwrap_or(false);
                let q = if valid {
                    FixQuality::Gps
                } else {
                    FixQuality::Invalid
                };
                (c.gll_position, q, valid)
            }
        };
        let valid_position =
            valid_position && position.is_some_and(|p| p.lat_deg != 0.0 || p.lon_deg != 0.0);
        let other = if primary.is_some_and(|p| c.gga.as_ref() == Some(p)) {
            c.gga_other_sats
        } else {
            0
        };
        let gga_sats = primary.and_then(|g| g.satellites).map(|s| s + other);
        // Some receivers cap GGA's count at 12; the GSA PRN lists show all used satellites.
        let satellites = match (gga_sats, c.gsa_prns) {
            (Some(s), p) => Some(s.max(p)),
            (None, 0) => None,
            (None, p) => Some(p),
        }
        .map(|s| s.min(u32::from(u8::MAX)) as u8);
        let hdop = primary.and_then(|g| g.hdop).or(c.gsa_hdop);
        Some(Epoch {
            fix: GpsFix {
                stamp,
                utc_time_s: c.time,
                position,
                altitude: primary.and_then(|g| g.altitude).map(Meters),
                quality,
                satellites,
                hdop,
                course_deg: c.course_deg,
                speed: c.speed_mps.map(MetersPerSecond),
                true_heading_deg: c.hdt,
                magnetic_variation_deg: c.rmc_variation,
                trusted: false,
                distrust: None,
            },
            flags: EpochFlags {
                rmc_valid,
                faa_invalid,
                gsa_mode: c.gsa_mode,
                valid_position,
                nonstandard_quality: primary.and_then(|g| g.nonstandard_quality),
            },
        })
    }
}

fn position_source(talker: [u8; 2], g: &FallbackFix) -> Gga {
    Gga {
        talker,
        position: g.position,
        quality: g.quality,
        satellites: g.satellites,
        hdop: g.hdop,
        altitude: g.altitude,
        nonstandard_quality: g.nonstandard_quality,
    }
}

/// A GN GGA wins over per-constellation ones, whose satellites add up (SiRF: GPGGA + GLGGA).
fn merge_gga(c: &mut Current, gga: Gga) {
    let talker = gga.talker;
    match &c.gga {
        None => c.gga = Some(gga),
        Some(prev) if &talker == b"GN" && &prev.talker != b"GN" => c.gga = Some(gga),
        Some(prev) if &prev.talker != b"GN" && prev.talker != talker => {
            c.gga_other_sats += gga.satellites.unwrap_or(0);
        }
        Some(_) => {}
    }
}

fn merge_gns(c: &mut Current, talker: [u8; 2], g: &FallbackFix) {
    let gns = position_source(talker, g);
    match &c.gns {
        None => c.gns = Some(gns),
        Some(prev) if &talker == b"GN" && &prev.talker != b"GN" => c.gns = Some(gns),
        Some(_) => {}
    }
}

fn set_course_speed(c: &mut Current, course: Option<f32>, knots: Option<f32>) {
    c.speed_mps = knots
        .map(|k| f64::from(k) * KNOT_MPS)
        .filter(|v| v.is_finite() && *v >= 0.0);
    // Course over ground is noise when standing still: only reported while moving.
    c.course_deg = course
        .map(f64::from)
        .filter(|d| d.is_finite() && (0.0..=360.0).contains(d))
        .filter(|_| c.speed_mps.is_some_and(|v| v >= MIN_COURSE_SPEED_MPS));
}

fn faa_invalid(m: FaaMode) -> bool {
    matches!(
        m,
        FaaMode::DataNotValid | FaaMode::Estimated | FaaMode::Manual | FaaMode::Simulator
    )
}

/// The UTC time of a sentence that carries one (`Some(None)`: the field is empty).
fn timed(data: Data<'_>) -> Option<Option<f64>> {
    let data = match data {
        Data::Gns(g) | Data::Gga(g) => return Some(g.time),
        Data::Nmea(r) => r,
    };
    match data {
        ParseResult::GGA(g) => Some(g.fix_time.map(seconds)),
        ParseResult::RMC(r) => Some(r.fix_time.map(seconds)),
        ParseResult::GLL(g) => Some(g.fix_time.map(seconds)),
        ParseResult::GNS(g) => Some(g.fix_time.map(seconds)),
        _ => None,
    }
}

/// Seconds since midnight.
pub fn seconds(t: NaiveTime) -> f64 {
    f64::from(t.num_seconds_from_midnight()) + f64::from(t.nanosecond()) * 1e-9
}

fn point(lat: Option<f64>, lon: Option<f64>) -> Option<GeoPoint> {
    GeoPoint::new(lat?, lon?)
}

/// GGA quality with RTK kept.
pub fn quality(f: FixType) -> FixQuality {
    match f {
        FixType::Invalid => FixQuality::Invalid,
        FixType::Gps => FixQuality::Gps,
        FixType::DGps => FixQuality::Dgps,
        FixType::Pps => FixQuality::Pps,
        FixType::Rtk => FixQuality::RtkFixed,
        FixType::FloatRtk => FixQuality::RtkFloat,
        FixType::Estimated => FixQuality::Estimated,
        FixType::Manual => FixQuality::Manual,
        FixType::Simulation => FixQuality::Simulation,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(asm: &mut FixAssembler, lines: &[&str]) -> Vec<Epoch> {
        let stamp = Stamp::now();
        let mut out = Vec::new();
        for l in lines {
            let data = nmea::parse_str(l).unwrap();
            let b = l.as_bytes();
            asm.push(
                Parsed {
                    talker: [b[1], b[2]],
                    data: Data::Nmea(&data),
                    stamp,
                },
                |e| out.push(e),
            );
        }
        out
    }

    const RTK: [&str; 4] = [
        "$GNGGA,132819.60,4134.49795459,N,09345.03431408,W,4,10,0.9,278.161,M,-31.442,M,6.6,0133*6C",
        "$GNRMC,132819.60,A,4134.49795459,N,09345.03431408,W,0.148,124.888,180320,11.5985,E,D*3F",
        "$GNGGA,132819.70,4134.49795443,N,09345.03431421,W,4,10,0.9,278.161,M,-31.442,M,6.6,0133*6D",
        "$GNRMC,132819.70,A,4134.49795443,N,09345.03431421,W,0.148,124.888,180320,11.5985,E,D*3A",
    ];

    fn fixed(lines: &[&str]) -> Vec<String> {
        // Recompute checksums so that test sentences can be edited by hand.
        lines
            .iter()
            .map(|l| {
                let body = l.split('*').next().unwrap_or_default();
                let cs = body.bytes().skip(1).fold(0u8, |c, b| c ^ b);
                format!("{body}*{cs:02X}")
            })
            .collect()
    }

    #[test]
    fn rtk_quality_survives_rmc() {
        let lines = fixed(&RTK);
        let lines: Vec<&str> = lines.iter().map(String::as_str).collect();
        let mut asm = FixAssembler::new();
        let out = feed(&mut asm, &lines);
        // The first epoch closes when the second begins; the second at its learned end (RMC).
        assert_eq!(out.len(), 2);
        for e in &out {
            assert_eq!(e.fix.quality, FixQuality::RtkFixed);
            assert_eq!(e.fix.satellites, Some(10));
            assert_eq!(e.fix.hdop, Some(0.9f32 as f64));
            assert!(e.flags.valid_position && e.flags.rmc_valid == Some(true));
            let sp = e.fix.speed.unwrap().0;
            assert!((sp - 0.148 * KNOT_MPS).abs() < 1e-6);
            // 0.08 m/s: too slow for a meaningful course.
            assert_eq!(e.fix.course_deg, None);
        }
        assert!(
            (out[0].fix.utc_time_s.unwrap() - (13.0 * 3600.0 + 28.0 * 60.0 + 19.6)).abs() < 1e-6
        );
        assert!(
            (out[1].fix.utc_time_s.unwrap() - out[0].fix.utc_time_s.unwrap() - 0.1).abs() < 1e-6
        );
        let p = out[0].fix.position.unwrap();
        assert!((p.lat_deg - (41.0 + 34.49795459 / 60.0)).abs() < 1e-9);
        assert!((p.lon_deg + (93.0 + 45.03431408 / 60.0)).abs() < 1e-9);
        assert!(asm.flush().is_none());
    }

    #[test]
    fn magnetic_variation_east_and_west_carried_to_epochs_without_rmc() {
        // Real sentences, byte for byte: gpsd's nmea-rtk.log (11.5985° E: the first RMC of
        // RTK above), and gpsd's com-1289.log (2.6° W).
        let mut asm = FixAssembler::new();
        let mut out = feed(&mut asm, &RTK[1..2]);
        out.extend(asm.flush());
        assert_eq!(out.len(), 1);
        assert_eq!(
            out[0].fix.magnetic_variation_deg,
            Some(f64::from(11.5985f32))
        );
        let mut asm = FixAssembler::new();
        let mut out = feed(
            &mut asm,
            &["$GPRMC,143748.77,A,4806.3731,N,00138.6217,W,0.00,266.5,121007,2.6,W,A*0A"],
        );
        out.extend(asm.flush());
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].fix.magnetic_variation_deg, Some(f64::from(-2.6f32)));
        // The next epoch has only a GGA (RMC at 1 Hz beside GGA at 10 Hz): the variation of
        // the last RMC stays.
        let gga =
            fixed(&["$GPGGA,143748.87,4806.3731,N,00138.6217,W,1,08,1.0,100.0,M,47.0,M,,*00"]);
        let mut out = feed(&mut asm, &[gga[0].as_str()]);
        out.extend(asm.flush());
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].fix.magnetic_variation_deg, Some(f64::from(-2.6f32)));
        // An RMC with the field empty: none.
        let mut asm = FixAssembler::new();
        let mut out = feed(
            &mut asm,
            &["$GNRMC,103607.00,A,5327.03942,N,10214.42462,W,0.046,,060321,,,A,V*0E"],
        );
        out.extend(asm.flush());
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].fix.magnetic_variation_deg, None);
    }

    #[test]
    fn gga_only_at_10_hz_is_not_cut_to_rmc_rate() {
        let lines = fixed(&[
            "$GNGGA,100000.00,4800.0,N,01100.0,E,1,08,1.0,500.0,M,0.0,M,,*00",
            "$GNRMC,100000.00,A,4800.0,N,01100.0,E,0.0,0.0,010125,,,A*00",
            "$GNGGA,100000.10,4800.0,N,01100.0,E,1,08,1.0,500.0,M,0.0,M,,*00",
            "$GNGGA,100000.20,4800.0,N,01100.0,E,1,08,1.0,500.0,M,0.0,M,,*00",
            "$GNGGA,100000.30,4800.0,N,01100.0,E,1,08,1.0,500.0,M,0.0,M,,*00",
        ]);
        let lines: Vec<&str> = lines.iter().map(String::as_str).collect();
        let mut asm = FixAssembler::new();
        let mut out = feed(&mut asm, &lines);
        out.extend(asm.flush());
        assert_eq!(out.len(), 4);
    }

    #[test]
    fn rmc_only_and_gsa_and_hdt() {
        let lines = fixed(&[
            "$GPGSA,A,3,01,02,03,04,05,06,07,,,,,,2.0,1.2,1.6*00",
            "$GPRMC,120000.00,A,5100.0,N,00700.0,E,10.0,90.0,010125,,,F*00",
            "$HEHDT,123.4,T*00",
        ]);
        let lines: Vec<&str> = lines.iter().map(String::as_str).collect();
        let mut asm = FixAssembler::new();
        assert!(feed(&mut asm, &lines).is_empty());
        let e = asm.flush().unwrap();
        assert_eq!(e.fix.quality, FixQuality::RtkFloat);
        assert_eq!(e.fix.satellites, Some(7));
        assert_eq!(e.fix.hdop, Some(1.2f32 as f64));
        assert_eq!(e.flags.gsa_mode, Some(3));
        assert!((e.fix.true_heading_deg.unwrap() - 123.4).abs() < 1e-3);
        // 10 kn: the course counts.
        assert!((e.fix.course_deg.unwrap() - 90.0).abs() < 1e-6);
    }

    #[test]
    fn no_fix_gga_without_time_still_makes_epochs() {
        let lines = fixed(&[
            "$GPGGA,,,,,,0,00,99.99,,,,,,*00",
            "$GPGSA,A,1,,,,,,,,,,,,,99.99,99.99,99.99*00",
            "$GPGGA,,,,,,0,00,99.99,,,,,,*00",
            "$GPGGA,,,,,,0,00,99.99,,,,,,*00",
        ]);
        let lines: Vec<&str> = lines.iter().map(String::as_str).collect();
        let mut asm = FixAssembler::new();
        let out = feed(&mut asm, &lines);
        // The repeated GGA closes an epoch, and is then learned as the end of the cycle.
        assert_eq!(out.len(), 3);
        for e in out {
            assert_eq!(e.fix.quality, FixQuality::Invalid);
            assert!(!e.flags.valid_position);
            assert_eq!(e.fix.hdop, Some(99.99f32 as f64));
        }
    }

    #[test]
    fn sentences_after_the_timed_ones_stay_in_their_epoch() {
        // GGA then four GN GSAs (one per constellation): the learned end is the fourth GSA.
        let mut lines = Vec::new();
        for t in ["120000.00", "120001.00", "120002.00"] {
            lines.push(format!(
                "$GNGGA,{t},5100.0,N,00700.0,E,1,05,1.0,50.0,M,0.0,M,,*00"
            ));
            for sys in 1..=4 {
                lines.push(format!(
                    "$GNGSA,A,3,0{sys},1{sys},2{sys},,,,,,,,,,1.5,1.0,1.2,{sys}*00"
                ));
            }
        }
        let lines = fixed(&lines.iter().map(String::as_str).collect::<Vec<_>>());
        let lines: Vec<&str> = lines.iter().map(String::as_str).collect();
        let mut asm = FixAssembler::new();
        let out = feed(&mut asm, &lines);
        // The first closes at the second GGA, the second at its fourth GSA, the third likewise.
        assert_eq!(out.len(), 3);
        for e in &out {
            assert_eq!(e.flags.gsa_mode, Some(3));
            assert_eq!(e.fix.satellites, Some(12));
        }
        assert!(asm.flush().is_none());
    }

    #[test]
    fn per_constellation_ggas_sum_satellites() {
        let lines = fixed(&[
            "$GPGGA,120000.00,5100.0,N,00700.0,E,1,05,1.0,50.0,M,0.0,M,,*00",
            "$GLGGA,120000.00,5100.0,N,00700.0,E,1,04,1.0,50.0,M,0.0,M,,*00",
        ]);
        let lines: Vec<&str> = lines.iter().map(String::as_str).collect();
        let mut asm = FixAssembler::new();
        assert!(feed(&mut asm, &lines).is_empty());
        assert_eq!(asm.flush().unwrap().fix.satellites, Some(9));
    }
}
