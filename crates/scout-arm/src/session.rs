//! The host side of the protocol without I/O: bytes in -> events, commands -> messages, and
//! once connected the link's timers (drive repeat, heartbeat, silence, bad-frame warnings).
//!
//! The actor, `probe` and the tests all drive this one core; it owns the frame accumulator,
//! the drive sequence number, the bad-frame log and, after [`HostSession::start`], the
//! [`Timers`](crate::timing) with their deadline ([`HostSession::next_deadline`],
//! [`HostSession::tick`]). Every time is an argument: the session reads no clock.

use crate::ArmError;
use crate::bad_frames::{BadFrameLog, BadFrameWarning};
use crate::convert::{sensors_from_wire, wheel_to_wire};
use crate::timing::{Due, Timers, Timing, WireWheels};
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
    /// The command in force again (a drive frame, counted as one).
    Drive(HostToBoard),
    /// A heartbeat.
    Heartbeat(HostToBoard),
    /// Bad frames to warn about (the actor logs it at WARN).
    Warn(BadFrameWarning),
}

/// The host end of one connection.
#[derive(Debug, Clone)]
pub struct HostSession {
    acc: FrameAccumulator,
    /// The seq of the last `Drive` sent; 0 on a new connection, so the first is 1.
    drive_seq: u32,
    ttl_ms: u16,
    last_sensor_seq: Option<u32>,
    /// When the last valid frame arrived.
    last_frame: Option<Stamp>,
    /// Once connected (see [`HostSession::start`]).
    timers: Option<Timers>,
    bad_frames: BadFrameLog,
}

impl HostSession {
    /// A fresh session whose drive commands ask to be obeyed for `ttl_ms`.
    pub fn new(ttl_ms: u16) -> Self {
        Self {
            acc: FrameAccumulator::new(),
            drive_seq: 0,
            ttl_ms,
            last_sensor_seq: None,
            last_frame: None,
            timers: None,
            bad_frames: BadFrameLog::default(),
        }
    }

    /// Starts the connected phase at `now`, with `latest` (the command in force) as its
    /// first drive frame: returns that frame, to send at once. From here on the timers run.
    pub fn start(&mut self, now: Stamp, timing: Timing, latest: &DriveCommand) -> HostToBoard {
        let wheels = wire_wheels(latest);
        self.timers = Some(Timers::start(now, timing, wheels));
        self.message(wheels)
    }

    /// When [`HostSession::tick`] has something to do; `None` before [`HostSession::start`].
    pub fn next_deadline(&self) -> Option<Stamp> {
        let t = self.timers.as_ref()?.next_deadline(self.last_frame);
        Some(self.bad_frames.due_at().map_or(t, |w| w.min(t)))
    }

    /// The first timer due at `now`, in the order drive repeat, heartbeat, silence, bad-frame
    /// warning (one per call: send or log what it asks, then wait for the next deadline
    /// again). `Err` when no valid frame came for `arm.link_timeout_ms`.
    /// The bad-frame warning due at `now`, if one is: `tick` gives it once the link is up;
    /// the handshake asks for it here, so a board at the wrong baud rate is reported before
    /// the handshake times out.
    pub fn bad_frame_warning(&mut self, now: Stamp) -> Option<BadFrameWarning> {
        self.bad_frames.take(now)
    }

    pub fn tick(&mut self, now: Stamp) -> Result<Option<TimerAction>, ArmError> {
        let Some(t) = self.timers.as_mut() else {
            return Ok(None);
        };
        match t.tick(now, self.last_frame) {
            Some(Due::Repeat) => {
                let latest = t.latest();
                Ok(Some(TimerAction::Drive(self.message(latest))))
            }
            Some(Due::Heartbeat) => Ok(Some(TimerAction::Heartbeat(self.heartbeat()))),
            Some(Due::Silent(after)) => Err(ArmError::Silent { after }),
            None => Ok(self.bad_frames.take(now).map(TimerAction::Warn)),
        }
    }

