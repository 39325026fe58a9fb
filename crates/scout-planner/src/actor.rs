//! The planner actor: a thin shell that maps every new scan from the pose the arbiter
//! dead-reckoned for it, plans to the goal the arbiter saw, and publishes the [`Plan`].
//!
//! It wakes on the arbiter's [`DeadReckoning`], which follows each decision: the drive
//! command of a scan is out before the plan for the next one is searched, so planning never
//! delays the control path. It plans only in `nav.mode = "planner"`; in the other modes it
//! waits for a configuration that switches it on and costs nothing.
//!
//! It also publishes the map as an image, at most once per [`MAP_PERIOD`] of scan time and
//! always after the plan. The image is one byte per cell (400 × 400 at the default 20 m and
//! 5 cm), and drawing it reads every cell: at the scan rate that would be 2.4 MB/s copied,
//! sent to every dashboard and recorded, for a picture a person looks at and that changes
//! little between scans. The plan itself goes out on every scan.

use crate::{Planner, PlannerParams};
use scout_types::config::{Config, NavMode};
use scout_types::plan::{MapImage, Plan, PlanState};
use scout_types::{DeadReckoning, Scan, Stamp};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// What the planner reads and writes.
#[derive(Debug)]
pub struct PlannerChannels {
    pub scan: watch::Receiver<Option<Arc<Scan>>>,
    pub odometry: watch::Receiver<Option<DeadReckoning>>,
    pub plan: watch::Sender<Option<Arc<Plan>>>,
    /// The map for display, at most once per [`MAP_PERIOD`].
    pub map: watch::Sender<Option<Arc<MapImage>>>,
}

/// The least scan time between two map images (1 Hz).
pub const MAP_PERIOD: Duration = Duration::from_secs(1);

/// Handle of the running planner task.
#[derive(Debug, Clone)]
pub struct PlannerHandle {
    token: CancellationToken,
}

impl PlannerHandle {
    /// Spawns the planner on `tracker`; it runs until `token` is cancelled.
    pub fn spawn(
        tracker: &TaskTracker,
        token: CancellationToken,
        config: watch::Receiver<Arc<Config>>,
        channels: PlannerChannels,
    ) -> Self {
        tracker.spawn(run(token.clone(), config, channels));
        Self { token }
    }

    /// Stops the planner.
    pub fn shutdown(&self) {
        self.token.cancel();
    }
}

async fn run(
    token: CancellationToken,
    mut config: watch::Receiver<Arc<Config>>,
    mut ch: PlannerChannels,
) {
    let cfg = config.borrow_and_update().clone();
    let mut planner = Planner::new(&params_of(&cfg), &cfg.robot);
    let mut robot = cfg.robot.clone();
    let mut planning = cfg.nav.mode == NavMode::Planner;
    let mut config_open = true;
    let mut mapped: Option<Stamp> = None;
    let mut map_sent: Option<Stamp> = None;
    loop {
        tokio::select! {
            biased;
            _ = token.cancelled() => break,
            r = config.changed(), if config_open => {
                config_open = r.is_ok();
                let next = config.borrow_and_update().clone();
                // A new robot size or new planner parameters start a new map.
                if next.robot != robot || params_of(&next) != *planner.params() {
                    planner = Planner::new(&params_of(&next), &next.robot);
                    robot = next.robot.clone();
                    mapped = None;
                    map_sent = None;
                }
                planning = next.nav.mode == NavMode::Planner;
                continue;
            }
            r = ch.odometry.changed(), if planning => {
                if r.is_err() {
                    break;
                }
            }
        }
        let Some(odometry) = *ch.odometry.borrow_and_update() else {
            continue;
        };
        let scan = ch.scan.borrow().clone();
        let Some((stamp, at_scan)) = odometry.at_scan else {
            continue;
        };
        // One plan per scan, made on the scan the arbiter's decision used.
        let Some(scan) = scan.filter(|s| s.stamp == stamp && mapped != Some(stamp)) else {
            continue;
        };
        mapped = Some(stamp);
        planner.observe(&scan, at_scan);
        let plan = match odometry.goal {
            Some(goal) => planner.plan_to(odometry.pose, goal, stamp),
            None => Plan::without_path(stamp, PlanState::NoGoal),
        };
        ch.plan.send_replace(Some(Arc::new(plan)));
        if map_sent.is_none_or(|t| stamp.saturating_duration_since(t) >= MAP_PERIOD) {
            map_sent = Some(stamp);
            ch.map.send_replace(Some(Arc::new(planner.map_image())));
        }
    }
    tracing::debug!("planner stopped");
}

/// The planner's parameters in `config`.
fn params_of(config: &Config) -> PlannerParams {
    config.planner.clone()
}
