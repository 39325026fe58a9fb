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
use scout_types::config::{Config, NavMode, RobotParams};
use scout_types::journal::{Core, Entry, Journal};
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
        Self::spawn_journaled(tracker, token, config, channels, Journal::off())
    }

    /// [`PlannerHandle::spawn`], recording each configuration taken and each plan made (with
    /// the scan and dead reckoning it was made on) in `journal`.
    pub fn spawn_journaled(
        tracker: &TaskTracker,
        token: CancellationToken,
        config: watch::Receiver<Arc<Config>>,
        channels: PlannerChannels,
        journal: Journal,
    ) -> Self {
        tracker.spawn(run(token.clone(), config, channels, journal));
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
    journal: Journal,
) {
    let cfg = config.borrow_and_update().clone();
    let mut turn = PlanTurn::new(&cfg);
    journal.record(|| Entry::Config {
        core: Core::Planner,
        config: cfg,
    });
    let mut config_open = true;
    let mut map_sent: Option<Stamp> = None;
    loop {
        tokio::select! {
            biased;
            _ = token.cancelled() => break,
            r = config.changed(), if config_open => {
                config_open = r.is_ok();
                let next = config.borrow_and_update().clone();
                if turn.set_config(&next) {
                    map_sent = None;
                }
                journal.record(|| Entry::Config { core: Core::Planner, config: next });
                continue;
            }
            r = ch.odometry.changed(), if turn.planning() => {
                if r.is_err() {
                    break;
                }
            }
        }
        let Some(odometry) = *ch.odometry.borrow_and_update() else {
            continue;
        };
        let scan = ch.scan.borrow().clone();
        let Some((scan, plan)) = turn.on_odometry(&odometry, scan) else {
            continue;
        };
        let plan = Arc::new(plan);
        ch.plan.send_replace(Some(plan.clone()));
        let stamp = plan.stamp;
        journal.record(|| Entry::Plan {
            scan,
            odometry,
            out: plan,
        });
        if map_sent.is_none_or(|t| stamp.saturating_duration_since(t) >= MAP_PERIOD) {
            map_sent = Some(stamp);
            ch.map
                .send_replace(Some(Arc::new(turn.planner.map_image())));
        }
    }
    tracing::debug!("planner stopped");
}

/// What the planner does with each input, without the channels: the actor runs it, and so
/// does a replay.
#[derive(Debug)]
pub struct PlanTurn {
    planner: Planner,
    robot: RobotParams,
    planning: bool,
    /// The scan last mapped: one plan per scan.
    mapped: Option<Stamp>,
    /// The stall mark last marked in the map (its `seq`).
    marked: Option<u32>,
    /// `mission.max_xtrack_m`: the band along the leg's line the search keeps within.
    xtrack_m: f64,
}

impl PlanTurn {
    /// A planner with an empty map for `config`.
    pub fn new(config: &Config) -> Self {
        Self {
            planner: Planner::new(&params_of(config), &config.robot),
            robot: config.robot.clone(),
            planning: config.nav.mode == NavMode::Planner,
            mapped: None,
            marked: None,
            xtrack_m: config.mission.max_xtrack_m,
        }
    }

    /// Takes a changed configuration; `true` when it started a new map (a new robot size or
    /// new planner parameters).
    pub fn set_config(&mut self, next: &Config) -> bool {
        let fresh = next.robot != self.robot || params_of(next) != *self.planner.params();
        if fresh {
            *self = Self::new(next);
        }
        self.planning = next.nav.mode == NavMode::Planner;
        self.xtrack_m = next.mission.max_xtrack_m;
        fresh
    }

    /// Whether it plans (`nav.mode = "planner"`).
    pub fn planning(&self) -> bool {
        self.planning
    }

    /// After a decision's dead reckoning: maps the scan that decision used (when `scan` is
    /// it and it was not mapped yet) and plans to the goal the decision saw.
    pub fn on_odometry(
        &mut self,
        odometry: &DeadReckoning,
        scan: Option<Arc<Scan>>,
    ) -> Option<(Arc<Scan>, Plan)> {
        // A stall's spot, once per stall (every dead reckoning after it carries it).
        if let Some(m) = odometry.stall
            && self.marked != Some(m.seq)
        {
            self.marked = Some(m.seq);
            self.planner.mark_lethal_disc([m.x, m.y], m.radius_m);
        }
        let (stamp, at_scan) = odometry.at_scan?;
        let scan = scan.filter(|s| s.stamp == stamp && self.mapped != Some(stamp))?;
        self.mapped = Some(stamp);
        self.planner.observe(&scan, at_scan);
        let plan = match odometry.goal {
            Some(goal) => {
                let line = odometry
                    .line
                    .and_then(|l| crate::search::LineCost::new(l, self.xtrack_m));
                self.planner.plan_along(odometry.pose, goal, line, stamp)
            }
            None => Plan::without_path(stamp, PlanState::NoGoal),
        };
        Some((scan, plan))
    }
}

/// The planner's parameters in `config`.
fn params_of(config: &Config) -> PlannerParams {
    config.planner.clone()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::CellState;
    use scout_types::StallMark;
    use scout_types::plan::OdomPose;

    fn odometry(stall: Option<StallMark>) -> DeadReckoning {
        DeadReckoning {
            stamp: Stamp::now(),
            pose: OdomPose {
                x: 0.0,
                y: 0.0,
                theta: 0.0,
            },
            at_scan: None,
            goal: Some([10.0, 0.0]),
            stall,
            line: None,
        }
    }

    #[test]
    fn a_stall_mark_is_pinned_in_the_map_once_per_stall() {
        let mut turn = PlanTurn::new(&Config::default());
        let mark = StallMark {
            seq: 1,
            x: 1.0,
            y: 0.0,
            radius_m: 0.25,
        };
        // No scan: no plan, but the mark is taken.
        assert!(turn.on_odometry(&odometry(Some(mark)), None).is_none());
        let map = turn.planner.map();
        assert_eq!(map.state_at(1.0, 0.0), CellState::Occupied);
        assert_eq!(map.state_at(1.2, 0.0), CellState::Occupied);
        assert_eq!(map.pinned().len(), 1);
        // Every later dead reckoning carries it: it is not pinned again.
        for _ in 0..5 {
            turn.on_odometry(&odometry(Some(mark)), None);
        }
        assert_eq!(turn.planner.map().pinned().len(), 1);
        // A new stall is a new mark.
        let next = StallMark {
            seq: 2,
            x: 3.0,
            ..mark
        };
        turn.on_odometry(&odometry(Some(next)), None);
        assert_eq!(turn.planner.map().pinned().len(), 2);
        assert_eq!(turn.planner.map().state_at(3.0, 0.0), CellState::Occupied);
        // None: nothing new.
        turn.on_odometry(&odometry(None), None);
        assert_eq!(turn.planner.map().pinned().len(), 2);
    }
}
