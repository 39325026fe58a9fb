//! The host side of the protocol without I/O: bytes in -> events, commands -> messages, and
//! once connected the link's timers (drive repeat, heartbeat, silence).
//!
//! The actor, `probe` and the tests all drive this one core; it owns the frame accumulator,
//! the handshake verdict, the drive sequence number, the health counters and, after
//! [`HostSession::start`], the [`Timers`](crate::timing) with their deadline
//! ([`HostSession::next_deadline`], [`HostSession::tick`]). Every time is an argument: the
//! session reads no clock.

use crate::ArmError;
use crate::convert::{sensors_from_wire, wheel_to_wire};
use crate::timing::{Due, Timers, Timing};
use scout_link::{
    BoardToHost, Drive, Fault, Feed, FirmwareVersion, FrameAccumulator, Hello, HostToBoard,
    PROTOCOL_VERSION, is_compatible,
};
use scout_types::health::LinkHealth;
use scout_types::{DriveCommand, Sensors, Stamp};
use std::fmt;

/// Who is on the other end, from its [`Hello`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardIdentity {
    pub protocol: u16,
    pub firmware: FirmwareVersion,
}

impl From<Hello> for BoardIdentity {
    fn from(h: Hello) -> Self {
        Self {
            protocol: h.protocol,
            firmware: h.firmware,
        }
    }
}

impl fmt::Display for BoardIdentity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "ARM board firmware {} (protocol {})",
            self.firmware, self.protocol
        )
    }
}

/// What one batch of received bytes meant.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent {
    /// The board introduced itself and speaks our protocol.
    Hello(BoardIdentity),
    /// The board introduced itself with a protocol we cannot speak.
    Incompatible(BoardIdentity),
    /// A sensor frame, in SI, stamped with the receive time.
    Sensors(Sensors),
    /// Raw NMEA bytes from the board's GPS receiver.
    Nmea(Vec<u8>),
    /// A fault the board reported.
    Fault(Fault),
}

/// What the actor has to send or conclude when a timer is due (see [`HostSession::tick`]).
#[derive(Debug, Clone, PartialEq)]
pub enum TimerAction {
    /// The latest command again (a drive frame, counted as one).
    Drive(HostToBoard),
    /// A heartbeat.
    Heartbeat(HostToBoard),
}

/// The host end of one connection.
#[derive(Debug, Clone)]
pub struct HostSession {
    acc: FrameAccumulator,
    drive_seq: u32,
    ttl_ms: u16,
    last_sensor_seq: Option<u32>,
    /// The board said hello in our protocol.
    vetted: bool,
    /// When the last valid frame arrived.
    last_frame: Option<Stamp>,
    /// When the vetted board's last sensor frame arrived (while they come, the drive repeat
    /// rides on the answers to them).
    last_sensor_frame: Option<Stamp>,
    /// Once connected (see [`HostSession::start`]).
    timers: Option<Timers>,
}

impl HostSession {
    /// A fresh session whose drive commands ask to be obeyed for `ttl_ms`.
    pub fn new(ttl_ms: u16) -> Self {
        Self {
            acc: FrameAccumulator::new(),
            drive_seq: 0,
            ttl_ms,
            last_sensor_seq: None,
            vetted: false,
            last_frame: None,
            last_sensor_frame: None,
            timers: None,
        }
    }

    /// Starts the timers of a connected link: the first drive frame (for `latest`, from
    /// [`HostSession::command`]) went out at `now`. `last_sensor_frame`: the board's last
    /// sensor frame on an earlier connection, if any; a board that streamed a moment ago
    /// counts as talking until this connection's frames tell otherwise.
    pub fn start(
        &mut self,
        now: Stamp,
        timing: Timing,
        latest: DriveCommand,
        last_sensor_frame: Option<Stamp>,
    ) {
        self.last_sensor_frame = self.last_sensor_frame.or(last_sensor_frame);
        self.timers = Some(Timers::start(now, timing, latest));
    }

    /// When the vetted board's last sensor frame arrived.
    pub fn last_sensor_frame(&self) -> Option<Stamp> {
        self.last_sensor_frame
    }

    /// When [`HostSession::tick`] has something to do; `None` before [`HostSession::start`].
    pub fn next_deadline(&self) -> Option<Stamp> {
        let t = self.timers.as_ref()?;
        Some(t.next_deadline(self.last_frame, self.last_sensor_frame))
    }

