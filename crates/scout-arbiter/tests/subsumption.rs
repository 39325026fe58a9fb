//! Every case of the subsumption (the layer table in docs/safety.md), on the core, in both
//! modes where it matters.

mod common;

use common::*;
use proptest::prelude::*;
use scout_arbiter::{Arbiter, ArbiterInputs};
use scout_types::config::{NavMode, NoFixPolicy};
use scout_types::health::LinkState;
use scout_types::{Behaviour, GoalDirection, GoalState, Stamp, Turn};

fn both_modes() -> [NavMode; 2] {
    [NavMode::Seed, NavMode::Reactive]
}

/// Drives for a second so the robot is at speed.
fn at_speed(mode: NavMode) -> (Arbiter, ArbiterInputs, Stamp) {
    let mut arb = Arbiter::new(&config(mode));
    let mut t = Stamp::now();
    let mut inputs = healthy(t);
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 20, ms(50));
    assert!(cmd.linear.0 > 0.4, "{cmd:?}");
    (arb, inputs, t)
}

#[test]
fn free_way_drives_toward_the_goal() {
    for mode in both_modes() {
        let (mut arb, mut inputs, mut t) = at_speed(mode);
        let (cmd, trace) = run(&mut arb, &mut inputs, &mut t, 1, ms(50));
        assert_eq!(cmd.behaviour, Behaviour::GoalSeeking, "{trace:?}");
        assert!((cmd.linear.0 - 0.5).abs() < 1e-9);
        assert!(cmd.angular.0.abs() < 1e-9);
        assert_eq!(cmd.left, cmd.right);
    }
}

#[test]
fn emergency_stop_is_immediate_and_highest() {
    for mode in both_modes() {
        let (mut arb, mut inputs, t) = at_speed(mode);
        inputs.estop.engaged = true;
        // Even with the scan stale too, the e-stop is what is reported.
        let (cmd, trace) = arb.step(&inputs, t + ms(1));
        assert!(cmd.is_stop(), "not rate-limited: {cmd:?}");
        assert_eq!(trace.behaviour, Behaviour::EmergencyStop);
    }
}

#[test]
fn stale_scan_stops_at_the_configured_age() {
    for mode in both_modes() {
        let (mut arb, mut inputs, t) = at_speed(mode);
        let limit = arb.config().arbiter.stale_scan_periods * arb.config().arbiter.scan_period_s;
        let scan_t = t;
        // Fresh enough: still driving.
        let mut i2 = inputs.clone();
        i2.sensors = Some(sensors(t + ms(190)));
        let (cmd, _) = arb.step(
            &i2,
            scan_t + std::time::Duration::from_secs_f64(limit * 0.95),
        );
        assert!(!cmd.is_stop(), "{cmd:?}");
        inputs.sensors = Some(sensors(t + ms(210)));
        let (cmd, trace) = arb.step(
            &inputs,
            scan_t + std::time::Duration::from_secs_f64(limit + 0.001),
        );
        assert!(cmd.is_stop());
        assert_eq!(trace.behaviour, Behaviour::SafetyStop);
        assert!(trace.reason.contains("old"), "{}", trace.reason);
    }
}

#[test]
fn missing_scan_stops() {
    for mode in both_modes() {
        let (mut arb, mut inputs, t) = at_speed(mode);
        inputs.scan = None;
        let (cmd, trace) = arb.step(&inputs, t + ms(1));
        assert!(cmd.is_stop());
        assert_eq!(trace.behaviour, Behaviour::SafetyStop);
        assert_eq!(trace.reason, "no scan yet");
    }
}

#[test]
fn lost_link_laser_or_stale_sensors_stop() {
    for mode in both_modes() {
        for breakage in 0..5 {
            let (mut arb, mut inputs, t) = at_speed(mode);
            match breakage {
                0 => inputs.link = LinkState::Backoff,
                1 => inputs.laser = LinkState::Connecting,
                2 => inputs.sensors = None,
                3 => inputs.sensors = Some(sensors(t - ms(600))),
                _ => inputs.avoidance = None,
            }
            let (cmd, trace) = arb.step(&inputs, t + ms(1));
            assert!(cmd.is_stop(), "case {breakage}");
            assert_eq!(
                trace.behaviour,
                Behaviour::SafetyStop,
                "case {breakage}: {trace:?}"
            );
        }
    }
}

#[test]
fn avoidance_overrides_goal_seeking_above_the_threshold() {
    for mode in both_modes() {
        let (mut arb, mut inputs, mut t) = at_speed(mode);
        // Obstacle on the right: γ > 0 and the street slows down; goal to the right.
        inputs.avoidance = Some(avoidance(30.0, 0.3, None, t));
        inputs.goal = seeking(-40.0, 10.0, t);
        let (cmd, trace) = run(&mut arb, &mut inputs, &mut t, 10, ms(50));
        assert_eq!(cmd.behaviour, Behaviour::Avoidance, "{trace:?}");
        assert!(cmd.angular.0 > 0.0, "turns left, away: {cmd:?}");
        assert!((cmd.linear.0 - 0.3).abs() < 0.05, "street speed: {cmd:?}");
    }
}

