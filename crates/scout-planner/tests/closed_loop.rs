//! Closed loop at core level: ray-cast scans into `observe`, the robot moved 0.1 m toward the
//! carrot after each `plan` (exact kinematics, turning on the spot). A cup and a dead-end
//! corridor across the way to the goal, both of the trap worlds' kinds: the robot must reach
//! the goal, and its centre must never come within its half width of a wall.

mod common;

use common::{World, clearance, planner, pose};
use scout_types::Stamp;

const LASER: [f64; 2] = [0.12, 0.0];
const GOAL: [f64; 2] = [12.0, 0.0];

/// Drives until the goal is within 1 m; returns the steps taken and the least clearance.
fn drive(world: &World, max_steps: usize) -> (Option<usize>, f64) {
    let mut p = planner();
    let mut at = pose(0.0, 0.0, 0.0);
    let mut least = f64::INFINITY;
    for step in 0..max_steps {
        let (dx, dy) = (GOAL[0] - at.x, GOAL[1] - at.y);
        let dist = dx.hypot(dy);
        if dist < 1.0 {
            return (Some(step), least);
        }
        let rel = dy.atan2(dx) - at.theta;
        p.observe(&world.scan(at, LASER, Stamp::now()), at);
        let plan = p.plan(at, rel.sin().atan2(rel.cos()), dist, Stamp::now());
        common::step_to_carrot(&mut at, &plan);
        least = least.min(clearance(world, [at.x, at.y]));
    }
    (None, least)
}

#[test]
fn a_cup_across_the_way_is_left_and_not_re_entered() {
    // 3 m wide, 2 m deep, open toward the start, its bottom on the line to the goal.
    let world = World::default()
        .wall([4.0, -1.5], [4.0, 1.5])
        .wall([2.0, 1.5], [4.0, 1.5])
        .wall([2.0, -1.5], [4.0, -1.5]);
    let (steps, least) = drive(&world, 400);
    assert!(steps.is_some(), "goal not reached");
    assert!(least >= 0.2, "came within {least:.3} m of a wall");
}

#[test]
fn a_dead_end_corridor_ahead_is_left_by_its_mouth() {
    // 1.05 m wide, 3 m long, leading toward the goal and closed at its far end.
    let world = World::default()
        .wall([1.0, 0.525], [4.0, 0.525])
        .wall([1.0, -0.525], [4.0, -0.525])
        .wall([4.0, -0.525], [4.0, 0.525]);
    let (steps, least) = drive(&world, 400);
    assert!(steps.is_some(), "goal not reached");
    assert!(least >= 0.2, "came within {least:.3} m of a wall");
}
