//! Mission files as common tools write them (`data/`, see its README), and broken ones
//! (`data/bad/`) with the place each error must name.

#![allow(clippy::unwrap_used)]

use scout_mission::{Format, MissionError, MissionPlan, parse};
use std::path::Path;

/// `gps.arrival_radius_m`'s default.
const RADIUS: f64 = 1.5;

fn read(name: &str) -> Result<MissionPlan, MissionError> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name);
    let bytes = std::fs::read(&path).unwrap();
    parse(&bytes, Format::guess(name, &bytes), RADIUS)
}

fn error(name: &str) -> String {
    match read(name) {
        Ok(p) => panic!("{name} was accepted: {p:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_basecamp_route_is_its_rtepts_with_options_from_cmt_and_desc() {
    let plan = read("basecamp_route.gpx").unwrap();
    assert_eq!(plan.source, "rte 1");
    assert_eq!(plan.name.as_deref(), Some("Orchard rows"));
    let names: Vec<_> = plan
        .waypoints
        .iter()
        .map(|w| w.name.as_deref().unwrap())
        .collect();
    assert_eq!(names, ["Shed", "Row 1 north", "Pump", "Row 7 south"]);
    let row1 = &plan.waypoints[1];
    assert_eq!(
        (row1.options.radius_m, row1.options.speed_mps),
        (Some(1.0), Some(0.4))
    );
    assert_eq!(plan.waypoints[2].options.pause_s, Some(120.0));
    assert_eq!(plan.waypoints[0].options, Default::default());
    assert_eq!(
        row1.place.to_string(),
        "rtept 2 of rte 1 \"Row 1 north\" (line 45)"
    );
    assert!((row1.point.lat_deg - 48.148210).abs() < 1e-12);
    // 84 m north, then 123 m and 131 m on the diagonals.
    assert!((plan.length_m() - 338.0).abs() < 1.0, "{}", plan.length_m());
}

#[test]
fn an_osmand_track_is_its_points_over_every_segment() {
    let plan = read("osmand_track.gpx").unwrap();
    assert_eq!(plan.source, "trk 1");
    assert_eq!(plan.waypoints.len(), 4);
    assert_eq!(
        plan.waypoints[3].place.to_string(),
        "trkpt 4 of trk 1 (line 29)"
    );
}

#[test]
fn gpx_1_0_waypoints_from_gpsbabel_in_the_southern_and_eastern_hemispheres() {
    let plan = read("gpsbabel_waypoints_gpx10.gpx").unwrap();
    assert_eq!(plan.source, "wpt");
    assert_eq!(plan.waypoints.len(), 3);
    assert!(plan.waypoints[0].point.lat_deg < 0.0 && plan.waypoints[0].point.lon_deg > 151.0);
    assert_eq!(plan.waypoints[1].options.speed_mps, Some(0.5));
    assert_eq!(plan.waypoints[2].options.radius_m, Some(3.0));
    assert_eq!(
        plan.waypoints[2].place.to_string(),
        "wpt 3 \"TANK\" (line 19)"
    );
}

#[test]
fn geojson_io_points_in_order_with_properties() {
    let plan = read("geojson_io_points.geojson").unwrap();
    assert_eq!(plan.source, "Point features");
    assert_eq!(plan.waypoints.len(), 3);
    // [lon, lat]: the barn is in Oxford, west of Greenwich.
    assert!((plan.waypoints[0].point.lat_deg - 51.7521934).abs() < 1e-12);
    assert!((plan.waypoints[0].point.lon_deg + 1.2577356).abs() < 1e-12);
    let trough = &plan.waypoints[1];
    assert_eq!(
        (trough.options.pause_s, trough.options.radius_m),
        (Some(30.0), Some(2.5))
    );
    assert_eq!(trough.place.to_string(), "feature 2 \"Trough\"");
}

#[test]
fn a_qgis_linestring_with_its_crs_member() {
    let plan = read("qgis_linestring.geojson").unwrap();
    assert_eq!(plan.source, "the LineString of feature 1");
    assert_eq!(plan.name.as_deref(), Some("transect A"));
    assert_eq!(plan.waypoints.len(), 4);
    assert!(
        plan.waypoints
            .iter()
            .all(|w| w.options.speed_mps == Some(0.6))
    );
}

#[test]
fn a_toml_list_with_defaults() {
    let plan = read("mission.toml").unwrap();
    assert_eq!(plan.name.as_deref(), Some("fence check"));
    let o: Vec<_> = plan.waypoints.iter().map(|w| w.options).collect();
    assert_eq!(o[0].speed_mps, Some(0.8));
    assert_eq!((o[1].radius_m, o[1].pause_s), (Some(0.8), Some(15.0)));
    assert_eq!(o[2].speed_mps, Some(0.4));
}

#[test]
fn the_example_missions_of_the_built_in_world_agree() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/missions");
    let load = |name: &str| {
        let bytes = std::fs::read(dir.join(name)).unwrap();
        parse(&bytes, Format::guess(name, &bytes), RADIUS).unwrap()
    };
    let (t, g, j) = (
        load("field_loop.toml"),
        load("field_loop.gpx"),
        load("field_loop.geojson"),
    );
    assert_eq!(t.points(), g.points());
    assert_eq!(t.points(), j.points());
    assert_eq!(g.waypoints[1].options.pause_s, Some(3.0));
    assert!((t.length_m() - 77.0).abs() < 0.5, "{}", t.length_m());
}

#[test]
fn broken_files_name_the_place() {
    assert_eq!(
        error("bad/rtept_out_of_range.gpx"),
        "rtept 3 of rte 1 (line 7): lat 481.49012, lon 11.56719 is out of range: latitude is \
         -90 to 90, longitude -180 to 180 degrees"
    );
    assert_eq!(error("bad/empty_route.gpx"), "GPX: no waypoints (in rte 1)");
    let e = error("bad/unclosed.gpx");
    assert!(
        e.starts_with("GPX: ") && e.contains("at XML (line 6"),
        "{e}"
    );
    assert_eq!(
        error("bad/bad_option.gpx"),
        "wpt 2 \"B\" (line 4): radius_m is given twice, as 2 and as 5"
    );
    let e = error("bad/swapped_lat_lon.geojson");
    assert!(
        e.starts_with("coordinate 1 of the LineString of the feature: lat 151.2085, lon -33.8682"),
        "{e}"
    );
    assert!(e.ends_with("(GeoJSON is [lon, lat])"), "{e}");
    assert!(
        error("bad/polygon.geojson").starts_with("feature 2 \"field\": a Polygon is no waypoint"),
    );
    assert_eq!(
        error("bad/empty_collection.geojson"),
        "GeoJSON: no waypoints (in Point features)"
    );
    let e = error("bad/radius_swallows.toml");
    assert!(
        e.starts_with("waypoint 2 \"B\" (line 6): 2.23 m from the waypoint before it"),
        "{e}"
    );
    let e = error("bad/unknown_key.toml");
    assert!(
        e.contains("unknown field `radius`") && e.contains("line 4"),
        "{e}"
    );
}
