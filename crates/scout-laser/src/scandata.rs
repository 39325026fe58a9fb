//! The LMDscandata parser: walks the telegram by its counts (encoders, channels, flags), never
//! by counting tokens, in CoLa A and CoLa B alike, and checks it as `docs/laser.md`
//! ("Plausibility checks") says. [`LmdScanData::parse`] borrows the telegram and allocates nothing;
//! [`LmdScanData::to_scan`] makes the robot-frame [`Scan`] (one allocation: its ranges).

use crate::error::DecodeError;
use crate::telegram::{ArgReader, Telegram, Values};
use scout_types::angle::sick_deg_to_robot_rad;
use scout_types::{Meters, Radians, Scan, ScanDeviceInfo, Stamp};

/// Most channels of one width accepted (an LMS5xx with 5 echoes has DIST1..5 and RSSI1..5).
pub const MAX_CHANNELS: usize = 10;
/// Most encoders accepted.
pub const MAX_ENCODERS: usize = 4;

/// One data channel: its header and its values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Channel<'a> {
    /// `DIST1`, `DIST2` (echoes), `RSSI1`, ...
    pub name: &'a str,
    pub scale: f32,
    pub offset: f32,
    /// Angle of the first value, 1/10000 degree, SICK frame (0° right, 90° ahead).
    pub start_angle: i32,
    /// Angle between values, 1/10000 degree.
    pub step: u16,
    pub values: Values<'a>,
}

impl Channel<'_> {
    pub fn start_deg(&self) -> f64 {
        f64::from(self.start_angle) / 10_000.0
    }
    pub fn step_deg(&self) -> f64 {
        f64::from(self.step) / 10_000.0
    }
    /// A raw value after scale and offset (mm for a DIST channel). 0 stays 0 (no echo).
    #[inline]
    pub fn scaled(&self, raw: u16) -> f32 {
        if raw == 0 {
            0.0
        } else {
            f32::from(raw) * self.scale + self.offset
        }
    }
}

/// An encoder block.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Encoder {
    pub position: u32,
    pub speed: u16,
}

/// The optional position block (LMS1xx/5xx telegram listing; no capture has one).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Position {
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub rot_x: f32,
    pub rot_y: f32,
    pub rot_z: f32,
    pub rotation_type: u8,
}

/// The optional time block (device clock, not synchronised unless set).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DeviceTime {
    pub year: u16,
    pub month: u8,
    pub day: u8,
    pub hour: u8,
    pub minute: u8,
    pub second: u8,
    pub microsecond: u32,
}

/// The optional event block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventInfo<'a> {
    pub kind: &'a str,
    pub encoder_position: u32,
    pub time_us: u32,
    pub angle: i32,
}

/// Every field of one LMDscandata telegram (`docs/laser.md`, "LMDscandata fields"),
/// borrowing the telegram.
#[derive(Debug, Clone, PartialEq)]
pub struct LmdScanData<'a> {
    /// `sSN` (streamed) or `sRA` (polled).
    pub command_type: &'a str,
    /// Telegram format version (not the firmware).
    pub version: u16,
    pub device_number: u16,
    pub serial: u32,
    pub device_status: [u8; 2],
    pub telegram_counter: u16,
    pub scan_counter: u16,
    pub time_since_start_us: u32,
    pub time_of_transmission_us: u32,
    pub input_status: [u8; 2],
    pub output_status: [u8; 2],
    /// Reserved / layer angle; 0 for a single-layer scanner.
    pub layer_angle: i16,
    /// 1/100 Hz.
    pub scan_frequency: u32,
    /// 100 Hz. Old TiM3xx firmware reports nonsense here; only informative.
    pub measurement_frequency: u32,
    encoders: [Encoder; MAX_ENCODERS],
    n_encoders: usize,
    channels16: [Option<Channel<'a>>; MAX_CHANNELS],
    n16: usize,
    channels8: [Option<Channel<'a>>; MAX_CHANNELS],
    n8: usize,
    pub position: Option<Position>,
    pub device_name: Option<&'a str>,
    pub comment: Option<&'a str>,
    pub time: Option<DeviceTime>,
    pub event: Option<EventInfo<'a>>,
}

/// How to turn a telegram into a robot-frame [`Scan`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanOptions {
    /// Mirror the scan for a scanner mounted upside down.
    pub upside_down: bool,
    /// Ranges beyond this become "no echo" (0), and it is the scan's `max_range`.
    pub max_range_m: f64,
}

