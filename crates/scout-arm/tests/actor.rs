//! The link actor against a scripted board (byte-exact) and against the emulator, on paused
//! time: handshake, refusal (at the handshake and mid-connection), sensors in SI, NMEA, drive
//! at once and repeated, link drop and reconnect, silence, stop at shutdown, the board's
//! watchdog, the connect timeout.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

use scout_arm::emulator::{
    BoardInputs, EmulatorOptions, LinkFault, WheelCause, WheelCommand, serve_with,
};
use scout_arm::{ArmChannels, ArmHandle, LinkEvent, probe};
use scout_link::{
    BoardToHost, Drive, FirmwareVersion, FrameAccumulator, Hello, HostToBoard, MAX_FRAME_LEN,
    PROTOCOL_VERSION, encode,
};
use scout_types::config::Config;
use scout_types::health::{LinkHealth, LinkState};
use scout_types::io::{BoxDuplex, ChannelConnector, Connector, TcpConnector};
use scout_types::{
    Behaviour, DriveCommand, DriveReport, MetersPerSecond, NmeaChunk, Provenance, Sensors, Stamp,
};
use std::io;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::{Instant, sleep};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// The default `arm.drive_repeat_ms` (80 ms), which these tests run with, ms.
fn repeat_ms() -> u64 {
    u64::from(Config::default().arm.drive_repeat_ms)
}

fn frame<M: scout_link::Message>(msg: &M) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    encode(msg, &mut buf).unwrap().to_vec()
}

fn moving(left: f64, right: f64) -> DriveCommand {
    let mut c = DriveCommand::stop(Stamp::now(), Behaviour::Avoidance);
    c.left = MetersPerSecond(left);
    c.right = MetersPerSecond(right);
    c
}

/// The actor's channels.
struct Stack {
    tracker: TaskTracker,
    token: CancellationToken,
    drive: watch::Sender<DriveCommand>,
    sensors: watch::Receiver<Option<Sensors>>,
    health: watch::Receiver<LinkHealth>,
    nmea: mpsc::Receiver<NmeaChunk>,
    reports: broadcast::Receiver<DriveReport>,
    _config: watch::Sender<Arc<Config>>,
}

fn start(connector: impl Connector, drive: DriveCommand, config: Config) -> Stack {
    let tracker = TaskTracker::new();
    let token = CancellationToken::new();
    let (config_tx, config_rx) = watch::channel(Arc::new(config));
    let (drive_tx, drive_rx) = watch::channel(drive);
    let (sensors_tx, sensors) = watch::channel(None);
    let (health_tx, health) = watch::channel(LinkHealth::default());
    let (nmea_tx, nmea) = mpsc::channel(8);
    let (reports_tx, reports) = broadcast::channel(16);
    ArmHandle::spawn(
        &tracker,
        token.clone(),
        connector,
        config_rx,
        ArmChannels {
            drive: drive_rx,
            sensors: sensors_tx,
            health: health_tx,
            nmea: nmea_tx,
            reports: Arc::new(reports_tx),
        },
    );
    Stack {
        tracker,
        token,
        drive: drive_tx,
        sensors,
        health,
        nmea,
        reports,
        _config: config_tx,
    }
}

impl Stack {
    async fn stop(&self) {
        self.token.cancel();
        self.tracker.close();
        tokio::time::timeout(Duration::from_secs(5), self.tracker.wait())
            .await
            .expect("actor ends after cancellation");
    }

    async fn wait_state(&mut self, state: LinkState) -> LinkHealth {
        let last = self.health.clone();
        tokio::time::timeout(
            Duration::from_secs(30),
            self.health.wait_for(|h| h.state == state),
        )
        .await
        .unwrap_or_else(|_| panic!("never reached {state:?}: {:?}", *last.borrow()))
        .unwrap()
        .clone()
    }
}

/// An emulated board behind a `ChannelConnector`, serving one connection after another.
struct Board {
    inputs: watch::Sender<BoardInputs>,
    nmea: mpsc::Sender<Vec<u8>>,
    wheels: watch::Receiver<WheelCommand>,
    connections: watch::Receiver<u32>,
}

