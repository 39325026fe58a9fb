//! Every real receiver log of the fixtures (`nmea`, outside the repository; skipped when
//! absent) through the same ingestion as the actor (docs/gps.md, Real-receiver fixtures).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap
use scout_gps::framer::Framed;
use scout_gps::{GpsIngest, IngestEvent, NmeaFramer, NmeaSummary, check_bytes};
use scout_types::config::GpsParams;
use scout_types::{FixQuality, Stamp};
use std::path::{Path, PathBuf};

fn logs(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "log") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn summary(dir: &Path, name: &str) -> NmeaSummary {
    let bytes = std::fs::read(dir.join(name)).unwrap();
    let s = check_bytes(name, &bytes, &GpsParams::default());
    println!("{s}");
    s
}

/// Every epoch of a log: (utc, quality, trusted, valid position).
fn epochs(path: &Path, params: &GpsParams) -> Vec<(Option<f64>, FixQuality, bool, bool)> {
    let bytes = std::fs::read(path).unwrap();
    let mut ing = GpsIngest::new(params);
    let mut out = Vec::new();
    let mut on = |e: IngestEvent<'_>| {
        if let IngestEvent::Fix { fix, flags, .. } = e {
            out.push((
                fix.utc_time_s,
                fix.quality,
                fix.trusted,
                flags.valid_position,
            ));
        }
    };
    ing.feed(&bytes, Stamp::now(), &mut on);
    ing.flush(&mut on);
    out
}

#[test]
fn every_log_goes_through_without_panic() {
    let Some(dir) = scout_types::fixtures::dir("nmea") else {
        return;
    };
    let files = logs(&dir);
    assert!(files.len() >= 40, "{} logs", files.len());
    for f in files {
        let bytes = std::fs::read(&f).unwrap();
        let s = check_bytes(&f.display().to_string(), &bytes, &GpsParams::default());
        println!("{s}");
        // Fed in small odd-sized chunks, the result is the same.
        let mut ing = GpsIngest::new(&GpsParams::default());
        for c in bytes.chunks(37) {
            ing.feed(c, Stamp::now(), |_| {});
        }
        ing.flush(|_| {});
        assert_eq!(ing.health().sentences, s.sentences, "{}", f.display());
        assert_eq!(ing.health().errors.counts, s.errors, "{}", f.display());
    }
}

#[test]
fn no_trusted_fix_in_the_no_fix_stretches() {
    let Some(dir) = scout_types::fixtures::dir("nmea") else {
        return;
    };
    for name in [
        "gpsd/rx210.log",
        "gpsd/unicore-um621.log",
        "aerorust-nmea/nmea1.log",
    ] {
        let e = epochs(&dir.join(name), &GpsParams::default());
        let no_fix = e.iter().filter(|x| x.1 == FixQuality::Invalid).count();
        assert!(no_fix > 0, "{name} has no no-fix epochs?");
        for (t, q, trusted, _) in &e {
            if *q == FixQuality::Invalid {
                assert!(!trusted, "{name}: trusted no-fix epoch at {t:?}");
            }
        }
        // And right after a no-fix stretch, trust comes back only after trust_after_s.
        let mut last_bad: Option<f64> = None;
        for (t, q, trusted, _) in &e {
            if !q.is_measured() {
                last_bad = *t;
            } else if *trusted && let (Some(t), Some(b)) = (t, last_bad) {
                assert!(
                    t - b >= 3.0 || t < &b,
                    "{name}: trusted {t} only {} s after no fix",
                    t - b
                );
            }
        }
    }
    // rx210 and unicore regain a fix: they must become trusted again.
    assert!(summary(&dir, "gpsd/unicore-um621.log").trusted > 0);
}

