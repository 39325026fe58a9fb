//! `[laser]`: the SICK scanner and how to reach it. Owned by `scout-laser`.

use super::{ConfigIssue, ParamSpec};
use serde::{Deserialize, Serialize};

/// Where the scanner is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LaserTransport {
    /// A TiM3xx on USB (0x19A2:0x5001).
    #[default]
    Usb,
    /// A TiM5xx/7xx, LMS1xx/5xx on TCP (port 2112).
    Tcp,
}

/// Which CoLa dialect to speak on TCP (USB is always CoLa A... or B, as the device answers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColaDialect {
    /// ASCII, STX … ETX.
    #[default]
    A,
    /// Binary, 0x02020202 magic, length, XOR checksum.
    B,
}

/// Stream continuously (`sEN LMDscandata 1`) or ask for each scan (`sRN LMDscandata`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScanMode {
    #[default]
    Stream,
    Poll,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LaserConfig {
    pub transport: LaserTransport,
    /// USB serial number to pick one of several scanners; empty = the first found.
    pub usb_serial: String,
    /// host:port for TCP.
    pub tcp_addr: String,
    pub cola: ColaDialect,
    pub mode: ScanMode,
    /// Ranges beyond this are treated as no echo, m.
    pub max_range_m: f64,
    /// The scanner is mounted upside down (beams run clockwise).
    pub upside_down: bool,
    /// TCP connect timeout, s.
    pub connect_timeout_s: f64,
    /// Reply timeout for one request, s.
    pub reply_timeout_s: f64,
    /// First reconnect delay, s (doubles up to `backoff_max_s`).
    pub backoff_initial_s: f64,
    /// Longest reconnect delay, s.
    pub backoff_max_s: f64,
    /// Poll mode: time between two `sRN LMDscandata` requests, s (a TiM scans at 15 Hz).
    pub poll_interval_s: f64,
    /// Streaming: a scan is stale (reported, and the stream restarted) after this long
    /// without a new one, s.
    pub stale_after_s: f64,
}

impl Default for LaserConfig {
    fn default() -> Self {
        Self {
            transport: LaserTransport::Usb,
            usb_serial: String::new(),
            tcp_addr: "192.168.0.1:2112".into(),
            cola: ColaDialect::A,
            mode: ScanMode::Stream,
            max_range_m: 4.0,
            upside_down: false,
            connect_timeout_s: 2.0,
            reply_timeout_s: 1.0,
            backoff_initial_s: 0.2,
            backoff_max_s: 5.0,
            poll_interval_s: 1.0 / 15.0,
            stale_after_s: 0.5,
        }
    }
}

impl LaserConfig {
    pub(super) fn check(&self, issues: &mut Vec<ConfigIssue>) {
        if let Some(issue) =
            super::backoff_issue("laser", self.backoff_initial_s, self.backoff_max_s)
        {
            issues.push(issue);
        }
    }
}

pub(super) const SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "laser.max_range_m",
        min: 0.1,
        max: 100.0,
        unit: "m",
        doc: "ranges beyond this count as no echo",
        live: true,
    },
    ParamSpec {
        key: "laser.connect_timeout_s",
        min: 0.05,
        max: 60.0,
        unit: "s",
        doc: "TCP connect timeout",
        live: false,
    },
    ParamSpec {
        key: "laser.reply_timeout_s",
        min: 0.05,
        max: 60.0,
        unit: "s",
        doc: "reply timeout for one request",
        live: false,
    },
    ParamSpec {
        key: "laser.backoff_initial_s",
        min: 0.01,
        max: 60.0,
        unit: "s",
        doc: "first reconnect delay",
        live: false,
    },
    ParamSpec {
        key: "laser.backoff_max_s",
        min: 0.01,
        max: 600.0,
        unit: "s",
        doc: "longest reconnect delay",
        live: false,
    },
    ParamSpec {
        key: "laser.poll_interval_s",
        min: 0.01,
        max: 10.0,
        unit: "s",
        doc: "poll mode: time between two scan requests",
        live: false,
    },
    ParamSpec {
        key: "laser.stale_after_s",
        min: 0.05,
        max: 60.0,
        unit: "s",
        doc: "a scan older than this is stale; the stream is restarted",
        live: false,
    },
];
