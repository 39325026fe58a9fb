//! The GPS receiver: an error model after the seed's section on disturbances, and the NMEA
//! sentences (GGA, RMC) a receiver sends.
//!
//! - White noise whose standard deviation is `sim.gps_noise_m` times the HDOP: the seed's
//!   satellite geometry (satellites bunched in one part of the sky give a flat intersection of
//!   the spheres and a large error).
//! - Multipath: a slowly wandering bias (first-order Gauss–Markov, 60 s correlation time,
//!   σ = 1.2 × `gps_noise_m` per axis), the reflections off buildings and trees the seed describes.
//! - Satellites in view change now and then; the HDOP follows the count and wanders.
//! - Ionospheric delay is corrected by the receiver (the seed says so) and not modelled.
//! - `sim.gps_noise = false`: exact positions, 10 satellites, HDOP 0.9.

use crate::geo::Datum;
use crate::geom::Vec2;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use scout_types::config::SimParams;

/// What the receiver reports for one epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Epoch {
    /// Seconds since the simulation started.
    pub t: f64,
    /// Reported position (world frame), `None` without a fix.
    pub pos: Option<Vec2>,
    pub satellites: u8,
    pub hdop: f64,
    /// Speed over ground, m/s, and course over ground, degrees from true north.
    pub speed: f64,
    pub course_deg: f64,
    /// The magnetic variation the receiver reports in RMC, deg east positive: a real
    /// receiver computes it from a field model (WMM) at its position; here it is the world's
    /// `sim.declination_deg`, the same the compass is bent by. `None`: the field left empty.
    pub magnetic_variation_deg: Option<f64>,
}

/// The true state at an epoch, and the injected faults.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Truth {
    /// True position of the antenna (world frame).
    pub pos: Vec2,
    /// True speed over ground, m/s, and course, degrees from true north.
    pub speed: f64,
    pub course_deg: f64,
    /// No fix (the receiver still sends sentences, with quality 0).
    pub outage: bool,
    /// An injected jump of the reported position.
    pub offset: Vec2,
}

/// The error model's state.
#[derive(Debug, Clone)]
pub struct GpsModel {
    pub noise: bool,
    pub sigma: f64,
    /// `sim.declination_deg`, reported as the magnetic variation.
    pub variation_deg: f64,
    multipath: Vec2,
    satellites: u8,
    hdop_wander: f64,
    last_t: f64,
}

const MULTIPATH_TAU_S: f64 = 60.0;
/// Multipath σ per axis, in units of `sim.gps_noise_m`.
const MULTIPATH_SCALE: f64 = 1.2;

impl GpsModel {
    pub fn new(sim: &SimParams) -> Self {
        Self {
            noise: sim.gps_noise,
            sigma: sim.gps_noise_m,
            variation_deg: sim.declination_deg,
            multipath: Vec2::default(),
            satellites: 9,
            hdop_wander: 0.0,
            last_t: 0.0,
        }
    }

