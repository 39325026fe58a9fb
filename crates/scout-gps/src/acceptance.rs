//! When to trust a fix (docs/gps.md, Acceptance; after gpsd and ArduPilot's EKF3 gate).
//!
//! Each epoch must pass every rule:
//! - fix quality measured (GGA 1–5: GPS, DGPS, PPS, RTK fixed/float; not 0, 6, 7, 8, empty,
//!   nor 9, which NMEA does not define);
//! - RMC status A/D and FAA mode not N/E/M/S, when present;
//! - GSA 3D, when present;
//! - at least `gps.min_satellites`, and 0.01 < HDOP ≤ `gps.max_hdop`;
//! - UTC time advancing (gpsd's latch rule: a receiver repeating its last epoch is stuck);
//! - a position in range and not 0/0;
//! - no jump implying more than `gps.max_jump_speed_mps`.
//!
//! A jump is never trusted on the word of a few fixes that agree with each other: a receiver
//! that loses a satellite or sees a multipath reflection can sit on a wrong position for
//! seconds, and steering by it turns the robot. A jumped position starts a fresh track that
//! must stay consistent for the full `gps.trust_after_s` before it replaces the old one; until
//! then its fixes are rejected as `jump`. A fix that fits the old track again continues it.
//!
//! Then hysteresis: trusted after `gps.trust_after_s` of good epochs in a row, and
//! distrusted after `gps.distrust_after_s` of bad ones (ArduPilot: 10 s / 5 s). A bad epoch
//! itself is never trusted, even while the state is still "trusted". Every fix that is not
//! trusted carries the reason, under a short kind name for the health counters.

use crate::assembler::Epoch;
use crate::geodesy;
use scout_types::config::{Geodesy, GpsParams};
use scout_types::{GeoPoint, GpsFix};

/// HDOP at or below this is a placeholder, not a measurement (gpsd treats 0 as unknown).
const MIN_HDOP: f64 = 0.01;
/// Position noise allowed per unit of HDOP before a step counts toward the jump speed, m. A
/// 10 Hz receiver standing still moves by decimetres per epoch; without an allowance that
/// alone would look like metres per second.
const JUMP_ALLOWANCE_M_PER_HDOP: f64 = 2.0;
/// Epoch period assumed before two epochs with a time stamp have been seen, s.
const DEFAULT_PERIOD_S: f64 = 1.0;
const DAY_S: f64 = 86_400.0;

/// Why a fix is not trusted.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejection {
    /// Short kind for counters: `quality`, `rmc_status`, `faa_mode`, `gsa_mode`, `satellites`,
    /// `hdop`, `time`, `position`, `jump`, `hysteresis`.
    pub kind: &'static str,
    pub message: String,
}

/// The acceptance rules and the hysteresis state.
#[derive(Debug, Clone)]
pub struct FixAcceptance {
    params: GpsParams,
    trusted: bool,
    /// Start of the current run of good epochs (unwrapped UTC seconds).
    good_since: Option<f64>,
    /// Seconds of bad epochs in a row.
    bad_for: f64,
    /// Last epoch time (unwrapped), for the period and the midnight roll-over.
    last_time: Option<f64>,
    /// Time of the last epoch that advanced (accepted or not), unwrapped and as the
    /// receiver's time of day (for messages).
    last_good_time: Option<(f64, f64)>,
    day_offset: f64,
    period: f64,
    /// Last position accepted by the jump test, with its time.
    anchor: Option<(GeoPoint, f64)>,
    /// A track that jumped away from the anchor and is waiting to prove itself.
    jump_candidate: Option<JumpCandidate>,
    /// Start of a jumped track that has just replaced the anchor: the hysteresis counts its
    /// good time from there, not from the old track's.
    relocated_since: Option<f64>,
}

/// A fresh track after a jump.
#[derive(Debug, Clone, Copy)]
struct JumpCandidate {
    /// Time of its first fix.
    since: f64,
    /// Its latest fix and that fix's time.
    last: (GeoPoint, f64),
}

