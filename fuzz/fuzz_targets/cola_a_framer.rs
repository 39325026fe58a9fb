#![no_main]
//! CoLa A framer: arbitrary bytes in arbitrary chunks never panic; every frame is a text
//! without STX/ETX; the telegram codec and the LMDscandata parser take whatever comes out.

use libfuzzer_sys::fuzz_target;
use scout_laser::cola::{Dialect, ETX, Framer, STX};
use scout_laser::scandata::{LmdScanData, ScanOptions};
use scout_laser::telegram::Telegram;

fuzz_target!(|data: &[u8]| {
    let Some((&chunk, rest)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(chunk).max(1);
    let mut framer = Framer::new(Dialect::A);
    let mut last_offset = None;
    for piece in rest.chunks(chunk) {
        framer.push(piece);
        while let Some(r) = framer.next_frame() {
            let Ok(frame) = r else { continue };
            assert!(!frame.payload.contains(&STX) && !frame.payload.contains(&ETX));
            assert!(last_offset.is_none_or(|o| frame.stream_offset > o));
            last_offset = Some(frame.stream_offset);
            if let Ok(t) = Telegram::parse(&frame)
                && t.is_scandata()
                && let Ok(s) = LmdScanData::parse(&t)
            {
                let scan = s.to_scan(&ScanOptions::default(), scout_laser::Stamp::now());
                assert_eq!(
                    scan.ranges_m.len(),
                    s.distances().map_or(0, |d| d.values.len())
                );
            }
        }
    }
});