    /// The first timer due at `now`, in the order drive repeat, heartbeat, silence (one per
    /// call: send what it asks, then wait for the next deadline again). `Err` when no valid
    /// frame came for `arm.link_timeout_ms`.
    pub fn tick(&mut self, now: Stamp) -> Result<Option<TimerAction>, ArmError> {
        let Some(t) = self.timers.as_mut() else {
            return Ok(None);
        };
        match t.tick(now, self.last_frame, self.last_sensor_frame) {
            None => Ok(None),
            Some(Due::Repeat) => {
                let latest = *t.latest();
                Ok(Some(TimerAction::Drive(self.command(&latest))))
            }
            Some(Due::Heartbeat) => Ok(Some(TimerAction::Heartbeat(self.heartbeat()))),
            Some(Due::Silent(after)) => Err(ArmError::Silent { after }),
        }
    }

    /// A new drive command at `now`: the message to send at once; it is repeated from now on.
    pub fn drive(&mut self, now: Stamp, cmd: DriveCommand) -> HostToBoard {
        if let Some(t) = self.timers.as_mut() {
            t.drive(now, cmd);
        }
        self.command(&cmd)
    }

    /// After a read at `now` (whatever it held): the latest command once more, unless a drive
    /// frame went out within the last 10 ms. While the board streams, this is the repeat.
    pub fn answer(&mut self, now: Stamp) -> Option<HostToBoard> {
        let t = self.timers.as_mut()?;
        if !t.answer(now) {
            return None;
        }
        let latest = *t.latest();
        Some(self.command(&latest))
    }

    /// The heartbeat that opens the handshake (answered by a `Hello`).
    pub fn heartbeat(&self) -> HostToBoard {
        HostToBoard::Heartbeat {
            protocol: PROTOCOL_VERSION,
        }
    }

    /// The message for a drive command: `Stop` for a command that stops the wheels, else a
    /// `Drive` with the next sequence number and the session's TTL.
    pub fn command(&mut self, cmd: &DriveCommand) -> HostToBoard {
        let left_mm_s = wheel_to_wire(cmd.left);
        let right_mm_s = wheel_to_wire(cmd.right);
        if left_mm_s == 0 && right_mm_s == 0 {
            return HostToBoard::Stop;
        }
        self.drive_seq = self.drive_seq.wrapping_add(1);
        HostToBoard::Drive(Drive {
            seq: self.drive_seq,
            left_mm_s,
            right_mm_s,
            ttl_ms: self.ttl_ms,
        })
    }

    /// Decodes `bytes` received at `now`, counting into `health`, and appends what they meant
    /// to `events`. Bad frames are counted (kind = the frame error's kind) and skipped.
    pub fn receive(
        &mut self,
        mut bytes: &[u8],
        now: Stamp,
        health: &mut LinkHealth,
        events: &mut Vec<LinkEvent>,
    ) {
        if let Some(t) = self.timers.as_mut() {
            t.saw(now);
        }
        // Sensor frames tell that the board is talking from its hello on, except after a hello
        // in another protocol in the same read (the actor stops reading the batch there).
        let mut refused = false;
        loop {
            match self.acc.feed::<BoardToHost>(bytes) {
                Feed::Pending => return,
                Feed::Bad { error, rest } => {
                    bytes = rest;
                    health.frames_bad += 1;
                    tracing::debug!(%error, "arm link: frame rejected");
                    health
                        .errors
                        .record(error.error.kind().as_str(), error.to_string());
                }
                Feed::Frame { msg, rest } => {
                    bytes = rest;
                    health.frames_good += 1;
                    health.last_frame = Some(now);
                    self.last_frame = Some(now);
                    if let Some(e) = self.interpret(msg, now, health) {
                        match e {
                            LinkEvent::Hello(_) => self.vetted = true,
                            LinkEvent::Incompatible(_) => refused = true,
                            LinkEvent::Sensors(_) if self.vetted && !refused => {
                                self.last_sensor_frame = Some(now);
                            }
                            _ => {}
                        }
                        events.push(e);
                    }
                }
            }
        }
    }