fn board(opts: EmulatorOptions) -> (ChannelConnector, Board) {
    let (connector, plug) = ChannelConnector::new("arm");
    let (inputs_tx, mut inputs) = watch::channel(BoardInputs::default());
    let (nmea_tx, mut nmea) = mpsc::channel(16);
    let (wheels_tx, wheels) = watch::channel(WheelCommand::default());
    let (conn_tx, connections) = watch::channel(0u32);
    tokio::spawn(async move {
        loop {
            let _ = inputs
                .wait_for(|i| i.fault != Some(LinkFault::DropLink))
                .await;
            let (host, board) = tokio::io::duplex(4096);
            if plug.send(Box::new(host)).await.is_err() {
                return;
            }
            conn_tx.send_modify(|n| *n += 1);
            let _ = serve_with(Box::new(board), &mut inputs, &mut nmea, &wheels_tx, &opts).await;
        }
    });
    (
        connector,
        Board {
            inputs: inputs_tx,
            nmea: nmea_tx,
            wheels,
            connections,
        },
    )
}

#[tokio::test(start_paused = true)]
async fn a_scripted_session_is_byte_exact() {
    let hello = BoardToHost::Hello(Hello {
        protocol: PROTOCOL_VERSION,
        firmware: FirmwareVersion {
            major: 1,
            minor: 4,
            patch: 2,
        },
    });
    let drive = |seq| {
        frame(&HostToBoard::Drive(Drive {
            seq,
            left_mm_s: 300,
            right_mm_s: 250,
            ttl_ms: 250,
        }))
    };
    let mock = tokio_test::io::Builder::new()
        .write(&[0x00]) // resync the board's receiver
        .write(&[0x07, 0x02, 0x01, 0x3f, 0xc4, 0x4f, 0x24, 0x00]) // Heartbeat { protocol: 1 }
        .read(&frame(&hello))
        .write(&drive(1)) // the current command, at once
        .write(&drive(2)) // repeated at 80 ms (`arm.drive_repeat_ms`)
        .write(&drive(3)) // and at 160 ms
        .write(&[0x06, 0x01, 0x52, 0xd0, 0x16, 0xa0, 0x00]) // Stop at shutdown (190 ms)
        .build();
    let (connector, plug) = ChannelConnector::new("mock");
    plug.send(Box::new(mock) as BoxDuplex).await.unwrap();
    let mut s = start(connector, moving(0.3, 0.25), Config::default());
    let h = s.wait_state(LinkState::Connected).await;
    assert_eq!(
        h.board.as_deref(),
        Some("ARM board firmware 1.4.2 (protocol 1)")
    );
    sleep(Duration::from_millis(190)).await;
    s.stop().await;
    let h = s.health.borrow().clone();
    assert_eq!(h.state, LinkState::Closed);
    assert_eq!(h.drive_frames_sent, 4);
    assert_eq!(h.frames_good, 1);
}

#[tokio::test(start_paused = true)]
async fn an_incompatible_board_is_refused_stopped_and_never_driven() {
    let (connector, b) = board(EmulatorOptions {
        protocol: PROTOCOL_VERSION + 1,
        ..EmulatorOptions::default()
    });
    let mut s = start(connector, moving(0.5, 0.5), Config::default());
    let h = s.wait_state(LinkState::Refused).await;
    let msg = h.errors.last_message.clone().unwrap();
    assert!(
        msg.contains("speaks protocol 2, this host speaks protocol 1"),
        "{msg}"
    );
    assert_eq!(h.errors.counts.get("refused"), Some(&1));
    // One drive frame: the Stop before closing (it means Stop in every protocol version;
    // the bytes are checked in the scripted test below).
    assert_eq!(h.drive_frames_sent, 1);
    assert!(!matches!(b.wheels.borrow().cause, WheelCause::Drive { .. }));
    // Refusal waits the longest backoff before trying again, and stays refused.
    sleep(Duration::from_secs(1)).await;
    assert_eq!(s.health.borrow().state, LinkState::Refused);
    s.stop().await;
}

