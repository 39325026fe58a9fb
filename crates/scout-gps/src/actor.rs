//! The GPS actor: a thin shell that moves messages between the channels and the sans-I/O
//! [`GpsSession`] (ingestion, navigator, epoch flush, trust ageing, deadline).
//!
//! Inputs: NMEA chunks (`mpsc`, from the ARM link, [`serial_source`] or
//! [`crate::gpsd_source`]), the source's connection health, the sensor frames (compass
//! heading), the mission and the live config. Outputs: every judged fix, the goal direction,
//! the health, and each raw sentence on the recorder's broadcast.

use crate::GpsError;
use crate::navigator::{HeadingReading, PoseReading};
use crate::session::{GpsSession, Wake};
use scout_types::config::Config;
use scout_types::health::{GpsHealth, GpsSourceHealth, LinkState};
use scout_types::io::Backoff;
use scout_types::journal::{Core, Entry, Journal};
use scout_types::pose::PoseEstimate;
use scout_types::timer::sleep_until;
use scout_types::{GoalDirection, GoalState, GpsFix, Mission, NmeaChunk, Sensors, Stamp};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt};
use tokio::sync::{broadcast, mpsc, watch};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// The channels the GPS actor reads and writes.
#[derive(Debug)]
pub struct GpsChannels {
    /// NMEA bytes, from the ARM link, [`serial_source`] or [`crate::gpsd_source`].
    pub nmea: mpsc::Receiver<NmeaChunk>,
    /// The connection health of a source that has one (what [`serial_source`] and
    /// [`crate::gpsd_source`] return), shown in `GpsHealth.source`; `None` for the ARM link.
    pub source: Option<watch::Receiver<GpsSourceHealth>>,
    /// The sensor frames (for the compass heading).
    pub sensors: watch::Receiver<Option<Sensors>>,
    /// The pose estimate the navigator steers on once there is one (`scout-pose`).
    pub pose: watch::Receiver<Option<PoseEstimate>>,
    /// The waypoints to go to.
    pub mission: watch::Receiver<Mission>,
    /// Every judged fix.
    pub fix: watch::Sender<Option<GpsFix>>,
    /// The goal direction.
    pub goal: watch::Sender<GoalDirection>,
    /// The counters and the `trusted` flag.
    pub health: watch::Sender<GpsHealth>,
    /// Each raw sentence, for the recorder (no receiver is fine).
    pub nmea_broadcast: Arc<broadcast::Sender<Arc<str>>>,
}

/// Handle of a running GPS actor.
#[derive(Debug, Clone)]
pub struct GpsHandle {
    token: CancellationToken,
}

impl GpsHandle {
    /// Starts the actor on `tracker`; it ends when `token` is cancelled.
    pub fn spawn(
        tracker: &TaskTracker,
        token: CancellationToken,
        config: watch::Receiver<Arc<Config>>,
        channels: GpsChannels,
    ) -> Self {
        Self::spawn_journaled(tracker, token, config, channels, Journal::off())
    }

