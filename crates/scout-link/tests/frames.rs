//! Byte-exact frames (the expected bytes were computed by an independent reference
//! implementation of CRC-32C, COBS and postcard varints, not by this crate), resync after
//! corruption, and the limits.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

use proptest::prelude::*;
use scout_link::*;

fn enc<M: Message>(msg: &M) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    encode(msg, &mut buf).unwrap().to_vec()
}

/// Every outcome of feeding `input` (the crate's `feed_all` needs its `std` feature; these
/// tests run without it too).
fn feed_all<M: Message>(acc: &mut FrameAccumulator, mut input: &[u8]) -> Vec<Result<M, BadFrame>> {
    let mut out = Vec::new();
    loop {
        match acc.feed::<M>(input) {
            Feed::Pending => return out,
            Feed::Frame { msg, rest } => {
                out.push(Ok(msg));
                input = rest;
            }
            Feed::Bad { error, rest } => {
                out.push(Err(error));
                input = rest;
            }
        }
    }
}

fn sensors() -> BoardToHost {
    BoardToHost::Sensors(SensorFrame {
        seq: 42,
        board_time_ms: 123_456,
        compass_cdeg: Some(27_345),
        ultrasonic_mm: [1234, 0, 3999],
        electronics_ma: 812,
        motors_ma: 4730,
        battery_mv: 12_480,
    })
}

const SENSORS_WIRE: &[u8] = &[
    0x0c, 0x01, 0x2a, 0xc0, 0xc4, 0x07, 0x01, 0xd1, 0xd5, 0x01, 0xd2, 0x09, 0x0d, 0x9f, 0x1f, 0xd8,
    0x0c, 0xf4, 0x49, 0xc0, 0x61, 0x76, 0x87, 0x72, 0x7b, 0x00,
];

#[test]
fn host_to_board_frames_are_byte_exact() {
    assert_eq!(
        enc(&HostToBoard::Stop),
        [0x06, 0x01, 0x52, 0xd0, 0x16, 0xa0, 0x00]
    );
    assert_eq!(
        enc(&HostToBoard::Heartbeat { protocol: 1 }),
        [0x07, 0x02, 0x01, 0x3f, 0xc4, 0x4f, 0x24, 0x00]
    );
    let drive = HostToBoard::Drive(Drive {
        seq: 7,
        left_mm_s: 500,
        right_mm_s: -250,
        ttl_ms: 250,
    });
    assert_eq!(
        enc(&drive),
        [
            0x01, 0x0c, 0x07, 0xe8, 0x07, 0xf3, 0x03, 0xfa, 0x01, 0xe7, 0xca, 0xae, 0x8d, 0x00
        ]
    );
}

#[test]
fn board_to_host_frames_are_byte_exact() {
    let hello = BoardToHost::Hello(Hello {
        protocol: 1,
        firmware: FirmwareVersion {
            major: 1,
            minor: 2,
            patch: 3,
        },
    });
    assert_eq!(
        enc(&hello),
        [
            0x01, 0x09, 0x01, 0x01, 0x02, 0x03, 0xe9, 0x8d, 0x63, 0x09, 0x00
        ]
    );
    assert_eq!(enc(&sensors()), SENSORS_WIRE);
    let nmea = BoardToHost::Nmea(NmeaBytes::from_slice(b"$GPGGA").unwrap());
    assert_eq!(
        enc(&nmea),
        [
            0x0d, 0x02, 0x06, 0x24, 0x47, 0x50, 0x47, 0x47, 0x41, 0x01, 0x0a, 0xad, 0x04, 0x00
        ]
    );
    let fault = BoardToHost::Fault(Fault::WatchdogStop { last_seq: 99 });
    assert_eq!(
        enc(&fault),
        [0x02, 0x03, 0x06, 0x63, 0x9f, 0x03, 0xdc, 0xf8, 0x00]
    );
}

#[test]
fn the_crc_is_crc32c() {
    assert_eq!(CRC.checksum(b"123456789"), 0xE306_9283);
}

#[test]
fn frames_decode_from_any_split() {
    for split in 0..=SENSORS_WIRE.len() {
        let mut acc = FrameAccumulator::new();
        let (a, b) = SENSORS_WIRE.split_at(split);
        let mut got = feed_all::<BoardToHost>(&mut acc, a);
        got.extend(feed_all::<BoardToHost>(&mut acc, b));
        assert_eq!(got, vec![Ok(sensors())], "split at {split}");
    }
}

#[test]
fn postcards_own_crc_decoder_agrees() {
    let mut wire = enc(&sensors());
    wire.pop();
    let n = cobs::decode_in_place(&mut wire).unwrap();
    let msg: BoardToHost =
        postcard::de_flavors::crc::from_bytes_u32(&wire[..n], CRC.digest()).unwrap();
    assert_eq!(msg, sensors());
}

