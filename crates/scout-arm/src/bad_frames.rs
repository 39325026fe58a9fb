//! Warnings about bad frames from the board, at most one per period, without a clock.
//!
//! Every bad frame is counted in `LinkHealth::bad_frames`; the log gets the first one at
//! once, so a user running `scout run` sees that the board sends garbage, and after that one
//! summary per [`BAD_FRAME_WARN_PERIOD`] at most, with the count since the last warning. A
//! board that sends nothing but garbage thus costs one log line per period, not twenty per
//! second.

use scout_types::Stamp;
use std::fmt;
use std::time::Duration;

/// The least time between two warnings about bad frames.
pub const BAD_FRAME_WARN_PERIOD: Duration = Duration::from_secs(10);

/// Bad frames seen and not yet warned about, and when the last warning was.
#[derive(Debug, Clone)]
pub struct BadFrameLog {
    period: Duration,
    last_warned: Option<Stamp>,
    /// Bad frames since the last warning, and when the first of them came.
    held: u64,
    first_held: Option<Stamp>,
    latest: Option<String>,
}

impl Default for BadFrameLog {
    fn default() -> Self {
        Self::new(BAD_FRAME_WARN_PERIOD)
    }
}

/// One warning to log (its `Display` is the text).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadFrameWarning {
    /// Bad frames since the previous warning.
    pub count: u64,
    /// Time since the previous warning; `None` for the first one.
    pub since: Option<Duration>,
    /// What was wrong with the latest of them.
    pub latest: String,
}

impl fmt::Display for BadFrameWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.count, self.since) {
            (1, None) => write!(f, "bad frame from the board: {}", self.latest)?,
            (n, None) => write!(f, "{n} bad frames from the board; latest: {}", self.latest)?,
            (n, Some(d)) => write!(
                f,
                "{n} bad frame{} from the board in the last {:.0} s; latest: {}",
                if n == 1 { "" } else { "s" },
                d.as_secs_f64(),
                self.latest
            )?,
        }
        write!(f, " (each counted in the link health's bad_frames)")
    }
}

impl BadFrameLog {
    /// A log that warns at most once per `period`.
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            last_warned: None,
            held: 0,
            first_held: None,
            latest: None,
        }
    }

    /// A bad frame at `now`, described by `error`: held until [`BadFrameLog::take`] gives
    /// the next warning.
    pub fn record(&mut self, now: Stamp, error: String) {
        self.held += 1;
        self.first_held.get_or_insert(now);
        self.latest = Some(error);
    }

    /// When [`BadFrameLog::take`] has a warning: at once for the first bad frame after a
    /// quiet period, else one period after the last warning; `None` with nothing held.
    pub fn due_at(&self) -> Option<Stamp> {
        let first = self.first_held?;
        Some(
            self.last_warned
                .map_or(first, |t| (t + self.period).max(first)),
        )
    }

    /// The warning due at `now`, if any; what it covers is then no longer held.
    pub fn take(&mut self, now: Stamp) -> Option<BadFrameWarning> {
        if self.due_at()? > now {
            return None;
        }
        let warning = BadFrameWarning {
            count: self.held,
            since: self.last_warned.map(|t| now.saturating_duration_since(t)),
            latest: self.latest.take().unwrap_or_default(),
        };
        self.last_warned = Some(now);
        self.held = 0;
        self.first_held = None;
        Some(warning)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(n: u64) -> Duration {
        Duration::from_secs(n)
    }

    #[test]
    fn the_first_bad_frame_warns_at_once_then_one_summary_per_period() {
        let t0 = Stamp::now();
        let mut log = BadFrameLog::default();
        assert_eq!(log.due_at(), None);
        assert_eq!(log.take(t0), None);
        log.record(t0, "CRC mismatch".into());
        assert_eq!(log.due_at(), Some(t0));
        let w = log.take(t0).unwrap();
        assert_eq!((w.count, w.since), (1, None));
        assert!(
            w.to_string()
                .starts_with("bad frame from the board: CRC mismatch"),
            "{w}"
        );
        // A burst of 200 (20 per second for 10 s) is held for one summary.
        for k in 1..=200u64 {
            let at = t0 + Duration::from_millis(50 * k);
            log.record(at, format!("frame {k}"));
            if at < t0 + s(10) {
                assert_eq!(log.take(at), None, "at {k}");
            }
        }
        assert_eq!(log.due_at(), Some(t0 + s(10)));
        let w = log.take(t0 + s(10)).unwrap();
        assert_eq!((w.count, w.since), (200, Some(s(10))));
        assert_eq!(w.latest, "frame 200");
        assert!(
            w.to_string()
                .starts_with("200 bad frames from the board in the last 10 s; latest: frame 200"),
            "{w}"
        );
        assert_eq!(log.due_at(), None);
    }

    #[test]
    fn after_a_quiet_period_the_next_bad_frame_warns_at_once() {
        let t0 = Stamp::now();
        let mut log = BadFrameLog::default();
        log.record(t0, "a".into());
        assert!(log.take(t0).is_some());
        let later = t0 + s(60);
        log.record(later, "b".into());
        assert_eq!(log.due_at(), Some(later));
        let w = log.take(later).unwrap();
        assert_eq!((w.count, w.since), (1, Some(s(60))));
    }

    #[test]
    fn warnings_never_come_closer_than_the_period() {
        let t0 = Stamp::now();
        let mut log = BadFrameLog::new(s(10));
        let mut warned = Vec::new();
        // One bad frame every 300 ms for 95 s, and a look at every one.
        for k in 0..=316u64 {
            let at = t0 + Duration::from_millis(300 * k);
            log.record(at, String::new());
            if let Some(w) = log.take(at) {
                warned.push((at, w.count));
            }
        }
        assert_eq!(warned.len(), 10, "{warned:?}");
        assert!(warned.windows(2).all(|w| w[1].0 - w[0].0 >= s(10)));
        // Nothing is lost: the counts add up to every frame recorded but the held ones.
        let held = log.take(t0 + s(1000)).map_or(0, |w| w.count);
        assert_eq!(warned.iter().map(|w| w.1).sum::<u64>() + held, 317);
    }
}
