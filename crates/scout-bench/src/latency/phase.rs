//! When the drive frames that no scan caused arrive (the arbiter's tick, the link's drive
//! repeat), learnt from the frames that come while no scan is pending.

use scout_types::config::Config;
use std::time::Duration;
use tokio::time::Instant;

/// A tick frame this much later than predicted means the tick itself moved.
const PHASE_SHIFT: Duration = Duration::from_millis(5);

/// Where the frames nobody's scan caused come: `phase + n·period`.
#[derive(Debug, Clone, Copy)]
pub(super) struct TickPhase {
    period: Duration,
    last: Option<Instant>,
}

impl TickPhase {
    pub(super) fn new(config: &Config) -> Self {
        let hz = if config.arbiter.tick_hz.is_finite() {
            config.arbiter.tick_hz.clamp(1.0, 1000.0)
        } else {
            20.0
        };
        Self {
            period: Duration::from_secs_f64(1.0 / hz),
            last: None,
        }
    }

    /// A frame no scan caused arrived at `at`. Frames come late (timer rounding, a busy
    /// machine), never early: keep the earliest phase seen, unless the tick really moved (tokio
    /// re-times an interval that fell more than 5 ms behind).
    pub(super) fn saw(&mut self, at: Instant) {
        let predicted = self.next_at_or_after(at.checked_sub(self.period / 2).unwrap_or(at));
        self.last = match predicted {
            Some(p) if at >= p && at - p < PHASE_SHIFT => Some(p),
            _ => Some(at),
        };
    }

    /// The first predicted tick frame at or after `t`.
    pub(super) fn next_at_or_after(&self, t: Instant) -> Option<Instant> {
        let last = self.last?;
        if t <= last {
            return Some(last);
        }
        let p = self.period.as_nanos().max(1);
        let n = (t - last).as_nanos().div_ceil(p);
        Some(last + Duration::from_nanos(u64::try_from(n * p).ok()?))
    }

    /// Whether a tick frame is predicted in `[from, to]`.
    pub(super) fn within(&self, from: Instant, to: Instant) -> bool {
        self.next_at_or_after(from).is_some_and(|t| t <= to)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_prediction() {
        let t0 = Instant::now();
        let mut p = TickPhase {
            period: Duration::from_millis(50),
            last: None,
        };
        assert!(!p.within(t0, t0 + Duration::from_secs(1)));
        p.saw(t0);
        assert_eq!(
            p.next_at_or_after(t0 + Duration::from_millis(120)),
            Some(t0 + Duration::from_millis(150))
        );
        assert!(p.within(
            t0 + Duration::from_millis(99),
            t0 + Duration::from_millis(101)
        ));
        assert!(!p.within(
            t0 + Duration::from_millis(101),
            t0 + Duration::from_millis(149)
        ));
        // A late frame keeps the phase, an early one moves it, a much later one resets it.
        p.saw(t0 + Duration::from_millis(52));
        assert_eq!(p.last, Some(t0 + Duration::from_millis(50)));
        p.saw(t0 + Duration::from_millis(99));
        assert_eq!(p.last, Some(t0 + Duration::from_millis(99)));
        p.saw(t0 + Duration::from_millis(99 + 57));
        assert_eq!(p.last, Some(t0 + Duration::from_millis(156)));
    }
}
