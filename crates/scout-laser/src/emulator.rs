//! A SICK TiM device model, for the simulator, the tests and standalone use.
//!
//! [`TimEmulator`] is sans-I/O: request bytes in, reply bytes out ([`TimEmulator::feed`]),
//! and LMDscandata telegrams built from given ranges ([`TimEmulator::scan`]). It answers the
//! start-up sequence like the real devices in `shared/fixtures/sick` (`sRI0`,
//! `sRN DeviceIdent`, `SerialNumber`, `FirmwareVersion`, `SCdevicestate`, `SetAccessMode`,
//! `EIHstCola`, `LMCstartmeas`, `Run`, `LocationName`, `ODoprh`, `ODpwrc`,
//! `LMPoutputRange`, `sEN/sRN LMDscandata`), each reply in the dialect of its request,
//! and `sFA` for anything else. A TiM3xx model with firmware ≥ V2.50 behaves like the real
//! detection-only firmware: it acknowledges `sEN LMDscandata 1` but never sends a scan.
//!
//! Two ways to run it on a byte stream:
//! - [`serve`]: the simulator decides when a scan happens (15 Hz of *virtual* time) and
//!   sends an [`EmulatedScan`]; the emulator writes it **at the moment it is received** when
//!   the host has enabled streaming, and keeps it as the answer to the next poll.
//! - [`serve_at_rate`]: standalone, scans at a fixed rate (15 Hz) or as fast as the stream
//!   takes them. [`listen_tcp`] puts that on a TCP port (a TiM on 2112).
//!
//! Faults: [`ScanFault`] per scan (garbage before it, a corrupted telegram, a lost scan, a
//! dropped connection), or [`EmulatorOptions::garbage_every`] for steady line noise.

use crate::cola::{self, Dialect, Framer};
use crate::session::firmware_lacks_ranging;
use crate::telegram::{self, Arg, Telegram};
use scout_types::io::BoxDuplex;
use std::io;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::mpsc;

/// How the emulated device presents itself.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorOptions {
    /// `DeviceIdent` type, e.g. `TiM310`.
    pub model: String,
    /// Firmware version, e.g. `V2.10`. A `TiM3…` model with ≥ V2.50 never sends scans.
    pub firmware: String,
    /// Device serial (telegram header; `SerialNumber` in decimal).
    pub serial: u32,
    /// Scan frequency put in the telegrams, Hz.
    pub scan_frequency_hz: f64,
    /// `SCdevicestate`: 0 busy, 1 ready, 2 error.
    pub device_state: u8,
    /// Device name block of the telegrams (`None`: flag 0, as on a TiM310).
    pub device_name: Option<String>,
    /// Add an 8-bit RSSI1 channel (constant value) to every scan.
    pub rssi: bool,
    /// Inject garbage bytes before every n-th streamed scan.
    pub garbage_every: Option<u32>,
}

impl Default for EmulatorOptions {
    /// A TiM310 with a measuring firmware.
    fn default() -> Self {
        Self {
            model: "TiM310".into(),
            firmware: "V2.10".into(),
            serial: 0x00B9_6518,
            scan_frequency_hz: 15.0,
            device_state: 1,
            device_name: None,
            rssi: false,
            garbage_every: None,
        }
    }
}

/// A fault to inject with one scan.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScanFault {
    /// These bytes go on the wire before the telegram.
    Garbage(Vec<u8>),
    /// The telegram goes out with one byte damaged (CoLa B: the checksum fails; CoLa A: a
    /// value is no longer hex).
    Corrupt,
    /// The scan is lost: nothing is sent, but the scan counter advances.
    Lost,
    /// The device drops the connection instead of sending this scan ([`serve`] returns).
    Disconnect,
}

/// One scan to emulate.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatedScan {
    /// Distances in mm, beam 0 first; 0 = no echo.
    pub ranges_mm: Vec<u16>,
    /// SICK angle of beam 0, 1/10000° (−450000 = −45°).
    pub start_angle: i32,
    /// Angle between beams, 1/10000° (10000 = 1°).
    pub step: u16,
    pub fault: Option<ScanFault>,
}

