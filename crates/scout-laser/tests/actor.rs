//! The actor over scripted and emulated devices: the start-up sequence byte for byte, scans
//! published, reconnect after a dropped TCP connection, stale scans on paused time, the
//! firmware trap, counter gaps and garbage.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

use scout_laser::LaserHandle;
use scout_laser::emulator::{self, EmulatedScan, EmulatorOptions, ScanFault};
use scout_types::Scan;
use scout_types::config::{ColaDialect, Config, LaserTransport, ScanMode};
use scout_types::health::{LaserHealth, LinkState};
use scout_types::io::{ChannelConnector, Connector, TcpConnector};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, watch};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

fn a(s: &str) -> Vec<u8> {
    let mut v = vec![2];
    v.extend_from_slice(s.as_bytes());
    v.push(3);
    v
}

fn config(transport: LaserTransport, cola: ColaDialect) -> Config {
    let mut c = Config::default();
    c.laser.transport = transport;
    c.laser.cola = cola;
    c.laser.backoff_initial_s = 0.05;
    c.laser.backoff_max_s = 0.2;
    c
}

struct Running {
    tracker: TaskTracker,
    token: CancellationToken,
    scans: watch::Receiver<Option<Arc<Scan>>>,
    health: watch::Receiver<LaserHealth>,
    _config_tx: watch::Sender<Arc<Config>>,
}

fn start(connector: impl Connector, c: Config) -> Running {
    let tracker = TaskTracker::new();
    let token = CancellationToken::new();
    let (config_tx, config_rx) = watch::channel(Arc::new(c));
    let (scan_tx, scans) = watch::channel(None);
    let (health_tx, health) = watch::channel(LaserHealth::default());
    LaserHandle::spawn(
        &tracker,
        token.clone(),
        connector,
        config_rx,
        scan_tx,
        health_tx,
    );
    tracker.close();
    Running {
        tracker,
        token,
        scans,
        health,
        _config_tx: config_tx,
    }
}

impl Running {
    async fn wait_health(&mut self, what: &str, f: impl Fn(&LaserHealth) -> bool) -> LaserHealth {
        let r = tokio::time::timeout(Duration::from_secs(20), self.health.wait_for(|h| f(h)))
            .await
            .map(|r| r.map(|h| h.clone()));
        match r {
            Ok(Ok(h)) => h,
            _ => panic!("{what}: health is {:?}", *self.health.borrow()),
        }
    }

    async fn stop(self) {
        self.token.cancel();
        tokio::time::timeout(Duration::from_secs(10), self.tracker.wait())
            .await
            .expect("actor ends after cancellation");
        assert_eq!(self.health.borrow().state, LinkState::Closed);
    }
}

fn tim310_scan_text() -> String {
    let values: Vec<String> = (0..271).map(|i| format!("{:X}", 300 + i)).collect();
    format!(
        "sSN LMDscandata 1 1 B96518 0 0 62E7 62E8 653C3EEE 653C4EE6 0 0 8 0 0 5DC 36 0 1 DIST1 3F800000 00000000 FFF92230 2710 10F {} 0 0 0 0 0 0",
        values.join(" ")
    )
}

#[tokio::test(start_paused = true)]
async fn cola_a_start_up_byte_for_byte_then_stop_on_cancel() {
    let scan = tim310_scan_text();
    let mut scan_bytes = a(&scan);
    // The scan arrives split over two reads.
    let tail = scan_bytes.split_off(700);
    let mock = tokio_test::io::Builder::new()
        .write(b"\x02sRI0\x03")
        .read(&a("sRA 0 6 TiM310 5 V2.10"))
        .write(b"\x02sRN SerialNumber\x03")
        .read(&a("sRA SerialNumber 8 12345678"))
        .write(b"\x02sRN FirmwareVersion\x03")
        .read(&a("sRA FirmwareVersion 5 V2.10"))
        .write(b"\x02sRN SCdevicestate\x03")
        .read(&a("sRA SCdevicestate 1"))
        .write(b"\x02sEN LMDscandata 1\x03")
        .read(&a("sEA LMDscandata 1"))
        .read(&scan_bytes)
        .read(&tail)
        .write(b"\x02sEN LMDscandata 0\x03")
        .read(&a("sEA LMDscandata 0"))
        .build();
    let (conn, plug) = ChannelConnector::new("tim");
    plug.send(Box::new(mock)).await.unwrap();
    let mut r = start(conn, config(LaserTransport::Usb, ColaDialect::A));
    r.scans.wait_for(|s| s.is_some()).await.unwrap();
    let s = r.scans.borrow().clone().unwrap();
    assert_eq!(s.ranges_m.len(), 271);
    assert!((s.ranges_m[135] - (300.0 + 135.0) / 1000.0).abs() < 1e-6);
    assert!(s.angle(135).0.abs() < 1e-12, "beam 135 straight ahead");
    assert_eq!(s.device.scan_counter, 0x62E8);
    let h = r.wait_health("connected", |h| h.scans == 1).await;
    assert_eq!(h.state, LinkState::Connected);
    assert_eq!(h.device.as_deref(), Some("TiM310 V2.10 s/n 12345678"));
    // Cancel: `sEN LMDscandata 0` goes out (the mock checks it), then the actor ends.
    r.stop().await;
}