#[test]
fn each_bad_frame_is_reported_once_with_its_reason_and_offset() {
    let good = enc(&sensors());
    let mut crc_bad = good.clone();
    crc_bad[5] ^= 0x10;
    let mut wire = Vec::new();
    wire.extend(&crc_bad); // offset 0
    wire.extend(&good); // offset 26
    wire.extend([0x05, 0x01, 0x00]); // COBS code points past the end
    wire.extend([0x02, 0x01, 0x00]); // one byte: too short
    wire.extend([0u8; 3]); // idle fill: ignored
    wire.extend(vec![0x55; 500]);
    wire.push(0); // too long
    wire.extend(&good);
    let mut acc = FrameAccumulator::new();
    let got = feed_all::<BoardToHost>(&mut acc, &wire);
    let kinds: Vec<_> = got
        .iter()
        .map(|r| {
            r.as_ref()
                .map_err(|e| (e.offset, e.error.kind()))
                .map(|_| ())
        })
        .collect();
    assert_eq!(
        kinds,
        vec![
            Err((0, FrameErrorKind::Crc)),
            Ok(()),
            Err((52, FrameErrorKind::Cobs)),
            Err((55, FrameErrorKind::TooShort)),
            Err((61, FrameErrorKind::TooLong)),
            Ok(()),
        ]
    );
    let Err(e) = &got[4] else { panic!() };
    assert_eq!(e.len, 500);
    assert!(e.to_string().contains("too long: 500 bytes"), "{e}");
    assert_eq!(acc.offset(), wire.len() as u64);
}

/// A frame of `body` with a valid CRC, as a board of another protocol version might send.
fn raw_frame(body: &[u8]) -> Vec<u8> {
    let mut raw = body.to_vec();
    raw.extend(CRC.checksum(body).to_le_bytes());
    let mut wire = vec![0u8; raw.len() + 2];
    let n = cobs::encode(&raw, &mut wire);
    wire.truncate(n);
    wire.push(0);
    wire
}

fn rejection<M: Message>(body: &[u8]) -> FrameError {
    let got = feed_all::<M>(&mut FrameAccumulator::new(), &raw_frame(body));
    match &got[..] {
        [Err(e)] => e.error.clone(),
        other => panic!("{other:?}"),
    }
}

#[test]
fn an_unknown_variant_is_named() {
    // A board speaking a newer protocol: variant 9 with a valid CRC.
    let e = rejection::<BoardToHost>(&[0x09, 0x01]);
    assert_eq!(
        e,
        FrameError::UnknownVariant {
            direction: "board-to-host",
            enum_name: "message",
            variant: 9,
            known: 4
        }
    );
    assert_eq!(
        e.to_string(),
        "unknown board-to-host message variant 9 (this host knows 0 to 3)"
    );
    assert_eq!(e.kind(), FrameErrorKind::Decode);
    assert_eq!(
        rejection::<HostToBoard>(&[0x03]).to_string(),
        "unknown host-to-board message variant 3 (this host knows 0 to 2)"
    );
}

#[test]
fn an_unknown_variant_inside_a_message_is_named_too() {
    // Fault 9 (one past `Other`), and a `BadHostFrame` reason 7 (past `TrailingBytes`).
    assert_eq!(
        rejection::<BoardToHost>(&[0x03, 0x09]).to_string(),
        "unknown board-to-host Fault variant 9 (this host knows 0 to 8)"
    );
    assert_eq!(
        rejection::<BoardToHost>(&[0x03, 0x01, 0x07]).to_string(),
        "unknown board-to-host BadHostFrame reason variant 7 (this host knows 0 to 5)"
    );
    // A known variant with a bad field is a plain decode error (here: a `Hello` cut short).
    let e = rejection::<BoardToHost>(&[0x00, 0x01]);
    assert!(matches!(e, FrameError::Decode { .. }), "{e:?}");
}

