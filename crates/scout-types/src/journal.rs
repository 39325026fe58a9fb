//! The journal: what each deciding core consumed and decided, in the order its actor handled
//! it, so that a recording can be replayed through the same cores (`scout replay`).
//!
//! It is taken at the consumers, not on the bus: a `watch` keeps only the latest value, so a
//! subscriber would miss values a core saw, and see values no core used. Each actor calls
//! [`Journal::record`] once per event; the entry goes into a bounded queue with `try_send`,
//! so a slow writer can never slow or block a control loop. An entry that does not fit is
//! dropped and counted; every entry carries a sequence number, so the replay sees the gap
//! and calls the recording incomplete instead of reporting a false divergence.
//!
//! Entries hold the values themselves (an `Arc` for scans and plans, so recording one costs
//! a reference count); encoding them is the writer's job, off the control path.

use crate::config::Config;
use crate::health::LinkState;
use crate::plan::Plan;
use crate::pose::PoseEstimate;
use crate::{Avoidance, DeadReckoning, DecisionTrace, DriveCommand, EStop, GoalDirection};
use crate::{GpsFix, Mission, NmeaChunk, Scan, Sensors, Stamp};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use tokio::sync::mpsc;

/// The version of the journal's entries as recorded; a replay refuses any other.
pub const SCHEMA_VERSION: u32 = 4;

/// The MCAP metadata record that says who wrote a recording: [`META_VERSION`] (the Scout
/// version), [`META_SCHEMA`] ([`SCHEMA_VERSION`]) and [`META_PART`] (0 for a run's first file,
/// counting up with each rotation).
pub const METADATA: &str = "scout";
pub const META_VERSION: &str = "version";
pub const META_SCHEMA: &str = "journal_schema";
pub const META_PART: &str = "part";

/// Entries in flight between the actors and the writer. At 15 Hz scans and 20 Hz sensor
/// frames a stack makes about 150 entries a second, so this is seconds of slack.
pub const QUEUE: usize = 4096;

/// Which core an entry belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Core {
    Fuzzy,
    Gps,
    Planner,
    Arbiter,
    Pose,
}

/// What the pose actor handed its estimator at one event.
#[derive(Debug, Clone)]
pub enum PoseInput {
    /// A drive command came (the wheel speeds in force from its stamp on).
    Drive(DriveCommand),
    /// A sensor frame came (compass and motor current).
    Sensors(Sensors),
    /// A judged fix came (only a trusted one enters the estimate).
    Fix(GpsFix),
    /// An input's staleness deadline passed.
    Tick,
}

/// What the arbiter held at one decision and what it decided.
#[derive(Debug, Clone)]
pub struct Decision {
    pub now: Stamp,
    pub scan: Option<Arc<Scan>>,
    pub avoidance: Option<Avoidance>,
    pub goal: GoalDirection,
    pub sensors: Option<Sensors>,
    pub link: LinkState,
    pub laser: LinkState,
    pub estop: EStop,
    pub plan: Option<Arc<Plan>>,
    /// The GPS fix the stall detector compared the command with.
    pub fix: Option<GpsFix>,
    pub cmd: DriveCommand,
    pub trace: DecisionTrace,
    pub odometry: DeadReckoning,
}

/// One event of one core.
#[derive(Debug, Clone)]
pub enum Entry {
    /// A core took this configuration (at its start and on every live change).
    Config { core: Core, config: Arc<Config> },
    /// The fuzzy navigator evaluated a scan with the plan and dead reckoning it read.
    Avoid {
        scan: Arc<Scan>,
        plan: Option<Arc<Plan>>,
        odometry: Option<DeadReckoning>,
        out: Avoidance,
    },
    /// The planner mapped a scan from a dead-reckoned pose and planned.
    Plan {
        scan: Arc<Scan>,
        odometry: DeadReckoning,
        out: Arc<Plan>,
    },
    /// The arbiter decided.
    Decide(Box<Decision>),
    /// The GPS session started.
    GpsStart { now: Stamp },
    /// NMEA bytes went into the GPS session; these fixes came out.
    GpsChunk { chunk: NmeaChunk, fixes: usize },
    /// The GPS session ticked at `now`; these fixes came out.
    GpsTick { now: Stamp, fixes: usize },
    /// The GPS actor accepted a fix (the next of those the last chunk or tick returned).
    GpsFix { fix: GpsFix },
    /// The GPS navigator computed a goal direction.
    GpsNavigate {
        now: Stamp,
        sensors: Option<Sensors>,
        /// The pose estimate the navigator steered on, if there was one.
        pose: Option<PoseEstimate>,
        mission: Mission,
        out: GoalDirection,
    },
    /// The pose estimator took an input at `now` and gave this estimate.
    Pose {
        now: Stamp,
        input: PoseInput,
        out: Option<PoseEstimate>,
    },
}