/// The CoLa B requests are byte-identical to those in the real TiM781S capture, and the
/// real replies are understood.
#[tokio::test(start_paused = true)]
async fn cola_b_start_up_matches_the_real_capture() {
    let Some(dir) = scout_types::fixtures::dir("sick") else {
        return;
    };
    let frames: Vec<Vec<u8>> =
        std::fs::read_to_string(dir.join("sick_scan_xd/extracted/tim781s_20210125.colab.hex"))
            .unwrap()
            .lines()
            .map(|l| hex::decode(l).unwrap())
            .collect();
    let line = |n: usize| frames[n - 1].clone();
    let mut ident = Vec::new();
    scout_laser::cola::wrap_b(b"sRA DeviceIdent \x00\x07TiM781S\x00\x05V3.13", &mut ident);
    let mut serial = Vec::new();
    scout_laser::cola::wrap_b(b"sRA SerialNumber \x00\x0818480390", &mut serial);
    let mut ident_req = Vec::new();
    scout_laser::cola::wrap_b(b"sRN DeviceIdent", &mut ident_req);
    let mut serial_req = Vec::new();
    scout_laser::cola::wrap_b(b"sRN SerialNumber", &mut serial_req);
    let mut stop_req = Vec::new();
    scout_laser::cola::wrap_b(b"sEN LMDscandata \x00", &mut stop_req);
    let mut stop_ack = Vec::new();
    scout_laser::cola::wrap_b(b"sEA LMDscandata \x00", &mut stop_ack);
    let first_scan = line(133);
    let mock = tokio_test::io::Builder::new()
        .write(&ident_req)
        .read(&ident)
        .write(&serial_req)
        .read(&serial)
        .write(&line(5)) // sRN FirmwareVersion
        .read(&line(6))
        .write(&line(7)) // sRN SCdevicestate
        .read(&line(8))
        .write(&line(127)) // sEN LMDscandata 1
        .read(&line(128))
        .read(&first_scan[..1448]) // split as in the pcapng
        .read(&first_scan[1448..])
        .read(&line(134)) // an sSN LFErec event: ignored
        .read(&line(137))
        .write(&stop_req)
        .read(&stop_ack)
        .build();
    let (conn, plug) = ChannelConnector::new("tim");
    plug.send(Box::new(mock)).await.unwrap();
    let mut r = start(conn, config(LaserTransport::Tcp, ColaDialect::B));
    let h = r.wait_health("two scans", |h| h.scans == 2).await;
    assert_eq!(h.counter_gaps, 0);
    assert_eq!(h.errors.total(), 0, "{:?}", h.errors);
    assert_eq!(h.device.as_deref(), Some("TiM781S V3.13 s/n 18480390"));
    assert_eq!(r.scans.borrow().as_ref().unwrap().ranges_m.len(), 811);
    r.stop().await;
}

#[tokio::test]
async fn tcp_emulator_drops_the_connection_and_the_driver_reconnects() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let server = tokio::spawn(async move {
        for connection in 0..2u16 {
            let (sock, _) = listener.accept().await.unwrap();
            let (tx, rx) = mpsc::channel(4);
            let opts = EmulatorOptions {
                model: "TiM571".into(),
                firmware: "V2.60".into(),
                ..Default::default()
            };
            let serving = tokio::spawn(emulator::serve(Box::new(sock), rx, opts));
            for k in 0..40u16 {
                let mut scan = EmulatedScan::tim310(vec![1000 + connection * 100 + k; 271]);
                if connection == 0 && k == 20 {
                    scan = scan.with_fault(ScanFault::Disconnect);
                }
                if tx.send(scan).await.is_err() {
                    break;
                }
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            drop(tx);
            let _ = serving.await;
        }
    });
    let connector = TcpConnector {
        addr: addr.to_string(),
        timeout: Duration::from_secs(1),
    };
    let mut r = start(connector, config(LaserTransport::Tcp, ColaDialect::A));
    let h = r
        .wait_health("reconnected and scanning", |h| {
            h.reconnects == 1
                && h.scans >= 5
                && h.state == LinkState::Connected
                && h.errors.counts.contains_key("closed")
        })
        .await;
    assert!(h.errors.counts.contains_key("closed"), "{:?}", h.errors);
    // Scans of the second connection arrive.
    r.scans
        .wait_for(|s| s.as_ref().is_some_and(|s| s.ranges_m[0] > 1.09))
        .await
        .unwrap();
    r.stop().await;
    server.abort();
}

