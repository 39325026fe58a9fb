//! Scenarios on virtual time, the whole stack against the simulated world: a post at the
//! corner while the robot must turn, a corridor just wider than the robot, a U-shaped pocket
//! in front of the goal, and the seed's symmetric pair of obstacles. None may collide; the
//! pocket must be left. In planner mode, a cup and a dead-end corridor across the way must be
//! left and the goal reached. Every run is recorded and must replay identically through the
//! same cores (`scout replay`). `cargo test -p scout --test scenarios`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "common/replayed.rs"]
mod replayed;

use scout_sim::World;
use scout_stack::SimReport;
use scout_types::Behaviour;
use scout_types::config::{Config, NavMode, PlannerGoal, TrackMode};

/// The defaults on exact wheels. With wheel slip (the simulator's default) the arbiter's
/// dead reckoning, which the planner maps on, drifts from the truth until the pose estimator
/// is wired in; these scenarios test the decisions, and the slipping field is measured by
/// `scout bench barn --field` and `scout sim` (docs/benchmarks.md, "Field simulator").
fn config() -> Config {
    let mut c = Config::default();
    c.gps.declination_deg = c.sim.declination_deg;
    c.sim.slip = false;
    c
}

fn world(toml: &str) -> World {
    World::from_toml(toml, "scenario.toml").unwrap()
}

fn run(w: World, seed: u64, timeout: f64) -> SimReport {
    run_with(w, config(), seed, timeout)
}

/// Every run is also recorded and replayed, and must replay identically.
fn run_with(w: World, config: Config, seed: u64, timeout: f64) -> SimReport {
    let r = replayed::run_replayed(w, config, seed, Vec::new(), timeout);
    eprintln!("{:?}", r.result);
    r
}

/// The defaults in planner mode, set explicitly so that these tests keep testing the planner
/// whatever the default mode is. The GPS and compass error models stay on (the defaults).
fn planner() -> Config {
    let mut c = config();
    c.nav.mode = NavMode::Planner;
    c
}

/// Runs `w` in planner mode for each seed: the goal must be reached within `timeout`, with
/// no contact, and the plan must have been followed on the way.
fn reaches_in_planner_mode(w: &World, seeds: std::ops::RangeInclusive<u64>, timeout: f64) {
    for seed in seeds {
        let r = run_with(w.clone(), planner(), seed, timeout);
        assert_ne!(r.result.result, "collision", "seed {seed}: {:?}", r.result);
        assert_eq!(r.result.result, "reached", "seed {seed}: {:?}", r.result);
        assert!(
            r.timeline
                .iter()
                .any(|s| s.behaviour == Behaviour::FollowingPlan),
            "seed {seed}: the plan was never followed"
        );
    }
}

#[test]
fn a_post_at_the_corner_while_turning_is_not_hit() {
    // Facing north, the goal due east: the shortest turn (right, clockwise) sweeps the
    // front-right corner (0.215, 0.25) through the post at (0.30, 0.15).
    let w = world(
        r#"
name = "corner-post"
start = { x = 0.0, y = 0.0, heading_deg = 0.0 }
goal = { x = 10.0, y = 0.5 }
circle = [ { x = 0.30, y = 0.15, r = 0.05 } ]
"#,
    );
    for seed in 1..=3 {
        let r = run(w.clone(), seed, 60.0);
        assert_ne!(r.result.result, "collision", "seed {seed}: {:?}", r.result);
        assert!(
            r.result.path_m > 1.0,
            "seed {seed}: it never got going: {:?}",
            r.result
        );
    }
}

#[test]
fn a_corridor_just_wider_than_the_robot_is_driven_without_touching() {
    // 0.60 m between the walls for a 0.43 m wide robot, 6 m long, behind a funnel.
    let w = world(
        r#"
name = "corridor"
start = { x = 0.0, y = 0.0, heading_deg = 0.0 }
goal = { x = 0.0, y = 12.0 }
wall = [
  { points = [[-3.0, 1.0], [-0.30, 2.5], [-0.30, 8.5]] },
  { points = [[3.0, 1.0], [0.30, 2.5], [0.30, 8.5]] },
]
"#,
    );
    for seed in 1..=2 {
        let r = run(w.clone(), seed, 90.0);
        assert_ne!(r.result.result, "collision", "seed {seed}: {:?}", r.result);
    }
}

#[test]
fn the_pocket_in_front_of_the_goal_is_left() {
    let w = World::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/worlds/dead_end.toml"),
    )
    .unwrap();
    let r = run(w, 1, 180.0);
    assert_ne!(r.result.result, "collision", "{:?}", r.result);
    // The hedge spans x −3.5..3.5, y 8..14 and opens toward the start.
    let last = r.status.pose;
    let inside = last.x.abs() < 3.5 && (8.0..14.0).contains(&last.y);
    assert!(
        !inside,
        "still in the pocket at ({:.1}, {:.1}): {:?}",
        last.x, last.y, r.result
    );
    assert_eq!(r.result.result, "reached", "{:?}", r.result);
}