    /// One epoch at time `t` for the true position and velocity. `outage`: no fix (the
    /// receiver still sends sentences, with quality 0). `offset`: an injected jump.
    pub fn epoch(&mut self, t: f64, truth: &Truth, rng: &mut ChaCha8Rng) -> Epoch {
        let Truth {
            pos: truth,
            speed,
            course_deg,
            outage,
            offset,
        } = *truth;
        let dt = (t - self.last_t).max(0.0);
        self.last_t = t;
        if !self.noise {
            return Epoch {
                t,
                pos: (!outage).then_some(truth + offset),
                satellites: if outage { 2 } else { 10 },
                hdop: if outage { 99.9 } else { 0.9 },
                speed,
                course_deg,
                // Like the noisy receiver's: an empty field while it has no fix.
                magnetic_variation_deg: (!outage).then_some(self.variation_deg),
            };
        }
        let n = |rng: &mut ChaCha8Rng, s: f64| {
            Normal::new(0.0, s.max(1e-12)).map_or(0.0, |d| d.sample(rng))
        };
        // Gauss–Markov: x' = a·x + sqrt(1 − a²)·σ·N(0,1) keeps the variance at σ².
        let a = (-dt / MULTIPATH_TAU_S).exp();
        let s_mp = MULTIPATH_SCALE * self.sigma * (1.0 - a * a).sqrt();
        self.multipath = Vec2::new(
            a * self.multipath.x + n(rng, s_mp),
            a * self.multipath.y + n(rng, s_mp),
        );
        // Now and then a satellite rises or sets (about every 10 s).
        if rng.random_bool((dt / 10.0).min(1.0)) {
            let up = rng.random_bool(if self.satellites <= 6 {
                0.8
            } else if self.satellites >= 12 {
                0.2
            } else {
                0.5
            });
            self.satellites = if up {
                self.satellites + 1
            } else {
                self.satellites - 1
            }
            .clamp(5, 13);
        }
        let b = (-dt / 20.0).exp();
        self.hdop_wander = b * self.hdop_wander + n(rng, 0.2 * (1.0 - b * b).sqrt());
        let hdop = (0.5 + 5.0 / f64::from(self.satellites) + self.hdop_wander).clamp(0.6, 9.9);
        if outage {
            return Epoch {
                t,
                pos: None,
                satellites: 2,
                hdop: 99.9,
                speed: 0.0,
                course_deg: 0.0,
                // Without a position a receiver's field model has nowhere to look.
                magnetic_variation_deg: None,
            };
        }
        let white = Vec2::new(n(rng, self.sigma * hdop), n(rng, self.sigma * hdop));
        Epoch {
            t,
            pos: Some(truth + self.multipath + white + offset),
            satellites: self.satellites,
            hdop: (hdop * 10.0).round() / 10.0,
            speed: (speed + n(rng, 0.05)).max(0.0),
            course_deg,
            magnetic_variation_deg: Some(self.variation_deg),
        }
    }
}

/// UTC time of day at which every simulation starts (12:00:00).
const UTC_START_S: f64 = 12.0 * 3600.0;

/// The epoch as `$GPGGA` and `$GPRMC` sentences (with CR LF).
pub fn nmea(epoch: &Epoch, datum: &Datum) -> String {
    let utc = UTC_START_S + epoch.t;
    let day = (utc / 86400.0).floor() as u32;
    let tod = utc - f64::from(day) * 86400.0;
    let (h, m) = ((tod / 3600.0) as u32, ((tod % 3600.0) / 60.0) as u32);
    let s = tod % 60.0;
    let time = format!("{h:02}{m:02}{s:05.2}");
    let date = format!("{:02}1226", 12 + day.min(18));
    let (lat, lon) = match epoch.pos {
        Some(p) => {
            let (lat, lon) = datum.to_geo(p);
            (fmt_coord(lat, 2, 'N', 'S'), fmt_coord(lon, 3, 'E', 'W'))
        }
        None => (",".to_owned(), ",".to_owned()),
    };
    let (quality, status) = if epoch.pos.is_some() {
        (1, 'A')
    } else {
        (0, 'V')
    };
    let gga = format!(
        "GPGGA,{time},{lat},{lon},{quality},{:02},{:.1},100.0,M,47.0,M,,",
        epoch.satellites, epoch.hdop
    );
    let knots = epoch.speed / 0.514_444;
    let variation = epoch.magnetic_variation_deg.map_or(",".to_owned(), |v| {
        format!("{:.1},{}", v.abs(), if v < 0.0 { 'W' } else { 'E' })
    });
    let rmc = format!(
        "GPRMC,{time},{status},{lat},{lon},{knots:.2},{:.1},{date},{variation},{}",
        epoch.course_deg,
        if epoch.pos.is_some() { 'A' } else { 'N' }
    );
    format!(
        "${gga}*{:02X}\r\n${rmc}*{:02X}\r\n",
        checksum(&gga),
        checksum(&rmc)
    )
}

fn fmt_coord(deg: f64, width: usize, pos: char, neg: char) -> String {
    let h = if deg >= 0.0 { pos } else { neg };
    let a = deg.abs();
    let d = a.floor();
    let m = (a - d) * 60.0;
    let minutes = format!("{m:010.7}");
    // Minutes a hair below 60 round up to "60.0000000", which is no valid coordinate: carry
    // into the degrees (the same position).
    if minutes.starts_with("60.") {
        format!("{:0width$}{:010.7},{h}", d as u32 + 1, 0.0, width = width)
    } else {
        format!("{:0width$}{minutes},{h}", d as u32, width = width)
    }
}