impl FixAcceptance {
    pub fn new(params: &GpsParams) -> Self {
        Self {
            params: params.clone(),
            trusted: false,
            good_since: None,
            bad_for: 0.0,
            last_time: None,
            last_good_time: None,
            day_offset: 0.0,
            period: DEFAULT_PERIOD_S,
            anchor: None,
            jump_candidate: None,
            relocated_since: None,
        }
    }

    pub fn set_params(&mut self, params: &GpsParams) {
        self.params = params.clone();
    }

    /// Whether the hysteresis state is "trusted".
    pub fn is_trusted(&self) -> bool {
        self.trusted
    }

    /// Judges one epoch: returns its fix with `trusted` and `distrust` set, and the rejection
    /// (if any) for the counters.
    pub fn judge(&mut self, epoch: Epoch) -> (GpsFix, Option<Rejection>) {
        let Epoch { mut fix, flags } = epoch;
        let time = fix.utc_time_s.map(|t| self.unwrap_time(t));
        let verdict = self.rules(&fix, &flags, time);
        let rejection = match verdict {
            Err(r) => {
                // A fresh track must be consistent for the whole trust time: any other failure
                // breaks its run, just as it breaks the good run of the trusted track.
                if r.kind != "jump" {
                    self.jump_candidate = None;
                }
                self.bad(time);
                Some(r)
            }
            Ok(t) => self.good(t),
        };
        if let Some(t) = time {
            self.last_time = Some(t);
        }
        fix.trusted = rejection.is_none();
        fix.distrust = rejection.as_ref().map(|r| r.message.clone());
        (fix, rejection)
    }

    /// Seconds since the first midnight of the stream, so that 23:59:59 → 00:00:00 advances.
    fn unwrap_time(&mut self, t: f64) -> f64 {
        if let Some(last) = self.last_time {
            let mut u = t + self.day_offset;
            if u < last - DAY_S / 2.0 {
                // A day that ended in the leap second 23:59:60 (time of day 86 400.x) was
                // 86 401 s long, so that the next 00:00:00 still advances past it.
                let day = if last - self.day_offset >= DAY_S {
                    DAY_S + 1.0
                } else {
                    DAY_S
                };
                self.day_offset += day;
                u += day;
            }
            u
        } else {
            t + self.day_offset
        }
    }

    fn rules(
        &mut self,
        fix: &GpsFix,
        flags: &crate::assembler::EpochFlags,
        time: Option<f64>,
    ) -> Result<f64, Rejection> {
        let reject = |kind, message: String| Err(Rejection { kind, message });
        if let Some(q) = flags.nonstandard_quality {
            // NovAtel's 9 is SBAS, but NMEA defines 0–8 only, and we cannot tell which
            // receiver sent it: a code without a standard meaning is no measured fix.
            return reject(
                "quality",
                format!("GGA fix quality {q} is not one of NMEA's 0–8 (NovAtel: SBAS)"),
            );
        }
        if !fix.quality.is_measured() {
            return reject(
                "quality",
                format!("fix quality {:?} is not a measured fix", fix.quality),
            );
        }
        if flags.rmc_valid == Some(false) {
            return reject(
                "rmc_status",
                "RMC status V (receiver warns: not valid)".into(),
            );
        }
        if flags.faa_invalid {
            return reject(
                "faa_mode",
                "FAA mode says not valid, estimated, manual or simulated".into(),
            );
        }
        if let Some(m) = flags.gsa_mode.filter(|&m| m < 3) {
            return reject("gsa_mode", format!("GSA reports a {m}D fix, 3D needed"));
        }
        let min_sats = self.params.min_satellites;
        match fix.satellites {
            Some(s) if u32::from(s) >= min_sats => {}
            Some(s) => return reject("satellites", format!("{s} satellites, {min_sats} needed")),
            None => return reject("satellites", "satellite count unknown".into()),
        }
        match fix.hdop {
            Some(h) if h > MIN_HDOP && h <= self.params.max_hdop => {}
            Some(h) => {
                return reject(
                    "hdop",
                    format!("HDOP {h:.2} outside ({MIN_HDOP}, {}]", self.params.max_hdop),
                );
            }
            None => return reject("hdop", "HDOP unknown".into()),
        }
        let Some(t) = time else {
            return reject("time", "epoch has no UTC time".into());
        };
        if let Some((last, last_tod)) = self.last_good_time
            && t <= last
        {
            let tod = fix.utc_time_s.unwrap_or(t);
            return reject(
                "time",
                format!(
                    "UTC time {} does not advance past {}",
                    hms(tod),
                    hms(last_tod)
                ),
            );
        }
        let position = match fix.position {
            Some(p) if flags.valid_position => p,
            Some(_) => return reject("position", "position at 0/0 or marked invalid".into()),
            None => return reject("position", "no position".into()),
        };
        self.last_good_time = Some((t, fix.utc_time_s.unwrap_or(t)));
        self.jump_check(position, t, fix.hdop.unwrap_or(1.0))?;
        Ok(t)
    }

