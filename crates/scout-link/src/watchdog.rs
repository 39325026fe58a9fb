//! The watchdog rule, as code both sides run.
//!
//! **Rule:** the board obeys a [`Drive`](crate::Drive) for at most its `ttl_ms` (the board may
//! cap it lower, default [`DEFAULT_DRIVE_TTL_MS`](crate::DEFAULT_DRIVE_TTL_MS)); unless another
//! `Drive` arrives by then, it stops the motors and reports
//! [`Fault::WatchdogStop`](crate::Fault). A `Stop`, a lost link or a board reset all leave
//! the watchdog expired, i.e. motors stopped. The host therefore repeats the latest command
//! well within the TTL (every 50 ms against 250 ms: three lost frames in a row are tolerated).
//! A `Drive` whose `ttl_ms` is 0 stops at once, like `Stop`, without a watchdog fault.
//!
//! Time is a plain millisecond counter that wraps (a Cortex-M `SysTick` count, or the host's
//! milliseconds since start): all arithmetic is wrapping, correct as long as the watchdog is
//! checked at least once every 2^31 ms (24 days).

/// Stops the motors when no drive command arrived within its time-to-live.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Watchdog {
    /// The longest a command is obeyed, ms (the board's cap).
    ttl_ms: u32,
    /// When it was last fed and for how long; `None` = expired (never fed, or stopped).
    armed: Option<(u32, u32)>,
}

impl Watchdog {
    /// An expired watchdog (motors stopped) whose commands last at most `ttl_ms`.
    pub const fn new(ttl_ms: u32) -> Self {
        Self {
            ttl_ms,
            armed: None,
        }
    }

    /// The cap on a command's lifetime, ms.
    pub const fn ttl_ms(&self) -> u32 {
        self.ttl_ms
    }

    /// A command arrived at `now_ms`: obey it for the full TTL.
    pub fn feed(&mut self, now_ms: u32) {
        self.armed = Some((now_ms, self.ttl_ms));
    }

    /// A command arrived at `now_ms` asking to be obeyed for `ttl_ms`: obey it for that long,
    /// but never longer than this watchdog's own TTL. A `ttl_ms` of 0 stops at once.
    pub fn feed_for(&mut self, now_ms: u32, ttl_ms: u32) {
        let ttl = ttl_ms.min(self.ttl_ms);
        self.armed = (ttl > 0).then_some((now_ms, ttl));
    }

    /// Stop now (a `Stop` command, a link loss).
    pub fn disarm(&mut self) {
        self.armed = None;
    }

    /// Whether the motors must be stopped at `now_ms`.
    pub fn expired(&self, now_ms: u32) -> bool {
        match self.armed {
            None => true,
            Some((fed, ttl)) => now_ms.wrapping_sub(fed) >= ttl,
        }
    }

    /// Milliseconds left before expiry at `now_ms` (0 when expired).
    pub fn remaining_ms(&self, now_ms: u32) -> u32 {
        match self.armed {
            Some((fed, ttl)) if !self.expired(now_ms) => ttl - now_ms.wrapping_sub(fed),
            _ => 0,
        }
    }

    /// Whether it is armed at all (fed and not disarmed); `expired` may still be true.
    pub const fn is_armed(&self) -> bool {
        self.armed.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_expired_and_expires_after_ttl() {
        let mut w = Watchdog::new(250);
        assert!(w.expired(0));
        w.feed(1000);
        assert!(!w.expired(1000));
        assert!(!w.expired(1249));
        assert_eq!(w.remaining_ms(1200), 50);
        assert!(w.expired(1250));
        assert_eq!(w.remaining_ms(1250), 0);
    }

    #[test]
    fn command_ttl_is_capped_and_zero_stops() {
        let mut w = Watchdog::new(250);
        w.feed_for(0, 10_000);
        assert!(w.expired(250));
        w.feed_for(0, 100);
        assert!(!w.expired(99) && w.expired(100));
        w.feed_for(0, 0);
        assert!(w.expired(0));
    }

    #[test]
    fn survives_the_counter_wrapping() {
        let mut w = Watchdog::new(250);
        w.feed(u32::MAX - 100);
        assert!(!w.expired(100));
        assert!(w.expired(149));
    }

    #[test]
    fn disarm_stops() {
        let mut w = Watchdog::new(250);
        w.feed(0);
        w.disarm();
        assert!(w.expired(1));
        assert!(!w.is_armed());
    }
}
