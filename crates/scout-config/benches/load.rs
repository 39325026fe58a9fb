//! Loading a config file of n unknown keys (half in one section, half one section each), at
//! 1x and 8x: the time grows linearly (a file of 40,000 keys took 42 s when each key was
//! looked up from the start of the file and each was given a "did you mean").
//!
//! `cargo bench -p scout-config --bench load`

#![allow(clippy::unwrap_used)] // a benchmark's inputs are known good

use divan::Bencher;
use std::io::Write as _;

fn main() {
    divan::main();
}

fn stray_keys(n: usize) -> tempfile::NamedTempFile {
    let mut text = String::from("[fuzzy]\nk_a = 0.5\n");
    for i in 0..n / 2 {
        text.push_str(&format!("stray_{i} = {i}\n"));
    }
    for i in 0..n / 2 {
        text.push_str(&format!("[section_{i}]\nx = 1\n"));
    }
    let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    f.write_all(text.as_bytes()).unwrap();
    f
}

/// 5,000 and 40,000 keys.
#[divan::bench(args = [5_000, 40_000], sample_count = 5)]
fn unknown_keys(bencher: Bencher, n: usize) {
    let file = stray_keys(n);
    bencher.bench(|| scout_config::load_file(divan::black_box(file.path())).unwrap_err());
}

/// A valid file of every key (what every command pays at start).
#[divan::bench]
fn every_key(bencher: Bencher) {
    let text = scout_config::commented_toml(&scout_types::config::Config::default());
    let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    f.write_all(text.as_bytes()).unwrap();
    bencher.bench(|| scout_config::load_file(divan::black_box(f.path())).unwrap());
}