#[test]
fn the_symmetric_pair_is_not_driven_into() {
    // Two posts either side of the line to the goal; the gap between them (0.40 m) is
    // narrower than the robot (0.43 m). Their pulls cancel in the fuzzy sums: each post
    // pushes the turn away from its side by as much as the other does.
    let w = world(
        r#"
name = "symmetric-pair"
start = { x = 0.0, y = 0.0, heading_deg = 0.0 }
goal = { x = 0.0, y = 12.0 }
circle = [ { x = -0.45, y = 5.0, r = 0.25 }, { x = 0.45, y = 5.0, r = 0.25 } ]
"#,
    );
    for seed in 1..=2 {
        let r = run(w.clone(), seed, 90.0);
        assert_ne!(r.result.result, "collision", "seed {seed}: {:?}", r.result);
    }
}

/// The BARN robot's configuration: `config/robots/jackal.toml` (0.508 × 0.430 m, 2 m/s,
/// 25 rad/s² turns) over the defaults.
fn jackal() -> Config {
    let profile =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/jackal.toml");
    scout_bench::barn::apply_profile(&config(), &profile).unwrap()
}

/// One BARN run (the rules of `scout bench barn`) of `world` with `config`.
fn barn_run(world: World, seed: u64, config: &Config) -> scout_bench::barn::WorldResult {
    let config = scout_bench::barn::barn_config(config, false);
    let summary = scout_bench::barn::barn(
        vec![world],
        &config,
        seed,
        1,
        &std::collections::HashMap::new(),
        None,
        scout_stack::Progress::Off,
    );
    let r = summary.per_world.into_iter().next().unwrap();
    eprintln!("{r:?}");
    r
}

/// The generated world where the BARN robot once hit a post: goal seeking spun it right at
/// ~4 rad/s beside a post, avoidance then turned it left, and the corner swept into the post
/// while the right turn unwound. The safety layer now checks that unwinding arc too. Both
/// sides of the fix are covered: no contact, and the goal is still reached.
#[test]
fn a_fast_turn_that_unwinds_toward_a_post_does_not_touch_it() {
    let config = jackal();
    let world =
        scout_sim::generate::generate_for(63, 23, config.robot.length_m, config.robot.width_m)
            .into_iter()
            .find(|w| w.name == "gen_23_62")
            .unwrap();
    let r = barn_run(world, 23, &config);
    assert!(r.min_clearance_m > 0.0, "{r:?}");
    assert_eq!(r.result, "reached", "{r:?}");
}

/// BARN world 197 with turn gains 3.5 (device seed 5): goal seeking spins the robot in place
/// at 4 rad/s toward a goal at 130°, the layer then stops it, and the next command (forward,
/// turning the other way) came while the wheels were still turning at 2.5 rad/s: the last
/// command *sent* was the stop, so the unwinding arc was not checked. The layer now follows
/// the robot's motion at its acceleration limits, not just the commands.
#[test]
fn a_stop_that_has_not_stopped_the_turn_yet_is_accounted_for() {
    let Some(dir) = scout_types::fixtures::dir("barn/worlds") else {
        return;
    };
    let world = World::load(&dir.join("world_197.txt")).unwrap();
    let mut config = jackal();
    config.arbiter.goal_turn_gain = 3.5;
    config.arbiter.avoid_turn_gain = 3.5;
    let r = barn_run(world, 5, &config);
    assert!(r.min_clearance_m > 0.0, "{r:?}");
    assert_eq!(r.result, "reached", "{r:?}");
}

/// A cup across the way: 4 m wide, 3 m deep, open toward the robot 3 m ahead, the goal 8 m
/// behind its bottom. The planner remembers the bottom and the sides once seen and leads
/// round a side; seeds 1, 2, 4, 5 and 6 reached the goal in 32–40 s (seed 3 in 64 s: it
/// turned in place at the mouth until the reactive layers took over for a while). In
/// reactive mode the robot wanders in and out of the cup: seeds 1–5 had not reached the goal
/// after 60 s (seeds 1–3 did after 69–104 s), and seed 6 touched a wall.
#[test]
fn planner_mode_leaves_a_cup_across_the_way() {
    let w = world(
        r#"
name = "cup"
start = { x = 0.0, y = 0.0, heading_deg = 0.0 }
goal = { x = 0.0, y = 14.0 }
wall = [ { points = [[-2.0, 3.0], [-2.0, 6.0], [2.0, 6.0], [2.0, 3.0]] } ]
"#,
    );
    reaches_in_planner_mode(&w, 1..=2, 60.0);
}

