//! The fuzzy actor: a thin shell that feeds each new scan to the [`Navigator`] and publishes
//! the result. No decision is made here.

use crate::navigator::Navigator;
use scout_types::config::Config;
use scout_types::{Avoidance, Meters, Scan};
use std::sync::Arc;
use tokio::sync::watch;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// Handle of the running fuzzy navigator task.
#[derive(Debug, Clone)]
pub struct FuzzyHandle {
    token: CancellationToken,
}

impl FuzzyHandle {
    /// Spawns the navigator on `tracker`. It computes one [`Avoidance`] per new scan on
    /// `scan_rx` (a `watch`: a scan that was replaced before the task got to it is skipped,
    /// never queued) and publishes it on `avoid_tx`. Parameters are re-read whenever
    /// `config` changes; the turn direction of a blocked street survives the change.
    ///
    /// Ends on cancellation of `token`, or when the scan sender is dropped.
    pub fn spawn(
        tracker: &TaskTracker,
        token: CancellationToken,
        config: watch::Receiver<Arc<Config>>,
        scan_rx: watch::Receiver<Option<Arc<Scan>>>,
        avoid_tx: watch::Sender<Option<Avoidance>>,
    ) -> FuzzyHandle {
        let task_token = token.clone();
        tracker.spawn(run(task_token, config, scan_rx, avoid_tx));
        FuzzyHandle { token }
    }

    /// Asks the task to stop (the same as cancelling the token it was spawned with).
    pub fn stop(&self) {
        self.token.cancel();
    }
}

fn navigator_for(config: &Config) -> Navigator {
    Navigator::new(
        &config.fuzzy,
        &config.speed,
        Meters(config.laser.max_range_m),
    )
}

async fn run(
    token: CancellationToken,
    mut config: watch::Receiver<Arc<Config>>,
    mut scan_rx: watch::Receiver<Option<Arc<Scan>>>,
    avoid_tx: watch::Sender<Option<Avoidance>>,
) {
    let mut nav = navigator_for(&config.borrow_and_update());
    // When the config sender is gone the last config stays in force.
    let mut config_open = true;
    tracing::debug!("fuzzy navigator started");
    loop {
        tokio::select! {
            biased;
            () = token.cancelled() => break,
            changed = config.changed(), if config_open => {
                if changed.is_err() {
                    config_open = false;
                    continue;
                }
                let c = config.borrow_and_update().clone();
                let max_range = Meters(c.laser.max_range_m);
                if nav.params_differ(&c.fuzzy, &c.speed, max_range) {
                    nav.set_params(&c.fuzzy, &c.speed, max_range);
                    tracing::info!(
                        k_a = c.fuzzy.k_a, k_b = c.fuzzy.k_b, d_mm = c.fuzzy.d_mm,
                        fov_deg = c.fuzzy.fov_deg, "fuzzy parameters changed"
                    );
                }
            }
            changed = scan_rx.changed() => {
                if changed.is_err() {
                    tracing::debug!("scan channel closed; fuzzy navigator ends");
                    break;
                }
                // Clone the Arc only, so the laser driver is never blocked on our borrow.
                let scan = scan_rx.borrow_and_update().clone();
                if let Some(scan) = scan {
                    let out = nav.step(&scan);
                    avoid_tx.send_replace(Some(out));
                }
            }
        }
    }
    tracing::debug!("fuzzy navigator stopped");
}
