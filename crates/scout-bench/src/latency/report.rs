//! The result of a measurement, as JSON and as the readable table.

use super::LatencyOptions;
use super::cpu::peak_rss_mb;
use super::driver::DriverResult;
use serde::Serialize;

/// The result (the JSON of `--json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LatencyReport {
    /// Scans whose drive frame was measured.
    pub samples: usize,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    /// The stack's CPU time over the window, % of one core (emulators and dashboard client
    /// excluded, see the module documentation).
    pub cpu_percent: f64,
    /// Peak resident set of the process, MiB.
    pub rss_mb: f64,
    /// The whole process's CPU, emulators included, % of one core.
    pub cpu_percent_process: f64,
    /// "15hz" or "burst".
    pub mode: &'static str,
    /// Scans written in the window.
    pub scans: u64,
    /// Scans no drive frame answered within the window of attribution.
    pub unanswered: u64,
    /// Scans whose answer could not be told apart from a tick or repeat frame.
    pub discarded: u64,
    /// Dashboard state messages the client read in the window.
    pub dashboard_messages: u64,
    /// Wall time of the window, s.
    pub window_s: f64,
    /// The first hop alone: scan written -> the laser actor has read it (the stamp of the
    /// published scan): loopback TCP and the wake-up of a tokio worker. The rest of the
    /// latency is parsing, fuzzy, arbiter, the link's frame, loopback and the board's wake-up.
    pub ingest_p50_us: f64,
    pub ingest_p99_us: f64,
    /// How often the stack's threads went to sleep and were woken, per second (voluntary
    /// context switches, emulators' thread excluded). On a virtual machine each wake-up costs
    /// more CPU than the work it does, so this explains `cpu_percent`.
    pub wakeups_per_s: f64,
}

impl LatencyReport {
    /// The report of what the driver measured in a run with `opts`.
    pub(super) fn of(r: DriverResult, opts: &LatencyOptions) -> Self {
        let mut lat = r.latencies_ns;
        lat.sort_unstable();
        let mut ingest = r.ingest_ns;
        ingest.sort_unstable();
        let window = r.window_s.max(1e-9);
        let process_s = r.process_cpu_ns as f64 / 1e9;
        let own_s = r.own_cpu_ns as f64 / 1e9;
        let round = |x: f64| (x * 1000.0).round() / 1000.0;
        LatencyReport {
            samples: lat.len(),
            p50_us: percentile(&lat, 500),
            p99_us: percentile(&lat, 990),
            p999_us: percentile(&lat, 999),
            max_us: lat.last().map_or(0.0, |&m| m as f64 / 1000.0),
            cpu_percent: round(100.0 * (process_s - own_s).max(0.0) / window),
            rss_mb: round(peak_rss_mb()),
            cpu_percent_process: round(100.0 * process_s / window),
            mode: match (opts.floor, opts.burst) {
                (false, false) => "15hz",
                (false, true) => "burst",
                (true, false) => "floor-15hz",
                (true, true) => "floor-burst",
            },
            scans: r.scans,
            unanswered: r.unanswered,
            discarded: r.discarded,
            dashboard_messages: r.dashboard_messages,
            window_s: round(r.window_s),
            ingest_p50_us: percentile(&ingest, 500),
            ingest_p99_us: percentile(&ingest, 990),
            wakeups_per_s: round(r.stack_wakeups as f64 / window),
        }
    }
}

/// Percentile (in tenths of a percent: 999 = p99.9) by nearest rank of sorted `v`, ns -> µs.
fn percentile(v: &[u64], per_mille: usize) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    // Integer ranks: 0.999 · 1000 must be 999, not 1000 after rounding up a float.
    let rank = (per_mille * v.len()).div_ceil(1000);
    v.get(rank.clamp(1, v.len()) - 1).copied().unwrap_or(0) as f64 / 1000.0
}

/// The readable table.
pub fn table(r: &LatencyReport) -> String {
    let mark = |ok: bool| if ok { "ok" } else { "MISSED" };
    format!(
        "scout bench latency ({mode}, {window:.1} s): scan written by the emulated TiM -> drive frame read by the emulated board\n\
         {:<22} {:>12} {:>10}\n\
         {:<22} {:>12} {:>10}\n\
         {:<22} {:>12.1} {:>10}\n\
         {:<22} {:>12.1} {:>10}\n\
         {:<22} {:>12.1} {:>10}\n\
         {:<22} {:>12.1} {:>10}\n\
         {:<22} {:>12.2} {:>10}\n\
         {:<22} {:>12.2} {:>10}\n\
         {:<22} {:>12.2} {:>10}\n\
         first hop (TiM write -> laser actor read): p50 {i50:.1} µs, p99 {i99:.1} µs\n\
         the stack's threads woke {wake:.0} times a second\n\
         scans {scans}, unanswered {un}, discarded (tick/repeat ambiguity) {dis}, dashboard messages read {dash}\n\
         CPU: the stack only (process minus the emulators' thread, which also runs the dashboard client); RSS: the process's peak (VmHWM), emulators included",
        "",
        "value",
        "target",
        "samples",
        r.samples,
        "",
        "p50 latency, µs",
        r.p50_us,
        "",
        "p99 latency, µs",
        r.p99_us,
        mark(r.p99_us <= 100.0),
        "p99.9 latency, µs",
        r.p999_us,
        "",
        "max latency, µs",
        r.max_us,
        "",
        "CPU, % of one core",
        r.cpu_percent,
        mark(r.cpu_percent <= 1.0),
        "CPU with emulators, %",
        r.cpu_percent_process,
        "",
        "peak RSS, MiB",
        r.rss_mb,
        mark(r.rss_mb <= 20.0),
        mode = r.mode,
        window = r.window_s,
        scans = r.scans,
        un = r.unanswered,
        dis = r.discarded,
        dash = r.dashboard_messages,
        i50 = r.ingest_p50_us,
        i99 = r.ingest_p99_us,
        wake = r.wakeups_per_s,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let v: Vec<u64> = (1..=1000).map(|x| x * 1000).collect();
        assert_eq!(percentile(&v, 500), 500.0);
        assert_eq!(percentile(&v, 990), 990.0);
        assert_eq!(percentile(&v, 999), 999.0);
        assert_eq!(percentile(&[], 990), 0.0);
    }
}
