//! Issue 8 on the core: the footprint safety layer, hysteresis, committed turns, pocket
//! escape; property tests checked by an independent unicycle integration.

mod common;

use common::*;
use proptest::prelude::*;
use scout_arbiter::geometry::{Point, Pose};
use scout_arbiter::{Arbiter, ArbiterInputs, Handover};
use scout_types::config::{Config, NavMode};
use scout_types::{Behaviour, GoalDirection, GoalState, Stamp, Turn};

/// Robot-frame hit points of a scan taken now (laser mount applied).
fn hits(c: &Config, ranges: &[f32]) -> Vec<Point> {
    ranges
        .iter()
        .enumerate()
        .filter(|(_, r)| **r > 0.0 && r.is_finite())
        .map(|(i, &r)| {
            let a = (-135.0 + i as f64).to_radians();
            Point::new(
                c.robot.laser_x_m + f64::from(r) * a.cos(),
                c.robot.laser_y_m + f64::from(r) * a.sin(),
            )
        })
        .collect()
}

/// Integrates `(v, ω)` held for the reaction time and then braked to a stop (curvature kept;
/// in place at the angular deceleration), and returns the smallest distance of any point
/// (that was not inside the body at the start) to the raw footprint along the way.
fn min_distance_over_horizon(arb: &Arbiter, v: f64, w: f64, points: &[Point]) -> f64 {
    let c = arb.config();
    let fp = arb.footprint();
    let react = arb.reaction_time_s();
    let decel = c.robot.max_decel_mps2;
    let ang_decel = c.robot.max_angular_accel_dps2.to_radians();
    let pts: Vec<Point> = points
        .iter()
        .copied()
        .filter(|p| !fp.contains(*p))
        .collect();
    let mut pose = Pose::default();
    let (mut v, mut w) = (v, w);
    let curvature = if v.abs() > 1e-6 { Some(w / v) } else { None };
    let dt = 0.0005;
    let mut t = 0.0;
    let mut best = f64::INFINITY;
    while v.abs() > 1e-9 || w.abs() > 1e-9 {
        pose = integrate(pose, v, w, dt);
        t += dt;
        if t > react {
            match curvature {
                Some(k) => {
                    let nv = (v.abs() - decel * dt).max(0.0) * v.signum();
                    v = nv;
                    w = k * v;
                }
                None => w = (w.abs() - ang_decel * dt).max(0.0) * w.signum(),
            }
        }
        let inv = pose.inverse();
        for p in &pts {
            best = best.min(fp.distance_sq(inv.apply(*p)).sqrt());
        }
        if t > 10.0 {
            break;
        }
    }
    best
}