#[tokio::test(start_paused = true)]
async fn sensors_arrive_in_si_and_nmea_is_forwarded() {
    let (connector, b) = board(EmulatorOptions::default());
    b.inputs.send_modify(|i| {
        i.compass_deg = Some(273.45);
        i.ultrasonic_m = [Some(0.42), None, Some(1.5)];
        i.electronics_a = 0.75;
        i.motors_a = 2.5;
        i.battery_v = 12.25;
    });
    let mut s = start(
        connector,
        DriveCommand::stop(Stamp::now(), Behaviour::Idle),
        Config::default(),
    );
    s.wait_state(LinkState::Connected).await;
    b.nmea
        .send(b"$GPGGA,120000.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*4B\r\n".to_vec())
        .await
        .unwrap();
    let chunk = tokio::time::timeout(Duration::from_secs(1), s.nmea.recv())
        .await
        .unwrap()
        .unwrap();
    assert!(chunk.bytes.starts_with(b"$GPGGA,120000.00"));
    sleep(Duration::from_millis(500)).await;
    let got = (*s.sensors.borrow()).unwrap();
    assert_eq!(got.heading.map(|h| h.magnetic_deg), Some(273.45));
    assert_eq!(got.ultrasonic.ranges[0].map(|m| m.0), Some(0.42));
    assert_eq!(got.ultrasonic.ranges[1], None);
    assert_eq!(got.currents.electronics.0, 0.75);
    assert_eq!(got.currents.motors.0, 2.5);
    assert_eq!(got.battery.0, 12.25);
    let h = s.health.borrow().clone();
    // 20 Hz for ~0.5 s, no errors.
    assert!(h.frames_good >= 10, "{h:?}");
    assert_eq!(h.frames_bad, 0, "{h:?}");
    s.stop().await;
}

/// The repeats of the latest command, measured from `t0`, as the board saw them.
async fn repeat_times(b: &mut Board, t0: Instant, n: usize) -> Vec<Duration> {
    let mut times = Vec::new();
    for _ in 0..n {
        b.wheels.changed().await.unwrap();
        times.push(Instant::now() - t0);
        assert!(matches!(b.wheels.borrow().cause, WheelCause::Drive { .. }));
    }
    times
}

#[tokio::test(start_paused = true)]
async fn a_new_command_goes_out_at_once_and_then_every_repeat_period() {
    // Sensor frames every 50 ms and every 55 ms: the repeat keeps its own period either way.
    for period in [50, 55] {
        let (connector, mut b) = board(EmulatorOptions {
            sensor_period: Duration::from_millis(period),
            ..EmulatorOptions::default()
        });
        let mut s = start(
            connector,
            DriveCommand::stop(Stamp::now(), Behaviour::Idle),
            Config::default(),
        );
        s.wait_state(LinkState::Connected).await;
        sleep(Duration::from_millis(20)).await;
        let t0 = Instant::now();
        b.wheels.borrow_and_update();
        s.drive.send_replace(moving(0.4, 0.2));
        b.wheels.changed().await.unwrap();
        assert_eq!(Instant::now() - t0, Duration::ZERO, "sent at once");
        assert_eq!(b.wheels.borrow().left.0, 0.4);
        let times = repeat_times(&mut b, t0, 10).await;
        for (i, t) in times.iter().enumerate() {
            assert_eq!(
                *t,
                Duration::from_millis(repeat_ms() * (i as u64 + 1)),
                "sensor period {period} ms: {times:?}"
            );
        }
        s.stop().await;
    }
}

#[tokio::test(start_paused = true)]
async fn every_command_is_reported_with_its_frame_or_as_kept() {
    let (connector, mut b) = board(EmulatorOptions::default());
    let mut s = start(
        connector,
        DriveCommand::stop(Stamp::now(), Behaviour::Idle),
        Config::default(),
    );
    s.wait_state(LinkState::Connected).await;
    sleep(Duration::from_millis(20)).await;
    let scan_at = Instant::now();
    let mut cmd = moving(0.4, 0.2);
    cmd.provenance = Provenance {
        scan: Some((7, scan_at)),
        avoided: Some(scan_at),
        decided: Some(scan_at),
    };
    b.wheels.borrow_and_update();
    s.drive.send_replace(cmd);
    b.wheels.changed().await.unwrap();
    let sent = s.reports.recv().await.unwrap();
    assert_eq!(
        sent.provenance, cmd.provenance,
        "the command's stamps travel with it"
    );
    let (seq, writing) = sent.frame.expect("new wheel speeds go out in a frame");
    assert!(seq.is_some(), "a Drive frame has a sequence number");
    assert!(writing >= sent.handled);
    // The same wheel speeds again (the next scan's decision): kept, no frame, still reported.
    let mut again = cmd;
    again.provenance.scan = Some((8, Instant::now()));
    s.drive.send_replace(again);
    let kept = s.reports.recv().await.unwrap();
    assert_eq!(kept.provenance.scan.map(|(n, _)| n), Some(8));
    assert_eq!(kept.frame, None, "the repeat carries an unchanged command");
    s.stop().await;
}

