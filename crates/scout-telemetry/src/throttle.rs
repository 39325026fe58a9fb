//! A warning that may repeat thousands of times a second (a client flooding the server) is
//! logged at most once per period, with the number held back since the last one. The count in
//! the health telemetry stays exact; only the log is thinned.

use std::time::{Duration, Instant};

/// Lets one kind of warning through at most once per `period`.
#[derive(Debug, Clone)]
pub struct LogThrottle {
    period: Duration,
    next: Option<Instant>,
    held: u64,
}

impl LogThrottle {
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            next: None,
            held: 0,
        }
    }

    /// Whether to log an occurrence at `now`: `Some(n)` with the `n` occurrences held back
    /// since the last one logged, or `None` to stay silent (the occurrence is then held).
    pub fn allow(&mut self, now: Instant) -> Option<u64> {
        if self.next.is_some_and(|next| now < next) {
            self.held += 1;
            return None;
        }
        self.next = Some(now + self.period);
        Some(std::mem::take(&mut self.held))
    }
}

/// " (and N more like it since the last)" for a log line, empty for none.
pub fn held_note(held: u64) -> String {
    if held == 0 {
        String::new()
    } else {
        format!(" (and {held} more like it since the last)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_line_per_period_with_the_count_held_back() {
        let t0 = Instant::now();
        let mut t = LogThrottle::new(Duration::from_secs(10));
        assert_eq!(t.allow(t0), Some(0));
        for i in 1..=99 {
            assert_eq!(t.allow(t0 + Duration::from_millis(i * 10)), None);
        }
        assert_eq!(t.allow(t0 + Duration::from_secs(10)), Some(99));
        assert_eq!(t.allow(t0 + Duration::from_secs(11)), None);
        assert_eq!(t.allow(t0 + Duration::from_secs(25)), Some(1));
        assert_eq!(held_note(0), "");
        assert_eq!(held_note(3), " (and 3 more like it since the last)");
    }
}
