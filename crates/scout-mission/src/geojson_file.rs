//! GeoJSON (RFC 7946, <https://www.rfc-editor.org/rfc/rfc7946>) through the `geojson` crate.
//!
//! Which points are the mission: the vertices of a `LineString` (or a `MultiPoint`), as a
//! bare geometry, a feature, or the one such feature of a collection; or the `Point`
//! features of a collection, in order. Positions are `[longitude, latitude]` (RFC 7946
//! §3.1.1), altitude ignored. A collection that mixes the two, holds two lines, or holds
//! another geometry is refused, naming the feature.
//!
//! Options are feature properties: `radius_m`, `speed_mps`, `pause_s` (numbers) and `name`;
//! a line's properties apply to each of its vertices.

use crate::error::{MissionError, Place};
use crate::options;
use crate::toml_list::{named, out_of_range};
use crate::{Format, MissionPlan, PlannedWaypoint};
use ::geojson::{Feature, GeoJson, Geometry, GeometryValue, JsonObject, Position};
use scout_types::{GeoPoint, WaypointOptions};

pub(crate) fn read(text: &str) -> Result<MissionPlan, MissionError> {
    let doc: GeoJson = text.parse().map_err(|e| syntax(text, e))?;
    match doc {
        GeoJson::Geometry(g) => line(&g, None, "the geometry", None),
        GeoJson::Feature(f) => {
            let g = geometry(&f, "the feature")?;
            line(g, f.properties.as_ref(), "the feature", None)
        }
        GeoJson::FeatureCollection(fc) => collection(&fc.features),
    }
}

fn syntax(text: &str, e: ::geojson::Error) -> MissionError {
    let at = match &e {
        ::geojson::Error::MalformedGeoJson(j) if j.line() > 0 => Some(Place {
            what: "JSON".into(),
            line: Some(j.line()),
            column: Some(j.column()),
        }),
        _ => None,
    };
    let _ = text;
    MissionError::Syntax {
        format: Format::GeoJson,
        at,
        message: e.to_string(),
    }
}

fn geometry<'a>(f: &'a Feature, what: &str) -> Result<&'a Geometry, MissionError> {
    f.geometry.as_ref().ok_or_else(|| MissionError::Invalid {
        at: Place::item(what),
        message: "a feature without a geometry is no waypoint".into(),
    })
}

fn collection(features: &[Feature]) -> Result<MissionPlan, MissionError> {
    let points = features
        .iter()
        .filter(|f| {
            matches!(
                f.geometry.as_ref().map(|g| &g.value),
                Some(GeometryValue::Point { .. })
            )
        })
        .count();
    let mut waypoints = Vec::new();
    let mut line_at: Option<usize> = None;
    for (i, f) in features.iter().enumerate() {
        let what = feature_name(i, f);
        let g = geometry(f, &what)?;
        match &g.value {
            GeometryValue::Point { coordinates } => {
                let at = Place::item(what);
                waypoints.push(waypoint(coordinates, f.properties.as_ref(), at)?);
            }
            GeometryValue::LineString { .. } | GeometryValue::MultiPoint { .. } if points == 0 => {
                if let Some(first) = line_at {
                    return Err(MissionError::Invalid {
                        at: Place::item(what),
                        message: format!(
                            "a second line (the first is feature {}): a mission file holds \
                             one, keep the one to fly",
                            first + 1
                        ),
                    });
                }
                line_at = Some(i);
            }
            other => {
                let why = if points > 0 {
                    "the waypoints here are the collection's Points"
                } else {
                    "a waypoint is a Point or a vertex of a LineString"
                };
                return Err(MissionError::Invalid {
                    at: Place::item(what),
                    message: format!("a {} is no waypoint: {why}", other.type_name()),
                });
            }
        }
    }
    if let Some(i) = line_at {
        let f = &features[i];
        let what = feature_name(i, f);
        return line(geometry(f, &what)?, f.properties.as_ref(), &what, Some(i));
    }
    Ok(MissionPlan {
        format: Format::GeoJson,
        name: None,
        source: "Point features".into(),
        waypoints,
    })
}

/// `feature N` (1-based) with its name property, if any.
fn feature_name(i: usize, f: &Feature) -> String {
    let name = f
        .properties
        .as_ref()
        .and_then(|p| p.get("name"))
        .and_then(|n| n.as_str());
    named(&format!("feature {}", i + 1), name)
}