fn posts_strategy() -> impl Strategy<Value = Vec<Post>> {
    prop::collection::vec(
        (
            0.30f64..2.0,
            -std::f64::consts::PI..std::f64::consts::PI,
            0.03f64..0.25,
        )
            .prop_map(|(d, a, r)| Post {
                x: d * a.cos(),
                y: d * a.sin(),
                r,
            }),
        1..8,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    /// For random scans and commands, what the arbiter passes never brings the footprint into
    /// any hit within the horizon.
    #[test]
    fn safety_never_passes_a_motion_into_a_hit(
        posts in posts_strategy(),
        noise in prop::collection::vec((0usize..271, 0.05f32..4.0), 0..20),
        gamma in -90.0f64..90.0,
        speed in 0.0f64..1.0,
        rotate in prop::option::of(any::<bool>()),
        goal_deg in -180.0f64..180.0,
        warm_deg in -90.0f64..90.0,
        warmup in 0usize..40,
    ) {
        let c = config(NavMode::Reactive);
        let mut arb = Arbiter::new(&c);
        let mut t = Stamp::now();
        let mut inputs = healthy(t);
        // Get moving (maybe turning) on a free scan first.
        inputs.goal = seeking(warm_deg, 10.0, t);
        run(&mut arb, &mut inputs, &mut t, warmup, ms(50));
        let laser = Point::new(c.robot.laser_x_m, c.robot.laser_y_m);
        // Obstacles not already touching the body.
        let fp = arb.footprint();
        let posts: Vec<Post> = posts.into_iter().filter(|p| clearance(&fp, Pose::default(), p) > 0.005).collect();
        let mut ranges = ray_cast(Pose::default(), laser, &posts, 4.0);
        for (i, r) in noise {
            ranges[i] = r;
        }
        t += ms(50);
        let rot = rotate.map(|l| if l { Turn::Left } else { Turn::Right });
        inputs.scan = Some(scan(ranges.clone(), t));
        inputs.avoidance = Some(avoidance(gamma, speed, rot, t));
        inputs.sensors = Some(sensors(t));
        inputs.goal = seeking(goal_deg, 10.0, t);
        let (cmd, trace) = arb.step(&inputs, t);
        let d = min_distance_over_horizon(&arb, cmd.linear.0, cmd.angular.0, &hits(&c, &ranges));
        prop_assert!(d > 0.0, "touches: min distance {d}, {cmd:?}, {trace:?}");
    }

    /// Rotating next to a post never touches it: whatever side the navigator asks for, in
    /// closed loop, with the robot moving exactly as commanded.
    #[test]
    fn rotating_next_to_a_post_never_touches_it(
        angle in -std::f64::consts::PI..std::f64::consts::PI,
        gap in 0.005f64..0.15,
        r in 0.03f64..0.15,
        left in any::<bool>(),
        flip_every in 3usize..40,
    ) {
        let c = config(NavMode::Reactive);
        let mut arb = Arbiter::new(&c);
        let fp = arb.footprint();
        // A post `gap` off the footprint in direction `angle` from the centre.
        let (dy, dx) = angle.sin_cos();
        let mut d = 0.0;
        while fp.distance_sq(Point::new(d * dx, d * dy)).sqrt() < gap + r {
            d += 0.001;
        }
        let post = Post { x: d * dx, y: d * dy, r };
        let laser = Point::new(c.robot.laser_x_m, c.robot.laser_y_m);
        // A post in the blind sector behind that was never seen cannot be known.
        // The side of it facing the robot must be in view (±135° minus its own size).
        let from_laser = (post.y - laser.y).atan2(post.x - laser.x).to_degrees().abs();
        prop_assume!(from_laser < 125.0);
        let t0 = Stamp::now();
        let mut pose = Pose::default();
        let mut turn = if left { Turn::Left } else { Turn::Right };
        let mut min_clear = f64::INFINITY;
        for k in 0..150usize {
            if k % flip_every == 0 {
                turn = if turn == Turn::Left { Turn::Right } else { Turn::Left };
            }
            let now = t0 + std::time::Duration::from_secs_f64(k as f64 / 15.0);
            let ranges = ray_cast(pose, laser, &[post], 4.0);
            let inputs = ArbiterInputs {
                scan: Some(scan(ranges, now)),
                avoidance: Some(avoidance(0.0, 0.0, Some(turn), now)),
                ..healthy(now)
            };
            let (cmd, _) = arb.step(&inputs, now);
            for _ in 0..33 {
                pose = integrate(pose, cmd.linear.0, cmd.angular.0, 0.002);
                min_clear = min_clear.min(clearance(&fp, pose, &post));
            }
        }
        prop_assert!(min_clear > 0.0, "touched the post: {min_clear}");
    }
}

fn posts_at(c: &Config, posts: &[Post], now: Stamp) -> ArbiterInputs {
    let laser = Point::new(c.robot.laser_x_m, c.robot.laser_y_m);
    ArbiterInputs {
        scan: Some(scan(ray_cast(Pose::default(), laser, posts, 4.0), now)),
        ..healthy(now)
    }
}

#[test]
fn rotation_into_a_post_is_refused_and_the_free_side_taken() {
    let c = config(NavMode::Reactive);
    let mut arb = Arbiter::new(&c);
    let t = Stamp::now();
    // Just ahead of the front-right corner, inside the corner circle: turning left sweeps
    // the front-right corner into it, turning right swings the front edge clear.
    let post = [Post {
        x: 0.31,
        y: -0.15,
        r: 0.03,
    }];
    let mut inputs = posts_at(&c, &post, t);
    inputs.avoidance = Some(avoidance(0.0, 0.0, Some(Turn::Left), t));
    let mut refused = false;
    for k in 1..10u64 {
        let now = t + ms(50 * k);
        refresh(&mut inputs, now);
        let (cmd, trace) = arb.step(&inputs, now);
        assert!(cmd.angular.0 <= 0.0, "never left: {cmd:?} {trace:?}");
        if trace.behaviour == Behaviour::Safety {
            assert!(
                trace.reason.contains("turning left would touch"),
                "{}",
                trace.reason
            );
            refused = true;
        }
    }
    assert!(refused);
    // The new direction is committed: it keeps turning right although asked for left.
    let (cmd, trace) = run(&mut arb, &mut inputs, &mut t.clone(), 1, ms(50));
    assert!(cmd.angular.0 < 0.0, "{cmd:?} {trace:?}");
    // Seed mode does what it is told, into the post.
    let mut seed = Arbiter::new(&config(NavMode::Seed));
    let (cmd, _) = run(&mut seed, &mut inputs, &mut t.clone(), 10, ms(50));
    assert!(cmd.angular.0 > 0.0);
}

#[test]
fn speed_is_limited_to_stop_before_a_wall_and_never_touches() {
    let mut c = config(NavMode::Reactive);
    c.speed.v_max_mps = 1.0;
    // A wall of posts 3 m ahead, across the whole way; the "navigator" is told to go on.
    let wall: Vec<Post> = (-20..=20)
        .map(|i| Post {
            x: 3.0,
            y: i as f64 * 0.1,
            r: 0.06,
        })
        .collect();
    let mut arb = Arbiter::new(&c);
    let fp = arb.footprint();
    let laser = Point::new(c.robot.laser_x_m, c.robot.laser_y_m);
    let t0 = Stamp::now();
    let mut pose = Pose::default();
    let mut min_clear = f64::INFINITY;
    let mut saw_safety = false;
    for k in 0..150u64 {
        let now = t0 + ms(k * 66);
        let inputs = ArbiterInputs {
            scan: Some(scan(ray_cast(pose, laser, &wall, 4.0), now)),
            avoidance: Some(avoidance(0.0, 1.0, None, now)),
            ..healthy(now)
        };
        let (cmd, trace) = arb.step(&inputs, now);
        saw_safety |= trace.behaviour == Behaviour::Safety;
        for _ in 0..33 {
            pose = integrate(pose, cmd.linear.0, cmd.angular.0, 0.002);
            for p in &wall {
                min_clear = min_clear.min(clearance(&fp, pose, p));
            }
        }
    }
    assert!(saw_safety);
    assert!(min_clear > 0.0, "touched: {min_clear}");
    assert!(
        min_clear < 0.3,
        "but got close (it did drive): {min_clear}, {pose:?}"
    );
}

#[test]
fn curvature_counts_a_post_on_the_arc_is_respected() {
    // Turning left on an arc toward a post that is not straight ahead.
    let c = config(NavMode::Reactive);
    let post = [Post {
        x: 0.9,
        y: 0.55,
        r: 0.08,
    }];
    let mut arb = Arbiter::new(&c);
    let fp = arb.footprint();
    let laser = Point::new(c.robot.laser_x_m, c.robot.laser_y_m);
    let t0 = Stamp::now();
    let mut pose = Pose::default();
    let mut min_clear = f64::INFINITY;
    for k in 0..100u64 {
        let now = t0 + ms(k * 66);
        let inputs = ArbiterInputs {
            scan: Some(scan(ray_cast(pose, laser, &post, 4.0), now)),
            avoidance: Some(avoidance(0.0, 0.5, None, now)),
            goal: seeking(35.0, 10.0, now),
            ..healthy(now)
        };
        let (cmd, _) = arb.step(&inputs, now);
        for _ in 0..33 {
            pose = integrate(pose, cmd.linear.0, cmd.angular.0, 0.002);
            min_clear = min_clear.min(clearance(&fp, pose, &post[0]));
        }
    }
    assert!(min_clear > 0.0, "{min_clear}");
}

/// Turns the robot 180° in place in free space except for `behind` (seen ahead first, so
/// remembered), then puts posts at both front corners.
fn trapped(behind: bool) -> (Behaviour, String, f64) {
    let mut c = config(NavMode::Reactive);
    // About the safety layer alone: no pocket escape taking over while it turns.
    c.safety.escape = false;
    let mut arb = Arbiter::new(&c);
    let laser = Point::new(c.robot.laser_x_m, c.robot.laser_y_m);
    let t0 = Stamp::now();
    let mut pose = Pose::default();
    // World: a post 0.45 m ahead of the start; after the half turn it is behind.
    let mut world = vec![];
    if behind {
        world.push(Post {
            x: 0.55,
            y: 0.0,
            r: 0.1,
        });
    }
    let mut k = 0u64;
    let mut now;
    loop {
        now = t0 + ms(k * 50);
        k += 1;
        // Turn around toward a goal behind (in place: the way is free, the goal at 180°).
        let inputs = ArbiterInputs {
            scan: Some(scan(ray_cast(pose, laser, &world, 4.0), now)),
            avoidance: Some(avoidance(0.0, 0.0, None, now)),
            goal: seeking(
                179.0_f64.min(180.0 - pose.theta.abs().to_degrees() + 1.0),
                10.0,
                now,
            ),
            ..healthy(now)
        };
        let (cmd, _) = arb.step(&inputs, now);
        pose = integrate(pose, cmd.linear.0, cmd.angular.0, 0.05);
        if pose.theta.abs() > 3.0 || k > 400 {
            break;
        }
    }
    // Posts appear at both front corners (in the current robot frame).
    let corner = |y: f64| {
        let p = pose.apply(Point::new(0.30, y));
        Post {
            x: p.x,
            y: p.y,
            r: 0.03,
        }
    };
    world.push(corner(0.17));
    world.push(corner(-0.17));
    let start = pose;
    let mut out = (Behaviour::Idle, String::new());
    for _ in 0..20 {
        now += ms(50);
        let inputs = ArbiterInputs {
            scan: Some(scan(ray_cast(pose, laser, &world, 4.0), now)),
            avoidance: Some(avoidance(0.0, 0.0, Some(Turn::Left), now)),
            ..healthy(now)
        };
        let (cmd, trace) = arb.step(&inputs, now);
        pose = integrate(pose, cmd.linear.0, cmd.angular.0, 0.05);
        out = (trace.behaviour, trace.reason);
        if out.0 != Behaviour::BackOff {
            break;
        }
    }
    (out.0, out.1, (pose.x - start.x).hypot(pose.y - start.y))
}

#[test]
fn neither_side_free_backs_away_when_behind_is_clear() {
    let (b, reason, moved) = trapped(false);
    // Backs away until a rotation is free again, then turns.
    assert!(moved > 0.0, "{b:?} {reason}");
    assert!(
        matches!(
            b,
            Behaviour::Avoidance | Behaviour::Safety | Behaviour::BackOff
        ),
        "{b:?} {reason}"
    );
}

#[test]
fn boxed_in_when_the_remembered_region_behind_is_blocked() {
    let (b, reason, moved) = trapped(true);
    assert_eq!(b, Behaviour::BoxedIn, "{reason}");
    assert!(reason.contains("boxed in"), "{reason}");
    assert!(moved < 0.05, "{moved}");
}

#[test]
fn hysteresis_on_the_handover() {
    let c = config(NavMode::Reactive);
    let (enter, leave, dwell) = (
        c.safety.enter_avoid_deg,
        c.safety.leave_avoid_deg,
        c.safety.min_dwell_s,
    );
    let mut arb = Arbiter::new(&c);
    let mut t = Stamp::now();
    let mut inputs = healthy(t);
    inputs.goal = seeking(-30.0, 10.0, t);
    let between = (enter + leave) / 2.0;
    inputs.avoidance = Some(avoidance(between, 0.5, None, t));
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 5, ms(50));
    assert_eq!(
        cmd.behaviour,
        Behaviour::GoalSeeking,
        "below enter: goal seeking"
    );
    inputs.avoidance = Some(avoidance(enter + 1.0, 0.5, None, t));
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 1, ms(50));
    assert_eq!(cmd.behaviour, Behaviour::Avoidance);
    inputs.avoidance = Some(avoidance(between, 0.5, None, t));
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 5, ms(50));
    assert_eq!(cmd.behaviour, Behaviour::Avoidance, "stays above leave");
    inputs.avoidance = Some(avoidance(leave - 1.0, 0.5, None, t));
    let steps = ((dwell / 0.05) as usize).saturating_sub(8).max(1);
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, steps, ms(50));
    assert_eq!(
        cmd.behaviour,
        Behaviour::Avoidance,
        "not before the dwell time"
    );
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 10, ms(50));
    assert_eq!(
        cmd.behaviour,
        Behaviour::GoalSeeking,
        "after the dwell time"
    );
    assert_eq!(arb.handover(), Handover::GoalSeeking);
}

