//! Every telegram in `shared/fixtures/sick` decodes; field values are spot-checked against
//! the fixture README and `docs/laser.md`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

use scout_laser::DecodeError;
use scout_laser::cola::{Dialect, Framer};
use scout_laser::scandata::{LmdScanData, ScanOptions};
use scout_laser::telegram::Telegram;
use std::path::Path;

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.is_empty())
        .map(str::to_owned)
        .collect()
}

/// Every frame of a `.colab.hex` file, checked by the framer (one frame per line, nothing
/// left over).
fn colab_frames(path: &Path) -> Vec<Vec<u8>> {
    lines(path)
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let bytes = hex::decode(l.trim()).unwrap();
            let mut f = Framer::new(Dialect::B);
            f.push(&bytes);
            let fr = f
                .next_frame()
                .unwrap()
                .unwrap_or_else(|e| panic!("line {}: {e}", i + 1));
            let p = fr.payload.to_vec();
            assert!(
                f.next_frame().is_none(),
                "line {}: more than one frame",
                i + 1
            );
            p
        })
        .collect()
}

#[test]
fn tim781s_cola_b_capture_decodes_completely() {
    let Some(dir) = scout_types::fixtures::dir("sick") else {
        return;
    };
    let path = dir.join("sick_scan_xd/extracted/tim781s_20210125.colab.hex");
    let index = lines(&dir.join("sick_scan_xd/extracted/tim781s_20210125.index.tsv"));
    let frames = colab_frames(&path);
    assert_eq!(frames.len(), 277);
    let mut scans = 0;
    let mut last_counter: Option<u16> = None;
    for (i, p) in frames.iter().enumerate() {
        let t = Telegram::parse_payload(p, Dialect::B, 8).unwrap();
        // The index names the command of every line.
        let cols: Vec<&str> = index[i + 1].split('\t').collect();
        assert_eq!(
            (t.command_type, t.name),
            (cols[3], cols[4]),
            "line {}",
            i + 1
        );
        if t.is_scandata() {
            let s = LmdScanData::parse(&t).unwrap_or_else(|e| panic!("line {}: {e}", i + 1));
            scans += 1;
            assert_eq!(s.serial, 0x0119_FD06);
            assert_eq!(s.scan_frequency, 1500);
            assert_eq!(s.measurement_frequency, 162);
            let d = s.distances().unwrap();
            assert_eq!(d.values.len(), 811);
            assert_eq!(d.start_angle, -450_000);
            assert_eq!(d.step, 0xD05);
            let rssi = s.rssi().unwrap();
            assert_eq!((rssi.name, rssi.values.bits()), ("RSSI1", 16));
            assert_eq!(s.channels8().count(), 0);
            let time = s.time.unwrap();
            assert_eq!((time.year, time.month, time.day), (1970, 1, 1));
            assert_eq!((time.hour, time.minute), (10, 26));
            if let Some(c) = last_counter {
                assert_eq!(s.scan_counter, c.wrapping_add(1), "README: counter +1");
            }
            last_counter = Some(s.scan_counter);
        }
    }
    assert_eq!(scans, 140);
    // Spot check line 6: the firmware version reply.
    let t = Telegram::parse_payload(&frames[5], Dialect::B, 8).unwrap();
    assert_eq!(t.args_reader().string("version").unwrap(), "V3.13");
}

#[test]
fn tim781s_first_scan_offsets_match_the_docs() {
    let Some(dir) = scout_types::fixtures::dir("sick") else {
        return;
    };
    let first_scan = colab_frames(&dir.join("sick_scan_xd/extracted/tim781s_20210125.colab.hex"))
        .into_iter()
        .find(|p| p.starts_with(b"sSN LMDscandata"))
        .unwrap();
    // Time block of the first scan: 1970-01-01 10:26:35.433000 (`docs/laser.md`).
    let t = Telegram::parse_payload(&first_scan, Dialect::B, 8).unwrap();
    let s = LmdScanData::parse(&t).unwrap();
    assert_eq!(s.time.unwrap().microsecond, 433_000);
    let scan = s.to_scan(&ScanOptions::default(), tokio::time::Instant::now());
    assert_eq!(scan.ranges_m.len(), 811);
    // Start −45° SICK = −135° robot; step 0.3333°.
    assert!((scan.angle_min.0.to_degrees() + 135.0).abs() < 1e-9);
    assert!((scan.angle_step.0.to_degrees() - 0.3333).abs() < 1e-9);
    // DIST1 values start at frame offset 85, RSSI1 values at 1728 (`docs/laser.md`).
    let at = |off: usize| u16::from_be_bytes([first_scan[off - 8], first_scan[off - 7]]);
    assert_eq!(s.distances().unwrap().values.iter().next(), Some(at(85)));
    assert_eq!(s.rssi().unwrap().values.iter().next(), Some(at(1728)));
    assert!((scan.ranges_m[0] - f32::from(at(85)) / 1000.0).abs() < 1e-6);
}

#[test]
fn tim781s_pcapng_reassembly_decodes() {
    let Some(dir) = scout_types::fixtures::dir("sick") else {
        return;
    };
    let frames =
        colab_frames(&dir.join("sick_scan_xd/extracted/tim781s_20210106_test_pcapng.colab.hex"));
    assert_eq!(frames.len(), 16);
    for p in &frames {
        assert_eq!(p.len(), 3365);
        let t = Telegram::parse_payload(p, Dialect::B, 8).unwrap();
        let s = LmdScanData::parse(&t).unwrap();
        assert_eq!(s.distances().unwrap().values.len(), 811);
    }
}

