//! GNS and GGA read by us, only where the `nmea` crate fails on real sentences:
//! - nmea 0.8 rejects every GNS whose mode field has more than two characters (one per
//!   constellation, `AANN`, `AAAAN`), which is nearly every real one (173 of 175 in the
//!   logs we collected; docs/gps.md, Fallback parser). Receivers that send GNS instead of GGA would otherwise never give a fix.
//! - It rejects a whole GGA with fix quality 9, a code NMEA does not define (NovAtel uses it
//!   for SBAS); we read it, so that its position is shown and its epoch is not lost, as a
//!   differential fix that is never trusted.
//! - It rejects a time of 23:59:60, the leap second UTC inserts at the end of a day; we read
//!   such a GGA, RMC or GLL at 23:59:59 and put the leap second back.
//!
//! Only called on a sentence whose checksum the framer has verified.

use chrono::{NaiveTime, Timelike};
use nmea::ParseResult;
use scout_types::{FixQuality, GeoPoint};

/// The fields of a GNS or GGA sentence that a fix needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FallbackFix {
    /// Seconds since midnight, UTC.
    pub time: Option<f64>,
    pub position: Option<GeoPoint>,
    /// The best mode over all constellations.
    pub quality: FixQuality,
    pub satellites: Option<u32>,
    pub hdop: Option<f64>,
    pub altitude: Option<f64>,
    /// A GGA quality code outside NMEA's 0–8 that was read anyway: only 9, which NovAtel
    /// defines as SBAS. The fix is shown as DGPS but never trusted (see [`crate::acceptance`]).
    pub nonstandard_quality: Option<u8>,
}

/// Reads `$xxGNS,hhmmss.ss,llll.ll,a,yyyyy.yy,a,c--c,xx,x.x,x.x,x.x,x.x,x.x[,a]*hh`; `None`
/// when a field is malformed.
pub fn parse_gns(text: &str) -> Option<FallbackFix> {
    let body = text.get(7..)?.split('*').next()?;
    if text.get(3..7)? != "GNS," {
        return None;
    }
    let mut f = body.split(',');
    let time = opt(f.next()?, hms)?;
    let lat = opt(f.next()?, |s| s.parse::<f64>().ok())?;
    let ns = f.next()?;
    let lon = opt(f.next()?, |s| s.parse::<f64>().ok())?;
    let ew = f.next()?;
    let quality = modes(f.next()?)?;
    let satellites = opt(f.next()?, |s| s.parse::<u32>().ok())?;
    let hdop = opt(f.next().unwrap_or(""), |s| s.parse::<f64>().ok())?;
    let altitude = opt(f.next().unwrap_or(""), |s| s.parse::<f64>().ok())?;
    Some(FallbackFix {
        time,
        position: position(lat, ns, lon, ew)?,
        quality,
        satellites,
        hdop: hdop.filter(|h: &f64| h.is_finite()),
        altitude: altitude.filter(|a: &f64| a.is_finite()),
        nonstandard_quality: None,
    })
}

/// Reads a GGA whose quality field is `9` (SBAS): `$xxGGA,hhmmss.ss,llll.ll,a,yyyyy.yy,a,9,
/// xx,x.x,x.x,M,...`; `None` for any other GGA (the crate's reading stands) or a malformed one.
pub fn parse_gga_sbas(text: &str) -> Option<FallbackFix> {
    if text.get(3..7)? != "GGA," {
        return None;
    }
    let body = text.get(7..)?.split('*').next()?;
    let mut f = body.split(',');
    let time = opt(f.next()?, hms)?;
    let lat = opt(f.next()?, |s| s.parse::<f64>().ok())?;
    let ns = f.next()?;
    let lon = opt(f.next()?, |s| s.parse::<f64>().ok())?;
    let ew = f.next()?;
    if f.next()? != "9" {
        return None;
    }
    let satellites = opt(f.next()?, |s| s.parse::<u32>().ok())?;
    let hdop = opt(f.next().unwrap_or(""), |s| s.parse::<f64>().ok())?;
    let altitude = opt(f.next().unwrap_or(""), |s| s.parse::<f64>().ok())?;
    Some(FallbackFix {
        time,
        position: position(lat, ns, lon, ew)?,
        quality: FixQuality::Dgps,
        satellites,
        hdop: hdop.filter(|h: &f64| h.is_finite()),
        altitude: altitude.filter(|a: &f64| a.is_finite()),
        nonstandard_quality: Some(9),
    })
}