#[test]
fn the_variant_counts_match_the_enums() {
    // The last variant of each enum encodes as its count minus one: the tables that name
    // unknown variants stay true when a variant is appended.
    let body = |m: &BoardToHost| {
        let mut buf = [0u8; MAX_MESSAGE_LEN];
        postcard::to_slice(m, &mut buf).unwrap().to_vec()
    };
    let last_fault = body(&BoardToHost::Fault(Fault::Other { code: 0 }));
    assert_eq!(u32::from(last_fault[0]), BoardToHost::VARIANTS - 1);
    let [fault, reason] = BoardToHost::INNER_ENUMS else {
        panic!("two inner enums")
    };
    assert_eq!(fault.path, [u32::from(last_fault[0])]);
    assert_eq!(u32::from(last_fault[1]), fault.variants - 1);
    let last_reason = body(&BoardToHost::Fault(Fault::BadHostFrame {
        reason: FrameErrorKind::TrailingBytes,
    }));
    assert_eq!(reason.path, [3, u32::from(last_reason[1])]);
    assert_eq!(u32::from(last_reason[2]), reason.variants - 1);
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let last_host = postcard::to_slice(&HostToBoard::Heartbeat { protocol: 1 }, &mut buf).unwrap();
    assert_eq!(u32::from(last_host[0]), HostToBoard::VARIANTS - 1);
}

#[test]
fn a_bad_host_frame_reason_is_one_varint_byte() {
    // `reason` is an enum, so postcard writes its variant index as a varint; with six
    // variants that is always one byte, the same as a raw `u8`.
    let fault = BoardToHost::Fault(Fault::BadHostFrame {
        reason: FrameErrorKind::Crc,
    });
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    assert_eq!(
        postcard::to_slice(&fault, &mut buf).unwrap(),
        [0x03, 0x01, 0x03]
    );
    assert_eq!(
        enc(&fault),
        [0x08, 0x03, 0x01, 0x03, 0x8a, 0x08, 0xb8, 0x8a, 0x00]
    );
}

#[test]
fn the_longest_message_fits_max_frame_len() {
    let full = BoardToHost::Nmea(NmeaBytes::from_slice(&[0u8; NMEA_CHUNK_MAX]).unwrap());
    let mut body = [0u8; 2 * MAX_MESSAGE_LEN];
    assert_eq!(
        postcard::to_slice(&full, &mut body).unwrap().len(),
        MAX_MESSAGE_LEN
    );
    let wire = enc(&full);
    assert!(
        wire.len() <= MAX_FRAME_LEN,
        "{} > {MAX_FRAME_LEN}",
        wire.len()
    );
    assert_eq!(
        feed_all::<BoardToHost>(&mut FrameAccumulator::new(), &wire),
        vec![Ok(full)]
    );
    let mut small = [0u8; 8];
    assert_eq!(
        encode(&sensors(), &mut small),
        Err(LinkError::BufferTooSmall { capacity: 8 })
    );
}

#[test]
fn an_nmea_chunk_longer_than_the_bound_is_rejected() {
    // Length prefix 129: one more than NMEA_CHUNK_MAX.
    let mut body = vec![0x02, 0x81, 0x01];
    body.extend([b'x'; 129]);
    let mut raw = body.clone();
    raw.extend(CRC.checksum(&body).to_le_bytes());
    let mut wire = vec![0u8; 200];
    let n = cobs::encode(&raw, &mut wire);
    wire.truncate(n);
    // The accumulator never holds it (too long for MAX_FRAME_LEN) ...
    let mut stream = wire.clone();
    stream.push(0);
    let got = feed_all::<BoardToHost>(&mut FrameAccumulator::new(), &stream);
    assert!(
        matches!(&got[..], [Err(e)] if e.error.kind() == FrameErrorKind::TooLong),
        "{got:?}"
    );
    // ... and decoding it from a bigger buffer still respects the heapless bound.
    let e = decode_frame::<BoardToHost>(&mut wire).unwrap_err();
    assert_eq!(e.kind(), FrameErrorKind::Decode, "{e}");
}

#[tokio::test]
async fn frames_written_to_an_async_stream_are_byte_exact() {
    use tokio::io::AsyncWriteExt;
    let mut mock = tokio_test::io::Builder::new()
        .write(&[0x06, 0x01, 0x52, 0xd0, 0x16, 0xa0, 0x00])
        .write(&[0x07, 0x02, 0x01, 0x3f, 0xc4, 0x4f, 0x24, 0x00])
        .build();
    mock.write_all(&enc(&HostToBoard::Stop)).await.unwrap();
    mock.write_all(&enc(&HostToBoard::Heartbeat { protocol: 1 }))
        .await
        .unwrap();
}

#[tokio::test]
async fn frames_read_from_an_async_stream_in_pieces_decode() {
    use tokio::io::AsyncReadExt;
    let mut mock = tokio_test::io::Builder::new()
        .read(&SENSORS_WIRE[..3])
        .read(&SENSORS_WIRE[3..20])
        .read(&SENSORS_WIRE[20..])
        .build();
    let mut acc = FrameAccumulator::new();
    let mut got = Vec::new();
    let mut buf = [0u8; 64];
    loop {
        let n = mock.read(&mut buf).await.unwrap();
        if n == 0 {
            break;
        }
        got.extend(feed_all::<BoardToHost>(&mut acc, &buf[..n]));
    }
    assert_eq!(got, vec![Ok(sensors())]);
}