impl EmulatedScan {
    /// A TiM310 scan: 271 values expected, start −45°, step 1°.
    pub fn tim310(ranges_mm: Vec<u16>) -> Self {
        Self {
            ranges_mm,
            start_angle: -450_000,
            step: 10_000,
            fault: None,
        }
    }

    /// The same scan with a fault.
    pub fn with_fault(mut self, fault: ScanFault) -> Self {
        self.fault = Some(fault);
        self
    }
}

/// What [`TimEmulator::scan`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanOutcome {
    /// Written to `out`.
    Sent,
    /// Kept for polling only (streaming is off, or the firmware has no ranging).
    Stored,
    /// The host should be disconnected ([`ScanFault::Disconnect`]).
    Disconnect,
}

/// The sans-I/O device model. See the module documentation.
#[derive(Debug)]
pub struct TimEmulator {
    opts: EmulatorOptions,
    framer: Framer,
    /// The dialect of the `sEN LMDscandata 1` that switched streaming on.
    streaming: Option<Dialect>,
    latest: Option<EmulatedScan>,
    telegram_counter: u16,
    scan_counter: u16,
    time_us: u32,
    streamed: u64,
    requests: u64,
}

impl TimEmulator {
    pub fn new(opts: EmulatorOptions) -> Self {
        Self {
            opts,
            framer: Framer::auto(),
            streaming: None,
            latest: None,
            telegram_counter: 0,
            scan_counter: 0,
            time_us: 0x653C_3EEE,
            streamed: 0,
            requests: 0,
        }
    }

    /// Whether the host has switched streaming on.
    pub fn is_streaming(&self) -> bool {
        self.streaming.is_some()
    }

    /// Requests received so far.
    pub fn requests(&self) -> u64 {
        self.requests
    }

    /// Handles request bytes from the host; appends the replies to `out`.
    pub fn feed(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        self.framer.push(bytes);
        let mut requests = Vec::new();
        while let Some(r) = self.framer.next_frame() {
            // Garbage (e.g. the NUL some hosts send after ETX) is ignored, as a device does.
            if let Ok(f) = r {
                requests.push((f.dialect, f.payload.to_vec()));
            }
        }
        for (dialect, payload) in requests {
            self.requests += 1;
            match Telegram::parse_payload(&payload, dialect, 0) {
                Ok(t) => self.answer(&t, out),
                Err(_) => sfa(dialect, 0x0C, out),
            }
        }
    }

