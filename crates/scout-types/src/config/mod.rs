//! The parameters of every core, with their defaults and valid ranges.
//!
//! Loading (defaults < TOML file < `SCOUT_` env < `--set`) lives in `scout-config`. What lives
//! here is the *meaning* of each key: its type (the struct field), default ([`Default`]),
//! valid range and unit ([`ParamSpec`]), and cross-field rules ([`Config::check`]). The GUI's
//! `set_param`, the config file and the command line all go through [`Config::with_param`] or
//! [`Config::check`], so a value the file would refuse is refused from the GUI too.
//!
//! Each section is in its own module and owned by the crate that uses it; keys are
//! `section.field` (e.g. `fuzzy.k_a`).

mod arbiter;
mod arm;
mod fuzzy;
mod gps;
mod laser;
mod robot;
mod safety;
mod sim;
mod telemetry;

pub use arbiter::*;
pub use arm::*;
pub use fuzzy::*;
pub use gps::*;
pub use laser::*;
pub use robot::*;
pub use safety::*;
pub use sim::*;
pub use telemetry::*;

use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The whole configuration. Every section has defaults, so an empty file is a valid config.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    pub robot: RobotParams,
    pub laser: LaserConfig,
    pub fuzzy: FuzzyParams,
    pub speed: SpeedParams,
    pub gps: GpsParams,
    pub arbiter: ArbiterParams,
    pub safety: SafetyParams,
    pub nav: NavParams,
    pub arm: ArmConfig,
    pub telemetry: TelemetryConfig,
    pub record: RecordConfig,
    pub sim: SimParams,
}

/// The valid range and meaning of one numeric key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// Dotted key, `section.field`.
    pub key: &'static str,
    /// Smallest valid value (inclusive).
    pub min: f64,
    /// Largest valid value (inclusive).
    pub max: f64,
    /// Unit, as written in `config/scout.toml` ("m", "deg", "1/mm", "" for none).
    pub unit: &'static str,
    /// One line: what it does.
    pub doc: &'static str,
    /// May be changed while running (from the GUI or Foxglove).
    pub live: bool,
}

/// Every numeric key with its range, in the order of `config/scout.toml`.
pub fn specs() -> impl Iterator<Item = &'static ParamSpec> {
    [
        robot::SPECS,
        laser::SPECS,
        fuzzy::SPECS,
        fuzzy::SPEED_SPECS,
        gps::SPECS,
        arbiter::SPECS,
        safety::SPECS,
        arm::SPECS,
        telemetry::SPECS,
        sim::SPECS,
    ]
    .into_iter()
    .flatten()
}

/// The spec of `key`, if it is a numeric key.
pub fn spec(key: &str) -> Option<&'static ParamSpec> {
    specs().find(|s| s.key == key)
}

/// One thing wrong with a configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigIssue {
    /// A number outside its valid range.
    #[error("{key} = {value} is out of range: valid is {min} to {max}{unit}")]
    OutOfRange {
        key: String,
        value: f64,
        min: f64,
        max: f64,
        unit: String,
    },
    /// A value of the wrong type, or an unknown enum variant.
    #[error("{key}: {message}")]
    Invalid { key: String, message: String },
    /// A key that no section has.
    #[error("unknown key {key}{}", suggestion.as_ref().map(|s| format!(" (did you mean {s}?)")).unwrap_or_default())]
    UnknownKey {
        key: String,
        suggestion: Option<String>,
    },
    /// A key that exists but may not be changed while running.
    #[error("{key} cannot be changed while running; edit the config file and restart")]
    NotLive { key: String },
    /// Two keys that contradict each other.
    #[error("{keys}: {message}")]
    Inconsistent { keys: String, message: String },
}

impl ConfigIssue {
    /// The key the issue is about (the first, for [`ConfigIssue::Inconsistent`]).
    pub fn key(&self) -> &str {
        match self {
            Self::OutOfRange { key, .. }
            | Self::Invalid { key, .. }
            | Self::UnknownKey { key, .. }
            | Self::NotLive { key } => key,
            Self::Inconsistent { keys, .. } => keys.split(',').next().unwrap_or(keys).trim(),
        }
    }
}

impl Config {
    /// Checks every range and cross-field rule; empty when the config is valid.
    pub fn check(&self) -> Vec<ConfigIssue> {
        let mut issues = Vec::new();
        let tree = serde_json::to_value(self).unwrap_or(Value::Null);
        for spec in specs() {
            if let Some(v) = lookup(&tree, spec.key).and_then(Value::as_f64)
                && !(v >= spec.min && v <= spec.max)
            {
                issues.push(out_of_range(spec, v));
            }
        }
        self.speed.check(&mut issues);
        self.robot.check(&mut issues);
        self.gps.check(&mut issues);
        self.arbiter.check(&mut issues);
        self.safety.check(&mut issues);
        self.telemetry.check(&mut issues);
        issues
    }

