//! GPX 1.0 and 1.1 (<https://www.topografix.com/GPX/1/1/>) through the `gpx` crate.
//!
//! Which points are the mission: the route (`rte`, its `rtept`s in order) if the file has
//! one, else the waypoints (`wpt`, in file order), else the track (`trk`, the `trkpt`s of its
//! segments in order). A file with more than one route (or, without routes and waypoints,
//! more than one track) is refused: which one to fly must not be a guess.
//!
//! A point's options are `radius_m=…`, `speed_mps=…`, `pause_s=…` words in its `<cmt>` or
//! `<desc>` (the `gpx` crate skips `<extensions>`, and every planning tool lets the user type
//! a comment). The `gpx` crate gives no positions, so one pass of xml-rs (the parser the
//! crate itself runs on) records each point's line and checks its `lat`/`lon` first: an
//! error then names the point and its line.

use crate::error::{MissionError, Place};
use crate::options;
use crate::toml_list::{named, out_of_range};
use crate::{Format, MissionPlan, PlannedWaypoint};
use scout_types::{GeoPoint, WaypointOptions};
use xml::common::Position;
use xml::reader::{EventReader, XmlEvent};

/// Each point's line, by kind, in document order.
#[derive(Debug, Default)]
struct Lines {
    wpt: Vec<usize>,
    /// One list per `rte`.
    rte: Vec<Vec<usize>>,
    /// One list per `trk`, over all its segments.
    trk: Vec<Vec<usize>>,
}

pub(crate) fn read(text: &str) -> Result<MissionPlan, MissionError> {
    let lines = scan(text)?;
    let doc = ::gpx::read(text.as_bytes()).map_err(|e| {
        let mut message = e.to_string();
        let mut source = std::error::Error::source(&e);
        while let Some(s) = source {
            message.push_str(": ");
            message.push_str(&s.to_string());
            source = s.source();
        }
        MissionError::Syntax {
            format: Format::Gpx,
            at: None,
            message,
        }
    })?;
    let (source, name, points, lines, what) = if !doc.routes.is_empty() {
        if doc.routes.len() > 1 {
            return Err(ambiguous(doc.routes.len(), "routes (rte)"));
        }
        let r = &doc.routes[0];
        let lines = lines.rte.first().cloned().unwrap_or_default();
        (
            "rte 1".to_owned(),
            r.name.clone(),
            &r.points,
            lines,
            "rtept",
        )
    } else if !doc.waypoints.is_empty() {
        let name = doc.metadata.as_ref().and_then(|m| m.name.clone());
        ("wpt".to_owned(), name, &doc.waypoints, lines.wpt, "wpt")
    } else if !doc.tracks.is_empty() {
        if doc.tracks.len() > 1 {
            return Err(ambiguous(doc.tracks.len(), "tracks (trk)"));
        }
        let t = &doc.tracks[0];
        let points: Vec<::gpx::Waypoint> = t
            .segments
            .iter()
            .flat_map(|s| s.points.iter().cloned())
            .collect();
        let lines = lines.trk.first().cloned().unwrap_or_default();
        return build("trk 1".to_owned(), t.name.clone(), &points, &lines, "trkpt");
    } else {
        return Err(MissionError::Empty {
            format: Format::Gpx,
            what: "a file without rte, wpt or trk".into(),
        });
    };
    build(source, name, points, &lines, what)
}

fn ambiguous(n: usize, what: &str) -> MissionError {
    MissionError::Syntax {
        format: Format::Gpx,
        at: None,
        message: format!("{n} {what}: a mission file holds one, keep the one to fly"),
    }
}

fn build(
    source: String,
    name: Option<String>,
    points: &[::gpx::Waypoint],
    lines: &[usize],
    what: &str,
) -> Result<MissionPlan, MissionError> {
    let mut waypoints = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        let item = if what == "wpt" {
            format!("wpt {}", i + 1)
        } else {
            format!("{what} {} of {source}", i + 1)
        };
        let at = Place::on_line(named(&item, p.name.as_deref()), lines.get(i).copied());
        // geo-types: x is the longitude, y the latitude.
        let (lon, lat) = (p.point().x(), p.point().y());
        let point = GeoPoint::new(lat, lon).ok_or_else(|| MissionError::Invalid {
            at: at.clone(),
            message: out_of_range(lat, lon),
        })?;
        let mut opts = WaypointOptions::default();
        for text in [&p.comment, &p.description].into_iter().flatten() {
            options::from_text(text, &mut opts, &at)?;
        }
        waypoints.push(PlannedWaypoint {
            point,
            options: opts,
            name: p.name.clone(),
            place: at,
        });
    }
    Ok(MissionPlan {
        format: Format::Gpx,
        name,
        source,
        waypoints,
    })
}