    fn answer(&mut self, t: &Telegram<'_>, out: &mut Vec<u8>) {
        let d = t.dialect;
        let mut args = t.args_reader();
        let reply = |ty: &str, name: &str, a: &[Arg<'_>], out: &mut Vec<u8>| {
            telegram::encode(d, ty, name, a, out)
        };
        let o = &self.opts;
        match (t.command_type, t.name) {
            ("sRI", "0") => reply(
                "sRA",
                "0",
                &[Arg::Str(&o.model), Arg::Str(&o.firmware)],
                out,
            ),
            ("sRN", "DeviceIdent") => reply(
                "sRA",
                "DeviceIdent",
                &[Arg::Str(&o.model), Arg::Str(&o.firmware)],
                out,
            ),
            ("sRN", "SerialNumber") => {
                let s = o.serial.to_string();
                reply("sRA", "SerialNumber", &[Arg::Str(&s)], out);
            }
            ("sRN", "FirmwareVersion") => {
                reply("sRA", "FirmwareVersion", &[Arg::Str(&o.firmware)], out)
            }
            ("sRN", "SCdevicestate") => {
                reply("sRA", "SCdevicestate", &[Arg::U8(o.device_state)], out)
            }
            ("sRN", "LocationName") => {
                reply("sRA", "LocationName", &[Arg::Str("not defined")], out)
            }
            ("sRN", "ODoprh") => reply("sRA", "ODoprh", &[Arg::U32(0x068C)], out),
            ("sRN", "ODpwrc") => reply("sRA", "ODpwrc", &[Arg::U32(0x79)], out),
            ("sRN", "LMPoutputRange") => {
                let (start, step, n) = self.geometry();
                let end = start + i32::from(step) * (n.max(1) as i32 - 1);
                reply(
                    "sRA",
                    "LMPoutputRange",
                    &[
                        Arg::U16(1),
                        Arg::U32(u32::from(step)),
                        Arg::I32Hex(start),
                        Arg::I32Hex(end),
                    ],
                    out,
                );
            }
            ("sMN", "SetAccessMode") => reply("sAN", "SetAccessMode", &[Arg::U8(1)], out),
            // As in the TiM781S capture: `sWA EIHstCola ` with its trailing space.
            ("sWN", "EIHstCola") => reply("sWA", "EIHstCola", &[Arg::Raw(b"")], out),
            ("sWN", name) if name == "LMPoutputRange" || name == "LMDscandatacfg" => {
                reply("sWA", name, &[Arg::Raw(b"")], out)
            }
            ("sMN", "LMCstartmeas") => reply("sAN", "LMCstartmeas", &[Arg::U8(0)], out),
            ("sMN", "LMCstopmeas") => reply("sAN", "LMCstopmeas", &[Arg::U8(0)], out),
            ("sMN", "Run") => reply("sAN", "Run", &[Arg::U8(1)], out),
            ("sMN", "mSCreboot") => reply("sAN", "mSCreboot", &[], out),
            ("sEN", "LMDscandata") => match args.u8("on") {
                Ok(on @ (0 | 1)) => {
                    self.streaming = (on == 1).then_some(d);
                    reply("sEA", "LMDscandata", &[Arg::U8(on)], out);
                }
                _ => sfa(d, 0x04, out),
            },
            ("sRN", "LMDscandata") => {
                let scan = self
                    .latest
                    .clone()
                    .unwrap_or_else(|| EmulatedScan::tim310(vec![0; 271]));
                if !firmware_lacks_ranging(&self.opts.model, &self.opts.firmware) {
                    self.scandata("sRA", d, &scan, out);
                }
            }
            ("sRN" | "sWN", _) => sfa(d, 0x03, out),
            ("sMN", _) => sfa(d, 0x02, out),
            ("sEN", _) => sfa(d, 0x0F, out),
            _ => sfa(d, 0x0C, out),
        }
    }

    fn geometry(&self) -> (i32, u16, usize) {
        match &self.latest {
            Some(s) => (s.start_angle, s.step, s.ranges_mm.len()),
            None => (-450_000, 10_000, 271),
        }
    }

    /// A new scan happened on the device. When streaming is on, its `sSN LMDscandata`
    /// telegram (and any fault) goes to `out`; it is kept as the answer to the next poll.
    pub fn scan(&mut self, scan: &EmulatedScan, out: &mut Vec<u8>) -> ScanOutcome {
        if scan.fault == Some(ScanFault::Disconnect) {
            return ScanOutcome::Disconnect;
        }
        self.scan_counter = self.scan_counter.wrapping_add(1);
        let period = 1e6 / self.opts.scan_frequency_hz.max(0.1);
        self.time_us = self.time_us.wrapping_add(period as u32);
        let mut kept = scan.clone();
        kept.fault = None;
        self.latest = Some(kept);
        let Some(dialect) = self.streaming else {
            return ScanOutcome::Stored;
        };
        if firmware_lacks_ranging(&self.opts.model, &self.opts.firmware) {
            return ScanOutcome::Stored;
        }
        self.streamed += 1;
        if let Some(n) = self.opts.garbage_every
            && n > 0
            && self.streamed.is_multiple_of(u64::from(n))
        {
            out.extend_from_slice(b"\x00\xffline noise\x03\x00");
        }
        match &scan.fault {
            Some(ScanFault::Lost) => return ScanOutcome::Sent,
            Some(ScanFault::Garbage(g)) => out.extend_from_slice(g),
            _ => {}
        }
        let start = out.len();
        self.scandata("sSN", dialect, scan, out);
        if scan.fault == Some(ScanFault::Corrupt) {
            // A byte in the middle of the distances: 'G' is not hex; in CoLa B the XOR fails.
            let i = start + (out.len() - start) / 2;
            out[i] = b'G';
        }
        ScanOutcome::Sent
    }

