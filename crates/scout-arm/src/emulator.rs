//! An emulated ARM board, for the simulator and the tests.
//!
//! [`BoardEmulator`] is the board's firmware logic without I/O (bytes in -> bytes out, time as
//! a millisecond counter); [`serve`] runs it on a byte stream with tokio time, so it works on
//! an in-memory pipe, a TCP socket or a pseudo-terminal alike.
//!
//! What it does, as the real firmware must (see `docs/arm-link.md`):
//! - sends `Hello` at start and in answer to every `Heartbeat`;
//! - streams a `SensorFrame` every [`EmulatorOptions::sensor_period`] (20 Hz) from the
//!   values it is given ([`BoardInputs`], SI);
//! - passes NMEA bytes through in chunks of at most [`NMEA_CHUNK_MAX`];
//! - obeys `Drive` for at most its TTL (capped at [`EmulatorOptions::max_ttl_ms`]), `Stop`
//!   at once, and stops the wheels with a `Fault::WatchdogStop` when the TTL runs out;
//! - answers a damaged host frame with `Fault::BadHostFrame`.
//!
//! Faults on demand ([`LinkFault`], set in [`BoardInputs::fault`] while it should last):
//! drop the link, garble outgoing bytes, fall silent.

use crate::convert::{WireSensors, sat_i32, sat_u16, wheel_from_wire};
use scout_link::{
    BoardToHost, DEFAULT_DRIVE_TTL_MS, Fault, Feed, FirmwareVersion, FrameAccumulator, Hello,
    HostToBoard, MAX_FRAME_LEN, NMEA_CHUNK_MAX, NmeaBytes, PROTOCOL_VERSION, SENSOR_PERIOD_MS,
    SensorFrame, Watchdog, encode,
};
use scout_types::MetersPerSecond;
use scout_types::io::BoxDuplex;
use std::io;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::{mpsc, watch};
use tokio::time::{Instant, MissedTickBehavior};

/// The sensor values the emulated board reports, in SI (the simulator's device models).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardInputs {
    /// Magnetic heading, degrees clockwise, any value (wrapped into `[0, 360)`); `None` =
    /// compass failed.
    pub compass_deg: Option<f64>,
    /// Ultrasonic ranges front-left, front, front-right, metres; `None` = no echo.
    pub ultrasonic_m: [Option<f64>; 3],
    /// Electronics current, amperes.
    pub electronics_a: f64,
    /// Motor current (all six), amperes.
    pub motors_a: f64,
    /// Battery voltage, volts.
    pub battery_v: f64,
    /// A fault in force while set.
    pub fault: Option<LinkFault>,
}

impl Default for BoardInputs {
    fn default() -> Self {
        Self {
            compass_deg: Some(0.0),
            ultrasonic_m: [None; 3],
            electronics_a: 0.8,
            motors_a: 0.0,
            battery_v: 12.6,
            fault: None,
        }
    }
}

/// Link faults the emulator can play.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkFault {
    /// Close the connection ([`serve`] returns; plug in a new stream to "reconnect").
    DropLink,
    /// Corrupt outgoing bytes ([`EmulatorOptions::garble_one_in`]); the host must reject the
    /// damaged frames and resync.
    Garble,
    /// Send nothing and ignore everything received (a hung board): the watchdog stops the
    /// wheels.
    Silent,
}

/// Why the wheels do what they do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WheelCause {
    /// No command since start.
    #[default]
    Idle,
    /// Obeying the drive command with this sequence number.
    Drive { seq: u32 },
    /// Stopped by a `Stop` command.
    Stop,
    /// Stopped by the watchdog (the TTL ran out, or the link was lost).
    Watchdog,
}

/// The wheel command actually in force on the emulated board.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelCommand {
    pub left: MetersPerSecond,
    pub right: MetersPerSecond,
    pub cause: WheelCause,
}

impl WheelCommand {
    /// Whether the wheels stand still.
    pub fn is_stopped(&self) -> bool {
        self.left.0 == 0.0 && self.right.0 == 0.0
    }
}

