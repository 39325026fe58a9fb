//! Range checks on the raw fields of the sentences that carry a fix (GGA, RMC, GLL, GNS),
//! before any parser reads them.
//!
//! The `nmea` crate reads `5165.0000,N` as 52.08° (65 minutes), a latitude of `51-30.0` or
//! `511e3` as whatever the float parser makes of the minutes, an altitude of `1e308`, `inf` or
//! `NaN` as "no altitude", and any satellite count. None of these is a value a receiver
//! measured: the sentence is corrupt, and a position read from it must not be steered by. A
//! sentence that fails here is counted as an `out_of_range` error and dropped, as a sentence
//! the parser cannot read is.
//!
//! Time fields are left to the parsers, which refuse hours ≥ 24, minutes ≥ 60 and seconds
//! ≥ 60 except the leap second 23:59:60 (see [`crate::fallback`]).

use std::ops::RangeInclusive;

/// Most satellites a fix can use: the field is two digits, and all constellations together
/// put fewer than 99 satellites above any horizon.
pub const MAX_SATELLITES: u32 = 99;

/// Altitudes accepted, metres above mean sea level: from below the lowest land (the Dead Sea
/// shore, −430 m) to above the 18 km at which receivers stop reporting by export rule.
pub const ALTITUDE_M: RangeInclusive<f64> = -1_000.0..=20_000.0;

/// A field outside its range: which field, what it held, and what is valid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    pub field: &'static str,
    pub value: String,
    pub valid: &'static str,
}

/// The fields of a GGA, RMC, GLL or GNS sentence (`$` to checksum) that are checked here,
/// by position after the sentence id.
struct Layout {
    lat: usize,
    lon: usize,
    satellites: Option<usize>,
    altitude: Option<usize>,
}

fn layout(id: &str) -> Option<Layout> {
    Some(match id {
        "GGA" | "GNS" => Layout {
            lat: 2,
            lon: 4,
            satellites: Some(7),
            altitude: Some(9),
        },
        "RMC" => Layout {
            lat: 3,
            lon: 5,
            satellites: None,
            altitude: None,
        },
        "GLL" => Layout {
            lat: 1,
            lon: 3,
            satellites: None,
            altitude: None,
        },
        _ => return None,
    })
}

/// Checks a framed sentence; any other sentence type passes. Empty fields ("unknown") pass.
pub fn check(text: &str) -> Result<(), FieldError> {
    let Some(layout) = text.get(3..6).and_then(layout) else {
        return Ok(());
    };
    let body = text.split('*').next().unwrap_or(text);
    let field = |i: usize| body.split(',').nth(i).unwrap_or("");
    coordinate(field(layout.lat), 2, 90, "latitude")?;
    coordinate(field(layout.lon), 3, 180, "longitude")?;
    if let Some(i) = layout.satellites {
        let s = field(i);
        if !s.is_empty() && !s.parse::<u32>().is_ok_and(|n| n <= MAX_SATELLITES) {
            return Err(FieldError {
                field: "satellites",
                value: s.to_owned(),
                valid: "a whole number from 0 to 99",
            });
        }
    }
    if let Some(i) = layout.altitude {
        let s = field(i);
        // No exponent, `inf` or `NaN`: a plain decimal, optionally negative, in range.
        let valid = s.is_empty()
            || (plain_decimal(s.strip_prefix('-').unwrap_or(s))
                && s.parse::<f64>().is_ok_and(|a| ALTITUDE_M.contains(&a)));
        if !valid {
            return Err(FieldError {
                field: "altitude",
                value: s.to_owned(),
                valid: "a decimal number of metres from -1000 to 20000",
            });
        }
    }
    Ok(())
}