impl Default for ScanOptions {
    fn default() -> Self {
        Self {
            upside_down: false,
            max_range_m: f64::INFINITY,
        }
    }
}

fn implausible(r: &ArgReader<'_>, problem: String) -> DecodeError {
    DecodeError::Implausible {
        offset: r.offset(),
        index: r.index(),
        problem,
    }
}

fn flag(r: &mut ArgReader<'_>, field: &'static str) -> Result<bool, DecodeError> {
    let (off, idx) = (r.offset(), r.index());
    match r.u16(field)? {
        0 => Ok(false),
        1 => Ok(true),
        v => Err(DecodeError::BadField {
            offset: off,
            index: idx,
            field,
            problem: format!("flag is {v}, expected 0 or 1"),
        }),
    }
}

/// Where the driver's hot path wants the DIST1 ranges decoded to, during the parse.
struct RangeSink<'s> {
    out: &'s mut Vec<f32>,
    max_mm: f32,
    filled: bool,
}

/// A raw DIST value to a range in metres: scale and offset, 0 and beyond `max_mm` = no echo.
#[inline]
fn range_m(raw: u16, scale: f32, offset: f32, max_mm: f32) -> f32 {
    let mm = f32::from(raw) * scale + offset;
    if raw != 0 && mm > 0.0 && mm <= max_mm {
        mm * 0.001
    } else {
        0.0
    }
}

fn channel<'a>(
    r: &mut ArgReader<'a>,
    bits: u8,
    sink: &mut Option<RangeSink<'_>>,
) -> Result<Channel<'a>, DecodeError> {
    let name = r.fixed_name(5, "channel name")?;
    let scale = r.f32("scale factor")?;
    let offset = r.f32("scale offset")?;
    let start_angle = r.i32("start angle")?;
    let step = r.u16("angular step")?;
    let count = usize::from(r.u16("number of data")?);
    let field = if bits == 16 {
        "16-bit data"
    } else {
        "8-bit data"
    };
    let values = match sink {
        Some(s) if bits == 16 && name == "DIST1" && !s.filled => {
            s.filled = true;
            s.out.reserve_exact(count);
            let max_mm = s.max_mm;
            r.values_into(count, bits, field, s.out, |raw| {
                range_m(raw, scale, offset, max_mm)
            })?
        }
        _ => r.values(count, bits, field)?,
    };
    Ok(Channel {
        name,
        scale,
        offset,
        start_angle,
        step,
        values,
    })
}

impl<'a> LmdScanData<'a> {
    /// Parses and checks the arguments of an `sSN/sRA LMDscandata` telegram.
    pub fn parse(t: &Telegram<'a>) -> Result<Self, DecodeError> {
        Self::parse_inner(t, &mut None)
    }

