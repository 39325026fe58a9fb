//! A waypoint's options (arrival radius, speed limit, pause), their ranges, and the
//! `key=value` text a GPX comment carries them in.

use crate::error::{MissionError, Place};
use scout_types::WaypointOptions;

/// Largest arrival radius, m.
pub const MAX_RADIUS_M: f64 = 100.0;
/// Speed limits: below this the robot would not move, m/s.
pub const MIN_SPEED_MPS: f64 = 0.05;
/// Above this no rover of this size drives, m/s.
pub const MAX_SPEED_MPS: f64 = 10.0;
/// Longest pause at a waypoint, s.
pub const MAX_PAUSE_S: f64 = 3600.0;

/// The option keys, the same in every format.
pub(crate) const KEYS: [&str; 3] = ["radius_m", "speed_mps", "pause_s"];

/// Sets `key` (one of [`KEYS`]) to `value` after the range check; a key set before to
/// another value is a contradiction.
pub(crate) fn set(
    options: &mut WaypointOptions,
    key: &str,
    value: f64,
    at: &Place,
) -> Result<(), MissionError> {
    let invalid = |message: String| MissionError::Invalid {
        at: at.clone(),
        message,
    };
    let (slot, ok, range) = match key {
        "radius_m" => (
            &mut options.radius_m,
            value > 0.0 && value <= MAX_RADIUS_M,
            format!("above 0 and at most {MAX_RADIUS_M} m"),
        ),
        "speed_mps" => (
            &mut options.speed_mps,
            (MIN_SPEED_MPS..=MAX_SPEED_MPS).contains(&value),
            format!("{MIN_SPEED_MPS} to {MAX_SPEED_MPS} m/s"),
        ),
        "pause_s" => (
            &mut options.pause_s,
            (0.0..=MAX_PAUSE_S).contains(&value),
            format!("0 to {MAX_PAUSE_S} s"),
        ),
        other => return Err(invalid(format!("unknown option {other}"))),
    };
    // Written so that NaN, which compares false with everything, is out of range.
    if !ok {
        return Err(invalid(format!(
            "{key} = {value} is out of range: valid is {range}"
        )));
    }
    match *slot {
        Some(before) if before != value => Err(invalid(format!(
            "{key} is given twice, as {before} and as {value}"
        ))),
        _ => {
            *slot = Some(value);
            Ok(())
        }
    }
}

/// The options in free text: every `key=value` word whose key is one of [`KEYS`]
/// (`radius_m=2.5 speed_mps=0.4`, separated by spaces, commas or semicolons); other words
/// are the text's own and are left alone.
pub(crate) fn from_text(
    text: &str,
    options: &mut WaypointOptions,
    at: &Place,
) -> Result<(), MissionError> {
    for word in text.split(|c: char| c.is_whitespace() || c == ',' || c == ';') {
        let Some((key, value)) = word.split_once('=') else {
            continue;
        };
        let key = key.trim();
        if !KEYS.contains(&key) {
            continue;
        }
        let value: f64 = value.trim().parse().map_err(|_| MissionError::Invalid {
            at: at.clone(),
            message: format!("{key}={value}: not a number"),
        })?;
        set(options, key, value, at)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_in_free_text() {
        let at = Place::item("wpt 1");
        let mut o = WaypointOptions::default();
        from_text(
            "Gate to the orchard. radius_m=2.5, speed_mps=0.4;pause_s=10 x=1",
            &mut o,
            &at,
        )
        .unwrap();
        assert_eq!(o.radius_m, Some(2.5));
        assert_eq!(o.speed_mps, Some(0.4));
        assert_eq!(o.pause_s, Some(10.0));
        // The same value twice (a comment and a description saying it) is no contradiction.
        from_text("radius_m=2.5", &mut o, &at).unwrap();
        let e = from_text("radius_m=3", &mut o, &at).unwrap_err();
        assert!(
            e.to_string().contains("given twice, as 2.5 and as 3"),
            "{e}"
        );
        let e = from_text("speed_mps=fast", &mut WaypointOptions::default(), &at).unwrap_err();
        assert!(e.to_string().starts_with("wpt 1: speed_mps=fast"), "{e}");
    }

    #[test]
    fn out_of_range_and_nan_are_refused() {
        let at = Place::item("w");
        for (k, v) in [
            ("radius_m", 0.0),
            ("radius_m", -1.0),
            ("radius_m", 101.0),
            ("speed_mps", 0.0),
            ("speed_mps", 11.0),
            ("pause_s", -1.0),
            ("pause_s", f64::NAN),
        ] {
            let e = set(&mut WaypointOptions::default(), k, v, &at).unwrap_err();
            assert!(e.to_string().contains("out of range"), "{k}={v}: {e}");
        }
    }
}
