//! The estimator on synthetic drives with known answers.

mod common;

use common::{Errors, HOME, Rover, fix_at, params, with_bias};

use scout_gps::geodesy::offset;
use scout_pose::{Estimator, Outcome, PoseError};
use scout_types::Stamp;
use scout_types::pose::InputState;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_6};
use std::time::Duration;

/// Starts an estimator on the rover standing still for 2 s.
fn started(rover: &mut Rover) -> Estimator {
    let mut est = Estimator::new(params());
    let mut errors = Errors::default();
    rover.drive(&mut est, 2.0, |_| (0.0, 0.0), &mut errors);
    assert!(est.started());
    est
}

#[test]
fn a_straight_drive_is_tracked() {
    let mut rover = Rover::new(1, FRAC_PI_6);
    let mut est = started(&mut rover);
    let mut errors = Errors::default();
    rover.drive(&mut est, 40.0, |_| (0.5, 0.0), &mut errors);
    let e = est.estimate(rover.stamp()).expect("started");
    let err = rover.position_error(&e);
    assert!(err < 0.4, "final position error {err} m");
    assert!(rover.x.hypot(rover.y) > 19.0, "the rover drove 20 m");
    // The compass offset is learned from the track over the first metres; after that the
    // heading holds.
    let heading_tail = &errors.heading_deg[errors.heading_deg.len() / 2..];
    assert!(
        common::p95(heading_tail) < 2.5,
        "heading p95 {}",
        common::p95(heading_tail)
    );
    // The fixes are white noise of 0.5 m; the estimate is better than any one of them.
    let tail = &errors.position_m[errors.position_m.len() / 2..];
    assert!(common::rms(tail) < 0.35, "rms {}", common::rms(tail));
    assert!((e.velocity_mps[0].hypot(e.velocity_mps[1]) - 0.5).abs() < 0.05);
    assert_eq!(e.inputs.gps, InputState::Used);
}

#[test]
fn a_circle_is_tracked() {
    let mut rover = Rover::new(2, 0.0);
    let mut est = started(&mut rover);
    let mut errors = Errors::default();
    // 0.4 m/s at 0.2 rad/s: a circle of 2 m radius every 31 s.
    rover.drive(&mut est, 63.0, |_| (0.4, 0.2), &mut errors);
    let e = est.estimate(rover.stamp()).expect("started");
    let err = rover.position_error(&e);
    assert!(err < 0.5, "final position error {err} m");
    assert!(
        errors.p95_heading() < 4.0,
        "heading p95 {}",
        errors.p95_heading()
    );
    assert!((e.yaw_rate_rps - 0.2).abs() < 0.03, "{}", e.yaw_rate_rps);
}

/// Straight legs and turns both ways, so that speed, turn rate and current all vary.
fn zigzag(t: f64) -> (f64, f64) {
    match (t / 6.0) as u64 % 4 {
        0 | 2 => (0.5, 0.0),
        1 => (0.3, 0.5),
        _ => (0.3, -0.5),
    }
}

/// The forward slip learned over 60 s of a zigzag whose fixes wander by a metre (multipath),
/// with and without the receiver's speed over ground.
fn slip_under_multipath(speed: Option<f64>) -> Option<f64> {
    let mut rover = Rover::new(5, 0.0);
    rover.speed_slip = 0.9;
    rover.gps_bias_sd_m = 1.0;
    rover.gps_bias_tau_s = 60.0;
    rover.gps_speed_sd = speed;
    let mut p = with_bias();
    p.pose.gps_speed_noise_mps = 0.1;
    let mut est = Estimator::new(p);
    let mut errors = Errors::default();
    rover.drive(&mut est, 60.0, zigzag, &mut errors);
    est.estimate(rover.stamp()).map(|e| e.learned.speed_slip)
}

#[test]
fn the_receivers_speed_teaches_the_forward_slip_that_multipath_hides() {
    let with = slip_under_multipath(Some(0.05)).expect("started");
    let without = slip_under_multipath(None).expect("started");
    assert!((with - 0.9).abs() < 0.02, "with the speed: {with}");
    assert!(
        (with - 0.9).abs() < (without - 0.9).abs(),
        "with {with}, without {without}"
    );
}

