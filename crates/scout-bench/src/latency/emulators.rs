//! The emulators' side: the TiM and the board on loopback behind their taps, the GPS feed,
//! the dashboard client, and the driver, on a thread and runtime of their own; and the
//! floor's forwarder.

use super::LatencyOptions;
use super::driver::{Driver, DriverResult};
use super::taps::{BoardTap, ScanEnds, TimTap};
use crate::BenchError;
use scout_arm::emulator::{BoardInputs, WheelCommand};
use scout_laser::emulator::{EmulatedScan, EmulatorOptions as TimOptions};
use scout_link::{FrameAccumulator, HostToBoard};
use scout_sim::geo::Datum;
use scout_sim::geom::Vec2;
use scout_types::DriveReport;
use scout_types::config::Config;
use scout_types::io::BoxDuplex;
use std::io;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{broadcast, mpsc, oneshot, watch};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// The emulated devices' loopback addresses.
pub(super) struct EmulatorSide {
    pub(super) tim_addr: SocketAddr,
    pub(super) board_addr: SocketAddr,
}

/// The machine's floor for this measurement: the same two loopback hops and thread wake-ups
/// as the stack's path, with no work between them. It switches the emulated TiM's stream on
/// (CoLa A `sEN LMDscandata 1`) and answers every telegram end (ETX) it reads with one fixed
/// `Drive` frame to the emulated board. Scout's latency minus this is what Scout adds.
pub(super) async fn floor_forwarder(tim: SocketAddr, board: SocketAddr) -> io::Result<()> {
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

pub(super) fn bench_datum() -> Datum {
    Datum::new(51.0, 7.0)
}

/// The channels between [`measure`] and the emulators' thread.
pub(super) struct EmulatorLinks {
    pub(super) addr_tx: oneshot::Sender<io::Result<EmulatorSide>>,
    pub(super) dash_rx: oneshot::Receiver<Option<SocketAddr>>,
    /// True once the arbiter drives.
    pub(super) moving: watch::Receiver<bool>,
    /// The stack's drive reports (`None` for the floor): every stage's stamps.
    pub(super) reports: oneshot::Receiver<Option<broadcast::Receiver<DriveReport>>>,
    pub(super) result_tx: oneshot::Sender<DriverResult>,
    /// The stack has stopped: the devices may go.
    pub(super) release: oneshot::Receiver<()>,
}

/// The emulators' thread: TiM and board on loopback, the GPS feed, the dashboard client and
/// the driver that writes scans and attributes drive frames.
pub(super) async fn emulators(
    config: Config,
    opts: LatencyOptions,
    links: EmulatorLinks,
) -> Result<(), BenchError> {
    let EmulatorLinks {
        addr_tx,
        dash_rx,
        mut moving,
        reports,
        result_tx,
        release,
    } = links;
    let bind = || TcpListener::bind(("127.0.0.1", 0));
    let (tim, board) = match (bind().await, bind().await) {
        (Ok(t), Ok(b)) => (t, b),
        (Err(e), _) | (_, Err(e)) => {
            let _ = addr_tx.send(Err(e));
            return Err(BenchError::NoLoopbackPort);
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
                magnetic_variation_deg: None,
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
    let dash_count = Arc::new(AtomicU64::new(0));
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

    let reports = reports.await.map_err(BenchError::StackNotStarted)?;
    let mut driver = Driver::new(reports, &mut events, &scan_tx, &inputs_tx);
    let result = match driver.run(&opts, &mut moving, &dash_count).await {
        Ok(r) => r,
        Err(e) => {
            stop.cancel();
            return Err(e);
        }
    };
    let _ = result_tx.send(result);
    // Serve on until the stack has stopped (or gave up), then end the devices.
    let _ = tokio::time::timeout(Duration::from_secs(5), release).await;
    stop.cancel();
    tasks.close();
    let _ = tokio::time::timeout(Duration::from_secs(1), tasks.wait()).await;
    Ok(())
}

/// A dashboard: opens the telemetry WebSocket (`/ws`) and reads every state message, as the
/// browser page does (tokio-tungstenite answers pings itself).
async fn dashboard_client(addr: SocketAddr, count: Arc<AtomicU64>) -> io::Result<()> {
    use futures_util::StreamExt;
    use tokio_tungstenite::tungstenite::Message;
    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/ws"))
        .await
        .map_err(|e| io::Error::other(format!("the dashboard refused the WebSocket: {e}")))?;
    while let Some(msg) = ws.next().await {
        match msg.map_err(io::Error::other)? {
            Message::Text(_) | Message::Binary(_) => {
                count.fetch_add(1, Ordering::Relaxed);
            }
            Message::Close(_) => return Ok(()),
            _ => {}
        }
    }
    Ok(())
}
