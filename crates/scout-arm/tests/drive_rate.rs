//! The drive rule, counted: a command goes out when it changes and again every
//! `arm.drive_repeat_ms` (80 ms by default), nothing else. Over simulated minutes, with a board that
//! streams sensor frames and NMEA and with one that only answers heartbeats, and with the
//! arbiter publishing the same command again at 15 Hz, the host sends exactly one drive frame
//! per period and never two within one.
//!
//! The host session and the emulated board are wired back to back without I/O, one
//! simulated millisecond per step.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

use scout_arm::emulator::{BoardEmulator, BoardInputs, EmulatorOptions, WheelCause};
use scout_arm::{HostSession, LinkEvent, TimerAction, Timing};
use scout_link::{HostToBoard, MAX_FRAME_LEN, encode};
use scout_types::config::ArmConfig;
use scout_types::health::LinkHealth;
use scout_types::{Behaviour, DriveCommand, MetersPerSecond, Stamp};
use std::time::Duration;

/// What the host wrote: (ms since the start of the connected phase, message, frame bytes).
type Sent = Vec<(u64, HostToBoard, usize)>;

struct Run {
    sent: Sent,
    board: BoardEmulator,
}

fn command(speed: f64) -> DriveCommand {
    let mut c = DriveCommand::stop(Stamp::now(), Behaviour::Avoidance);
    c.left = MetersPerSecond(speed);
    c.right = MetersPerSecond(speed);
    c
}

/// `seconds` of a connected link at 1 ms steps. `talking`: the board streams sensor frames
/// (20 Hz) and NMEA (5 Hz); otherwise it only answers heartbeats.
fn run(talking: bool, cmd: &DriveCommand, seconds: u64) -> Run {
    let config = ArmConfig {
        // A board without sensor frames is heard only at each heartbeat answer (1 s).
        link_timeout_ms: 2000,
        ..ArmConfig::default()
    };
    let timing = Timing::of(&config);
    let t0 = Stamp::now();
    let mut board = BoardEmulator::new(&EmulatorOptions::default());
    let mut host = HostSession::new(timing.ttl_ms);
    let mut health = LinkHealth::default();
    let mut to_host = Vec::new();
    let mut sent = Sent::new();
    let mut send = |board: &mut BoardEmulator, at: u64, msg: HostToBoard, to_host: &mut Vec<u8>| {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let frame = encode(&msg, &mut buf).unwrap();
        sent.push((at, msg, frame.len()));
        board.receive(frame, at as u32, to_host);
    };
    // The handshake (not counted: the connected phase starts at its Hello).
    let mut buf = [0u8; MAX_FRAME_LEN];
    board.receive(
        encode(&host.heartbeat(), &mut buf).unwrap(),
        0,
        &mut to_host,
    );
    let mut events = Vec::new();
    host.receive(&to_host, t0, &mut health, &mut events);
    to_host.clear();
    assert!(matches!(events[0], LinkEvent::Hello(_)), "{events:?}");
    let first = host.start(t0, timing, cmd);
    send(&mut board, 0, first, &mut to_host);
    for ms in 1..=seconds * 1000 {
        let now = t0 + Duration::from_millis(ms);
        board.check_watchdog(ms as u32, &mut to_host);
        if talking && ms % 50 == 0 {
            board.sensor_frame(&BoardInputs::default(), ms as u32, &mut to_host);
        }
        if talking && ms % 200 == 0 {
            board.nmea(
                b"$GPRMC,120000.00,A,5100.000,N,00700.000,E,0.0,0.0,010125,,*00\r\n",
                &mut to_host,
            );
        }
        if !to_host.is_empty() {
            host.receive(&to_host, now, &mut health, &mut Vec::new());
            to_host.clear();
        }
        // The arbiter publishes its (unchanged) command again with every scan.
        if ms % 66 == 0
            && let Some(msg) = host.drive(now, cmd)
        {
            send(&mut board, ms, msg, &mut to_host);
        }
        while host.next_deadline().is_some_and(|d| d <= now) {
            match host.tick(now) {
                Ok(Some(TimerAction::Drive(m) | TimerAction::Heartbeat(m))) => {
                    send(&mut board, ms, m, &mut to_host);
                }
                Ok(Some(TimerAction::Warn(w))) => panic!("no bad frames here: {w}"),
                Ok(None) => break,
                Err(e) => panic!("link lost at {ms} ms: {e}"),
            }
        }
    }
    assert_eq!(health.frames_bad, 0);
    Run { sent, board }
}

