//! The link actor: connect, handshake, then move messages between the bus and the board.
//!
//! Decisions (what a frame means, what to send for a command) are in
//! [`HostSession`](crate::session::HostSession); this
//! loop only waits on the byte stream, the drive channel, the token and three timers:
//! the drive repeat (keeps the board's watchdog fed), the heartbeat, and the silence timer
//! (no valid frame for `arm.link_timeout_ms` = link lost). The repeat is sent with the answer
//! to a board frame when one comes, so while the board streams it costs no wake-up.

use crate::ArmError;
use crate::link::{HEARTBEAT, Link};
use crate::session::LinkEvent;
use scout_link::{DRIVE_REPEAT_MS, HostToBoard};
use scout_types::config::{ArmConfig, Config};
use scout_types::health::{LinkHealth, LinkState};
use scout_types::io::{Backoff, Connector};
use scout_types::{DriveCommand, NmeaChunk, Sensors};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, watch};
use tokio::time::{Instant, sleep_until};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// A frame from the board is answered with a repeat of the latest command when the last drive
/// frame went out at least this long ago (so a command that just went is not sent twice).
const REPEAT_ANSWER_AFTER: Duration = Duration::from_millis(10);

/// Handle of the running ARM link actor.
#[derive(Debug, Clone)]
pub struct ArmHandle {
    token: CancellationToken,
    target: String,
}

