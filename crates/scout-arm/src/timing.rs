//! The timers of a connected link, without a clock: the drive repeat that keeps the board's
//! watchdog fed, the heartbeat, and the silence limit.
//!
//! [`HostSession`](crate::HostSession) owns them once the handshake is done; every
//! time goes in as an argument, and the actor waits on
//! [`HostSession::next_deadline`](crate::HostSession::next_deadline) with
//! [`scout_types::timer::sleep_until`].
//!
//! **The drive rule:** a command goes out at once when its wheel speeds on the wire differ
//! from the command in force, and the command in force goes out again each time
//! [`Timing::repeat`] has passed since the last drive frame. Nothing else sends one: not the
//! board's sensor frames, not a command the arbiter publishes again unchanged. So a steady
//! command is one frame per repeat period, whether the board talks or not, and never two
//! alike within a period.

use scout_types::Stamp;
use scout_types::config::ArmConfig;
use std::time::Duration;

/// Heartbeats during the handshake, until the board's `Hello`: a board that is up answers
/// within a quarter of a second.
pub const HANDSHAKE_HEARTBEAT: Duration = Duration::from_millis(250);

/// Heartbeats once connected, counted from the start of the connected phase (each answered
/// by a `Hello`: detects a reflashed board).
pub const HEARTBEAT: Duration = Duration::from_secs(1);

/// The timings of one connection, from `[arm]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    /// For the connect and for the handshake.
    pub connect_timeout: Duration,
    /// How long the board obeys one drive command.
    pub ttl_ms: u16,
    /// The drive repeat: the command in force goes out again this long after the last drive
    /// frame.
    pub repeat: Duration,
    /// No valid frame for this long: the link is lost.
    pub link_timeout: Duration,
    /// The first reconnect delay, doubling up to `backoff_max`.
    pub backoff_initial: Duration,
    pub backoff_max: Duration,
}

impl Timing {
    /// The timings of `[arm]`. Validation keeps every value in its range and the repeat below
    /// the TTL; the same bounds hold here for a config that skipped it, so no value can stall
    /// or panic the link.
    pub fn of(c: &ArmConfig) -> Self {
        let ttl_ms = c.drive_ttl_ms.clamp(2, u32::from(u16::MAX));
        let repeat_ms = c.drive_repeat_ms.clamp(1, ttl_ms - 1);
        let d = ArmConfig::default();
        let backoff_initial = seconds(c.backoff_initial_s, d.backoff_initial_s);
        Self {
            connect_timeout: seconds(c.connect_timeout_s, d.connect_timeout_s),
            ttl_ms: ttl_ms as u16,
            repeat: Duration::from_millis(u64::from(repeat_ms)),
            link_timeout: Duration::from_millis(u64::from(c.link_timeout_ms.max(10))),
            backoff_initial,
            backoff_max: seconds(c.backoff_max_s, d.backoff_max_s).max(backoff_initial),
        }
    }
}

/// `s` seconds within 1 ms and 1 h, or `default` when `s` is not a number or infinite.
fn seconds(s: f64, default: f64) -> Duration {
    let s = if s.is_finite() { s } else { default };
    Duration::from_secs_f64(s.clamp(0.001, 3600.0))
}

/// What a due timer asks the actor to send, or that the link is lost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Due {
    /// Repeat the command in force.
    Repeat,
    /// Send a heartbeat.
    Heartbeat,
    /// No valid frame for this long: the link is lost.
    Silent(Duration),
}

/// Wheel speeds as they go on the wire, mm/s; both 0 is a `Stop`.
pub(crate) type WireWheels = (i16, i16);

/// The state of the three timers of one connection.
#[derive(Debug, Clone)]
pub(crate) struct Timers {
    timing: Timing,
    /// The command in force, repeated.
    latest: WireWheels,
    /// When the last drive frame went out.
    last_sent: Stamp,
    next_heartbeat: Stamp,
    /// When the connected phase began (the silence limit counts from here until a frame).
    started: Stamp,
}

impl Timers {
    /// Timers for a link whose first drive frame (`latest`) went out at `now`.
    pub(crate) fn start(now: Stamp, timing: Timing, latest: WireWheels) -> Self {
        Self {
            timing,
            latest,
            last_sent: now,
            next_heartbeat: now + HEARTBEAT,
            started: now,
        }
    }

    /// The one deadline to wait for: the earliest of the three timers. `last_frame`: when the
    /// last valid frame arrived.
    pub(crate) fn next_deadline(&self, last_frame: Option<Stamp>) -> Stamp {
        self.repeat_at()
            .min(self.next_heartbeat)
            .min(self.silent_at(last_frame))
    }

    /// The first due timer at `now`, in the order repeat, heartbeat, silence; one per call,
    /// and the caller sends what it asks before it calls again.
    pub(crate) fn tick(&mut self, now: Stamp, last_frame: Option<Stamp>) -> Option<Due> {
        if self.repeat_at() <= now {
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
        }
    }

    /// A command at `now`: whether it goes out at once (its wheel speeds differ from the
    /// command in force; the repeat then counts from now).
    pub(crate) fn drive(&mut self, now: Stamp, wheels: WireWheels) -> bool {
        if wheels == self.latest {
            return false;
        }
        self.latest = wheels;
        self.last_sent = now;
        true
    }

    /// The command in force.
    pub(crate) fn latest(&self) -> WireWheels {
        self.latest
    }

    fn repeat_at(&self) -> Stamp {
        self.last_sent + self.timing.repeat
    }

    fn silent_at(&self, last_frame: Option<Stamp>) -> Stamp {
        last_frame.unwrap_or(self.started) + self.timing.link_timeout
    }
}