    /// [`GpsHandle::spawn`], recording every call into the session (start, chunks, ticks,
    /// fixes accepted, configurations, goal directions) in `journal`.
    pub fn spawn_journaled(
        tracker: &TaskTracker,
        token: CancellationToken,
        config: watch::Receiver<Arc<Config>>,
        channels: GpsChannels,
        journal: Journal,
    ) -> Self {
        let (params, mission_params) = {
            let c = config.borrow();
            (c.gps.clone(), c.mission.clone())
        };
        let mut session = GpsSession::new(&params);
        session.set_mission_params(&mission_params);
        let actor = Actor {
            journal,
            token: token.clone(),
            config,
            nmea_rx: channels.nmea,
            source_rx: channels.source,
            sensors_rx: channels.sensors,
            pose_rx: channels.pose,
            mission_rx: channels.mission,
            fix_tx: channels.fix,
            goal_tx: channels.goal,
            health_tx: channels.health,
            nmea_broadcast: channels.nmea_broadcast,
            session,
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
    journal: Journal,
    token: CancellationToken,
    config: watch::Receiver<Arc<Config>>,
    nmea_rx: mpsc::Receiver<NmeaChunk>,
    source_rx: Option<watch::Receiver<GpsSourceHealth>>,
    sensors_rx: watch::Receiver<Option<Sensors>>,
    pose_rx: watch::Receiver<Option<PoseEstimate>>,
    mission_rx: watch::Receiver<Mission>,
    fix_tx: watch::Sender<Option<GpsFix>>,
    goal_tx: watch::Sender<GoalDirection>,
    health_tx: watch::Sender<GpsHealth>,
    nmea_broadcast: Arc<broadcast::Sender<Arc<str>>>,
    session: GpsSession,
}

impl Actor {
    async fn run(mut self) {
        let first = self.config.borrow().clone();
        self.journal.record(|| Entry::Config {
            core: Core::Gps,
            config: first,
        });
        let now = Stamp::now();
        self.session.start(now);
        self.journal.record(|| Entry::GpsStart { now });
        let (mut nmea_open, mut sensors_open, mut mission_open, mut config_open) =
            (true, true, true, true);
        let mut source_open = self.source_rx.is_some();
        let mut pose_open = true;
        self.navigate();
        loop {
            tokio::select! {
                biased;
                () = self.token.cancelled() => break,
                chunk = self.nmea_rx.recv(), if nmea_open => match chunk {
                    Some(chunk) => self.on_chunk(&chunk),
                    None => nmea_open = false,
                },
                r = source_changed(&mut self.source_rx), if source_open => match r {
                    Ok(()) => self.publish_health(),
                    Err(_) => source_open = false,
                },
                r = self.config.changed(), if config_open => match r {
                    Ok(()) => {
                        let next = self.config.borrow_and_update().clone();
                        self.session.set_params(&next.gps);
                        self.session.set_mission_params(&next.mission);
                        self.journal.record(|| Entry::Config { core: Core::Gps, config: next });
                        self.navigate();
                    }
                    Err(_) => config_open = false,
                },
                r = self.sensors_rx.changed(), if sensors_open => match r {
                    Ok(()) => self.navigate_on(Wake::Compass),
                    Err(_) => sensors_open = false,
                },
                r = self.pose_rx.changed(), if pose_open => match r {
                    Ok(()) => {
                        let stamp = self.pose_rx.borrow().as_ref().map(|p| p.stamp);
                        match stamp {
                            Some(stamp) => self.navigate_on(Wake::Estimate(stamp)),
                            None => self.navigate(),
                        }
                    }
                    Err(_) => pose_open = false,
                },
                r = self.mission_rx.changed(), if mission_open => match r {
                    Ok(()) => self.navigate(),
                    Err(_) => mission_open = false,
                },
                () = sleep_until(self.session.next_deadline()) => {
                    self.publish_health();
                    self.navigate();
                }
            }
            // Every wake-up (a sensor frame comes at 20 Hz) closes a quiet epoch and sets the
            // next deadline, so the deadline fires only when every input falls silent.
            let now = Stamp::now();
            if let Some(fixes) = self.session.tick(now) {
                let n = fixes.len();
                self.journal.record(|| Entry::GpsTick { now, fixes: n });
                self.publish_health();
                for fix in fixes {
                    self.on_fix(fix);
                }
            }
            // The trusted flag ages with the fix, also while only sensor frames come.
            self.publish_health();
        }
        tracing::debug!("gps actor stopped");
    }

    fn on_chunk(&mut self, chunk: &NmeaChunk) {
        let broadcast = &self.nmea_broadcast;
        let fixes = self.session.feed(chunk, |text| {
            // No receiver (nothing recording) is fine.
            let _ = broadcast.send(Arc::from(text));
        });
        let n = fixes.len();
        self.journal.record(|| Entry::GpsChunk {
            chunk: chunk.clone(),
            fixes: n,
        });
        self.publish_health();
        for fix in fixes {
            self.on_fix(fix);
        }
    }

    fn on_fix(&mut self, fix: GpsFix) {
        if let Some(reason) = &fix.distrust {
            tracing::debug!(reason, "fix not trusted");
        }
        self.fix_tx.send_replace(Some(fix.clone()));
        self.journal.record(|| Entry::GpsFix { fix: fix.clone() });
        self.session.accept(fix);
        self.publish_health();
        self.navigate_on(Wake::Fix);
    }

    /// Steps the navigator if the session wants a step on this input.
    fn navigate_on(&mut self, wake: Wake) {
        let estimate = self.pose_rx.borrow().as_ref().map(|p| p.stamp);
        if self.session.wants_step(wake, estimate, Stamp::now()) {
            self.navigate();
        }
    }

    /// Publishes the counters when they changed.
    fn publish_health(&self) {
        let health = self.session.health();
        let max_age = Duration::from_secs_f64(self.config.borrow().gps.max_fix_age_s.max(0.0));
        let trusted = self.session.trusted(Stamp::now(), max_age);
        let source = self.source_rx.as_ref().map(|rx| rx.borrow().clone());
        self.health_tx.send_if_modified(|h| {
            let same = h.trusted == trusted
                && h.source == source
                && h.sentences == health.sentences
                && h.fixes == health.fixes
                && h.trusted_fixes == health.trusted_fixes
                && h.errors == health.errors
                && h.rejected == health.rejected;
            if !same {
                h.clone_from(health);
                h.trusted = trusted;
                h.source = source;
            }
            !same
        });
    }

    fn navigate(&mut self) {
        let now = Stamp::now();
        let sensors = *self.sensors_rx.borrow();
        let pose = self.pose_rx.borrow_and_update().clone();
        let outage_ellipse_m = self.config.borrow().pose.outage_ellipse_m;
        let before = self.session.arrival();
        let goal = {
            let mission = self.mission_rx.borrow();
            let reading = pose.as_ref().map(|estimate| PoseReading {
                estimate,
                outage_ellipse_m,
            });
            let goal = self
                .session
                .navigate(heading_of(sensors.as_ref()), reading, &mission, now);
            self.journal.record(|| Entry::GpsNavigate {
                now,
                sensors,
                pose,
                mission: mission.clone(),
                out: goal.clone(),
            });
            goal
        };
        if let Some(a) = self.session.arrival()
            && before != Some(a)
        {
            match a.accuracy_m {
                Some(acc) => tracing::info!(
                    waypoint = a.waypoint,
                    "waypoint reached: {:.2} m from it by the estimate, 95 % within {acc:.2} m",
                    a.distance_m
                ),
                None => tracing::info!(
                    waypoint = a.waypoint,
                    "waypoint reached: {:.2} m from it by the raw fix",
                    a.distance_m
                ),
            }
        }
        self.goal_tx.send_if_modified(|g| {
            // A new stamp alone matters only while seeking (the arbiter checks its age).
            let changed = g.state != goal.state
                || (matches!(goal.state, GoalState::Seeking { .. }) && g.stamp != goal.stamp);
            if changed {
                *g = goal;
            }
            changed
        });
    }
}

/// The compass reading of a sensor frame, as the navigator takes it.
pub fn heading_of(sensors: Option<&Sensors>) -> Option<HeadingReading> {
    sensors.and_then(|s| {
        s.heading.map(|heading| HeadingReading {
            heading,
            stamp: s.stamp,
        })
    })
}

/// Waits for a change of the source's health; never, when there is no source channel.
async fn source_changed(
    rx: &mut Option<watch::Receiver<GpsSourceHealth>>,
) -> Result<(), watch::error::RecvError> {
    match rx {
        Some(rx) => rx.changed().await,
        None => std::future::pending().await,
    }
}

/// The reconnect delays of the serial and gpsd sources: a quarter second at first, doubling up
/// to 5 s, so a receiver or gpsd that comes back is read again within seconds.
pub(crate) fn source_backoff() -> Backoff {
    Backoff::new(Duration::from_millis(250), Duration::from_secs(5))
}

/// Publishes a source's connection health, and logs an error as it is counted.
pub(crate) struct SourceHealthTx {
    pub(crate) health: GpsSourceHealth,
    tx: watch::Sender<GpsSourceHealth>,
}

impl SourceHealthTx {
    /// A sender for a source named `source`, and the receiver for [`GpsChannels::source`].
    pub(crate) fn new(source: String) -> (Self, watch::Receiver<GpsSourceHealth>) {
        let health = GpsSourceHealth {
            source,
            ..GpsSourceHealth::default()
        };
        let (tx, rx) = watch::channel(health.clone());
        (Self { health, tx }, rx)
    }

    pub(crate) fn publish(&self) {
        self.tx.send_replace(self.health.clone());
    }

    pub(crate) fn set_state(&mut self, state: LinkState) {
        self.health.state = state;
        self.publish();
    }

    /// Counts `e` under its kind and logs it.
    pub(crate) fn record(&mut self, e: &GpsError) {
        tracing::warn!(kind = e.kind(), "{e}");
        self.health.errors.record(e.kind(), e.to_string());
        self.publish();
    }
}

/// Reads a GPS receiver on a serial port (`gps.source = "serial"`) and passes its bytes to
/// `nmea_tx` as [`NmeaChunk`]s. Reopens the port with capped backoff when it fails or
/// disappears (USB receivers do); ends when `token` is cancelled. Returns the port's health
/// for [`GpsChannels::source`].
pub fn serial_source(
    tracker: &TaskTracker,
    token: CancellationToken,
    path: String,
    baud: u32,
    nmea_tx: mpsc::Sender<NmeaChunk>,
) -> watch::Receiver<GpsSourceHealth> {
    let (mut health, rx) = SourceHealthTx::new(format!("serial {path} at {baud} baud"));
    tracker.spawn(async move {
        use tokio_serial::SerialPortBuilderExt;
        let mut backoff = source_backoff();
        let mut opened_before = false;
        loop {
            health.set_state(LinkState::Connecting);
            match tokio_serial::new(&path, baud).open_native_async() {
                Ok(port) => {
                    backoff.reset();
                    if opened_before {
                        health.health.reconnects += 1;
                    }
                    opened_before = true;
                    health.set_state(LinkState::Connected);
                    tracing::info!(path, baud, "GPS serial port open");
                    let source = match read_source(port, &nmea_tx, &token).await {
                        Ok(SourceEnd::Stopped) => break,
                        Ok(SourceEnd::Eof) => std::io::Error::new(
                            std::io::ErrorKind::UnexpectedEof,
                            "the port was closed",
                        ),
                        Err(e) => e,
                    };
                    let path = path.clone();
                    health.record(&GpsError::Io { path, source });
                }
                Err(source) => {
                    let e = GpsError::Serial {
                        path: path.clone(),
                        baud,
                        source,
                    };
                    health.record(&e);
                }
            }
            health.set_state(LinkState::Backoff);
            tokio::select! {
                biased;
                () = token.cancelled() => break,
                () = tokio::time::sleep(backoff.next_delay()) => {}
            }
        }
        health.set_state(LinkState::Closed);
    });
    rx
}

/// Why [`read_source`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceEnd {
    /// The token was cancelled, or nobody takes the chunks any more.
    Stopped,
    /// The reader reached its end (port closed).
    Eof,
}

/// Copies bytes from `reader` to `nmea_tx` as stamped chunks until the end, an error, or
/// cancellation. Waits when the queue is full: a serial receiver has no other consumer, and the
/// kernel buffers meanwhile.
pub async fn read_source<R: AsyncRead + Unpin>(
    mut reader: R,
    nmea_tx: &mpsc::Sender<NmeaChunk>,
    token: &CancellationToken,
) -> std::io::Result<SourceEnd> {
    let mut buf = vec![0u8; 4096];
    loop {
        let n = tokio::select! {
            biased;
            () = token.cancelled() => return Ok(SourceEnd::Stopped),
            r = reader.read(&mut buf) => r?,
        };
        if n == 0 {
            return Ok(SourceEnd::Eof);
        }
        let chunk = NmeaChunk {
            stamp: Stamp::now(),
            bytes: buf.get(..n).unwrap_or_default().to_vec(),
        };
        tokio::select! {
            biased;
            () = token.cancelled() => return Ok(SourceEnd::Stopped),
            r = nmea_tx.send(chunk) => if r.is_err() { return Ok(SourceEnd::Stopped) },
        }
    }
}
