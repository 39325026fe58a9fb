//! `scout tim decode` of a raw wire capture (CoLa A scans of 271 points, a newline after
//! each), at 1x and 8x: the time grows linearly with the file. It grew with the square when
//! the line of every frame was counted from the start of the file (3.5 / 6.9 / 13.8 MB took
//! 1.4 / 5.5 / 22.5 s).
//!
//! `cargo bench -p scout-laser --bench capture`

#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark's inputs are known good

use divan::Bencher;
use scout_laser::cli::decode_files;
use std::path::PathBuf;

#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    divan::main();
}

/// About `mb` MB of a raw capture.
fn raw_capture(mb: f64) -> Vec<u8> {
    common::raw_capture(|bytes, _| bytes as f64 >= mb * 1e6)
}

/// 1.75 MB and 14 MB (8x).
#[divan::bench(args = [1.75, 14.0], sample_count = 5)]
fn raw_wire(bencher: Bencher, mb: f64) {
    let path: PathBuf = std::env::temp_dir().join(format!(
        "scout-bench-capture-{}-{mb}.bin",
        std::process::id()
    ));
    std::fs::write(&path, raw_capture(mb)).unwrap();
    bencher.bench(|| decode_files(std::slice::from_ref(&path), &mut std::io::sink()).unwrap());
    std::fs::remove_file(&path).unwrap();
}
