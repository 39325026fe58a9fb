//! The driver: writes scans to the emulated TiM and attributes the drive frames the board
//! reads to them.

use super::LatencyOptions;
use super::cpu::{CpuSnapshot, own_tid};
use super::phase::TickPhase;
use super::taps::Event;
use crate::BenchError;
use scout_laser::emulator::EmulatedScan;
use scout_types::Scan;
use scout_types::config::Config;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;
use tokio::sync::{mpsc, watch};
use tokio::time::Instant;

/// A scan period of the TiM310, s.
const SCAN_PERIOD_S: f64 = 1.0 / 15.0;
/// Scans are not written this close before a predicted tick frame…
const GUARD_BEFORE: Duration = Duration::from_millis(2);
/// …nor this long after one (the tick frame and its processing are gone by then).
const GUARD_AFTER: Duration = Duration::from_millis(6);
/// Burst mode: give up on an answer after this long.
const BURST_TIMEOUT: Duration = Duration::from_millis(20);

/// The scan ranges: free ahead (3 m), a few mm of "noise" so that no two scans are equal.
fn scan(k: u64) -> EmulatedScan {
    let ranges = (0..271u64)
        .map(|i| 3000 + ((i * 7 + k * 13) % 11) as u16)
        .collect();
    EmulatedScan::tim310(ranges)
}

/// What the driver measured (the emulators' thread hands it back).
#[derive(Debug, Default)]
pub(super) struct DriverResult {
    pub(super) latencies_ns: Vec<u64>,
    pub(super) ingest_ns: Vec<u64>,
    pub(super) scans: u64,
    pub(super) unanswered: u64,
    pub(super) discarded: u64,
    pub(super) dashboard_messages: u64,
    pub(super) window_s: f64,
    pub(super) process_cpu_ns: u64,
    pub(super) own_cpu_ns: u64,
    pub(super) stack_wakeups: u64,
}

#[derive(Debug, Default)]
struct Stats {
    latencies_ns: Vec<u64>,
    ingest_ns: Vec<u64>,
    scans: u64,
    unanswered: u64,
    discarded: u64,
}

pub(super) struct Driver<'a> {
    stack_scan: watch::Receiver<Option<Arc<Scan>>>,
    events: &'a mut mpsc::UnboundedReceiver<Event>,
    scans: &'a mpsc::Sender<EmulatedScan>,
    ticks: TickPhase,
    k: u64,
}

/// How a written scan was answered.
enum Answer {
    Frame(Instant),
    /// Nothing within the window.
    None,
}

impl<'a> Driver<'a> {
    pub(super) fn new(
        stack_scan: watch::Receiver<Option<Arc<Scan>>>,
        events: &'a mut mpsc::UnboundedReceiver<Event>,
        scans: &'a mpsc::Sender<EmulatedScan>,
        config: &Config,
    ) -> Self {
        Self {
            stack_scan,
            events,
            scans,
            ticks: TickPhase::new(config),
            k: 0,
        }
    }

    /// The whole measurement: 15 Hz scans until the arbiter drives (`moving`), a second to
    /// settle, then the window of `opts.seconds`, with the CPU and the dashboard's messages
    /// counted over it.
    pub(super) async fn run(
        &mut self,
        opts: &LatencyOptions,
        moving: &mut watch::Receiver<bool>,
        dash_count: &AtomicU64,
    ) -> Result<DriverResult, BenchError> {
        // Warm-up: 15 Hz scans until the arbiter drives.
        let warmup_end = Instant::now() + opts.warmup_timeout;
        let mut next = Instant::now();
        while !*moving.borrow_and_update() {
            if Instant::now() > warmup_end {
                return Err(BenchError::NotDriving(opts.warmup_timeout));
            }
            self.scan_15hz(&mut next, None).await?;
        }
        // Settle at 15 Hz for a second (and learn the tick phase), then measure.
        for _ in 0..15 {
            self.scan_15hz(&mut next, None).await?;
        }
        let mut stats = Stats::default();
        let cpu0 = CpuSnapshot::take();
        let dash0 = dash_count.load(Ordering::Relaxed);
        let t0 = Instant::now();
        let end = t0 + Duration::from_secs_f64(opts.seconds.max(0.1));
        while Instant::now() < end {
            if opts.burst {
                self.scan_burst(&mut stats).await?;
            } else {
                self.scan_15hz(&mut next, Some(&mut stats)).await?;
            }
        }
        let window_s = t0.elapsed().as_secs_f64();
        let cpu1 = CpuSnapshot::take();
        let (process_cpu_ns, own_cpu_ns) = cpu1.since(&cpu0);
        let stack_wakeups = cpu1.wakeups_since(&cpu0, own_tid());
        let dash1 = dash_count.load(Ordering::Relaxed);
        Ok(DriverResult {
            latencies_ns: stats.latencies_ns,
            ingest_ns: stats.ingest_ns,
            scans: stats.scans,
            unanswered: stats.unanswered,
            discarded: stats.discarded,
            dashboard_messages: dash1.saturating_sub(dash0),
            window_s,
            process_cpu_ns,
            own_cpu_ns,
            stack_wakeups,
        })
    }
}

