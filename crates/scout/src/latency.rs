//! `scout bench latency`: scan-to-drive latency, CPU share and peak memory of the whole stack.
//!
//! The stack is exactly the one of `scout run` ([`scout_stack::Stack`] with real
//! [`TcpConnector`]s); only the far ends are emulated: the TiM ([`scout_laser::emulator::serve`])
//! and the ARM board ([`scout_arm::emulator::serve`]) listen on TCP loopback (`127.0.0.1:0`).
//! The board passes a fixed good GPS fix through (NMEA, `sim.gps_rate_hz`), a goal 100 m ahead is
//! set through [`scout_types::bus::Controls::set_waypoints`], so the arbiter drives.
//!
//! **What is measured.** A tap around the TiM's socket stamps the moment the write holding the
//! ETX of an `sSN LMDscandata` telegram returned (its last byte is in the kernel); a tap around
//! the board's socket decodes what the board reads and stamps every `Drive` frame as soon as the
//! read that completed it returned. The latency of scan k is the first `Drive` frame read after
//! scan k was written. Frames that no scan caused (the arbiter's periodic tick, the link's drive
//! repeat) come on a fixed phase; the tap learns it from the frames that arrive while no scan is
//! pending, and a scan whose answer could be such a frame is not counted (`discarded`). At
//! 15 Hz the scans are timed to keep clear of that phase (a real TiM runs on its own clock; the
//! emulated one shifts a scan by a few ms at most). With `burst`, the next scan is written as
//! soon as the previous one was answered (or after a timeout).
//!
//! **What the CPU figure contains.** The emulators, the taps, the benchmark's driver and the
//! dashboard client run on a thread and runtime of their own; `cpu_percent` is the CPU time of
//! every other thread of the process over the measurement window (the scheduler's exact
//! account, `/proc/self/task/*/schedstat`; clock ticks where that is missing), in % of one
//! core: the Scout stack (all actors, the runtime, telemetry with one dashboard client).
//! `cpu_percent_process` is the whole process. `rss_mb` is the process's peak resident set
//! (`VmHWM`), emulators included (they allocate a few buffers).
//!
//! **The floor** (`--floor`): the same harness with a forwarder in place of the stack, which
//! answers every scan at once ([`floor_forwarder`]). Its latency is what the machine's
//! loopback and thread wake-ups cost before Scout does anything.

use anyhow::Context;
use scout_arm::emulator::{BoardInputs, WheelCommand};
use scout_laser::emulator::{EmulatedScan, EmulatorOptions as TimOptions};
use scout_link::{Feed, FrameAccumulator, HostToBoard};
use scout_sim::geo::Datum;
use scout_sim::geom::Vec2;
use scout_stack::{Devices, Stack};
use scout_telemetry::TelemetryOptions;
use scout_types::Scan;
use scout_types::config::{Config, LaserTransport};
use scout_types::io::{BoxDuplex, TcpConnector};
use serde::Serialize;
use std::io;
use std::pin::Pin;
use std::process::ExitCode;
use std::sync::Arc;
use std::task::{Context as TaskContext, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{mpsc, oneshot, watch};
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// How one run goes.
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyOptions {
    /// Length of the measurement window (after the warm-up).
    pub seconds: f64,
    /// Scans as fast as the stack answers them instead of 15 Hz.
    pub burst: bool,
    /// Connect one dashboard client to the telemetry WebSocket.
    pub dashboard: bool,
    /// Measure the machine instead of Scout: a forwarder that answers every scan telegram
    /// with a fixed drive frame at once stands where the stack would (see [`floor_forwarder`]).
    pub floor: bool,
    /// Longest wait for the stack to connect and start driving.
    pub warmup_timeout: Duration,
}

impl Default for LatencyOptions {
    fn default() -> Self {
        Self {
            seconds: 10.0,
            burst: false,
            dashboard: true,
            floor: false,
            warmup_timeout: Duration::from_secs(20),
        }
    }
}

/// The result (the JSON of `--json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LatencyReport {
    /// Scans whose drive frame was measured.
    pub samples: usize,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    /// The stack's CPU time over the window, % of one core (emulators and dashboard client
    /// excluded, see the module documentation).
    pub cpu_percent: f64,
    /// Peak resident set of the process, MiB.
    pub rss_mb: f64,
    /// The whole process's CPU, emulators included, % of one core.
    pub cpu_percent_process: f64,
    /// "15hz" or "burst".
    pub mode: &'static str,
    /// Scans written in the window.
    pub scans: u64,
    /// Scans no drive frame answered within the window of attribution.
    pub unanswered: u64,
    /// Scans whose answer could not be told apart from a tick or repeat frame.
    pub discarded: u64,
    /// Dashboard state messages the client read in the window.
    pub dashboard_messages: u64,
    /// Wall time of the window, s.
    pub window_s: f64,
    /// The first hop alone: scan written -> the laser actor has read it (the stamp of the
    /// published scan): loopback TCP and the wake-up of a tokio worker. The rest of the
    /// latency is parsing, fuzzy, arbiter, the link's frame, loopback and the board's wake-up.
    pub ingest_p50_us: f64,
    pub ingest_p99_us: f64,
    /// How often the stack's threads went to sleep and were woken, per second (voluntary
    /// context switches, emulators' thread excluded). On a virtual machine each wake-up costs
    /// more CPU than the work it does, so this explains `cpu_percent`.
    pub wakeups_per_s: f64,
}

/// How long the stack (or the floor's forwarder) may take to stop after the measurement.
const STOP_DEADLINE: Duration = Duration::from_secs(2);