#[test]
fn the_slip_factors_are_learned() {
    let mut rover = Rover::new(3, 0.0);
    rover.speed_slip = 0.85;
    rover.turn_slip = 0.65;
    let mut est = started(&mut rover);
    let mut errors = Errors::default();
    rover.drive(&mut est, 180.0, zigzag, &mut errors);
    let e = est.estimate(rover.stamp()).expect("started");
    assert!(
        (e.learned.speed_slip - 0.85).abs() < 0.04,
        "speed slip {}",
        e.learned.speed_slip
    );
    assert!(
        (e.learned.turn_slip - 0.65).abs() < 0.05,
        "turn slip {}",
        e.learned.turn_slip
    );
}

#[test]
fn a_current_dependent_compass_bias_is_learned() {
    let mut rover = Rover::new(4, 0.0);
    rover.bias_deg = 4.0;
    rover.per_amp_deg = 3.0;
    let mut est = started(&mut rover);
    let mut errors = Errors::default();
    rover.drive(&mut est, 240.0, zigzag, &mut errors);
    let e = est.estimate(rover.stamp()).expect("started");
    assert!(
        (e.learned.compass_per_amp_deg - 3.0).abs() < 0.8,
        "per amp {}",
        e.learned.compass_per_amp_deg
    );
    assert!(
        (e.learned.compass_offset_deg - 4.0).abs() < 2.0,
        "offset {}",
        e.learned.compass_offset_deg
    );
    // Once learned, the heading is better than the raw compass, which is off by 4° + 3°/A
    // (5.5° to 8.5° while driving).
    let tail = &errors.heading_deg[errors.heading_deg.len() / 2..];
    assert!(common::p95(tail) < 3.0, "heading p95 {}", common::p95(tail));
}

#[test]
fn an_outage_grows_the_covariance_and_dead_reckoning_goes_on() {
    let mut rover = Rover::new(5, FRAC_PI_2);
    let mut est = started(&mut rover);
    let mut errors = Errors::default();
    rover.drive(&mut est, 60.0, zigzag, &mut errors);
    let before = est.estimate(rover.stamp()).expect("started");
    let start = (rover.x, rover.y);
    rover.gps_on = false;
    let mut sizes = Vec::new();
    let gentle = |t: f64| (0.5, 0.1 * (t / 5.0).sin());
    for _ in 0..6 {
        rover.drive(&mut est, 5.0, gentle, &mut errors);
        sizes.push(
            est.estimate(rover.stamp())
                .expect("started")
                .ellipse
                .semi_major_m,
        );
    }
    let after = est.estimate(rover.stamp()).expect("started");
    // It grows (a compass reading may shrink it a little in a turn, through the correlation
    // of heading and position, but never back to where it was).
    assert!(
        sizes.iter().all(|s| *s > before.ellipse.semi_major_m) && sizes[5] > 1.5 * sizes[0],
        "the ellipse grows: {} then {sizes:?}",
        before.ellipse.semi_major_m
    );
    assert!(after.ellipse.semi_major_m > 1.8 * before.ellipse.semi_major_m);
    assert_eq!(after.inputs.gps, InputState::Stale);
    // It drove about 15 m in the outage and the estimate followed it.
    let moved = (rover.x - start.0).hypot(rover.y - start.1);
    assert!(moved > 12.0, "{moved}");
    let err = rover.position_error(&after);
    assert!(err < 1.5, "position error after 30 s without GPS {err} m");
    // The ellipse is honest: the error is inside it.
    assert!(
        err < after.ellipse.semi_major_m,
        "{err} vs {:?}",
        after.ellipse
    );
    // Back from the outage, the fixes pull it in again.
    rover.gps_on = true;
    rover.drive(&mut est, 10.0, zigzag, &mut errors);
    let back = est.estimate(rover.stamp()).expect("started");
    assert!(back.ellipse.semi_major_m < after.ellipse.semi_major_m / 2.0);
}