    fn jump_check(&mut self, p: GeoPoint, t: f64, hdop: f64) -> Result<(), Rejection> {
        let max = self.params.max_jump_speed_mps;
        let allowance = JUMP_ALLOWANCE_M_PER_HDOP * hdop.max(1.0);
        let speed = |from: (GeoPoint, f64)| {
            let d = geodesy::inverse(from.0, p, Geodesy::Plane).distance_m;
            let dt = (t - from.1).max(1e-3);
            ((d - allowance).max(0.0) / dt, d)
        };
        let Some(anchor) = self.anchor else {
            self.anchor = Some((p, t));
            return Ok(());
        };
        // A fix that continues the jumped track belongs to it, even once the time since the
        // anchor is long enough for the jump to look like a possible speed: otherwise a jump
        // that persists would join the old track at 25 m / 5 m/s = 5 s, before the trust time.
        // A silent gap longer than the distrust time breaks the new track's run.
        let stale = self.params.distrust_after_s + self.period;
        let candidate = self
            .jump_candidate
            .filter(|c| t - c.last.1 <= stale && speed(c.last).0 <= max);
        let (v, d) = speed(anchor);
        if candidate.is_none() && v <= max {
            self.anchor = Some((p, t));
            self.jump_candidate = None;
            return Ok(());
        }
        let trust_after = self.params.trust_after_s;
        let since = match candidate {
            Some(c) if t - c.since >= trust_after => {
                // Consistent for the full trust time: the old anchor was wrong or the robot was
                // carried. The new track takes over and the hysteresis counts from its start.
                self.anchor = Some((p, t));
                self.jump_candidate = None;
                self.relocated_since = Some(c.since);
                return Ok(());
            }
            Some(c) => c.since,
            None => t,
        };
        self.jump_candidate = Some(JumpCandidate {
            since,
            last: (p, t),
        });
        Err(Rejection {
            kind: "jump",
            message: format!(
                "position jumped {d:.1} m in {:.2} s ({v:.1} m/s > {max} m/s) from the last \
                 accepted position; the new track has been consistent for {:.1} s of the \
                 {trust_after} s needed",
                t - anchor.1,
                t - since
            ),
        })
    }

    fn good(&mut self, t: f64) -> Option<Rejection> {
        if let Some(last) = self.last_time
            && t > last
        {
            self.period = (t - last).min(DEFAULT_PERIOD_S);
        }
        // A silent gap longer than the distrust time counts as bad time.
        let gap = self.last_time.map_or(0.0, |last| t - last);
        if self.trusted && gap > self.params.distrust_after_s + self.period {
            self.trusted = false;
            self.good_since = None;
        }
        self.bad_for = 0.0;
        if let Some(start) = self.relocated_since.take() {
            // The trust earned on the old track does not carry over to a new one.
            self.trusted = false;
            self.good_since = Some(start);
        }
        let since = *self.good_since.get_or_insert(t);
        if !self.trusted && t - since >= self.params.trust_after_s {
            self.trusted = true;
        }
        if self.trusted {
            None
        } else {
            Some(Rejection {
                kind: "hysteresis",
                message: format!(
                    "good for {:.1} s of the {} s needed before trusting",
                    t - since,
                    self.params.trust_after_s
                ),
            })
        }
    }

    fn bad(&mut self, time: Option<f64>) {
        let dt = match (time, self.last_time) {
            (Some(t), Some(last)) if t > last => (t - last).min(self.period.max(DEFAULT_PERIOD_S)),
            _ => self.period,
        };
        self.good_since = None;
        self.bad_for += dt;
        if self.bad_for >= self.params.distrust_after_s {
            self.trusted = false;
        }
    }
}