    /// Appends an LMDscandata telegram (`sSN` streamed or `sRA` polled) for `scan` with the
    /// current counters.
    pub fn scandata(
        &mut self,
        command_type: &str,
        dialect: Dialect,
        scan: &EmulatedScan,
        out: &mut Vec<u8>,
    ) {
        self.telegram_counter = self.telegram_counter.wrapping_add(1);
        let step_deg = f64::from(scan.step.max(1)) / 10_000.0;
        let freq = (self.opts.scan_frequency_hz * 100.0).round() as u32;
        let meas = (self.opts.scan_frequency_hz * 360.0 / step_deg / 100.0).round() as u32;
        let n = u16::try_from(scan.ranges_mm.len()).unwrap_or(u16::MAX);
        let header = ScanHeader {
            serial: self.opts.serial,
            telegram_counter: self.telegram_counter,
            scan_counter: self.scan_counter,
            time_since_start_us: self.time_us,
            time_of_transmission_us: self.time_us.wrapping_add(4000),
            scan_frequency: freq,
            measurement_frequency: meas,
            start_angle: scan.start_angle,
            step: scan.step,
        };
        let values = &scan.ranges_mm[..usize::from(n)];
        encode_scandata(
            dialect,
            command_type,
            &header,
            values,
            self.opts.rssi,
            self.opts.device_name.as_deref(),
            out,
        );
    }
}

/// The header values of an LMDscandata telegram to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScanHeader {
    pub serial: u32,
    pub telegram_counter: u16,
    pub scan_counter: u16,
    pub time_since_start_us: u32,
    pub time_of_transmission_us: u32,
    /// 1/100 Hz.
    pub scan_frequency: u32,
    /// 100 Hz.
    pub measurement_frequency: u32,
    pub start_angle: i32,
    pub step: u16,
}

/// Builds one framed LMDscandata telegram: a DIST1 channel (scale 1, offset 0), optionally
/// an 8-bit RSSI1 channel, the optional device name, no position, comment, time or event.
pub fn encode_scandata(
    dialect: Dialect,
    command_type: &str,
    h: &ScanHeader,
    ranges_mm: &[u16],
    rssi: bool,
    device_name: Option<&str>,
    out: &mut Vec<u8>,
) {
    let n = ranges_mm.len() as u16;
    let mut args: Vec<Arg<'_>> = Vec::with_capacity(40 + 2 * ranges_mm.len());
    args.extend_from_slice(&[
        Arg::U16(1),
        Arg::U16(1),
        Arg::U32(h.serial),
        Arg::U8(0),
        Arg::U8(0),
        Arg::U16(h.telegram_counter),
        Arg::U16(h.scan_counter),
        Arg::U32(h.time_since_start_us),
        Arg::U32(h.time_of_transmission_us),
        Arg::U8(0),
        Arg::U8(0),
        Arg::U8(0),
        Arg::U8(0),
        Arg::U16(0),
        Arg::U32(h.scan_frequency),
        Arg::U32(h.measurement_frequency),
        Arg::U16(0),
        Arg::U16(1),
    ]);
    let channel = |name: &'static str, args: &mut Vec<Arg<'_>>| {
        args.extend_from_slice(&[
            Arg::Raw(name.as_bytes()),
            Arg::F32(1.0),
            Arg::F32(0.0),
            Arg::I32Hex(h.start_angle),
            Arg::U16(h.step),
            Arg::U16(n),
        ]);
    };
    channel("DIST1", &mut args);
    args.extend(ranges_mm.iter().map(|&r| Arg::U16(r)));
    if rssi {
        args.push(Arg::U16(1));
        channel("RSSI1", &mut args);
        args.extend(
            ranges_mm
                .iter()
                .map(|&r| Arg::U8(if r == 0 { 0 } else { 0xC8 })),
        );
    } else {
        args.push(Arg::U16(0));
    }
    args.push(Arg::U16(0)); // position
    match device_name {
        Some(name) => {
            args.push(Arg::U16(1));
            args.push(Arg::Str(name));
        }
        None => args.push(Arg::U16(0)),
    }
    args.extend_from_slice(&[Arg::U16(0), Arg::U16(0), Arg::U16(0)]); // comment, time, event
    telegram::encode(dialect, command_type, "LMDscandata", &args, out);
}

