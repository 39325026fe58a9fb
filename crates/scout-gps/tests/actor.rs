//! The GPS actor on paused time: fixes, goal direction, health, broadcast, staleness,
//! missions, cancellation; the byte source with scripted I/O.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

use scout_gps::actor::{SourceEnd, read_source};
use scout_gps::geodesy::offset;
use scout_gps::{GpsChannels, GpsHandle};
use scout_types::config::Config;
use scout_types::health::{GpsHealth, LinkState};
use scout_types::{
    Amperes, Currents, GeoPoint, GoalDirection, GoalState, GpsFix, Heading, Mission, NmeaChunk,
    Sensors, Stamp, Ultrasonic, Volts,
};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{broadcast, mpsc, watch};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

const HOME: GeoPoint = GeoPoint {
    lat_deg: 51.0,
    lon_deg: 7.0,
};

struct Rig {
    tracker: TaskTracker,
    token: CancellationToken,
    nmea: mpsc::Sender<NmeaChunk>,
    sensors: watch::Sender<Option<Sensors>>,
    mission: watch::Sender<Mission>,
    config: watch::Sender<Arc<Config>>,
    fix: watch::Receiver<Option<GpsFix>>,
    goal: watch::Receiver<GoalDirection>,
    health: watch::Receiver<GpsHealth>,
    raw: broadcast::Receiver<Arc<str>>,
    _handle: GpsHandle,
}

fn rig() -> Rig {
    let tracker = TaskTracker::new();
    let token = CancellationToken::new();
    let (config, config_rx) = watch::channel(Arc::new(Config::default()));
    let (nmea, nmea_rx) = mpsc::channel(16);
    let (sensors, sensors_rx) = watch::channel(None);
    let (mission, mission_rx) = watch::channel(Mission::default());
    let (fix_tx, fix) = watch::channel(None);
    let (goal_tx, goal) = watch::channel(GoalDirection {
        stamp: Stamp::now(),
        state: GoalState::Idle,
    });
    let (health_tx, health) = watch::channel(GpsHealth::default());
    let (raw_tx, raw) = broadcast::channel(1024);
    let handle = GpsHandle::spawn(
        &tracker,
        token.clone(),
        config_rx,
        GpsChannels {
            nmea: nmea_rx,
            source: None,
            sensors: sensors_rx,
            pose: watch::channel(None).1,
            mission: mission_rx,
            fix: fix_tx,
            goal: goal_tx,
            health: health_tx,
            nmea_broadcast: Arc::new(raw_tx),
        },
    );
    Rig {
        tracker,
        token,
        nmea,
        sensors,
        mission,
        config,
        fix,
        goal,
        health,
        raw,
        _handle: handle,
    }
}

fn sentence(body: &str) -> String {
    let cs = body.bytes().fold(0u8, |c, b| c ^ b);
    format!("${body}*{cs:02X}\r\n")
}

fn ddmm(deg: f64, pos: char, neg: char, width: usize) -> String {
    let a = deg.abs();
    let d = a.floor();
    let m = (a - d) * 60.0;
    format!(
        "{:0width$}{:07.4},{}",
        d as u32,
        m,
        if deg >= 0.0 { pos } else { neg }
    )
}

/// One epoch (GGA + RMC) at UTC second `t` at `p`.
fn epoch(t: u32, p: GeoPoint) -> Vec<u8> {
    let time = format!("{:02}{:02}{:02}.00", t / 3600, t / 60 % 60, t % 60);
    let lat = ddmm(p.lat_deg, 'N', 'S', 2);
    let lon = ddmm(p.lon_deg, 'E', 'W', 3);
    let mut s = sentence(&format!(
        "GNGGA,{time},{lat},{lon},1,12,0.8,60.0,M,47.0,M,,"
    ));
    s += &sentence(&format!("GNRMC,{time},A,{lat},{lon},0.5,45.0,011226,,,A"));
    s.into_bytes()
}