#[test]
fn a_jump_is_gated_and_a_lasting_one_is_taken_after_the_reset_time() {
    let mut rover = Rover::new(6, 0.0);
    let mut est = started(&mut rover);
    let mut errors = Errors::default();
    rover.drive(&mut est, 10.0, |_| (0.0, 0.0), &mut errors);
    let before = est.estimate(rover.stamp()).expect("started");
    // One fix 20 m north: gated, the state does not move.
    let t = rover.stamp();
    let jump = fix_at(offset(HOME, rover.x, rover.y + 20.0), t);
    assert_eq!(est.fix(&jump), Ok(Outcome::Gated));
    let after = est.estimate(t).expect("started");
    assert_eq!(after.east_north_m, before.east_north_m);
    assert_eq!(after.position_cov_m2, before.position_cov_m2);
    assert_eq!(after.counters.gps_gated, 1);
    assert_eq!(after.inputs.gps, InputState::Gated);
    // The receiver keeps reporting 20 m north for longer than pose.gate_reset_s: the estimate
    // had drifted, not the receiver, and the next fix resets the position.
    let mut resets = 0;
    for k in 1..=30 {
        let s = t + Duration::from_millis(200 * k);
        let r = est.fix(&fix_at(offset(HOME, rover.x, rover.y + 20.0), s));
        if r == Ok(Outcome::Reset) {
            resets += 1;
        }
    }
    let e = est.estimate(t + Duration::from_secs(6)).expect("started");
    assert_eq!(resets, 1, "{:?}", e.counters);
    let (_, y) = rover.local(&e);
    assert!(
        (e.east_north_m[1] - (y + 20.0)).abs() < 0.5,
        "{:?}",
        e.east_north_m
    );
    assert_eq!(e.counters.resets, 1);
}

#[test]
fn a_late_fix_gives_the_estimate_of_the_same_fix_on_time() {
    let mut rover = Rover::new(7, 0.3);
    let mut on_time = started(&mut rover);
    let mut errors = Errors::default();
    rover.drive(&mut on_time, 10.0, zigzag, &mut errors);
    let mut late = on_time.clone();
    // Three inputs: a command, the fix, a compass reading, 40 ms apart.
    let cmd = rover.command(0.4, 0.2);
    rover.step(0.4, 0.2, 0.04);
    let fix = rover.fix();
    rover.step(0.4, 0.2, 0.04);
    let sensors = rover.sensors(0.4, 0.2);
    on_time.drive(&cmd).expect("valid");
    on_time.fix(&fix).expect("valid");
    on_time.sensors(&sensors).expect("valid");
    late.drive(&cmd).expect("valid");
    late.sensors(&sensors).expect("valid");
    late.fix(&fix).expect("valid");
    let now = rover.stamp() + Duration::from_millis(30);
    assert_eq!(on_time.estimate(now), late.estimate(now));
}

#[test]
fn inputs_beyond_the_history_are_refused_and_counted() {
    let mut rover = Rover::new(8, 0.0);
    let mut est = started(&mut rover);
    let mut errors = Errors::default();
    rover.drive(&mut est, 5.0, |_| (0.3, 0.0), &mut errors);
    let old = rover.stamp() - Duration::from_secs(4);
    let r = est.fix(&fix_at(HOME, old));
    assert!(
        matches!(r, Err(PoseError::TooLate { input: "gps", .. })),
        "{r:?}"
    );
    let msg = r.err().map(|e| e.to_string()).unwrap_or_default();
    assert!(msg.contains("pose.history_s"), "{msg}");
    let mut untrusted = fix_at(HOME, rover.stamp());
    untrusted.trusted = false;
    untrusted.distrust = Some("hdop 9.9 above 2.5".into());
    let r = est.fix(&untrusted);
    assert!(matches!(r, Err(PoseError::Untrusted { .. })), "{r:?}");
    let mut s = rover.sensors(0.0, 0.0);
    s.currents.motors.0 = f64::NAN;
    let r = est.sensors(&s);
    assert!(
        matches!(
            r,
            Err(PoseError::Invalid {
                field: "motor current",
                ..
            })
        ),
        "{r:?}"
    );
    let c = est.counters();
    assert_eq!((c.too_late, c.refused), (1, 2));
    assert!(est.history_len() <= scout_pose::history::MAX_ENTRIES);
}

