//! NMEA ingestion throughput on the real logs of `shared/fixtures/nmea` (target ≥ 50 MB/s):
//! framer, `nmea::parse_str`, epoch assembler and acceptance, exactly as the actor runs them.
//! `cargo bench -p scout-gps --bench ingest`; divan prints the throughput per bench.

use divan::counter::BytesCount;
use divan::{Bencher, black_box};
use scout_gps::{GpsIngest, NmeaFramer};
use scout_types::Stamp;
use scout_types::config::GpsParams;

fn main() {
    divan::main();
}

/// Every log, in a fixed order (empty when the fixtures are absent: the benches then say so).
fn logs() -> Vec<(String, Vec<u8>)> {
    let Some(dir) = scout_types::fixtures::dir("nmea") else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let mut stack = vec![dir.clone()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "log")
                && let Ok(bytes) = std::fs::read(&p)
            {
                let name = p.strip_prefix(&dir).unwrap_or(&p).display().to_string();
                out.push((name, bytes));
            }
        }
    }
    out.sort();
    out
}

fn ingest(bytes: &[u8], stamp: Stamp) -> u64 {
    let mut ing = GpsIngest::new(&GpsParams::default());
    let mut fixes = 0u64;
    // 4 kB chunks, like reads from a serial port.
    for chunk in bytes.chunks(4096) {
        ing.feed(chunk, stamp, |e| {
            if matches!(e, scout_gps::IngestEvent::Fix { .. }) {
                fixes += 1;
            }
        });
    }
    ing.flush(|_| {});
    fixes
}

/// All 40 logs (3 MB) through the whole ingestion.
#[divan::bench]
fn all_logs(bencher: Bencher) {
    let logs = logs();
    let total: usize = logs.iter().map(|(_, b)| b.len()).sum();
    let stamp = Stamp::now();
    bencher.counter(BytesCount::new(total)).bench(|| {
        logs.iter()
            .map(|(_, b)| ingest(black_box(b), stamp))
            .sum::<u64>()
    });
}

/// Only the text logs (without the 1.2 MB u-blox log, which is 2/3 binary and so fast).
#[divan::bench]
fn text_logs(bencher: Bencher) {
    let logs: Vec<_> = logs()
        .into_iter()
        .filter(|(n, _)| !n.contains("hpg1.11"))
        .collect();
    let total: usize = logs.iter().map(|(_, b)| b.len()).sum();
    let stamp = Stamp::now();
    bencher.counter(BytesCount::new(total)).bench(|| {
        logs.iter()
            .map(|(_, b)| ingest(black_box(b), stamp))
            .sum::<u64>()
    });
}

/// One log each: the biggest text log, the 10 Hz RTK log and the binary-mixed u-blox log.
#[divan::bench(args = ["aerorust-nmea/nmea1.log", "gpsd/nmea-rtk.log", "gpsd/ublox-zed-f9p_hpg1.11.log"])]
fn one_log(bencher: Bencher, name: &str) {
    let bytes = logs()
        .into_iter()
        .find(|(n, _)| n == name)
        .map(|(_, b)| b)
        .unwrap_or_default();
    let stamp = Stamp::now();
    bencher
        .counter(BytesCount::new(bytes.len()))
        .bench(|| ingest(black_box(&bytes), stamp));
}

/// The framer alone (sentence splitting and checksums), all logs.
#[divan::bench]
fn framer_only(bencher: Bencher) {
    let logs = logs();
    let total: usize = logs.iter().map(|(_, b)| b.len()).sum();
    bencher.counter(BytesCount::new(total)).bench(|| {
        let mut n = 0u64;
        for (_, b) in &logs {
            let mut f = NmeaFramer::new();
            f.feed(black_box(b), |_| n += 1);
        }
        n
    });
}
