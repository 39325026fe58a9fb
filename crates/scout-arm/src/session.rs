//! The host side of the protocol without I/O: bytes in -> events, commands -> messages.
//!
//! The actor, `probe` and the tests all drive this one core; it owns the frame accumulator,
//! the handshake verdict, the drive sequence number and the health counters.

use crate::convert::{sensors_from_wire, wheel_to_wire};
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

/// The host end of one connection.
#[derive(Debug, Clone)]
pub struct HostSession {
    acc: FrameAccumulator,
    drive_seq: u32,
    ttl_ms: u16,
    last_sensor_seq: Option<u32>,
}

impl HostSession {
    /// A fresh session whose drive commands ask to be obeyed for `ttl_ms`.
    pub fn new(ttl_ms: u16) -> Self {
        Self {
            acc: FrameAccumulator::new(),
            drive_seq: 0,
            ttl_ms,
            last_sensor_seq: None,
        }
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
