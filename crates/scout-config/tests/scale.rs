//! Loading time grows linearly with the size of the file: a file of many (unknown) keys, at
//! 1x and 8x, in one run. Only the ratio is asserted (the figures are in `benches/load.rs`).
#![allow(clippy::unwrap_used)] // a test crate

use scout_config::{ConfigError, MAX_UNKNOWN_LISTED, load_file};
use std::io::Write as _;
use std::time::{Duration, Instant};

/// `[fuzzy]` with `n` unknown fields, then `n` unknown sections of one field.
fn stray_keys(n: usize) -> tempfile::NamedTempFile {
    let mut text = String::from("[fuzzy]\n");
    for i in 0..n {
        text.push_str(&format!("stray_{i} = {i}\n"));
    }
    for i in 0..n {
        text.push_str(&format!("[section_{i}]\nx = 1\n"));
    }
    let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    f.write_all(text.as_bytes()).unwrap();
    f
}

/// The fastest of three loads (the least disturbed by other work on the machine).
fn load_time(file: &tempfile::NamedTempFile) -> Duration {
    (0..3)
        .map(|_| {
            let t = Instant::now();
            let errors = load_file(file.path()).unwrap_err();
            let elapsed = t.elapsed();
            assert!(errors.len() <= MAX_UNKNOWN_LISTED + 1);
            elapsed
        })
        .min()
        .unwrap()
}

#[test]
fn load_time_is_linear_in_the_number_of_keys() {
    let small = stray_keys(1_000);
    let large = stray_keys(8_000);
    let (t1, t8) = (load_time(&small), load_time(&large));
    let ratio = t8.as_secs_f64() / t1.as_secs_f64();
    // Linear is 8 (plus n log n sorting); quadratic was 64.
    assert!(
        ratio < 20.0,
        "8x the keys took {ratio:.1}x the time ({t1:?} -> {t8:?})"
    );
}

#[test]
fn thousands_of_unknown_keys_are_listed_up_to_the_cap_then_counted() {
    let f = stray_keys(500);
    let errors = load_file(f.path()).unwrap_err();
    let listed = errors
        .iter()
        .filter(|e| matches!(e, ConfigError::Value { .. }))
        .count();
    assert_eq!(listed, MAX_UNKNOWN_LISTED);
    let more: Vec<String> = errors
        .iter()
        .filter(|e| matches!(e, ConfigError::MoreUnknown { .. }))
        .map(ToString::to_string)
        .collect();
    assert_eq!(more.len(), 1, "{errors}");
    let name = f.path().display().to_string();
    assert!(
        more[0].starts_with(&format!("{name}:"))
            && more[0].contains(&format!("{} more unknown keys", 1000 - MAX_UNKNOWN_LISTED)),
        "{}",
        more[0]
    );
    // The counted line is the last one.
    assert!(matches!(
        errors.0.last(),
        Some(ConfigError::MoreUnknown { .. })
    ));
}
