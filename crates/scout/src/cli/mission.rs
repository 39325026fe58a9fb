//! `--mission FILE` of `scout run` and `scout sim`: the file read and handed to
//! [`scout_mission::parse`], and the first leg checked against `mission.max_leg_m`.

use anyhow::Context;
use scout_mission::{Format, MissionPlan};
use scout_types::config::Config;
use scout_types::{GeoPoint, Mission};
use std::path::Path;

/// Reads and validates the mission file at `path` (its format from the name, else the
/// content), with the config's arrival radius for the waypoints that set none.
pub fn load(path: &Path, config: &Config) -> anyhow::Result<MissionPlan> {
    let len = std::fs::metadata(path)
        .with_context(|| format!("mission file {}", path.display()))?
        .len();
    if len > scout_mission::MAX_FILE_BYTES as u64 {
        anyhow::bail!(
            "mission file {}: {len} bytes, at most {} are read",
            path.display(),
            scout_mission::MAX_FILE_BYTES
        );
    }
    let bytes = std::fs::read(path).with_context(|| format!("mission file {}", path.display()))?;
    let format = Format::guess(&path.to_string_lossy(), &bytes);
    scout_mission::parse(&bytes, format, config.gps.arrival_radius_m)
        .with_context(|| format!("mission file {}", path.display()))
}

/// One line about the mission, for the start of a run.
pub fn describe(plan: &MissionPlan, path: &Path) -> String {
    format!(
        "mission {}{}: {} waypoint(s) from {} {}, {:.1} m from the first to the last",
        path.display(),
        plan.name
            .as_deref()
            .map(|n| format!(" \"{n}\""))
            .unwrap_or_default(),
        plan.waypoints.len(),
        plan.format,
        plan.source,
        plan.length_m()
    )
}

/// The mission as the stack takes it.
pub fn mission(plan: &MissionPlan) -> Mission {
    Mission {
        waypoints: plan.points(),
        options: plan.options(),
        revision: 0,
    }
}

/// `Err` with the reason when the first waypoint is farther than `mission.max_leg_m` from
/// `position` (a coordinate typo, a file for another field).
pub fn check_first_leg(
    plan: &MissionPlan,
    position: GeoPoint,
    config: &Config,
) -> Result<f64, String> {
    let d = plan.first_leg_m(position).unwrap_or(0.0);
    let max = config.mission.max_leg_m;
    if d > max {
        let first = &plan.waypoints[0];
        return Err(format!(
            "the first waypoint, {}, is {d:.0} m from the robot, farther than \
             mission.max_leg_m ({max} m): check the file, or pass --yes to fly it anyway",
            first.place
        ));
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_far_first_waypoint_is_refused_with_its_distance() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.toml");
        std::fs::write(
            &path,
            "[[waypoint]]\nlat = 48.0\nlon = 11.0\nname = \"gate\"\n",
        )
        .unwrap();
        let config = Config::default();
        let plan = load(&path, &config).unwrap();
        assert!(describe(&plan, &path).contains("1 waypoint(s) from TOML"));
        let near = scout_gps::geodesy::offset(plan.points()[0], 0.0, -500.0);
        assert!((check_first_leg(&plan, near, &config).unwrap() - 500.0).abs() < 0.5);
        let far = scout_gps::geodesy::offset(plan.points()[0], 0.0, -1500.0);
        let e = check_first_leg(&plan, far, &config).unwrap_err();
        assert!(
            e.contains("waypoint 1 \"gate\" (line 1)") && e.contains("--yes"),
            "{e}"
        );
        std::fs::write(&path, "[[waypoint]]\nlat = 98.0\nlon = 11.0\n").unwrap();
        let e = format!("{:#}", load(&path, &config).unwrap_err());
        assert!(e.contains("m.toml: waypoint 1 (line 1): lat 98"), "{e}");
    }
}
