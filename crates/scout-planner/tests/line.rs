//! Line tracking in the search: with the leg's line given, the path rejoins it and keeps
//! within `mission.max_xtrack_m` of it on open ground, goes round a cup or a wall that
//! stands on it and comes back toward it after; without a line the search is the one of
//! `plan_to`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{World, clearance, planner, pose};
use scout_planner::{LineCost, OdomPose, Plan, PlanState, Planner};
use scout_types::Stamp;
use scout_types::config::MissionParams;

const LASER: [f64; 2] = [0.12, 0.0];

fn band() -> f64 {
    MissionParams::default().max_xtrack_m
}

/// The line from `from` to `to` with the default band.
fn line(from: [f64; 2], to: [f64; 2]) -> LineCost {
    LineCost::new([from, to], band()).unwrap()
}

fn path_of(plan: &Plan) -> &[[f64; 2]] {
    assert_eq!(plan.state, PlanState::Ok, "{plan:?}");
    &plan.path
}

#[test]
fn the_line_cost_grows_with_the_distance_and_is_never_negative() {
    let l = line([0.0, 0.0], [10.0, 0.0]);
    assert_eq!(l.per_m([5.0, 0.0]), 0.0);
    // Inside the band the pull alone, beyond it steeper, and capped.
    let (a, b, c, far) = (
        l.per_m([5.0, 0.5]),
        l.per_m([5.0, -1.0]),
        l.per_m([5.0, 1.5]),
        l.per_m([5.0, 50.0]),
    );
    assert!(0.0 < a && a < b && b < c && c <= far, "{a} {b} {c} {far}");
    assert!((c - b) > (b - a), "{a} {b} {c}");
    assert_eq!(far, scout_planner::search::LINE_CAP as f32);
    // Beyond its ends the distance is to the end point.
    assert!((l.distance([-3.0, 4.0]) - 5.0).abs() < 1e-12);
    assert!((l.distance([13.0, -4.0]) - 5.0).abs() < 1e-12);
    // A line that is not finite is none; a point line is a point.
    assert!(LineCost::new([[0.0, f64::NAN], [1.0, 0.0]], 1.0).is_none());
    let p = LineCost::new([[1.0, 1.0], [1.0, 1.0]], f64::NAN).unwrap();
    assert!((p.distance([4.0, 5.0]) - 5.0).abs() < 1e-12);
    assert!(p.per_m([1.0, 1.0]) == 0.0);
}

#[test]
fn on_open_ground_the_path_rejoins_the_line_and_keeps_to_it() {
    // The robot 2 m left of a line along +x whose waypoint is 30 m ahead: straight at the
    // waypoint the path would stay about 2 m off across the whole window.
    let (from, to) = ([-5.0, -2.0], [30.0, -2.0]);
    let at = [0.0, 0.0];
    let mut direct = planner();
    World::default().draw(&mut direct, at, 6.0);
    let plain = direct.plan_to(pose(0.0, 0.0, 0.0), to, Stamp::now());
    let last = *path_of(&plain).last().unwrap();
    assert!(last[1] > -0.5, "straight at the waypoint: {last:?}");

    let mut p = planner();
    World::default().draw(&mut p, at, 6.0);
    let plan = p.plan_along(pose(0.0, 0.0, 0.0), to, Some(line(from, to)), Stamp::now());
    let l = line(from, to);
    let path = path_of(&plan);
    // Back within the band after a few metres, and within it from there on.
    let first_in = path
        .iter()
        .position(|q| l.distance(*q) <= band())
        .expect("never within the band");
    assert!(
        path[first_in][0] < 3.0,
        "rejoined only at {:?}",
        path[first_in]
    );
    for q in &path[first_in..] {
        assert!(l.distance(*q) <= band() + 1e-9, "{q:?} off the band");
    }
    let end = *path.last().unwrap();
    assert!(
        l.distance(end) < 0.5,
        "ends {end:?}, {} m off",
        l.distance(end)
    );
    // The plan's cost counts the line: dearer than the plain one's straight distance.
    assert!(plan.cost > plain.cost, "{} vs {}", plan.cost, plain.cost);
}