/// A scan period of the TiM310, s.
const SCAN_PERIOD_S: f64 = 1.0 / 15.0;
/// Scans are not written this close before a predicted tick frame…
const GUARD_BEFORE: Duration = Duration::from_millis(2);
/// …nor this long after one (the tick frame and its processing are gone by then).
const GUARD_AFTER: Duration = Duration::from_millis(6);
/// A tick frame this much later than predicted means the tick itself moved.
const PHASE_SHIFT: Duration = Duration::from_millis(5);
/// Burst mode: give up on an answer after this long.
const BURST_TIMEOUT: Duration = Duration::from_millis(20);

/// What the taps saw.
#[derive(Debug, Clone, Copy)]
enum Event {
    /// The last byte of a scan telegram was written.
    ScanWritten(Instant),
    /// The board read a drive frame.
    Drive(Instant),
}

/// Finds the ends of `sSN LMDscandata` telegrams (CoLa A: STX payload ETX) in written bytes,
/// across any split of the writes.
#[derive(Debug, Default)]
struct ScanEnds {
    in_telegram: bool,
    head: Vec<u8>,
}

const SCAN_HEAD: &[u8] = b"sSN LMDscandata";

impl ScanEnds {
    /// Whether a scan telegram ended in `bytes`.
    fn saw(&mut self, bytes: &[u8]) -> bool {
        let mut scan_ended = false;
        for &b in bytes {
            match b {
                0x02 => {
                    self.in_telegram = true;
                    self.head.clear();
                }
                0x03 if self.in_telegram => {
                    self.in_telegram = false;
                    scan_ended |= self.head == SCAN_HEAD;
                }
                _ if self.in_telegram && self.head.len() < SCAN_HEAD.len() => self.head.push(b),
                _ => {}
            }
        }
        scan_ended
    }
}

/// Around the emulated TiM's socket: stamps the end of every `sSN LMDscandata` telegram.
struct TimTap {
    inner: TcpStream,
    events: mpsc::UnboundedSender<Event>,
    ends: ScanEnds,
}

impl AsyncRead for TimTap {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut TaskContext<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_read(cx, buf)
    }
}

impl AsyncWrite for TimTap {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut TaskContext<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let r = Pin::new(&mut self.inner).poll_write(cx, buf);
        if let Poll::Ready(Ok(n)) = r {
            let at = Instant::now();
            if self.ends.saw(buf.get(..n).unwrap_or_default()) {
                let _ = self.events.send(Event::ScanWritten(at));
            }
        }
        r
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut TaskContext<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut TaskContext<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}

/// Around the emulated board's socket: decodes what the board reads, stamps each `Drive`.
struct BoardTap {
    inner: TcpStream,
    events: mpsc::UnboundedSender<Event>,
    acc: FrameAccumulator,
}

impl AsyncRead for BoardTap {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut TaskContext<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let before = buf.filled().len();
        let r = Pin::new(&mut self.inner).poll_read(cx, buf);
        if let Poll::Ready(Ok(())) = r {
            let at = Instant::now();
            let mut bytes = buf.filled().get(before..).unwrap_or_default();
            loop {
                match self.acc.feed::<HostToBoard>(bytes) {
                    Feed::Pending => break,
                    Feed::Bad { rest, .. } => bytes = rest,
                    Feed::Frame { msg, rest } => {
                        bytes = rest;
                        if matches!(msg, HostToBoard::Drive(_)) {
                            let _ = self.events.send(Event::Drive(at));
                        }
                    }
                }
            }
        }
        r
    }
}

impl AsyncWrite for BoardTap {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut TaskContext<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.inner).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut TaskContext<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut TaskContext<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}

/// Where the frames nobody's scan caused come: `phase + n·period`.
#[derive(Debug, Clone, Copy)]
struct TickPhase {
    period: Duration,
    last: Option<Instant>,
}

impl TickPhase {
    fn new(config: &Config) -> Self {
        let hz = if config.arbiter.tick_hz.is_finite() {
            config.arbiter.tick_hz.clamp(1.0, 1000.0)
        } else {
            20.0
        };
        Self {
            period: Duration::from_secs_f64(1.0 / hz),
            last: None,
        }
    }

    /// A frame no scan caused arrived at `at`. Frames come late (timer rounding, a busy
    /// machine), never early: keep the earliest phase seen, unless the tick really moved (tokio
    /// re-times an interval that fell more than 5 ms behind).
    fn saw(&mut self, at: Instant) {
        let predicted = self.next_at_or_after(at.checked_sub(self.period / 2).unwrap_or(at));
        self.last = match predicted {
            Some(p) if at >= p && at - p < PHASE_SHIFT => Some(p),
            _ => Some(at),
        };
    }

    /// The first predicted tick frame at or after `t`.
    fn next_at_or_after(&self, t: Instant) -> Option<Instant> {
        let last = self.last?;
        if t <= last {
            return Some(last);
        }
        let p = self.period.as_nanos().max(1);
        let n = (t - last).as_nanos().div_ceil(p);
        Some(last + Duration::from_nanos(u64::try_from(n * p).ok()?))
    }

    /// Whether a tick frame is predicted in `[from, to]`.
    fn within(&self, from: Instant, to: Instant) -> bool {
        self.next_at_or_after(from).is_some_and(|t| t <= to)
    }
}

