//! The telemetry actor: one task reads the bus, publishes the dashboard state at
//! `telemetry.rate_hz`, logs every message to the foxglove `Context` (WebSocket clients and the
//! MCAP recording), and on cancellation closes the recording and stops both servers.

use crate::auth::{effective_token, is_loopback};
use crate::command::{Commander, HealthBook, LogEvent, LogLevel};
use crate::fox::{self, Directions, Params, Topics, unix_nanos};
use crate::front::{self, FrontLimits};
use crate::record::Recorder;
use crate::serve::{ServeLimits, serve};
use crate::web::{AppState, WebLimits, router};
use crate::{TelemetryError, TelemetryOptions};
use foxglove::{Context, WebSocketServerHandle};
use scout_types::Stamp;
use scout_types::bus::{Bus, Controls};
use scout_types::health::TelemetryHealth;
use scout_types::timer::sleep_until;
use serde_json::json;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::MissedTickBehavior;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// What became of the Foxglove server.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FoxgloveStatus {
    Disabled,
    Starting,
    Listening(SocketAddr),
    Failed(String),
}

/// The running telemetry server.
#[derive(Debug, Clone)]
pub struct TelemetryHandle {
    http_addr: SocketAddr,
    token: Option<String>,
    token_generated: bool,
    foxglove: watch::Receiver<FoxgloveStatus>,
    recording: watch::Receiver<Option<PathBuf>>,
    app: AppState,
    /// Where everything is logged (Foxglove clients and the recording).
    ctx: Arc<Context>,
    health: Arc<HealthBook>,
}

impl TelemetryHandle {
    /// Binds the dashboard (at once, so the address is known on return), and spawns the
    /// telemetry task and the HTTP server on `tracker`; both end on `token`.
    ///
    /// Refuses a non-loopback Foxglove bind unless `opts.foxglove.allow_remote`. On a
    /// non-loopback dashboard bind without a token, one is generated and logged with the URL
    /// ([`TelemetryHandle::dashboard_url`]).
    pub fn spawn(
        tracker: &TaskTracker,
        token: CancellationToken,
        bus: Bus,
        controls: Controls,
        health_tx: watch::Sender<TelemetryHealth>,
        opts: TelemetryOptions,
    ) -> Result<TelemetryHandle, TelemetryError> {
        if let Some(f) = &opts.foxglove
            && !is_loopback(&f.bind)
            && !f.allow_remote
        {
            return Err(TelemetryError::FoxgloveRemoteRefused { addr: f.bind });
        }
        let (auth_token, token_generated) = effective_token(&opts.http_bind, opts.token.as_deref());
        let http_err = |source| TelemetryError::HttpBind {
            addr: opts.http_bind,
            source,
        };
        let std_listener = std::net::TcpListener::bind(opts.http_bind).map_err(http_err)?;
        std_listener.set_nonblocking(true).map_err(http_err)?;
        let listener = tokio::net::TcpListener::from_std(std_listener).map_err(http_err)?;
        let http_addr = listener.local_addr().map_err(http_err)?;

        let ctx = Context::new();
        let topics = Topics::new(&ctx)?;
        let recorder = match opts.record.clone() {
            Some(target) => Some(Recorder::start(&ctx, target, opts.max_file_bytes)?),
            None => None,
        };
        let (recording_tx, recording) =
            watch::channel(recorder.as_ref().and_then(|r| r.path().map(PathBuf::from)));

        let (events_tx, events_rx) = mpsc::channel(256);
        let health = Arc::new(HealthBook::new(health_tx));
        let commander = Commander::new(controls, health.clone(), Some(events_tx));
        let app = AppState::new(
            bus.clone(),
            commander.clone(),
            auth_token.clone(),
            WebLimits {
                max_clients: opts.max_clients,
                send_timeout: opts.send_timeout,
                max_command_bytes: opts.max_command_bytes,
                request_timeout: opts.request_timeout,
            },
            opts.world.clone(),
            tracker.clone(),
            token.clone(),
        );

        let handle = TelemetryHandle {
            http_addr,
            token: auth_token,
            token_generated,
            foxglove: watch::channel(FoxgloveStatus::Disabled).1,
            recording,
            app: app.clone(),
            ctx: ctx.clone(),
            health: health.clone(),
        };
        if token_generated {
            tracing::warn!(
                "dashboard on {http_addr} is reachable from the network and no telemetry.token \
                 was set; generated one: {}",
                handle.dashboard_url()
            );
        } else {
            tracing::info!("dashboard: {}", handle.dashboard_url());
        }

        tracker.spawn(serve(
            listener,
            router(app.clone()),
            ServeLimits {
                max_connections: opts.max_connections,
                max_connections_per_ip: opts.max_connections_per_ip,
                header_timeout: opts.header_timeout,
            },
            health.clone(),
            token.clone(),
            tracker.clone(),
        ));

        let (fox_tx, fox_rx) = watch::channel(if opts.foxglove.is_some() {
            FoxgloveStatus::Starting
        } else {
            FoxgloveStatus::Disabled
        });
        let nmea_rx = bus.nmea.subscribe();
        let reports_rx = bus.drive_reports.subscribe();
        let task = Task {
            bus,
            app,
            commander,
            ctx,
            topics,
            recorder,
            recording_tx,
            fox_tx,
            events_rx,
            nmea_rx,
            reports_rx,
            period: opts.state_period(),
            foxglove: opts.foxglove.clone(),
            front: FrontLimits {
                max_clients: opts.foxglove_max_clients,
                handshake_timeout: opts.header_timeout,
            },
            health,
            tracker: tracker.clone(),
        };
        tracker.spawn(task.run(token));
        Ok(TelemetryHandle {
            foxglove: fox_rx,
            ..handle
        })
    }

