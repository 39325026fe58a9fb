//! The fuzzy actor: a thin shell that feeds each new scan to the [`Navigator`], with the
//! preferred direction of [`preferred_direction`], and publishes the result. No decision is
//! made here.

use crate::navigator::Navigator;
use crate::prefer::preferred_direction;
use scout_types::config::Config;
use scout_types::journal::{Core, Entry, Journal};
use scout_types::plan::Plan;
use scout_types::{Avoidance, DeadReckoning, Meters, Scan, Stamp};
use std::sync::Arc;
use tokio::sync::watch;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// What the fuzzy navigator reads and writes.
#[derive(Debug)]
pub struct FuzzyChannels {
    /// The scans; each new one is evaluated.
    pub scan: watch::Receiver<Option<Arc<Scan>>>,
    /// The local planner's plan, read (not waited on) at each scan.
    pub plan: watch::Receiver<Option<Arc<Plan>>>,
    /// The arbiter's dead reckoning, read at each scan.
    pub odometry: watch::Receiver<Option<DeadReckoning>>,
    pub avoidance: watch::Sender<Option<Avoidance>>,
}

/// Handle of the running fuzzy navigator task.
#[derive(Debug, Clone)]
pub struct FuzzyHandle {
    token: CancellationToken,
}

impl FuzzyHandle {
    /// Spawns the navigator on `tracker`. It computes one [`Avoidance`] per new scan on
    /// `channels.scan` (a `watch`: a scan that was replaced before the task got to it is
    /// skipped, never queued) and publishes it on `channels.avoidance`. Parameters are
    /// re-read whenever `config` changes; the turn direction of a blocked street survives
    /// the change.
    ///
    /// Ends on cancellation of `token`, or when the scan sender is dropped.
    pub fn spawn(
        tracker: &TaskTracker,
        token: CancellationToken,
        config: watch::Receiver<Arc<Config>>,
        channels: FuzzyChannels,
    ) -> FuzzyHandle {
        Self::spawn_journaled(tracker, token, config, channels, Journal::off())
    }

    /// [`FuzzyHandle::spawn`], recording each configuration taken and each scan evaluated
    /// (with the plan and dead reckoning it read) in `journal`.
    pub fn spawn_journaled(
        tracker: &TaskTracker,
        token: CancellationToken,
        config: watch::Receiver<Arc<Config>>,
        channels: FuzzyChannels,
        journal: Journal,
    ) -> FuzzyHandle {
        let task_token = token.clone();
        tracker.spawn(run(task_token, config, channels, journal));
        FuzzyHandle { token }
    }

    /// Asks the task to stop (the same as cancelling the token it was spawned with).
    pub fn shutdown(&self) {
        self.token.cancel();
    }
}

/// A navigator with the parameters of `config`.
pub fn navigator_for(config: &Config) -> Navigator {
    Navigator::new(
        &config.fuzzy,
        &config.speed,
        Meters(config.laser.max_range_m),
    )
}

/// Takes the parameters of a changed `config`; `false` when they are the same as before
/// (the navigator, and the turn it committed to, are left alone).
pub fn apply_config(nav: &mut Navigator, config: &Config) -> bool {
    let max_range = Meters(config.laser.max_range_m);
    if !nav.params_differ(&config.fuzzy, &config.speed, max_range) {
        return false;
    }
    nav.set_params(&config.fuzzy, &config.speed, max_range);
    true
}

/// One scan through the navigator, toward the direction the plan and the dead reckoning
/// prefer: what the actor does with each new scan, and what a replay does with a recorded one.
pub fn evaluate(
    nav: &mut Navigator,
    config: &Config,
    scan: &Scan,
    plan: Option<&Plan>,
    odometry: Option<&DeadReckoning>,
) -> Avoidance {
    let preferred = preferred_direction(
        config.nav.mode,
        plan,
        odometry,
        scan.stamp,
        config.arbiter.stale_scan_s(),
    );
    nav.step_toward(scan, preferred)
}

async fn run(
    token: CancellationToken,
    mut config: watch::Receiver<Arc<Config>>,
    channels: FuzzyChannels,
    journal: Journal,
) {
    let FuzzyChannels {
        scan: mut scan_rx,
        plan: plan_rx,
        odometry: odometry_rx,
        avoidance: avoid_tx,
    } = channels;
    let first = config.borrow_and_update().clone();
    let mut nav = navigator_for(&first);
    journal.record(|| Entry::Config {
        core: Core::Fuzzy,
        config: first,
    });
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
                journal.record(|| Entry::Config { core: Core::Fuzzy, config: c.clone() });
                if apply_config(&mut nav, &c) {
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
                    let c = config.borrow().clone();
                    let plan = plan_rx.borrow().clone();
                    let odometry = *odometry_rx.borrow();
                    let mut out = evaluate(&mut nav, &c, &scan, plan.as_deref(), odometry.as_ref());
                    out.computed = Stamp::now();
                    avoid_tx.send_replace(Some(out));
                    journal.record(|| Entry::Avoid { scan, plan, odometry, out });
                }
            }
        }
    }
    tracing::debug!("fuzzy navigator stopped");
}

