//! The GPS actor: a thin shell that moves messages between the channels and the sans-I/O cores
//! ([`GpsIngest`], [`GoalNavigator`]).
//!
//! Inputs: NMEA chunks (`mpsc`, from the ARM link or [`serial_source`]), the sensor frames
//! (compass heading), the mission and the live config. Outputs: every judged fix, the goal
//! direction, the health, and each raw sentence on the recorder's broadcast.
//!
//! The navigator runs on every new fix, compass reading and mission, and on a tick, so that a
//! fix that grows older than `gps.max_fix_age_s` turns the goal state into `NoFix` even when
//! the receiver falls silent. Every wake-up also closes an epoch after a quiet gap, so the first
//! epochs (before the assembler has learned the receiver's cycle) are not reported one epoch
//! late. The tick is pushed back by every input (to [`TICK`], or the end of an open epoch's
//! quiet gap if sooner): it costs no wake-up while the board's sensor frames (20 Hz) flow, and
//! fires every [`TICK`] once everything is silent.

use crate::GpsError;
use crate::ingest::{GpsIngest, IngestEvent};
use crate::navigator::{GoalNavigator, HeadingReading};
use scout_types::config::Config;
use scout_types::health::GpsHealth;
use scout_types::io::Backoff;
use scout_types::{GoalDirection, GoalState, GpsFix, Mission, NmeaChunk, Sensors, Stamp};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt};
use tokio::sync::{broadcast, mpsc, watch};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// How long after the last input the navigator re-evaluates and the quiet-gap check runs.
/// Three sensor-frame periods: a tick on the frames' own 50 ms period would race the next
/// frame (and win whenever it is a little late), and one less than ~64 ms beyond that frame
/// costs a wake-up anyway (tokio's timer wheel wakes at the start of a deadline's 64 ms block
/// to move it down a level).
pub const TICK: Duration = Duration::from_millis(150);
/// No bytes for this long: the open epoch is complete.
pub const QUIET_GAP: Duration = Duration::from_millis(120);

/// Handle of a running GPS actor.
#[derive(Debug, Clone)]
pub struct GpsHandle {
    token: CancellationToken,
}

impl GpsHandle {
    /// Starts the actor on `tracker`; it ends when `token` is cancelled.
    #[allow(clippy::too_many_arguments)]
    pub fn spawn(
        tracker: &TaskTracker,
        token: CancellationToken,
        config: watch::Receiver<Arc<Config>>,
        nmea_rx: mpsc::Receiver<NmeaChunk>,
        sensors_rx: watch::Receiver<Option<Sensors>>,
        mission_rx: watch::Receiver<Mission>,
        fix_tx: watch::Sender<Option<GpsFix>>,
        goal_tx: watch::Sender<GoalDirection>,
        health_tx: watch::Sender<GpsHealth>,
        nmea_broadcast: Arc<broadcast::Sender<Arc<str>>>,
    ) -> Self {
        let params = config.borrow().gps.clone();
        let actor = Actor {
            token: token.clone(),
            config,
            nmea_rx,
            sensors_rx,
            mission_rx,
            fix_tx,
            goal_tx,
            health_tx,
            nmea_broadcast,
            ingest: GpsIngest::new(&params),
            navigator: GoalNavigator::new(&params),
            fix: None,
            last_bytes: None,
        };
        tracker.spawn(actor.run());
        Self { token }
    }

    /// Stops the actor (the same as cancelling its token).
    pub fn stop(&self) {
        self.token.cancel();
    }
}

struct Actor {
    token: CancellationToken,
    config: watch::Receiver<Arc<Config>>,
    nmea_rx: mpsc::Receiver<NmeaChunk>,
    sensors_rx: watch::Receiver<Option<Sensors>>,
    mission_rx: watch::Receiver<Mission>,
    fix_tx: watch::Sender<Option<GpsFix>>,
    goal_tx: watch::Sender<GoalDirection>,
    health_tx: watch::Sender<GpsHealth>,
    nmea_broadcast: Arc<broadcast::Sender<Arc<str>>>,
    ingest: GpsIngest,
    navigator: GoalNavigator,
    fix: Option<GpsFix>,
    last_bytes: Option<Stamp>,
}

impl Actor {
    async fn run(mut self) {
        // A deadline, not a pushed-back `Interval`: tokio keeps a timer that is moved later
        // at its old slot and wakes the thread there for nothing. A `sleep_until` made anew
        // each turn is dropped (deregistered) when another branch wins.
        let mut tick_at = tokio::time::Instant::now() + TICK;
        let (mut nmea_open, mut sensors_open, mut mission_open, mut config_open) =
            (true, true, true, true);
        self.navigate();
        loop {
            tokio::select! {
                biased;
                () = self.token.cancelled() => break,
                chunk = self.nmea_rx.recv(), if nmea_open => match chunk {
                    Some(chunk) => self.on_chunk(&chunk),
                    None => nmea_open = false,
                },
                r = self.config.changed(), if config_open => match r {
                    Ok(()) => {
                        let params = self.config.borrow_and_update().gps.clone();
                        self.ingest.set_params(&params);
                        self.navigator.set_params(&params);
                        self.navigate();
                    }
                    Err(_) => config_open = false,
                },
                r = self.sensors_rx.changed(), if sensors_open => match r {
                    Ok(()) => self.navigate(),
                    Err(_) => sensors_open = false,
                },
                r = self.mission_rx.changed(), if mission_open => match r {
                    Ok(()) => self.navigate(),
                    Err(_) => mission_open = false,
                },
                () = tokio::time::sleep_until(tick_at) => {
                    self.publish_health();
                    self.navigate();
                }
            }
            // Every wake-up (a sensor frame comes at 20 Hz) checks the quiet gap and pushes the
            // tick back, so the tick fires only when every input falls silent: then it still
            // closes the epoch and ages the fix, without a wake-up of its own while data flows.
            self.flush_if_quiet();
            // The trusted flag ages with the fix, also while only sensor frames come.
            self.publish_health();
            // An open epoch is closed on time all the same.
            let now = tokio::time::Instant::now();
            tick_at = match self.last_bytes {
                Some(t) if self.ingest.pending() => (t + QUIET_GAP).clamp(now, now + TICK),
                _ => now + TICK,
            };
        }
        tracing::debug!("gps actor stopped");
    }

