//! How a simulated run ends: a headless run at the world's goal; a run with a dashboard goes on
//! after it (the robot waits for the next goal) until it is cancelled.
#![allow(clippy::expect_used)] // a test crate: its helpers expect too

use scout_sim::World;
use scout_stack::{Progress, RunSpec, SimReport, simulate};
use scout_types::config::Config;
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// Open ground with the goal 5 m ahead: a short run.
fn near_goal() -> World {
    World::from_toml(
        "name = \"near\"\n\
         datum = { lat = 51.0, lon = 7.0 }\n\
         start = { x = 0.0, y = 0.0, heading_deg = 0.0 }\n\
         goal = { x = 0.0, y = 5.0 }\n\
         goal_radius = 1.5\n",
        "<test world>",
    )
    .expect("the test world is valid")
}

fn spec(stop_at_goal: bool) -> RunSpec {
    let mut config = Config::default();
    config.sim.timeout_s = 120.0;
    RunSpec {
        world: near_goal(),
        config,
        seed: 3,
        faults: Vec::new(),
        telemetry: None,
        record: None,
        progress: Progress::Off,
        pace: None,
        stop_at_goal,
        mission: None,
    }
}

#[tokio::test(start_paused = true)]
async fn a_headless_run_ends_at_the_goal() {
    let report = simulate(spec(true), CancellationToken::new())
        .await
        .expect("the run starts");
    assert_eq!(report.result.result, "reached", "{:?}", report.result);
    assert!(report.result.time_s < 60.0, "{:?}", report.result);
}

#[tokio::test(start_paused = true)]
async fn a_run_that_waits_for_the_next_goal_goes_on_after_the_goal() {
    // Cancelled 60 simulated seconds in: far longer than the headless run above takes.
    let token = CancellationToken::new();
    let cancel = token.clone();
    let run = tokio::spawn(simulate(spec(false), token));
    tokio::time::sleep(Duration::from_secs(60)).await;
    cancel.cancel();
    let report: SimReport = run.await.expect("the run task").expect("the run starts");
    assert_eq!(report.result.result, "interrupted", "{:?}", report.result);
    assert!(report.result.time_s >= 59.0, "{:?}", report.result);
    // It went to the goal and waited there; the simulator never froze the robot. It arrives
    // by its fixes, which the simulated receiver puts off the truth, so "there" is within the
    // arrival radius plus the receiver's largest error of the run.
    assert!(report.status.outcome.is_none(), "{:?}", report.status);
    let fix_error = report.result.raw_fix_error_m.map_or(0.0, |e| e.max);
    let there = Config::default().gps.arrival_radius_m + fix_error;
    assert!(
        report.result.distance_to_goal_m < there,
        "the robot is {} m from the goal (arrival radius plus fix error: {there} m)",
        report.result.distance_to_goal_m
    );
}