/// The scan ranges: free ahead (3 m), a few mm of "noise" so that no two scans are equal.
fn scan(k: u64) -> EmulatedScan {
    let ranges = (0..271u64)
        .map(|i| 3000 + ((i * 7 + k * 13) % 11) as u16)
        .collect();
    EmulatedScan::tim310(ranges)
}

/// Percentile (in tenths of a percent: 999 = p99.9) by nearest rank of sorted `v`, ns -> µs.
fn percentile(v: &[u64], per_mille: usize) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    // Integer ranks: 0.999 · 1000 must be 999, not 1000 after rounding up a float.
    let rank = (per_mille * v.len()).div_ceil(1000);
    v.get(rank.clamp(1, v.len()) - 1).copied().unwrap_or(0) as f64 / 1000.0
}

/// utime + stime in clock ticks from a `/proc/.../stat` line.
fn stat_ticks(path: &str) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    // The command name may hold spaces: fields count from the last ')'.
    let rest = text.get(text.rfind(')')? + 1..)?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: u64 = f.get(11)?.parse().ok()?;
    let stime: u64 = f.get(12)?.parse().ok()?;
    Some(utime + stime)
}

/// Linux reports CPU time in USER_HZ ticks, 100 per second on every current architecture.
const TICKS_PER_NS: u64 = 10_000_000;

/// The first field of a `schedstat` file: the scheduler's exact account of the time a thread
/// ran, ns (tick sampling, 10 ms, is too coarse for a stack that runs ~20 ms a second).
fn schedstat_ns(path: &std::path::Path) -> Option<u64> {
    std::fs::read_to_string(path)
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// `voluntary_ctxt_switches` of a `/proc/.../status` file.
fn voluntary_switches(path: &std::path::Path) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix("voluntary_ctxt_switches:"))?
        .trim()
        .parse()
        .ok()
}

/// This thread's id (the name of `/proc/thread-self`).
fn own_tid() -> Option<u64> {
    std::fs::read_link("/proc/thread-self")
        .ok()?
        .file_name()?
        .to_str()?
        .parse()
        .ok()
}

/// CPU time so far: every live thread of the process (by thread id) and the calling thread.
struct CpuSnapshot {
    threads: std::collections::BTreeMap<u64, u64>,
    /// Voluntary context switches (a thread went to sleep: one wake-up each) by thread id.
    sleeps: std::collections::BTreeMap<u64, u64>,
    own_ns: Option<u64>,
    /// Fallback when `schedstat` is missing (a kernel without `CONFIG_SCHED_INFO`).
    process_ticks: Option<u64>,
    own_ticks: Option<u64>,
}

impl CpuSnapshot {
    fn take() -> Self {
        let mut threads = std::collections::BTreeMap::new();
        let mut sleeps = std::collections::BTreeMap::new();
        if let Ok(dir) = std::fs::read_dir("/proc/self/task") {
            for entry in dir.flatten() {
                let Some(tid) = entry.file_name().to_str().and_then(|t| t.parse().ok()) else {
                    continue;
                };
                if let Some(ns) = schedstat_ns(&entry.path().join("schedstat")) {
                    threads.insert(tid, ns);
                }
                if let Some(n) = voluntary_switches(&entry.path().join("status")) {
                    sleeps.insert(tid, n);
                }
            }
        }
        Self {
            threads,
            sleeps,
            own_ns: schedstat_ns(std::path::Path::new("/proc/thread-self/schedstat")),
            process_ticks: stat_ticks("/proc/self/stat"),
            own_ticks: stat_ticks("/proc/thread-self/stat"),
        }
    }

    /// Wake-ups since `earlier` of every thread but the calling one.
    fn wakeups_since(&self, earlier: &Self, own_tid: Option<u64>) -> u64 {
        self.sleeps
            .iter()
            .filter(|(tid, _)| Some(**tid) != own_tid)
            .map(|(tid, n)| n.saturating_sub(earlier.sleeps.get(tid).copied().unwrap_or(0)))
            .sum()
    }

    /// (process, calling thread) CPU ns since `earlier`. A thread that ended in between is
    /// missed (the stack starts none while it runs; the runtime's blocking pool idles).
    fn since(&self, earlier: &Self) -> (u64, u64) {
        match (self.own_ns, earlier.own_ns, self.threads.is_empty()) {
            (Some(own1), Some(own0), false) => {
                let process = self
                    .threads
                    .iter()
                    .map(|(tid, ns)| {
                        ns.saturating_sub(earlier.threads.get(tid).copied().unwrap_or(0))
                    })
                    .sum();
                (process, own1.saturating_sub(own0))
            }
            _ => {
                let d = |a: Option<u64>, b: Option<u64>| {
                    a.unwrap_or(0).saturating_sub(b.unwrap_or(0)) * TICKS_PER_NS
                };
                (
                    d(self.process_ticks, earlier.process_ticks),
                    d(self.own_ticks, earlier.own_ticks),
                )
            }
        }
    }
}

/// Peak resident set, MiB.
fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(0.0, |kb| kb / 1024.0)
}

/// What the emulator thread hands back.
#[derive(Debug, Default)]
struct DriverResult {
    latencies_ns: Vec<u64>,
    ingest_ns: Vec<u64>,
    scans: u64,
    unanswered: u64,
    discarded: u64,
    dashboard_messages: u64,
    window_s: f64,
    process_cpu_ns: u64,
    own_cpu_ns: u64,
    stack_wakeups: u64,
}

/// The emulated devices' loopback addresses.
struct EmulatorSide {
    tim_addr: std::net::SocketAddr,
    board_addr: std::net::SocketAddr,
}