impl ArmHandle {
    /// Starts the actor on `tracker`. It connects through `connector`, handshakes, publishes
    /// every sensor frame on `sensors_tx` and the link's health on `health_tx`, passes NMEA
    /// bytes to `nmea_tx` (never waiting: a full queue drops the chunk and counts
    /// `nmea-overflow`), sends each new `drive_rx` value at once and repeats the latest at
    /// least every `min(arm.drive_repeat_ms, 50)` ms (with each of the board's sensor frames
    /// while they come, then at most half the TTL apart), and reconnects with capped exponential
    /// backoff whenever the link drops. When `token` is cancelled it sends `Stop` to the
    /// board (if connected), publishes `LinkState::Closed` and ends.
    #[allow(clippy::too_many_arguments)]
    pub fn spawn<C: Connector>(
        tracker: &TaskTracker,
        token: CancellationToken,
        connector: C,
        config: watch::Receiver<Arc<Config>>,
        drive_rx: watch::Receiver<DriveCommand>,
        sensors_tx: watch::Sender<Option<Sensors>>,
        health_tx: watch::Sender<LinkHealth>,
        nmea_tx: mpsc::Sender<NmeaChunk>,
    ) -> Self {
        // A child: `shutdown()` on this handle stops this actor only, not its siblings.
        let token = token.child_token();
        let target = connector.describe();
        let actor = Actor {
            token: token.clone(),
            connector,
            config,
            drive_rx,
            sensors_tx,
            health_tx,
            nmea_tx,
            health: LinkHealth::default(),
            last_sensor_frame: None,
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
    health: LinkHealth,
    target: String,
    /// When the board's last sensor frame arrived: while they come, the drive repeat rides
    /// on the answers to them (see `serve`).
    last_sensor_frame: Option<Instant>,
}

/// How a connection ended.
enum End {
    Cancelled,
    Failed(ArmError),
}

/// The timings of one connection, from `[arm]`.
#[derive(Debug, Clone, Copy)]
struct Timing {
    connect_timeout: Duration,
    ttl_ms: u16,
    repeat: Duration,
    /// The repeat's fallback while the board's sensor frames come: half the TTL, never
    /// sooner than the repeat.
    talking_repeat: Duration,
    link_timeout: Duration,
}

impl Timing {
    fn of(c: &ArmConfig) -> Self {
        let ttl_ms = c.drive_ttl_ms.clamp(1, u32::from(u16::MAX));
        // Repeat at least every 50 ms and at least twice per TTL, whatever the config says.
        let repeat_ms = c
            .drive_repeat_ms
            .min(DRIVE_REPEAT_MS)
            .min(ttl_ms / 2)
            .max(5);
        Self {
            connect_timeout: Duration::from_secs_f64(c.connect_timeout_s.clamp(0.01, 3600.0)),
            ttl_ms: ttl_ms as u16,
            repeat: Duration::from_millis(u64::from(repeat_ms)),
            talking_repeat: Duration::from_millis(u64::from((ttl_ms / 2).max(repeat_ms))),
            link_timeout: Duration::from_millis(u64::from(c.link_timeout_ms.max(10))),
        }
    }
}

impl<C: Connector> Actor<C> {
    async fn run(mut self) {
        let arm = self.config.borrow().arm.clone();
        let mut backoff = Backoff::new(
            Duration::from_secs_f64(arm.backoff_initial_s.max(0.001)),
            Duration::from_secs_f64(arm.backoff_max_s.max(arm.backoff_initial_s).max(0.001)),
        );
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
                        backoff
                            .next_delay()
                            .max(Duration::from_secs_f64(arm.backoff_max_s.max(0.001)))
                    } else {
                        tracing::warn!(link = %self.target, "arm link: {e}");
                        self.set_state(LinkState::Backoff);
                        backoff.next_delay()
                    }
                }
            };
            tokio::select! {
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
            _ = self.token.cancelled() => return End::Cancelled,
            r = connect => match r {
                Err(_) => return End::Failed(ArmError::ConnectTimeout { target: self.target.clone(), after: t.connect_timeout }),
                Ok(Err(error)) => return End::Failed(ArmError::Connect { target: self.target.clone(), error }),
                Ok(Ok(s)) => s,
            },
        };
        let write_timeout = Duration::from_millis(u64::from(t.ttl_ms).max(100));
        let mut link = Link::new(stream, self.target.clone(), t.ttl_ms, write_timeout);
        let hs = tokio::select! {
            _ = self.token.cancelled() => return End::Cancelled,
            r = link.handshake(t.connect_timeout, &mut self.health) => r,
        };
        let (board, early) = match hs {
            Ok(x) => x,
            Err(e) => {
                link.close().await;
                return End::Failed(e);
            }
        };
        if *connected_before {
            self.health.reconnects += 1;
        }
        *connected_before = true;
        backoff.reset();
        tracing::info!(link = %self.target, "arm link: connected to {board}");
        self.health.board = Some(board.to_string());
        self.set_state(LinkState::Connected);
        let end = self.serve(&mut link, t, early).await;
        link.close().await;
        end
    }

    /// The connected loop.
    async fn serve(&mut self, link: &mut Link, t: Timing, early: Vec<LinkEvent>) -> End {
        self.handle(early);
        self.publish();
        let mut drive_open = true;
        let mut latest = *self.drive_rx.borrow_and_update();
        if let Err(e) = self.send_drive(link, &latest).await {
            return End::Failed(e);
        }
        let mut last_sent = Instant::now();
        let mut heartbeat = tokio::time::interval_at(Instant::now() + HEARTBEAT, HEARTBEAT);
        let mut events = Vec::new();
        loop {
            let silent_since = self.health.last_frame.unwrap_or_else(Instant::now);
            // The repeat timer is the fallback for a board that does not talk. While its
            // sensor frames come (every 50 ms, as often as the repeat), each is answered with
            // the latest command, and the timer waits until half the TTL: a timer on the
            // repeat period races the next frame (and wins whenever it is a little late), and
            // one less than ~64 ms beyond the next frame costs a wake-up anyway (tokio's timer
            // wheel wakes at the start of a deadline's 64 ms block to move it down a level).
            // Half the TTL between drive frames still keeps the board's watchdog fed twice.
            let talking = self.last_sensor_frame.is_some_and(|f| {
                Instant::now().saturating_duration_since(f) < t.repeat + t.repeat / 2
            });
            let repeat_at = last_sent + if talking { t.talking_repeat } else { t.repeat };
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
                    return End::Cancelled;
                }
                changed = self.drive_rx.changed(), if drive_open => {
                    match changed {
                        Ok(()) => latest = *self.drive_rx.borrow_and_update(),
                        Err(_) => {
                            // Nobody commands any more: stop, and keep the board stopped.
                            drive_open = false;
                            latest = DriveCommand::stop(Instant::now(), scout_types::Behaviour::SafetyStop);
                        }
                    }
                    last_sent = Instant::now();
                    self.send_drive(link, &latest).await
                }
                _ = sleep_until(repeat_at) => {
                    last_sent = Instant::now();
                    self.send_drive(link, &latest).await
                }
                _ = heartbeat.tick() => {
                    let hb = link.session.heartbeat();
                    link.send(&hb).await
                }
                _ = sleep_until(silent_since + t.link_timeout) => {
                    Err(ArmError::Silent { after: t.link_timeout })
                }
                r = link.receive(&mut self.health, &mut events) => {
                    let r = r.map(|()| self.handle(std::mem::take(&mut events)));
                    match r {
                        Ok(Some(e)) => Err(e),
                        Ok(None) => {
                            // The repeat rides on this wake-up instead of a timer wake-up
                            // of its own; a command that just went is not sent twice.
                            let now = Instant::now();
                            if now.saturating_duration_since(last_sent) >= REPEAT_ANSWER_AFTER {
                                last_sent = now;
                                self.send_drive(link, &latest).await
                            } else {
                                Ok(())
                            }
                        }
                        Err(e) => Err(e),
                    }
                }
            };
            self.publish();
            if let Err(e) = result {
                return End::Failed(e);
            }
        }
    }

    async fn send_drive(&mut self, link: &mut Link, cmd: &DriveCommand) -> Result<(), ArmError> {
        let msg = link.session.command(cmd);
        link.send(&msg).await?;
        self.health.drive_frames_sent += 1;
        Ok(())
    }

    /// Publishes what arrived; an incompatible hello mid-session (a reflashed board) ends
    /// the connection.
    fn handle(&mut self, events: Vec<LinkEvent>) -> Option<ArmError> {
        for ev in events {
            match ev {
                LinkEvent::Sensors(s) => {
                    self.last_sensor_frame = Some(Instant::now());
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
