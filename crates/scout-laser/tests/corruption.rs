//! proptest: any corruption of real frames never panics, and the framer resyncs so that the
//! good frames after the damage come out intact.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

use proptest::prelude::*;
use scout_laser::cola::{self, Dialect, Framer, MAX_FRAME};
use scout_laser::scandata::{LmdScanData, ScanOptions};
use scout_laser::telegram::Telegram;
use std::sync::OnceLock;

/// (CoLa A frames on the wire, CoLa B frames on the wire) from the fixtures.
type Frames = (Vec<Vec<u8>>, Vec<Vec<u8>>);

fn real_frames() -> Option<&'static Frames> {
    static FRAMES: OnceLock<Option<Frames>> = OnceLock::new();
    FRAMES
        .get_or_init(|| {
            let dir = scout_types::fixtures::dir("sick")?;
            let text = std::fs::read_to_string(
                dir.join("robocup-positioning/tim55x_hardwaremock.colaa.txt"),
            )
            .ok()?;
            let a = text
                .lines()
                .map(|l| {
                    let mut v = Vec::new();
                    cola::wrap_a(l.as_bytes(), &mut v);
                    v
                })
                .collect();
            let hex = std::fs::read_to_string(
                dir.join("sick_scan_xd/extracted/tim781s_20210125.colab.hex"),
            )
            .ok()?;
            // Some hand-shake frames and some scans.
            let b = hex
                .lines()
                .enumerate()
                .filter(|(i, _)| *i < 8 || (132..136).contains(i))
                .map(|(_, l)| hex::decode(l).unwrap())
                .collect();
            Some((a, b))
        })
        .as_ref()
}

#[derive(Debug, Clone)]
enum Damage {
    Flip(usize, u8),
    Insert(usize, u8),
    Delete(usize),
    Truncate(usize),
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Damage::Flip(i, b)),
        (
            any::<usize>(),
            prop_oneof![Just(2u8), Just(3u8), any::<u8>()]
        )
            .prop_map(|(i, b)| Damage::Insert(i, b)),
        any::<usize>().prop_map(Damage::Delete),
        any::<usize>().prop_map(Damage::Truncate),
    ]
}

fn apply(frame: &[u8], damages: &[Damage]) -> Vec<u8> {
    let mut f = frame.to_vec();
    for d in damages {
        if f.is_empty() {
            break;
        }
        let n = f.len();
        match *d {
            Damage::Flip(i, b) => f[i % n] ^= b | 1,
            Damage::Insert(i, b) => f.insert(i % (n + 1), b),
            Damage::Delete(i) => {
                f.remove(i % n);
            }
            Damage::Truncate(i) => f.truncate(i % n),
        }
    }
    f
}

/// Feeds `stream` in chunks and returns every good payload; decodes each on the way
/// (decoding must never panic either).
fn run(dialect: Dialect, stream: &[u8], chunks: &[usize]) -> Vec<Vec<u8>> {
    let mut framer = Framer::new(dialect);
    let mut good = Vec::new();
    let mut rest = stream;
    let mut k = 0;
    while !rest.is_empty() {
        let n = chunks[k % chunks.len()].clamp(1, rest.len());
        k += 1;
        framer.push(&rest[..n]);
        rest = &rest[n..];
        while let Some(r) = framer.next_frame() {
            if let Ok(frame) = r {
                if let Ok(t) = Telegram::parse(&frame)
                    && t.is_scandata()
                    && let Ok(s) = LmdScanData::parse(&t)
                {
                    let _ = s.to_scan(&ScanOptions::default(), tokio::time::Instant::now());
                }
                good.push(frame.payload.to_vec());
            }
        }
    }
    good
}

fn check(dialect: Dialect, frames: &[Vec<u8>], pick: usize, damages: &[Damage], chunks: &[usize]) {
    let victim = &frames[pick % frames.len()];
    let mut stream = apply(victim, damages);
    // Enough good frames after the damage that even a corrupted CoLa B length (up to the
    // largest frame accepted) has been passed.
    let mut tail = Vec::new();
    let mut expected = Vec::new();
    while tail.len() < MAX_FRAME + 2 * 4096 || expected.len() < 3 {
        let f = &frames[(pick + expected.len() + 1) % frames.len()];
        tail.extend_from_slice(f);
        expected.push(f.clone());
    }
    stream.extend_from_slice(&tail);
    let good = run(dialect, &stream, chunks);
    let payload = |f: &Vec<u8>| match dialect {
        Dialect::A => f[1..f.len() - 1].to_vec(),
        Dialect::B => f[8..f.len() - 1].to_vec(),
    };
    // The last good frames all come out, in order.
    let want: Vec<Vec<u8>> = expected.iter().rev().take(3).rev().map(payload).collect();
    assert!(good.len() >= 3);
    assert_eq!(&good[good.len() - 3..], &want[..]);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn corrupted_cola_a_never_panics_and_resyncs(
        pick in any::<usize>(),
        damages in prop::collection::vec(damage(), 1..6),
        chunks in prop::collection::vec(1usize..3000, 1..8),
    ) {
        let Some((a, _)) = real_frames() else { return Ok(()) };
        check(Dialect::A, a, pick, &damages, &chunks);
    }

    #[test]
    fn corrupted_cola_b_never_panics_and_resyncs(
        pick in any::<usize>(),
        damages in prop::collection::vec(damage(), 1..6),
        chunks in prop::collection::vec(1usize..5000, 1..8),
    ) {
        let Some((_, b)) = real_frames() else { return Ok(()) };
        check(Dialect::B, b, pick, &damages, &chunks);
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..4096)) {
        for d in [Dialect::A, Dialect::B] {
            let _ = run(d, &bytes, &[7, 100, 1]);
            let _ = Telegram::parse_payload(&bytes, d, 0).map(|t| LmdScanData::parse(&t).is_ok());
        }
    }
}
