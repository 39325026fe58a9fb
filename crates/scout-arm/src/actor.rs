//! The link actor: connect, handshake, then move messages between the bus and the board.
//!
//! Decisions (what a frame means, what to send for a command, when to repeat it, when to send a
//! heartbeat, when the board counts as silent) are in
//! [`HostSession`](crate::session::HostSession); this loop only waits on the byte stream, the
//! drive channel, the token and the session's one deadline, and sends what the session asks.

use crate::ArmError;
use crate::bad_frames::BadFrameLog;
use crate::link::Link;
use crate::session::{LinkEvent, TimerAction};
use crate::timing::Timing;
use scout_link::HostToBoard;
use scout_types::config::Config;
use scout_types::health::{LinkHealth, LinkState};
use scout_types::io::{Backoff, Connector};
use scout_types::timer::sleep_until;
use scout_types::{DriveCommand, DriveReport, NmeaChunk, Sensors};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// The channels the ARM link reads and writes.
#[derive(Debug)]
pub struct ArmChannels {
    /// The drive command in force (from the arbiter).
    pub drive: watch::Receiver<DriveCommand>,
    /// Every sensor frame of the board, in SI.
    pub sensors: watch::Sender<Option<Sensors>>,
    /// The link's health.
    pub health: watch::Sender<LinkHealth>,
    /// NMEA bytes passed through from the board's GPS receiver (never waited on: a full
    /// queue drops the chunk and counts `nmea-overflow`).
    pub nmea: mpsc::Sender<NmeaChunk>,
    /// What became of each drive command, sent after its frame was written (never waited on).
    pub reports: Arc<broadcast::Sender<DriveReport>>,
}

/// Handle of the running ARM link actor.
#[derive(Debug, Clone)]
pub struct ArmHandle {
    token: CancellationToken,
    target: String,
}

impl ArmHandle {
    /// Starts the actor on `tracker`. It connects through `connector`, handshakes, publishes
    /// every sensor frame and the link's health, passes the board's NMEA bytes on, sends a
    /// drive command at once when its wheel speeds change and repeats the command in force
    /// each `arm.drive_repeat_ms` after the last drive frame (see [`crate::timing`]), and
    /// reconnects with capped exponential backoff whenever the link drops. It sends `Stop`
    /// before it closes a connection it can still write to (a refused or silent board,
    /// shutdown). When `token` is cancelled it stops the board, publishes
    /// `LinkState::Closed` and ends.
    pub fn spawn<C: Connector>(
        tracker: &TaskTracker,
        token: CancellationToken,
        connector: C,
        config: watch::Receiver<Arc<Config>>,
        channels: ArmChannels,
    ) -> Self {
        // A child: `shutdown()` on this handle stops this actor only, not its siblings.
        let token = token.child_token();
        let target = connector.describe();
        let actor = Actor {
            token: token.clone(),
            connector,
            config,
            drive_rx: channels.drive,
            sensors_tx: channels.sensors,
            health_tx: channels.health,
            nmea_tx: channels.nmea,
            reports: channels.reports,
            health: LinkHealth::default(),
            bad_frames: BadFrameLog::default(),
            target: target.clone(),
        };
        tracker.spawn(actor.run());
        Self { token, target }
    }

    /// What the actor connects to ("serial /dev/ttyUSB0@115200", "tcp 192.168.0.2:5000").
    pub fn target(&self) -> &str {
        &self.target
    }

    /// Stops this actor (it sends `Stop` to the board first); the token given to `spawn`
    /// (whose child it runs under) is left alone.
    pub fn shutdown(&self) {
        self.token.cancel();
    }
}

struct Actor<C> {
    token: CancellationToken,
    connector: C,
    config: watch::Receiver<Arc<Config>>,
    drive_rx: watch::Receiver<DriveCommand>,
    sensors_tx: watch::Sender<Option<Sensors>>,
    health_tx: watch::Sender<LinkHealth>,
    nmea_tx: mpsc::Sender<NmeaChunk>,
    reports: Arc<broadcast::Sender<DriveReport>>,
    health: LinkHealth,
    target: String,
    /// Carried from one connection to the next (its rate limit holds across reconnects).
    bad_frames: BadFrameLog,
}

/// How a connection ended.
enum End {
    Cancelled,
    Failed(ArmError),
}

