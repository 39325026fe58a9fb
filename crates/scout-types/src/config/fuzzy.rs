//! `[fuzzy]` and `[speed]`: the fuzzy free-space navigator and the virtual street.
//! Owned by `scout-fuzzy`.

use super::{ConfigIssue, ParamSpec};
use serde::{Deserialize, Serialize};

/// How beams are weighted in the defuzzification sums.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeamWeighting {
    /// Every beam counts once (the seed).
    #[default]
    Uniform,
    /// Each beam weighted by cos φ, so the side beams count less.
    Cosine,
}

/// `[fuzzy]`: predicates A ("in driving direction") and B ("is free").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FuzzyParams {
    /// μA(φ) = 1 − k_a·φ² (φ in rad).
    pub k_a: f64,
    /// μB(x) = atan(k_b·(x − d))/π + 0.5 (x in mm), per mm.
    pub k_b: f64,
    /// Distance at which μB = 0.5, mm.
    pub d_mm: f64,
    /// Field of view used, degrees (centred ahead).
    pub fov_deg: f64,
    pub weighting: BeamWeighting,
}

impl Default for FuzzyParams {
    fn default() -> Self {
        Self {
            k_a: 0.4,
            k_b: 0.02,
            d_mm: 1000.0,
            fov_deg: 180.0,
            weighting: BeamWeighting::Uniform,
        }
    }
}

/// `[speed]`: the virtual street.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeedParams {
    /// Width b of the virtual street (robot width plus margin), m.
    pub street_width_m: f64,
    /// Below this distance to obstacle the robot stops and rotates in place, m.
    pub dto_min_m: f64,
    /// From this distance on, full speed, m.
    pub dto_max_m: f64,
    /// Top forward speed, m/s.
    pub v_max_mps: f64,
    /// Turn rate when rotating in place, deg/s.
    pub turn_rate_dps: f64,
}

impl Default for SpeedParams {
    fn default() -> Self {
        Self {
            street_width_m: 0.6,
            dto_min_m: 0.5,
            dto_max_m: 2.0,
            v_max_mps: 0.5,
            turn_rate_dps: 45.0,
        }
    }
}

impl SpeedParams {
    pub(super) fn check(&self, issues: &mut Vec<ConfigIssue>) {
        if self.dto_min_m >= self.dto_max_m {
            issues.push(ConfigIssue::Inconsistent {
                keys: "speed.dto_min_m, speed.dto_max_m".into(),
                message: format!(
                    "dto_min_m ({}) must be below dto_max_m ({})",
                    self.dto_min_m, self.dto_max_m
                ),
            });
        }
    }
}

pub(super) const SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "fuzzy.k_a",
        min: 0.0,
        max: 4.0,
        unit: "1/rad²",
        doc: "μA = 1 − k_a·φ²: how strongly the current direction is preferred",
        live: true,
    },
    ParamSpec {
        key: "fuzzy.k_b",
        min: 0.0001,
        max: 1.0,
        unit: "1/mm",
        doc: "μB slope: how sharply 'free' changes around d_mm",
        live: true,
    },
    ParamSpec {
        key: "fuzzy.d_mm",
        min: 0.0,
        max: 10000.0,
        unit: "mm",
        doc: "range at which a beam is half free",
        live: true,
    },
    ParamSpec {
        key: "fuzzy.fov_deg",
        min: 10.0,
        max: 270.0,
        unit: "deg",
        doc: "field of view used by the navigator, centred ahead",
        live: true,
    },
];

pub(super) const SPEED_SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "speed.street_width_m",
        min: 0.05,
        max: 5.0,
        unit: "m",
        doc: "width of the virtual street (robot width + margin)",
        live: true,
    },
    ParamSpec {
        key: "speed.dto_min_m",
        min: 0.0,
        max: 10.0,
        unit: "m",
        doc: "stop and rotate below this distance to obstacle",
        live: true,
    },
    ParamSpec {
        key: "speed.dto_max_m",
        min: 0.01,
        max: 20.0,
        unit: "m",
        doc: "full speed from this distance to obstacle",
        live: true,
    },
    ParamSpec {
        key: "speed.v_max_mps",
        min: 0.0,
        max: 5.0,
        unit: "m/s",
        doc: "top forward speed",
        live: true,
    },
    ParamSpec {
        key: "speed.turn_rate_dps",
        min: 1.0,
        max: 360.0,
        unit: "deg/s",
        doc: "turn rate when rotating in place",
        live: true,
    },
];
