//! The planner's parameters, their defaults and their valid ranges.

use crate::PlannerError;
use serde::{Deserialize, Serialize};

/// How the local planner maps and searches. Every field has a default that suits the BARN
/// worlds and the default robot; `docs/planner.md` says where each comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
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
    pub max_expansions: usize,
}

impl Default for PlannerParams {
    fn default() -> Self {
        Self {
            map_size_m: 20.0,
            cell_m: 0.05,
            search_size_m: 10.0,
            inflation_margin_m: 0.0,
            soft_band_m: 0.25,
            soft_cost: 3.0,
            unknown_cost: 1.0,
            carrot_m: 0.8,
            path_spacing_m: 0.15,
            max_expansions: 40_000,
        }
    }
}

/// Valid ranges: (key, low, high), inclusive.
const RANGES: [(&str, f64, f64); 9] = [
    ("map_size_m", 2.0, 100.0),
    ("cell_m", 0.01, 0.5),
    ("search_size_m", 1.0, 100.0),
    ("inflation_margin_m", -0.1, 0.5),
    ("soft_band_m", 0.0, 2.0),
    ("soft_cost", 0.0, 100.0),
    ("unknown_cost", 0.0, 100.0),
    ("carrot_m", 0.05, 10.0),
    ("path_spacing_m", 0.01, 1.0),
];

impl PlannerParams {
    fn values(&self) -> [f64; 9] {
        [
            self.map_size_m,
            self.cell_m,
            self.search_size_m,
            self.inflation_margin_m,
            self.soft_band_m,
            self.soft_cost,
            self.unknown_cost,
            self.carrot_m,
            self.path_spacing_m,
        ]
    }

    /// Checks every value against its range, and that the map holds at most 4000 cells a
    /// side and the search window fits in the map.
    pub fn check(&self) -> Result<(), PlannerError> {
        for ((key, low, high), value) in RANGES.iter().zip(self.values()) {
            if !(value >= *low && value <= *high) {
                return Err(PlannerError::OutOfRange {
                    key,
                    value,
                    low: *low,
                    high: *high,
                });
            }
        }
        if self.map_size_m / self.cell_m > 4000.0 {
            return Err(PlannerError::Inconsistent(format!(
                "map_size_m / cell_m = {:.0} cells a side, at most 4000",
                self.map_size_m / self.cell_m
            )));
        }
        if self.search_size_m > self.map_size_m {
            return Err(PlannerError::Inconsistent(format!(
                "search window {} m is larger than the map ({} m)",
                self.search_size_m, self.map_size_m
            )));
        }
        if self.max_expansions == 0 {
            return Err(PlannerError::Inconsistent(
                "max_expansions must be at least 1".into(),
            ));
        }
        Ok(())
    }

    /// These parameters, or the defaults where they do not [`check`](Self::check), so that a
    /// planner can always be built.
    pub fn or_default(&self) -> Self {
        if self.check().is_ok() {
            self.clone()
        } else {
            Self::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_check() {
        assert_eq!(PlannerParams::default().check(), Ok(()));
    }

    #[test]
    fn bad_values_are_named() {
        let p = PlannerParams {
            cell_m: f64::NAN,
            ..PlannerParams::default()
        };
        let err = p.check().unwrap_err().to_string();
        assert!(err.contains("cell_m"), "{err}");
        assert_eq!(p.or_default(), PlannerParams::default());
        let p = PlannerParams {
            search_size_m: 30.0,
            ..PlannerParams::default()
        };
        assert!(
            p.check()
                .unwrap_err()
                .to_string()
                .contains("larger than the map")
        );
    }
}
