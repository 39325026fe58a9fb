//! The cross-field rules of `Config::check`: each refuses its contradiction with a message
//! naming both keys and both values, and accepts the defaults and the edge it allows.
#![allow(clippy::unwrap_used)] // a test crate: helpers outside #[test] fns unwrap too

use scout_types::config::{Config, ConfigIssue};
use serde_json::json;

/// The one issue of `c`, which must be an inconsistency between `keys`, and its message.
fn inconsistent(c: &Config, keys: &str) -> String {
    let issues = c.check();
    match issues.as_slice() {
        [issue @ ConfigIssue::Inconsistent { keys: k, .. }] if k == keys => issue.to_string(),
        other => panic!("expected one inconsistency of {keys}, got {other:?}"),
    }
}

fn assert_says(message: &str, parts: &[&str]) {
    for p in parts {
        assert!(message.contains(p), "{message:?} does not say {p:?}");
    }
}

#[test]
fn backoff_initial_must_not_exceed_backoff_max() {
    for section in ["arm", "laser"] {
        let mut c = Config::default();
        let (initial, max) = match section {
            "arm" => (&mut c.arm.backoff_initial_s, &mut c.arm.backoff_max_s),
            _ => (&mut c.laser.backoff_initial_s, &mut c.laser.backoff_max_s),
        };
        // Accepted today at 60 and 0.01: the doubling would shrink the delay instead.
        *initial = 60.0;
        *max = 0.01;
        let m = inconsistent(
            &c,
            &format!("{section}.backoff_initial_s, {section}.backoff_max_s"),
        );
        assert_says(&m, &["backoff_initial_s (60 s)", "backoff_max_s (0.01 s)"]);

        let mut c = Config::default();
        match section {
            "arm" => c.arm.backoff_initial_s = c.arm.backoff_max_s,
            _ => c.laser.backoff_initial_s = c.laser.backoff_max_s,
        }
        assert_eq!(
            c.check(),
            vec![],
            "{section}: equal delays are a constant backoff"
        );
    }
}

#[test]
fn drive_repeat_must_be_below_the_watchdog_ttl() {
    let mut c = Config::default();
    c.arm.drive_ttl_ms = 100;
    c.arm.drive_repeat_ms = 100;
    let m = inconsistent(&c, "arm.drive_repeat_ms, arm.drive_ttl_ms");
    assert_says(&m, &["drive_repeat_ms (100 ms)", "drive_ttl_ms (100 ms)"]);
    c.arm.drive_repeat_ms = 99;
    assert_eq!(c.check(), vec![]);
}

#[test]
fn dto_min_must_be_below_dto_max() {
    let c = Config::default();
    let mut bad = c.clone();
    bad.speed.dto_min_m = 2.0;
    bad.speed.dto_max_m = 2.0;
    let m = inconsistent(&bad, "speed.dto_min_m, speed.dto_max_m");
    assert_says(&m, &["dto_min_m (2)", "dto_max_m (2)"]);
    // Live keys: the dashboard meets the same rule.
    let r = c.with_param("speed.dto_min_m", &json!(c.speed.dto_max_m));
    assert!(matches!(r, Err(ConfigIssue::Inconsistent { .. })), "{r:?}");
    let r = c.with_param("speed.dto_max_m", &json!(c.speed.dto_min_m));
    assert!(matches!(r, Err(ConfigIssue::Inconsistent { .. })), "{r:?}");
}

#[test]
fn leave_avoid_must_not_exceed_enter_avoid() {
    // The handover enters avoidance above enter_avoid_deg and leaves it below leave_avoid_deg:
    // the other way round there is no hysteresis band but a gap.
    let c = Config::default();
    let mut bad = c.clone();
    bad.safety.leave_avoid_deg = 20.0;
    bad.safety.enter_avoid_deg = 10.0;
    let m = inconsistent(&bad, "safety.leave_avoid_deg, safety.enter_avoid_deg");
    assert_says(&m, &["leave_avoid_deg (20)", "enter_avoid_deg (10)"]);
    let r = c.with_param(
        "safety.leave_avoid_deg",
        &json!(c.safety.enter_avoid_deg + 1.0),
    );
    assert!(matches!(r, Err(ConfigIssue::Inconsistent { .. })), "{r:?}");
    assert!(
        c.with_param("safety.leave_avoid_deg", &json!(c.safety.enter_avoid_deg))
            .is_ok(),
        "equal thresholds are allowed"
    );
}

#[test]
fn track_must_fit_the_robot() {
    let mut c = Config::default();
    c.robot.width_m = 0.4;
    c.robot.track_m = 0.7;
    let m = inconsistent(&c, "robot.track_m, robot.width_m");
    assert_says(&m, &["0.7 m", "0.4 m"]);
}

#[test]
fn a_value_out_of_range_is_not_reported_again_by_its_rules() {
    let mut c = Config::default();
    c.arm.backoff_initial_s = f64::INFINITY;
    c.speed.dto_min_m = f64::NAN;
    let issues = c.check();
    let keys: Vec<&str> = issues.iter().map(ConfigIssue::key).collect();
    assert_eq!(keys, ["speed.dto_min_m", "arm.backoff_initial_s"]);
}