fn compass(deg: f64) -> Option<Sensors> {
    Some(Sensors {
        stamp: Stamp::now(),
        seq: 0,
        board_time_ms: 0,
        heading: Some(Heading { magnetic_deg: deg }),
        ultrasonic: Ultrasonic::default(),
        currents: Currents {
            electronics: Amperes(0.5),
            motors: Amperes(0.0),
        },
        battery: Volts(12.0),
    })
}

async fn send(r: &Rig, bytes: Vec<u8>) {
    r.nmea
        .send(NmeaChunk {
            stamp: Stamp::now(),
            bytes,
        })
        .await
        .unwrap();
}

/// Lets the actor run; on paused time this also advances the clock to the next timer.
async fn settle() {
    for _ in 0..10 {
        tokio::task::yield_now().await;
    }
}

#[tokio::test(start_paused = true)]
async fn fixes_become_trusted_and_steer_to_the_goal() {
    let mut r = rig();
    let goal = offset(HOME, 100.0, 0.0);
    r.mission.send_replace(Mission {
        waypoints: vec![goal],
        options: Vec::new(),
        revision: 1,
    });
    r.sensors.send_replace(compass(0.0));
    for t in 0..6 {
        send(&r, epoch(36000 + t, HOME)).await;
        // The first epoch is complete only after the quiet gap; later ones at their learned end.
        tokio::time::sleep(Duration::from_millis(200)).await;
        settle().await;
        let fix = r.fix.borrow().clone().expect("a fix");
        assert_eq!(fix.trusted, t >= 3, "epoch {t}: {:?}", fix.distrust);
        let state = r.goal.borrow().state.clone();
        if t < 3 {
            assert_eq!(state, GoalState::NoFix { waypoint: 0 });
        } else {
            let GoalState::Seeking {
                relative, distance, ..
            } = state
            else {
                panic!("{state:?}")
            };
            // Due east while facing north: 90° to the right.
            assert!((relative.deg() + 90.0).abs() < 0.1, "{relative:?}");
            assert!((distance.0 - 100.0).abs() < 0.5);
        }
        r.sensors.send_replace(compass(0.0));
        tokio::time::sleep(Duration::from_millis(800)).await;
    }
    let h = r.health.borrow().clone();
    assert_eq!(h.sentences, 12);
    assert_eq!(h.trusted_fixes, 3);
    assert!(h.trusted);
    // Every sentence went out on the broadcast.
    let mut raw = 0;
    while let Ok(s) = r.raw.try_recv() {
        assert!(s.starts_with("$GN"));
        raw += 1;
    }
    assert_eq!(raw, 12);

    // The receiver falls silent: after max_fix_age_s the goal is unknown, and the health
    // says so.
    tokio::time::sleep(Duration::from_millis(2100)).await;
    settle().await;
    assert_eq!(r.goal.borrow().state, GoalState::NoFix { waypoint: 0 });
    assert!(!r.health.borrow().trusted);

    r.token.cancel();
    r.tracker.close();
    tokio::time::timeout(Duration::from_secs(1), r.tracker.wait())
        .await
        .expect("actor stops on cancellation");
}

