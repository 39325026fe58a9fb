//! What the capture test and the capture benchmark both write: a raw wire capture.

use scout_laser::cola::Dialect;
use scout_laser::emulator::{ScanHeader, encode_scandata};

/// CoLa A scans of 271 points, each followed by a newline (as a capture tool writes them),
/// until `done(bytes so far, scans so far)` says so.
pub fn raw_capture(done: impl Fn(usize, u32) -> bool) -> Vec<u8> {
    let ranges: Vec<u16> = (0..271).map(|i| 300 + (i as u16 * 37) % 3700).collect();
    let mut out = Vec::new();
    let mut i = 0u32;
    while !done(out.len(), i) {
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
