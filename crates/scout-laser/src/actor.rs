//! The laser actor: connects, runs a [`Session`] over the byte stream, publishes every scan
//! and the health figures, reconnects with backoff, and on cancellation stops streaming.
//!
//! The actor only moves bytes and events: every decision is the session's.

use crate::error::LaserError;
use crate::session::{Event, Session, SessionConfig, scan_options};
use scout_types::config::Config;
use scout_types::health::{LaserHealth, LinkState};
use scout_types::io::{Backoff, BoxDuplex, Connector};
use scout_types::timer::sleep_until;
use scout_types::{Scan, Stamp};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::watch;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// Handle of the running laser actor.
#[derive(Debug, Clone)]
pub struct LaserHandle {
    token: CancellationToken,
    health: watch::Receiver<LaserHealth>,
}

impl LaserHandle {
    /// Starts the actor on `tracker`. It runs until `token` is cancelled; then it sends
    /// `sEN LMDscandata 0` (waiting at most the reply timeout for the answer) and ends.
    pub fn spawn(
        tracker: &TaskTracker,
        token: CancellationToken,
        connector: impl Connector,
        config: watch::Receiver<Arc<Config>>,
        scan_tx: watch::Sender<Option<Arc<Scan>>>,
        health_tx: watch::Sender<LaserHealth>,
    ) -> Self {
        let health = health_tx.subscribe();
        let actor = Actor {
            token: token.clone(),
            connector,
            config,
            scan_tx,
            health_tx,
            health: LaserHealth::default(),
        };
        tracker.spawn(actor.run());
        Self { token, health }
    }

    /// The health figures as published.
    pub fn health(&self) -> watch::Receiver<LaserHealth> {
        self.health.clone()
    }

    /// Asks the actor to stop (same as cancelling its token).
    pub fn shutdown(&self) {
        self.token.cancel();
    }
}

struct Actor<C> {
    token: CancellationToken,
    connector: C,
    config: watch::Receiver<Arc<Config>>,
    scan_tx: watch::Sender<Option<Arc<Scan>>>,
    health_tx: watch::Sender<LaserHealth>,
    health: LaserHealth,
}

/// How a connection ended.
enum End {
    /// Cancelled, streaming stopped.
    Shutdown,
    /// Lost or unusable; reconnect. `ran`: scans had been flowing.
    Lost { error: LaserError, ran: bool },
}

impl<C: Connector> Actor<C> {
    fn publish(&self) {
        self.health_tx.send_replace(self.health.clone());
    }

    fn record(&mut self, kind: &str, message: String) {
        tracing::warn!(target: "scout_laser", kind, "{message}");
        self.health.errors.record(kind, message);
    }

    async fn run(mut self) {
        let laser = self.config.borrow().laser.clone();
        let mut backoff = Backoff::new(
            secs(laser.backoff_initial_s, 0.2),
            secs(laser.backoff_max_s, 5.0),
        );
        let mut connected_before = false;
        loop {
            self.health.state = LinkState::Connecting;
            self.publish();
            let connected = tokio::select! {
                biased;
                _ = self.token.cancelled() => break,
                r = self.connector.connect() => r,
            };
            match connected {
                Err(e) => {
                    let msg = format!("{}: {e}", self.connector.describe());
                    self.record("connect", msg);
                }
                Ok(stream) => {
                    if connected_before {
                        self.health.reconnects += 1;
                    }
                    connected_before = true;
                    match self.connection(stream).await {
                        End::Shutdown => break,
                        End::Lost { error, ran } => {
                            if ran {
                                backoff.reset();
                            }
                            let refused = matches!(error, LaserError::UnsupportedFirmware { .. });
                            let msg = format!("{}: {error}", self.connector.describe());
                            self.record(error.kind(), msg);
                            if let LaserError::UnsupportedFirmware { model, firmware } = &error {
                                self.health.device = Some(format!("{model} {firmware}"));
                            }
                            if refused {
                                self.health.state = LinkState::Refused;
                            }
                        }
                    }
                }
            }
            if self.health.state != LinkState::Refused {
                self.health.state = LinkState::Backoff;
            }
            self.publish();
            let delay = backoff.next_delay();
            tokio::select! {
                biased;
                _ = self.token.cancelled() => break,
                _ = tokio::time::sleep(delay) => {}
            }
        }
        self.health.state = LinkState::Closed;
        self.publish();
    }