    fn parse_inner(
        t: &Telegram<'a>,
        sink: &mut Option<RangeSink<'_>>,
    ) -> Result<Self, DecodeError> {
        if t.name != "LMDscandata" || !(t.command_type == "sSN" || t.command_type == "sRA") {
            return Err(DecodeError::NotScandata {
                command: t.command(),
            });
        }
        let mut r = t.args_reader();
        let version = r.u16("version number")?;
        let device_number = r.u16("device number")?;
        let serial = r.u32("serial number")?;
        let device_status = [r.u8("device status")?, r.u8("device status")?];
        let telegram_counter = r.u16("telegram counter")?;
        let scan_counter = r.u16("scan counter")?;
        let time_since_start_us = r.u32("time since start-up")?;
        let time_of_transmission_us = r.u32("time of transmission")?;
        let input_status = [r.u8("input status")?, r.u8("input status")?];
        let output_status = [r.u8("output status")?, r.u8("output status")?];
        let layer_at = (r.offset(), r.index());
        let layer_angle = r.i16("layer angle")?;
        let scan_frequency = r.u32("scan frequency")?;
        let measurement_frequency = r.u32("measurement frequency")?;

        let n_enc_at = (r.offset(), r.index());
        let n_encoders = usize::from(r.u16("number of encoders")?);
        if n_encoders > MAX_ENCODERS {
            return Err(DecodeError::BadField {
                offset: n_enc_at.0,
                index: n_enc_at.1,
                field: "number of encoders",
                problem: format!("{n_encoders} encoders, at most {MAX_ENCODERS} supported"),
            });
        }
        let mut encoders = [Encoder::default(); MAX_ENCODERS];
        for e in encoders.iter_mut().take(n_encoders) {
            e.position = r.u32("encoder position")?;
            e.speed = r.u16("encoder speed")?;
        }

        let mut channels16 = [None; MAX_CHANNELS];
        let mut channels8 = [None; MAX_CHANNELS];
        let mut counts = [0usize; 2];
        for (slot, (list, bits)) in [(&mut channels16, 16u8), (&mut channels8, 8u8)]
            .into_iter()
            .enumerate()
        {
            let at = (r.offset(), r.index());
            let field = if bits == 16 {
                "number of 16-bit channels"
            } else {
                "number of 8-bit channels"
            };
            let n = usize::from(r.u16(field)?);
            if n > MAX_CHANNELS {
                return Err(DecodeError::BadField {
                    offset: at.0,
                    index: at.1,
                    field,
                    problem: format!("{n} channels, at most {MAX_CHANNELS} supported"),
                });
            }
            for c in list.iter_mut().take(n) {
                *c = Some(channel(&mut r, bits, sink)?);
            }
            counts[slot] = n;
        }

        let position = if flag(&mut r, "position flag")? {
            Some(Position {
                x: r.f32("position x")?,
                y: r.f32("position y")?,
                z: r.f32("position z")?,
                rot_x: r.f32("rotation x")?,
                rot_y: r.f32("rotation y")?,
                rot_z: r.f32("rotation z")?,
                rotation_type: r.u8("rotation type")?,
            })
        } else {
            None
        };
        let device_name = if flag(&mut r, "device name flag")? {
            Some(r.string("device name")?)
        } else {
            None
        };
        let comment = if flag(&mut r, "comment flag")? {
            Some(r.string("comment")?)
        } else {
            None
        };
        let time = if flag(&mut r, "time flag")? {
            Some(DeviceTime {
                year: r.u16("year")?,
                month: r.u8("month")?,
                day: r.u8("day")?,
                hour: r.u8("hour")?,
                minute: r.u8("minute")?,
                second: r.u8("second")?,
                microsecond: r.u32("microsecond")?,
            })
        } else {
            None
        };
        let event = if flag(&mut r, "event flag")? {
            Some(EventInfo {
                kind: r.fixed_name(4, "event type")?,
                encoder_position: r.u32("event encoder position")?,
                time_us: r.u32("event time")?,
                angle: r.i32("event angle")?,
            })
        } else {
            None
        };
        r.finish()?;

        let scan = Self {
            command_type: t.command_type,
            version,
            device_number,
            serial,
            device_status,
            telegram_counter,
            scan_counter,
            time_since_start_us,
            time_of_transmission_us,
            input_status,
            output_status,
            layer_angle,
            scan_frequency,
            measurement_frequency,
            encoders,
            n_encoders,
            channels16,
            n16: counts[0],
            channels8,
            n8: counts[1],
            position,
            device_name,
            comment,
            time,
            event,
        };
        scan.check(&r, layer_at)?;
        Ok(scan)
    }

    /// The plausibility checks: single layer, a DIST1 channel, every channel as long as it,
    /// and `(n−1)·step` within one turn.
    fn check(&self, r: &ArgReader<'_>, layer_at: (usize, usize)) -> Result<(), DecodeError> {
        if self.layer_angle != 0 {
            return Err(DecodeError::Implausible {
                offset: layer_at.0,
                index: layer_at.1,
                problem: format!(
                    "layer angle {} is not 0: multi-layer scanners are not supported",
                    self.layer_angle
                ),
            });
        }
        let Some(dist) = self.distances() else {
            return Err(implausible(r, "no DIST1 16-bit channel".into()));
        };
        let n = dist.values.len();
        if n == 0 {
            return Err(implausible(r, "DIST1 has no values".into()));
        }
        if let Some(c) = self
            .channels16()
            .chain(self.channels8())
            .find(|c| c.values.len() != n)
        {
            return Err(implausible(
                r,
                format!(
                    "channel {} has {} values, DIST1 has {n}",
                    c.name,
                    c.values.len()
                ),
            ));
        }
        if dist.step == 0 {
            return Err(implausible(r, "angular step is 0".into()));
        }
        let span = (n as u64 - 1) * u64::from(dist.step);
        if span > 3_600_000 {
            return Err(implausible(
                r,
                format!("{n} values × {}° exceed 360°", dist.step_deg()),
            ));
        }
        Ok(())
    }