#[tokio::test(start_paused = true)]
async fn an_incompatible_board_gets_a_stop_before_the_host_closes() {
    let hello = frame(&BoardToHost::Hello(Hello {
        protocol: PROTOCOL_VERSION + 1,
        firmware: FirmwareVersion::default(),
    }));
    let mock = tokio_test::io::Builder::new()
        .write(&[0x00])
        .write(&frame(&HostToBoard::Heartbeat { protocol: 1 }))
        .read(&hello)
        .write(&[0x06, 0x01, 0x52, 0xd0, 0x16, 0xa0, 0x00]) // Stop, and nothing else
        .build();
    let (connector, plug) = ChannelConnector::new("mock");
    plug.send(Box::new(mock) as BoxDuplex).await.unwrap();
    let mut s = start(connector, moving(0.3, 0.3), Config::default());
    let h = s.wait_state(LinkState::Refused).await;
    assert_eq!(h.drive_frames_sent, 1);
    s.stop().await;
}

#[tokio::test(start_paused = true)]
async fn an_incompatible_hello_mid_connection_stops_the_board_and_refuses_it() {
    let hello = |protocol| {
        frame(&BoardToHost::Hello(Hello {
            protocol,
            firmware: FirmwareVersion {
                major: 1,
                minor: 0,
                patch: 0,
            },
        }))
    };
    let drive = frame(&HostToBoard::Drive(Drive {
        seq: 1,
        left_mm_s: 300,
        right_mm_s: 300,
        ttl_ms: 250,
    }));
    let mock = tokio_test::io::Builder::new()
        .write(&[0x00])
        .write(&frame(&HostToBoard::Heartbeat { protocol: 1 }))
        .read(&hello(PROTOCOL_VERSION))
        .write(&drive)
        .wait(Duration::from_millis(30))
        // Reflashed while connected: the next hello speaks another protocol.
        .read(&hello(PROTOCOL_VERSION + 1))
        .write(&frame(&HostToBoard::Stop))
        .build();
    let (connector, plug) = ChannelConnector::new("mock");
    plug.send(Box::new(mock) as BoxDuplex).await.unwrap();
    let mut s = start(connector, moving(0.3, 0.3), Config::default());
    s.wait_state(LinkState::Connected).await;
    let h = s.wait_state(LinkState::Refused).await;
    assert_eq!(h.errors.counts.get("refused"), Some(&1));
    assert!(
        h.errors
            .last_message
            .as_deref()
            .unwrap()
            .contains("speaks protocol 2, this host speaks protocol 1"),
        "{h:?}"
    );
    assert_eq!(h.drive_frames_sent, 2, "the drive, then the stop");
    s.stop().await;
}

#[tokio::test(start_paused = true)]
async fn a_board_without_sensor_frames_still_gets_a_repeat_every_period() {
    let (connector, mut b) = board(EmulatorOptions {
        sensor_period: Duration::from_secs(3600),
        ..EmulatorOptions::default()
    });
    let mut s = start(
        connector,
        DriveCommand::stop(Stamp::now(), Behaviour::Idle),
        Config::default(),
    );
    s.wait_state(LinkState::Connected).await;
    sleep(Duration::from_millis(100)).await;
    let t0 = Instant::now();
    b.wheels.borrow_and_update();
    s.drive.send_replace(moving(0.4, 0.2));
    b.wheels.changed().await.unwrap();
    assert_eq!(Instant::now() - t0, Duration::ZERO, "sent at once");
    // The same grid as with a talking board: four repeats, within the 500 ms the link
    // waits for the board's first answer to a heartbeat (due at 1 s).
    let times = repeat_times(&mut b, t0, 4).await;
    for (i, t) in times.iter().enumerate() {
        assert_eq!(
            *t,
            Duration::from_millis(repeat_ms() * (i as u64 + 1)),
            "{times:?}"
        );
    }
    s.stop().await;
}

