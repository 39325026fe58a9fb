//! Closed-loop runs of the core with the seed's navigator (a compact copy in `common`), ray
//! cast scans and exact kinematics: the issue-8 scenarios at core level. The full-stack
//! versions (real fuzzy crate, emulated devices, virtual time) live in the workspace `tests/`.

mod common;

use common::*;
use scout_arbiter::geometry::{Point, Pose};
use scout_types::Behaviour;
use scout_types::config::NavMode;

fn wall(from: (f64, f64), to: (f64, f64), r: f64) -> Vec<Post> {
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let n = ((dx.hypot(dy) / (r * 1.5)).ceil() as usize).max(1);
    (0..=n)
        .map(|i| {
            let u = i as f64 / n as f64;
            Post {
                x: from.0 + u * dx,
                y: from.1 + u * dy,
                r,
            }
        })
        .collect()
}

fn report(name: &str, mode: NavMode, o: &Outcome) {
    println!(
        "{name} {mode:?}: reached={} t={:.1}s min_clear={:.3} backed={:.2} m pose=({:.2},{:.2}) switches={} behaviours={:?} last={}",
        o.reached,
        o.time_s,
        o.min_clearance,
        o.backed_m,
        o.pose.x,
        o.pose.y,
        o.behaviours.len(),
        &o.behaviours[..o.behaviours.len().min(12)],
        o.last_reason
    );
}

fn scenario(name: &str, posts: &[Post], goal: Point, timeout: f64) -> Outcome {
    let seed = closed_loop(
        &config(NavMode::Seed),
        posts,
        Pose::default(),
        goal,
        timeout,
    );
    report(name, NavMode::Seed, &seed);
    let full = closed_loop(
        &config(NavMode::Reactive),
        posts,
        Pose::default(),
        goal,
        timeout,
    );
    report(name, NavMode::Reactive, &full);
    full
}

#[test]
fn post_at_the_corner_while_turning() {
    // The goal is to the left; a post stands just off the front-left corner. The robot drove
    // the last 0.4 m straight here, so the way back is known free (its own trail).
    let posts = [Post {
        x: 0.32,
        y: 0.17,
        r: 0.05,
    }];
    let goal = Point::new(0.0, 3.0);
    for mode in [NavMode::Seed, NavMode::Reactive] {
        let o = closed_loop_from_trail(&config(mode), &posts, goal, 60.0);
        report("corner post", mode, &o);
        if mode == NavMode::Reactive {
            assert!(o.min_clearance > 0.0, "{o:?}");
            assert!(o.reached, "{o:?}");
        }
    }
    // Dropped there with nothing known behind, it must not back blindly; it stays clear.
    let o = closed_loop(
        &config(NavMode::Reactive),
        &posts,
        Pose::default(),
        goal,
        20.0,
    );
    assert!(o.min_clearance > 0.0, "{o:?}");
}

#[test]
fn corridor_just_wider_than_the_robot() {
    let half = 0.215 + 0.12;
    let mut posts = wall((0.6, half + 0.05), (4.0, half + 0.05), 0.05);
    posts.extend(wall((0.6, -half - 0.05), (4.0, -half - 0.05), 0.05));
    let o = scenario("corridor", &posts, Point::new(6.0, 0.0), 60.0);
    assert!(o.min_clearance > 0.0, "{o:?}");
    assert!(o.reached, "{o:?}");
}

#[test]
fn symmetric_pair_of_obstacles() {
    let posts = [
        Post {
            x: 1.5,
            y: 0.35,
            r: 0.1,
        },
        Post {
            x: 1.5,
            y: -0.35,
            r: 0.1,
        },
    ];
    let o = scenario("symmetric pair", &posts, Point::new(4.0, 0.0), 60.0);
    assert!(o.min_clearance > 0.0, "{o:?}");
    assert!(o.reached, "{o:?}");
}

#[test]
fn u_shaped_pocket_in_front_of_the_goal() {
    let mut posts = wall((2.5, -1.0), (2.5, 1.0), 0.05);
    posts.extend(wall((1.0, 1.0), (2.5, 1.0), 0.05));
    posts.extend(wall((1.0, -1.0), (2.5, -1.0), 0.05));
    let o = scenario("pocket", &posts, Point::new(5.0, 0.0), 120.0);
    assert!(o.min_clearance > 0.0, "{o:?}");
    assert!(o.reached, "the pocket must be left: {o:?}");
    assert!(o.behaviours.contains(&Behaviour::Escape) || o.reached);
}

#[test]
fn backing_off_in_front_of_a_wall_with_a_post_beside_is_bounded_per_episode() {
    // The wall stands where the navigator's street turns blocked, a post beside the robot
    // lies inside its turning circle, the way in behind is known (its trail). The street
    // blocks, the rotation cannot start, the layer backs a step, the street opens, the
    // navigator drives forward into the same spot: the back-off/creep ping-pong of the BARN
    // runs (docs/barn, root cause 1). The back-off path of one episode must stay within
    // `backoff_max_m` however often forward steps come in between (the arbiter before this
    // bound backed 0.67 m here within 20 s, 0.1 m/s at a time), until the escape takes over.
    let c = config(NavMode::Reactive);
    // The wall where the navigator's street turns blocked, a post at the rear-left corner
    // inside the turning circle.
    let front = c.robot.laser_x_m + c.speed.dto_min_m;
    let mut posts = wall((front, -1.5), (front, 1.5), 0.03);
    posts.push(Post {
        x: -0.12,
        y: 0.29,
        r: 0.03,
    });
    let max = c.safety.backoff_max_m;
    let o = closed_loop_from_trail(&c, &posts, Point::new(3.0, 0.0), 20.0);
    report("wall with a post beside", NavMode::Reactive, &o);
    assert!(o.min_clearance > 0.0, "{o:?}");
    assert!(
        o.behaviours.contains(&Behaviour::BackOff),
        "the scenario must make it back off: {o:?}"
    );
    assert!(
        o.backed_m <= max + 0.05,
        "backed {:.2} m: {o:?}",
        o.backed_m
    );
}