/// A dead-end corridor straight ahead: 1.1 m wide (the robot is 0.43 m), from 2 m to 6 m
/// ahead, leading toward the goal and closed at its far end, which the scanner sees from the
/// mouth. The planner goes round it; seeds 1–6 reached the goal in 32–37 s. In reactive
/// mode seeds 1–5 had not reached the goal after 60 s (seed 3 not even after 120 s), and
/// seed 6 touched a wall.
#[test]
fn planner_mode_goes_round_a_dead_end_corridor() {
    let w = world(
        r#"
name = "dead-end-corridor"
start = { x = 0.0, y = 0.0, heading_deg = 0.0 }
goal = { x = 0.0, y = 14.0 }
wall = [ { points = [[-0.55, 2.0], [-0.55, 6.0], [0.55, 6.0], [0.55, 2.0]] } ]
"#,
    );
    reaches_in_planner_mode(&w, 1..=2, 60.0);
}

/// Line tracking with `mission.planner_goal = "waypoint"` and a cup on the line from the
/// start to the goal: the planner is sent to the waypoint, not to the point steered at on
/// the line (which sits just behind the cup's bottom and held the robot in it), and goes
/// round the cup. GPS and compass errors on. Seed 1 reached the goal in 48.7 s; after the cup
/// it came back toward the line slowly (2.0 m mean offset 6 to 12 m past the cup, on fixes
/// whose error is 1.0 m rms), which is why "lookahead" stays the planner's default goal.
#[test]
fn a_line_through_a_cup_is_flown_round_it_with_the_planner_sent_to_the_waypoint() {
    let w = world(
        r#"
name = "cup-on-the-line"
start = { x = 0.0, y = 0.0, heading_deg = 0.0 }
goal = { x = 0.0, y = 22.0 }
wall = [ { points = [[-2.0, 3.0], [-2.0, 6.0], [2.0, 6.0], [2.0, 3.0]] } ]
"#,
    );
    for seed in 1..=2 {
        let mut c = planner();
        c.mission.track = TrackMode::Line;
        c.mission.planner_goal = PlannerGoal::Waypoint;
        let r = run_with(w.clone(), c, seed, 90.0);
        assert_eq!(r.result.result, "reached", "seed {seed}: {:?}", r.result);
        let widest = r.path.iter().map(|p| p.x.abs()).fold(0.0, f64::max);
        assert!(
            widest > 2.0,
            "seed {seed}: the cup was not gone round: {widest}"
        );
        assert!(r.result.xtrack_error_m.is_some(), "{:?}", r.result);
    }
}

/// Line tracking without the receiver's error (`sim.gps_noise = false`): the steering alone.
fn exact_gps(track: TrackMode) -> Config {
    let mut c = config();
    c.sim.gps_noise = false;
    c.mission.track = track;
    c
}

/// The mean |x| of the path where `y` is in `ys` (the line of the mission is x = 0).
fn mean_offset(r: &SimReport, ys: std::ops::Range<f64>) -> f64 {
    let xs: Vec<f64> = r
        .path
        .iter()
        .filter(|p| ys.contains(&p.y))
        .map(|p| p.x.abs())
        .collect();
    assert!(xs.len() > 10, "{} samples in {ys:?}", xs.len());
    xs.iter().sum::<f64>() / xs.len() as f64
}

#[test]
fn after_avoiding_an_obstacle_the_robot_rejoins_the_line() {
    // A hedge across the line from the start (0, 0) to the goal (0, 40), open on its east
    // end: the robot passes it 2 m east of the line. Tracking the line it turns back onto
    // it; aiming at the goal it closes the offset only as the goal comes near.
    let w = world(
        r#"
name = "hedge-on-the-line"
start = { x = 0.0, y = 0.0, heading_deg = 0.0 }
goal = { x = 0.0, y = 40.0 }
goal_radius = 1.0
box = [ { x = -1.5, y = 10.0, w = 4.0, h = 0.6 } ]
"#,
    );
    let line = run_with(w.clone(), exact_gps(TrackMode::Line), 1, 200.0);
    let direct = run_with(w, exact_gps(TrackMode::Direct), 1, 200.0);
    for r in [&line, &direct] {
        assert_eq!(r.result.result, "reached", "{:?}", r.result);
        let widest = r.path.iter().map(|p| p.x.abs()).fold(0.0, f64::max);
        assert!(widest > 0.8, "the hedge was not driven round: {widest}");
    }
    let (l, d) = (
        mean_offset(&line, 18.0..32.0),
        mean_offset(&direct, 18.0..32.0),
    );
    // The navigator steers on the pose estimate, whose heading the compass bias learning
    // moves by a degree or two early in a run: 0.28 m here, against 0.2 m on raw fixes.
    assert!(
        l < 0.35,
        "line tracking: {l:.2} m off the line from 18 to 32 m"
    );
    assert!(l < 0.6 * d, "line {l:.2} m against direct {d:.2} m");
    let x = line.result.xtrack_error_m.expect("a cross-track figure");
    let nav = line.result.xtrack_nav_m.expect("the navigator's own");
    assert!(x.max > 0.8 && x.rms < x.max, "{x:?}");
    // Exact fixes: the navigator's error is the truth's (within the antenna's lever and the
    // 5 Hz sampling).
    assert!((nav.rms - x.rms).abs() < 0.1, "{nav:?} against {x:?}");
    assert!(direct.result.xtrack_nav_m.is_none());
}