#[test]
fn goal_seeking_only_below_the_threshold() {
    // Seed mode: the seed's subsumption condition |γ| < threshold exactly.
    let (mut arb, mut inputs, mut t) = at_speed(NavMode::Seed);
    let th = arb.config().arbiter.goal_gamma_threshold_deg;
    inputs.goal = seeking(-40.0, 10.0, t);
    inputs.avoidance = Some(avoidance(th * 0.9, 0.5, None, t));
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 10, ms(50));
    assert_eq!(cmd.behaviour, Behaviour::GoalSeeking);
    assert!(cmd.angular.0 < 0.0, "steers right to the goal: {cmd:?}");
    inputs.avoidance = Some(avoidance(th * 1.1, 0.5, None, t));
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 10, ms(50));
    assert_eq!(cmd.behaviour, Behaviour::Avoidance);
    assert!(cmd.angular.0 > 0.0);
}

#[test]
fn blocked_street_rotates_in_place_in_the_given_direction() {
    for mode in both_modes() {
        let (mut arb, mut inputs, mut t) = at_speed(mode);
        for turn in [Turn::Left, Turn::Right] {
            let mut arb2 = Arbiter::new(arb.config());
            inputs.scan = Some(blocked_scan(t));
            inputs.avoidance = Some(avoidance(0.0, 0.0, Some(turn), t));
            let (cmd, trace) = run(&mut arb2, &mut inputs, &mut t, 30, ms(50));
            assert_eq!(cmd.behaviour, Behaviour::Avoidance, "{trace:?}");
            assert!(cmd.linear.0.abs() < 1e-9, "{cmd:?}");
            assert_eq!(cmd.angular.0.signum(), turn.sign(), "{mode:?} {cmd:?}");
            let rate = arb.config().speed.turn_rate_dps.to_radians();
            assert!((cmd.angular.0.abs() - rate).abs() < 1e-9);
            assert!((cmd.left.0 + cmd.right.0).abs() < 1e-9, "in place");
        }
        let _ = run(&mut arb, &mut inputs, &mut t, 1, ms(50));
    }
}

#[test]
fn goal_reached_and_idle_stop_and_report() {
    for mode in both_modes() {
        let (mut arb, mut inputs, t) = at_speed(mode);
        inputs.goal = GoalDirection {
            stamp: t,
            state: GoalState::Reached,
        };
        let (cmd, trace) = arb.step(&inputs, t + ms(1));
        assert!(cmd.is_stop());
        assert_eq!(trace.behaviour, Behaviour::GoalReached);
        inputs.goal = GoalDirection {
            stamp: t,
            state: GoalState::Idle,
        };
        let (cmd, trace) = arb.step(&inputs, t + ms(2));
        assert!(cmd.is_stop());
        assert_eq!(trace.behaviour, Behaviour::Idle);
    }
}

#[test]
fn no_fix_stop_policy() {
    for mode in both_modes() {
        let (mut arb, mut inputs, t) = at_speed(mode);
        inputs.goal = GoalDirection {
            stamp: t,
            state: GoalState::NoFix { waypoint: 0 },
        };
        let (cmd, trace) = arb.step(&inputs, t + ms(1));
        assert!(cmd.is_stop());
        assert_eq!(trace.behaviour, Behaviour::NoFix);
    }
}

#[test]
fn no_fix_keep_heading_for_a_limited_time() {
    for mode in both_modes() {
        let mut c = config(mode);
        c.arbiter.no_fix = NoFixPolicy::KeepHeading;
        c.arbiter.no_fix_timeout_s = 2.0;
        let mut arb = Arbiter::new(&c);
        let mut t = Stamp::now();
        let mut inputs = healthy(t);
        run(&mut arb, &mut inputs, &mut t, 20, ms(50));
        inputs.goal = GoalDirection {
            stamp: t,
            state: GoalState::NoFix { waypoint: 0 },
        };
        let (cmd, trace) = run(&mut arb, &mut inputs, &mut t, 20, ms(50));
        assert_eq!(trace.behaviour, Behaviour::NoFix);
        assert!(
            cmd.linear.0 > 0.4,
            "keeps avoiding on the last heading: {trace:?}"
        );
        // Avoidance still acts while keeping the heading.
        inputs.scan = Some(blocked_scan(t));
        inputs.avoidance = Some(avoidance(0.0, 0.0, Some(Turn::Left), t));
        let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 5, ms(50));
        assert!(cmd.angular.0 > 0.0 && cmd.linear.0.abs() < 1e-9, "{cmd:?}");
        inputs.scan = Some(free_scan(t));
        inputs.avoidance = Some(avoidance(0.0, 0.5, None, t));
        let (cmd, trace) = run(&mut arb, &mut inputs, &mut t, 20, ms(50));
        assert!(cmd.is_stop(), "after the timeout: {trace:?}");
        assert_eq!(trace.behaviour, Behaviour::NoFix);
    }
}