    /// The dashboard's bound address (the real port when bound to port 0).
    pub fn http_addr(&self) -> SocketAddr {
        self.http_addr
    }

    /// The token in force, if any.
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }

    /// Whether the token was generated at start (non-loopback bind without one).
    pub fn token_generated(&self) -> bool {
        self.token_generated
    }

    /// The URL to open, with the token. An unspecified bind (0.0.0.0) is shown as loopback.
    pub fn dashboard_url(&self) -> String {
        let mut addr = self.http_addr;
        if addr.ip().is_unspecified() {
            addr.set_ip(std::net::Ipv4Addr::LOCALHOST.into());
        }
        match &self.token {
            Some(t) => format!("http://{addr}/?token={t}"),
            None => format!("http://{addr}/"),
        }
    }

    /// Waits until the Foxglove server is listening (or failed / is disabled).
    pub async fn foxglove_status(&self) -> FoxgloveStatus {
        let mut rx = self.foxglove.clone();
        let waited = rx
            .wait_for(|s| *s != FoxgloveStatus::Starting)
            .await
            .map(|s| s.clone());
        match waited {
            Ok(s) => s,
            Err(_) => rx.borrow().clone(),
        }
    }

    /// The Foxglove server's address, once listening.
    pub async fn foxglove_addr(&self) -> Option<SocketAddr> {
        match self.foxglove_status().await {
            FoxgloveStatus::Listening(a) => Some(a),
            _ => None,
        }
    }

    /// The recording file being written now.
    pub fn recording_path(&self) -> Option<PathBuf> {
        self.recording.borrow().clone()
    }

    /// The foxglove context everything is logged to: a channel made on it reaches the
    /// Foxglove clients and the recording.
    pub fn context(&self) -> Arc<Context> {
        self.ctx.clone()
    }

    /// The telemetry health, for what else writes to this server's recording (the cores'
    /// journal counts its losses there).
    pub fn health(&self) -> Arc<HealthBook> {
        self.health.clone()
    }

    /// The shared state behind the routes (for embedding the router elsewhere).
    pub fn app(&self) -> &AppState {
        &self.app
    }
}