#[test]
fn the_field_loop_mission_is_flown_on_its_lines() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/missions/field_loop.gpx"
    );
    let bytes = std::fs::read(path).unwrap();
    let c = exact_gps(TrackMode::Line);
    let plan =
        scout_mission::parse(&bytes, scout_mission::Format::Gpx, c.gps.arrival_radius_m).unwrap();
    let mission = scout_types::Mission {
        waypoints: plan.points(),
        options: plan.options(),
        revision: 0,
    };
    let r = scout_stack::run_mission(World::default_world(), c, 1, mission, 300.0).unwrap();
    eprintln!("{:?}", r.result);
    assert_eq!(r.result.result, "reached", "{:?}", r.result);
    let x = r.result.xtrack_error_m.unwrap();
    // On the pose estimate (see the hedge test above): 0.30 m, against 0.25 m on raw fixes.
    assert!(x.rms < 0.35, "{x:?}");
    // The pause at the second waypoint: standing still for its 3 s, as GoalReached.
    let paused = r.timeline.windows(2).filter(|w| {
        w[0].behaviour == Behaviour::GoalReached && w[1].behaviour == Behaviour::GoalReached
    });
    let still_s = paused.map(|w| w[1].t - w[0].t).sum::<f64>();
    assert!((2.5..4.0).contains(&still_s), "{still_s} s of pause");
    // 77 m of legs, one at 0.3 m/s.
    assert!(
        r.result.path_m > 77.0 && r.result.path_m < 90.0,
        "{:?}",
        r.result
    );
}

/// The stump world (config/worlds/stump.toml): one stump on the straight line from the start
/// to the goal, which the laser and the ultrasonic sensors look over.
fn stump_world() -> World {
    World::from_toml(
        include_str!("../config/worlds/stump.toml"),
        "config/worlds/stump.toml",
    )
    .unwrap()
}

#[test]
fn a_stump_on_the_line_is_detected_backed_off_marked_and_gone_round() {
    for seed in 1..=2 {
        let r = run_with(stump_world(), planner(), seed, 120.0);
        let s = &r.result.stalls;
        // The sim held the wheels, and the stump is no collision.
        assert_eq!(r.result.result, "reached", "seed {seed}: {:?}", r.result);
        assert!(
            s.count >= 1,
            "seed {seed}: the stump never held the robot: {s:?}"
        );
        assert!(
            s.detected >= 1 && s.false_detections == 0,
            "seed {seed}: {s:?}"
        );
        assert!(s.mission_ended.is_none(), "seed {seed}: {s:?}");
        // Every stall detected within 2 s of the wheels being held.
        assert_eq!(s.delays_s.len() as u32, s.detected, "seed {seed}: {s:?}");
        assert!(s.delays_s.iter().all(|d| *d < 2.0), "seed {seed}: {s:?}");
        // It backed off after the stall.
        assert!(
            r.timeline.iter().any(|t| t.behaviour == Behaviour::BackOff),
            "seed {seed}: never backed off"
        );
    }
}

#[test]
fn three_stalls_end_the_mission_with_the_report() {
    let w = world(
        r#"
name = "open"
start = { x = 0.0, y = 0.0, heading_deg = 0.0 }
goal = { x = 0.0, y = 40.0 }
"#,
    );
    let faults = ["stall@4+3", "stall@10+3", "stall@16+3"]
        .iter()
        .map(|f| f.parse().unwrap())
        .collect();
    let r = replayed::run_replayed(w, planner(), 1, faults, 60.0);
    let s = &r.result.stalls;
    assert_eq!(r.result.result, "stalled", "{:?}", r.result);
    assert_eq!(s.detected, 3, "{s:?}");
    assert_eq!(s.count, 3, "{s:?}");
    assert!(s.delays_s.iter().all(|d| *d < 2.0), "{s:?}");
    let why = s.mission_ended.as_deref().unwrap_or_default();
    assert!(
        why.starts_with("mission ended: 3 stalls within 120 s"),
        "{why}"
    );
    // It ended well before the goal and stopped there.
    assert!(r.result.distance_to_goal_m > 10.0, "{:?}", r.result);
    let last = r.timeline.last().unwrap();
    assert!(last.wheels_stopped && last.behaviour == Behaviour::SafetyStop);
}
