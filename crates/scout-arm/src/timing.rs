//! The timers of a connected link, without a clock: the drive repeat that keeps the board's
//! watchdog fed, the heartbeat, and the silence limit.
//!
//! [`HostSession`](crate::HostSession) owns them once the handshake is done; every
//! time goes in as an argument, and the actor waits on
//! [`HostSession::next_deadline`](crate::HostSession::next_deadline) with
//! [`scout_types::timer::sleep_until`].

use scout_link::DRIVE_REPEAT_MS;
use scout_types::config::ArmConfig;
use scout_types::{DriveCommand, Stamp};
use std::time::Duration;

/// Heartbeats once connected (each answered by a `Hello`: detects a reflashed board).
pub const HEARTBEAT: Duration = Duration::from_secs(1);

/// A read from the board is answered with a repeat of the latest command when the last drive
/// frame went out at least this long ago (so a command that just went is not sent twice).
pub const REPEAT_ANSWER_AFTER: Duration = Duration::from_millis(10);

/// The timings of one connection, from `[arm]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    /// For the connect and for the handshake.
    pub connect_timeout: Duration,
    /// How long the board obeys one drive command.
    pub ttl_ms: u16,
    /// The drive repeat while the board is silent.
    pub repeat: Duration,
    /// The repeat's fallback while the board's sensor frames come: half the TTL, never sooner
    /// than the repeat.
    pub talking_repeat: Duration,
    /// No valid frame for this long: the link is lost.
    pub link_timeout: Duration,
}

impl Timing {
    /// The timings of `[arm]`, within what keeps the board's watchdog fed.
    pub fn of(c: &ArmConfig) -> Self {
        let ttl_ms = c.drive_ttl_ms.clamp(1, u32::from(u16::MAX));
        // Repeat at least every 50 ms and at least twice per TTL, whatever the config says.
        let repeat_ms = c
            .drive_repeat_ms
            .min(DRIVE_REPEAT_MS)
            .min(ttl_ms / 2)
            .max(5);
        Self {
            connect_timeout: Duration::from_secs_f64(c.connect_timeout_s.clamp(0.01, 3600.0)),
            ttl_ms: ttl_ms as u16,
            repeat: Duration::from_millis(u64::from(repeat_ms)),
            talking_repeat: Duration::from_millis(u64::from((ttl_ms / 2).max(repeat_ms))),
            link_timeout: Duration::from_millis(u64::from(c.link_timeout_ms.max(10))),
        }
    }
}

/// What a due timer asks the actor to send, or that the link is lost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Due {
    /// Repeat the latest drive command.
    Repeat,
    /// Send a heartbeat.
    Heartbeat,
    /// No valid frame for this long: the link is lost.
    Silent(Duration),
}

/// The state of the three timers of one connection.
///
/// The repeat is the fallback for a board that does not talk. While its sensor frames come
/// (every 50 ms, as often as the repeat), each read is answered with the latest command
/// ([`Timers::answer`]) and the repeat waits until half the TTL: a timer on the repeat period
/// would race the next frame and win whenever it is a little late. Half the TTL between drive
/// frames still feeds the board's watchdog twice.
#[derive(Debug, Clone)]
pub(crate) struct Timers {
    timing: Timing,
    /// The command in force, repeated.
    latest: DriveCommand,
    /// When the last drive frame went out.
    last_sent: Stamp,
    next_heartbeat: Stamp,
    /// The time of the latest event the session saw: whether the board counts as talking is
    /// judged then, and holds until the next event.
    now: Stamp,
}

impl Timers {
    /// Timers for a link whose first drive frame (`latest`) went out at `now`.
    pub(crate) fn start(now: Stamp, timing: Timing, latest: DriveCommand) -> Self {
        Self {
            timing,
            latest,
            last_sent: now,
            next_heartbeat: now + HEARTBEAT,
            now,
        }
    }

    /// The one deadline to wait for: the earliest of the three timers. `last_frame`: the last
    /// valid frame; `last_sensor_frame`: the last sensor frame of the vetted board.
    pub(crate) fn next_deadline(
        &self,
        last_frame: Option<Stamp>,
        last_sensor_frame: Option<Stamp>,
    ) -> Stamp {
        self.repeat_at(last_sensor_frame)
            .min(self.next_heartbeat)
            .min(self.silent_at(last_frame))
    }

    /// The first due timer at `now`, in the order repeat, heartbeat, silence; one per call,
    /// and the caller sends what it asks before it calls again.
    pub(crate) fn tick(
        &mut self,
        now: Stamp,
        last_frame: Option<Stamp>,
        last_sensor_frame: Option<Stamp>,
    ) -> Option<Due> {
        let due = if self.repeat_at(last_sensor_frame) <= now {
            self.last_sent = now;
            Some(Due::Repeat)
        } else if self.next_heartbeat <= now {
            // Missed beats are sent one after the other, each on its own schedule.
            self.next_heartbeat += HEARTBEAT;
            Some(Due::Heartbeat)
        } else if self.silent_at(last_frame) <= now {
            Some(Due::Silent(self.timing.link_timeout))
        } else {
            None
        };
        self.now = now;
        due
    }

    /// A new command at `now`: it goes out at once.
    pub(crate) fn drive(&mut self, now: Stamp, cmd: DriveCommand) {
        self.latest = cmd;
        self.last_sent = now;
        self.now = now;
    }

    /// After a read at `now`: whether to answer with a repeat (the repeat rides on this
    /// wake-up instead of a timer wake-up of its own).
    pub(crate) fn answer(&mut self, now: Stamp) -> bool {
        self.now = now;
        if now.saturating_duration_since(self.last_sent) >= REPEAT_ANSWER_AFTER {
            self.last_sent = now;
            true
        } else {
            false
        }
    }

    /// The command in force.
    pub(crate) fn latest(&self) -> &DriveCommand {
        &self.latest
    }

    /// Bytes arrived at `now`.
    pub(crate) fn saw(&mut self, now: Stamp) {
        self.now = now;
    }

    fn repeat_at(&self, last_sensor_frame: Option<Stamp>) -> Stamp {
        let r = self.timing.repeat;
        let talking =
            last_sensor_frame.is_some_and(|f| self.now.saturating_duration_since(f) < r + r / 2);
        self.last_sent
            + if talking {
                self.timing.talking_repeat
            } else {
                r
            }
    }

    fn silent_at(&self, last_frame: Option<Stamp>) -> Stamp {
        // After the handshake there is always a last frame (the hello).
        last_frame.unwrap_or(self.now) + self.timing.link_timeout
    }
}