/// How the emulated board behaves.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorOptions {
    /// The protocol it announces (set another to test the host's refusal).
    pub protocol: u16,
    pub firmware: FirmwareVersion,
    /// Sensor frame period (default 50 ms = 20 Hz).
    pub sensor_period: Duration,
    /// The board's cap on a command's TTL, ms.
    pub max_ttl_ms: u32,
    /// While [`LinkFault::Garble`] is set, about one outgoing byte in this many is corrupted.
    pub garble_one_in: u32,
    /// Seed of the garbling (deterministic runs).
    pub seed: u64,
}

impl Default for EmulatorOptions {
    fn default() -> Self {
        Self {
            protocol: PROTOCOL_VERSION,
            firmware: FirmwareVersion {
                major: 0,
                minor: 1,
                patch: 0,
            },
            sensor_period: Duration::from_millis(u64::from(SENSOR_PERIOD_MS)),
            max_ttl_ms: u32::from(DEFAULT_DRIVE_TTL_MS),
            garble_one_in: 64,
            seed: 0x5C0_u64,
        }
    }
}

/// What the emulated board has seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EmulatorStats {
    pub drives: u64,
    pub stops: u64,
    pub heartbeats: u64,
    pub bad_frames: u64,
    pub watchdog_stops: u64,
    pub sensor_frames: u64,
}

/// The board's firmware logic, without I/O. Outgoing frames are appended to `out`.
#[derive(Debug, Clone)]
pub struct BoardEmulator {
    acc: FrameAccumulator,
    watchdog: Watchdog,
    wheels: WheelCommand,
    sensor_seq: u32,
    last_drive_seq: u32,
    hello: Hello,
    rng: u64,
    garble_one_in: u64,
    stats: EmulatorStats,
}

impl BoardEmulator {
    pub fn new(opts: &EmulatorOptions) -> Self {
        Self {
            acc: FrameAccumulator::new(),
            watchdog: Watchdog::new(opts.max_ttl_ms),
            wheels: WheelCommand::default(),
            sensor_seq: 0,
            last_drive_seq: 0,
            hello: Hello {
                protocol: opts.protocol,
                firmware: opts.firmware,
            },
            rng: opts.seed | 1,
            garble_one_in: u64::from(opts.garble_one_in.max(1)),
            stats: EmulatorStats::default(),
        }
    }

    /// The wheel command in force.
    pub fn wheels(&self) -> WheelCommand {
        self.wheels
    }

    pub fn stats(&self) -> EmulatorStats {
        self.stats
    }

    /// When the watchdog will stop the wheels (board ms), if they are driven.
    pub fn watchdog_deadline_ms(&self, now_ms: u32) -> Option<u32> {
        self.watchdog
            .is_armed()
            .then(|| now_ms.wrapping_add(self.watchdog.remaining_ms(now_ms)))
    }

    /// Appends the board's `Hello` (sent at boot), preceded by a delimiter that ends any
    /// partial frame the host may hold.
    pub fn hello(&mut self, out: &mut Vec<u8>) {
        out.push(scout_link::DELIMITER);
        let hello = BoardToHost::Hello(self.hello);
        push(&hello, out);
    }

    /// Bytes from the host at `now_ms`: obeys commands, answers heartbeats and bad frames.
    pub fn receive(&mut self, mut bytes: &[u8], now_ms: u32, out: &mut Vec<u8>) {
        self.check_watchdog(now_ms, out);
        loop {
            match self.acc.feed::<HostToBoard>(bytes) {
                Feed::Pending => return,
                Feed::Bad { error, rest } => {
                    bytes = rest;
                    self.stats.bad_frames += 1;
                    let fault = Fault::BadHostFrame {
                        reason: error.error.kind(),
                    };
                    push(&BoardToHost::Fault(fault), out);
                }
                Feed::Frame { msg, rest } => {
                    bytes = rest;
                    self.apply(msg, now_ms, out);
                }
            }
        }
    }