    /// A copy with `key` set to `value`, validated as the config file would be, for a change
    /// at run time (GUI, Foxglove). Only keys marked `live` may be changed.
    pub fn with_param(&self, key: &str, value: &Value) -> Result<Config, ConfigIssue> {
        let Some(spec) = spec(key) else {
            let mut tree = serde_json::to_value(self).unwrap_or(Value::Null);
            return Err(if lookup_mut(&mut tree, key).is_some() {
                ConfigIssue::NotLive {
                    key: key.to_owned(),
                }
            } else {
                ConfigIssue::UnknownKey {
                    key: key.to_owned(),
                    suggestion: suggest_key(key),
                }
            });
        };
        if !spec.live {
            return Err(ConfigIssue::NotLive {
                key: key.to_owned(),
            });
        }
        let v = value.as_f64().ok_or_else(|| ConfigIssue::Invalid {
            key: key.to_owned(),
            message: format!("expected a number, got {value}"),
        })?;
        if !(v >= spec.min && v <= spec.max) {
            return Err(out_of_range(spec, v));
        }
        let mut tree = serde_json::to_value(self).map_err(|e| invalid(key, e))?;
        let slot = lookup_mut(&mut tree, key).ok_or_else(|| ConfigIssue::UnknownKey {
            key: key.to_owned(),
            suggestion: None,
        })?;
        // Keep integers integers: a `u32` field rejects 2.0 from JSON.
        *slot = if slot.is_u64() && v.fract() == 0.0 && v >= 0.0 {
            Value::from(v as u64)
        } else if slot.is_i64() && v.fract() == 0.0 {
            Value::from(v as i64)
        } else {
            Value::from(v)
        };
        let next: Config = serde_json::from_value(tree).map_err(|e| invalid(key, e))?;
        match next.check().into_iter().next() {
            Some(issue) => Err(issue),
            None => Ok(next),
        }
    }

    /// The current value of a numeric key.
    pub fn get_param(&self, key: &str) -> Option<f64> {
        let tree = serde_json::to_value(self).ok()?;
        lookup(&tree, key).and_then(Value::as_f64)
    }
}

/// Every key of the config (numeric or not), dotted.
pub fn all_keys() -> Vec<String> {
    let mut keys = Vec::new();
    if let Ok(Value::Object(sections)) = serde_json::to_value(Config::default()) {
        for (section, fields) in sections {
            if let Value::Object(fields) = fields {
                keys.extend(fields.keys().map(|f| format!("{section}.{f}")));
            }
        }
    }
    keys
}

/// The closest known key to a misspelt one, if any is close.
pub fn suggest_key(key: &str) -> Option<String> {
    all_keys()
        .into_iter()
        .map(|k| (strsim_like(&k, key), k))
        .filter(|(d, k)| *d <= 3.max(k.len() / 4))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

/// Levenshtein distance; `scout-config` uses `strsim` for its messages, this small copy keeps
/// `scout-types` free of that dependency for `with_param`.
fn strsim_like(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let cost = usize::from(ca != *cb);
            cur[j + 1] = (prev[j] + cost).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

fn out_of_range(spec: &ParamSpec, v: f64) -> ConfigIssue {
    ConfigIssue::OutOfRange {
        key: spec.key.to_owned(),
        value: v,
        min: spec.min,
        max: spec.max,
        unit: if spec.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", spec.unit)
        },
    }
}

fn invalid(key: &str, e: impl std::fmt::Display) -> ConfigIssue {
    ConfigIssue::Invalid {
        key: key.to_owned(),
        message: e.to_string(),
    }
}

fn lookup<'a>(tree: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(tree, |v, part| v.get(part))
}

fn lookup_mut<'a>(tree: &'a mut Value, key: &str) -> Option<&'a mut Value> {
    key.split('.').try_fold(tree, |v, part| v.get_mut(part))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        assert_eq!(Config::default().check(), vec![]);
    }

    #[test]
    fn every_spec_names_an_existing_numeric_key_with_a_default_in_range() {
        let c = Config::default();
        for s in specs() {
            let v = c
                .get_param(s.key)
                .unwrap_or_else(|| panic!("{} has no numeric value", s.key));
            assert!(
                v >= s.min && v <= s.max,
                "{} default {v} outside [{}, {}]",
                s.key,
                s.min,
                s.max
            );
        }
    }

    #[test]
    fn required_keys_and_defaults() {
        let c = Config::default();
        assert_eq!(c.get_param("fuzzy.k_a"), Some(0.4));
        assert_eq!(c.get_param("fuzzy.k_b"), Some(0.02));
        assert_eq!(c.get_param("fuzzy.d_mm"), Some(1000.0));
        assert_eq!(c.get_param("fuzzy.fov_deg"), Some(180.0));
        assert_eq!(c.get_param("laser.max_range_m"), Some(4.0));
        for k in [
            "speed.street_width_m",
            "speed.dto_min_m",
            "speed.dto_max_m",
            "speed.v_max_mps",
            "speed.turn_rate_dps",
            "gps.declination_deg",
            "gps.arrival_radius_m",
        ] {
            assert!(spec(k).is_some(), "{k} has no spec");
        }
    }

    #[test]
    fn with_param_validates() {
        let c = Config::default();
        let next = c.with_param("fuzzy.k_a", &Value::from(0.5)).expect("valid");
        assert_eq!(next.fuzzy.k_a, 0.5);
        assert!(matches!(
            c.with_param("fuzzy.k_a", &Value::from(-1.0)),
            Err(ConfigIssue::OutOfRange { .. })
        ));
        assert!(matches!(
            c.with_param("fuzzy.k_a", &Value::from("x")),
            Err(ConfigIssue::Invalid { .. })
        ));
        match c.with_param("fuzy.k_a", &Value::from(0.5)) {
            Err(ConfigIssue::UnknownKey { suggestion, .. }) => {
                assert_eq!(suggestion.as_deref(), Some("fuzzy.k_a"))
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            c.with_param("telemetry.http_bind", &Value::from(1.0)),
            Err(ConfigIssue::NotLive { .. })
        ));
    }

    #[test]
    fn cross_field_rule_dto_min_below_dto_max() {
        let c = Config::default();
        let r = c.with_param("speed.dto_min_m", &Value::from(c.speed.dto_max_m + 0.5));
        assert!(
            matches!(
                r,
                Err(ConfigIssue::Inconsistent { .. }) | Err(ConfigIssue::OutOfRange { .. })
            ),
            "{r:?}"
        );
    }
}
