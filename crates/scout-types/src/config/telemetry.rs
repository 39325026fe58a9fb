//! `[telemetry]` and `[record]`: the dashboard, Foxglove and MCAP. Owned by `scout-telemetry`.

use super::{ConfigIssue, ParamSpec};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TelemetryConfig {
    /// Web dashboard address.
    pub http_bind: String,
    /// Bearer token required for every request; empty = none (loopback only, otherwise one
    /// is generated at start).
    pub token: String,
    /// Serve the Foxglove WebSocket protocol.
    pub foxglove: bool,
    pub foxglove_bind: String,
    /// Allow a non-loopback Foxglove bind (the protocol has no authentication).
    pub foxglove_allow_remote: bool,
    /// State messages per second to each dashboard client, Hz.
    pub rate_hz: f64,
    /// Most dashboard clients at once.
    pub max_clients: u32,
}

impl Default for TelemetryConfig {
    fn default() -> Self {
        Self {
            http_bind: "127.0.0.1:8080".into(),
            token: String::new(),
            foxglove: true,
            foxglove_bind: "127.0.0.1:8765".into(),
            foxglove_allow_remote: false,
            rate_hz: 15.0,
            max_clients: 64,
        }
    }
}

impl TelemetryConfig {
    pub(super) fn check(&self, issues: &mut Vec<ConfigIssue>) {
        for (key, addr) in [
            ("telemetry.http_bind", &self.http_bind),
            ("telemetry.foxglove_bind", &self.foxglove_bind),
        ] {
            if addr.parse::<std::net::SocketAddr>().is_err() {
                issues.push(ConfigIssue::Invalid {
                    key: key.into(),
                    message: format!("{addr:?} is not an address like 127.0.0.1:8080"),
                });
            }
        }
    }
}

/// `[record]`: MCAP recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecordConfig {
    /// Record every run.
    pub enabled: bool,
    /// Folder for recordings.
    pub dir: String,
    /// Start a new file after this size, MB.
    pub max_file_mb: f64,
}

impl Default for RecordConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            dir: "recordings".into(),
            max_file_mb: 256.0,
        }
    }
}

pub(super) const SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "telemetry.rate_hz",
        min: 0.5,
        max: 60.0,
        unit: "Hz",
        doc: "state messages per second per client",
        live: false,
    },
    ParamSpec {
        key: "telemetry.max_clients",
        min: 1.0,
        max: 1024.0,
        unit: "",
        doc: "most dashboard clients at once",
        live: false,
    },
    ParamSpec {
        key: "record.max_file_mb",
        min: 1.0,
        max: 100_000.0,
        unit: "MB",
        doc: "rotate recordings after this size",
        live: false,
    },
];