/// An emulated device on an in-memory pipe, fed by the test.
async fn emulated(opts: EmulatorOptions, c: Config) -> (Running, mpsc::Sender<EmulatedScan>) {
    let (conn, plug) = ChannelConnector::new("sim tim");
    let (host, device) = tokio::io::duplex(64 * 1024);
    let (tx, rx) = mpsc::channel(8);
    tokio::spawn(emulator::serve(Box::new(device), rx, opts));
    plug.send(Box::new(host)).await.unwrap();
    // Keep the plug alive: a dropped plug reads as "unplugged".
    std::mem::forget(plug);
    (start(conn, c), tx)
}

#[tokio::test(start_paused = true)]
async fn a_silent_stream_is_reported_stale() {
    let (mut r, tx) = emulated(
        EmulatorOptions::default(),
        config(LaserTransport::Usb, ColaDialect::A),
    )
    .await;
    r.wait_health("streaming", |h| h.state == LinkState::Connected)
        .await;
    // The simulated device scans at 15 Hz, but falls silent for 0.8 s after its third scan.
    tokio::spawn(async move {
        for k in 0..200u16 {
            if tx
                .send(EmulatedScan::tim310(vec![800 + k; 271]))
                .await
                .is_err()
            {
                return;
            }
            let pause = if k == 2 { 800 } else { 67 };
            tokio::time::sleep(Duration::from_millis(pause)).await;
        }
    });
    r.wait_health("three scans", |h| h.scans == 3).await;
    let h = r
        .wait_health("stale", |h| h.errors.counts.contains_key("stale"))
        .await;
    let age = r
        .scans
        .borrow()
        .as_ref()
        .unwrap()
        .age(tokio::time::Instant::now());
    assert!(age >= Duration::from_millis(500), "reported after {age:?}");
    assert!(age < Duration::from_millis(600), "reported late: {age:?}");
    assert!(h.errors.last_message.unwrap().contains("no scan for"));
    // The driver restarted the stream and scans come through again, on the same connection.
    let h = r.wait_health("scans again", |h| h.scans >= 6).await;
    assert_eq!(h.reconnects, 0);
    assert_eq!(h.errors.counts.get("stale"), Some(&1));
    r.stop().await;
}

#[tokio::test(start_paused = true)]
async fn detection_only_tim3xx_is_refused() {
    let opts = EmulatorOptions {
        model: "TiM361".into(),
        firmware: "V2.59".into(),
        ..Default::default()
    };
    let (mut r, _tx) = emulated(opts, config(LaserTransport::Usb, ColaDialect::A)).await;
    let h = r
        .wait_health("refused", |h| h.state == LinkState::Refused)
        .await;
    assert_eq!(h.errors.counts.get("unsupported_firmware"), Some(&1));
    assert_eq!(h.device.as_deref(), Some("TiM361 V2.59"));
    assert!(h.errors.last_message.unwrap().contains("no ranging output"));
    r.stop().await;
}

#[tokio::test(start_paused = true)]
async fn lost_scans_garbage_and_polling() {
    let opts = EmulatorOptions {
        garbage_every: Some(3),
        ..Default::default()
    };
    let (mut r, tx) = emulated(opts, config(LaserTransport::Usb, ColaDialect::A)).await;
    r.wait_health("streaming", |h| h.state == LinkState::Connected)
        .await;
    for k in 0..10u16 {
        let mut s = EmulatedScan::tim310(vec![500 + k; 271]);
        if k == 4 {
            s = s.with_fault(ScanFault::Lost);
        }
        tx.send(s).await.unwrap();
        tokio::time::sleep(Duration::from_millis(67)).await;
    }
    let h = r.wait_health("scans", |h| h.scans >= 5).await;
    assert!(h.errors.counts.contains_key("garbage"), "{:?}", h.errors);
    r.stop().await;

    // Poll mode: the device answers `sRN LMDscandata` with its latest scan.
    let mut c = config(LaserTransport::Tcp, ColaDialect::B);
    c.laser.mode = ScanMode::Poll;
    c.laser.poll_interval_s = 0.1;
    let (mut r, tx) = emulated(EmulatorOptions::default(), c).await;
    for k in 0..5u16 {
        tx.send(EmulatedScan::tim310(vec![700 + k; 271]))
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(150)).await;
    }
    let h = r.wait_health("polled scans", |h| h.scans >= 3).await;
    assert_eq!(h.counter_gaps, 0);
    r.stop().await;
}

#[tokio::test(start_paused = true)]
async fn a_lost_scan_is_a_counter_gap() {
    let (mut r, tx) = emulated(
        EmulatorOptions::default(),
        config(LaserTransport::Usb, ColaDialect::A),
    )
    .await;
    r.wait_health("streaming", |h| h.state == LinkState::Connected)
        .await;
    for k in 0..6u16 {
        let mut s = EmulatedScan::tim310(vec![500 + k; 271]);
        if k == 2 {
            s = s.with_fault(ScanFault::Lost);
        }
        tx.send(s).await.unwrap();
        tokio::time::sleep(Duration::from_millis(67)).await;
    }
    let h = r.wait_health("five scans", |h| h.scans == 5).await;
    assert_eq!(h.counter_gaps, 1);
    r.stop().await;
}