#[test]
fn turn_direction_is_committed_while_avoiding() {
    let c = config(NavMode::Reactive);
    let mut arb = Arbiter::new(&c);
    let mut t = Stamp::now();
    let mut inputs = healthy(t);
    inputs.scan = Some(blocked_scan(t));
    inputs.avoidance = Some(avoidance(0.0, 0.0, Some(Turn::Left), t));
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 10, ms(50));
    assert!(cmd.angular.0 > 0.0);
    // The navigator flips its mind; the arbiter keeps turning left.
    inputs.avoidance = Some(avoidance(0.0, 0.0, Some(Turn::Right), t));
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 10, ms(50));
    assert!(cmd.angular.0 > 0.0, "{cmd:?}");
    // Seed mode follows the navigator.
    let mut seed = Arbiter::new(&config(NavMode::Seed));
    let (cmd, _) = run(&mut seed, &mut inputs, &mut t, 10, ms(50));
    assert!(cmd.angular.0 < 0.0);
}

#[test]
fn goal_seeking_never_turns_back_into_a_refused_side() {
    let c = config(NavMode::Reactive);
    let mut arb = Arbiter::new(&c);
    let t = Stamp::now();
    // Post at the front-right corner: turning left is refused.
    let post = [Post {
        x: 0.31,
        y: -0.15,
        r: 0.03,
    }];
    let mut inputs = posts_at(&c, &post, t);
    inputs.avoidance = Some(avoidance(0.0, 0.0, Some(Turn::Left), t));
    let mut now = t;
    for _ in 0..5 {
        now += ms(50);
        refresh(&mut inputs, now);
        arb.step(&inputs, now);
    }
    // The way clears (the navigator says free) and the goal is to the left.
    inputs = healthy(now);
    inputs.goal = seeking(60.0, 10.0, now);
    for k in 0..5u64 {
        let at = now + ms(50 * (k + 1));
        refresh(&mut inputs, at);
        let (cmd, trace) = arb.step(&inputs, at);
        assert!(
            cmd.angular.0 <= 1e-9,
            "turned left right after the refusal: {cmd:?} {trace:?}"
        );
    }
}