/// XOR of the bytes between `$` and `*`.
pub fn checksum(body: &str) -> u8 {
    body.bytes().fold(0, |a, b| a ^ b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn minutes_that_round_to_60_carry_into_the_degrees() {
        assert_eq!(fmt_coord(6.999_999_999_9, 3, 'E', 'W'), "00700.0000000,E");
        assert_eq!(fmt_coord(-50.999_999_999_9, 2, 'N', 'S'), "5100.0000000,S");
        assert_eq!(fmt_coord(7.5, 3, 'E', 'W'), "00730.0000000,E");
    }

    #[test]
    fn sentences_are_well_formed() {
        let d = Datum::new(51.0, 7.0);
        let e = Epoch {
            t: 3.5,
            pos: Some(Vec2::new(0.0, 0.0)),
            satellites: 8,
            hdop: 1.2,
            speed: 0.5,
            course_deg: 12.0,
            magnetic_variation_deg: None,
        };
        let s = nmea(&e, &d);
        let lines: Vec<&str> = s.split("\r\n").filter(|l| !l.is_empty()).collect();
        assert_eq!(
            lines[0],
            "$GPGGA,120003.50,5100.0000000,N,00700.0000000,E,1,08,1.2,100.0,M,47.0,M,,*7E".replace(
                "*7E",
                &format!("*{:02X}", checksum(&lines[0][1..lines[0].len() - 3]))
            )
        );
        assert!(lines[1].starts_with(
            "$GPRMC,120003.50,A,5100.0000000,N,00700.0000000,E,0.97,12.0,121226,,,A*"
        ));
        for l in &lines {
            let (body, cs) = l[1..].split_once('*').unwrap();
            assert_eq!(u8::from_str_radix(cs, 16).unwrap(), checksum(body));
        }
        let out = nmea(&Epoch { pos: None, ..e }, &d);
        assert!(out.starts_with("$GPGGA,120003.50,,,,,0,"), "{out}");
        assert!(out.contains("$GPRMC,120003.50,V,"));
        // The variation as NMEA writes it, east and west.
        for (v, field) in [(2.0, ",121226,2.0,E,A*"), (-11.46, ",121226,11.5,W,A*")] {
            let out = nmea(
                &Epoch {
                    magnetic_variation_deg: Some(v),
                    ..e
                },
                &d,
            );
            assert!(out.contains(field), "{out}");
        }
    }

    #[test]
    fn southern_and_western_hemispheres() {
        assert_eq!(fmt_coord(-33.5, 2, 'N', 'S'), "3330.0000000,S");
        assert_eq!(fmt_coord(-70.25, 3, 'E', 'W'), "07015.0000000,W");
    }

    #[test]
    fn noise_scales_with_hdop_and_multipath_wanders_slowly() {
        let sim = SimParams {
            gps_noise_m: 0.5,
            ..SimParams::default()
        };
        let mut m = GpsModel::new(&sim);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut errs = Vec::new();
        for k in 0..3000 {
            let e = m.epoch(k as f64 * 0.2, &Truth::default(), &mut rng);
            errs.push(e.pos.unwrap().norm());
            assert!((5..=13).contains(&e.satellites) && e.hdop >= 0.6);
        }
        let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
        // White ≈ 0.5·1.1·√2 ≈ 0.8 m and multipath ≈ 0.6·√2 ≈ 0.85 m together: about 1.2 m.
        assert!((0.8..3.5).contains(&rms), "{rms}");
        let exact = GpsModel::new(&SimParams {
            gps_noise: false,
            ..sim
        })
        .epoch(
            1.0,
            &Truth {
                pos: Vec2::new(3.0, 4.0),
                ..Truth::default()
            },
            &mut rng,
        );
        assert_eq!(exact.pos, Some(Vec2::new(3.0, 4.0)));
    }
}