/// The tick is pushed back by every input, so it never fires while the board's sensor frames
/// stream: a receiver that falls silent must still turn the goal and the health untrusted.
#[tokio::test(start_paused = true)]
async fn a_silent_receiver_is_noticed_while_compass_frames_stream() {
    let r = rig();
    r.mission.send_replace(Mission {
        waypoints: vec![offset(HOME, 100.0, 0.0)],
        options: Vec::new(),
        revision: 1,
    });
    for t in 0..5 {
        send(&r, epoch(36000 + t, HOME)).await;
        for _ in 0..20 {
            r.sensors.send_replace(compass(0.0));
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
    settle().await;
    assert!(r.health.borrow().trusted);
    assert!(matches!(r.goal.borrow().state, GoalState::Seeking { .. }));
    // 3 s of compass frames at 20 Hz, no NMEA.
    for _ in 0..60 {
        r.sensors.send_replace(compass(0.0));
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    settle().await;
    assert_eq!(r.goal.borrow().state, GoalState::NoFix { waypoint: 0 });
    assert!(!r.health.borrow().trusted);
    r.token.cancel();
}

#[tokio::test(start_paused = true)]
async fn arrival_advances_and_a_new_mission_restarts() {
    let r = rig();
    r.config.send_modify(|c| {
        let mut c2 = (**c).clone();
        c2.gps.trust_after_s = 0.0;
        *c = Arc::new(c2);
    });
    // Close together, so that walking between them is no jump.
    let a = offset(HOME, 0.0, 3.0);
    let b = offset(HOME, 3.0, 3.0);
    r.mission.send_replace(Mission {
        waypoints: vec![a, b],
        options: Vec::new(),
        revision: 7,
    });
    r.sensors.send_replace(compass(0.0));
    settle().await;
    send(&r, epoch(100, HOME)).await;
    tokio::time::sleep(Duration::from_millis(200)).await;
    settle().await;
    assert!(matches!(
        r.goal.borrow().state,
        GoalState::Seeking { waypoint: 0, .. }
    ));
    tokio::time::sleep(Duration::from_secs(1)).await;
    send(&r, epoch(101, offset(a, 0.0, -1.0))).await;
    settle().await;
    assert!(
        matches!(
            r.goal.borrow().state,
            GoalState::Seeking { waypoint: 1, .. }
        ),
        "{:?}",
        r.goal.borrow().state
    );
    tokio::time::sleep(Duration::from_secs(1)).await;
    r.sensors.send_replace(compass(0.0));
    send(&r, epoch(102, offset(b, 0.5, 0.0))).await;
    settle().await;
    assert_eq!(r.goal.borrow().state, GoalState::Reached);
    r.mission.send_modify(|m| m.revision += 1);
    settle().await;
    assert!(matches!(
        r.goal.borrow().state,
        GoalState::Seeking { waypoint: 0, .. }
    ));
    r.mission.send_replace(Mission::default());
    settle().await;
    assert_eq!(r.goal.borrow().state, GoalState::Idle);
}

#[tokio::test(start_paused = true)]
async fn a_lone_epoch_is_reported_after_a_quiet_gap() {
    let r = rig();
    // One GGA+RMC: the assembler cannot know the epoch is complete until the stream is quiet.
    send(&r, epoch(500, HOME)).await;
    settle().await;
    assert!(r.fix.borrow().is_none());
    tokio::time::sleep(Duration::from_millis(200)).await;
    settle().await;
    let fix = r.fix.borrow().clone().expect("flushed after the quiet gap");
    assert_eq!(fix.utc_time_s, Some(500.0));
    assert_eq!(fix.satellites, Some(12));
}

#[tokio::test(start_paused = true)]
async fn garbage_is_counted_and_the_actor_goes_on() {
    let r = rig();
    let mut bytes = vec![0xb5, 0x62, 0x01, 0x07, b'$', 0xff];
    bytes.extend_from_slice(b"$GNGGA,1,2,3*00\r\n");
    send(&r, bytes).await;
    send(&r, epoch(600, HOME)).await;
    send(&r, epoch(601, HOME)).await;
    settle().await;
    let h = r.health.borrow().clone();
    assert_eq!(h.errors.counts.get("non_ascii"), Some(&1));
    assert_eq!(h.errors.counts.get("checksum"), Some(&1));
    assert!(h.errors.last_message.is_some());
    assert_eq!(h.fixes, 2);
    assert_eq!(h.rejected.counts.get("hysteresis"), Some(&2));
}

#[tokio::test(start_paused = true)]
async fn read_source_forwards_bytes_until_eof() {
    let mock = tokio_test::io::Builder::new()
        .read(b"$GNGGA,12")
        .wait(Duration::from_millis(10))
        .read(b"3*00\r\n")
        .build();
    let (tx, mut rx) = mpsc::channel(4);
    let token = CancellationToken::new();
    let end = read_source(mock, &tx, &token).await.unwrap();
    assert_eq!(end, SourceEnd::Eof);
    assert_eq!(rx.recv().await.unwrap().bytes, b"$GNGGA,12");
    assert_eq!(rx.recv().await.unwrap().bytes, b"3*00\r\n");
}

#[tokio::test(start_paused = true)]
async fn read_source_stops_on_cancellation() {
    let mock = tokio_test::io::Builder::new()
        .wait(Duration::from_secs(3600))
        .build();
    let (tx, _rx) = mpsc::channel(4);
    let token = CancellationToken::new();
    let t = token.clone();
    tokio::spawn(async move {
        tokio::time::sleep(Duration::from_millis(5)).await;
        t.cancel();
    });
    assert_eq!(
        read_source(mock, &tx, &token).await.unwrap(),
        SourceEnd::Stopped
    );
}

#[tokio::test]
async fn serial_source_reads_a_pseudo_terminal() {
    use tokio::io::AsyncWriteExt;
    use tokio_serial::SerialPort;
    let (mut master, slave) = tokio_serial::SerialStream::pair().expect("pty pair");
    let path = slave.name().expect("pty slave name");
    // The source opens the port exclusively (flock), so the pair's own slave end must go; the
    // pty lives on while the master is open.
    drop(slave);
    let tracker = TaskTracker::new();
    let token = CancellationToken::new();
    let (tx, mut rx) = mpsc::channel(16);
    let health = scout_gps::serial_source(&tracker, token.clone(), path.clone(), 9600, tx);
    let line = sentence("GNGGA,120000.00,5100.0000,N,00700.0000,E,1,10,0.8,60.0,M,47.0,M,,");
    // The port may be opened a moment after spawning; write until bytes arrive.
    let mut got = Vec::new();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    while !got.ends_with(line.as_bytes()) && tokio::time::Instant::now() < deadline {
        master.write_all(line.as_bytes()).await.unwrap();
        if let Ok(Some(chunk)) = tokio::time::timeout(Duration::from_millis(200), rx.recv()).await {
            got.extend_from_slice(&chunk.bytes);
            while let Ok(more) = rx.try_recv() {
                got.extend_from_slice(&more.bytes);
            }
        }
    }
    assert!(
        got.windows(line.len()).any(|w| w == line.as_bytes()),
        "{:?}",
        String::from_utf8_lossy(&got)
    );
    let h = health.borrow().clone();
    assert_eq!(h.state, LinkState::Connected);
    assert_eq!(h.source, format!("serial {path} at 9600 baud"));
    token.cancel();
    tracker.close();
    tokio::time::timeout(Duration::from_secs(2), tracker.wait())
        .await
        .expect("source stops");
    assert_eq!(health.borrow().state, LinkState::Closed);
}

#[tokio::test(start_paused = true)]
async fn a_serial_port_that_cannot_be_opened_is_counted_and_retried() {
    let tracker = TaskTracker::new();
    let token = CancellationToken::new();
    let (tx, _rx) = mpsc::channel(16);
    let path = "/dev/scout-test-no-such-port".to_owned();
    let mut health = scout_gps::serial_source(&tracker, token.clone(), path, 9600, tx);
    // 250 ms, 500 ms, 1 s: the fourth attempt is due 1.75 s after the first.
    tokio::time::sleep(Duration::from_millis(1800)).await;
    let h = health.borrow_and_update().clone();
    assert_eq!(h.state, LinkState::Backoff);
    assert_eq!(h.errors.counts.get("serial"), Some(&4), "{h:?}");
    let msg = h.errors.last_message.unwrap();
    assert!(
        msg.starts_with("cannot open GPS serial port /dev/scout-test-no-such-port at 9600 baud"),
        "{msg}"
    );
    token.cancel();
    tracker.close();
    tracker.wait().await;
}
