//! `[planner]`: the local planner's rolling map and search (`nav.mode = "planner"`). Owned by
//! `scout-planner`; `docs/planner.md` explains each value.

use super::{ConfigIssue, ParamSpec};
use serde::{Deserialize, Serialize};

/// How the local planner maps and searches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerParams {
    /// Side of the square rolling map around the robot, m. The map remembers what was seen
    /// within half of it; memory is (side / cell)² bytes.
    pub map_size_m: f64,
    /// Cell side of the map and of the search, m.
    pub cell_m: f64,
    /// Side of the square window around the robot that each search covers, m (at most the
    /// map's side). Beyond it the cost-to-go is the straight distance to the goal.
    pub search_size_m: f64,
    /// Added to the robot's half width to give the inflation radius, m. Cell centres closer
    /// than that radius to an obstacle cell are forbidden to the robot's centre.
    pub inflation_margin_m: f64,
    /// Width of the soft band beyond the inflation radius, m: cells in it cost more, the
    /// more the closer to an obstacle, so paths keep to the middle of gaps.
    pub soft_band_m: f64,
    /// Extra cost per metre at the inner edge of the soft band (0 at its outer edge).
    pub soft_cost: f64,
    /// Extra cost per metre through a cell never seen (free ground costs 1 per metre).
    pub unknown_cost: f64,
    /// The carrot is the first path point at least this far along the path, m.
    pub carrot_m: f64,
    /// Path points are at most this far apart along the path, m.
    pub path_spacing_m: f64,
    /// Most cells one search may expand; bounds the cost of a plan.
    pub max_expansions: u32,
    /// How much cheaper the ground along the last plan's route is (0: not at all, 0.5: half),
    /// and how much dearer the route may have become before a new one replaces it, so that
    /// the plan keeps to one way round an obstacle until another is clearly better.
    pub route_preference: f64,
    /// Scan time between two full searches while the last plan's path stays clear, s. In
    /// between, the robot follows that path, checked against every new scan. 0 (the
    /// default) searches on every scan; 0.5 halves the planner's CPU but wedged the robot in
    /// a few more tight worlds of the benchmarks.
    pub replan_period_s: f64,
}

impl Default for PlannerParams {
    fn default() -> Self {
        Self {
            map_size_m: 20.0,
            cell_m: 0.05,
            search_size_m: 10.0,
            inflation_margin_m: 0.05,
            soft_band_m: 0.25,
            soft_cost: 3.0,
            unknown_cost: 1.0,
            carrot_m: 0.5,
            path_spacing_m: 0.15,
            max_expansions: 40_000,
            route_preference: 0.5,
            replan_period_s: 0.0,
        }
    }
}

/// The most cells a side the map may have (memory is their square, in bytes).
const MAX_CELLS_A_SIDE: f64 = 4000.0;

impl PlannerParams {
    pub(super) fn check(&self, issues: &mut Vec<ConfigIssue>) {
        let cells = self.map_size_m / self.cell_m;
        if cells.is_nan() || cells > MAX_CELLS_A_SIDE {
            issues.push(ConfigIssue::Inconsistent {
                keys: "planner.map_size_m, planner.cell_m".into(),
                message: format!(
                    "{} m / {} m = {cells:.0} cells a side, at most {MAX_CELLS_A_SIDE}",
                    self.map_size_m, self.cell_m
                ),
            });
        }
        if self.search_size_m.is_nan() || self.search_size_m > self.map_size_m {
            issues.push(ConfigIssue::Inconsistent {
                keys: "planner.search_size_m, planner.map_size_m".into(),
                message: format!(
                    "the search window ({} m) must fit in the map ({} m)",
                    self.search_size_m, self.map_size_m
                ),
            });
        }
    }