/// Reads a GGA, RMC or GLL stamped `235960.ss` (the crate's seconds stop at 59): the crate
/// reads it at 23:59:59 with the checksum made anew, and its time becomes 23:59:60.ss
/// (chrono's leap second: second 59 with more than 10⁹ nanoseconds, so that
/// [`crate::assembler::seconds`] gives 86 400.ss). `None` for any other sentence.
pub fn parse_leap_second(text: &str) -> Option<ParseResult> {
    let time_field = match text.get(3..6)? {
        "GGA" | "RMC" => 1,
        "GLL" => 5,
        _ => return None,
    };
    let body = text.get(1..)?.split('*').next()?;
    let mut fields: Vec<&str> = body.split(',').collect();
    let rest = fields.get(time_field)?.strip_prefix("235960")?;
    let patched_time = format!("235959{rest}");
    fields[time_field] = &patched_time;
    let patched = fields.join(",");
    let cs = patched.bytes().fold(0u8, |c, b| c ^ b);
    let mut r = nmea::parse_str(&format!("${patched}*{cs:02X}")).ok()?;
    let leap = |t: Option<NaiveTime>| {
        t.and_then(|t| NaiveTime::from_hms_nano_opt(23, 59, 59, 1_000_000_000 + t.nanosecond()))
    };
    match &mut r {
        ParseResult::GGA(g) => g.fix_time = Some(leap(g.fix_time)?),
        ParseResult::RMC(m) => m.fix_time = Some(leap(m.fix_time)?),
        ParseResult::GLL(g) => g.fix_time = Some(leap(g.fix_time)?),
        _ => return None,
    }
    Some(r)
}

/// `Some(None)` when either coordinate is empty; `None` when malformed or out of range.
fn position(lat: Option<f64>, ns: &str, lon: Option<f64>, ew: &str) -> Option<Option<GeoPoint>> {
    match (lat, lon) {
        (Some(lat), Some(lon)) => {
            let lat = degrees(lat) * hemisphere(ns, 'N', 'S')?;
            let lon = degrees(lon) * hemisphere(ew, 'E', 'W')?;
            Some(Some(GeoPoint::new(lat, lon)?))
        }
        _ => Some(None),
    }
}

/// An empty field is `Some(None)`; a malformed one `None`.
fn opt<T>(s: &str, parse: impl Fn(&str) -> Option<T>) -> Option<Option<T>> {
    if s.is_empty() {
        Some(None)
    } else {
        parse(s).map(Some)
    }
}

fn hms(s: &str) -> Option<f64> {
    let h: u32 = s.get(0..2)?.parse().ok()?;
    let m: u32 = s.get(2..4)?.parse().ok()?;
    let sec: f64 = s.get(4..)?.parse().ok()?;
    // Second 60 exists only as the leap second, at 23:59:60.
    let max_sec = if (h, m) == (23, 59) { 61.0 } else { 60.0 };
    (h < 24 && m < 60 && (0.0..max_sec).contains(&sec)).then(|| f64::from(h * 3600 + m * 60) + sec)
}

/// `dddmm.mmmm` to degrees.
fn degrees(v: f64) -> f64 {
    let d = (v / 100.0).trunc();
    d + (v - d * 100.0) / 60.0
}

fn hemisphere(s: &str, pos: char, neg: char) -> Option<f64> {
    match s.chars().next() {
        Some(c) if c == pos && s.len() == 1 => Some(1.0),
        Some(c) if c == neg && s.len() == 1 => Some(-1.0),
        _ => None,
    }
}

