//! `scout tim decode` of a raw wire capture (CoLa A scans of 271 points, a newline after
//! each), at 1x and 8x: the time grows linearly with the file. It grew with the square when
//! the line of every frame was counted from the start of the file (3.5 / 6.9 / 13.8 MB took
//! 1.4 / 5.5 / 22.5 s).
//!
//! `cargo bench -p scout-laser --bench capture`

#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark's inputs are known good

use divan::Bencher;
use scout_laser::cli::decode_files;
use scout_laser::cola::Dialect;
use scout_laser::emulator::{ScanHeader, encode_scandata};
use std::path::PathBuf;

fn main() {
    divan::main();
}

/// About `mb` MB of CoLa A scans, each followed by a newline.
fn raw_capture(mb: f64) -> Vec<u8> {
    let ranges: Vec<u16> = (0..271).map(|i| 300 + (i as u16 * 37) % 3700).collect();
    let mut out = Vec::new();
    let mut i = 0u32;
    while (out.len() as f64) < mb * 1e6 {
        let h = ScanHeader {
            serial: 0x0107_375C,
            telegram_counter: i as u16,
            scan_counter: i as u16,
            time_since_start_us: 1000 * i,
            time_of_transmission_us: 1000 * i + 200,
            scan_frequency: 1500,
            measurement_frequency: 0x36,
            start_angle: -450_000,
            step: 10_000,
        };
        encode_scandata(Dialect::A, "sSN", &h, &ranges, false, None, &mut out);
        out.push(b'\n');
        i += 1;
    }
    out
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