/// UTC seconds as `hh:mm:ss.ss` (days dropped); a time of day of 86 400.x is the leap
/// second, `23:59:60.x`.
pub fn hms(t: f64) -> String {
    if (DAY_S..DAY_S + 1.0).contains(&t) {
        return format!("23:59:{:05.2}", t - DAY_S + 60.0);
    }
    let t = t.rem_euclid(DAY_S);
    let h = (t / 3600.0).floor();
    let m = ((t - h * 3600.0) / 60.0).floor();
    let s = t - h * 3600.0 - m * 60.0;
    format!("{:02}:{:02}:{:05.2}", h as u32, m as u32, s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assembler::EpochFlags;
    use crate::geodesy::offset;
    use scout_types::{FixQuality, Stamp};

    fn epoch(t: f64, p: GeoPoint) -> Epoch {
        Epoch {
            fix: GpsFix {
                stamp: Stamp::now(),
                utc_time_s: Some(t),
                position: Some(p),
                altitude: None,
                quality: FixQuality::Gps,
                satellites: Some(9),
                hdop: Some(0.9),
                course_deg: None,
                speed: None,
                true_heading_deg: None,
                magnetic_variation_deg: None,
                trusted: false,
                distrust: None,
            },
            flags: EpochFlags {
                rmc_valid: Some(true),
                faa_invalid: false,
                gsa_mode: Some(3),
                valid_position: true,
                nonstandard_quality: None,
            },
        }
    }

    const HOME: GeoPoint = GeoPoint {
        lat_deg: 51.0,
        lon_deg: 7.0,
    };

    fn params() -> GpsParams {
        GpsParams {
            trust_after_s: 3.0,
            distrust_after_s: 2.0,
            ..GpsParams::default()
        }
    }

    #[test]
    fn trusted_after_three_good_seconds_distrusted_after_two_bad() {
        let mut acc = FixAcceptance::new(&params());
        let mut trusted = Vec::new();
        for i in 0..10 {
            let mut e = epoch(100.0 + f64::from(i), HOME);
            if (5..7).contains(&i) {
                e.fix.quality = FixQuality::Invalid;
            }
            let (f, r) = acc.judge(e);
            trusted.push(f.trusted);
            assert_eq!(f.trusted, r.is_none());
            assert_eq!(f.distrust.is_some(), r.is_some());
        }
        // 0..2 waiting, 3, 4 trusted; 5, 6 bad (two bad seconds: distrusted); 7..9 must wait again
        // (7 starts the run, trusted at 10).
        assert_eq!(
            trusted,
            [
                false, false, false, true, true, false, false, false, false, false
            ]
        );
    }

    #[test]
    fn one_bad_second_does_not_withdraw_trust() {
        let mut acc = FixAcceptance::new(&params());
        let mut trusted = Vec::new();
        for i in 0..7 {
            let mut e = epoch(f64::from(i), HOME);
            if i == 4 {
                e.fix.hdop = Some(9.0);
            }
            trusted.push(acc.judge(e).0.trusted);
        }
        assert_eq!(trusted, [false, false, false, true, false, true, true]);
    }

    #[test]
    fn every_rule_names_its_reason() {
        type Spoil = Box<dyn Fn(&mut Epoch)>;
        let cases: Vec<(&str, Spoil)> = vec![
            (
                "quality",
                Box::new(|e| e.fix.quality = FixQuality::Estimated),
            ),
            ("rmc_status", Box::new(|e| e.flags.rmc_valid = Some(false))),
            ("faa_mode", Box::new(|e| e.flags.faa_invalid = true)),
            ("gsa_mode", Box::new(|e| e.flags.gsa_mode = Some(2))),
            ("satellites", Box::new(|e| e.fix.satellites = Some(4))),
            ("satellites", Box::new(|e| e.fix.satellites = None)),
            ("hdop", Box::new(|e| e.fix.hdop = Some(3.0))),
            ("hdop", Box::new(|e| e.fix.hdop = Some(0.0))),
            ("time", Box::new(|e| e.fix.utc_time_s = None)),
            ("position", Box::new(|e| e.flags.valid_position = false)),
            ("position", Box::new(|e| e.fix.position = None)),
        ];
        for (kind, spoil) in cases {
            let mut acc = FixAcceptance::new(&params());
            let mut e = epoch(10.0, HOME);
            spoil(&mut e);
            let (f, r) = acc.judge(e);
            assert!(!f.trusted);
            assert_eq!(r.map(|r| r.kind), Some(kind));
        }
        // Time must advance.
        let mut acc = FixAcceptance::new(&params());
        acc.judge(epoch(10.0, HOME));
        assert_eq!(acc.judge(epoch(10.0, HOME)).1.map(|r| r.kind), Some("time"));
        assert_eq!(acc.judge(epoch(9.0, HOME)).1.map(|r| r.kind), Some("time"));
    }

    #[test]
    fn midnight_roll_over_advances() {
        let mut acc = FixAcceptance::new(&GpsParams {
            trust_after_s: 0.0,
            ..params()
        });
        assert!(acc.judge(epoch(DAY_S - 1.0, HOME)).0.trusted);
        assert!(acc.judge(epoch(0.0, HOME)).0.trusted);
        assert!(acc.judge(epoch(1.0, HOME)).0.trusted);
    }

    #[test]
    fn a_jump_is_rejected_and_a_relocation_re_anchors() {
        let mut acc = FixAcceptance::new(&GpsParams {
            trust_after_s: 0.0,
            distrust_after_s: 5.0,
            ..params()
        });
        // Walking at 1 m/s is fine.
        for i in 0..5 {
            assert!(
                acc.judge(epoch(f64::from(i), offset(HOME, f64::from(i), 0.0)))
                    .0
                    .trusted
            );
        }
        // One outlier 100 m away: rejected, and the next normal fix is fine.
        let (f, r) = acc.judge(epoch(5.0, offset(HOME, 100.0, 0.0)));
        assert!(!f.trusted);
        assert_eq!(r.as_ref().map(|r| r.kind), Some("jump"));
        assert!(r.unwrap().message.contains("m/s"));
        assert!(acc.judge(epoch(6.0, offset(HOME, 6.0, 0.0))).0.trusted);
        // The robot was carried 200 m. With no trust time configured, a second fix that agrees
        // with the first is consistency enough to move the anchor.
        let far = offset(HOME, 206.0, 0.0);
        assert_eq!(acc.judge(epoch(7.0, far)).1.map(|r| r.kind), Some("jump"));
        assert!(acc.judge(epoch(8.0, offset(far, 0.5, 0.0))).0.trusted);
        assert!(acc.judge(epoch(9.0, offset(far, 1.0, 0.0))).0.trusted);
    }

    /// Walks north at 1 m/s, fixes at 5 Hz from t = 0 for `until` s; `east(t)` is the error the
    /// receiver adds. Returns (time, trusted, rejection kind) per fix.
    fn walk(
        acc: &mut FixAcceptance,
        until: f64,
        east: impl Fn(f64) -> f64,
    ) -> Vec<(f64, bool, Option<&'static str>)> {
        (0..)
            .map(|i| f64::from(i) * 0.2)
            .take_while(|&t| t <= until + 1e-9)
            .map(|t| {
                let (f, r) = acc.judge(epoch(100.0 + t, offset(HOME, east(t), t)));
                assert_eq!(f.trusted, r.is_none());
                (t, f.trusted, r.map(|r| r.kind))
            })
            .collect()
    }

    fn jumped(from: f64, to: f64) -> impl Fn(f64) -> f64 {
        move |t| {
            if t >= from - 1e-9 && t < to - 1e-9 {
                25.0
            } else {
                0.0
            }
        }
    }

    #[test]
    fn a_25_m_jump_for_2_s_is_never_trusted() {
        let mut acc = FixAcceptance::new(&params());
        let fixes = walk(&mut acc, 20.0, jumped(10.0, 12.0));
        assert!(fixes.iter().any(|&(t, ok, _)| t < 10.0 && ok));
        for &(t, ok, kind) in &fixes {
            if (10.0 - 1e-9..12.0 - 1e-9).contains(&t) {
                assert!(!ok, "jumped fix at {t:.1} s trusted");
                assert_eq!(kind, Some("jump"), "at {t:.1} s");
            }
        }
        // Two seconds without a fix on the old track withdraw trust (distrust_after_s = 2), so
        // the returning track waits out the hysteresis, then is trusted again.
        assert!(fixes.iter().any(|&(t, ok, _)| t > 12.0 && ok));
    }

    #[test]
    fn a_jump_that_persists_is_trusted_only_after_the_trust_time() {
        const AT: f64 = 15.0;
        for (trust, distrust) in [(3.0, 2.0), (10.0, 5.0)] {
            let mut acc = FixAcceptance::new(&GpsParams {
                trust_after_s: trust,
                distrust_after_s: distrust,
                ..params()
            });
            let fixes = walk(&mut acc, AT + trust + 5.0, jumped(AT, f64::INFINITY));
            assert!(fixes.iter().any(|&(t, ok, _)| t < AT && ok));
            // 25 m stop looking like an impossible speed (5 m/s) after ~5 s; the jump must still
            // be treated as a new track and wait the full trust time.
            let first = fixes
                .iter()
                .find(|&&(t, ok, _)| t >= AT && ok)
                .map(|&(t, ..)| t);
            assert_eq!(
                first.map(|t| (t - AT - trust).abs() < 1e-6),
                Some(true),
                "trust {trust}: first trusted at {first:?}"
            );
            assert!(
                fixes
                    .iter()
                    .filter(|&&(t, ..)| t >= AT && t < AT + trust - 1e-9)
                    .all(|&(_, ok, kind)| !ok && kind == Some("jump"))
            );
            assert!(
                fixes
                    .iter()
                    .filter(|&&(t, ..)| t >= AT + trust - 1e-9)
                    .all(|&(_, ok, _)| ok)
            );
        }
    }

    #[test]
    fn a_return_to_the_old_track_continues_it() {
        // A jump shorter than the distrust time: the old track keeps its trust.
        let mut acc = FixAcceptance::new(&GpsParams {
            distrust_after_s: 5.0,
            ..params()
        });
        let fixes = walk(&mut acc, 20.0, jumped(10.0, 12.0));
        for &(t, ok, kind) in &fixes {
            let jumping = (10.0 - 1e-9..12.0 - 1e-9).contains(&t);
            assert_eq!(ok, t >= 3.0 - 1e-9 && !jumping, "at {t:.1} s");
            if jumping {
                assert_eq!(kind, Some("jump"));
            }
        }
    }

    #[test]
    fn a_jump_run_broken_by_a_bad_fix_starts_again() {
        let mut acc = FixAcceptance::new(&params());
        let mut trusted_from = None;
        for i in 0..120 {
            let t = f64::from(i) * 0.2;
            let mut e = epoch(
                100.0 + t,
                offset(HOME, if t >= 10.0 { 25.0 } else { 0.0 }, t),
            );
            if i == 60 {
                e.fix.hdop = Some(9.0);
            }
            if acc.judge(e).0.trusted && t >= 10.0 && trusted_from.is_none() {
                trusted_from = Some(t);
            }
        }
        // The new track restarts at 12.2 s, after the bad fix at 12.0 s.
        assert_eq!(trusted_from.map(|t| (t - 15.2).abs() < 1e-6), Some(true));
    }

    #[test]
    fn ten_hz_noise_is_not_a_jump() {
        let mut acc = FixAcceptance::new(&GpsParams {
            trust_after_s: 0.0,
            ..params()
        });
        for i in 0..50 {
            let wobble = if i % 2 == 0 { 0.4 } else { -0.4 };
            let (f, r) = acc.judge(epoch(f64::from(i) * 0.1, offset(HOME, wobble, 0.0)));
            assert!(f.trusted, "{r:?}");
        }
    }

    #[test]
    fn hms_format() {
        assert_eq!(hms(13.0 * 3600.0 + 28.0 * 60.0 + 19.6), "13:28:19.60");
        assert_eq!(hms(DAY_S + 1.0), "00:00:01.00");
    }
}