#[test]
fn rtk_quality_is_kept() {
    let Some(dir) = scout_types::fixtures::dir("nmea") else {
        return;
    };
    // The RTK part (1.8 s of it) follows a 10-minute gap, so with the default 3 s of
    // hysteresis none of it is trusted; with 1 s it is, as RTK.
    let params = GpsParams {
        trust_after_s: 1.0,
        ..GpsParams::default()
    };
    let e = epochs(&dir.join("gpsd/nmea-rtk.log"), &params);
    let rtk = e.iter().filter(|x| x.1 == FixQuality::RtkFixed).count();
    let dgps = e.iter().filter(|x| x.1 == FixQuality::Dgps).count();
    // README: GGA q 2: 104, q 4: 18.
    assert_eq!((dgps, rtk), (104, 18));
    assert!(
        e.iter().any(|x| x.1 == FixQuality::RtkFixed && x.2),
        "no trusted RTK epoch"
    );
}

#[test]
fn high_rates_are_kept() {
    let Some(dir) = scout_types::fixtures::dir("nmea") else {
        return;
    };
    let s = summary(&dir, "gpsd/nmea-rtk.log");
    assert_eq!(s.max_rate_hz, 10.0);
    assert_eq!(s.fixes, 122);
    let s = summary(&dir, "gpsd/quectel-l76k-nmea.log");
    assert_eq!(s.max_rate_hz, 5.0);
    assert!(s.trusted > 0);
}

#[test]
fn logs_with_binary_or_garbage_still_yield_fixes() {
    let Some(dir) = scout_types::fixtures::dir("nmea") else {
        return;
    };
    for name in [
        "gpsd/quectel-l76k-dual.log",
        "gpsd/ublox-zed-f9p_hpg1.11.log",
        "gpsd/st-teseo-liv4f.log",
        "pynmeagps/pygpsdata-mixed.log",
    ] {
        let s = summary(&dir, name);
        assert!(s.fixes > 0, "{name}: no fixes");
        if name != "pynmeagps/pygpsdata-mixed.log" {
            assert!(s.trusted > 0, "{name}: no trusted fixes");
        }
    }
    // The u-blox log has 655 GGA but only 3 RMC: every GGA epoch counts (the crate's state
    // machine would report 3).
    assert!(summary(&dir, "gpsd/ublox-zed-f9p_hpg1.11.log").fixes > 600);
}

#[test]
fn gns_only_receiver_yields_fixes() {
    let Some(dir) = scout_types::fixtures::dir("nmea") else {
        return;
    };
    // GNS with per-constellation modes ("AANN"), which the nmea crate cannot read, and a
    // GPGGA only once a minute.
    let s = summary(&dir, "gpsd/ericsson-gru04-02-70sec.log");
    assert_eq!(s.errors.get("parse"), None);
    assert!(s.fixes >= 70 && s.trusted > 60, "{s}");
}

#[test]
fn corrupted_real_logs_never_panic() {
    let Some(dir) = scout_types::fixtures::dir("nmea") else {
        return;
    };
    // Deterministic corruption: flip, drop and duplicate bytes at pseudo-random places.
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for f in logs(&dir) {
        let mut bytes = std::fs::read(&f).unwrap();
        bytes.truncate(200_000);
        for _ in 0..bytes.len() / 50 {
            let i = (next() as usize) % bytes.len().max(1);
            match next() % 3 {
                0 => bytes[i] ^= 1 << (next() % 8),
                1 => {
                    bytes.remove(i);
                }
                _ => bytes.insert(i, bytes[i]),
            }
            if bytes.is_empty() {
                break;
            }
        }
        let mut ing = GpsIngest::new(&GpsParams::default());
        ing.feed(&bytes, Stamp::now(), |_| {});
        ing.flush(|_| {});
        // The framer alone accounts for every byte.
        let mut framer = NmeaFramer::new();
        let mut n = 0;
        framer.feed(&bytes, |x| {
            if matches!(x, Framed::Sentence { .. }) {
                n += 1;
            }
        });
        assert_eq!(framer.offset(), bytes.len() as u64);
        assert!(n as u64 >= ing.health().sentences);
    }
}

mod corrupted {
    use super::*;
    use proptest::prelude::*;
    use std::sync::OnceLock;

