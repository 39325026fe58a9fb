//! The planner actor on paused time: a scan and the arbiter's dead reckoning for it give one
//! plan stamped with that scan; a repeated dead reckoning of the same scan gives none; in
//! reactive mode it plans nothing until the configuration switches it to planner mode; the
//! map image goes out with the first plan and then at most once per second; it stops on
//! cancellation.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{World, pose};
use scout_planner::actor::MAP_PERIOD;
use scout_planner::{MapImage, OdomPose, Plan, PlanState, PlannerChannels, PlannerHandle};
use scout_types::config::{Config, NavMode};
use scout_types::{DeadReckoning, Scan, Stamp};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use tokio::time::{Instant, sleep, timeout};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// One scan period of the TiM310 (15 Hz).
const PERIOD: Duration = Duration::from_micros(66_667);
/// The goal in the odometry frame: 8 m ahead of the start, behind the wall.
const GOAL: [f64; 2] = [8.0, 0.0];

fn config(mode: NavMode) -> Config {
    let mut c = Config::default();
    c.nav.mode = mode;
    c
}

/// A wall 2 m ahead across the way to the goal, 2 m wide.
fn world() -> World {
    World::default().wall([2.0, -1.0], [2.0, 1.0])
}

/// The planner actor with its channels held by the test.
struct Rig {
    config: watch::Sender<Arc<Config>>,
    scan: watch::Sender<Option<Arc<Scan>>>,
    odometry: watch::Sender<Option<DeadReckoning>>,
    plan: watch::Receiver<Option<Arc<Plan>>>,
    map: watch::Receiver<Option<Arc<MapImage>>>,
    token: CancellationToken,
    tracker: TaskTracker,
}

fn rig(mode: NavMode) -> Rig {
    let (config_tx, config_rx) = watch::channel(Arc::new(config(mode)));
    let (scan_tx, scan_rx) = watch::channel(None);
    let (odometry_tx, odometry_rx) = watch::channel(None);
    let (plan_tx, plan_rx) = watch::channel(None);
    let (map_tx, map_rx) = watch::channel(None);
    let tracker = TaskTracker::new();
    let token = CancellationToken::new();
    PlannerHandle::spawn(
        &tracker,
        token.clone(),
        config_rx,
        PlannerChannels {
            scan: scan_rx,
            odometry: odometry_rx,
            plan: plan_tx,
            map: map_tx,
        },
    );
    Rig {
        config: config_tx,
        scan: scan_tx,
        odometry: odometry_tx,
        plan: plan_rx,
        map: map_rx,
        token,
        tracker,
    }
}

impl Rig {
    /// A new scan of the world from `at`, stamped now; returns its stamp.
    fn scan_from(&self, at: OdomPose) -> Stamp {
        let robot = &self.config.borrow().robot;
        let laser = [robot.laser_x_m, robot.laser_y_m];
        let stamp = Instant::now();
        self.scan
            .send_replace(Some(Arc::new(world().scan(at, laser, stamp))));
        stamp
    }

    /// The arbiter's dead reckoning after deciding on the scan of `stamp`, taken at `at`.
    fn reckon(&self, stamp: Stamp, at: OdomPose, goal: Option<[f64; 2]>) {
        self.odometry.send_replace(Some(DeadReckoning {
            stamp: Instant::now(),
            pose: at,
            at_scan: Some((stamp, at)),
            goal,
            stall: None,
            line: None,
        }));
    }

    /// The next plan published within a few scan periods, if any.
    async fn next_plan(&mut self) -> Option<Arc<Plan>> {
        timeout(5 * PERIOD, self.plan.changed()).await.ok()?.ok()?;
        self.plan.borrow_and_update().clone()
    }

    /// Waits past a few scan periods and says whether a plan was published meanwhile.
    async fn planned_meanwhile(&mut self) -> bool {
        sleep(5 * PERIOD).await;
        self.plan.has_changed().unwrap()
    }

    fn set_mode(&self, mode: NavMode) {
        self.config.send_replace(Arc::new(config(mode)));
    }
}

#[tokio::test(start_paused = true)]
async fn a_scan_and_its_dead_reckoning_give_a_plan_with_the_scans_stamp() {
    let mut r = rig(NavMode::Planner);
    let at = pose(0.0, 0.0, 0.0);
    let stamp = r.scan_from(at);
    sleep(Duration::from_millis(2)).await;
    r.reckon(stamp, at, Some(GOAL));
    let plan = r.next_plan().await.expect("a plan");
    assert_eq!(plan.stamp, stamp, "stamped with the scan it was made on");
    assert_eq!(plan.state, PlanState::Ok, "{plan:?}");
    assert!(plan.carrot.is_some(), "{plan:?}");
    // The path goes round the wall seen in the scan, not through it.
    assert!(
        plan.path
            .iter()
            .all(|p| !((p[0] - 2.0).abs() < 0.25 && p[1].abs() < 1.2)),
        "{:?}",
        plan.path
    );
    assert!(
        plan.path.iter().any(|p| p[1].abs() >= 1.2),
        "{:?}",
        plan.path
    );
    r.token.cancel();
}

