//! Health counters each actor publishes about itself on a `watch` channel.
//!
//! Rule of the project: bad input is rejected with a clear message **and counted here**, so a
//! user can see on the dashboard that the laser cable produces garbage, not only in a log.

use crate::Stamp;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Error counts by kind (`"checksum"`, `"truncated"`, ...), and the last message of each.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorCounts {
    pub counts: BTreeMap<String, u64>,
    /// The most recent error message, for the status line.
    pub last_message: Option<String>,
}

impl ErrorCounts {
    /// Counts one error of `kind`, remembering its message.
    pub fn record(&mut self, kind: &str, message: impl Into<String>) {
        *self.counts.entry(kind.to_owned()).or_insert(0) += 1;
        self.last_message = Some(message.into());
    }

    /// All errors together.
    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }
}

/// Connection state of a device transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkState {
    #[default]
    Connecting,
    Connected,
    /// Waiting before the next reconnect attempt.
    Backoff,
    /// The device was found but cannot be used (wrong firmware, incompatible protocol).
    Refused,
    Closed,
}

/// Health of the laser driver.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LaserHealth {
    pub state: LinkState,
    /// Device identity, once known ("TiM310 V2.10 s/n 12345678").
    pub device: Option<String>,
    pub scans: u64,
    /// Scans lost, from gaps in the device's scan counter.
    pub counter_gaps: u64,
    pub errors: ErrorCounts,
    pub reconnects: u64,
    #[serde(skip)]
    pub last_scan: Option<Stamp>,
}

/// Health of the ARM board link.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkHealth {
    pub state: LinkState,
    /// Board firmware, once the handshake is done.
    pub board: Option<String>,
    pub frames_good: u64,
    /// Frames from the board that were rejected, all kinds together.
    pub frames_bad: u64,
    /// The rejected frames by kind ("crc", "cobs", "too-long", "too-short", "decode",
    /// "trailing-bytes") and the last one's error text.
    #[serde(default)]
    pub bad_frames: ErrorCounts,
    /// Link errors (connect, handshake, silence, refusal), the board's own reports
    /// ("board-fault") and sensor-frame anomalies.
    pub errors: ErrorCounts,
    pub reconnects: u64,
    pub drive_frames_sent: u64,
    #[serde(skip)]
    pub last_frame: Option<Stamp>,
}

/// Health of GPS ingestion.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GpsHealth {
    pub sentences: u64,
    pub errors: ErrorCounts,
    pub fixes: u64,
    pub trusted_fixes: u64,
    /// Rejected fixes by reason ("hdop", "jump", "satellites", ...).
    pub rejected: ErrorCounts,
    pub trusted: bool,
    /// The connection of a source that has its own (`gps.source` "serial" or "gpsd"); `None`
    /// when the NMEA comes over the board link, whose health is the link's.
    #[serde(default)]
    pub source: Option<GpsSourceHealth>,
}

/// Health of the GPS source's own connection: the serial port, or the gpsd client.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GpsSourceHealth {
    pub state: LinkState,
    /// What is being read: "gpsd 127.0.0.1:2947", "serial /dev/ttyACM0".
    pub source: String,
    /// What the other end reports, once known: gpsd's version and its receivers ("gpsd
    /// 3.22, /dev/ttyACM0"); `None` for a serial port.
    pub device: Option<String>,
    /// Errors by kind, with the last one's text: "serial" (the port would not open), "io"
    /// (it failed or closed), "gpsd" (gpsd unreachable, or its connection failed or closed),
    /// "gpsd_reply" (a reply that refuses what was asked, or is not one).
    pub errors: ErrorCounts,
    pub reconnects: u64,
    /// gpsd's own JSON lines (version, devices, watch): recognised and kept out of the NMEA
    /// ingestion, so they never count as bad sentences.
    pub replies: u64,
}

/// Health of the telemetry server (commands refused, clients).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TelemetryHealth {
    pub clients: u32,
    pub commands_ok: u64,
    pub commands_refused: ErrorCounts,
    /// State messages dropped because a client was slow.
    pub dropped_states: u64,
    /// Command replies dropped because a client's writer was stuck (the commands were
    /// applied). E-stop and resume replies are never dropped.
    pub dropped_replies: u64,
    /// Dashboard connections open now, HTTP and WebSocket.
    pub connections: u32,
    /// Connections closed at once by kind: `max_connections` (the server is full and every
    /// connection busy), `max_connections_per_ip` (that client has its share).
    pub connections_refused: ErrorCounts,
    /// Connections without a request in progress, closed to make room for a new one when
    /// the server was full.
    pub displaced: u64,
    /// Clients dropped for taking too long: a request header or a request (dashboard), a
    /// WebSocket client that took no message within the send timeout, a Foxglove handshake.
    pub timed_out: u64,
    /// Entries of the cores' journal lost from the recording because its writer fell
    /// behind: `scout replay` stops at the first loss.
    pub journal_dropped: u64,
}