/// Runs one measurement. Call on a multi-thread runtime (the stack runs there; the emulators
/// get a thread of their own).
pub async fn measure(config: Config, opts: LatencyOptions) -> anyhow::Result<LatencyReport> {
    let mut config = config;
    config.laser.transport = LaserTransport::Tcp;
    config.record.enabled = false;
    config.telemetry.foxglove = false;
    let (addr_tx, addr_rx) = oneshot::channel::<io::Result<EmulatorSide>>();
    let (dash_tx, dash_rx) = oneshot::channel::<Option<std::net::SocketAddr>>();
    let (moving_tx, moving_rx) = watch::channel(false);
    let (result_tx, result_rx) = oneshot::channel::<DriverResult>();
    let (release_tx, release_rx) = oneshot::channel::<()>();
    let (scan_tx, scan_rx) = oneshot::channel::<watch::Receiver<Option<Arc<Scan>>>>();
    let emu_config = config.clone();
    let emu_opts = opts.clone();
    let emu = std::thread::Builder::new()
        .name("bench-emulators".into())
        .spawn(move || -> anyhow::Result<()> {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .context("building the emulators' runtime")?;
            rt.block_on(emulators(
                emu_config,
                emu_opts,
                EmulatorLinks {
                    addr_tx,
                    dash_rx,
                    moving: moving_rx,
                    scan: scan_rx,
                    result_tx,
                    release: release_rx,
                },
            ))
        })
        .context("starting the emulators' thread")?;

    let side = addr_rx
        .await
        .context("the emulators' thread ended early")?
        .context("binding the emulators' loopback ports")?;
    config.laser.tcp_addr = side.tim_addr.to_string();
    // The floor's forwarder (the stack has its own tracker and token).
    let tracker = TaskTracker::new();
    let token = CancellationToken::new();
    // Kept alive until the end: the floor's stand-in for the stack's scan channel.
    let (_floor_scan_tx, floor_scan_rx) = watch::channel(None);
    let (stack, watcher) = if opts.floor {
        let _ = dash_tx.send(None);
        let _ = scan_tx.send(floor_scan_rx);
        let _ = moving_tx.send(true);
        let stop = token.clone();
        tracker.spawn(async move {
            tokio::select! {
                _ = stop.cancelled() => {}
                r = floor_forwarder(side.tim_addr, side.board_addr) => {
                    if let Err(e) = r {
                        tracing::warn!("latency floor forwarder: {e}");
                    }
                }
            }
        });
        (None, None)
    } else {
        let telemetry = if opts.dashboard {
            let mut t = TelemetryOptions::from_config(&config)?;
            t.http_bind = std::net::SocketAddr::from(([127, 0, 0, 1], 0));
            t.token = None;
            t.foxglove = None;
            t.record = None;
            Some(t)
        } else {
            None
        };
        let connect_timeout = Duration::from_secs(2);
        let stack = Stack::start(
            &token,
            config,
            Devices {
                laser: TcpConnector {
                    addr: side.tim_addr.to_string(),
                    timeout: connect_timeout,
                },
                arm: TcpConnector {
                    addr: side.board_addr.to_string(),
                    timeout: connect_timeout,
                },
            },
            telemetry,
        )
        .context("starting the dashboard")?;
        let _ = dash_tx.send(stack.telemetry.as_ref().map(|t| t.http_addr()));
        let _ = scan_tx.send(stack.bus.scan.clone());
        let datum = bench_datum();
        let goal = datum
            .geo_point(Vec2 { x: 0.0, y: 100.0 })
            .context("the benchmark's goal is not a valid position")?;
        stack.controls.set_waypoints(vec![goal]);

        // Tell the driver when the arbiter drives (the GPS is trusted, the goal is set).
        let mut drive = stack.bus.drive.clone();
        let watcher = tokio::spawn(async move {
            loop {
                if drive.changed().await.is_err() {
                    return;
                }
                let d = *drive.borrow_and_update();
                if d.left.0 != 0.0 || d.right.0 != 0.0 {
                    let _ = moving_tx.send(true);
                    return;
                }
            }
        });
        // The stack's handles (and so its channels) live until the measurement ends.
        (Some(stack), Some(watcher))
    };

    let outcome = result_rx.await;
    if let Some(w) = watcher {
        w.abort();
    }
    // Stop the stack while the emulated devices still listen (its stop reaches the board).
    if let Some(stack) = &stack {
        stack.shutdown(STOP_DEADLINE).await;
    }
    token.cancel();
    tracker.close();
    let _ = tokio::time::timeout(STOP_DEADLINE, tracker.wait()).await;
    let _ = release_tx.send(());
    let joined = tokio::task::spawn_blocking(move || emu.join())
        .await
        .context("waiting for the emulators' thread")?
        .map_err(|_| anyhow::anyhow!("the emulators' thread panicked"))?;
    let r = match outcome {
        Ok(r) => r,
        Err(_) => {
            joined?;
            anyhow::bail!("the emulators' thread ended without a result");
        }
    };
    let mut lat = r.latencies_ns;
    lat.sort_unstable();
    let mut ingest = r.ingest_ns;
    ingest.sort_unstable();
    let window = r.window_s.max(1e-9);
    let process_s = r.process_cpu_ns as f64 / 1e9;
    let own_s = r.own_cpu_ns as f64 / 1e9;
    let round = |x: f64| (x * 1000.0).round() / 1000.0;
    Ok(LatencyReport {
        samples: lat.len(),
        p50_us: percentile(&lat, 500),
        p99_us: percentile(&lat, 990),
        p999_us: percentile(&lat, 999),
        max_us: lat.last().map_or(0.0, |&m| m as f64 / 1000.0),
        cpu_percent: round(100.0 * (process_s - own_s).max(0.0) / window),
        rss_mb: round(peak_rss_mb()),
        cpu_percent_process: round(100.0 * process_s / window),
        mode: match (opts.floor, opts.burst) {
            (false, false) => "15hz",
            (false, true) => "burst",
            (true, false) => "floor-15hz",
            (true, true) => "floor-burst",
        },
        scans: r.scans,
        unanswered: r.unanswered,
        discarded: r.discarded,
        dashboard_messages: r.dashboard_messages,
        window_s: round(r.window_s),
        ingest_p50_us: percentile(&ingest, 500),
        ingest_p99_us: percentile(&ingest, 990),
        wakeups_per_s: round(r.stack_wakeups as f64 / window),
    })
}