    /// The 16-bit channels in telegram order.
    pub fn channels16(&self) -> impl Iterator<Item = &Channel<'a>> + '_ {
        self.channels16[..self.n16].iter().flatten()
    }

    /// The 8-bit channels in telegram order.
    pub fn channels8(&self) -> impl Iterator<Item = &Channel<'a>> + '_ {
        self.channels8[..self.n8].iter().flatten()
    }

    /// Every channel, 16-bit first.
    pub fn channels(&self) -> impl Iterator<Item = &Channel<'a>> + '_ {
        self.channels16().chain(self.channels8())
    }

    /// The encoder blocks.
    pub fn encoders(&self) -> &[Encoder] {
        &self.encoders[..self.n_encoders]
    }

    /// The first-echo distance channel (`DIST1`).
    pub fn distances(&self) -> Option<&Channel<'a>> {
        self.channels16().find(|c| c.name == "DIST1")
    }

    /// The first RSSI channel, 16- or 8-bit.
    pub fn rssi(&self) -> Option<&Channel<'a>> {
        self.channels().find(|c| c.name.starts_with("RSSI"))
    }

    /// The scan frequency in Hz.
    pub fn scan_frequency_hz(&self) -> f64 {
        f64::from(self.scan_frequency) / 100.0
    }

    /// The device counters for a [`Scan`].
    pub fn device_info(&self) -> ScanDeviceInfo {
        ScanDeviceInfo {
            serial: self.serial,
            telegram_counter: self.telegram_counter,
            scan_counter: self.scan_counter,
            time_since_start_us: self.time_since_start_us,
            time_of_transmission_us: self.time_of_transmission_us,
            scan_frequency_hz: self.scan_frequency_hz(),
        }
    }

    /// The robot-frame scan (robot angle = SICK angle − 90°), received at `stamp`.
    pub fn to_scan(&self, opts: &ScanOptions, stamp: Stamp) -> Scan {
        let mut ranges = Vec::new();
        if let Some(d) = self.distances() {
            let max_mm = (opts.max_range_m * 1000.0) as f32;
            ranges.reserve_exact(d.values.len());
            d.values
                .map_into(&mut ranges, |raw| range_m(raw, d.scale, d.offset, max_mm));
        }
        self.scan_with(opts, stamp, ranges)
    }

    fn scan_with(&self, opts: &ScanOptions, stamp: Stamp, ranges_m: Vec<f32>) -> Scan {
        let (angle_min, angle_step) = match self.distances() {
            Some(d) => {
                let step = d.step_deg().to_radians();
                (
                    sick_deg_to_robot_rad(d.start_deg(), opts.upside_down),
                    if opts.upside_down { -step } else { step },
                )
            }
            None => (0.0, 0.0),
        };
        Scan {
            stamp,
            angle_min: Radians(angle_min),
            angle_step: Radians(angle_step),
            ranges_m,
            max_range: Meters(opts.max_range_m),
            device: self.device_info(),
        }
    }
}

/// Frame → telegram → checked scan → robot-frame [`Scan`], in one call.
pub fn decode_scan(
    frame: &crate::cola::Frame<'_>,
    opts: &ScanOptions,
    stamp: Stamp,
) -> Result<Scan, DecodeError> {
    let t = Telegram::parse(frame)?;
    scan_from_telegram(&t, opts, stamp)
}

/// A checked LMDscandata telegram → robot-frame [`Scan`], decoding DIST1 into the scan's
/// ranges as soon as it is checked (one allocation).
pub fn scan_from_telegram(
    t: &Telegram<'_>,
    opts: &ScanOptions,
    stamp: Stamp,
) -> Result<Scan, DecodeError> {
    let mut ranges = Vec::new();
    let mut sink = Some(RangeSink {
        out: &mut ranges,
        max_mm: (opts.max_range_m * 1000.0) as f32,
        filled: false,
    });
    let s = LmdScanData::parse_inner(t, &mut sink)?;
    Ok(s.scan_with(opts, stamp, ranges))
}
