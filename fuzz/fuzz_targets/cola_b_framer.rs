#![no_main]
//! CoLa B framer: arbitrary bytes in arbitrary chunks never panic; every frame returned has
//! a matching XOR and a plausible length; a good frame appended after any garbage is found.

use libfuzzer_sys::fuzz_target;
use scout_laser::cola::{self, Dialect, Framer, MAX_FRAME};
use scout_laser::telegram::Telegram;

fuzz_target!(|data: &[u8]| {
    let Some((&chunk, rest)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(chunk).max(1);
    let mut stream = rest.to_vec();
    // A known frame after the fuzz input, and enough padding frames that even a length
    // field claiming the largest frame accepted is passed.
    let mut marker = Vec::new();
    cola::wrap_b(b"sEA LMDscandata \x01", &mut marker);
    // (Only as much as the largest length the input claims: keeps the runs fast.)
    let claimed = (0..rest.len())
        .filter(|&i| rest[i..].starts_with(&cola::MAGIC[..(rest.len() - i).min(4)]))
        .map(|i| match rest.get(i + 4..i + 8) {
            Some(l) => (u32::from_be_bytes([l[0], l[1], l[2], l[3]]) as usize).min(MAX_FRAME),
            None => MAX_FRAME,
        })
        .max()
        .unwrap_or(0);
    let mut pad = Vec::new();
    cola::wrap_b(&[b'x'; 4000], &mut pad);
    for _ in 0..(claimed / pad.len() + 2) {
        stream.extend_from_slice(&pad);
    }
    stream.extend_from_slice(&marker);
    let mut framer = Framer::new(Dialect::B);
    let mut found_marker = false;
    // The fuzz input in the chunks it chose; the padding after it in large reads.
    let (input, tail) = stream.split_at(rest.len());
    for piece in input.chunks(chunk).chain(tail.chunks(4096)) {
        framer.push(piece);
        while let Some(r) = framer.next_frame() {
            let Ok(frame) = r else { continue };
            assert!(!frame.payload.is_empty() && frame.payload.len() <= MAX_FRAME);
            found_marker |= frame.payload == b"sEA LMDscandata \x01";
            let _ = Telegram::parse(&frame).map(|t| t.sopas_error());
        }
    }
    assert!(
        found_marker,
        "the framer did not resync onto the good frame"
    );
});
