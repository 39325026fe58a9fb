//! No actor dies while the stack goes on as if it were alive.
//!
//! Every actor's tasks run on a tracker of their own. A watcher per actor waits for that
//! tracker to empty: while the stack runs, every actor loops until its token is cancelled,
//! so an actor whose tasks have all ended has failed (a panic, or a loop that gave up). The
//! watcher then records which actor it was and stops the whole stack: the arbiter publishes
//! its stop, the board link sends it, and the caller ([`crate::Stack::failed`]) exits with
//! the actor's name. If the arbiter or the board link is the one that died, the board's own
//! watchdog stops the wheels when the drive commands cease. Restarting in place is not
//! offered: an actor's channels move into it when it starts, and a half-restarted stack
//! would be a state nobody tested.

use std::fmt;
use tokio::sync::watch;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// An actor whose tasks all ended while the stack was running.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ActorFailure {
    /// The actor's name, as the log and the dashboard name it ("arm link", "planner", ...).
    pub actor: &'static str,
}

impl fmt::Display for ActorFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the {} stopped while the stack was running (a panic prints its message above); \
             the stack stopped with it",
            self.actor
        )
    }
}

/// Spawns the watchers and keeps the first failure.
#[derive(Debug)]
pub(crate) struct Supervisor {
    token: CancellationToken,
    /// The stack's tracker: the watchers run on it, and each waits for its actor's tasks
    /// at shutdown, so waiting for it waits for every task.
    tracker: TaskTracker,
    /// The bus's channel of the stopped actor's name: telemetry records it on its way out
    /// (`/log` in Foxglove and the recording), so a replay shows why the run ended.
    failure: watch::Sender<Option<&'static str>>,
}

impl Supervisor {
    pub(crate) fn new(
        token: CancellationToken,
        tracker: TaskTracker,
        failure: watch::Sender<Option<&'static str>>,
    ) -> Self {
        Self {
            token,
            tracker,
            failure,
        }
    }

    /// Spawns `actor`'s tasks through `spawn` on a tracker of their own, and watches them.
    pub(crate) fn actor<T>(&self, actor: &'static str, spawn: impl FnOnce(&TaskTracker) -> T) -> T {
        let tasks = TaskTracker::new();
        let spawned = spawn(&tasks);
        self.watch(actor, tasks);
        spawned
    }

    /// As [`Supervisor::actor`], for an actor that may fail to start: watched only once it
    /// has.
    pub(crate) fn try_actor<T, E>(
        &self,
        actor: &'static str,
        spawn: impl FnOnce(&TaskTracker) -> Result<T, E>,
    ) -> Result<T, E> {
        let tasks = TaskTracker::new();
        let spawned = spawn(&tasks)?;
        self.watch(actor, tasks);
        Ok(spawned)
    }

    fn watch(&self, actor: &'static str, tasks: TaskTracker) {
        // Closed: `wait` ends once the tasks have (tasks the actor spawns later still count).
        tasks.close();
        let (token, failure) = (self.token.clone(), self.failure.clone());
        self.tracker.spawn(async move {
            tokio::select! {
                biased;
                () = tasks.wait() => {
                    if !token.is_cancelled() {
                        tracing::error!("the {actor} stopped while the stack was running; stopping the stack");
                        failure.send_if_modified(|f| {
                            let first = f.is_none();
                            if first {
                                *f = Some(actor);
                            }
                            first
                        });
                        token.cancel();
                    }
                }
                () = token.cancelled() => tasks.wait().await,
            }
        });
    }

    /// The first failure's actor, as it happens.
    pub(crate) fn subscribe(&self) -> watch::Receiver<Option<&'static str>> {
        self.failure.subscribe()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[tokio::test(start_paused = true)]
    async fn an_actor_that_ends_stops_the_stack_and_is_named() {
        let (token, tracker) = (CancellationToken::new(), TaskTracker::new());
        let sup = Supervisor::new(token.clone(), tracker.clone(), watch::Sender::new(None));
        let mut failure = sup.subscribe();
        sup.actor("laser driver", |t| {
            let token = token.clone();
            t.spawn(async move { token.cancelled().await });
        });
        sup.actor("planner", |t| {
            t.spawn(async {
                tokio::time::sleep(Duration::from_secs(2)).await;
                panic!("a bug in the planner");
            });
        });
        tokio::time::sleep(Duration::from_secs(1)).await;
        assert!(!token.is_cancelled(), "both alive");
        failure.changed().await.unwrap();
        assert_eq!(*failure.borrow(), Some("planner"));
        assert!(token.is_cancelled(), "the stack stops");
        tracker.close();
        tokio::time::timeout(Duration::from_secs(1), tracker.wait())
            .await
            .expect("every task ended");
        let text = ActorFailure {
            actor: failure.borrow().unwrap_or_default(),
        }
        .to_string();
        assert!(text.contains("the planner stopped"), "{text}");
    }

    #[tokio::test(start_paused = true)]
    async fn a_shutdown_is_no_failure_and_waits_for_every_task() {
        let (token, tracker) = (CancellationToken::new(), TaskTracker::new());
        let sup = Supervisor::new(token.clone(), tracker.clone(), watch::Sender::new(None));
        let failure = sup.subscribe();
        let (done_tx, mut done_rx) = tokio::sync::mpsc::channel::<()>(1);
        sup.actor("arm link", |t| {
            let token = token.clone();
            t.spawn(async move {
                token.cancelled().await;
                // Sends its last stop after the cancellation.
                tokio::time::sleep(Duration::from_millis(300)).await;
                let _ = done_tx.send(()).await;
            });
        });
        token.cancel();
        tracker.close();
        tracker.wait().await;
        assert!(
            done_rx.try_recv().is_ok(),
            "the actor's last work was waited for"
        );
        assert_eq!(*failure.borrow(), None);
    }
}