/// The machine's floor for this measurement: the same two loopback hops and thread wake-ups
/// as the stack's path, with no work between them. It switches the emulated TiM's stream on
/// (CoLa A `sEN LMDscandata 1`) and answers every telegram end (ETX) it reads with one fixed
/// `Drive` frame to the emulated board. Scout's latency minus this is what Scout adds.
async fn floor_forwarder(tim: std::net::SocketAddr, board: std::net::SocketAddr) -> io::Result<()> {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut tim = TcpStream::connect(tim).await?;
    tim.set_nodelay(true)?;
    let mut board = TcpStream::connect(board).await?;
    board.set_nodelay(true)?;
    let mut frame_buf = [0u8; scout_link::MAX_FRAME_LEN];
    let drive = HostToBoard::Drive(scout_link::Drive {
        seq: 0,
        left_mm_s: 100,
        right_mm_s: 100,
        ttl_ms: scout_link::DEFAULT_DRIVE_TTL_MS,
    });
    let frame = scout_link::encode(&drive, &mut frame_buf)
        .map_err(|e| io::Error::other(format!("encoding the floor's drive frame: {e}")))?
        .to_vec();
    tim.write_all(b"\x02sEN LMDscandata 1\x03").await?;
    let mut buf = vec![0u8; 16 * 1024];
    loop {
        let n = tim.read(&mut buf).await?;
        if n == 0 {
            return Ok(());
        }
        if buf.get(..n).is_some_and(|b| b.contains(&0x03)) {
            board.write_all(&frame).await?;
        }
    }
}

fn bench_datum() -> Datum {
    Datum::new(51.0, 7.0)
}

/// The channels between [`measure`] and the emulators' thread.
struct EmulatorLinks {
    addr_tx: oneshot::Sender<io::Result<EmulatorSide>>,
    dash_rx: oneshot::Receiver<Option<std::net::SocketAddr>>,
    /// True once the arbiter drives.
    moving: watch::Receiver<bool>,
    /// The stack's scans (read, never awaited: their stamps give the first hop).
    scan: oneshot::Receiver<watch::Receiver<Option<Arc<Scan>>>>,
    result_tx: oneshot::Sender<DriverResult>,
    /// The stack has stopped: the devices may go.
    release: oneshot::Receiver<()>,
}