    fn interpret(
        &mut self,
        msg: BoardToHost,
        now: Stamp,
        health: &mut LinkHealth,
    ) -> Option<LinkEvent> {
        Some(match msg {
            BoardToHost::Hello(h) if is_compatible(h.protocol) => LinkEvent::Hello(h.into()),
            BoardToHost::Hello(h) => LinkEvent::Incompatible(h.into()),
            BoardToHost::Sensors(f) => {
                if let Some(prev) = self.last_sensor_seq {
                    let step = f.seq.wrapping_sub(prev);
                    if step != 1 {
                        // A step "backwards" (in wrapping terms) is a restarted board, not
                        // four billion lost frames.
                        let (kind, msg) = if step == 0 || step > u32::MAX / 2 {
                            (
                                "board-restart",
                                format!(
                                    "sensor seq went from {prev} to {}: board restarted",
                                    f.seq
                                ),
                            )
                        } else {
                            (
                                "sensor-gap",
                                format!(
                                    "sensor seq jumped from {prev} to {} ({} frames lost)",
                                    f.seq,
                                    step - 1
                                ),
                            )
                        };
                        health.errors.record(kind, msg);
                    }
                }
                self.last_sensor_seq = Some(f.seq);
                if f.compass_cdeg.is_some_and(|c| c >= 36_000) {
                    health.errors.record(
                        "compass-range",
                        format!(
                            "sensor frame {}: compass {} cdeg outside 0..36000",
                            f.seq,
                            f.compass_cdeg.unwrap_or_default()
                        ),
                    );
                }
                LinkEvent::Sensors(sensors_from_wire(&f, now))
            }
            BoardToHost::Nmea(bytes) => LinkEvent::Nmea(bytes.to_vec()),
            BoardToHost::Fault(fault) => {
                health
                    .errors
                    .record("board-fault", format!("board reports {fault:?}"));
                LinkEvent::Fault(fault)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scout_link::{MAX_FRAME_LEN, SensorFrame, encode};
    use scout_types::{Behaviour, MetersPerSecond};

    fn wire(msg: &BoardToHost) -> Vec<u8> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        encode(msg, &mut buf).unwrap().to_vec()
    }

    #[test]
    fn stop_commands_become_stop_and_drives_count_up() {
        let mut s = HostSession::new(250);
        let now = Stamp::now();
        assert_eq!(
            s.command(&DriveCommand::stop(now, Behaviour::Idle)),
            HostToBoard::Stop
        );
        let mut cmd = DriveCommand::stop(now, Behaviour::Avoidance);
        cmd.left = MetersPerSecond(0.3);
        cmd.right = MetersPerSecond(-0.1);
        let d = |seq| {
            HostToBoard::Drive(Drive {
                seq,
                left_mm_s: 300,
                right_mm_s: -100,
                ttl_ms: 250,
            })
        };
        assert_eq!(s.command(&cmd), d(1));
        assert_eq!(s.command(&cmd), d(2));
    }

    #[test]
    fn frames_become_events_and_counts() {
        let mut s = HostSession::new(250);
        let mut h = LinkHealth::default();
        let mut ev = Vec::new();
        let now = Stamp::now();
        let hello = |p| {
            BoardToHost::Hello(Hello {
                protocol: p,
                firmware: FirmwareVersion {
                    major: 2,
                    minor: 0,
                    patch: 1,
                },
            })
        };
        let frame = |seq| {
            BoardToHost::Sensors(SensorFrame {
                seq,
                battery_mv: 12_000,
                ..Default::default()
            })
        };
        let mut bytes = wire(&hello(PROTOCOL_VERSION));
        bytes.extend(wire(&frame(1)));
        bytes.extend([0x13, 0x37, 0x00]);
        bytes.extend(wire(&frame(4)));
        bytes.extend(wire(&hello(PROTOCOL_VERSION + 1)));
        s.receive(&bytes, now, &mut h, &mut ev);
        assert_eq!(ev.len(), 4);
        assert!(matches!(ev[0], LinkEvent::Hello(id) if id.firmware.major == 2));
        assert!(matches!(&ev[2], LinkEvent::Sensors(x) if x.seq == 4 && x.battery.0 == 12.0));
        assert!(
            matches!(ev[3], LinkEvent::Incompatible(id) if id.protocol == PROTOCOL_VERSION + 1)
        );
        assert_eq!((h.frames_good, h.frames_bad), (4, 1));
        assert_eq!(h.errors.counts.get("cobs"), Some(&1));
        assert_eq!(h.errors.counts.get("sensor-gap"), Some(&1));
        assert_eq!(h.last_frame, Some(now));
        let mut again = Vec::new();
        s.receive(&wire(&frame(0)), now, &mut h, &mut again);
        s.receive(&wire(&frame(u32::MAX)), now, &mut h, &mut again);
        s.receive(&wire(&frame(0)), now, &mut h, &mut again);
        assert_eq!(h.errors.counts.get("board-restart"), Some(&2), "{h:?}");
        assert_eq!(
            h.errors.counts.get("sensor-gap"),
            Some(&1),
            "wrapping is no gap"
        );
    }

    /// Timings of the default `[arm]`: repeat 50 ms, half the TTL 125 ms, silent after 500 ms.
    fn timing() -> Timing {
        Timing::of(&scout_types::config::ArmConfig::default())
    }

    fn hello() -> BoardToHost {
        BoardToHost::Hello(Hello {
            protocol: PROTOCOL_VERSION,
            firmware: FirmwareVersion {
                major: 2,
                minor: 0,
                patch: 1,
            },
        })
    }

    fn sensors(seq: u32) -> BoardToHost {
        BoardToHost::Sensors(scout_link::SensorFrame {
            seq,
            ..Default::default()
        })
    }

    fn forward() -> DriveCommand {
        let mut cmd = DriveCommand::stop(Stamp::now(), Behaviour::Avoidance);
        cmd.left = MetersPerSecond(0.3);
        cmd.right = MetersPerSecond(0.3);
        cmd
    }

    /// A session after a handshake whose hello came at `t0`, its first drive frame sent then.
    fn connected(t0: Stamp) -> HostSession {
        let mut s = HostSession::new(250);
        let mut h = LinkHealth::default();
        s.receive(&wire(&hello()), t0, &mut h, &mut Vec::new());
        let first = forward();
        s.command(&first);
        s.start(t0, timing(), first, None);
        s
    }

    fn ms(n: u64) -> std::time::Duration {
        std::time::Duration::from_millis(n)
    }

    #[test]
    fn timing_keeps_the_watchdog_fed_whatever_the_config_says() {
        let t = timing();
        assert_eq!(
            (t.ttl_ms, t.repeat, t.talking_repeat),
            (250, ms(50), ms(125))
        );
        assert_eq!(t.link_timeout, ms(500));
        let slow = scout_types::config::ArmConfig {
            drive_repeat_ms: 1000,
            drive_ttl_ms: 60,
            ..Default::default()
        };
        let t = Timing::of(&slow);
        assert_eq!((t.repeat, t.talking_repeat), (ms(30), ms(30)));
    }

    #[test]
    fn no_deadline_before_start() {
        let mut s = HostSession::new(250);
        assert_eq!(s.next_deadline(), None);
        assert_eq!(s.tick(Stamp::now()).unwrap(), None);
        assert_eq!(s.answer(Stamp::now()), None);
    }

    #[test]
    fn a_silent_board_gets_the_repeat_on_the_repeat_period() {
        let t0 = Stamp::now();
        let mut s = connected(t0);
        assert_eq!(s.next_deadline(), Some(t0 + ms(50)));
        // Not due yet: nothing, and the deadline stays.
        assert_eq!(s.tick(t0 + ms(49)).unwrap(), None);
        assert_eq!(s.next_deadline(), Some(t0 + ms(50)));
        let Some(TimerAction::Drive(HostToBoard::Drive(d))) = s.tick(t0 + ms(50)).unwrap() else {
            panic!("a repeat is due");
        };
        assert_eq!((d.seq, d.left_mm_s, d.ttl_ms), (2, 300, 250));
        assert_eq!(s.next_deadline(), Some(t0 + ms(100)));
    }

    #[test]
    fn a_new_command_goes_at_once_and_restarts_the_repeat() {
        let t0 = Stamp::now();
        let mut s = connected(t0);
        let stop = DriveCommand::stop(t0, Behaviour::SafetyStop);
        assert_eq!(s.drive(t0 + ms(30), stop), HostToBoard::Stop);
        assert_eq!(s.next_deadline(), Some(t0 + ms(80)));
        assert_eq!(
            s.tick(t0 + ms(80)).unwrap(),
            Some(TimerAction::Drive(HostToBoard::Stop)),
            "the latest command is the one repeated"
        );
    }

    #[test]
    fn while_the_board_streams_the_repeat_rides_on_the_answers() {
        let t0 = Stamp::now();
        let mut s = connected(t0);
        let mut h = LinkHealth::default();
        let mut seq = 0;
        for k in 1..=4u64 {
            let at = t0 + ms(50 * k);
            seq += 1;
            s.receive(&wire(&sensors(seq)), at, &mut h, &mut Vec::new());
            assert!(
                matches!(s.answer(at), Some(HostToBoard::Drive(_))),
                "frame {k} is answered"
            );
            // The timer waits half the TTL: it must not race the next frame.
            assert_eq!(s.next_deadline(), Some(at + ms(125)));
        }
        // A read right after a drive frame is not answered twice.
        let at = t0 + ms(205);
        s.receive(&[], at, &mut h, &mut Vec::new());
        assert_eq!(s.answer(at), None);
        // The board falls silent: 1.5 repeats after its last frame it no longer counts as
        // talking, but only an event makes the session look again.
        let later = t0 + ms(200 + 75);
        assert_eq!(s.tick(later).unwrap(), None);
        assert_eq!(s.next_deadline(), Some(t0 + ms(250)));
    }

    #[test]
    fn sensor_frames_before_the_hello_do_not_count_as_talking() {
        let t0 = Stamp::now();
        let mut s = HostSession::new(250);
        let mut h = LinkHealth::default();
        let mut bytes = wire(&sensors(1));
        bytes.extend(wire(&hello()));
        s.receive(&bytes, t0, &mut h, &mut Vec::new());
        assert_eq!(s.last_sensor_frame(), None);
        s.receive(&wire(&sensors(2)), t0 + ms(1), &mut h, &mut Vec::new());
        assert_eq!(s.last_sensor_frame(), Some(t0 + ms(1)));
        // After a hello in another protocol, the rest of that read does not count either.
        let mut other = hello();
        if let BoardToHost::Hello(ref mut x) = other {
            x.protocol = PROTOCOL_VERSION + 1;
        }
        let mut bytes = wire(&other);
        bytes.extend(wire(&sensors(3)));
        s.receive(&bytes, t0 + ms(2), &mut h, &mut Vec::new());
        assert_eq!(s.last_sensor_frame(), Some(t0 + ms(1)));
    }

    #[test]
    fn a_board_that_streamed_on_the_last_connection_still_counts_as_talking() {
        let t0 = Stamp::now();
        let mut s = HostSession::new(250);
        s.receive(
            &wire(&hello()),
            t0,
            &mut LinkHealth::default(),
            &mut Vec::new(),
        );
        s.start(t0, timing(), forward(), Some(t0 - ms(20)));
        assert_eq!(s.next_deadline(), Some(t0 + ms(125)));
    }

    #[test]
    fn heartbeats_every_second_each_on_its_own_schedule() {
        let t0 = Stamp::now();
        let mut s = connected(t0);
        let mut h = LinkHealth::default();
        // Keep the link alive and the repeat out of the way with a frame each 50 ms.
        for k in 1..=19u64 {
            s.receive(
                &wire(&sensors(k as u32)),
                t0 + ms(50 * k),
                &mut h,
                &mut Vec::new(),
            );
            s.answer(t0 + ms(50 * k));
        }
        assert_eq!(s.next_deadline(), Some(t0 + ms(1000)));
        // Late by more than a beat: both missed beats go, one per call, then the schedule.
        let late = t0 + ms(2010);
        assert!(matches!(s.tick(late).unwrap(), Some(TimerAction::Drive(_))));
        assert!(matches!(
            s.tick(late).unwrap(),
            Some(TimerAction::Heartbeat(HostToBoard::Heartbeat { .. }))
        ));
        assert!(matches!(
            s.tick(late).unwrap(),
            Some(TimerAction::Heartbeat(_))
        ));
        // The last frame came at 950 ms: the link counts as lost 500 ms later.
        let e = s.tick(late).unwrap_err();
        assert!(
            matches!(e, ArmError::Silent { after } if after == ms(500)),
            "{e}"
        );
    }

    #[test]
    fn silent_for_the_link_timeout_is_an_error() {
        let t0 = Stamp::now();
        let mut s = connected(t0);
        let mut h = LinkHealth::default();
        // Bytes that are no frame do not count as a sign of life.
        s.receive(&[0x13, 0x37, 0x00], t0 + ms(400), &mut h, &mut Vec::new());
        for k in 1..=9u64 {
            assert!(matches!(
                s.tick(t0 + ms(50 * k)).unwrap(),
                Some(TimerAction::Drive(_))
            ));
        }
        // At 500 ms the repeat (due first) goes, then the silence is reported.
        assert!(matches!(
            s.tick(t0 + ms(500)).unwrap(),
            Some(TimerAction::Drive(_))
        ));
        assert!(s.tick(t0 + ms(500)).is_err());
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_bytes_are_counted_never_panic(
            chunks in proptest::collection::vec(proptest::collection::vec(proptest::prelude::any::<u8>(), 0..300), 0..8)
        ) {
            let mut s = HostSession::new(250);
            let mut h = LinkHealth::default();
            let mut ev = Vec::new();
            for c in &chunks {
                s.receive(c, Stamp::now(), &mut h, &mut ev);
            }
            let delimiters = chunks.iter().flatten().filter(|&&b| b == 0).count() as u64;
            proptest::prop_assert!(h.frames_good + h.frames_bad <= delimiters);
            proptest::prop_assert_eq!(h.frames_bad, h.errors.counts.iter()
                .filter(|(k, _)| ["too-long", "cobs", "too-short", "crc", "decode", "trailing-bytes"].contains(&k.as_str()))
                .map(|(_, n)| *n).sum::<u64>());
        }
    }
}