#[test]
fn staleness_has_a_deadline() {
    let mut rover = Rover::new(9, 0.0);
    let mut est = started(&mut rover);
    let last = rover.stamp();
    let deadline = est.next_deadline().expect("inputs came");
    // The drive command (the board's watchdog, 250 ms) goes stale first.
    assert!(deadline > last && deadline < last + Duration::from_millis(400));
    assert_eq!(
        est.estimate(last).map(|e| e.inputs.drive),
        Some(InputState::Used)
    );
    assert!(est.tick(deadline));
    assert_eq!(
        est.estimate(deadline).map(|e| e.inputs.drive),
        Some(InputState::Stale)
    );
    // Then the compass (1 s), then GPS (2 s), and then nothing is left to wait for.
    let d2 = est.next_deadline().expect("compass");
    assert!(d2 > deadline);
    assert!(est.tick(d2));
    let d3 = est.next_deadline().expect("gps");
    assert!(est.tick(d3));
    let e = est.estimate(d3).expect("started");
    assert_eq!(
        (e.inputs.compass, e.inputs.gps),
        (InputState::Stale, InputState::Stale)
    );
    assert_eq!(est.next_deadline(), None);
    assert!(!est.tick(d3 + Duration::from_secs(10)));
}

#[test]
fn measured_wheel_speeds_and_a_failed_compass() {
    let mut rover = Rover::new(10, 0.0);
    let mut est = started(&mut rover);
    let t = rover.stamp();
    let track = est.params().track_m;
    // Wheels measured at 0.45 and 0.55 m/s: 0.5 m/s forward, turning left.
    let d = scout_pose::DriveInput::from_wheels(t, 0.45, 0.55, track);
    assert_eq!(est.drive_input(d), Ok(Outcome::Used));
    let e = est.estimate(t).expect("started");
    assert!((e.velocity_mps[0].hypot(e.velocity_mps[1]) - 0.5).abs() < 0.05);
    assert!(
        (e.yaw_rate_rps - 0.1 / track).abs() < 0.03,
        "{}",
        e.yaw_rate_rps
    );
    let bad = scout_pose::DriveInput::from_wheels(t, f64::INFINITY, 0.5, track);
    assert!(matches!(
        est.drive_input(bad),
        Err(PoseError::Invalid {
            field: "left wheel speed",
            ..
        })
    ));
    // A frame whose compass the board reports as failed carries nothing to use or refuse.
    let mut s = rover.sensors(0.5, 0.1 / track);
    s.heading = None;
    assert_eq!(est.sensors(&s), Ok(None));
    assert_eq!(est.counters().refused, 1);
}

#[test]
fn a_lasting_compass_disturbance_is_gated_then_taken() {
    let mut rover = Rover::new(11, 0.0);
    let mut est = started(&mut rover);
    let mut errors = Errors::default();
    rover.drive(&mut est, 60.0, zigzag, &mut errors);
    let gated_before = est.counters().compass_gated;
    // Parked beside a steel container: the compass reads 40° off from now on.
    rover.bias_deg = 40.0;
    rover.gps_on = false;
    rover.drive(&mut est, 8.0, |_| (0.0, 0.0), &mut errors);
    let c = est.counters();
    assert!(c.compass_gated > gated_before + 50, "{c:?}");
    assert_eq!(c.resets, 1, "{c:?}");
    // After the reset the heading follows the compass again, 40° off the truth.
    let e = est.estimate(rover.stamp()).expect("started");
    let off = scout_types::angle::wrap_pi(rover.yaw - e.yaw_rad).to_degrees();
    assert!((off - 40.0).abs() < 5.0, "{off}");
}

/// Fixes with a wandering bias like a receiver's multipath (0.6 m per axis, 60 s), the
/// compass biased by an offset and by the motor current, a drive of 50 m with gentle turns:
/// the fixes' direction over a few metres carries the bias's drift, and the heading must not
/// follow it. Returns the heading error's p95 over the whole drive, the learning included.
fn correlated_bias_run(seed: u64, bias_sd_m: f64) -> f64 {
    let mut rover = Rover::new(seed, 0.4);
    rover.gps_bias_sd_m = 0.6;
    rover.gps_bias_tau_s = 60.0;
    rover.bias_deg = -2.0;
    rover.per_amp_deg = 0.5;
    let mut p = with_bias();
    p.pose.gps_bias_sd_m = bias_sd_m;
    let mut est = Estimator::new(p);
    let mut errors = Errors::default();
    rover.drive(&mut est, 2.0, |_| (0.0, 0.0), &mut errors);
    let mut errors = Errors::default();
    rover.drive(
        &mut est,
        100.0,
        |t| (0.5, 0.15 * (t / 8.0).sin()),
        &mut errors,
    );
    errors.p95_heading()
}