    fn apply(&mut self, msg: HostToBoard, now_ms: u32, out: &mut Vec<u8>) {
        match msg {
            HostToBoard::Drive(d) => {
                self.stats.drives += 1;
                self.last_drive_seq = d.seq;
                self.watchdog.feed_for(now_ms, u32::from(d.ttl_ms));
                self.wheels = if self.watchdog.is_armed() {
                    WheelCommand {
                        left: wheel_from_wire(d.left_mm_s),
                        right: wheel_from_wire(d.right_mm_s),
                        cause: WheelCause::Drive { seq: d.seq },
                    }
                } else {
                    stopped(WheelCause::Watchdog)
                };
            }
            HostToBoard::Stop => {
                self.stats.stops += 1;
                self.watchdog.disarm();
                self.wheels = stopped(WheelCause::Stop);
            }
            HostToBoard::Heartbeat { .. } => {
                self.stats.heartbeats += 1;
                push(&BoardToHost::Hello(self.hello), out);
            }
        }
    }

    /// Applies the watchdog at `now_ms`; returns whether it just stopped the wheels.
    pub fn check_watchdog(&mut self, now_ms: u32, out: &mut Vec<u8>) -> bool {
        if !(self.watchdog.is_armed() && self.watchdog.expired(now_ms)) {
            return false;
        }
        self.watchdog.disarm();
        self.stats.watchdog_stops += 1;
        self.wheels = stopped(WheelCause::Watchdog);
        let fault = Fault::WatchdogStop {
            last_seq: self.last_drive_seq,
        };
        push(&BoardToHost::Fault(fault), out);
        true
    }

    /// The link is gone: nothing more will feed the watchdog. Stops at once if it is not
    /// armed, otherwise [`check_watchdog`](Self::check_watchdog) stops at the deadline.
    pub fn link_lost(&mut self) {
        self.acc.reset();
    }

    /// Appends one sensor frame of `inputs` at `now_ms`.
    pub fn sensor_frame(&mut self, inputs: &BoardInputs, now_ms: u32, out: &mut Vec<u8>) {
        let w = wire_sensors(inputs);
        let frame = SensorFrame {
            seq: self.sensor_seq,
            board_time_ms: now_ms,
            compass_cdeg: w.compass_cdeg,
            ultrasonic_mm: w.ultrasonic_mm,
            electronics_ma: w.electronics_ma,
            motors_ma: w.motors_ma,
            battery_mv: w.battery_mv,
        };
        self.sensor_seq = self.sensor_seq.wrapping_add(1);
        self.stats.sensor_frames += 1;
        push(&BoardToHost::Sensors(frame), out);
    }

    /// Appends NMEA bytes as passthrough frames of at most [`NMEA_CHUNK_MAX`] bytes.
    pub fn nmea(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        for chunk in bytes.chunks(NMEA_CHUNK_MAX) {
            if let Ok(v) = NmeaBytes::from_slice(chunk) {
                push(&BoardToHost::Nmea(v), out);
            }
        }
    }

    /// Corrupts about one byte in [`EmulatorOptions::garble_one_in`] of `bytes`. Delimiters
    /// are left alone and never created: garbling damages frames, it does not move their
    /// boundaries.
    pub fn garble(&mut self, bytes: &mut [u8]) {
        for b in bytes.iter_mut() {
            let r = self.next_random();
            if *b != scout_link::DELIMITER && r.is_multiple_of(self.garble_one_in) {
                let flipped = *b ^ ((r >> 8) as u8 | 1);
                *b = if flipped == 0 { 0x55 } else { flipped };
            }
        }
    }

    fn next_random(&mut self) -> u64 {
        // xorshift64: deterministic, no dependency.
        let mut x = self.rng;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.rng = x;
        x
    }
}

fn stopped(cause: WheelCause) -> WheelCommand {
    WheelCommand {
        left: MetersPerSecond(0.0),
        right: MetersPerSecond(0.0),
        cause,
    }
}

fn push(msg: &BoardToHost, out: &mut Vec<u8>) {
    let mut buf = [0u8; MAX_FRAME_LEN];
    // Every message of this protocol fits MAX_FRAME_LEN (tested in scout-link).
    if let Ok(frame) = encode(msg, &mut buf) {
        out.extend_from_slice(frame);
    }
}