#[tokio::test(start_paused = true)]
async fn one_plan_per_scan() {
    let mut r = rig(NavMode::Planner);
    let at = pose(0.0, 0.0, 0.0);
    let first = r.scan_from(at);
    r.reckon(first, at, Some(GOAL));
    assert_eq!(r.next_plan().await.expect("a plan").stamp, first);
    // The arbiter reckons again (a tick without a new scan): the same scan, no new plan.
    sleep(PERIOD / 2).await;
    r.reckon(first, pose(0.02, 0.0, 0.0), Some(GOAL));
    assert!(
        !r.planned_meanwhile().await,
        "a second plan for the same scan"
    );
    // A dead reckoning for a scan that is no longer the latest gives none either.
    let second = r.scan_from(at);
    r.reckon(first, at, Some(GOAL));
    assert!(!r.planned_meanwhile().await, "a plan for a superseded scan");
    // The decision on the new scan does.
    r.reckon(second, pose(0.05, 0.0, 0.0), Some(GOAL));
    let plan = r.next_plan().await.expect("a plan for the new scan");
    assert_eq!(plan.stamp, second);
    assert!(!r.planned_meanwhile().await, "one plan only");
    r.token.cancel();
}

#[tokio::test(start_paused = true)]
async fn without_a_goal_the_plan_says_so() {
    let mut r = rig(NavMode::Planner);
    let at = pose(0.0, 0.0, 0.0);
    let stamp = r.scan_from(at);
    r.reckon(stamp, at, None);
    let plan = r.next_plan().await.expect("a plan");
    assert_eq!(plan.stamp, stamp);
    assert_eq!(plan.state, PlanState::NoGoal);
    assert!(plan.carrot.is_none() && plan.path.is_empty(), "{plan:?}");
    r.token.cancel();
}

#[tokio::test(start_paused = true)]
async fn nothing_is_planned_in_reactive_mode() {
    let mut r = rig(NavMode::Reactive);
    let at = pose(0.0, 0.0, 0.0);
    for _ in 0..10 {
        let stamp = r.scan_from(at);
        r.reckon(stamp, at, Some(GOAL));
        sleep(PERIOD).await;
    }
    assert!(!r.planned_meanwhile().await);
    assert!(r.plan.borrow().is_none());
    r.token.cancel();
}

#[tokio::test(start_paused = true)]
async fn planning_follows_the_configured_mode() {
    let mut r = rig(NavMode::Reactive);
    let at = pose(0.0, 0.0, 0.0);
    let stamp = r.scan_from(at);
    r.reckon(stamp, at, Some(GOAL));
    assert!(!r.planned_meanwhile().await, "planned in reactive mode");

    r.set_mode(NavMode::Planner);
    sleep(PERIOD).await;
    let stamp = r.scan_from(at);
    r.reckon(stamp, at, Some(GOAL));
    // Whatever it made of the dead reckoning it saw before the switch, the new scan's plan
    // follows.
    let plan = loop {
        let plan = r.next_plan().await.expect("planning after the switch");
        if plan.stamp == stamp {
            break plan;
        }
    };
    assert_eq!(plan.state, PlanState::Ok, "{plan:?}");

    r.set_mode(NavMode::Reactive);
    sleep(PERIOD).await;
    r.plan.borrow_and_update();
    let stamp = r.scan_from(at);
    r.reckon(stamp, at, Some(GOAL));
    assert!(!r.planned_meanwhile().await, "planned after switching back");
    r.token.cancel();
}

#[tokio::test(start_paused = true)]
async fn the_map_goes_out_with_the_first_plan_then_once_per_period() {
    let mut r = rig(NavMode::Planner);
    let at = pose(0.0, 0.0, 0.0);
    let first = r.scan_from(at);
    r.reckon(first, at, Some(GOAL));
    r.next_plan().await.expect("a plan");
    assert!(r.map.has_changed().unwrap(), "no map with the first plan");
    let image = r.map.borrow_and_update().clone().expect("a map");
    assert!(image.width > 0 && image.cells.len() == (image.width * image.height) as usize);
    assert!(image.cells.contains(&MapImage::UNKNOWN), "never-seen cells");
    assert!(
        image.cells.iter().any(|&c| c > MapImage::UNKNOWN),
        "the wall is in it"
    );
    // Scans at 15 Hz: a plan on each, the next map only a period of scan time later.
    let mut maps = Vec::new();
    for _ in 0..31 {
        sleep(PERIOD).await;
        let stamp = r.scan_from(at);
        r.reckon(stamp, at, Some(GOAL));
        assert_eq!(r.next_plan().await.expect("a plan").stamp, stamp);
        if r.map.has_changed().unwrap() {
            r.map.borrow_and_update();
            maps.push(stamp);
        }
    }
    assert_eq!(maps.len(), 2, "{maps:?}");
    assert!(maps[0] - first >= MAP_PERIOD && maps[0] - first < MAP_PERIOD + PERIOD);
    assert!(maps[1] - maps[0] >= MAP_PERIOD && maps[1] - maps[0] < MAP_PERIOD + PERIOD);
    r.token.cancel();
}

#[tokio::test(start_paused = true)]
async fn stops_on_cancellation() {
    let r = rig(NavMode::Planner);
    sleep(PERIOD).await;
    r.token.cancel();
    r.tracker.close();
    timeout(Duration::from_millis(10), r.tracker.wait())
        .await
        .expect("stopped");
}
