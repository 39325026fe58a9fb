//! Every numeric key through `Config::with_param` (the dashboard's and Foxglove's way in) and
//! `Config::check` (every loader's): a value is accepted only when it is a finite number in
//! its range, and each refusal names the key.
#![allow(clippy::unwrap_used)] // a test crate: helpers outside #[test] fns unwrap too

use proptest::prelude::*;
use proptest::sample::select;
use scout_types::config::{Config, ConfigIssue, ParamSpec, display_number, specs};
use serde_json::{Value, json};

fn in_range(spec: &ParamSpec, v: f64) -> bool {
    v >= spec.min && v <= spec.max
}

/// Whether `key` holds a whole number, which refuses a fraction by its type.
fn is_integer(key: &str) -> bool {
    let tree = serde_json::to_value(Config::default()).unwrap();
    key.split('.')
        .try_fold(&tree, |v, p| v.get(p))
        .is_some_and(Value::is_u64)
}

/// What `with_param` must answer for `value` at `spec.key`: `Ok(())` for an accepted value
/// (or one that only contradicts another key's default), else the refusal.
fn check_with_param(spec: &ParamSpec, value: f64) -> Result<(), String> {
    let c = Config::default();
    let r = c.with_param(spec.key, &json!(value));
    let valid = value.is_finite()
        && in_range(spec, value)
        && !(is_integer(spec.key) && value.fract() != 0.0);
    match (&r, spec.live, valid) {
        (Err(ConfigIssue::NotLive { key }), false, _) if key == spec.key => Ok(()),
        (Ok(next), true, true) if next.get_param(spec.key) == Some(value) => Ok(()),
        (Err(ConfigIssue::Inconsistent { keys, .. }), true, true) if keys.contains(spec.key) => {
            Ok(())
        }
        (Err(e @ (ConfigIssue::OutOfRange { .. } | ConfigIssue::Invalid { .. })), true, false)
            if e.key() == spec.key && e.to_string().contains(spec.key) =>
        {
            Ok(())
        }
        _ => Err(format!(
            "{} = {} (live: {}, valid: {valid}): {r:?}",
            spec.key,
            display_number(value),
            spec.live
        )),
    }
}

fn all_specs() -> Vec<&'static ParamSpec> {
    specs().collect()
}

#[test]
fn with_param_refuses_non_finite_and_just_outside_and_accepts_the_edges() {
    for spec in specs() {
        let (below, above) = if is_integer(spec.key) {
            (spec.min - 1.0, spec.max + 1.0)
        } else {
            (spec.min.next_down(), spec.max.next_up())
        };
        for v in [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            below,
            above,
            spec.min,
            spec.max,
        ] {
            check_with_param(spec, v).unwrap();
        }
    }
}

#[test]
fn a_non_finite_number_from_json_is_refused_by_name() {
    // JSON has no NaN or infinity: a browser's JSON.stringify(NaN) and Foxglove's NaN both
    // arrive as null.
    let r = Config::default().with_param("robot.max_turn_rate_dps", &json!(f64::NAN));
    let e = r.unwrap_err().to_string();
    assert!(e.contains("robot.max_turn_rate_dps"), "{e}");
    assert!(e.contains("null"), "{e}");
}

/// Writes one typed field, as no loader could write a non-finite number.
type Setter = fn(&mut Config, f64);

#[test]
fn check_refuses_non_finite_values_in_the_typed_fields() {
    let cases: [(&str, Setter); 6] = [
        ("robot.length_m", |c, v| c.robot.length_m = v),
        ("robot.max_turn_rate_dps", |c, v| {
            c.robot.max_turn_rate_dps = v
        }),
        ("arm.connect_timeout_s", |c, v| c.arm.connect_timeout_s = v),
        ("arm.backoff_initial_s", |c, v| c.arm.backoff_initial_s = v),
        ("gps.max_fix_age_s", |c, v| c.gps.max_fix_age_s = v),
        ("sim.gps_rate_hz", |c, v| c.sim.gps_rate_hz = v),
    ];
    for (key, set) in cases {
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut c = Config::default();
            set(&mut c, v);
            let issues = c.check();
            let [ConfigIssue::OutOfRange { key: k, .. }] = issues.as_slice() else {
                panic!("{key} = {v}: {issues:?}");
            };
            assert_eq!(k, key);
            let m = issues[0].to_string();
            assert!(m.contains(&format!("{key} = {}", display_number(v))), "{m}");
            assert!(m.contains("valid is"), "{m}");
        }
    }
}

#[test]
fn non_finite_messages_say_so_in_toml_spelling() {
    let mut c = Config::default();
    c.robot.length_m = f64::NAN;
    assert_eq!(
        c.check()[0].to_string(),
        "robot.length_m = nan is not a finite number: valid is 0.05 to 5 m"
    );
    c.robot.length_m = f64::NEG_INFINITY;
    assert_eq!(
        c.check()[0].to_string(),
        "robot.length_m = -inf is not a finite number: valid is 0.05 to 5 m"
    );
    c.robot.length_m = 1e308;
    assert_eq!(
        c.check()[0].to_string(),
        "robot.length_m = 1e308 is out of range: valid is 0.05 to 5 m"
    );
}

/// A key, and a value that is often non-finite, often in its range and often just beside it.
fn spec_and_value() -> impl Strategy<Value = (&'static ParamSpec, f64)> {
    select(all_specs()).prop_flat_map(|s| {
        let span = (s.max - s.min).max(1.0);
        let value = prop_oneof![
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            any::<f64>(),
            s.min..=s.max,
            (s.min - span)..(s.max + span),
            ((s.min - span) as i64..(s.max + span) as i64).prop_map(|i| i as f64),
        ];
        (Just(s), value)
    })
}

proptest! {
    #[test]
    fn with_param_accepts_exactly_the_finite_values_in_range((spec, v) in spec_and_value()) {
        if let Err(e) = check_with_param(spec, v) {
            prop_assert!(false, "{}", e);
        }
    }
}

#[test]
fn every_number_in_the_config_has_a_spec() {
    // A number without a spec would escape the range check.
    let tree = serde_json::to_value(Config::default()).unwrap();
    for (section, fields) in tree.as_object().unwrap() {
        for (field, v) in fields.as_object().into_iter().flatten() {
            let key = format!("{section}.{field}");
            if v.is_number() {
                assert!(
                    scout_types::config::spec(&key).is_some(),
                    "{key} has no spec"
                );
            }
        }
    }
}
