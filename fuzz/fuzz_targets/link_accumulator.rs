#![no_main]
//! Arbitrary bytes into the link's frame accumulator, in both directions and in arbitrary
//! chunks: it must never panic, always consume everything, and never be left mid-frame after a
//! delimiter.

use scout_link::{BoardToHost, FrameAccumulator, HostToBoard, MAX_FRAME_LEN, encode};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let split = data.first().map_or(1, |&b| usize::from(b).max(1));
    let mut board = FrameAccumulator::new();
    let mut host = FrameAccumulator::new();
    for chunk in data.chunks(split) {
        for r in board.feed_all::<BoardToHost>(chunk) {
            // Whatever decodes must re-encode to a frame that fits.
            if let Ok(msg) = r {
                let mut buf = [0u8; MAX_FRAME_LEN];
                assert!(encode(&msg, &mut buf).is_ok());
            }
        }
        let _ = host.feed_all::<HostToBoard>(chunk);
    }
    assert_eq!(board.offset(), data.len() as u64);
    if data.last() == Some(&0) {
        assert!(!board.is_mid_frame());
    }
});
