//! CPU time, wake-ups and peak memory of the process and its threads, from `/proc`.

/// utime + stime in clock ticks from a `/proc/.../stat` line.
fn stat_ticks(path: &str) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    // The command name may hold spaces: fields count from the last ')'.
    let rest = text.get(text.rfind(')')? + 1..)?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: u64 = f.get(11)?.parse().ok()?;
    let stime: u64 = f.get(12)?.parse().ok()?;
    Some(utime + stime)
}

/// Linux reports CPU time in USER_HZ ticks, 100 per second on every current architecture.
const TICKS_PER_NS: u64 = 10_000_000;

/// The first field of a `schedstat` file: the scheduler's exact account of the time a thread
/// ran, ns (tick sampling, 10 ms, is too coarse for a stack that runs ~20 ms a second).
fn schedstat_ns(path: &std::path::Path) -> Option<u64> {
    std::fs::read_to_string(path)
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// `voluntary_ctxt_switches` of a `/proc/.../status` file.
fn voluntary_switches(path: &std::path::Path) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix("voluntary_ctxt_switches:"))?
        .trim()
        .parse()
        .ok()
}

/// This thread's id (the name of `/proc/thread-self`).
pub(super) fn own_tid() -> Option<u64> {
    std::fs::read_link("/proc/thread-self")
        .ok()?
        .file_name()?
        .to_str()?
        .parse()
        .ok()
}

/// CPU time so far: every live thread of the process (by thread id) and the calling thread.
pub(super) struct CpuSnapshot {
    threads: std::collections::BTreeMap<u64, u64>,
    /// Voluntary context switches (a thread went to sleep: one wake-up each) by thread id.
    sleeps: std::collections::BTreeMap<u64, u64>,
    own_ns: Option<u64>,
    /// Fallback when `schedstat` is missing (a kernel without `CONFIG_SCHED_INFO`).
    process_ticks: Option<u64>,
    own_ticks: Option<u64>,
}

impl CpuSnapshot {
    pub(super) fn take() -> Self {
        let mut threads = std::collections::BTreeMap::new();
        let mut sleeps = std::collections::BTreeMap::new();
        if let Ok(dir) = std::fs::read_dir("/proc/self/task") {
            for entry in dir.flatten() {
                let Some(tid) = entry.file_name().to_str().and_then(|t| t.parse().ok()) else {
                    continue;
                };
                if let Some(ns) = schedstat_ns(&entry.path().join("schedstat")) {
                    threads.insert(tid, ns);
                }
                if let Some(n) = voluntary_switches(&entry.path().join("status")) {
                    sleeps.insert(tid, n);
                }
            }
        }
        Self {
            threads,
            sleeps,
            own_ns: schedstat_ns(std::path::Path::new("/proc/thread-self/schedstat")),
            process_ticks: stat_ticks("/proc/self/stat"),
            own_ticks: stat_ticks("/proc/thread-self/stat"),
        }
    }

    /// Wake-ups since `earlier` of every thread but the calling one.
    pub(super) fn wakeups_since(&self, earlier: &Self, own_tid: Option<u64>) -> u64 {
        self.sleeps
            .iter()
            .filter(|(tid, _)| Some(**tid) != own_tid)
            .map(|(tid, n)| n.saturating_sub(earlier.sleeps.get(tid).copied().unwrap_or(0)))
            .sum()
    }

    /// (process, calling thread) CPU ns since `earlier`. A thread that ended in between is
    /// missed (the stack starts none while it runs; the runtime's blocking pool idles).
    pub(super) fn since(&self, earlier: &Self) -> (u64, u64) {
        match (self.own_ns, earlier.own_ns, self.threads.is_empty()) {
            (Some(own1), Some(own0), false) => {
                let process = self
                    .threads
                    .iter()
                    .map(|(tid, ns)| {
                        ns.saturating_sub(earlier.threads.get(tid).copied().unwrap_or(0))
                    })
                    .sum();
                (process, own1.saturating_sub(own0))
            }
            _ => {
                let d = |a: Option<u64>, b: Option<u64>| {
                    a.unwrap_or(0).saturating_sub(b.unwrap_or(0)) * TICKS_PER_NS
                };
                (
                    d(self.process_ticks, earlier.process_ticks),
                    d(self.own_ticks, earlier.own_ticks),
                )
            }
        }
    }
}

/// Peak resident set, MiB.
pub(super) fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(0.0, |kb| kb / 1024.0)
}