/// The vertices of a line (or multipoint, or a single point) as waypoints.
fn line(
    g: &Geometry,
    props: Option<&JsonObject>,
    what: &str,
    feature: Option<usize>,
) -> Result<MissionPlan, MissionError> {
    let (coords, kind): (Vec<&Position>, &str) = match &g.value {
        GeometryValue::LineString { coordinates } => (coordinates.iter().collect(), "LineString"),
        GeometryValue::MultiPoint { coordinates } => (coordinates.iter().collect(), "MultiPoint"),
        GeometryValue::Point { coordinates } => (vec![coordinates], "Point"),
        other => {
            return Err(MissionError::Invalid {
                at: Place::item(what),
                message: format!(
                    "a {} is no route: give a LineString, or Point features in order",
                    other.type_name()
                ),
            });
        }
    };
    let mut waypoints = Vec::with_capacity(coords.len());
    for (k, c) in coords.into_iter().enumerate() {
        let at = Place::item(format!("coordinate {} of the {kind} of {what}", k + 1));
        waypoints.push(waypoint(c, props, at)?);
    }
    let name = props
        .and_then(|p| p.get("name"))
        .and_then(|n| n.as_str())
        .map(str::to_owned);
    for w in &mut waypoints {
        w.name = None;
    }
    Ok(MissionPlan {
        format: Format::GeoJson,
        name,
        source: match feature {
            Some(i) => format!("the {kind} of feature {}", i + 1),
            None => format!("the {kind}"),
        },
        waypoints,
    })
}

fn waypoint(
    c: &Position,
    props: Option<&JsonObject>,
    at: Place,
) -> Result<PlannedWaypoint, MissionError> {
    let c = c.as_slice();
    let (lon, lat) = (
        c.first().copied().unwrap_or(f64::NAN),
        c.get(1).copied().unwrap_or(f64::NAN),
    );
    let point = GeoPoint::new(lat, lon).ok_or_else(|| MissionError::Invalid {
        at: at.clone(),
        message: format!("{} (GeoJSON is [lon, lat])", out_of_range(lat, lon)),
    })?;
    let mut opts = WaypointOptions::default();
    if let Some(p) = props {
        for key in options::KEYS {
            match p.get(key) {
                None | Some(serde_json::Value::Null) => {}
                Some(v) => {
                    let Some(x) = v.as_f64() else {
                        return Err(MissionError::Invalid {
                            at: at.clone(),
                            message: format!("property {key} = {v} is not a number"),
                        });
                    };
                    options::set(&mut opts, key, x, &at)?;
                }
            }
        }
    }
    let name = props
        .and_then(|p| p.get("name"))
        .and_then(|n| n.as_str())
        .map(str::to_owned);
    Ok(PlannedWaypoint {
        point,
        options: opts,
        name,
        place: at,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_string_feature_with_properties_for_every_vertex() {
        let text = r#"{"type":"Feature","properties":{"name":"row 3","speed_mps":0.4},
            "geometry":{"type":"LineString","coordinates":[[11.5,48.1],[11.5,48.101,520.0]]}}"#;
        let plan = read(text).unwrap();
        assert_eq!(plan.name.as_deref(), Some("row 3"));
        assert_eq!(plan.waypoints.len(), 2);
        assert_eq!(
            plan.waypoints[1].point,
            GeoPoint::new(48.101, 11.5).unwrap()
        );
        assert!(
            plan.waypoints
                .iter()
                .all(|w| w.options.speed_mps == Some(0.4))
        );
    }

    #[test]
    fn points_of_a_collection_in_order_and_errors_by_feature() {
        let text = r#"{"type":"FeatureCollection","features":[
          {"type":"Feature","properties":{"name":"A","pause_s":5},
           "geometry":{"type":"Point","coordinates":[11.5,48.1]}},
          {"type":"Feature","properties":null,
           "geometry":{"type":"Point","coordinates":[11.501,48.1]}}]}"#;
        let plan = read(text).unwrap();
        assert_eq!(plan.waypoints.len(), 2);
        assert_eq!(plan.waypoints[0].name.as_deref(), Some("A"));
        assert_eq!(plan.waypoints[0].options.pause_s, Some(5.0));
        assert_eq!(plan.waypoints[1].place.to_string(), "feature 2");

        let swapped = text.replace("[11.501,48.1]", "[48.1,191.0]");
        let e = read(&swapped).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("feature 2: lat 191, lon 48.1 is out of range"),
            "{e}"
        );
        let poly = text.replace(
            r#"{"type":"Point","coordinates":[11.501,48.1]}"#,
            r#"{"type":"Polygon","coordinates":[[[0,0],[1,0],[1,1],[0,0]]]}"#,
        );
        let e = read(&poly).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("feature 2: a Polygon is no waypoint"),
            "{e}"
        );
        let e = read(&text.replace("\"pause_s\":5", "\"pause_s\":\"5\"")).unwrap_err();
        assert!(
            e.to_string().contains("pause_s = \"5\" is not a number"),
            "{e}"
        );
    }

    #[test]
    fn broken_json_names_its_line() {
        let e =
            read("{\"type\":\"Feature\",\n\"geometry\": {\"type\":\"Point\" \"c\"}}").unwrap_err();
        assert!(matches!(e, MissionError::Syntax { .. }), "{e}");
        assert!(e.to_string().contains("line 2"), "{e}");
    }
}