/// The best of the per-constellation mode characters.
fn modes(s: &str) -> Option<FixQuality> {
    let rank = |c: char| match c {
        'R' => Some((8, FixQuality::RtkFixed)),
        'F' => Some((7, FixQuality::RtkFloat)),
        'D' | 'P' => Some((6, FixQuality::Dgps)),
        'A' => Some((5, FixQuality::Gps)),
        'E' => Some((3, FixQuality::Estimated)),
        'M' => Some((2, FixQuality::Manual)),
        'S' => Some((1, FixQuality::Simulation)),
        'N' | 'V' => Some((0, FixQuality::Invalid)),
        _ => None,
    };
    let mut best = (0, FixQuality::Invalid);
    for c in s.chars() {
        let r = rank(c)?;
        if r.0 > best.0 {
            best = r;
        }
    }
    Some(best.1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn real_gns_sentences() {
        let g = parse_gns(
            "$GNGNS,213712.000,4111.59903,N,11156.54809,W,AANN,13,0.93,01482.5,-016.5,,*52",
        )
        .unwrap();
        assert_eq!(g.quality, FixQuality::Gps);
        assert_eq!(g.satellites, Some(13));
        assert_eq!(g.hdop, Some(0.93));
        assert_eq!(g.altitude, Some(1482.5));
        assert!((g.time.unwrap() - (21.0 * 3600.0 + 37.0 * 60.0 + 12.0)).abs() < 1e-9);
        let p = g.position.unwrap();
        assert!((p.lat_deg - (41.0 + 11.59903 / 60.0)).abs() < 1e-12);
        assert!((p.lon_deg + (111.0 + 56.54809 / 60.0)).abs() < 1e-12);
        let g = parse_gns(
            "$GNGNS,043539.00,4333.190206,N,00127.618380,E,AAAAN,14,1.3,250.8,50.0,,,V*62",
        )
        .unwrap();
        assert_eq!(g.quality, FixQuality::Gps);
        let g = parse_gns("$GPGNS,120000.00,5100.0,N,00700.0,E,NRN,20,0.6,50.0,45.0,1.0,0001*00")
            .unwrap();
        assert_eq!(g.quality, FixQuality::RtkFixed);
        let g = parse_gns("$GNGNS,,,,,,NNN,00,,,,,*00").unwrap();
        assert_eq!(
            (g.quality, g.position, g.time),
            (FixQuality::Invalid, None, None)
        );
    }

    #[test]
    fn sbas_gga() {
        let g =
            parse_gga_sbas("$GPGGA,120000.00,5100.5000,N,00700.2500,W,9,09,0.9,55.0,M,47.0,M,,*00")
                .unwrap();
        assert_eq!(g.quality, FixQuality::Dgps);
        assert_eq!(
            (g.satellites, g.hdop, g.altitude),
            (Some(9), Some(0.9), Some(55.0))
        );
        let p = g.position.unwrap();
        assert!(
            (p.lat_deg - 51.008_333_333).abs() < 1e-6 && (p.lon_deg + 7.004_166_666).abs() < 1e-6
        );
        // Other qualities are the crate's business.
        assert_eq!(
            parse_gga_sbas("$GPGGA,120000.00,5100.5,N,00700.25,W,1,09,0.9,55.0,M,47.0,M,,*00"),
            None
        );
        assert_eq!(
            parse_gga_sbas("$GPGGA,120000.00,5100.5,N,00700.25,W,,09,0.9,55.0,M,47.0,M,,*00"),
            None
        );
    }

    #[test]
    fn malformed_fields_are_refused() {
        for bad in [
            "$GNGNS,256000.00,5100.0,N,00700.0,E,A,10,1.0,1,1*00",
            "$GNGNS,120000.00,5100.0,X,00700.0,E,A,10,1.0,1,1*00",
            "$GNGNS,120000.00,51x0.0,N,00700.0,E,A,10,1.0,1,1*00",
            "$GNGNS,120000.00,5100.0,N,00700.0,E,AQ,10,1.0,1,1*00",
            "$GNGNS,120000.00,9100.0,N,00700.0,E,A,10,1.0,1,1*00",
            "$GNGNS,120000.00",
            "$GNGGA,120000.00,5100.0,N,00700.0,E,A,10,1.0,1,1*00",
            "",
        ] {
            assert_eq!(parse_gns(bad), None, "{bad}");
        }
    }
}