/// The emulators' thread: TiM and board on loopback, the GPS feed, the dashboard client and
/// the driver that writes scans and attributes drive frames.
async fn emulators(
    config: Config,
    opts: LatencyOptions,
    links: EmulatorLinks,
) -> anyhow::Result<()> {
    let EmulatorLinks {
        addr_tx,
        dash_rx,
        mut moving,
        scan: stack_scan,
        result_tx,
        release,
    } = links;
    let bind = || TcpListener::bind(("127.0.0.1", 0));
    let (tim, board) = match (bind().await, bind().await) {
        (Ok(t), Ok(b)) => (t, b),
        (Err(e), _) | (_, Err(e)) => {
            let _ = addr_tx.send(Err(e));
            anyhow::bail!("cannot bind a loopback port");
        }
    };
    let side = EmulatorSide {
        tim_addr: tim.local_addr()?,
        board_addr: board.local_addr()?,
    };
    let _ = addr_tx.send(Ok(side));
    let (events_tx, mut events) = mpsc::unbounded_channel();
    let (scan_tx, scan_rx) = mpsc::channel::<EmulatedScan>(4);
    let stop = CancellationToken::new();
    let tasks = TaskTracker::new();

    // The TiM: the first connection (the laser actor's) is the measured one.
    let ev = events_tx.clone();
    let tim_stop = stop.clone();
    tasks.spawn(async move {
        let accepted = tokio::select! {
            _ = tim_stop.cancelled() => return,
            a = tim.accept() => a,
        };
        let Ok((sock, _)) = accepted else { return };
        let _ = sock.set_nodelay(true);
        let tap: BoxDuplex = Box::new(TimTap {
            inner: sock,
            events: ev,
            ends: ScanEnds::default(),
        });
        tokio::select! {
            _ = tim_stop.cancelled() => {}
            r = scout_laser::emulator::serve(tap, scan_rx, TimOptions::default()) => {
                if let Err(e) = r {
                    tracing::warn!("emulated TiM: {e}");
                }
            }
        }
    });

    // The board, with a fixed good fix passed through as NMEA.
    let (inputs_tx, inputs_rx) = watch::channel(BoardInputs::default());
    let (nmea_tx, nmea_rx) = mpsc::channel::<Vec<u8>>(16);
    let (wheels_tx, _wheels_rx) = watch::channel(WheelCommand::default());
    let ev = events_tx.clone();
    let board_stop = stop.clone();
    tasks.spawn(async move {
        let _inputs = inputs_tx;
        let accepted = tokio::select! {
            _ = board_stop.cancelled() => return,
            a = board.accept() => a,
        };
        let Ok((sock, _)) = accepted else { return };
        let _ = sock.set_nodelay(true);
        let tap: BoxDuplex = Box::new(BoardTap {
            inner: sock,
            events: ev,
            acc: FrameAccumulator::new(),
        });
        let emu_opts = scout_arm::emulator::EmulatorOptions::default();
        tokio::select! {
            _ = board_stop.cancelled() => {}
            r = scout_arm::emulator::serve(tap, inputs_rx, nmea_rx, wheels_tx, emu_opts) => {
                if let Err(e) = r {
                    tracing::warn!("emulated board: {e}");
                }
            }
        }
    });
    let gps_rate = if config.sim.gps_rate_hz.is_finite() {
        config.sim.gps_rate_hz.clamp(1.0, 20.0)
    } else {
        5.0
    };
    let gps_stop = stop.clone();
    tasks.spawn(async move {
        let datum = bench_datum();
        let mut every = tokio::time::interval(Duration::from_secs_f64(1.0 / gps_rate));
        let mut t = 0.0;
        loop {
            tokio::select! {
                _ = gps_stop.cancelled() => return,
                _ = every.tick() => {}
            }
            let epoch = scout_sim::gps::Epoch {
                t,
                pos: Some(Vec2 { x: 0.0, y: 0.0 }),
                satellites: 12,
                hdop: 0.8,
                speed: 0.0,
                course_deg: 0.0,
            };
            t += 1.0 / gps_rate;
            if nmea_tx
                .send(scout_sim::gps::nmea(&epoch, &datum).into_bytes())
                .await
                .is_err()
            {
                return;
            }
        }
    });

    // The dashboard client.
    let dash_count = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    if let Ok(Some(addr)) = dash_rx.await {
        let count = dash_count.clone();
        let dash_stop = stop.clone();
        tasks.spawn(async move {
            tokio::select! {
                _ = dash_stop.cancelled() => {}
                r = dashboard_client(addr, count) => {
                    if let Err(e) = r {
                        tracing::warn!("dashboard client: {e}");
                    }
                }
            }
        });
    }

    let stack_scan = stack_scan.await.context("the stack did not start")?;
    let mut driver = Driver {
        stack_scan,
        events: &mut events,
        scans: &scan_tx,
        ticks: TickPhase::new(&config),
        k: 0,
    };
    // Warm-up: 15 Hz scans until the arbiter drives.
    let warmup_end = Instant::now() + opts.warmup_timeout;
    let mut next = Instant::now();
    while !*moving.borrow_and_update() {
        if Instant::now() > warmup_end {
            stop.cancel();
            anyhow::bail!(
                "the stack did not start driving within {:?} (laser, board link or GPS trust missing)",
                opts.warmup_timeout
            );
        }
        driver.scan_15hz(&mut next, None).await?;
    }
    // Settle at 15 Hz for a second (and learn the tick phase), then measure.
    for _ in 0..15 {
        driver.scan_15hz(&mut next, None).await?;
    }
    let mut stats = Stats::default();
    let cpu0 = CpuSnapshot::take();
    let dash0 = dash_count.load(std::sync::atomic::Ordering::Relaxed);
    let t0 = Instant::now();
    let end = t0 + Duration::from_secs_f64(opts.seconds.max(0.1));
    while Instant::now() < end {
        if opts.burst {
            driver.scan_burst(&mut stats).await?;
        } else {
            driver.scan_15hz(&mut next, Some(&mut stats)).await?;
        }
    }
    let window_s = t0.elapsed().as_secs_f64();
    let cpu1 = CpuSnapshot::take();
    let (process_cpu_ns, own_cpu_ns) = cpu1.since(&cpu0);
    let stack_wakeups = cpu1.wakeups_since(&cpu0, own_tid());
    let dash1 = dash_count.load(std::sync::atomic::Ordering::Relaxed);
    let result = DriverResult {
        latencies_ns: stats.latencies_ns,
        ingest_ns: stats.ingest_ns,
        scans: stats.scans,
        unanswered: stats.unanswered,
        discarded: stats.discarded,
        dashboard_messages: dash1.saturating_sub(dash0),
        window_s,
        process_cpu_ns,
        own_cpu_ns,
        stack_wakeups,
    };
    let _ = result_tx.send(result);
    // Serve on until the stack has stopped (or gave up), then end the devices.
    let _ = tokio::time::timeout(Duration::from_secs(5), release).await;
    stop.cancel();
    tasks.close();
    let _ = tokio::time::timeout(Duration::from_secs(1), tasks.wait()).await;
    Ok(())
}

#[derive(Debug, Default)]
struct Stats {
    latencies_ns: Vec<u64>,
    ingest_ns: Vec<u64>,
    scans: u64,
    unanswered: u64,
    discarded: u64,
}

struct Driver<'a> {
    stack_scan: watch::Receiver<Option<Arc<Scan>>>,
    events: &'a mut mpsc::UnboundedReceiver<Event>,
    scans: &'a mpsc::Sender<EmulatedScan>,
    ticks: TickPhase,
    k: u64,
}

/// How a written scan was answered.
enum Answer {
    Frame(Instant),
    /// Nothing within the window.
    None,
}