fn colaa_scans(path: &Path) -> Vec<(String, Result<(), DecodeError>)> {
    lines(path)
        .into_iter()
        .map(|l| {
            let r = Telegram::parse_payload(l.as_bytes(), Dialect::A, 0).and_then(|t| {
                if t.is_scandata() {
                    LmdScanData::parse(&t).map(|_| ())
                } else {
                    Ok(())
                }
            });
            (l, r)
        })
        .collect()
}

#[test]
fn tim561_polled_capture_decodes() {
    let Some(dir) = scout_types::fixtures::dir("sick") else {
        return;
    };
    for (file, n) in [
        ("pysicktim/extracted/tim561_sim.colaa.txt", 51),
        ("pysicktim/extracted/tim561_demo_data_test.colaa.txt", 1),
    ] {
        let ls = lines(&dir.join(file));
        assert_eq!(ls.len(), n);
        for l in &ls {
            let t = Telegram::parse_payload(l.as_bytes(), Dialect::A, 0).unwrap();
            assert_eq!(t.command_type, "sRA");
            let s = LmdScanData::parse(&t).unwrap_or_else(|e| panic!("{file}: {e}"));
            assert_eq!(s.serial, 0x1078AAA);
            assert_eq!(s.device_name, Some("Daniyal"));
            assert_eq!(s.rssi(), None, "README: no RSSI");
            let d = s.distances().unwrap();
            assert_eq!(
                (d.values.len(), d.step, d.start_angle),
                (811, 0xD05, -450_000)
            );
            assert_eq!(s.measurement_frequency, 0xA2);
        }
    }
    // First telegram of sim.dat: counters 3E22 / 3E24, first distance 0x63E mm.
    let first = &lines(&dir.join("pysicktim/extracted/tim561_sim.colaa.txt"))[0];
    let t = Telegram::parse_payload(first.as_bytes(), Dialect::A, 0).unwrap();
    let s = LmdScanData::parse(&t).unwrap();
    assert_eq!((s.telegram_counter, s.scan_counter), (0x3E22, 0x3E24));
    assert_eq!(s.distances().unwrap().values.iter().next(), Some(0x63E));
    let scan = s.to_scan(&ScanOptions::default(), tokio::time::Instant::now());
    assert!((scan.ranges_m[0] - 1.598).abs() < 1e-6);
}

#[test]
fn tim55x_and_tim571_decode() {
    let Some(dir) = scout_types::fixtures::dir("sick") else {
        return;
    };
    let r = colaa_scans(&dir.join("robocup-positioning/tim55x_hardwaremock.colaa.txt"));
    assert_eq!(r.len(), 4);
    for (l, res) in &r {
        res.as_ref().unwrap_or_else(|e| panic!("{e}: {}", &l[..40]));
    }
    let t = Telegram::parse_payload(r[2].0.as_bytes(), Dialect::A, 0).unwrap();
    let s = LmdScanData::parse(&t).unwrap();
    assert_eq!(s.serial, 0x107375C);
    assert_eq!((s.telegram_counter, s.scan_counter), (0xE784, 0xE789));
    assert_eq!(s.device_name, Some("not defined"));
    let rssi = s.rssi().unwrap();
    assert_eq!(
        (rssi.name, rssi.values.bits(), rssi.values.len()),
        ("RSSI1", 8, 271)
    );
    assert_eq!(s.distances().unwrap().values.iter().next(), Some(0x1B8));

    let r = colaa_scans(&dir.join("osgar/tim571_restored.colaa.txt"));
    let t = Telegram::parse_payload(r[0].0.as_bytes(), Dialect::A, 0).unwrap();
    let s = LmdScanData::parse(&t).unwrap();
    assert_eq!(s.serial, 0x10A719E);
    assert_eq!(s.distances().unwrap().values.len(), 811);
    assert_eq!(s.device_name, Some("not defined"));
}

#[test]
fn tim310_partial_telegram_gives_a_precise_truncation_error() {
    let Some(dir) = scout_types::fixtures::dir("sick") else {
        return;
    };
    let line = &lines(&dir.join("sick_tim_issue86/tim310_partial_dist1.colaa.txt"))[0];
    let t = Telegram::parse_payload(line.as_bytes(), Dialect::A, 0).unwrap();
    let e = LmdScanData::parse(&t).unwrap_err();
    // Header 0..25, 271 DIST1 values 26..296, 8-bit count 297, RSSI1 header 298..303, and
    // 6 of 271 RSSI values 304..309: the telegram ends reading RSSI value 7, field 310.
    match &e {
        DecodeError::Truncated {
            offset,
            index,
            field,
        } => {
            assert_eq!(*index, 310, "{e}");
            assert_eq!(*field, "8-bit data");
            assert_eq!(*offset, line.trim_end().len());
        }
        _ => panic!("expected truncation, got {e}"),
    }
    // Its header still reads as README says.
    let mut r = t.args_reader();
    assert_eq!(r.u16("v").unwrap(), 1);
    assert_eq!(r.u16("d").unwrap(), 1);
    assert_eq!(r.u32("s").unwrap(), 0xB96518);
}