fn any_board_msg() -> impl Strategy<Value = BoardToHost> {
    prop_oneof![
        (any::<u16>(), any::<[u8; 3]>()).prop_map(|(p, v)| BoardToHost::Hello(Hello {
            protocol: p,
            firmware: FirmwareVersion {
                major: v[0],
                minor: v[1],
                patch: v[2]
            }
        })),
        (
            any::<u32>(),
            any::<u32>(),
            any::<Option<u16>>(),
            any::<[u16; 3]>(),
            any::<i32>(),
            any::<i32>(),
            any::<u16>()
        )
            .prop_map(
                |(seq, t, c, us, e, m, b)| BoardToHost::Sensors(SensorFrame {
                    seq,
                    board_time_ms: t,
                    compass_cdeg: c,
                    ultrasonic_mm: us,
                    electronics_ma: e,
                    motors_ma: m,
                    battery_mv: b
                })
            ),
        proptest::collection::vec(any::<u8>(), 0..=NMEA_CHUNK_MAX)
            .prop_map(|v| BoardToHost::Nmea(NmeaBytes::from_slice(&v).unwrap())),
        any::<u32>().prop_map(|s| BoardToHost::Fault(Fault::WatchdogStop { last_seq: s })),
    ]
}

proptest! {
    #[test]
    fn every_message_round_trips(msg in any_board_msg()) {
        let wire = enc(&msg);
        prop_assert!(wire.len() <= MAX_FRAME_LEN);
        prop_assert_eq!(wire.iter().filter(|&&b| b == 0).count(), 1);
        prop_assert_eq!(feed_all::<BoardToHost>(&mut FrameAccumulator::new(), &wire), vec![Ok(msg)]);
    }

    /// Whatever happens inside one frame (bytes flipped, dropped, inserted, zeros included),
    /// every other frame still decodes, in order, and the damage is reported.
    #[test]
    fn corruption_always_resyncs(
        msgs in proptest::collection::vec(any_board_msg(), 2..6),
        victim in any::<prop::sample::Index>(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..8),
        chunk in 1usize..40,
    ) {
        let victim = victim.index(msgs.len());
        let mut wire = Vec::new();
        for (i, m) in msgs.iter().enumerate() {
            let mut f = enc(m);
            if i == victim {
                let delimiter = f.pop().unwrap();
                for (at, byte, op) in &edits {
                    match op {
                        0 if !f.is_empty() => { let at = at.index(f.len()); f[at] ^= byte | 1 }
                        1 if !f.is_empty() => { f.remove(at.index(f.len())); }
                        _ => f.insert(at.index(f.len() + 1), *byte),
                    }
                }
                f.push(delimiter);
            }
            wire.extend(f);
        }
        let mut acc = FrameAccumulator::new();
        let mut got = Vec::new();
        for c in wire.chunks(chunk) {
            got.extend(feed_all::<BoardToHost>(&mut acc, c));
        }
        let good: Vec<_> = got.iter().filter_map(|r| r.as_ref().ok().cloned()).collect();
        let bad = got.iter().filter(|r| r.is_err()).count();
        let mut expect = msgs.clone();
        expect.remove(victim);
        if good == msgs {
            // The edits happened to cancel out (e.g. the same byte removed and re-inserted).
            prop_assert_eq!(bad, 0);
        } else {
            prop_assert_eq!(&good, &expect, "got {:?}", got);
            prop_assert!(bad >= 1 && bad <= edits.len() + 1, "{} bad frames", bad);
        }
        prop_assert!(!acc.is_mid_frame());
    }

    /// Noise between frames (line noise, a board booting, a host joining mid-frame) costs
    /// no frame.
    #[test]
    fn noise_between_frames_costs_nothing(
        msgs in proptest::collection::vec(any_board_msg(), 1..5),
        noise in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..300), 5),
    ) {
        let mut wire = Vec::new();
        for (m, n) in msgs.iter().zip(&noise) {
            wire.extend(n);
            wire.push(0);
            wire.extend(enc(m));
        }
        let got = feed_all::<BoardToHost>(&mut FrameAccumulator::new(), &wire);
        let good: Vec<_> = got.into_iter().filter_map(Result::ok).collect();
        prop_assert_eq!(good, msgs);
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let mut acc = FrameAccumulator::new();
        let _ = feed_all::<BoardToHost>(&mut acc, &bytes);
        let _ = feed_all::<HostToBoard>(&mut acc, &bytes);
        prop_assert_eq!(acc.offset(), 2 * bytes.len() as u64);
    }
}