impl<C: Connector> Actor<C> {
    async fn run(mut self) {
        let first = Timing::of(&self.config.borrow().arm);
        let mut backoff = Backoff::new(first.backoff_initial, first.backoff_max);
        let mut connected_before = false;
        loop {
            let timing = Timing::of(&self.config.borrow().arm);
            self.set_state(LinkState::Connecting);
            let end = self
                .connection(timing, &mut connected_before, &mut backoff)
                .await;
            let delay = match end {
                End::Cancelled => break,
                End::Failed(e) => {
                    let refused = matches!(e, ArmError::Refused { .. });
                    self.health.errors.record(e.kind(), e.to_string());
                    if refused {
                        tracing::error!(link = %self.target, "{e}");
                        self.set_state(LinkState::Refused);
                        // Reflashing takes minutes; do not hammer the board.
                        backoff.next_delay().max(first.backoff_max)
                    } else {
                        tracing::warn!(link = %self.target, "arm link: {e}");
                        self.set_state(LinkState::Backoff);
                        backoff.next_delay()
                    }
                }
            };
            tokio::select! {
                biased;
                _ = self.token.cancelled() => break,
                _ = tokio::time::sleep(delay) => {}
            }
        }
        self.set_state(LinkState::Closed);
    }

    /// One connection: connect, handshake, serve until it fails or the token is cancelled.
    async fn connection(
        &mut self,
        t: Timing,
        connected_before: &mut bool,
        backoff: &mut Backoff,
    ) -> End {
        let connect = tokio::time::timeout(t.connect_timeout, self.connector.connect());
        let stream = tokio::select! {
            biased;
            _ = self.token.cancelled() => return End::Cancelled,
            r = connect => match r {
                Err(_) => return End::Failed(ArmError::ConnectTimeout { target: self.target.clone(), after: t.connect_timeout }),
                Ok(Err(error)) => return End::Failed(ArmError::Connect { target: self.target.clone(), error }),
                Ok(Ok(s)) => s,
            },
        };
        let write_timeout = Duration::from_millis(u64::from(t.ttl_ms).max(100));
        let mut link = Link::new(stream, self.target.clone(), t.ttl_ms, write_timeout);
        link.session
            .replace_bad_frame_log(std::mem::take(&mut self.bad_frames));
        let end = self.vetted(&mut link, t, connected_before, backoff).await;
        if let End::Failed(e) = &end
            && writable(e)
        {
            self.stop_board(&mut link, e).await;
        }
        self.bad_frames = link.session.replace_bad_frame_log(BadFrameLog::default());
        link.close().await;
        end
    }

    /// The handshake, then serve a board that passed it.
    async fn vetted(
        &mut self,
        link: &mut Link,
        t: Timing,
        connected_before: &mut bool,
        backoff: &mut Backoff,
    ) -> End {
        let hs = tokio::select! {
            biased;
            _ = self.token.cancelled() => return End::Cancelled,
            r = link.handshake(t.connect_timeout, &mut self.health) => r,
        };
        let (board, early) = match hs {
            Ok(x) => x,
            Err(e) => return End::Failed(e),
        };
        if *connected_before {
            self.health.reconnects += 1;
        }
        *connected_before = true;
        backoff.reset();
        tracing::info!(link = %self.target, "arm link: connected to {board}");
        self.health.board = Some(board.to_string());
        self.set_state(LinkState::Connected);
        self.serve(link, t, early).await
    }

    /// Sends `Stop` before a connection that ended with `why` is closed: the board may still
    /// be obeying the last `Drive`, and this ends it now rather than one TTL later. `Stop` is
    /// variant 1 in every protocol version (variants are only ever appended), so a board
    /// refused for another version understands it too.
    async fn stop_board(&mut self, link: &mut Link, why: &ArmError) {
        match link.send(&HostToBoard::Stop).await {
            Ok(()) => {
                self.health.drive_frames_sent += 1;
                tracing::info!(link = %self.target, "arm link: stop sent before closing ({})", why.kind());
            }
            Err(e) => {
                tracing::warn!(link = %self.target, "arm link: could not send stop before closing: {e}");
            }
        }
    }