#[tokio::test(start_paused = true)]
async fn stop_reaches_the_board_at_shutdown() {
    let (connector, b) = board(EmulatorOptions::default());
    let mut s = start(connector, moving(0.5, 0.5), Config::default());
    s.wait_state(LinkState::Connected).await;
    sleep(Duration::from_millis(200)).await;
    assert!(!b.wheels.borrow().is_stopped());
    s.stop().await;
    // The stop was written before the actor ended; give the board a moment to read it.
    sleep(Duration::from_millis(1)).await;
    let w = *b.wheels.borrow();
    assert!(w.is_stopped());
    assert_eq!(
        w.cause,
        WheelCause::Stop,
        "stopped by command, not by the watchdog"
    );
    assert_eq!(s.health.borrow().state, LinkState::Closed);
}

#[tokio::test(start_paused = true)]
async fn the_board_drops_the_link_and_the_actor_reconnects() {
    let (connector, b) = board(EmulatorOptions::default());
    let mut s = start(connector, moving(0.3, 0.3), Config::default());
    s.wait_state(LinkState::Connected).await;
    sleep(Duration::from_millis(300)).await;
    b.inputs
        .send_modify(|i| i.fault = Some(LinkFault::DropLink));
    let t0 = Instant::now();
    s.health
        .wait_for(|h| h.state != LinkState::Connected)
        .await
        .unwrap();
    assert!(
        Instant::now() - t0 < Duration::from_millis(5),
        "link loss reported at once"
    );
    // The board's watchdog stops the wheels within the TTL.
    sleep(Duration::from_millis(260)).await;
    assert_eq!(b.wheels.borrow().cause, WheelCause::Watchdog);
    b.inputs.send_modify(|i| i.fault = None);
    let h = s.wait_state(LinkState::Connected).await;
    assert_eq!(h.reconnects, 1);
    assert_eq!(*b.connections.borrow(), 2);
    sleep(Duration::from_millis(100)).await;
    assert!(
        matches!(b.wheels.borrow().cause, WheelCause::Drive { .. }),
        "driving again"
    );
    s.stop().await;
}

#[tokio::test(start_paused = true)]
async fn a_silent_board_counts_as_lost_and_its_watchdog_stops_the_motors() {
    let (connector, b) = board(EmulatorOptions::default());
    let mut s = start(connector, moving(0.3, 0.3), Config::default());
    s.wait_state(LinkState::Connected).await;
    sleep(Duration::from_millis(100)).await;
    b.inputs.send_modify(|i| i.fault = Some(LinkFault::Silent));
    let t0 = Instant::now();
    // The hung board ignores the repeats: its watchdog stops the wheels one TTL after the
    // last command it obeyed.
    sleep(Duration::from_millis(300)).await;
    assert!(b.wheels.borrow().is_stopped());
    assert_eq!(b.wheels.borrow().cause, WheelCause::Watchdog);
    assert_eq!(s.health.borrow().state, LinkState::Connected);
    let h = s.wait_state(LinkState::Backoff).await;
    let lost_after = Instant::now() - t0;
    assert!(
        lost_after >= Duration::from_millis(450) && lost_after <= Duration::from_millis(500),
        "{lost_after:?}"
    );
    assert_eq!(h.errors.counts.get("silent"), Some(&1));
    assert!(h.errors.last_message.unwrap().contains("silent for 500ms"));
    s.stop().await;
}

#[tokio::test(start_paused = true)]
async fn garbled_bytes_are_counted_and_the_link_survives() {
    let (connector, b) = board(EmulatorOptions::default());
    let mut s = start(
        connector,
        DriveCommand::stop(Stamp::now(), Behaviour::Idle),
        Config::default(),
    );
    s.wait_state(LinkState::Connected).await;
    b.inputs.send_modify(|i| i.fault = Some(LinkFault::Garble));
    sleep(Duration::from_secs(2)).await;
    b.inputs.send_modify(|i| i.fault = None);
    sleep(Duration::from_millis(200)).await;
    let h = s.health.borrow().clone();
    assert!(h.frames_bad > 5, "{h:?}");
    assert_eq!(h.frames_bad, h.bad_frames.total(), "{h:?}");
    assert!(h.bad_frames.counts.contains_key("crc") || h.bad_frames.counts.contains_key("cobs"));
    assert!(h.bad_frames.last_message.is_some());
    assert_eq!(h.state, LinkState::Connected);
    assert_eq!(h.reconnects, 0, "{h:?}");
    s.stop().await;
}