#[test]
fn shaping_limits_acceleration_and_turn_rate() {
    let c = config(NavMode::Seed);
    let mut arb = Arbiter::new(&c);
    let mut t = Stamp::now();
    let mut inputs = healthy(t);
    let (first, _) = arb.step(&inputs, t);
    assert!(
        first.linear.0.abs() < 1e-9,
        "no allowance on the first step: {first:?}"
    );
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 1, ms(100));
    assert!(
        (cmd.linear.0 - c.robot.max_accel_mps2 * 0.1).abs() < 1e-9,
        "{cmd:?}"
    );
    // A goal far to the side asks for more than the highest turn rate.
    inputs.goal = seeking(170.0, 10.0, t);
    let mut prev = cmd.angular.0;
    for _ in 0..40 {
        let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 1, ms(50));
        assert!(cmd.angular.0 - prev <= c.robot.max_angular_accel_dps2.to_radians() * 0.05 + 1e-9);
        assert!(cmd.angular.0 <= c.robot.max_turn_rate_dps.to_radians() + 1e-9);
        assert!(cmd.left.0.abs() <= c.robot.max_wheel_speed_mps + 1e-9);
        assert!(cmd.right.0.abs() <= c.robot.max_wheel_speed_mps + 1e-9);
        assert!(((cmd.right.0 - cmd.left.0) / c.robot.track_m - cmd.angular.0).abs() < 1e-9);
        prev = cmd.angular.0;
    }
}

#[test]
fn nonsense_inputs_never_panic_and_stop() {
    for mode in both_modes() {
        let mut arb = Arbiter::new(&config(mode));
        let t = Stamp::now();
        let mut inputs = healthy(t);
        inputs.scan = Some(scan(
            vec![f32::NAN, f32::INFINITY, -1.0, 1e30, 0.0, 0.01],
            t,
        ));
        inputs.avoidance = Some(avoidance(f64::NAN, f64::INFINITY, None, t));
        let (cmd, trace) = arb.step(&inputs, t);
        assert!(cmd.is_stop());
        assert_eq!(trace.behaviour, Behaviour::SafetyStop);
        inputs.avoidance = Some(avoidance(0.0, 0.5, None, t));
        inputs.scan = Some(scan(vec![], t));
        inputs.goal = seeking(f64::NAN, f64::NAN, t);
        let (cmd, _) = arb.step(&inputs, t + ms(10));
        assert!(cmd.is_stop());
        // Time running backwards.
        let _ = arb.step(&healthy(t), t - ms(100));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// A stale scan always yields a stop, whatever else the inputs say.
    #[test]
    fn a_stale_scan_always_yields_a_stop(
        full in any::<bool>(),
        extra_ms in 1u64..100_000,
        gamma in -90.0f64..90.0,
        speed in 0.0f64..2.0,
        rotate in prop::option::of(any::<bool>()),
        goal_deg in -180.0f64..180.0,
        ranges in prop::collection::vec(prop_oneof![Just(0.0f32), 0.01f32..5.0, Just(f32::NAN)], 0..300),
        warmup in 0usize..30,
    ) {
        let mode = if full { NavMode::Reactive } else { NavMode::Seed };
        let mut arb = Arbiter::new(&config(mode));
        let mut t = Stamp::now();
        let mut inputs = healthy(t);
        run(&mut arb, &mut inputs, &mut t, warmup, ms(50));
        let limit = arb.config().arbiter.stale_scan_periods * arb.config().arbiter.scan_period_s;
        let scan_t = t;
        inputs.scan = Some(scan(ranges, scan_t));
        let rot = rotate.map(|l| if l { Turn::Left } else { Turn::Right });
        let now = scan_t + std::time::Duration::from_secs_f64(limit) + ms(extra_ms);
        // Everything else fresh and asking for motion.
        inputs.avoidance = Some(avoidance(gamma, speed, rot, now));
        inputs.sensors = Some(sensors(now));
        inputs.goal = seeking(goal_deg, 10.0, now);
        let (cmd, trace) = arb.step(&inputs, now);
        prop_assert!(cmd.is_stop());
        prop_assert_eq!(cmd.linear.0, 0.0);
        prop_assert_eq!(cmd.angular.0, 0.0);
        prop_assert_eq!(trace.behaviour, Behaviour::SafetyStop);
    }
}