    /// Closes the open epoch when no bytes came for [`QUIET_GAP`].
    fn flush_if_quiet(&mut self) {
        let now = Stamp::now();
        if !(self.ingest.pending()
            && self
                .last_bytes
                .is_some_and(|t| now.saturating_duration_since(t) >= QUIET_GAP))
        {
            return;
        }
        let mut fixes = Vec::new();
        self.ingest.flush(|e| {
            if let IngestEvent::Fix { fix, .. } = e {
                fixes.push(fix.clone());
            }
        });
        self.publish_health();
        for fix in fixes {
            self.on_fix(fix);
        }
    }

    fn on_chunk(&mut self, chunk: &NmeaChunk) {
        self.last_bytes = Some(chunk.stamp);
        let mut fixes = Vec::new();
        let broadcast = &self.nmea_broadcast;
        self.ingest.feed(&chunk.bytes, chunk.stamp, |e| match e {
            IngestEvent::Sentence(text) => {
                // No receiver (nothing recording) is fine.
                let _ = broadcast.send(Arc::from(text));
            }
            IngestEvent::Error(e) => log_input_error(e),
            IngestEvent::Fix { fix, .. } => fixes.push(fix.clone()),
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
        self.fix = Some(fix);
        self.publish_health();
        self.navigate();
    }

    /// Publishes the counters when they changed. `trusted` means "a trusted fix young enough
    /// to navigate by", so a receiver that falls silent shows as untrusted.
    fn publish_health(&self) {
        let health = self.ingest.health();
        let max_age = Duration::from_secs_f64(self.config.borrow().gps.max_fix_age_s.max(0.0));
        let now = Stamp::now();
        let trusted = self
            .fix
            .as_ref()
            .is_some_and(|f| f.trusted && now.saturating_duration_since(f.stamp) <= max_age);
        self.health_tx.send_if_modified(|h| {
            let same = h.trusted == trusted
                && h.sentences == health.sentences
                && h.fixes == health.fixes
                && h.trusted_fixes == health.trusted_fixes
                && h.errors == health.errors
                && h.rejected == health.rejected;
            if !same {
                h.clone_from(health);
                h.trusted = trusted;
            }
            !same
        });
    }

    fn navigate(&mut self) {
        let now = Stamp::now();
        let heading = self.sensors_rx.borrow().as_ref().and_then(|s| {
            s.heading.map(|heading| HeadingReading {
                heading,
                stamp: s.stamp,
            })
        });
        let goal = {
            let mission = self.mission_rx.borrow();
            self.navigator
                .step(self.fix.as_ref(), heading, &mission, now)
        };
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

fn log_input_error(e: &GpsError) {
    tracing::debug!(kind = e.kind(), "{e}");
}

/// Reads a GPS receiver on a serial port (`gps.source = "serial"`) and passes its bytes to
/// `nmea_tx` as [`NmeaChunk`]s. Reopens the port with capped backoff when it fails or
/// disappears (USB receivers do); ends when `token` is cancelled.
pub fn serial_source(
    tracker: &TaskTracker,
    token: CancellationToken,
    path: String,
    baud: u32,
    nmea_tx: mpsc::Sender<NmeaChunk>,
) {
    tracker.spawn(async move {
        use tokio_serial::SerialPortBuilderExt;
        let mut backoff = Backoff::new(Duration::from_millis(250), Duration::from_secs(5));
        loop {
            match tokio_serial::new(&path, baud).open_native_async() {
                Ok(port) => {
                    backoff.reset();
                    tracing::info!(path, baud, "GPS serial port open");
                    match read_source(port, &nmea_tx, &token).await {
                        Ok(SourceEnd::Stopped) => return,
                        Ok(SourceEnd::Eof) => tracing::warn!(path, "GPS serial port closed"),
                        Err(e) => tracing::warn!(path, "GPS serial port failed: {e}"),
                    }
                }
                Err(source) => {
                    let e = GpsError::Serial {
                        path: path.clone(),
                        baud,
                        source,
                    };
                    tracing::warn!("{e}");
                }
            }
            tokio::select! {
                () = token.cancelled() => return,
                () = tokio::time::sleep(backoff.next_delay()) => {}
            }
        }
    });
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
            () = token.cancelled() => return Ok(SourceEnd::Stopped),
            r = nmea_tx.send(chunk) => if r.is_err() { return Ok(SourceEnd::Stopped) },
        }
    }
}
