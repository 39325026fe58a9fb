//! The search on known-answer grids: a cup, a dead-end corridor, a wall with a side gap, no
//! path at all, and a robot standing inside the inflation. The robot is at the origin facing
//! +x, the goal 10 m ahead; the ground within 6 m is known free except for the walls.

mod common;

use common::{World, planner, pose};
use scout_planner::{Plan, PlanState, Planner, PlannerParams};
use scout_types::Stamp;

fn plan_in(world: &World, at: [f64; 2]) -> (Planner, Plan) {
    let mut p = planner();
    world.draw(&mut p, at, 6.0);
    let plan = p.plan(pose(at[0], at[1], 0.0), 0.0, 10.0, Stamp::now());
    (p, plan)
}

/// Every path point and every straight segment between them keeps out of lethal cells.
fn assert_clear(p: &Planner, plan: &Plan) {
    let g = p.grid();
    for w in plan.path.windows(2) {
        let (a, b) = (g.cell_of(w[0]), g.cell_of(w[1]));
        let (Some(a), Some(b)) = (a, b) else {
            panic!("path point outside the window: {w:?}");
        };
        assert!(
            g.segment_clear(a, b, g.lethal_d()),
            "segment {w:?} crosses an inflated cell"
        );
    }
    let Some(carrot) = plan.carrot else {
        panic!("a path without a carrot");
    };
    assert!(!g.lethal_at(carrot));
}

fn ok(plan: &Plan) {
    assert_eq!(plan.state, PlanState::Ok, "{plan:?}");
    assert!(plan.path.len() >= 2);
    assert!(
        plan.cost.is_finite() && plan.cost >= 10.0 - 1e-6,
        "cost {}",
        plan.cost
    );
}

#[test]
fn open_ground_goes_straight_for_the_goal() {
    let (p, plan) = plan_in(&World::default(), [0.0, 0.0]);
    ok(&plan);
    assert_clear(&p, &plan);
    let last = plan.path.last().copied().unwrap_or_default();
    assert!(last[0] > 4.8 && last[1].abs() < 0.1, "ends at {last:?}");
    let carrot = plan.carrot.unwrap_or_default();
    let carrot_m = PlannerParams::default().carrot_m;
    assert!(
        (carrot[0] - carrot_m).abs() < 0.16 && carrot[1].abs() < 0.06,
        "carrot {carrot:?}"
    );
    for w in plan.path.windows(2) {
        let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        assert!(d <= 0.15 + 1e-9, "points {d} m apart");
    }
}

#[test]
fn a_cup_is_left_round_its_side() {
    // Open toward the robot, which stands inside it; the bottom lies across the goal line.
    let world = World::default()
        .wall([2.0, -1.5], [2.0, 1.5])
        .wall([-0.5, 1.5], [2.0, 1.5])
        .wall([-0.5, -1.5], [2.0, -1.5]);
    let (p, plan) = plan_in(&world, [1.0, 0.0]);
    ok(&plan);
    assert_clear(&p, &plan);
    let min_x = plan.path.iter().map(|q| q[0]).fold(f64::INFINITY, f64::min);
    assert!(min_x < -0.5, "leaves by the mouth: min x {min_x}");
    let last = plan.path.last().copied().unwrap_or_default();
    assert!(last[0] > 2.0, "ends beyond the cup: {last:?}");
    // The carrot leads back out of the cup first.
    let carrot = plan.carrot.unwrap_or_default();
    assert!(carrot[0] < 1.0, "carrot {carrot:?}");
}

#[test]
fn a_dead_end_corridor_is_left_by_its_open_end() {
    let world = World::default()
        .wall([-0.5, 0.5], [3.5, 0.5])
        .wall([-0.5, -0.5], [3.5, -0.5])
        .wall([3.5, -0.5], [3.5, 0.5]);
    let (p, plan) = plan_in(&world, [0.5, 0.0]);
    ok(&plan);
    assert_clear(&p, &plan);
    let min_x = plan.path.iter().map(|q| q[0]).fold(f64::INFINITY, f64::min);
    assert!(min_x < -0.5, "backs out of the corridor: min x {min_x}");
    let last = plan.path.last().copied().unwrap_or_default();
    assert!(last[0] > 3.5, "ends beyond the corridor: {last:?}");
}