fn sfa(d: Dialect, code: u16, out: &mut Vec<u8>) {
    match d {
        Dialect::A => telegram::encode(d, "sFA", "", &[Arg::U16(code)], out),
        Dialect::B => {
            // `sFA` + u16 without a space, as in the LMS511 capture.
            let mut p = b"sFA".to_vec();
            p.extend_from_slice(&code.to_be_bytes());
            cola::wrap_b(&p, out);
        }
    }
}

async fn write_out(stream: &mut BoxDuplex, out: &mut Vec<u8>) -> io::Result<()> {
    if !out.is_empty() {
        stream.write_all(out).await?;
        stream.flush().await?;
        out.clear();
    }
    Ok(())
}

/// Runs the emulator on `stream`, writing a telegram for every [`EmulatedScan`] from
/// `scans` the moment it arrives (when the host enabled streaming; polls get the latest).
///
/// Returns `Ok(())` when the host closes the connection or a scan carries
/// [`ScanFault::Disconnect`] (the stream is dropped: the host sees the device go away).
/// When `scans` closes, it goes on answering requests until the host hangs up.
pub async fn serve(
    mut stream: BoxDuplex,
    mut scans: mpsc::Receiver<EmulatedScan>,
    opts: EmulatorOptions,
) -> io::Result<()> {
    let mut emu = TimEmulator::new(opts);
    let mut buf = vec![0u8; 4096];
    let mut out = Vec::with_capacity(8192);
    let mut scans_open = true;
    loop {
        tokio::select! {
            biased;
            r = stream.read(&mut buf) => match r? {
                0 => return Ok(()),
                n => emu.feed(&buf[..n], &mut out),
            },
            s = scans.recv(), if scans_open => match s {
                Some(scan) => {
                    if emu.scan(&scan, &mut out) == ScanOutcome::Disconnect {
                        return Ok(());
                    }
                }
                None => scans_open = false,
            },
        }
        write_out(&mut stream, &mut out).await?;
    }
}

/// How often [`serve_at_rate`] scans.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rate {
    /// A fixed scan frequency (a TiM: 15 Hz), on `tokio::time`.
    Hz(f64),
    /// As fast as the stream takes the telegrams (throughput tests).
    AsFastAsPossible,
}

/// Runs the emulator standalone: a new scan from `next_scan(k)` (k = 0, 1, ...) at `rate`,
/// streamed when the host enabled it. Returns when the host closes the connection.
pub async fn serve_at_rate(
    mut stream: BoxDuplex,
    mut next_scan: impl FnMut(u64) -> EmulatedScan + Send,
    rate: Rate,
    opts: EmulatorOptions,
) -> io::Result<()> {
    let mut emu = TimEmulator::new(opts);
    let mut buf = vec![0u8; 4096];
    let mut out = Vec::with_capacity(8192);
    let period = match rate {
        Rate::Hz(hz) => {
            Duration::try_from_secs_f64(1.0 / hz.max(0.01)).unwrap_or(Duration::from_millis(67))
        }
        Rate::AsFastAsPossible => Duration::from_millis(1),
    };
    let mut interval = tokio::time::interval(period);
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut k = 0u64;
    loop {
        let fast = rate == Rate::AsFastAsPossible && emu.is_streaming();
        tokio::select! {
            biased;
            r = stream.read(&mut buf) => match r? {
                0 => return Ok(()),
                n => emu.feed(&buf[..n], &mut out),
            },
            _ = interval.tick(), if !fast => {
                if emu.scan(&next_scan(k), &mut out) == ScanOutcome::Disconnect {
                    return Ok(());
                }
                k += 1;
            }
            _ = std::future::ready(()), if fast => {
                if emu.scan(&next_scan(k), &mut out) == ScanOutcome::Disconnect {
                    return Ok(());
                }
                k += 1;
            }
        }
        write_out(&mut stream, &mut out).await?;
    }
}

