//! Waiting for a deadline in an actor's `select!` loop.
//!
//! Every actor's timers follow one rule: a session (or the actor) keeps a *deadline*, and each
//! turn of the loop waits on a fresh [`sleep_until`] of it, instead of one long-lived
//! `tokio::time::Interval` or `Sleep` that the inputs push back.
//!
//! Why: Tokio's timer wheel keeps a timer that is moved later at the slot it was registered in,
//! and wakes the thread there for nothing (one spurious wake-up per input, e.g. per scan). A
//! `sleep_until` made anew each turn is dropped, and so deregistered, when another branch of
//! the `select!` wins.
//!
//! A fallback deadline also lies well beyond its input's next arrival, by about 64 ms or more.
//! A deadline on the input's own period races the next input (and wins whenever that input is a
//! little late), and one less than ~64 ms beyond it costs a wake-up anyway: Tokio's wheel wakes
//! at the start of a deadline's 64 ms block to move it down a level, before the input has come
//! to push it back. So while data flows, a stack wakes only for data.

use crate::Stamp;

/// Completes at `deadline`, or never for `None` (no timer armed).
///
/// Call it anew on every turn of the loop with the session's current deadline (see the
/// [module documentation](self) for why).
pub async fn sleep_until(deadline: Option<Stamp>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(d).await,
        None => std::future::pending().await,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[tokio::test(start_paused = true)]
    async fn waits_for_the_deadline_or_forever() {
        let start = Stamp::now();
        sleep_until(Some(start + Duration::from_millis(150))).await;
        assert_eq!(Stamp::now() - start, Duration::from_millis(150));
        // A deadline in the past is due at once.
        sleep_until(Some(start)).await;
        assert_eq!(Stamp::now() - start, Duration::from_millis(150));
        let never = tokio::time::timeout(Duration::from_secs(3600), sleep_until(None)).await;
        assert!(never.is_err());
    }
}