impl Driver<'_> {
    /// When the laser actor read the newest scan, if after `written`.
    fn scan_read_after(&self, written: Instant) -> Option<Instant> {
        let stamp = self.stack_scan.borrow().as_ref().map(|s| s.stamp)?;
        (stamp >= written).then_some(stamp)
    }

    /// Frames that arrive while no scan is pending are ticks or repeats: learn their phase.
    fn drain(&mut self) {
        while let Ok(ev) = self.events.try_recv() {
            if let Event::Drive(at) = ev {
                self.ticks.saw(at);
            }
        }
    }

    /// Sleeps until `until`, learning from the frames that come meanwhile.
    async fn idle_until(&mut self, until: Instant) {
        loop {
            tokio::select! {
                _ = tokio::time::sleep_until(until) => break,
                ev = self.events.recv() => match ev {
                    Some(Event::Drive(at)) => self.ticks.saw(at),
                    Some(Event::ScanWritten(_)) => {}
                    None => break,
                },
            }
        }
    }

    /// Writes the next scan; returns when its last byte was written, or `None` if the TiM is
    /// not streaming (yet) and nothing was written within 200 ms.
    async fn write_scan(&mut self) -> Result<Option<Instant>, BenchError> {
        self.drain();
        self.scans
            .send(scan(self.k))
            .await
            .map_err(|_| BenchError::TimEnded)?;
        self.k += 1;
        let deadline = Instant::now() + Duration::from_millis(200);
        loop {
            tokio::select! {
                _ = tokio::time::sleep_until(deadline) => return Ok(None),
                ev = self.events.recv() => match ev {
                    Some(Event::ScanWritten(at)) => return Ok(Some(at)),
                    Some(Event::Drive(at)) => self.ticks.saw(at),
                    None => return Err(BenchError::TapsEnded),
                },
            }
        }
    }

    /// The first drive frame after `written`, until `deadline`.
    async fn answer(&mut self, deadline: Instant) -> Answer {
        loop {
            tokio::select! {
                _ = tokio::time::sleep_until(deadline) => return Answer::None,
                ev = self.events.recv() => match ev {
                    Some(Event::Drive(at)) => return Answer::Frame(at),
                    Some(Event::ScanWritten(_)) => {}
                    None => return Answer::None,
                },
            }
        }
    }

    /// One scan on the 15 Hz schedule `next`, kept clear of the tick phase.
    async fn scan_15hz(
        &mut self,
        next: &mut Instant,
        stats: Option<&mut Stats>,
    ) -> Result<(), BenchError> {
        let mut at = *next;
        if let Some(tick) = self
            .ticks
            .next_at_or_after(at.checked_sub(GUARD_AFTER).unwrap_or(at))
            && tick <= at + GUARD_BEFORE
        {
            at = tick + GUARD_AFTER;
        }
        *next += Duration::from_secs_f64(SCAN_PERIOD_S);
        self.idle_until(at).await;
        let Some(written) = self.write_scan().await? else {
            return Ok(());
        };
        // Attribute until shortly before the next predicted tick frame.
        let cap = written + Duration::from_secs_f64(SCAN_PERIOD_S) - Duration::from_millis(1);
        let deadline = self
            .ticks
            .next_at_or_after(written + Duration::from_micros(300))
            .map_or(cap, |t| (t - Duration::from_micros(300)).min(cap));
        let answer = self.answer(deadline).await;
        if let Some(s) = stats {
            s.scans += 1;
            match answer {
                Answer::Frame(f) => {
                    s.latencies_ns.push(nanos(f - written));
                    if let Some(read) = self.scan_read_after(written) {
                        s.ingest_ns.push(nanos(read - written));
                    }
                }
                Answer::None => s.unanswered += 1,
            }
        }
        Ok(())
    }

    /// One scan as soon as the previous one was answered.
    async fn scan_burst(&mut self, stats: &mut Stats) -> Result<(), BenchError> {
        let Some(written) = self.write_scan().await? else {
            return Ok(());
        };
        stats.scans += 1;
        match self.answer(written + BURST_TIMEOUT).await {
            Answer::Frame(f) => {
                if self
                    .ticks
                    .within(written - GUARD_BEFORE, f + Duration::from_micros(500))
                {
                    // A tick frame may have come first; let everything drain before the next.
                    stats.discarded += 1;
                    self.idle_until(Instant::now() + GUARD_AFTER).await;
                } else {
                    stats.latencies_ns.push(nanos(f - written));
                    if let Some(read) = self.scan_read_after(written) {
                        stats.ingest_ns.push(nanos(read - written));
                    }
                }
            }
            Answer::None => stats.unanswered += 1,
        }
        Ok(())
    }
}

fn nanos(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}