/// Which inputs of the telemetry task are still open: a closed channel keeps its last value
/// and is no longer waited on. (The config and the log events cannot close: their senders are
/// in the `Controls` and the `Commander` the task holds.)
#[derive(Debug, Clone, Copy)]
struct Open {
    reports: bool,
    sensors: bool,
    fix: bool,
    goal: bool,
    plan: bool,
    map: bool,
    estop: bool,
    mission: bool,
    nmea: bool,
}

impl Default for Open {
    fn default() -> Self {
        Self {
            reports: true,
            sensors: true,
            fix: true,
            goal: true,
            plan: true,
            map: true,
            estop: true,
            mission: true,
            nmea: true,
        }
    }
}

struct Task {
    bus: Bus,
    app: AppState,
    commander: Commander,
    ctx: Arc<Context>,
    topics: Topics,
    recorder: Option<Recorder>,
    recording_tx: watch::Sender<Option<PathBuf>>,
    fox_tx: watch::Sender<FoxgloveStatus>,
    events_rx: mpsc::Receiver<LogEvent>,
    nmea_rx: broadcast::Receiver<Arc<str>>,
    /// Subscribed at spawn, so no decision made before the task first runs is missed.
    reports_rx: broadcast::Receiver<scout_types::DriveReport>,
    period: Duration,
    foxglove: Option<crate::FoxgloveOptions>,
    front: FrontLimits,
    health: Arc<HealthBook>,
    tracker: TaskTracker,
}

impl Task {
    /// Starts the Foxglove server on a private loopback port, behind the front on
    /// `opts.bind` ([`front`]), which ends on `token`.
    async fn start_foxglove(&self, token: &CancellationToken) -> Option<WebSocketServerHandle> {
        let opts = self.foxglove.as_ref()?;
        let failed = |e: &dyn std::fmt::Display| {
            let msg = format!("foxglove server on {} failed: {e}", opts.bind);
            tracing::error!("{msg}");
            self.fox_tx.send_replace(FoxgloveStatus::Failed(msg));
            None
        };
        let listener = match tokio::net::TcpListener::bind(opts.bind).await {
            Ok(l) => l,
            Err(e) => return failed(&e),
        };
        let addr = match listener.local_addr() {
            Ok(a) => a,
            Err(e) => return failed(&e),
        };
        let server = self
            .ctx
            .websocket_server()
            .name("scout")
            .bind("127.0.0.1", 0)
            .services(fox::services(&self.commander))
            .parameter_handler(Arc::new(Params {
                commander: self.commander.clone(),
            }))
            .message_backlog_size(256)
            .start()
            .await;
        match server {
            Ok(h) => {
                let backend = SocketAddr::from(([127, 0, 0, 1], h.port()));
                self.tracker.spawn(front::run(
                    listener,
                    backend,
                    self.front.clone(),
                    self.health.clone(),
                    token.clone(),
                    self.tracker.clone(),
                ));
                tracing::info!("foxglove server on ws://{addr} (subprotocol foxglove.sdk.v1)");
                self.fox_tx.send_replace(FoxgloveStatus::Listening(addr));
                Some(h)
            }
            Err(e) => failed(&e),
        }
    }