#[test]
fn a_wall_is_crossed_at_its_side_gap() {
    let world = World::default()
        .wall([2.0, -6.0], [2.0, 3.0])
        .wall([2.0, 3.8], [2.0, 6.0]);
    let (p, plan) = plan_in(&world, [0.0, 0.0]);
    ok(&plan);
    assert_clear(&p, &plan);
    let crossing = plan
        .path
        .windows(2)
        .find(|w| w[0][0] < 2.0 && w[1][0] >= 2.0)
        .map(|w| 0.5 * (w[0][1] + w[1][1]));
    let y = crossing.expect("the path crosses x = 2");
    assert!((3.1..=3.7).contains(&y), "crosses at y = {y}");
}

#[test]
fn an_enclosed_robot_gets_no_path_and_a_reason() {
    let world = World::default()
        .wall([-1.0, -1.0], [1.0, -1.0])
        .wall([1.0, -1.0], [1.0, 1.0])
        .wall([1.0, 1.0], [-1.0, 1.0])
        .wall([-1.0, 1.0], [-1.0, -1.0]);
    let (_, plan) = plan_in(&world, [0.0, 0.0]);
    match &plan.state {
        PlanState::NoPath { reason } => assert!(reason.contains("enclosed"), "{reason}"),
        other => panic!("expected no path, got {other:?}"),
    }
    assert!(plan.carrot.is_none() && plan.path.is_empty());
}

#[test]
fn a_robot_inside_the_inflation_still_gets_out() {
    // 10 cm from a wall on its left: well within the 0.215 m inflation.
    let world = World::default().wall([-3.0, 0.1], [3.0, 0.1]);
    let (p, plan) = plan_in(&world, [0.0, 0.0]);
    ok(&plan);
    let g = p.grid();
    // After the first few points the path is out of the inflation for good.
    let out = plan
        .path
        .iter()
        .position(|&q| !g.lethal_at(q))
        .expect("leaves the inflation");
    assert!(out <= 3, "leaves after {out} points");
    assert!(plan.path[out..].iter().all(|&q| !g.lethal_at(q)));
}

#[test]
fn a_robot_in_a_slot_narrower_than_itself_is_wedged() {
    let world = World::default()
        .wall([-2.0, 0.1], [2.0, 0.1])
        .wall([-2.0, -0.1], [2.0, -0.1]);
    let (_, plan) = plan_in(&world, [0.0, 0.0]);
    match &plan.state {
        PlanState::NoPath { reason } => assert!(reason.contains("wedged"), "{reason}"),
        other => panic!("expected no path, got {other:?}"),
    }
}

#[test]
fn no_goal_without_a_usable_goal() {
    let mut p = planner();
    let plan = p.plan(pose(0.0, 0.0, 0.0), f64::NAN, 3.0, Stamp::now());
    assert_eq!(plan.state, PlanState::NoGoal);
    let plan = p.plan(pose(0.0, 0.0, 0.0), 0.0, -1.0, Stamp::now());
    assert_eq!(plan.state, PlanState::NoGoal);
}

#[test]
fn a_goal_inside_the_window_is_reached() {
    let world = World::default();
    let mut p = planner();
    world.draw(&mut p, [0.0, 0.0], 6.0);
    let plan = p.plan(
        pose(0.0, 0.0, 0.0),
        std::f64::consts::FRAC_PI_2,
        2.0,
        Stamp::now(),
    );
    ok_short(&plan);
    let last = plan.path.last().copied().unwrap_or_default();
    assert!(
        last[0].abs() < 0.06 && (last[1] - 2.0).abs() < 0.06,
        "ends at {last:?}"
    );
}

fn ok_short(plan: &Plan) {
    assert_eq!(plan.state, PlanState::Ok, "{plan:?}");
    assert!((plan.cost - 2.0).abs() < 0.1, "cost {}", plan.cost);
}