/// `ddmm.mmmm` (latitude, 2 degree digits) or `dddmm.mmmm` (longitude, 3): the minutes a
/// plain decimal below 60, the whole at most `max_deg` degrees.
fn coordinate(
    s: &str,
    deg_digits: usize,
    max_deg: u32,
    field: &'static str,
) -> Result<(), FieldError> {
    if s.is_empty() {
        return Ok(());
    }
    let valid = if field == "latitude" {
        "ddmm.mmmm with minutes below 60, at most 90°"
    } else {
        "dddmm.mmmm with minutes below 60, at most 180°"
    };
    let err = || FieldError {
        field,
        value: s.to_owned(),
        valid,
    };
    let (deg, min) = s.split_at_checked(deg_digits).ok_or_else(err)?;
    let deg: u32 = deg
        .bytes()
        .all(|b| b.is_ascii_digit())
        .then(|| deg.parse().ok())
        .flatten()
        .ok_or_else(err)?;
    if !plain_decimal(min) {
        return Err(err());
    }
    let min: f64 = min.parse().map_err(|_| err())?;
    if min >= 60.0 || f64::from(deg) + min / 60.0 > f64::from(max_deg) {
        return Err(err());
    }
    Ok(())
}

/// Digits with at most one `.`, at least one digit: no sign, exponent, `inf` or `NaN`.
fn plain_decimal(s: &str) -> bool {
    let mut dots = 0;
    let mut digits = 0;
    for b in s.bytes() {
        match b {
            b'0'..=b'9' => digits += 1,
            b'.' => dots += 1,
            _ => return false,
        }
    }
    digits > 0 && dots <= 1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gga(lat: &str, lon: &str, sats: &str, alt: &str) -> String {
        format!("$GPGGA,120000.00,{lat},N,{lon},E,1,{sats},0.9,{alt},M,47.0,M,,*00")
    }

    #[test]
    fn real_values_pass() {
        for s in [
            gga("5100.0000", "00700.0000", "08", "60.0"),
            gga("4134.49795459", "09345.03431408", "10", "278.161"),
            gga("8959.9999", "17959.9999", "00", "-17.5"),
            gga("", "", "", ""),
            gga("5100", "00700", "99", "20000"),
            "$GNRMC,132819.60,A,4134.4979,N,09345.0343,W,0.148,124.888,180320,,,D*00".into(),
            "$GPGLL,4916.45,N,12311.12,W,225444,A*00".into(),
            "$GPGSA,A,3,01,02,,,,,,,,,,,1.5,0.8,1.2*00".into(),
        ] {
            assert_eq!(check(&s), Ok(()), "{s}");
        }
    }

    #[test]
    fn out_of_range_fields_are_named() {
        for (s, field) in [
            (gga("5160.0000", "00700.0000", "08", "60.0"), "latitude"),
            (gga("5100.0000", "00765.5000", "08", "60.0"), "longitude"),
            (gga("9100.0000", "00700.0000", "08", "60.0"), "latitude"),
            (gga("9000.0001", "00700.0000", "08", "60.0"), "latitude"),
            (gga("5100.0000", "18100.0000", "08", "60.0"), "longitude"),
            (gga("51-30.000", "00700.0000", "08", "60.0"), "latitude"),
            (gga("511e3", "00700.0000", "08", "60.0"), "latitude"),
            (gga("51inf", "00700.0000", "08", "60.0"), "latitude"),
            (gga("5", "00700.0000", "08", "60.0"), "latitude"),
            (gga("5100.0000", "00700.0000", "999", "60.0"), "satellites"),
            (gga("5100.0000", "00700.0000", "-1", "60.0"), "satellites"),
            (gga("5100.0000", "00700.0000", "08", "1e308"), "altitude"),
            (gga("5100.0000", "00700.0000", "08", "inf"), "altitude"),
            (gga("5100.0000", "00700.0000", "08", "NaN"), "altitude"),
            (gga("5100.0000", "00700.0000", "08", "25000.0"), "altitude"),
            (gga("5100.0000", "00700.0000", "08", "-1500"), "altitude"),
            (
                "$GNRMC,132819.60,A,4160.0,N,09345.0343,W,0.1,1.0,180320,,,D*00".into(),
                "latitude",
            ),
            (
                "$GPGLL,4916.45,N,12360.00,W,225444,A*00".into(),
                "longitude",
            ),
            (
                "$GNGNS,120000.00,5100.0,N,00700.0,E,AA,120,1.0,50.0,45.0,,*00".into(),
                "satellites",
            ),
        ] {
            let e = check(&s).expect_err(&s);
            assert_eq!(e.field, field, "{s}");
        }
    }
}