#[test]
fn no_progress_starts_an_escape_and_failed_escapes_are_bounded() {
    let mut c = config(NavMode::Reactive);
    c.safety.no_progress_s = 2.0;
    c.safety.escape_timeout_s = 2.0;
    c.safety.max_escapes = 2;
    let mut arb = Arbiter::new(&c);
    let mut t = Stamp::now();
    let mut inputs = healthy(t);
    // The goal never comes closer.
    let (_, trace) = run(&mut arb, &mut inputs, &mut t, 30, ms(50));
    assert_eq!(trace.behaviour, Behaviour::GoalSeeking);
    let (_, trace) = run(&mut arb, &mut inputs, &mut t, 20, ms(50));
    assert_eq!(trace.behaviour, Behaviour::Escape, "{trace:?}");
    assert!(arb.escape().is_some());
    let side = arb.escape().unwrap().side;
    // Open ground: the escape keeps reaching new ground, so only the cap of four
    // escape_timeout_s (8 s) ends it.
    let (_, _) = run(&mut arb, &mut inputs, &mut t, 140, ms(50));
    assert_eq!(arb.failed_escapes(), 0);
    let (_, _) = run(&mut arb, &mut inputs, &mut t, 25, ms(50));
    assert_eq!(arb.failed_escapes(), 1);
    assert_ne!(arb.escape().unwrap().side, side, "tries the other side");
    let (cmd, trace) = run(&mut arb, &mut inputs, &mut t, 165, ms(50));
    assert!(cmd.is_stop(), "{trace:?}");
    assert_eq!(trace.behaviour, Behaviour::Escape);
    assert!(
        trace.reason.contains("2 escapes failed"),
        "{}",
        trace.reason
    );
    // A new waypoint starts afresh.
    inputs.goal = GoalDirection {
        stamp: t,
        state: GoalState::Seeking {
            waypoint: 1,
            relative: scout_types::Radians(0.0),
            bearing_deg: 0.0,
            distance: scout_types::Meters(5.0),
            leg: Default::default(),
        },
    };
    let (cmd, trace) = run(&mut arb, &mut inputs, &mut t, 5, ms(50));
    assert!(!cmd.is_stop(), "{trace:?}");
}