/// Serves emulated TiMs on a TCP listener (one task per connection), scanning at `rate`
/// with the same ranges every time. Runs until the listener fails.
pub async fn listen_tcp(
    listener: tokio::net::TcpListener,
    ranges_mm: Vec<u16>,
    rate: Rate,
    opts: EmulatorOptions,
) -> io::Result<()> {
    loop {
        let (sock, peer) = listener.accept().await?;
        sock.set_nodelay(true)?;
        tracing::info!(target: "scout_laser", "emulated TiM: connection from {peer}");
        let scan = EmulatedScan::tim310(ranges_mm.clone());
        let opts = opts.clone();
        tokio::spawn(async move {
            let r = serve_at_rate(Box::new(sock), move |_| scan.clone(), rate, opts).await;
            if let Err(e) = r {
                tracing::info!(target: "scout_laser", "emulated TiM: {peer}: {e}");
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scandata::LmdScanData;

    fn replies(emu: &mut TimEmulator, req: &[u8]) -> Vec<(Dialect, Vec<u8>)> {
        let mut out = Vec::new();
        emu.feed(req, &mut out);
        let mut f = Framer::auto();
        f.push(&out);
        let mut v = Vec::new();
        while let Some(Ok(fr)) = f.next_frame() {
            v.push((fr.dialect, fr.payload.to_vec()));
        }
        v
    }

    #[test]
    fn answers_like_the_tim781s_capture_in_cola_b() {
        let mut emu = TimEmulator::new(EmulatorOptions {
            firmware: "V3.13".into(),
            model: "TiM781S".into(),
            ..Default::default()
        });
        let mut req = Vec::new();
        cola::wrap_b(b"sWN EIHstCola \x01", &mut req);
        assert_eq!(
            replies(&mut emu, &req),
            vec![(Dialect::B, b"sWA EIHstCola ".to_vec())]
        );
        req.clear();
        cola::wrap_b(b"sRN FirmwareVersion", &mut req);
        assert_eq!(
            replies(&mut emu, &req),
            vec![(Dialect::B, b"sRA FirmwareVersion \x00\x05V3.13".to_vec())]
        );
        req.clear();
        cola::wrap_b(b"sRN field000", &mut req);
        assert_eq!(
            replies(&mut emu, &req),
            vec![(Dialect::B, b"sFA\x00\x03".to_vec())]
        );
    }

    #[test]
    fn streams_decodable_scans_in_both_dialects() {
        for d in [Dialect::A, Dialect::B] {
            let mut emu = TimEmulator::new(EmulatorOptions {
                rssi: true,
                device_name: Some("not defined".into()),
                ..Default::default()
            });
            let mut req = Vec::new();
            telegram::encode(d, "sEN", "LMDscandata", &[Arg::U8(1)], &mut req);
            let r = replies(&mut emu, &req);
            assert_eq!(r.len(), 1);
            let ranges: Vec<u16> = (0..271).map(|i| (i * 10) as u16).collect();
            let mut out = Vec::new();
            assert_eq!(
                emu.scan(&EmulatedScan::tim310(ranges.clone()), &mut out),
                ScanOutcome::Sent
            );
            let mut f = Framer::new(d);
            f.push(&out);
            let fr = f.next_frame().unwrap().unwrap();
            let t = Telegram::parse(&fr).unwrap();
            let s = LmdScanData::parse(&t).unwrap();
            assert_eq!(s.scan_counter, 1);
            assert_eq!(s.measurement_frequency, 0x36);
            assert_eq!(s.device_name, Some("not defined"));
            assert_eq!(
                s.distances().unwrap().values.iter().collect::<Vec<_>>(),
                ranges
            );
            assert_eq!(s.rssi().unwrap().values.len(), 271);
        }
    }

    #[test]
    fn detection_only_firmware_sends_no_scans() {
        let mut emu = TimEmulator::new(EmulatorOptions {
            model: "TiM361".into(),
            firmware: "V2.59".into(),
            ..Default::default()
        });
        let r = replies(&mut emu, b"\x02sEN LMDscandata 1\x03");
        assert_eq!(r[0].1, b"sEA LMDscandata 1");
        let mut out = Vec::new();
        assert_eq!(
            emu.scan(&EmulatedScan::tim310(vec![500; 271]), &mut out),
            ScanOutcome::Stored
        );
        assert!(out.is_empty());
    }
}