#[tokio::test(start_paused = true)]
async fn the_board_watchdog_stops_the_motors_when_commands_stop() {
    // Drive the emulator directly: one command, then nothing.
    let (host, board_end) = tokio::io::duplex(4096);
    let (_inputs_tx, mut inputs) = watch::channel(BoardInputs::default());
    let (_nmea_tx, mut nmea) = mpsc::channel(1);
    let (wheels_tx, mut wheels) = watch::channel(WheelCommand::default());
    let opts = EmulatorOptions::default();
    tokio::spawn(async move {
        serve_with(
            Box::new(board_end),
            &mut inputs,
            &mut nmea,
            &wheels_tx,
            &opts,
        )
        .await
    });
    let (mut rd, mut wr) = tokio::io::split(host);
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let drive = HostToBoard::Drive(Drive {
        seq: 9,
        left_mm_s: 200,
        right_mm_s: 200,
        ttl_ms: 250,
    });
    wr.write_all(&frame(&drive)).await.unwrap();
    let t0 = Instant::now();
    wheels
        .wait_for(|w| w.cause == WheelCause::Drive { seq: 9 })
        .await
        .unwrap();
    wheels.wait_for(|w| w.is_stopped()).await.unwrap();
    assert_eq!(Instant::now() - t0, Duration::from_millis(250));
    assert_eq!(wheels.borrow().cause, WheelCause::Watchdog);
    // ... and says so.
    let mut acc = FrameAccumulator::new();
    let mut seen = Vec::new();
    let mut buf = [0u8; 512];
    while !seen.iter().any(|m| matches!(m, BoardToHost::Fault(_))) {
        let n = rd.read(&mut buf).await.unwrap();
        seen.extend(
            acc.feed_all::<BoardToHost>(&buf[..n])
                .into_iter()
                .map(Result::unwrap),
        );
    }
    assert!(
        seen.contains(&BoardToHost::Fault(scout_link::Fault::WatchdogStop {
            last_seq: 9
        }))
    );
}

/// Never completes (a board that does not answer the SYN).
struct NeverConnects;

impl Connector for NeverConnects {
    async fn connect(&self) -> io::Result<BoxDuplex> {
        std::future::pending().await
    }
    fn describe(&self) -> String {
        "never".into()
    }
}

#[tokio::test(start_paused = true)]
async fn a_connect_that_never_completes_gives_up_at_the_timeout_and_backs_off() {
    let mut s = start(
        NeverConnects,
        DriveCommand::stop(Stamp::now(), Behaviour::Idle),
        Config::default(),
    );
    let t0 = Instant::now();
    let h = s.wait_state(LinkState::Backoff).await;
    assert_eq!(
        Instant::now() - t0,
        Duration::from_secs(2),
        "default connect timeout"
    );
    assert_eq!(h.errors.counts.get("connect-timeout"), Some(&1));
    assert!(
        h.errors
            .last_message
            .unwrap()
            .contains("did not connect within 2s")
    );
    // Backoff 0.2 s, then the next attempt times out again.
    s.wait_state(LinkState::Connecting).await;
    assert_eq!(Instant::now() - t0, Duration::from_millis(2200));
    s.stop().await;
}

#[tokio::test]
async fn tcp_connect_to_a_port_that_never_answers_gives_up_within_the_timeout() {
    // A loopback listener whose accept queue is full never completes further handshakes
    // (the kernel drops the SYN). Only loopback is ever targeted.
    let listener = tokio::net::TcpSocket::new_v4().unwrap();
    listener.bind("127.0.0.1:0".parse().unwrap()).unwrap();
    let listener = listener.listen(1).unwrap();
    let addr = listener.local_addr().unwrap();
    let mut fill = Vec::new();
    for _ in 0..8 {
        if let Ok(Ok(c)) = tokio::time::timeout(
            Duration::from_millis(100),
            tokio::net::TcpStream::connect(addr),
        )
        .await
        {
            fill.push(c);
        }
    }
    let c = TcpConnector {
        addr: addr.to_string(),
        timeout: Duration::from_millis(300),
    };
    let t0 = std::time::Instant::now();
    // The handshake (no hello ever comes) is bounded by the same timeout.
    let r = probe(&c, Duration::from_millis(300)).await;
    assert!(r.is_err());
    assert!(
        t0.elapsed() < Duration::from_millis(1500),
        "{:?}",
        t0.elapsed()
    );
    drop((listener, fill));
}