/// An entry with its place in the journal.
#[derive(Debug, Clone)]
pub struct Numbered {
    /// Counts every entry offered, kept or dropped: a gap is a loss.
    pub seq: u64,
    pub entry: Entry,
}

/// The sending end each actor holds. [`Journal::off`] records nothing and costs nothing.
#[derive(Debug, Clone, Default)]
pub struct Journal {
    inner: Option<Arc<Shared>>,
}

#[derive(Debug)]
struct Shared {
    tx: mpsc::Sender<Numbered>,
    seq: AtomicU64,
    dropped: Arc<AtomicU64>,
}

/// What the writer reads, and the counters of the journal.
#[derive(Debug)]
pub struct JournalReader {
    pub rx: mpsc::Receiver<Numbered>,
    /// Every entry's times are recorded relative to this instant.
    pub origin: Stamp,
    /// Not the sender itself: the queue closes when the last actor drops its journal.
    dropped: Arc<AtomicU64>,
}

impl JournalReader {
    /// Entries dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

impl Journal {
    /// A journal that records nothing.
    pub fn off() -> Self {
        Self { inner: None }
    }

    /// A journal with a queue of `capacity` entries and its reader.
    pub fn channel(capacity: usize, origin: Stamp) -> (Self, JournalReader) {
        let (tx, rx) = mpsc::channel(capacity.max(1));
        let dropped = Arc::new(AtomicU64::new(0));
        let shared = Arc::new(Shared {
            tx,
            seq: AtomicU64::new(0),
            dropped: dropped.clone(),
        });
        let reader = JournalReader {
            rx,
            origin,
            dropped,
        };
        (
            Self {
                inner: Some(shared),
            },
            reader,
        )
    }

    /// Whether entries are recorded at all.
    pub fn is_on(&self) -> bool {
        self.inner.is_some()
    }

    /// Offers an entry; `entry` is only built when the journal is on. Never waits.
    pub fn record(&self, entry: impl FnOnce() -> Entry) {
        let Some(s) = &self.inner else { return };
        let seq = s.seq.fetch_add(1, Ordering::Relaxed);
        let numbered = Numbered {
            seq,
            entry: entry(),
        };
        if s.tx.try_send(numbered).is_err() {
            s.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Entries dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.inner
            .as_ref()
            .map_or(0, |s| s.dropped.load(Ordering::Relaxed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn off_records_nothing_and_builds_nothing() {
        let j = Journal::off();
        j.record(|| unreachable!("an entry built for a journal that is off"));
        assert!(!j.is_on());
        assert_eq!(j.dropped(), 0);
    }

    #[tokio::test]
    async fn a_full_queue_drops_counts_and_leaves_a_gap_in_the_numbers() {
        let now = Stamp::now();
        let (j, mut r) = Journal::channel(2, now);
        for _ in 0..3 {
            j.record(|| Entry::GpsStart { now });
        }
        assert_eq!((j.dropped(), r.dropped()), (1, 1));
        assert_eq!(r.rx.recv().await.map(|n| n.seq), Some(0));
        assert_eq!(r.rx.recv().await.map(|n| n.seq), Some(1));
        j.record(|| Entry::GpsStart { now });
        assert_eq!(r.rx.recv().await.map(|n| n.seq), Some(3), "seq 2 was lost");
    }
}