/// The default repeat period, ms.
fn repeat_ms() -> u64 {
    Timing::of(&ArmConfig::default()).repeat.as_millis() as u64
}

fn is_drive(m: &HostToBoard) -> bool {
    matches!(m, HostToBoard::Drive(_) | HostToBoard::Stop)
}

/// Checks the rule on what was sent and returns (drive frames, heartbeats, drive bytes).
fn check(r: &Run, seconds: u64) -> (usize, usize, usize) {
    let drives: Vec<_> = r.sent.iter().filter(|(_, m, _)| is_drive(m)).collect();
    let beats = r.sent.iter().filter(|(_, m, _)| !is_drive(m)).count();
    // Exactly one drive frame at the start and one per repeat period after it; never two
    // within a period (so never a duplicate).
    let period = repeat_ms();
    assert_eq!(
        drives.len() as u64,
        1 + seconds * 1000 / period,
        "{:?}",
        &drives[..10]
    );
    for w in drives.windows(2) {
        assert_eq!(w[1].0 - w[0].0, period, "{:?} then {:?}", w[0], w[1]);
    }
    // A heartbeat a second, from 1 s on.
    assert_eq!(beats as u64, seconds);
    (drives.len(), beats, drives.iter().map(|d| d.2).sum())
}

#[test]
fn a_stopped_rover_gets_a_stop_each_period_whether_the_board_talks_or_not() {
    let stop = DriveCommand::stop(Stamp::now(), Behaviour::Idle);
    for talking in [true, false] {
        let r = run(talking, &stop, 60);
        let (drives, beats, bytes) = check(&r, 60);
        assert!(
            r.sent
                .iter()
                .all(|(_, m, _)| !matches!(m, HostToBoard::Drive(_)))
        );
        // 7 bytes a Stop, 8 a heartbeat: at 80 ms, 95.5 bytes/s on the wire.
        assert_eq!(bytes, drives * 7);
        assert_eq!(
            (bytes + beats * 8) as u64,
            (1 + 60_000 / repeat_ms()) * 7 + 60 * 8,
            "talking {talking}"
        );
        assert_eq!(r.board.stats().stops, drives as u64);
    }
}

#[test]
fn a_driven_rover_gets_a_drive_each_period_and_the_watchdog_never_fires() {
    for talking in [true, false] {
        let r = run(talking, &command(0.3), 60);
        let (drives, _, bytes) = check(&r, 60);
        let stats = r.board.stats();
        assert_eq!(stats.drives, drives as u64);
        assert_eq!(stats.watchdog_stops, 0);
        assert!(
            matches!(r.board.wheels().cause, WheelCause::Drive { seq } if seq == drives as u32)
        );
        // At 0.3 m/s a Drive frame is 14 bytes while its seq fits one varint byte (< 128),
        // 15 up to 16383: at 80 ms, 12.5 frames a second are 175 to 188 bytes/s.
        let per_s = bytes as f64 / 60.0;
        let frames_per_s = 1000.0 / repeat_ms() as f64;
        assert!(
            (14.0 * frames_per_s..=15.0 * frames_per_s).contains(&per_s),
            "{per_s} bytes/s"
        );
    }
}

#[test]
fn a_changed_command_goes_at_once_and_the_period_restarts_from_it() {
    let stop = DriveCommand::stop(Stamp::now(), Behaviour::Idle);
    let t0 = Stamp::now();
    let mut host = HostSession::new(250);
    let timing = Timing::of(&ArmConfig::default());
    assert_eq!(host.start(t0, timing, &stop), HostToBoard::Stop);
    let at = |ms| t0 + Duration::from_millis(ms);
    // 20 ms in, the arbiter drives: sent at once, although a Stop went 20 ms ago.
    assert!(matches!(
        host.drive(at(20), &command(0.3)),
        Some(HostToBoard::Drive(_))
    ));
    let due = 20 + repeat_ms();
    assert_eq!(host.next_deadline(), Some(at(due)));
    // Published again unchanged at 40 ms: nothing.
    assert_eq!(host.drive(at(40), &command(0.3)), None);
    assert_eq!(host.tick(at(due - 1)).unwrap(), None);
    assert!(matches!(
        host.tick(at(due)).unwrap(),
        Some(TimerAction::Drive(HostToBoard::Drive(_)))
    ));
}
