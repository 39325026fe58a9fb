//! The pose actor: a thin shell that hands the drive commands, the sensor frames and the
//! judged fixes to the [`Estimator`] and publishes its estimate after each, and when an input
//! turns stale (the estimator's deadline).

use crate::estimator::Estimator;
use crate::params::EstimatorParams;
use scout_types::config::Config;
use scout_types::journal::{Core, Entry, Journal, PoseInput};
use scout_types::pose::PoseEstimate;
use scout_types::timer::sleep_until;
use scout_types::{DriveCommand, GpsFix, Sensors, Stamp};
use std::sync::Arc;
use tokio::sync::watch;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// The channels the pose actor reads and writes.
#[derive(Debug)]
pub struct PoseChannels {
    /// The arbiter's drive commands: the wheel speeds of the process model.
    pub drive: watch::Receiver<DriveCommand>,
    /// The board's sensor frames: compass and motor current.
    pub sensors: watch::Receiver<Option<Sensors>>,
    /// Every judged fix; only trusted ones enter the estimate.
    pub fix: watch::Receiver<Option<GpsFix>>,
    /// The estimate, `None` until a fix and a compass reading have come.
    pub pose: watch::Sender<Option<PoseEstimate>>,
}

/// Handle of a running pose actor.
#[derive(Debug, Clone)]
pub struct PoseHandle {
    token: CancellationToken,
}

impl PoseHandle {
    /// Starts the actor on `tracker`; it ends when `token` is cancelled.
    pub fn spawn(
        tracker: &TaskTracker,
        token: CancellationToken,
        config: watch::Receiver<Arc<Config>>,
        channels: PoseChannels,
    ) -> Self {
        Self::spawn_journaled(tracker, token, config, channels, Journal::off())
    }

    /// [`PoseHandle::spawn`], recording every input the estimator takes (with the estimate
    /// it gave) and every configuration in `journal`, so `scout replay` reruns the estimator.
    pub fn spawn_journaled(
        tracker: &TaskTracker,
        token: CancellationToken,
        config: watch::Receiver<Arc<Config>>,
        channels: PoseChannels,
        journal: Journal,
    ) -> Self {
        let params = EstimatorParams::from_config(&config.borrow());
        let actor = Actor {
            token: token.clone(),
            config,
            channels,
            estimator: Estimator::new(params),
            journal,
        };
        tracker.spawn(actor.run());
        Self { token }
    }

    /// Stops the actor (the same as cancelling its token).
    pub fn shutdown(&self) {
        self.token.cancel();
    }
}

struct Actor {
    token: CancellationToken,
    config: watch::Receiver<Arc<Config>>,
    channels: PoseChannels,
    estimator: Estimator,
    journal: Journal,
}

impl Actor {
    async fn run(mut self) {
        let first = self.config.borrow_and_update().clone();
        self.journal.record(|| Entry::Config {
            core: Core::Pose,
            config: first,
        });
        let (mut drive_open, mut sensors_open, mut fix_open, mut config_open) =
            (true, true, true, true);
        loop {
            let deadline = self.estimator.next_deadline();
            let ch = &mut self.channels;
            let input = tokio::select! {
                biased;
                () = self.token.cancelled() => break,
                r = self.config.changed(), if config_open => {
                    match r {
                        Ok(()) => {
                            let next = self.config.borrow_and_update().clone();
                            self.estimator.set_params(EstimatorParams::from_config(&next));
                            self.journal.record(|| Entry::Config { core: Core::Pose, config: next });
                        }
                        Err(_) => config_open = false,
                    }
                    continue;
                }
                r = ch.drive.changed(), if drive_open => match r {
                    Ok(()) => PoseInput::Drive(*ch.drive.borrow_and_update()),
                    Err(_) => { drive_open = false; continue; }
                },
                r = ch.sensors.changed(), if sensors_open => match r {
                    Ok(()) => match *ch.sensors.borrow_and_update() {
                        Some(s) => PoseInput::Sensors(s),
                        None => continue,
                    },
                    Err(_) => { sensors_open = false; continue; }
                },
                r = ch.fix.changed(), if fix_open => match r {
                    Ok(()) => match ch.fix.borrow_and_update().clone() {
                        Some(f) => PoseInput::Fix(f),
                        None => continue,
                    },
                    Err(_) => { fix_open = false; continue; }
                },
                () = sleep_until(deadline) => PoseInput::Tick,
            };
            let now = Stamp::now();
            let (estimate, refused) = self.estimator.take(&input, now);
            if let Some(e) = refused {
                // Counted in the estimate's counters; the log says which.
                tracing::debug!(error = %e, "pose input refused");
            }
            self.journal.record(|| Entry::Pose {
                now,
                input,
                out: estimate.clone(),
            });
            if estimate.is_some() {
                self.channels.pose.send_replace(estimate);
            }
        }
        tracing::debug!("pose actor stopped");
    }
}