    async fn run(mut self, token: CancellationToken) {
        let fox = self.start_foxglove(&token).await;
        let mut bus = self.bus.clone();
        let mut tick_at = tokio::time::Instant::now() + self.period;
        let mut slow = tokio::time::interval(Duration::from_secs(1));
        slow.set_missed_tick_behavior(MissedTickBehavior::Skip);
        let mut open = Open::default();
        let mut directions_dirty = true;
        let mut last_behaviour = None;
        // The control path first: the scan, the navigator's output, the decision and the
        // odometry are not read when they are published but when the link reports that it
        // has written (or kept) the drive command they led to, so no telemetry work for a
        // scan runs before its drive frame. The dashboard frame goes out right then too, so
        // it shows the scan with the decision it caused and costs no wake-up of its own; the
        // tick, pushed back by each decision, covers the times no decisions come.
        let min_gap = self.period.mul_f64(0.8);
        let mut last_frame: Option<Stamp> = None;
        let mut last_power: Option<Stamp> = None;
        loop {
            let now = Stamp::now();
            let mut frame_due = false;
            tokio::select! {
                biased;
                _ = token.cancelled() => break,
                r = bus.sensors.changed(), if open.sensors => match r {
                    Ok(()) => {
                        let sensors = *bus.sensors.borrow_and_update();
                        if let Some(s) = sensors {
                            self.topics.log_sensors(&s, unix_nanos(s.stamp, now));
                            directions_dirty = true;
                        }
                        // The power monitor's state follows each frame: logged with the next
                        // frame (by its own stamp), so it costs no wake-up of its own.
                        let power = bus.power.borrow().clone();
                        if let Some(p) = power
                            && last_power != Some(p.stamp)
                        {
                            last_power = Some(p.stamp);
                            self.topics.power.log(&p, unix_nanos(p.stamp, now));
                        }
                    }
                    Err(_) => open.sensors = false,
                },
                r = bus.fix.changed(), if open.fix => match r {
                    Ok(()) => {
                        let fix = bus.fix.borrow_and_update().clone();
                        if let Some(f) = fix {
                            let cfg = bus.config.borrow().clone();
                            let heading = bus.sensors.borrow().and_then(|s| s.heading).map(|h| {
                                scout_types::angle::true_heading_deg(
                                    h.magnetic_deg,
                                    cfg.gps.declination(f.magnetic_variation_deg),
                                    cfg.gps.mount_offset_deg,
                                )
                            });
                            self.topics.log_fix(&f, heading, unix_nanos(f.stamp, now));
                            // The estimate beside the raw fix, at the fixes' rate (the
                            // estimator publishes at every input, far more than a map needs).
                            let pose = bus.pose.borrow().clone();
                            if let Some(e) = pose {
                                self.topics.log_pose(&e, unix_nanos(e.stamp, now));
                                self.app.track_pose(&e);
                            }
                            self.app.track_fix(&f);
                        }
                    }
                    Err(_) => open.fix = false,
                },
                r = bus.goal.changed(), if open.goal => match r {
                    Ok(()) => {
                        let g = bus.goal.borrow_and_update().clone();
                        let ns = unix_nanos(g.stamp, now);
                        self.topics.goal.log(&g, ns);
                        let progress = {
                            let (m, c) = (bus.mission.borrow(), bus.config.borrow());
                            crate::state::ProgressView::of(&g.state, &m, &c)
                        };
                        if let Some(p) = progress {
                            self.topics.progress.log(&p, ns);
                        }
                        directions_dirty = true;
                    }
                    Err(_) => open.goal = false,
                },
                r = self.reports_rx.recv(), if open.reports => {
                    match r {
                        // A lagging reader missed reports, not values: the watches hold the latest.
                        Ok(_) | Err(broadcast::error::RecvError::Lagged(_)) => {}
                        Err(broadcast::error::RecvError::Closed) => open.reports = false,
                    }
                    if self.log_control_path(&mut bus, now, &mut last_behaviour) {
                        directions_dirty = true;
                        frame_due = last_frame
                            .is_none_or(|t| now.saturating_duration_since(t) >= min_gap);
                        // Decisions flow: the tick must not fire between them, so it waits
                        // 2.5 periods, well beyond the next decision (see scout_types::timer).
                        tick_at = tokio::time::Instant::now() + self.period.mul_f64(2.5);
                    }
                }
                r = bus.plan.changed(), if open.plan => match r {
                    Ok(()) => {
                        let p = bus.plan.borrow_and_update().clone();
                        if let Some(p) = p {
                            self.topics.log_plan(&p, unix_nanos(p.stamp, now));
                        }
                    }
                    Err(_) => open.plan = false,
                },
                r = bus.map.changed(), if open.map => match r {
                    Ok(()) => {
                        let m = bus.map.borrow_and_update().clone();
                        if let Some(m) = m {
                            self.topics.log_map(&m, unix_nanos(now, now));
                            if self.app.has_clients() {
                                self.app.publish_map(&m);
                            }
                        }
                    }
                    Err(_) => open.map = false,
                },
                r = bus.estop.changed(), if open.estop => match r {
                    Ok(()) => {
                        let e = *bus.estop.borrow_and_update();
                        self.topics.estop.log(&e, unix_nanos(now, now));
                    }
                    Err(_) => open.estop = false,
                },
                r = bus.mission.changed(), if open.mission => match r {
                    Ok(()) => {
                        let m = bus.mission.borrow_and_update().clone();
                        let ns = unix_nanos(now, now);
                        self.topics.mission.log(&m, ns);
                        if let Some(p) = m.waypoints.first() {
                            self.topics.log_goal_fix(p.lat_deg, p.lon_deg, ns);
                        }
                    }
                    Err(_) => open.mission = false,
                },
                r = bus.config.changed() => {
                    // The config sender lives in Controls, which we hold: it cannot close.
                    if r.is_ok() {
                        let cfg = bus.config.borrow_and_update().clone();
                        self.app.config_changed();
                        if let Some(h) = &fox {
                            h.publish_parameter_values(fox::parameters(&cfg));
                        }
                    }
                }
                r = self.nmea_rx.recv(), if open.nmea => match r {
                    Ok(sentence) => {
                        self.topics.nmea.log(&json!({"sentence": &*sentence}), unix_nanos(now, now));
                    }
                    Err(broadcast::error::RecvError::Lagged(n)) => {
                        let e = LogEvent {
                            level: LogLevel::Warning,
                            message: format!("recording lost {n} NMEA sentences (telemetry task too slow)"),
                        };
                        tracing::warn!("{}", e.message);
                        self.topics.log_event(&e, unix_nanos(now, now));
                    }
                    Err(broadcast::error::RecvError::Closed) => open.nmea = false,
                },
                Some(e) = self.events_rx.recv() => {
                    self.topics.log_event(&e, unix_nanos(now, now));
                }
                () = sleep_until(Some(tick_at)) => {
                    // No decision reached the link (no board, or it stopped deciding): what
                    // the control path published is logged here instead.
                    if self.log_control_path(&mut bus, now, &mut last_behaviour) {
                        directions_dirty = true;
                    }
                    frame_due = true;
                    tick_at = tokio::time::Instant::now() + self.period;
                }
                _ = slow.tick() => {
                    let ns = unix_nanos(now, now);
                    self.topics.log_tf(ns);
                    let first = bus.mission.borrow().waypoints.first().copied();
                    if let Some(p) = first {
                        self.topics.log_goal_fix(p.lat_deg, p.lon_deg, ns);
                    }
                }
            }
            if frame_due {
                let now = Stamp::now();
                last_frame = Some(now);
                if self.app.has_clients() {
                    self.app.publish_state(now);
                } else {
                    self.app.skip_state();
                }
                if directions_dirty {
                    directions_dirty = false;
                    let cfg = bus.config.borrow().clone();
                    let variation = bus
                        .fix
                        .borrow()
                        .as_ref()
                        .and_then(|f| f.magnetic_variation_deg);
                    let d = Directions::new(
                        bus.avoidance.borrow().as_ref(),
                        bus.sensors.borrow().as_ref(),
                        &bus.goal.borrow().state,
                        &cfg,
                        variation,
                    );
                    self.topics.log_directions(&d, unix_nanos(now, now));
                }
                self.rotate_recording();
            }
        }
        self.shutdown(fox).await;
    }