impl Driver<'_> {
    /// When the laser actor read the newest scan, if after `written`.
    fn scan_read_after(&self, written: Instant) -> Option<Instant> {
        let stamp = self.stack_scan.borrow().as_ref().map(|s| s.stamp)?;
        (stamp >= written).then_some(stamp)
    }

    /// Frames that arrive while no scan is pending are ticks or repeats: learn their phase.
    fn drain(&mut self) {
        while let Ok(ev) = self.events.try_recv() {
            if let Event::Drive(at) = ev {
                self.ticks.saw(at);
            }
        }
    }

    /// Sleeps until `until`, learning from the frames that come meanwhile.
    async fn idle_until(&mut self, until: Instant) {
        loop {
            tokio::select! {
                _ = tokio::time::sleep_until(until) => break,
                ev = self.events.recv() => match ev {
                    Some(Event::Drive(at)) => self.ticks.saw(at),
                    Some(Event::ScanWritten(_)) => {}
                    None => break,
                },
            }
        }
    }

    /// Writes the next scan; returns when its last byte was written, or `None` if the TiM is
    /// not streaming (yet) and nothing was written within 200 ms.
    async fn write_scan(&mut self) -> anyhow::Result<Option<Instant>> {
        self.drain();
        self.scans
            .send(scan(self.k))
            .await
            .map_err(|_| anyhow::anyhow!("the emulated TiM ended"))?;
        self.k += 1;
        let deadline = Instant::now() + Duration::from_millis(200);
        loop {
            tokio::select! {
                _ = tokio::time::sleep_until(deadline) => return Ok(None),
                ev = self.events.recv() => match ev {
                    Some(Event::ScanWritten(at)) => return Ok(Some(at)),
                    Some(Event::Drive(at)) => self.ticks.saw(at),
                    None => anyhow::bail!("the emulators' taps ended"),
                },
            }
        }
    }

    /// The first drive frame after `written`, until `deadline`.
    async fn answer(&mut self, deadline: Instant) -> Answer {
        loop {
            tokio::select! {
                _ = tokio::time::sleep_until(deadline) => return Answer::None,
                ev = self.events.recv() => match ev {
                    Some(Event::Drive(at)) => return Answer::Frame(at),
                    Some(Event::ScanWritten(_)) => {}
                    None => return Answer::None,
                },
            }
        }
    }

    /// One scan on the 15 Hz schedule `next`, kept clear of the tick phase.
    async fn scan_15hz(
        &mut self,
        next: &mut Instant,
        stats: Option<&mut Stats>,
    ) -> anyhow::Result<()> {
        let mut at = *next;
        if let Some(tick) = self
            .ticks
            .next_at_or_after(at.checked_sub(GUARD_AFTER).unwrap_or(at))
            && tick <= at + GUARD_BEFORE
        {
            at = tick + GUARD_AFTER;
        }
        *next += Duration::from_secs_f64(SCAN_PERIOD_S);
        self.idle_until(at).await;
        let Some(written) = self.write_scan().await? else {
            return Ok(());
        };
        // Attribute until shortly before the next predicted tick frame.
        let cap = written + Duration::from_secs_f64(SCAN_PERIOD_S) - Duration::from_millis(1);
        let deadline = self
            .ticks
            .next_at_or_after(written + Duration::from_micros(300))
            .map_or(cap, |t| (t - Duration::from_micros(300)).min(cap));
        let answer = self.answer(deadline).await;
        if let Some(s) = stats {
            s.scans += 1;
            match answer {
                Answer::Frame(f) => {
                    s.latencies_ns.push(nanos(f - written));
                    if let Some(read) = self.scan_read_after(written) {
                        s.ingest_ns.push(nanos(read - written));
                    }
                }
                Answer::None => s.unanswered += 1,
            }
        }
        Ok(())
    }

    /// One scan as soon as the previous one was answered.
    async fn scan_burst(&mut self, stats: &mut Stats) -> anyhow::Result<()> {
        let Some(written) = self.write_scan().await? else {
            return Ok(());
        };
        stats.scans += 1;
        match self.answer(written + BURST_TIMEOUT).await {
            Answer::Frame(f) => {
                if self
                    .ticks
                    .within(written - GUARD_BEFORE, f + Duration::from_micros(500))
                {
                    // A tick frame may have come first; let everything drain before the next.
                    stats.discarded += 1;
                    self.idle_until(Instant::now() + GUARD_AFTER).await;
                } else {
                    stats.latencies_ns.push(nanos(f - written));
                    if let Some(read) = self.scan_read_after(written) {
                        stats.ingest_ns.push(nanos(read - written));
                    }
                }
            }
            Answer::None => stats.unanswered += 1,
        }
        Ok(())
    }
}