/// One pass over the XML: each point's line, and its `lat`/`lon` attributes checked.
fn scan(text: &str) -> Result<Lines, MissionError> {
    let mut lines = Lines::default();
    let mut reader = EventReader::new(text.as_bytes());
    loop {
        let event = reader.next().map_err(|e| {
            let pos = e.position();
            MissionError::Syntax {
                format: Format::Gpx,
                at: Some(Place {
                    what: "XML".into(),
                    line: usize::try_from(pos.row + 1).ok(),
                    column: usize::try_from(pos.column + 1).ok(),
                }),
                message: e.msg().to_owned(),
            }
        })?;
        match event {
            XmlEvent::StartElement {
                name, attributes, ..
            } => {
                let line = usize::try_from(reader.position().row + 1).unwrap_or(usize::MAX);
                let item = match name.local_name.as_str() {
                    "wpt" => {
                        lines.wpt.push(line);
                        format!("wpt {}", lines.wpt.len())
                    }
                    "rte" => {
                        lines.rte.push(Vec::new());
                        continue;
                    }
                    "trk" => {
                        lines.trk.push(Vec::new());
                        continue;
                    }
                    "rtept" => {
                        let r = lines.rte.len();
                        let Some(pts) = lines.rte.last_mut() else {
                            continue;
                        };
                        pts.push(line);
                        format!("rtept {} of rte {r}", pts.len())
                    }
                    "trkpt" => {
                        let t = lines.trk.len();
                        let Some(pts) = lines.trk.last_mut() else {
                            continue;
                        };
                        pts.push(line);
                        format!("trkpt {} of trk {t}", pts.len())
                    }
                    _ => continue,
                };
                let at = Place::on_line(item, Some(line));
                let attr = |key: &str| {
                    attributes
                        .iter()
                        .find(|a| a.name.local_name == key)
                        .map(|a| a.value.trim().to_owned())
                };
                let number = |key: &str| -> Result<f64, MissionError> {
                    let Some(v) = attr(key) else {
                        return Err(MissionError::Invalid {
                            at: at.clone(),
                            message: format!("no {key} attribute"),
                        });
                    };
                    v.parse().map_err(|_| MissionError::Invalid {
                        at: at.clone(),
                        message: format!("{key}=\"{v}\" is not a number"),
                    })
                };
                let (lat, lon) = (number("lat")?, number("lon")?);
                if GeoPoint::new(lat, lon).is_none() {
                    return Err(MissionError::Invalid {
                        at,
                        message: out_of_range(lat, lon),
                    });
                }
            }
            XmlEvent::EndDocument => break,
            _ => {}
        }
    }
    Ok(lines)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<gpx version="1.1" creator="test" xmlns="http://www.topografix.com/GPX/1/1">"#;

    #[test]
    fn a_route_wins_over_the_waypoints_and_carries_its_options() {
        let text = format!(
            "{HEAD}
<wpt lat=\"1\" lon=\"2\"><name>ignored</name></wpt>
<rte><name>loop</name>
<rtept lat=\"48.1\" lon=\"11.5\"><name>A</name><cmt>radius_m=2 speed_mps=0.5</cmt></rtept>
<rtept lat=\"48.1010\" lon=\"11.5\"><desc>wait here pause_s=30</desc></rtept>
</rte></gpx>"
        );
        let plan = read(&text).unwrap();
        assert_eq!(plan.source, "rte 1");
        assert_eq!(plan.name.as_deref(), Some("loop"));
        assert_eq!(plan.waypoints.len(), 2);
        assert_eq!(plan.waypoints[0].options.radius_m, Some(2.0));
        assert_eq!(plan.waypoints[0].options.speed_mps, Some(0.5));
        assert_eq!(plan.waypoints[1].options.pause_s, Some(30.0));
        assert_eq!(
            plan.waypoints[0].place.to_string(),
            "rtept 1 of rte 1 \"A\" (line 5)"
        );
        assert_eq!(plan.waypoints[1].place.line, Some(6));
    }

    #[test]
    fn a_point_out_of_range_is_named_with_its_line() {
        let text = format!(
            "{HEAD}\n<rte>\n<rtept lat=\"48.1\" lon=\"11.5\"/>\n<rtept lat=\"48.1\" \
             lon=\"191.5\"/>\n</rte></gpx>"
        );
        let e = read(&text).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("rtept 2 of rte 1 (line 5): lat 48.1, lon 191.5 is out of range"),
            "{e}"
        );
        let e = read(&format!("{HEAD}\n<wpt lat=\"north\" lon=\"1\"/></gpx>")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "wpt 1 (line 3): lat=\"north\" is not a number"
        );
    }

    #[test]
    fn broken_xml_and_ambiguous_files_are_refused() {
        let e = read(&format!(
            "{HEAD}\n<rte>\n<rtept lat=\"1\" lon=\"2\">\n</rte></gpx>"
        ))
        .unwrap_err();
        assert!(matches!(e, MissionError::Syntax { .. }), "{e}");
        assert!(e.to_string().contains("line 5"), "{e}");
        let e = read(&format!("{HEAD}<rte/><rte/></gpx>")).unwrap_err();
        assert!(e.to_string().contains("2 routes (rte)"), "{e}");
        let e = read(&format!("{HEAD}<metadata><name>x</name></metadata></gpx>")).unwrap_err();
        assert!(matches!(e, MissionError::Empty { .. }), "{e}");
    }
}