#[test]
fn escape_ends_when_the_goal_is_free_and_closer_than_at_entry() {
    let mut c = config(NavMode::Reactive);
    c.safety.no_progress_s = 1.0;
    let mut arb = Arbiter::new(&c);
    let mut t = Stamp::now();
    let mut inputs = healthy(t);
    run(&mut arb, &mut inputs, &mut t, 40, ms(50));
    assert!(arb.escape().is_some());
    // Free goal direction but not closer: stays.
    run(&mut arb, &mut inputs, &mut t, 5, ms(50));
    assert!(arb.escape().is_some());
    inputs.goal = seeking(0.0, 9.0, t);
    let (_, trace) = run(&mut arb, &mut inputs, &mut t, 1, ms(50));
    assert!(arb.escape().is_none(), "{trace:?}");
    assert_eq!(trace.behaviour, Behaviour::GoalSeeking);
}

#[test]
fn switches_turn_the_layers_off() {
    let mut c = config(NavMode::Reactive);
    c.safety.footprint_check = false;
    let post = [Post {
        x: 0.31,
        y: -0.15,
        r: 0.03,
    }];
    let mut arb = Arbiter::new(&c);
    let mut t = Stamp::now();
    let mut inputs = posts_at(&c, &post, t);
    inputs.avoidance = Some(avoidance(0.0, 0.0, Some(Turn::Left), t));
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 10, ms(50));
    assert!(cmd.angular.0 > 0.0, "unchecked: turns into the post");
    c.safety.footprint_check = true;
    c.safety.hysteresis = false;
    let mut arb = Arbiter::new(&c);
    inputs = healthy(t);
    inputs.goal = seeking(-30.0, 10.0, t);
    inputs.avoidance = Some(avoidance(
        c.arbiter.goal_gamma_threshold_deg + 1.0,
        0.5,
        None,
        t,
    ));
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 2, ms(50));
    assert_eq!(cmd.behaviour, Behaviour::Avoidance);
    inputs.avoidance = Some(avoidance(
        c.arbiter.goal_gamma_threshold_deg - 1.0,
        0.5,
        None,
        t,
    ));
    let (cmd, _) = run(&mut arb, &mut inputs, &mut t, 1, ms(50));
    assert_eq!(
        cmd.behaviour,
        Behaviour::GoalSeeking,
        "no dwell without hysteresis"
    );
    c.safety.escape = false;
    c.safety.no_progress_s = 1.0;
    arb.set_config(&c);
    inputs.avoidance = Some(avoidance(0.0, 0.5, None, t));
    let (_, trace) = run(&mut arb, &mut inputs, &mut t, 60, ms(50));
    assert_eq!(trace.behaviour, Behaviour::GoalSeeking);
}
