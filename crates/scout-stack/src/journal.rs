//! The journal writer: the one task that takes the cores' journal entries off their queue,
//! encodes them ([`scout_replay::wire::Encoder`]) and logs them on the recording's foxglove
//! context, the dashboard's when there is one, or else a context and recorder of its own, so
//! a headless run records too.
//!
//! It wakes every [`PERIOD`] and takes what queued up meanwhile, rather than once per entry:
//! the actors' one thread then wakes for the writer ten times a second, not at every
//! decision, and the encoding runs on the blocking pool. It ends when every actor has dropped its journal and the queue is empty, and
//! then closes a recorder of its own.

use scout_replay::wire::{ENCODING, Encoder, SCHEMA_NAME, TOPIC};
use scout_telemetry::TelemetryError;
use scout_telemetry::command::HealthBook;
use scout_telemetry::record::Recorder;
use scout_types::journal::{JournalReader, Numbered};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::mpsc::error::TryRecvError;
use tokio_util::task::TaskTracker;

/// How often the writer takes the queue.
const PERIOD: Duration = Duration::from_millis(100);

/// Where the journal goes.
pub(crate) enum Sink {
    /// The dashboard's context, which its recorder writes (and closes), and its health, where
    /// the writer counts the entries it lost.
    Shared(Arc<foxglove::Context>, Arc<HealthBook>),
    /// A recorder of the writer's own.
    Own(Arc<foxglove::Context>, Recorder),
}

impl std::fmt::Debug for Sink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Shared(..) => "Sink::Shared",
            Self::Own(..) => "Sink::Own",
        })
    }
}

/// Starts the writer of `reader` into `sink` on `tracker`.
pub(crate) fn spawn(
    tracker: &TaskTracker,
    reader: JournalReader,
    sink: Sink,
) -> Result<(), TelemetryError> {
    let ctx = match &sink {
        Sink::Shared(c, _) | Sink::Own(c, _) => c.clone(),
    };
    let channel = foxglove::ChannelBuilder::new(TOPIC)
        .message_encoding(ENCODING)
        .schema(foxglove::Schema::new(SCHEMA_NAME, "", Vec::new()))
        .context(&ctx)
        .build_raw()
        .map_err(|e| TelemetryError::Record {
            path: TOPIC.into(),
            source: std::io::Error::other(e.to_string()),
        })?;
    tracker.spawn(write(reader, sink, channel));
    Ok(())
}

async fn write(mut reader: JournalReader, sink: Sink, channel: Arc<foxglove::RawChannel>) {
    let mut encoder = Some(Encoder::new(reader.origin));
    let mut warned = 0u64;
    let (mut recorder, health) = match sink {
        Sink::Own(_, r) => (Some(r), None),
        Sink::Shared(_, h) => (None, Some(h)),
    };
    let mut open = true;
    while open {
        tokio::time::sleep(PERIOD).await;
        let mut batch = Vec::new();
        loop {
            match reader.rx.try_recv() {
                Ok(entry) => batch.push(entry),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    open = false;
                    break;
                }
            }
        }
        if !batch.is_empty()
            && let Some(enc) = encoder.take()
        {
            // Encoding is the writer's only real work: off the actors' thread, so a batch
            // never delays a scan on its way to the motors.
            let ch = channel.clone();
            match tokio::task::spawn_blocking(move || log_batch(enc, batch, &ch)).await {
                Ok(enc) => encoder = Some(enc),
                Err(e) => {
                    tracing::error!("the journal writer failed: {e}");
                    open = false;
                }
            }
        }
        let dropped = reader.dropped();
        if dropped > warned {
            warned = dropped;
            if let Some(h) = &health {
                h.update(|h| h.journal_dropped = dropped);
            }
            tracing::warn!(
                dropped,
                "the journal writer fell behind and lost entries: this recording cannot be \
                 replayed past the first loss"
            );
        }
        if let Some(rec) = recorder.as_mut()
            && let Err(e) = rec.rotate_if_full()
        {
            tracing::error!("recording stopped: {e}");
            recorder = None;
            open = false;
        }
    }
    if let Some(rec) = recorder {
        match rec.close() {
            Ok(files) => {
                for f in files {
                    tracing::info!("recording closed: {}", f.display());
                }
            }
            Err(e) => tracing::error!("closing the recording failed: {e}"),
        }
    }
}

/// Encodes and logs one batch, in order; hands the encoder back.
fn log_batch(
    mut encoder: Encoder,
    batch: Vec<Numbered>,
    channel: &foxglove::RawChannel,
) -> Encoder {
    let mut records = Vec::new();
    let mut buf = Vec::new();
    for entry in batch {
        encoder.encode(entry, &mut records);
        for r in records.drain(..) {
            buf.clear();
            if let Err(e) = serde_json::to_writer(&mut buf, &r) {
                tracing::error!("journal entry not recorded: {e}");
                continue;
            }
            channel.log(&buf);
        }
    }
    encoder
}

#[cfg(test)]
mod tests {
    use super::*;
    use scout_types::Stamp;
    use scout_types::health::TelemetryHealth;
    use scout_types::journal::{Entry, Journal};
    use tokio::sync::watch;

    #[tokio::test(start_paused = true)]
    async fn entries_lost_to_a_full_queue_are_counted_in_the_telemetry_health() {
        let now = Stamp::now();
        let (journal, reader) = Journal::channel(2, now);
        let (tx, rx) = watch::channel(TelemetryHealth::default());
        let health = Arc::new(HealthBook::new(tx));
        let tracker = TaskTracker::new();
        let ctx = foxglove::Context::new();
        spawn(&tracker, reader, Sink::Shared(ctx, health)).unwrap();
        // Five entries before the writer's first wake-up: a queue of two keeps two.
        for _ in 0..5 {
            journal.record(|| Entry::GpsStart { now });
        }
        tokio::time::sleep(PERIOD * 2).await;
        assert_eq!(rx.borrow().journal_dropped, 3);
        drop(journal);
        tracker.close();
        tracker.wait().await;
    }
}
