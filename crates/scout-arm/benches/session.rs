//! Host side of one sensor frame: bytes -> decoded -> SI `Sensors` with health counted.

use divan::{Bencher, black_box};
use scout_arm::HostSession;
use scout_link::{BoardToHost, MAX_FRAME_LEN, SensorFrame, encode};
use scout_types::health::LinkHealth;

fn main() {
    divan::main();
}

#[divan::bench]
fn sensor_frame_bytes_to_si(b: Bencher) {
    // Consecutive sequence numbers, as a healthy board sends them (a repeated number would
    // measure the error path instead).
    let frames: Vec<Vec<u8>> = (0..4096u32)
        .map(|seq| {
            let mut buf = [0u8; MAX_FRAME_LEN];
            let msg = BoardToHost::Sensors(SensorFrame {
                seq,
                board_time_ms: 6_172_800 + 50 * seq,
                compass_cdeg: Some(27_345),
                ultrasonic_mm: [1_234, 0, 3_999],
                electronics_ma: 812,
                motors_ma: 4_730,
                battery_mv: 12_480,
            });
            encode(&msg, &mut buf)
                .map(<[u8]>::to_vec)
                .unwrap_or_default()
        })
        .collect();
    let mut next = frames.iter().cycle();
    let mut session = HostSession::new(250);
    let mut health = LinkHealth::default();
    let mut events = Vec::with_capacity(4);
    let now = tokio::time::Instant::now();
    b.bench_local(|| {
        events.clear();
        let wire = next.next().map_or(&[][..], Vec::as_slice);
        session.receive(black_box(wire), now, &mut health, &mut events);
        events.len()
    });
}
