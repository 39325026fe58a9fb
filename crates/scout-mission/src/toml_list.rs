//! The plain TOML list: `[[waypoint]]` tables with `lat`, `lon` (degrees, WGS84) and the
//! options, an optional `name` and an optional `[defaults]` table of options for every
//! waypoint that does not set its own. Unknown keys are refused (a typo in `radius_m` must
//! not go unnoticed).

use crate::error::{MissionError, Place};
use crate::options;
use crate::{Format, MissionPlan, PlannedWaypoint};
use scout_types::{GeoPoint, WaypointOptions};
use serde::Deserialize;
use toml::Spanned;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: Option<String>,
    #[serde(default)]
    defaults: Option<Spanned<Options>>,
    #[serde(default)]
    waypoint: Vec<Spanned<Waypoint>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Options {
    radius_m: Option<f64>,
    speed_mps: Option<f64>,
    pause_s: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Waypoint {
    lat: f64,
    lon: f64,
    name: Option<String>,
    radius_m: Option<f64>,
    speed_mps: Option<f64>,
    pause_s: Option<f64>,
}

pub(crate) fn read(text: &str) -> Result<MissionPlan, MissionError> {
    let file: File = toml::from_str(text).map_err(|e| MissionError::Syntax {
        format: Format::Toml,
        at: e
            .span()
            .map(|s| Place::at_byte(text.as_bytes(), s.start, "the file")),
        message: e.message().trim().to_owned(),
    })?;
    let line = |start: usize| Place::at_byte(text.as_bytes(), start, "").line;
    let mut defaults = WaypointOptions::default();
    if let Some(d) = &file.defaults {
        let at = Place::on_line("[defaults]", line(d.span().start));
        let d = d.get_ref();
        apply(&mut defaults, [d.radius_m, d.speed_mps, d.pause_s], &at)?;
    }
    let mut waypoints = Vec::with_capacity(file.waypoint.len());
    for (i, w) in file.waypoint.iter().enumerate() {
        let at = Place::on_line(
            named(&format!("waypoint {}", i + 1), w.get_ref().name.as_deref()),
            line(w.span().start),
        );
        let wp = w.get_ref();
        let point = GeoPoint::new(wp.lat, wp.lon).ok_or_else(|| MissionError::Invalid {
            at: at.clone(),
            message: out_of_range(wp.lat, wp.lon),
        })?;
        let mut own = WaypointOptions::default();
        apply(&mut own, [wp.radius_m, wp.speed_mps, wp.pause_s], &at)?;
        waypoints.push(PlannedWaypoint {
            point,
            options: WaypointOptions {
                radius_m: own.radius_m.or(defaults.radius_m),
                speed_mps: own.speed_mps.or(defaults.speed_mps),
                pause_s: own.pause_s.or(defaults.pause_s),
            },
            name: wp.name.clone(),
            place: at,
        });
    }
    Ok(MissionPlan {
        format: Format::Toml,
        name: file.name,
        source: "[[waypoint]] tables".into(),
        waypoints,
    })
}

/// `values` in the order of [`options::KEYS`].
fn apply(
    out: &mut WaypointOptions,
    values: [Option<f64>; 3],
    at: &Place,
) -> Result<(), MissionError> {
    for (key, value) in options::KEYS.iter().zip(values) {
        if let Some(v) = value {
            options::set(out, key, v, at)?;
        }
    }
    Ok(())
}

/// `what "name"`, or `what` for an unnamed item.
pub(crate) fn named(what: &str, name: Option<&str>) -> String {
    match name.map(str::trim).filter(|n| !n.is_empty()) {
        Some(n) => format!("{what} \"{n}\""),
        None => what.to_owned(),
    }
}

/// The message for a coordinate pair outside the WGS84 ranges (or not finite).
pub(crate) fn out_of_range(lat: f64, lon: f64) -> String {
    format!(
        "lat {lat}, lon {lon} is out of range: latitude is -90 to 90, longitude -180 to 180 \
         degrees"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waypoints_with_defaults_and_their_own_options() {
        let text = r#"
name = "orchard loop"
[defaults]
speed_mps = 0.6

[[waypoint]]
lat = 48.1
lon = 11.5
name = "gate"
radius_m = 2.0

[[waypoint]]
lat = 48.1005
lon = 11.5
pause_s = 5
speed_mps = 0.3
"#;
        let plan = read(text).unwrap();
        assert_eq!(plan.name.as_deref(), Some("orchard loop"));
        assert_eq!(plan.waypoints.len(), 2);
        let (a, b) = (&plan.waypoints[0], &plan.waypoints[1]);
        assert_eq!(a.options.radius_m, Some(2.0));
        assert_eq!(a.options.speed_mps, Some(0.6));
        assert_eq!(b.options.speed_mps, Some(0.3));
        assert_eq!(b.options.pause_s, Some(5.0));
        assert_eq!(a.place.to_string(), "waypoint 1 \"gate\" (line 6)");
        assert_eq!(b.place.to_string(), "waypoint 2 (line 12)");
    }

    #[test]
    fn errors_name_their_line() {
        let e = read("[[waypoint]]\nlat = 48.1\nlon = 11.5\nradius = 2\n").unwrap_err();
        assert!(matches!(e, MissionError::Syntax { .. }), "{e}");
        let text = e.to_string();
        assert!(
            text.contains("unknown field `radius`") && text.contains("line"),
            "{text}"
        );
        let e = read("[[waypoint]]\nlat = 48.1\nlon = 11.5\n[[waypoint]]\nlat = 95\nlon = 1\n")
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "waypoint 2 (line 4): lat 95, lon 1 is out of range: latitude is -90 to 90, \
             longitude -180 to 180 degrees"
        );
        let e = read("[[waypoint]]\nlat = 48.1\nlon = 11.5\nspeed_mps = 0\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("waypoint 1 (line 1): speed_mps = 0"),
            "{e}"
        );
    }
}
