//! Mission files: a GPX, GeoJSON or TOML file in, a validated mission (or an error that names
//! the place in the file) out.
//!
//! Sans-I/O: [`parse`] takes the file's bytes and its [`Format`]; the caller reads the file
//! (`scout run --mission`, `scout sim --mission`) or receives it (the dashboard's
//! `load_mission` command). What each format may say, and where a waypoint's radius, speed
//! limit and pause go in it, is in `docs/operations.md` ("Planning a mission").
//!
//! # Layout
//! - [`error`]: [`MissionError`] (the one error type) and [`Place`] (where in the file).
//! - `gpx_file`: GPX 1.0/1.1 through the `gpx` crate: a route (`rte`/`rtept`), else the waypoints
//!   (`wpt`), else a track (`trk`/`trkseg`/`trkpt`); one xml-rs pass gives each point's line.
//! - `geojson_file`: GeoJSON (RFC 7946) through the `geojson` crate: a `LineString` (or
//!   `MultiPoint`), or the `Point` features of a collection in order.
//! - `toml_list`: the plain TOML list (`[[waypoint]]` tables).
//! - `options`: a waypoint's options from `key=value` text (GPX `<cmt>`/`<desc>`) or
//!   numbers (GeoJSON properties, TOML keys), with their ranges.
//! - This file: [`Format`], [`MissionPlan`] and the checks every format shares
//!   ([`parse`]).

pub mod error;
mod geojson_file;
mod gpx_file;
mod options;
mod toml_list;

pub use error::{MissionError, Place};
pub use options::{MAX_PAUSE_S, MAX_RADIUS_M, MAX_SPEED_MPS, MIN_SPEED_MPS};

use scout_gps::geodesy::ellipsoid_inverse;
use scout_types::{GeoPoint, WaypointOptions};
use std::fmt;

/// Most waypoints in one mission (the dashboard's limit too).
pub const MAX_WAYPOINTS: usize = 1000;
/// Largest mission file read, bytes (a 1000-point GPX route with names is about 150 kB).
pub const MAX_FILE_BYTES: usize = 4 << 20;

/// A mission file's format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Gpx,
    GeoJson,
    Toml,
}

impl Format {
    /// The format a file name says (`.gpx`, `.geojson`/`.json`, `.toml`), if any.
    pub fn from_name(name: &str) -> Option<Self> {
        let ext = name.rsplit_once('.')?.1.to_ascii_lowercase();
        match ext.as_str() {
            "gpx" => Some(Self::Gpx),
            "geojson" | "json" => Some(Self::GeoJson),
            "toml" => Some(Self::Toml),
            _ => None,
        }
    }

    /// The format by the name, else by the first character of the content (`<` GPX, `{`
    /// GeoJSON, anything else TOML).
    pub fn guess(name: &str, bytes: &[u8]) -> Self {
        Self::from_name(name).unwrap_or_else(|| {
            match bytes
                .iter()
                .find(|b| !b.is_ascii_whitespace() && **b != 0xEF && **b != 0xBB && **b != 0xBF)
            {
                Some(b'<') => Self::Gpx,
                Some(b'{') => Self::GeoJson,
                _ => Self::Toml,
            }
        })
    }

    /// The name used in messages and on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Gpx => "gpx",
            Self::GeoJson => "geojson",
            Self::Toml => "toml",
        }
    }

    /// The format named `s` (as [`Format::as_str`] writes it).
    pub fn parse_name(s: &str) -> Option<Self> {
        match s.to_ascii_lowercase().as_str() {
            "gpx" => Some(Self::Gpx),
            "geojson" | "json" => Some(Self::GeoJson),
            "toml" => Some(Self::Toml),
            _ => None,
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Gpx => "GPX",
            Self::GeoJson => "GeoJSON",
            Self::Toml => "TOML",
        })
    }
}

/// One waypoint of a mission file.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedWaypoint {
    pub point: GeoPoint,
    pub options: WaypointOptions,
    /// Its name in the file, if it has one.
    pub name: Option<String>,
    /// Where it is in the file.
    pub place: Place,
}

/// A validated mission: at least one waypoint, every coordinate and option in range, and no
/// radius that would swallow the waypoint before it.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionPlan {
    pub format: Format,
    /// The mission's (or route's) name in the file.
    pub name: Option<String>,
    /// What the waypoints were read from (`"rte 1"`, `"wpt"`, `"LineString"`, ...).
    pub source: String,
    pub waypoints: Vec<PlannedWaypoint>,
}

impl MissionPlan {
    /// The positions, in order (for [`scout_types::bus::Controls::set_mission`]).
    pub fn points(&self) -> Vec<GeoPoint> {
        self.waypoints.iter().map(|w| w.point).collect()
    }

    /// The options, by waypoint.
    pub fn options(&self) -> Vec<WaypointOptions> {
        self.waypoints.iter().map(|w| w.options).collect()
    }

    /// The length of the route from the first waypoint to the last, m.
    pub fn length_m(&self) -> f64 {
        self.waypoints
            .windows(2)
            .map(|w| ellipsoid_inverse(w[0].point, w[1].point).distance_m)
            .sum()
    }

