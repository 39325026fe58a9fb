#![no_main]
//! The whole NMEA ingestion of the GPS actor on arbitrary bytes: framer, `nmea::parse_str`,
//! epoch assembler and acceptance must never panic, and the framer must account for every
//! byte and only hand out checksummed, printable sentences within the length limit. The input
//! is fed to the framer in two pieces split at a data-chosen point, so sentences straddle
//! chunk boundaries.

use libfuzzer_sys::fuzz_target;
use scout_gps::NmeaFramer;
use scout_gps::framer::{Framed, MAX_SENTENCE_LEN};

fuzz_target!(|data: &[u8]| {
    let split = data.first().map_or(0, |&b| usize::from(b)).min(data.len());
    let (a, b) = data.split_at(split);

    let mut framer = NmeaFramer::new();
    let mut check = |f: Framed<'_>| {
        if let Framed::Sentence { text, .. } = f {
            assert!(text.starts_with('$'));
            assert!(text.len() <= MAX_SENTENCE_LEN);
            assert!(text.bytes().all(|c| (0x20..0x7f).contains(&c)));
            let star = text.find('*').expect("checksummed");
            let sum = text.as_bytes()[1..star].iter().fold(0u8, |c, &x| c ^ x);
            assert_eq!(u8::from_str_radix(&text[star + 1..], 16).ok(), Some(sum));
        }
    };
    framer.feed(a, &mut check);
    framer.feed(b, &mut check);
    assert_eq!(framer.offset(), data.len() as u64);

    // The same ingestion as `scout nmea check` (default `[gps]` parameters).
    let summary = scout_gps::check_bytes("fuzz", data, &Default::default());
    assert!(summary.trusted <= summary.fixes);
    assert_eq!(
        summary.lines,
        data.iter().filter(|&&c| c == b'\n').count() as u64
            + u64::from(data.last().is_some_and(|&c| c != b'\n'))
    );
});