#[test]
fn a_correlated_fix_bias_does_not_turn_the_heading() {
    let seeds = 20..25;
    let with_state: Vec<f64> = seeds.clone().map(|s| correlated_bias_run(s, 0.5)).collect();
    let white: Vec<f64> = seeds.map(|s| correlated_bias_run(s, 0.0)).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    // The raw compass is off by 2° plus 0.5°/A (2.3° to 2.6° while driving), and more with
    // its noise.
    assert!(
        with_state.iter().all(|p| *p < 3.0),
        "heading p95 with the bias state {with_state:?}"
    );
    assert!(
        mean(&with_state) < 0.9 * mean(&white),
        "bias state {with_state:?} against fixes as white noise {white:?}"
    );
}

/// The heading error at the start of a drive whose compass reads 8° west of true (a
/// declination of 8° E, not configured), when the receiver reports `variation` in RMC before
/// its fixes are trusted.
fn start_with_declination(variation: Option<f64>) -> (Estimator, Errors) {
    let mut rover = Rover::new(3, FRAC_PI_6);
    rover.bias_deg = -8.0;
    let mut est = Estimator::new(params());
    // The receiver's first epochs: not yet trusted (the hysteresis), but they carry its RMC.
    let untrusted = scout_types::GpsFix {
        trusted: false,
        magnetic_variation_deg: variation,
        ..fix_at(HOME, rover.stamp())
    };
    let (estimate, refused) = est.take(
        &scout_types::journal::PoseInput::Fix(untrusted),
        rover.stamp(),
    );
    assert!(estimate.is_none() && refused.is_none());
    let mut errors = Errors::default();
    rover.drive(&mut est, 10.0, |_| (0.5, 0.0), &mut errors);
    (est, errors)
}

#[test]
fn the_receivers_variation_stands_in_for_an_unconfigured_declination() {
    let (est, with) = start_with_declination(Some(8.0));
    // gps.declination_deg is 0 (not configured), gps.declination_source "auto": the
    // receiver's 8° apply, and stay when later fixes carry none.
    assert_eq!(est.declination_deg(), 8.0);
    assert!(
        common::p95(&with.heading_deg) < 2.5,
        "p95 {}",
        common::p95(&with.heading_deg)
    );
    let (est, without) = start_with_declination(None);
    assert_eq!(est.declination_deg(), 0.0);
    // Without it the heading starts 8° off, and 10 s of track do not undo it.
    assert!(
        without.heading_deg[0].abs() > 6.0,
        "{:?}",
        without.heading_deg[0]
    );
    assert!(common::p95(&without.heading_deg) > 5.0);
}

#[test]
fn a_configured_declination_wins_over_the_receivers() {
    use scout_types::config::DeclinationSource;
    let fix = |v| scout_types::GpsFix {
        trusted: false,
        magnetic_variation_deg: v,
        ..fix_at(HOME, Stamp::now())
    };
    let take = |p: scout_pose::EstimatorParams, v| {
        let mut est = Estimator::new(p);
        est.take(&scout_types::journal::PoseInput::Fix(fix(v)), Stamp::now());
        est.declination_deg()
    };
    let mut p = params();
    p.declination_deg = 3.0;
    assert_eq!(take(p.clone(), Some(8.0)), 3.0);
    p.declination_source = DeclinationSource::Receiver;
    assert_eq!(take(p.clone(), Some(8.0)), 8.0);
    assert_eq!(take(p.clone(), None), 3.0);
    p.declination_deg = 0.0;
    p.declination_source = DeclinationSource::Config;
    assert_eq!(take(p, Some(8.0)), 0.0);
}