    /// A drive command at `now`: the message to send at once when its wheel speeds on the
    /// wire differ from the command in force, else `None` (the repeat sends it in time).
    /// Before [`HostSession::start`], always the message.
    pub fn drive(&mut self, now: Stamp, cmd: &DriveCommand) -> Option<HostToBoard> {
        let wheels = wire_wheels(cmd);
        let changed = self.timers.as_mut().is_none_or(|t| t.drive(now, wheels));
        changed.then(|| self.message(wheels))
    }

    /// The heartbeat that opens the handshake (answered by a `Hello`).
    pub fn heartbeat(&self) -> HostToBoard {
        HostToBoard::Heartbeat {
            protocol: PROTOCOL_VERSION,
        }
    }

    /// Puts `log` in place of this session's bad-frame log and returns the old one: the
    /// actor carries it from one connection to the next, so a reconnect does not reset the
    /// warnings' rate limit.
    pub fn replace_bad_frame_log(&mut self, log: BadFrameLog) -> BadFrameLog {
        std::mem::replace(&mut self.bad_frames, log)
    }

    /// The message for wheel speeds: `Stop` when both are 0, else a `Drive` with the next
    /// sequence number and the session's TTL.
    fn message(&mut self, (left_mm_s, right_mm_s): WireWheels) -> HostToBoard {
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
    /// to `events`. Bad frames are counted in `health.bad_frames` (kind = the frame error's
    /// kind), held for the next rate-limited warning ([`TimerAction::Warn`]) and skipped.
    pub fn receive(
        &mut self,
        mut bytes: &[u8],
        now: Stamp,
        health: &mut LinkHealth,
        events: &mut Vec<LinkEvent>,
    ) {
        loop {
            match self.acc.feed::<BoardToHost>(bytes) {
                Feed::Pending => return,
                Feed::Bad { error, rest } => {
                    bytes = rest;
                    let text = error.to_string();
                    tracing::debug!("arm link: frame rejected: {text}");
                    health.frames_bad += 1;
                    health
                        .bad_frames
                        .record(error.error.kind().as_str(), text.clone());
                    self.bad_frames.record(now, text);
                }
                Feed::Frame { msg, rest } => {
                    bytes = rest;
                    health.frames_good += 1;
                    health.last_frame = Some(now);
                    self.last_frame = Some(now);
                    if let Some(e) = self.interpret(msg, now, health) {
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

/// A command's wheel speeds as they go on the wire.
fn wire_wheels(cmd: &DriveCommand) -> WireWheels {
    (wheel_to_wire(cmd.left), wheel_to_wire(cmd.right))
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

    fn moving(left: f64, right: f64) -> DriveCommand {
        let mut cmd = DriveCommand::stop(Stamp::now(), Behaviour::Avoidance);
        cmd.left = MetersPerSecond(left);
        cmd.right = MetersPerSecond(right);
        cmd
    }

    fn forward() -> DriveCommand {
        moving(0.3, 0.3)
    }

    #[test]
    fn stop_commands_become_stop_and_drives_count_up_from_one() {
        let t0 = Stamp::now();
        let mut s = HostSession::new(250);
        let stop = DriveCommand::stop(t0, Behaviour::Idle);
        assert_eq!(s.start(t0, timing(), &stop), HostToBoard::Stop);
        let d = |seq| {
            Some(HostToBoard::Drive(Drive {
                seq,
                left_mm_s: 300,
                right_mm_s: -100,
                ttl_ms: 250,
            }))
        };
        assert_eq!(s.drive(t0, &moving(0.3, -0.1)), d(1));
        // A Stop carries no seq and does not advance it.
        assert_eq!(s.drive(t0, &stop), Some(HostToBoard::Stop));
        assert_eq!(s.drive(t0, &moving(0.3, -0.1)), d(2));
        assert_eq!(
            s.tick(t0 + ms(50)).unwrap(),
            Some(TimerAction::Drive(d(3).unwrap())),
            "repeats count too"
        );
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
        assert_eq!(h.bad_frames.counts.get("cobs"), Some(&1));
        assert!(
            !h.errors.counts.contains_key("cobs"),
            "bad frames are not link errors"
        );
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

    /// Timings of the default `[arm]` with a 50 ms repeat (the board's sensor period, so the
    /// tests can step both on one grid): TTL 250 ms, silent after 500 ms.
    fn timing() -> Timing {
        Timing::of(&scout_types::config::ArmConfig {
            drive_repeat_ms: 50,
            ..Default::default()
        })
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

    /// A session after a handshake whose hello came at `t0`, its first drive frame sent then.
    fn connected(t0: Stamp) -> HostSession {
        let mut s = HostSession::new(250);
        let mut h = LinkHealth::default();
        s.receive(&wire(&hello()), t0, &mut h, &mut Vec::new());
        s.start(t0, timing(), &forward());
        s
    }

    fn ms(n: u64) -> std::time::Duration {
        std::time::Duration::from_millis(n)
    }

    #[test]
    fn timing_takes_the_repeat_from_the_config_within_the_ttl() {
        let t = Timing::of(&scout_types::config::ArmConfig::default());
        assert_eq!((t.ttl_ms, t.repeat, t.link_timeout), (250, ms(80), ms(500)));
        let slow = scout_types::config::ArmConfig {
            drive_repeat_ms: 100,
            ..Default::default()
        };
        assert_eq!(Timing::of(&slow).repeat, ms(100));
        // Outside what validation allows: still below the TTL, and no panic on NaN or
        // infinity.
        let bad = scout_types::config::ArmConfig {
            drive_repeat_ms: 1000,
            drive_ttl_ms: 60,
            connect_timeout_s: f64::NAN,
            backoff_initial_s: 60.0,
            backoff_max_s: f64::INFINITY,
            ..Default::default()
        };
        let t = Timing::of(&bad);
        assert_eq!((t.repeat, t.connect_timeout), (ms(59), ms(2000)));
        assert_eq!((t.backoff_initial, t.backoff_max), (ms(60_000), ms(60_000)));
        let t = Timing::of(&scout_types::config::ArmConfig {
            backoff_initial_s: f64::NEG_INFINITY,
            ..Default::default()
        });
        assert_eq!((t.backoff_initial, t.backoff_max), (ms(200), ms(5000)));
    }

    #[test]
    fn no_deadline_before_start() {
        let mut s = HostSession::new(250);
        assert_eq!(s.next_deadline(), None);
        assert_eq!(s.tick(Stamp::now()).unwrap(), None);
    }

    #[test]
    fn a_steady_command_goes_once_per_repeat_period() {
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
        // Sensor frames do not send anything, nor move the repeat.
        let mut h = LinkHealth::default();
        s.receive(&wire(&sensors(1)), t0 + ms(60), &mut h, &mut Vec::new());
        assert_eq!(s.next_deadline(), Some(t0 + ms(100)));
        // The same command published again is no new command.
        assert_eq!(s.drive(t0 + ms(70), &forward()), None);
        assert_eq!(s.next_deadline(), Some(t0 + ms(100)));
    }

    #[test]
    fn a_changed_command_goes_at_once_and_restarts_the_repeat() {
        let t0 = Stamp::now();
        let mut s = connected(t0);
        let stop = DriveCommand::stop(t0, Behaviour::SafetyStop);
        assert_eq!(s.drive(t0 + ms(30), &stop), Some(HostToBoard::Stop));
        assert_eq!(s.next_deadline(), Some(t0 + ms(80)));
        assert_eq!(
            s.tick(t0 + ms(80)).unwrap(),
            Some(TimerAction::Drive(HostToBoard::Stop)),
            "the command in force is the one repeated"
        );
        // A command that differs only below the wire's resolution is the same command.
        assert_eq!(s.drive(t0 + ms(90), &moving(0.0004, -0.0004)), None);
    }

    #[test]
    fn heartbeats_every_second_each_on_its_own_schedule() {
        let t0 = Stamp::now();
        let mut s = connected(t0);
        let mut h = LinkHealth::default();
        // Keep the link alive with a frame each 50 ms, and send the repeats as they fall due.
        for k in 1..=19u64 {
            let at = t0 + ms(50 * k);
            s.receive(&wire(&sensors(k as u32)), at, &mut h, &mut Vec::new());
            assert!(matches!(s.tick(at).unwrap(), Some(TimerAction::Drive(_))));
            assert_eq!(s.tick(at).unwrap(), None);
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

    /// A frame of `msg` with one bit of its CRC flipped.
    fn bad_crc(msg: &BoardToHost) -> Vec<u8> {
        let mut f = wire(msg);
        let n = f.len();
        f[n - 2] ^= 0x01;
        f
    }

    #[test]
    fn garbage_before_the_hello_is_warned_about_too() {
        // A board at the wrong baud rate never says hello: the handshake asks for the
        // warning, since `tick` has no timers yet.
        let t0 = Stamp::now();
        let mut s = HostSession::new(250);
        let mut h = LinkHealth::default();
        assert_eq!(s.tick(t0).unwrap(), None);
        s.receive(&bad_crc(&sensors(0)), t0, &mut h, &mut Vec::new());
        assert_eq!(h.frames_bad, 1);
        let w = s
            .bad_frame_warning(t0)
            .expect("the first bad frame is warned about at once");
        assert_eq!((w.count, w.since), (1, None));
        assert!(s.bad_frame_warning(t0 + ms(100)).is_none(), "rate-limited");
    }

    #[test]
    fn bad_frames_are_counted_by_kind_and_warned_about_at_most_every_10_s() {
        let t0 = Stamp::now();
        let mut s = connected(t0);
        let mut h = LinkHealth::default();
        let mut warnings = Vec::new();
        // A board sending one good and one damaged frame (CRC, then COBS) every 50 ms for 25 s.
        for k in 1..=500u64 {
            let at = t0 + ms(50 * k);
            let mut bytes = wire(&sensors(k as u32));
            bytes.extend(if k % 2 == 0 {
                bad_crc(&sensors(0))
            } else {
                vec![0x05, 0x01, 0x00] // a code byte pointing past the end
            });
            s.receive(&bytes, at, &mut h, &mut Vec::new());
            while s.next_deadline().is_some_and(|d| d <= at) {
                if let Some(TimerAction::Warn(w)) = s.tick(at).unwrap() {
                    warnings.push((at, w));
                }
            }
        }
        assert_eq!(h.frames_bad, 500);
        assert_eq!(
            (
                h.bad_frames.counts.get("crc"),
                h.bad_frames.counts.get("cobs")
            ),
            (Some(&250), Some(&250))
        );
        assert!(
            h.bad_frames
                .last_message
                .as_deref()
                .unwrap()
                .contains("CRC mismatch"),
            "{h:?}"
        );
        // The first at once, then one per 10 s with the count since the last.
        let at: Vec<_> = warnings.iter().map(|(t, w)| (*t - t0, w.count)).collect();
        assert_eq!(at, vec![(ms(50), 1), (ms(10_050), 200), (ms(20_050), 200)]);
        assert!(warnings[1].1.to_string().contains("in the last 10 s"));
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
            proptest::prop_assert_eq!(h.frames_bad, h.bad_frames.total());
            proptest::prop_assert!(h.bad_frames.counts.keys()
                .all(|k| ["too-long", "cobs", "too-short", "crc", "decode", "trailing-bytes"].contains(&k.as_str())));
        }
    }
}