fn nanos(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// A dashboard: opens the telemetry WebSocket (`/ws`) and reads every state message, as the
/// browser page does (tokio-tungstenite answers pings itself).
async fn dashboard_client(
    addr: std::net::SocketAddr,
    count: std::sync::Arc<std::sync::atomic::AtomicU64>,
) -> io::Result<()> {
    use futures_util::StreamExt;
    use tokio_tungstenite::tungstenite::Message;
    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/ws"))
        .await
        .map_err(|e| io::Error::other(format!("the dashboard refused the WebSocket: {e}")))?;
    while let Some(msg) = ws.next().await {
        match msg.map_err(io::Error::other)? {
            Message::Text(_) | Message::Binary(_) => {
                count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
            Message::Close(_) => return Ok(()),
            _ => {}
        }
    }
    Ok(())
}

/// The readable table.
pub fn table(r: &LatencyReport) -> String {
    let mark = |ok: bool| if ok { "ok" } else { "MISSED" };
    format!(
        "scout bench latency ({mode}, {window:.1} s): scan written by the emulated TiM -> drive frame read by the emulated board\n\
         {:<22} {:>12} {:>10}\n\
         {:<22} {:>12} {:>10}\n\
         {:<22} {:>12.1} {:>10}\n\
         {:<22} {:>12.1} {:>10}\n\
         {:<22} {:>12.1} {:>10}\n\
         {:<22} {:>12.1} {:>10}\n\
         {:<22} {:>12.2} {:>10}\n\
         {:<22} {:>12.2} {:>10}\n\
         {:<22} {:>12.2} {:>10}\n\
         first hop (TiM write -> laser actor read): p50 {i50:.1} µs, p99 {i99:.1} µs\n\
         the stack's threads woke {wake:.0} times a second\n\
         scans {scans}, unanswered {un}, discarded (tick/repeat ambiguity) {dis}, dashboard messages read {dash}\n\
         CPU: the stack only (process minus the emulators' thread, which also runs the dashboard client); RSS: the process's peak (VmHWM), emulators included",
        "",
        "value",
        "target",
        "samples",
        r.samples,
        "",
        "p50 latency, µs",
        r.p50_us,
        "",
        "p99 latency, µs",
        r.p99_us,
        mark(r.p99_us <= 100.0),
        "p99.9 latency, µs",
        r.p999_us,
        "",
        "max latency, µs",
        r.max_us,
        "",
        "CPU, % of one core",
        r.cpu_percent,
        mark(r.cpu_percent <= 1.0),
        "CPU with emulators, %",
        r.cpu_percent_process,
        "",
        "peak RSS, MiB",
        r.rss_mb,
        mark(r.rss_mb <= 20.0),
        mode = r.mode,
        window = r.window_s,
        scans = r.scans,
        un = r.unanswered,
        dis = r.discarded,
        dash = r.dashboard_messages,
        i50 = r.ingest_p50_us,
        i99 = r.ingest_p99_us,
        wake = r.wakeups_per_s,
    )
}

/// `scout bench latency`.
pub async fn run(
    args: crate::bench::LatencyArgs,
    config: Config,
    token: CancellationToken,
) -> anyhow::Result<ExitCode> {
    let opts = LatencyOptions {
        seconds: args.seconds as f64,
        burst: args.burst,
        dashboard: !args.no_dashboard && !args.floor,
        floor: args.floor,
        ..LatencyOptions::default()
    };
    let report = tokio::select! {
        _ = token.cancelled() => anyhow::bail!("interrupted"),
        r = measure(config, opts) => r?,
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!("{}", table(&report));
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let v: Vec<u64> = (1..=1000).map(|x| x * 1000).collect();
        assert_eq!(percentile(&v, 500), 500.0);
        assert_eq!(percentile(&v, 990), 990.0);
        assert_eq!(percentile(&v, 999), 999.0);
        assert_eq!(percentile(&[], 990), 0.0);
    }

    #[test]
    fn scan_ends_are_found_across_writes() {
        let mut ends = ScanEnds::default();
        assert!(!ends.saw(b"\x02sEA LMDscandata 1\x03\x02sSN LMDsc"));
        assert!(!ends.saw(b"andata 1 0 B96518 0"));
        assert!(ends.saw(b" 0 0\x03"));
        assert!(!ends.saw(b"\x02sRA LMDscandata 1 0\x03"));
    }

    #[test]
    fn tick_prediction() {
        let t0 = Instant::now();
        let mut p = TickPhase {
            period: Duration::from_millis(50),
            last: None,
        };
        assert!(!p.within(t0, t0 + Duration::from_secs(1)));
        p.saw(t0);
        assert_eq!(
            p.next_at_or_after(t0 + Duration::from_millis(120)),
            Some(t0 + Duration::from_millis(150))
        );
        assert!(p.within(
            t0 + Duration::from_millis(99),
            t0 + Duration::from_millis(101)
        ));
        assert!(!p.within(
            t0 + Duration::from_millis(101),
            t0 + Duration::from_millis(149)
        ));
        // A late frame keeps the phase, an early one moves it, a much later one resets it.
        p.saw(t0 + Duration::from_millis(52));
        assert_eq!(p.last, Some(t0 + Duration::from_millis(50)));
        p.saw(t0 + Duration::from_millis(99));
        assert_eq!(p.last, Some(t0 + Duration::from_millis(99)));
        p.saw(t0 + Duration::from_millis(99 + 57));
        assert_eq!(p.last, Some(t0 + Duration::from_millis(156)));
    }

    /// The whole benchmark for about 2 s (plus the warm-up): it measures something, and the
    /// JSON has the documented keys. Timing values are not checked (debug build, loaded CI).
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_short_run_measures_and_reports_every_key() {
        let opts = LatencyOptions {
            seconds: 2.0,
            warmup_timeout: Duration::from_secs(60),
            ..LatencyOptions::default()
        };
        let r = measure(Config::default(), opts).await.unwrap();
        assert!(r.samples > 0, "{r:?}");
        assert!(r.dashboard_messages > 0, "{r:?}");
        let v = serde_json::to_value(&r).unwrap();
        for key in [
            "samples",
            "p50_us",
            "p99_us",
            "p999_us",
            "max_us",
            "cpu_percent",
            "rss_mb",
        ] {
            assert!(v.get(key).is_some_and(|x| x.is_number()), "{key} in {v}");
        }
        assert!(table(&r).contains("p99.9"));
    }
}