    /// Logs what the control path published since the last call: the scan, the navigator's
    /// output, the drive command, the decision (and a log line when its behaviour changes),
    /// the odometry. Returns whether a new drive command was among them.
    fn log_control_path(
        &mut self,
        bus: &mut Bus,
        now: Stamp,
        last_behaviour: &mut Option<scout_types::Behaviour>,
    ) -> bool {
        if bus.scan.has_changed().unwrap_or(false) {
            let scan = bus.scan.borrow_and_update().clone();
            if let Some(s) = scan {
                self.topics.log_scan(&s, unix_nanos(s.stamp, now));
            }
        }
        if bus.avoidance.has_changed().unwrap_or(false) {
            let a = *bus.avoidance.borrow_and_update();
            if let Some(a) = a {
                self.topics.avoidance.log(&a, unix_nanos(a.stamp, now));
            }
        }
        let decided = bus.drive.has_changed().unwrap_or(false);
        if decided {
            let d = *bus.drive.borrow_and_update();
            self.topics.drive.log(&d, unix_nanos(d.stamp, now));
        }
        if bus.trace.has_changed().unwrap_or(false) {
            let t = bus.trace.borrow_and_update().clone();
            let ns = unix_nanos(t.stamp, now);
            self.topics.decision.log(&t, ns);
            if *last_behaviour != Some(t.behaviour) {
                *last_behaviour = Some(t.behaviour);
                let b = serde_json::to_value(t.behaviour).unwrap_or_default();
                let e = LogEvent {
                    level: LogLevel::Info,
                    message: format!("behaviour {}: {}", b.as_str().unwrap_or("?"), t.reason),
                };
                self.topics.log_event(&e, ns);
            }
        }
        if bus.odometry.has_changed().unwrap_or(false) {
            let d = *bus.odometry.borrow_and_update();
            if let Some(d) = d {
                self.topics.log_odometry(&d.pose, unix_nanos(d.stamp, now));
            }
        }
        decided
    }