fn wire_sensors(i: &BoardInputs) -> WireSensors {
    let range = |r: Option<f64>| match r {
        Some(m) if m.is_finite() && m > 0.0 => sat_u16(m * 1000.0).max(1),
        _ => 0,
    };
    WireSensors {
        compass_cdeg: i
            .compass_deg
            .filter(|d| d.is_finite())
            .map(|d| sat_u16((d.rem_euclid(360.0) * 100.0).round()) % 36_000),
        ultrasonic_mm: i.ultrasonic_m.map(range),
        electronics_ma: sat_i32(i.electronics_a * 1000.0),
        motors_ma: sat_i32(i.motors_a * 1000.0),
        battery_mv: sat_u16(i.battery_v * 1000.0),
    }
}

/// Runs the emulated board on `stream` until the host closes (or drops) it, the
/// [`LinkFault::DropLink`] fault is set, or `inputs`' sender is dropped (`Ok(())` in all
/// these cases; `Err` only for another I/O error).
///
/// Sensor frames go out every `opts.sensor_period` of tokio time (paused time works), with
/// the values in `inputs` at that moment; every `Vec<u8>` received on `nmea` is passed through
/// as soon as it arrives. `wheels_tx` always holds the wheel command in force, watchdog
/// included. When the link ends while the wheels are driven, `serve` keeps the watchdog
/// running and returns only after it has stopped them (at most one TTL later), as the board
/// would.
///
/// To serve one connection after another (a reconnecting host, [`LinkFault::DropLink`]),
/// use [`serve_with`], which borrows the channels; after a `DropLink`, wait until the fault
/// is cleared (`inputs.wait_for(|i| i.fault != Some(LinkFault::DropLink))`) before plugging
/// in the next stream, or the board drops it at once.
pub async fn serve(
    stream: BoxDuplex,
    mut inputs: watch::Receiver<BoardInputs>,
    mut nmea: mpsc::Receiver<Vec<u8>>,
    wheels_tx: watch::Sender<WheelCommand>,
    opts: EmulatorOptions,
) -> io::Result<()> {
    serve_with(stream, &mut inputs, &mut nmea, &wheels_tx, &opts).await
}

/// [`serve`] with borrowed channels, to serve several connections in turn.
pub async fn serve_with(
    stream: BoxDuplex,
    inputs: &mut watch::Receiver<BoardInputs>,
    nmea: &mut mpsc::Receiver<Vec<u8>>,
    wheels_tx: &watch::Sender<WheelCommand>,
    opts: &EmulatorOptions,
) -> io::Result<()> {
    let start = Instant::now();
    let now_ms = || start.elapsed().as_millis() as u32;
    let at = |ms: u32| start + Duration::from_millis(u64::from(ms));
    let mut board = BoardEmulator::new(opts);
    let (mut rd, mut wr) = tokio::io::split(stream);
    let mut out = Vec::with_capacity(4 * MAX_FRAME_LEN);
    let mut buf = vec![0u8; 1024];
    let mut sensors = tokio::time::interval(opts.sensor_period);
    sensors.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let mut nmea_open = true;
    board.hello(&mut out);
    let result = loop {
        let fault = inputs.borrow().fault;
        if fault == Some(LinkFault::DropLink) {
            break Ok(());
        }
        if fault == Some(LinkFault::Garble) {
            board.garble(&mut out);
        }
        if fault == Some(LinkFault::Silent) {
            out.clear();
        }
        if !out.is_empty() {
            if let Err(e) = wr.write_all(&out).await {
                if !host_gone(&e) {
                    break Err(e);
                }
                // What the host wrote before it closed still arrives (a last `Stop`), as it
                // would over TCP or a UART.
                while let Ok(Ok(n @ 1..)) =
                    tokio::time::timeout(Duration::ZERO, rd.read(&mut buf)).await
                {
                    board.receive(&buf[..n], now_ms(), &mut out);
                }
                break Ok(());
            }
            out.clear();
        }
        publish(wheels_tx, board.wheels());
        let deadline = board.watchdog_deadline_ms(now_ms());
        tokio::select! {
            biased;
            r = rd.read(&mut buf) => match r {
                Ok(0) => break Ok(()),
                Ok(n) => {
                    if fault != Some(LinkFault::Silent) {
                        board.receive(&buf[..n], now_ms(), &mut out);
                    }
                }
                Err(e) => break if host_gone(&e) { Ok(()) } else { Err(e) },
            },
            _ = sensors.tick() => {
                let i = *inputs.borrow();
                board.sensor_frame(&i, now_ms(), &mut out);
            }
            chunk = nmea.recv(), if nmea_open => match chunk {
                Some(bytes) => board.nmea(&bytes, &mut out),
                None => nmea_open = false,
            },
            _ = tokio::time::sleep_until(deadline.map_or(start, at)), if deadline.is_some() => {
                board.check_watchdog(now_ms(), &mut out);
            }
            changed = inputs.changed() => if changed.is_err() { break Ok(()) },
        }
    };
    drop((rd, wr));
    board.link_lost();
    // Nobody feeds the watchdog any more: it stops the wheels at its deadline.
    if let Some(deadline) = board.watchdog_deadline_ms(now_ms()) {
        tokio::time::sleep_until(at(deadline)).await;
        let mut discard = Vec::new();
        board.check_watchdog(now_ms(), &mut discard);
    }
    publish(wheels_tx, board.wheels());
    result
}

