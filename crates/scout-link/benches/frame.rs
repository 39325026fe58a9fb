//! Sensor frame encode + decode (target: <= 1 us per frame).

use divan::{Bencher, black_box};
use scout_link::{BoardToHost, Feed, FrameAccumulator, MAX_FRAME_LEN, SensorFrame, encode};

fn main() {
    divan::main();
}

fn frame() -> BoardToHost {
    BoardToHost::Sensors(SensorFrame {
        seq: 123_456,
        board_time_ms: 6_172_800,
        compass_cdeg: Some(27_345),
        ultrasonic_mm: [1_234, 0, 3_999],
        electronics_ma: 812,
        motors_ma: 4_730,
        battery_mv: 12_480,
    })
}

#[divan::bench]
fn sensor_frame_encode(b: Bencher) {
    let msg = frame();
    let mut buf = [0u8; MAX_FRAME_LEN];
    b.bench_local(|| encode(black_box(&msg), &mut buf).map(<[u8]>::len));
}

#[divan::bench]
fn sensor_frame_decode(b: Bencher) {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let wire = encode(&frame(), &mut buf)
        .map(<[u8]>::to_vec)
        .unwrap_or_default();
    let mut acc = FrameAccumulator::new();
    b.bench_local(|| {
        matches!(
            acc.feed::<BoardToHost>(black_box(&wire)),
            Feed::Frame { .. }
        )
    });
}

#[divan::bench]
fn sensor_frame_encode_then_decode(b: Bencher) {
    let msg = frame();
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut acc = FrameAccumulator::new();
    b.bench_local(|| {
        let Ok(wire) = encode(black_box(&msg), &mut buf) else {
            return false;
        };
        matches!(acc.feed::<BoardToHost>(wire), Feed::Frame { .. })
    });
}