    fn rotate_recording(&mut self) {
        let Some(rec) = self.recorder.as_mut() else {
            return;
        };
        match rec.rotate_if_full() {
            Ok(Some(path)) => {
                self.recording_tx.send_replace(Some(path));
            }
            Ok(None) => {}
            Err(e) => {
                // A full disk must not stop the dashboard; stop recording and say so.
                tracing::error!("recording stopped: {e}");
                let e = LogEvent {
                    level: LogLevel::Warning,
                    message: format!("recording stopped: {e}"),
                };
                self.topics
                    .log_event(&e, unix_nanos(Stamp::now(), Stamp::now()));
                if let Some(rec) = self.recorder.take() {
                    let _ = rec.close();
                }
                self.recording_tx.send_replace(None);
            }
        }
    }

    async fn shutdown(mut self, fox: Option<WebSocketServerHandle>) {
        // A stack stopped by an actor that died: the last line of the log and of the
        // recording says which, so a replay shows why the run ended.
        let stopped = *self.bus.stopped_actor.borrow();
        if let Some(actor) = stopped {
            let e = LogEvent {
                level: LogLevel::Error,
                message: format!(
                    "the {actor} stopped while the stack was running; the stack stopped with it"
                ),
            };
            self.topics
                .log_event(&e, unix_nanos(Stamp::now(), Stamp::now()));
        }
        if let Some(rec) = self.recorder.take() {
            match rec.close() {
                Ok(files) => {
                    for f in files {
                        tracing::info!("recording closed: {}", f.display());
                    }
                }
                Err(e) => tracing::error!("closing the recording failed: {e}"),
            }
        }
        self.recording_tx.send_replace(None);
        if let Some(h) = fox {
            let wait = h.stop().wait();
            if tokio::time::timeout(Duration::from_secs(2), wait)
                .await
                .is_err()
            {
                tracing::warn!("foxglove server did not stop within 2 s");
            }
        }
    }
}