    fn all() -> &'static [Vec<u8>] {
        static LOGS: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
        LOGS.get_or_init(|| {
            scout_types::fixtures::dir("nmea")
                .map(|d| logs(&d).iter().map(|p| std::fs::read(p).unwrap()).collect())
                .unwrap_or_default()
        })
    }

    #[derive(Debug, Clone)]
    enum Op {
        Flip(usize, u8),
        Delete(usize, usize),
        Insert(usize, Vec<u8>),
        Duplicate(usize, usize),
    }

    fn op() -> impl Strategy<Value = Op> {
        prop_oneof![
            (any::<usize>(), 0u8..8).prop_map(|(i, b)| Op::Flip(i, b)),
            (any::<usize>(), 1usize..200).prop_map(|(i, n)| Op::Delete(i, n)),
            (
                any::<usize>(),
                proptest::collection::vec(any::<u8>(), 1..64)
            )
                .prop_map(|(i, v)| Op::Insert(i, v)),
            (any::<usize>(), 1usize..300).prop_map(|(i, n)| Op::Duplicate(i, n)),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn corrupted_logs_never_panic(
            file in any::<usize>(),
            ops in proptest::collection::vec(op(), 1..40),
            chunk in 1usize..512,
        ) {
            let logs = all();
            if logs.is_empty() {
                return Ok(());
            }
            let mut bytes = logs[file % logs.len()].clone();
            bytes.truncate(100_000);
            for op in ops {
                let n = bytes.len().max(1);
                match op {
                    Op::Flip(i, b) => if let Some(x) = bytes.get_mut(i % n) { *x ^= 1 << b },
                    Op::Delete(i, k) => {
                        let a = (i % n).min(bytes.len());
                        let e = (a + k).min(bytes.len());
                        bytes.drain(a..e);
                    }
                    Op::Insert(i, v) => {
                        let a = (i % n).min(bytes.len());
                        bytes.splice(a..a, v);
                    }
                    Op::Duplicate(i, k) => {
                        let a = (i % n).min(bytes.len());
                        let e = (a + k).min(bytes.len());
                        let copy = bytes[a..e].to_vec();
                        bytes.splice(e..e, copy);
                    }
                }
            }
            let mut ing = GpsIngest::new(&GpsParams::default());
            let mut trusted_bad = false;
            for c in bytes.chunks(chunk) {
                ing.feed(c, Stamp::now(), |e| {
                    if let IngestEvent::Fix { fix, .. } = e {
                        trusted_bad |= fix.trusted && !fix.quality.is_measured();
                    }
                });
            }
            ing.flush(|_| {});
            prop_assert!(!trusted_bad, "a fix without a measured quality was trusted");
            let h = ing.health();
            prop_assert!(h.trusted_fixes <= h.fixes);
        }
    }
}

#[test]
fn the_receivers_magnetic_variation_is_read_east_and_west() {
    let Some(dir) = scout_types::fixtures::dir("nmea") else {
        return;
    };
    // Each log's RMC variation, as the receiver wrote it: east positive, west negative.
    for (name, lo, hi) in [
        ("aerorust-nmea/nmea1.log", 8.9, 8.9),
        ("gpsd/nmea-rtk.log", 11.5982, 11.5985),
        ("gpsd/humminbird-M37.log", -15.8, -15.8),
        ("gpsd/com-1289.log", -2.6, -2.6),
    ] {
        let s = summary(&dir, name);
        let [a, b] = s
            .variation_deg
            .unwrap_or_else(|| panic!("{name}: no variation"));
        assert!(
            (a - lo).abs() < 1e-4 && (b - hi).abs() < 1e-4,
            "{name}: {a}..{b}, expected {lo}..{hi}"
        );
        assert!(
            s.variation_fixes > 0 && s.variation_fixes <= s.fixes,
            "{name}"
        );
        assert!(s.to_string().contains("variation:"), "{name}");
    }
    // A log whose RMC leaves the field empty has none.
    let s = summary(&dir, "gpsd/neo-m8n.log");
    assert_eq!((s.variation_fixes, s.variation_deg), (0, None));
    assert!(!s.to_string().contains("variation:"));
}