    /// The distance from `from` (the robot) to the first waypoint, m.
    pub fn first_leg_m(&self, from: GeoPoint) -> Option<f64> {
        self.waypoints
            .first()
            .map(|w| ellipsoid_inverse(from, w.point).distance_m)
    }
}

/// Reads and validates a mission file. `arrival_radius_m` (`gps.arrival_radius_m`) is the
/// radius of the waypoints that set none, for the check that no waypoint lies within the
/// radius of the one before it (it would count as reached the moment that one is).
pub fn parse(
    bytes: &[u8],
    format: Format,
    arrival_radius_m: f64,
) -> Result<MissionPlan, MissionError> {
    if bytes.len() > MAX_FILE_BYTES {
        return Err(MissionError::TooLarge {
            bytes: bytes.len(),
            max: MAX_FILE_BYTES,
        });
    }
    let text = std::str::from_utf8(bytes).map_err(|e| MissionError::Encoding {
        format,
        at: Place::at_byte(bytes, e.valid_up_to(), "the file"),
    })?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let plan = match format {
        Format::Gpx => gpx_file::read(text)?,
        Format::GeoJson => geojson_file::read(text)?,
        Format::Toml => toml_list::read(text)?,
    };
    check(plan, arrival_radius_m)
}

/// The checks every format shares: not empty, not too many, and each radius smaller than
/// the leg that ends at it.
fn check(plan: MissionPlan, arrival_radius_m: f64) -> Result<MissionPlan, MissionError> {
    if plan.waypoints.is_empty() {
        return Err(MissionError::Empty {
            format: plan.format,
            what: plan.source,
        });
    }
    if plan.waypoints.len() > MAX_WAYPOINTS {
        return Err(MissionError::TooMany {
            count: plan.waypoints.len(),
            max: MAX_WAYPOINTS,
        });
    }
    for pair in plan.waypoints.windows(2) {
        let (prev, next) = (&pair[0], &pair[1]);
        let leg = ellipsoid_inverse(prev.point, next.point).distance_m;
        let radius = next.options.radius_m.unwrap_or(arrival_radius_m);
        if leg <= radius {
            let whose = if next.options.radius_m.is_some() {
                "its radius_m"
            } else {
                "gps.arrival_radius_m"
            };
            return Err(MissionError::Invalid {
                at: next.place.clone(),
                message: format!(
                    "{leg:.2} m from the waypoint before it ({}), within {whose} of \
                     {radius} m: it would count as reached the moment that one is",
                    prev.place
                ),
            });
        }
    }
    Ok(plan)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_format_comes_from_the_name_or_the_content() {
        assert_eq!(Format::from_name("a/b/route.GPX"), Some(Format::Gpx));
        assert_eq!(Format::from_name("x.geojson"), Some(Format::GeoJson));
        assert_eq!(Format::from_name("x.json"), Some(Format::GeoJson));
        assert_eq!(Format::from_name("x.toml"), Some(Format::Toml));
        assert_eq!(Format::from_name("x.txt"), None);
        assert_eq!(Format::guess("m", b"  <?xml version"), Format::Gpx);
        assert_eq!(Format::guess("m", b"\n{\"type\""), Format::GeoJson);
        assert_eq!(Format::guess("m", b"[[waypoint]]"), Format::Toml);
        assert_eq!(Format::parse_name("GeoJSON"), Some(Format::GeoJson));
    }

    #[test]
    fn a_file_that_is_not_utf8_is_refused_at_its_byte() {
        let e = parse(b"[[waypoint]]\nlat = 1\xff", Format::Toml, 1.5).unwrap_err();
        assert!(matches!(e, MissionError::Encoding { .. }), "{e}");
        assert!(e.to_string().contains("line 2"), "{e}");
    }

    #[test]
    fn a_radius_that_swallows_the_waypoint_before_is_refused() {
        let toml = "[[waypoint]]\nlat = 48.0\nlon = 11.0\n\n[[waypoint]]\nlat = 48.00002\n\
                    lon = 11.0\nradius_m = 3.0\n";
        let e = parse(toml.as_bytes(), Format::Toml, 1.5).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("waypoint 2 (line 5)"), "{text}");
        assert!(
            text.contains("2.22 m from the waypoint before it"),
            "{text}"
        );
        // The same two points 2.2 m apart with the default radius of 1.5 m are fine.
        let ok = toml.replace("radius_m = 3.0\n", "");
        let plan = parse(ok.as_bytes(), Format::Toml, 1.5).unwrap();
        assert_eq!(plan.waypoints.len(), 2);
        assert!((plan.length_m() - 2.22).abs() < 0.01, "{}", plan.length_m());
        // A larger configured radius makes them contradict.
        let e = parse(ok.as_bytes(), Format::Toml, 2.5).unwrap_err();
        assert!(e.to_string().contains("gps.arrival_radius_m"), "{e}");
    }

    #[test]
    fn too_large_a_file_is_refused_before_it_is_read() {
        let big = vec![b' '; MAX_FILE_BYTES + 1];
        let e = parse(&big, Format::Toml, 1.5).unwrap_err();
        assert!(matches!(e, MissionError::TooLarge { .. }), "{e}");
    }
}