/// Drives toward `goal` along `line` (or without one) as `closed_loop.rs` does; returns the
/// poses and whether the goal came within 1 m.
fn drive(world: &World, goal: [f64; 2], line: Option<LineCost>) -> (Vec<[f64; 2]>, bool) {
    let mut p: Planner = planner();
    let mut at: OdomPose = pose(0.0, 0.0, 0.0);
    let mut trail = vec![[0.0, 0.0]];
    for _ in 0..600 {
        if (goal[0] - at.x).hypot(goal[1] - at.y) < 1.0 {
            return (trail, true);
        }
        p.observe(&world.scan(at, LASER, Stamp::now()), at);
        let plan = p.plan_along(at, goal, line, Stamp::now());
        common::step_to_carrot(&mut at, &plan);
        trail.push([at.x, at.y]);
    }
    (trail, false)
}

#[test]
fn a_cup_on_the_line_is_gone_round_and_the_line_rejoined_after_it() {
    // 3 m wide, 2 m deep, open toward the start, its bottom across the line.
    let world = World::default()
        .wall([4.0, -1.5], [4.0, 1.5])
        .wall([2.0, 1.5], [4.0, 1.5])
        .wall([2.0, -1.5], [4.0, -1.5]);
    let goal = [16.0, 0.0];
    let l = line([0.0, 0.0], goal);
    let (trail, reached) = drive(&world, goal, Some(l));
    assert!(reached, "goal not reached: ends at {:?}", trail.last());
    let least = trail
        .iter()
        .map(|q| clearance(&world, *q))
        .fold(f64::INFINITY, f64::min);
    assert!(least >= 0.2, "came within {least:.3} m of a wall");
    // It left the line to go round (the cup is 3 m wide) ...
    let widest = trail.iter().map(|q| q[1].abs()).fold(0.0, f64::max);
    assert!(widest > 1.5, "never went round: {widest}");
    // ... and is back near the line 3 m past the cup (within the band and a little: the
    // pull is gentle, see `LINE_CAP`), and within the band before the waypoint, while a
    // robot aiming straight at the waypoint is still about 2 m off 3 to 6 m past the cup.
    for q in trail.iter().filter(|q| q[0] >= 7.0) {
        assert!(
            l.distance(*q) <= band() + 0.3,
            "{q:?} off the line after the cup"
        );
    }
    for q in trail.iter().filter(|q| q[0] >= 13.0) {
        assert!(
            l.distance(*q) <= band(),
            "{q:?} off the band before the waypoint"
        );
    }
    let (direct, reached) = drive(&world, goal, None);
    assert!(reached);
    let off = direct
        .iter()
        .filter(|q| (7.0..10.0).contains(&q[0]))
        .map(|q| q[1].abs())
        .fold(0.0, f64::max);
    assert!(
        off > band() + 0.9,
        "without the line it cuts to the waypoint: {off}"
    );
}

#[test]
fn a_wall_across_the_line_is_passed_at_its_end_nearer_the_line() {
    // A wall 4 m long across the line, its lower end 1 m right of it: the way round by that
    // end is the one nearer the line.
    let world = World::default().wall([4.0, -1.0], [4.0, 3.0]);
    let goal = [16.0, 0.0];
    let l = line([0.0, 0.0], goal);
    let (trail, reached) = drive(&world, goal, Some(l));
    assert!(reached, "goal not reached: ends at {:?}", trail.last());
    let at_wall = trail
        .iter()
        .find(|q| q[0] >= 4.0)
        .copied()
        .unwrap_or_default();
    assert!(at_wall[1] < -1.0, "passed the wall at {at_wall:?}");
    // Round the end, the path keeps as near the line as the wall's end lets it (the
    // inflation beyond the end at 1 m), and is within the band before the waypoint.
    for q in trail.iter().filter(|q| q[0] >= 4.0) {
        assert!(
            l.distance(*q) <= band() + 0.5,
            "{q:?} off the line after the wall"
        );
    }
    for q in trail.iter().filter(|q| q[0] >= 13.0) {
        assert!(
            l.distance(*q) <= band(),
            "{q:?} off the band before the waypoint"
        );
    }
}