/// The host closed or dropped its end: the link ended, not an emulator failure.
fn host_gone(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::BrokenPipe
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::ConnectionAborted
            | io::ErrorKind::NotConnected
            | io::ErrorKind::UnexpectedEof
    )
}

fn publish(tx: &watch::Sender<WheelCommand>, w: WheelCommand) {
    tx.send_if_modified(|cur| {
        let changed = *cur != w;
        *cur = w;
        changed
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use scout_link::Drive;

    fn frames(bytes: &[u8]) -> Vec<BoardToHost> {
        FrameAccumulator::new()
            .feed_all::<BoardToHost>(bytes)
            .into_iter()
            .map(Result::unwrap)
            .collect()
    }

    fn host(msg: &HostToBoard) -> Vec<u8> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        encode(msg, &mut buf).unwrap().to_vec()
    }

    fn drive(seq: u32, ttl_ms: u16) -> HostToBoard {
        HostToBoard::Drive(Drive {
            seq,
            left_mm_s: 400,
            right_mm_s: -400,
            ttl_ms,
        })
    }

    #[test]
    fn answers_heartbeats_with_hello() {
        let mut b = BoardEmulator::new(&EmulatorOptions::default());
        let mut out = Vec::new();
        b.receive(&host(&HostToBoard::Heartbeat { protocol: 1 }), 0, &mut out);
        assert!(
            matches!(frames(&out)[..], [BoardToHost::Hello(h)] if h.protocol == PROTOCOL_VERSION)
        );
    }

    #[test]
    fn obeys_drive_until_the_ttl_runs_out() {
        let mut b = BoardEmulator::new(&EmulatorOptions::default());
        let mut out = Vec::new();
        b.receive(&host(&drive(1, 100)), 1000, &mut out);
        assert_eq!(b.wheels().left, MetersPerSecond(0.4));
        assert_eq!(b.wheels().cause, WheelCause::Drive { seq: 1 });
        assert_eq!(b.watchdog_deadline_ms(1000), Some(1100));
        assert!(!b.check_watchdog(1099, &mut out));
        assert!(b.check_watchdog(1100, &mut out));
        assert!(b.wheels().is_stopped());
        assert_eq!(b.wheels().cause, WheelCause::Watchdog);
        assert_eq!(
            frames(&out),
            vec![BoardToHost::Fault(Fault::WatchdogStop { last_seq: 1 })]
        );
    }

    #[test]
    fn caps_the_ttl_and_stops_on_stop() {
        let mut b = BoardEmulator::new(&EmulatorOptions::default());
        let mut out = Vec::new();
        b.receive(&host(&drive(1, 60_000)), 0, &mut out);
        assert_eq!(b.watchdog_deadline_ms(0), Some(250));
        b.receive(&host(&HostToBoard::Stop), 10, &mut out);
        assert_eq!(b.wheels().cause, WheelCause::Stop);
        assert_eq!(b.watchdog_deadline_ms(10), None);
        assert!(out.is_empty());
    }

    #[test]
    fn a_drive_with_ttl_0_stops_at_once_without_a_fault_and_sets_last_seq() {
        let mut b = BoardEmulator::new(&EmulatorOptions::default());
        let mut out = Vec::new();
        b.receive(&host(&drive(4, 250)), 0, &mut out);
        b.receive(&host(&drive(5, 0)), 10, &mut out);
        assert!(b.wheels().is_stopped());
        assert_eq!(b.watchdog_deadline_ms(10), None);
        assert!(!b.check_watchdog(1000, &mut out));
        assert!(out.is_empty(), "nothing ran out: no WatchdogStop");
        // A later watchdog stop names the Drive whose time ran out: the last one received.
        b.receive(&host(&HostToBoard::Stop), 20, &mut out);
        b.receive(&host(&drive(8, 100)), 60, &mut out);
        assert!(b.check_watchdog(160, &mut out));
        assert_eq!(
            frames(&out),
            vec![BoardToHost::Fault(Fault::WatchdogStop { last_seq: 8 })]
        );
    }

    #[test]
    fn reports_bad_host_frames() {
        let mut b = BoardEmulator::new(&EmulatorOptions::default());
        let mut out = Vec::new();
        let mut f = host(&drive(1, 100));
        f[3] ^= 0x40;
        b.receive(&f, 0, &mut out);
        assert!(b.wheels().is_stopped());
        assert_eq!(
            frames(&out),
            vec![BoardToHost::Fault(Fault::BadHostFrame {
                reason: scout_link::FrameErrorKind::Crc
            })]
        );
    }

    #[test]
    fn sensor_frames_carry_the_inputs_in_wire_units() {
        let mut b = BoardEmulator::new(&EmulatorOptions::default());
        let mut out = Vec::new();
        let inputs = BoardInputs {
            compass_deg: Some(-90.0),
            ultrasonic_m: [Some(0.5), None, Some(0.0004)],
            electronics_a: 0.8,
            motors_a: 3.25,
            battery_v: 12.3,
            fault: None,
        };
        b.sensor_frame(&inputs, 50, &mut out);
        b.sensor_frame(&inputs, 100, &mut out);
        let f = frames(&out);
        let BoardToHost::Sensors(s) = f[1] else {
            panic!("{f:?}")
        };
        assert_eq!(s.seq, 1);
        assert_eq!(s.board_time_ms, 100);
        assert_eq!(s.compass_cdeg, Some(27_000));
        assert_eq!(s.ultrasonic_mm, [500, 0, 1]);
        assert_eq!(
            (s.electronics_ma, s.motors_ma, s.battery_mv),
            (800, 3250, 12_300)
        );
    }

    #[test]
    fn nmea_is_chunked() {
        let mut b = BoardEmulator::new(&EmulatorOptions::default());
        let mut out = Vec::new();
        let text = vec![b'x'; NMEA_CHUNK_MAX + 10];
        b.nmea(&text, &mut out);
        let f = frames(&out);
        assert!(
            matches!(&f[..], [BoardToHost::Nmea(a), BoardToHost::Nmea(b)] if a.len() == NMEA_CHUNK_MAX && b.len() == 10)
        );
    }

    #[test]
    fn garbling_damages_frames_but_never_adds_delimiters() {
        let mut b = BoardEmulator::new(&EmulatorOptions {
            garble_one_in: 16,
            ..EmulatorOptions::default()
        });
        let mut out = Vec::new();
        for t in 0..20 {
            b.sensor_frame(&BoardInputs::default(), t * 50, &mut out);
        }
        let zeros = out.iter().filter(|&&x| x == 0).count();
        b.garble(&mut out);
        assert_eq!(out.iter().filter(|&&x| x == 0).count(), zeros);
        let results = FrameAccumulator::new().feed_all::<BoardToHost>(&out);
        assert_eq!(results.len(), 20);
        assert!(results.iter().any(Result::is_err));
    }
}