    /// Runs one connection until it ends.
    async fn connection(&mut self, mut stream: BoxDuplex) -> End {
        let cfg = SessionConfig::from_config(&self.config.borrow_and_update().laser);
        let write_timeout = cfg.reply_timeout;
        let mut session = Session::new(cfg);
        let mut events = Vec::new();
        let mut buf = vec![0u8; 16 * 1024];
        let mut ran = false;
        let mut stopping = false;
        let mut config_open = true;
        session.start(Stamp::now(), &mut events);
        loop {
            for ev in events.drain(..) {
                match ev {
                    Event::Send(bytes) => {
                        let write = async {
                            stream.write_all(&bytes).await?;
                            stream.flush().await
                        };
                        match tokio::time::timeout(write_timeout, write).await {
                            Ok(Ok(())) => {}
                            Ok(Err(e)) => {
                                return End::Lost {
                                    error: e.into(),
                                    ran,
                                };
                            }
                            Err(_) => {
                                let e = std::io::Error::new(
                                    std::io::ErrorKind::TimedOut,
                                    "write to the device timed out",
                                );
                                return End::Lost {
                                    error: e.into(),
                                    ran,
                                };
                            }
                        }
                    }
                    Event::Identified(id) => {
                        tracing::info!(target: "scout_laser", "device: {}", id.describe());
                        self.health.device = Some(id.describe());
                    }
                    Event::Running => {
                        ran = true;
                        self.health.state = LinkState::Connected;
                    }
                    Event::Scan { scan, lost } => {
                        self.health.scans += 1;
                        self.health.counter_gaps += u64::from(lost);
                        self.health.last_scan = Some(scan.stamp);
                        self.scan_tx.send_replace(Some(Arc::new(scan)));
                    }
                    Event::Error { kind, message } => self.record(kind, message),
                    Event::Fatal(error) => return End::Lost { error, ran },
                    Event::Stopped => {
                        let _ = stream.shutdown().await;
                        return End::Shutdown;
                    }
                }
            }
            self.publish();
            let deadline = session.next_deadline();
            tokio::select! {
                biased;
                _ = self.token.cancelled(), if !stopping => {
                    stopping = true;
                    session.shutdown(Stamp::now(), &mut events);
                }
                r = stream.read(&mut buf) => match r {
                    Ok(0) => return End::Lost { error: LaserError::Closed, ran },
                    Ok(n) => session.feed(&buf[..n], Stamp::now(), &mut events),
                    Err(e) => return End::Lost { error: e.into(), ran },
                },
                _ = sleep_until(deadline) => session.tick(Stamp::now(), &mut events),
                r = self.config.changed(), if config_open => match r {
                    Ok(()) => {
                        let opts = scan_options(&self.config.borrow_and_update().laser);
                        session.set_scan_options(opts);
                    }
                    Err(_) => config_open = false,
                },
            }
        }
    }
}

fn secs(s: f64, fallback: f64) -> Duration {
    Duration::try_from_secs_f64(s).unwrap_or(Duration::from_secs_f64(fallback))
}

/// Identifies the device behind `connector` (model, firmware, serial, state) in CoLa A
/// without starting a scan: for `scout tim probe` and the pre-flight check of `scout run`.
/// A TiM3xx with detection-only firmware is returned as [`LaserError::UnsupportedFirmware`].
pub async fn probe(
    connector: &impl Connector,
    timeout: Duration,
) -> Result<crate::session::DeviceIdentity, LaserError> {
    probe_with(connector, timeout, crate::cola::Dialect::A).await
}

/// [`probe`] in a given dialect (a TCP device set to CoLa B).
pub async fn probe_with(
    connector: &impl Connector,
    timeout: Duration,
    dialect: crate::cola::Dialect,
) -> Result<crate::session::DeviceIdentity, LaserError> {
    let mut stream = tokio::time::timeout(timeout, connector.connect())
        .await
        .map_err(|_| {
            std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                format!("{}: no connection within {timeout:?}", connector.describe()),
            )
        })??;
    let cfg = SessionConfig {
        dialect,
        mode: scout_types::config::ScanMode::Poll,
        reply_timeout: timeout,
        poll_interval: Duration::from_secs(1),
        stale_after: timeout,
        drain_quiet: Duration::from_millis(100),
        scan: Default::default(),
    };
    let mut session = Session::new(cfg);
    let mut events = Vec::new();
    let mut buf = vec![0u8; 16 * 1024];
    session.start(Stamp::now(), &mut events);
    loop {
        for ev in events.drain(..) {
            match ev {
                Event::Send(b) => {
                    stream.write_all(&b).await?;
                    stream.flush().await?;
                }
                Event::Identified(id) => {
                    let _ = stream.shutdown().await;
                    return Ok(id);
                }
                Event::Fatal(e) => return Err(e),
                _ => {}
            }
        }
        tokio::select! {
            biased;
            r = stream.read(&mut buf) => match r? {
                0 => return Err(LaserError::Closed),
                n => session.feed(&buf[..n], Stamp::now(), &mut events),
            },
            _ = sleep_until(session.next_deadline()) => session.tick(Stamp::now(), &mut events),
        }
    }
}
