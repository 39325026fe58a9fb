//! `scout nav goal --from LAT,LON --to LAT,LON --heading DEG`: bearing, distance and the goal
//! direction in the robot frame, computed by `scout_gps::goal` (the navigator's geodesy and
//! angle conventions). This module only parses arguments and prints.

use scout_types::GeoPoint;
use scout_types::config::Config;
use std::process::ExitCode;
use tokio_util::sync::CancellationToken;

/// Bearing, distance and goal direction from one position to another.
///
/// Prints one JSON object: {"bearing_deg":…, "distance_m":…, "relative_deg":…}.
/// bearing_deg: initial bearing, clockwise from true north, [0, 360). distance_m: along the
/// WGS84 geodesic (or the local east-north plane with --set gps.geodesy=plane).
/// relative_deg: the goal direction in the robot frame, counter-clockwise positive (a goal to
/// the right is negative), (−180, 180], for the magnetic compass reading --heading with
/// gps.declination_deg (east positive) and gps.mount_offset_deg added.
/// Negative coordinates: --from=-33.86,151.21 or --from -33.86,151.21.
#[derive(Debug, Clone, clap::Args)]
pub struct GoalArgs {
    /// Current position, decimal degrees
    #[arg(long, value_name = "LAT,LON", value_parser = scout_gps::check::parse_point, allow_hyphen_values = true)]
    pub from: GeoPoint,
    /// Goal position, decimal degrees
    #[arg(long, value_name = "LAT,LON", value_parser = scout_gps::check::parse_point, allow_hyphen_values = true)]
    pub to: GeoPoint,
    /// Compass heading, degrees clockwise from magnetic north
    #[arg(long, value_name = "DEG", value_parser = parse_heading, allow_hyphen_values = true)]
    pub heading: f64,
}

fn parse_heading(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("{s:?} is not a heading in degrees")),
    }
}

pub async fn run(
    cmd: GoalArgs,
    config: Config,
    _token: CancellationToken,
) -> anyhow::Result<ExitCode> {
    let report = scout_gps::goal(cmd.from, cmd.to, cmd.heading, &config);
    println!("{}", serde_json::to_string(&report)?);
    Ok(ExitCode::SUCCESS)
}