#[cfg(test)]
mod tests {
    use super::*;
    use scout_types::{Radians, ScanDeviceInfo, Stamp, Turn};
    use std::time::Duration;
    use tokio_test::{assert_pending, assert_ready};

    struct Rig {
        tracker: TaskTracker,
        token: CancellationToken,
        config_tx: watch::Sender<Arc<Config>>,
        scan_tx: watch::Sender<Option<Arc<Scan>>>,
        plan_tx: watch::Sender<Option<Arc<Plan>>>,
        odometry_tx: watch::Sender<Option<DeadReckoning>>,
        avoid_rx: watch::Receiver<Option<Avoidance>>,
    }

    fn rig() -> Rig {
        let tracker = TaskTracker::new();
        let token = CancellationToken::new();
        let (config_tx, config_rx) = watch::channel(Arc::new(Config::default()));
        let (scan_tx, scan_rx) = watch::channel(None);
        let (avoid_tx, avoid_rx) = watch::channel(None);
        let (plan_tx, plan_rx) = watch::channel(None);
        let (odometry_tx, odometry_rx) = watch::channel(None);
        let channels = FuzzyChannels {
            scan: scan_rx,
            plan: plan_rx,
            odometry: odometry_rx,
            avoidance: avoid_tx,
        };
        let _handle = FuzzyHandle::spawn(&tracker, token.clone(), config_rx, channels);
        Rig {
            tracker,
            token,
            config_tx,
            scan_tx,
            plan_tx,
            odometry_tx,
            avoid_rx,
        }
    }

    /// An obstacle on the right at `r` metres, scan counter `n`.
    fn scan(n: u16, r: f32) -> Arc<Scan> {
        Arc::new(Scan {
            stamp: Stamp::now(),
            angle_min: Radians::from_deg(-135.0),
            angle_step: Radians::from_deg(1.0),
            ranges_m: (0..271)
                .map(|i| if (70..=110).contains(&i) { r } else { 0.0 })
                .collect(),
            masked: Vec::new(),
            max_range: Meters(4.0),
            device: ScanDeviceInfo {
                scan_counter: n,
                ..Default::default()
            },
        })
    }

    /// A wall 0.3 m ahead with free space on the left (`left`) or right.
    fn wall(n: u16, left: bool) -> Arc<Scan> {
        let mut s = (*scan(n, 0.0)).clone();
        for (i, r) in s.ranges_m.iter_mut().enumerate() {
            let deg = i as f64 - 135.0;
            let open = if left { deg > 40.0 } else { deg < -40.0 };
            let c = deg.to_radians().cos();
            if c > 0.2 && !open {
                *r = (0.3 / c) as f32;
            }
        }
        Arc::new(s)
    }

    #[tokio::test(start_paused = true)]
    async fn one_output_per_new_scan() {
        let mut r = rig();
        // Nothing before the first scan, however long we wait.
        tokio::time::sleep(Duration::from_secs(1)).await;
        assert!(!r.avoid_rx.has_changed().unwrap());
        assert_eq!(*r.avoid_rx.borrow(), None);
        for n in 1..=5u16 {
            r.scan_tx.send_replace(Some(scan(n, 0.8)));
            r.avoid_rx.changed().await.unwrap();
            let a = r.avoid_rx.borrow_and_update().unwrap();
            assert_eq!(a.scan_counter, n);
            assert!(a.gamma.0 > 0.0, "obstacle right: steer left");
            // No second output for the same scan.
            tokio::time::sleep(Duration::from_millis(66)).await;
            assert!(!r.avoid_rx.has_changed().unwrap());
        }
        r.token.cancel();
        r.tracker.close();
        r.tracker.wait().await;
    }