    /// The connected loop.
    async fn serve(&mut self, link: &mut Link, t: Timing, early: Vec<LinkEvent>) -> End {
        if let Some(e) = self.handle(early) {
            return End::Failed(e);
        }
        self.publish();
        let mut drive_open = true;
        let latest = *self.drive_rx.borrow_and_update();
        let first = link.session.start(Instant::now(), t, &latest);
        if let Err(e) = self.send_drive(link, &first).await {
            return End::Failed(e);
        }
        let mut events = Vec::new();
        loop {
            let deadline = link.session.next_deadline();
            let result = tokio::select! {
                biased;
                _ = self.token.cancelled() => {
                    // The motors must stop even if the arbiter's own stop never got here.
                    match link.send(&HostToBoard::Stop).await {
                        Ok(()) => {
                            self.health.drive_frames_sent += 1;
                            tracing::info!(link = %self.target, "arm link: stop sent, closing");
                        }
                        Err(e) => tracing::warn!(link = %self.target, "arm link: could not send stop at shutdown: {e}"),
                    }
                    break End::Cancelled;
                }
                changed = self.drive_rx.changed(), if drive_open => {
                    let now = Instant::now();
                    let cmd = match changed {
                        Ok(()) => *self.drive_rx.borrow_and_update(),
                        Err(_) => {
                            // Nobody commands any more: stop, and keep the board stopped.
                            drive_open = false;
                            DriveCommand::stop(now, scout_types::Behaviour::SafetyStop)
                        }
                    };
                    let msg = link.session.drive(now, &cmd);
                    // Stamped before the write: the board, on its own thread, may read the
                    // frame before this task resumes from the write.
                    let writing = Instant::now();
                    let sent = match &msg {
                        Some(msg) => self.send_drive(link, msg).await,
                        None => Ok(()),
                    };
                    if sent.is_ok() {
                        let frame = msg.map(|m| (drive_seq(&m), writing));
                        // Nobody listening is fine: the report is for whoever wants it.
                        let _ = self.reports.send(DriveReport {
                            provenance: cmd.provenance,
                            handled: now,
                            frame,
                        });
                    }
                    sent
                }
                _ = sleep_until(deadline) => match link.session.tick(Instant::now()) {
                    Ok(Some(TimerAction::Drive(msg))) => self.send_drive(link, &msg).await,
                    Ok(Some(TimerAction::Heartbeat(msg))) => link.send(&msg).await,
                    Ok(Some(TimerAction::Warn(w))) => {
                        tracing::warn!(link = %self.target, "arm link: {w}");
                        Ok(())
                    }
                    Ok(None) => Ok(()),
                    Err(e) => Err(e),
                },
                r = link.receive(&mut self.health, &mut events) => {
                    match r.map(|()| self.handle(std::mem::take(&mut events))) {
                        Ok(Some(e)) | Err(e) => Err(e),
                        Ok(None) => Ok(()),
                    }
                }
            };
            self.publish();
            if let Err(e) = result {
                break End::Failed(e);
            }
        }
    }

    /// Sends one drive frame (a `Drive` or a `Stop`) and counts it.
    async fn send_drive(&mut self, link: &mut Link, msg: &HostToBoard) -> Result<(), ArmError> {
        link.send(msg).await?;
        self.health.drive_frames_sent += 1;
        Ok(())
    }

    /// Publishes what arrived; an incompatible hello mid-session (a reflashed board) ends
    /// the connection.
    fn handle(&mut self, events: Vec<LinkEvent>) -> Option<ArmError> {
        for ev in events {
            match ev {
                LinkEvent::Sensors(s) => {
                    self.sensors_tx.send_replace(Some(s));
                }
                LinkEvent::Nmea(bytes) => {
                    let chunk = NmeaChunk {
                        stamp: Instant::now(),
                        bytes,
                    };
                    match self.nmea_tx.try_send(chunk) {
                        Ok(()) => {}
                        Err(mpsc::error::TrySendError::Full(c)) => self.health.errors.record(
                            "nmea-overflow",
                            format!("GPS reader behind: dropped {} NMEA bytes", c.bytes.len()),
                        ),
                        // GPS from another source: nobody wants the board's NMEA.
                        Err(mpsc::error::TrySendError::Closed(_)) => {}
                    }
                }
                LinkEvent::Fault(f) => {
                    tracing::warn!(link = %self.target, "arm board fault: {f:?}")
                }
                LinkEvent::Hello(id) => {
                    let now = id.to_string();
                    if self.health.board.as_deref() != Some(now.as_str()) {
                        tracing::warn!(link = %self.target, "arm link: board is now {now}");
                        self.health.board = Some(now);
                    }
                }
                LinkEvent::Incompatible(board) => {
                    return Some(ArmError::Refused {
                        board,
                        host: scout_link::PROTOCOL_VERSION,
                    });
                }
            }
        }
        None
    }

    fn set_state(&mut self, state: LinkState) {
        self.health.state = state;
        self.publish();
    }

    fn publish(&self) {
        self.health_tx.send_if_modified(|h| {
            if *h == self.health {
                false
            } else {
                h.clone_from(&self.health);
                true
            }
        });
    }
}

/// The sequence number of a `Drive` frame (`None` for a `Stop`).
fn drive_seq(msg: &HostToBoard) -> Option<u32> {
    match msg {
        HostToBoard::Drive(d) => Some(d.seq),
        _ => None,
    }
}

/// Whether the stream may still take a `Stop` after a connection ended with `e` (not when
/// the stream itself failed or closed).
fn writable(e: &ArmError) -> bool {
    !matches!(
        e,
        ArmError::Closed | ArmError::Io { .. } | ArmError::WriteTimeout { .. }
    )
}