    /// These parameters if they are valid (ranges and rules), else the defaults: a planner
    /// can always be built, whatever it is handed.
    pub fn or_default(&self) -> Self {
        let mut issues = Vec::new();
        self.check(&mut issues);
        let numbers = [
            ("planner.map_size_m", self.map_size_m),
            ("planner.cell_m", self.cell_m),
            ("planner.search_size_m", self.search_size_m),
            ("planner.inflation_margin_m", self.inflation_margin_m),
            ("planner.soft_band_m", self.soft_band_m),
            ("planner.soft_cost", self.soft_cost),
            ("planner.unknown_cost", self.unknown_cost),
            ("planner.carrot_m", self.carrot_m),
            ("planner.path_spacing_m", self.path_spacing_m),
            ("planner.max_expansions", f64::from(self.max_expansions)),
            ("planner.route_preference", self.route_preference),
            ("planner.replan_period_s", self.replan_period_s),
        ];
        let in_range = numbers.iter().all(|(key, v)| {
            SPECS
                .iter()
                .find(|s| s.key == *key)
                .is_some_and(|s| *v >= s.min && *v <= s.max)
        });
        if issues.is_empty() && in_range {
            self.clone()
        } else {
            Self::default()
        }
    }
}

pub(super) const SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "planner.map_size_m",
        min: 2.0,
        max: 100.0,
        unit: "m",
        doc: "side of the rolling map around the robot",
        live: false,
    },
    ParamSpec {
        key: "planner.cell_m",
        min: 0.01,
        max: 0.5,
        unit: "m",
        doc: "cell side of the map and the search",
        live: false,
    },
    ParamSpec {
        key: "planner.search_size_m",
        min: 1.0,
        max: 100.0,
        unit: "m",
        doc: "side of the window each search covers",
        live: false,
    },
    ParamSpec {
        key: "planner.inflation_margin_m",
        min: -0.1,
        max: 0.5,
        unit: "m",
        doc: "added to the robot's half width for the inflation radius",
        live: false,
    },
    ParamSpec {
        key: "planner.soft_band_m",
        min: 0.0,
        max: 2.0,
        unit: "m",
        doc: "width of the costly band beyond the inflation",
        live: false,
    },
    ParamSpec {
        key: "planner.soft_cost",
        min: 0.0,
        max: 100.0,
        unit: "",
        doc: "extra cost per metre at the inner edge of the soft band",
        live: false,
    },
    ParamSpec {
        key: "planner.unknown_cost",
        min: 0.0,
        max: 100.0,
        unit: "",
        doc: "extra cost per metre through unseen cells",
        live: false,
    },
    ParamSpec {
        key: "planner.carrot_m",
        min: 0.05,
        max: 10.0,
        unit: "m",
        doc: "how far along the path the carrot lies",
        live: false,
    },
    ParamSpec {
        key: "planner.path_spacing_m",
        min: 0.01,
        max: 1.0,
        unit: "m",
        doc: "most distance between two path points",
        live: false,
    },
    ParamSpec {
        key: "planner.max_expansions",
        min: 1.0,
        max: 10_000_000.0,
        unit: "cells",
        doc: "most cells one search may expand",
        live: false,
    },
    ParamSpec {
        key: "planner.route_preference",
        min: 0.0,
        max: 0.9,
        unit: "",
        doc: "how much cheaper the ground along the last route is",
        live: false,
    },
    ParamSpec {
        key: "planner.replan_period_s",
        min: 0.0,
        max: 2.0,
        unit: "s",
        doc: "scan time between full searches while the path stays clear",
        live: false,
    },
];

#[cfg(test)]
mod tests {
    use super::PlannerParams;

    #[test]
    fn the_defaults_are_valid_and_bad_values_fall_back_to_them() {
        let d = PlannerParams::default();
        assert_eq!(d.or_default(), d);
        let nan = PlannerParams {
            cell_m: f64::NAN,
            ..d.clone()
        };
        assert_eq!(nan.or_default(), d);
        let too_wide = PlannerParams {
            search_size_m: 30.0,
            ..d.clone()
        };
        assert_eq!(too_wide.or_default(), d);
    }
}