    #[tokio::test(start_paused = true)]
    async fn a_fresh_plan_in_planner_mode_turns_the_preferred_direction_to_its_carrot() {
        use scout_types::plan::{OdomPose, PlanState};
        let mut r = rig();
        let free = |n: u16| scan(n, 0.0);
        r.scan_tx.send_replace(Some(free(1)));
        r.avoid_rx.changed().await.unwrap();
        let ahead = r.avoid_rx.borrow_and_update().unwrap().gamma.0;
        let pose = OdomPose::default();
        r.odometry_tx.send_replace(Some(DeadReckoning {
            stamp: Stamp::now(),
            pose,
            at_scan: None,
            goal: None,
            stall: None,
            line: None,
        }));
        r.plan_tx.send_replace(Some(Arc::new(Plan {
            stamp: Stamp::now(),
            state: PlanState::Ok,
            path: vec![[0.0, 0.0], [1.0, 1.0]],
            carrot: Some([1.0, 1.0]),
            cost: 1.5,
        })));
        r.scan_tx.send_replace(Some(free(2)));
        r.avoid_rx.changed().await.unwrap();
        let toward = r.avoid_rx.borrow_and_update().unwrap().gamma.0;
        let mut nav = navigator_for(&Config::default());
        let expected = nav
            .step_toward(&free(2), std::f64::consts::FRAC_PI_4)
            .gamma
            .0;
        assert!(ahead.abs() < 1e-12 && toward > 0.1, "{ahead} -> {toward}");
        assert_eq!(toward, expected);
        // The plan grows stale: straight ahead again.
        tokio::time::sleep(Duration::from_secs(1)).await;
        r.scan_tx.send_replace(Some(free(3)));
        r.avoid_rx.changed().await.unwrap();
        assert_eq!(r.avoid_rx.borrow_and_update().unwrap().gamma.0, ahead);
        r.token.cancel();
    }

    #[tokio::test(start_paused = true)]
    async fn an_output_is_pending_until_a_scan_arrives() {
        let mut r = rig();
        let mut changed = tokio_test::task::spawn(r.avoid_rx.changed());
        assert_pending!(changed.poll());
        r.scan_tx.send_replace(Some(scan(7, 0.8)));
        tokio::time::sleep(Duration::from_millis(1)).await;
        assert!(changed.is_woken());
        assert_ready!(changed.poll()).unwrap();
        drop(changed);
        assert_eq!(r.avoid_rx.borrow().unwrap().scan_counter, 7);
        r.token.cancel();
    }

    #[tokio::test(start_paused = true)]
    async fn parameters_are_re_read_on_config_change() {
        let mut r = rig();
        r.scan_tx.send_replace(Some(scan(1, 0.8)));
        r.avoid_rx.changed().await.unwrap();
        let before = r.avoid_rx.borrow_and_update().unwrap().gamma;
        // A config change alone produces no output...
        let mut c = Config::clone(&r.config_tx.borrow());
        c.fuzzy.d_mm = 2000.0;
        r.config_tx.send_replace(Arc::new(c));
        tokio::time::sleep(Duration::from_millis(10)).await;
        assert!(!r.avoid_rx.has_changed().unwrap());
        // ...but the next scan is evaluated with it: "free" starts further out, the
        // obstacle weighs more, γ grows.
        r.scan_tx.send_replace(Some(scan(2, 0.8)));
        r.avoid_rx.changed().await.unwrap();
        let after = r.avoid_rx.borrow_and_update().unwrap();
        assert_eq!(after.scan_counter, 2);
        assert!(
            after.gamma.0 > before.0,
            "{} -> {}",
            before.deg(),
            after.gamma.deg()
        );
        r.token.cancel();
    }

    #[tokio::test(start_paused = true)]
    async fn turn_direction_survives_scans_and_config_changes_until_free() {
        let mut r = rig();
        r.scan_tx.send_replace(Some(wall(1, true)));
        r.avoid_rx.changed().await.unwrap();
        let a = r.avoid_rx.borrow_and_update().unwrap();
        assert_eq!((a.speed.0, a.rotate), (0.0, Some(Turn::Left)));
        let mut c = Config::clone(&r.config_tx.borrow());
        c.fuzzy.k_a = 1.0;
        r.config_tx.send_replace(Arc::new(c));
        r.scan_tx.send_replace(Some(wall(2, false)));
        r.avoid_rx.changed().await.unwrap();
        let b = r.avoid_rx.borrow_and_update().unwrap();
        assert!(b.gamma.0 < 0.0);
        assert_eq!(b.rotate, Some(Turn::Left), "kept until free");
        r.scan_tx.send_replace(Some(scan(3, 0.0)));
        r.avoid_rx.changed().await.unwrap();
        assert_eq!(r.avoid_rx.borrow_and_update().unwrap().rotate, None);
        r.token.cancel();
    }

    #[tokio::test(start_paused = true)]
    async fn ends_on_cancel_and_when_the_scan_sender_goes() {
        let r = rig();
        r.token.cancel();
        r.tracker.close();
        tokio::time::timeout(Duration::from_secs(1), r.tracker.wait())
            .await
            .expect("ends on cancel");

        let r = rig();
        // Losing the config sender keeps the last config and does not spin.
        drop(r.config_tx);
        tokio::time::sleep(Duration::from_millis(10)).await;
        r.scan_tx.send_replace(Some(scan(1, 0.8)));
        let mut avoid_rx = r.avoid_rx;
        avoid_rx.changed().await.unwrap();
        drop(r.scan_tx);
        r.tracker.close();
        tokio::time::timeout(Duration::from_secs(1), r.tracker.wait())
            .await
            .expect("ends without a scan source");
    }
}