#[tokio::test(start_paused = true)]
async fn probe_handshakes_and_streams_frames() {
    let (connector, _b) = board(EmulatorOptions {
        firmware: FirmwareVersion {
            major: 3,
            minor: 1,
            patch: 4,
        },
        ..EmulatorOptions::default()
    });
    let mut p = probe(&connector, Duration::from_secs(2)).await.unwrap();
    assert_eq!(p.board.firmware.to_string(), "3.1.4");
    let mut seqs = Vec::new();
    while seqs.len() < 3 {
        if let LinkEvent::Sensors(s) = p.next_event().await.unwrap() {
            seqs.push(s.seq);
        }
    }
    assert_eq!(seqs, vec![0, 1, 2]);
    p.close().await;
}

#[tokio::test(start_paused = true)]
async fn probe_refuses_an_incompatible_board_with_a_clear_error() {
    let (connector, _b) = board(EmulatorOptions {
        protocol: 7,
        ..EmulatorOptions::default()
    });
    let e = probe(&connector, Duration::from_secs(2)).await.unwrap_err();
    assert_eq!(e.kind(), "refused");
    assert!(e.to_string().contains("protocol 7"), "{e}");
}

#[tokio::test(start_paused = true)]
async fn serve_ends_cleanly_when_the_host_goes_away() {
    let (host, board_end) = tokio::io::duplex(64);
    let (_inputs_tx, inputs) = watch::channel(BoardInputs::default());
    let (_nmea_tx, nmea) = mpsc::channel(1);
    let (wheels_tx, _wheels) = watch::channel(WheelCommand::default());
    let served = tokio::spawn(scout_arm::emulator::serve(
        Box::new(board_end),
        inputs,
        nmea,
        wheels_tx,
        EmulatorOptions::default(),
    ));
    sleep(Duration::from_millis(120)).await;
    drop(host);
    let r = tokio::time::timeout(Duration::from_secs(1), served)
        .await
        .unwrap()
        .unwrap();
    assert!(r.is_ok(), "{r:?}");
}

#[tokio::test(start_paused = true)]
async fn a_healthy_link_never_lets_the_watchdog_fire_and_a_stop_command_stops_at_once() {
    let (connector, mut b) = board(EmulatorOptions::default());
    let mut s = start(connector, moving(0.4, 0.4), Config::default());
    s.wait_state(LinkState::Connected).await;
    let watch_wheels = async {
        loop {
            b.wheels.changed().await.unwrap();
            let w = *b.wheels.borrow_and_update();
            assert_ne!(
                w.cause,
                WheelCause::Watchdog,
                "watchdog fired on a healthy link"
            );
        }
    };
    let _ = tokio::time::timeout(Duration::from_secs(10), watch_wheels).await;
    let t0 = Instant::now();
    s.drive
        .send_replace(DriveCommand::stop(Stamp::now(), Behaviour::EmergencyStop));
    b.wheels
        .wait_for(|w| w.cause == WheelCause::Stop)
        .await
        .unwrap();
    assert_eq!(Instant::now() - t0, Duration::ZERO, "stop sent at once");
    let h = s.health.borrow().clone();
    // 10 s at one frame per 80 ms, plus the first and the stop.
    assert!((125..=128).contains(&h.drive_frames_sent), "{h:?}");
    s.stop().await;
}

#[tokio::test(start_paused = true)]
async fn the_actor_sends_one_drive_frame_per_period_whether_the_board_talks_or_not() {
    for sensor_period in [Duration::from_millis(50), Duration::from_secs(3600)] {
        let (connector, _b) = board(EmulatorOptions {
            sensor_period,
            ..EmulatorOptions::default()
        });
        let mut config = Config::default();
        // A board without sensor frames is heard only at each heartbeat answer.
        config.arm.link_timeout_ms = 2000;
        let mut s = start(connector, moving(0.4, 0.4), config);
        s.wait_state(LinkState::Connected).await;
        // The arbiter publishes the same command again with each scan (15 Hz) for 10 s.
        for _ in 0..150 {
            sleep(Duration::from_micros(66_667)).await;
            s.drive.send_replace(moving(0.4, 0.4));
        }
        let h = s.health.borrow().clone();
        assert_eq!(h.state, LinkState::Connected);
        // The first frame and one per 80 ms after it: 126 in 10 s, 12.5 a second.
        assert_eq!(
            h.drive_frames_sent, 126,
            "sensor period {sensor_period:?}: {h:?}"
        );
        s.stop().await;
    }
}
