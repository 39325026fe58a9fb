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
    /// Most Foxglove connections at once; one more is closed at once and counted.
    pub foxglove_max_clients: u32,
    /// State messages per second to each dashboard client, Hz.
    pub rate_hz: f64,
    /// Most dashboard clients at once.
    pub max_clients: u32,
    /// Most open connections to the dashboard, HTTP and WebSocket together; one more is closed
    /// at once and counted.
    pub max_connections: u32,
    /// Most open dashboard connections from one client: an IPv4 address, or an IPv6 /64.
    pub max_connections_per_ip: u32,
    /// Time a client has to send a request's header, which is also how long an idle
    /// keep-alive connection stays open, s.
    pub header_timeout_s: f64,
    /// Time a request may take, body included, before it is answered 408, s.
    pub request_timeout_s: f64,
    /// Largest command accepted, as an HTTP body or a WebSocket message, KiB.
    pub max_command_kib: u32,
}

impl Default for TelemetryConfig {
    fn default() -> Self {
        Self {
            http_bind: "127.0.0.1:8080".into(),
            token: String::new(),
            foxglove: true,
            foxglove_bind: "127.0.0.1:8765".into(),
            foxglove_allow_remote: false,
            foxglove_max_clients: 8,
            rate_hz: 15.0,
            max_clients: 64,
            max_connections: 128,
            max_connections_per_ip: 32,
            header_timeout_s: 5.0,
            request_timeout_s: 10.0,
            max_command_kib: 64,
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
        // One client's share cannot exceed the whole. WebSocket clients hold their
        // connections for good and are never displaced, so they must leave room for HTTP:
        // with as many WebSockets as connections, a page load or an e-stop sent by POST
        // could never get in.
        if self.max_clients >= self.max_connections {
            issues.push(ConfigIssue::Inconsistent {
                keys: "telemetry.max_clients, telemetry.max_connections".into(),
                message: format!(
                    "max_clients ({}) must be below max_connections ({}), to leave room for \
                     HTTP requests such as an e-stop",
                    self.max_clients, self.max_connections
                ),
            });
        }
        if self.max_connections_per_ip > self.max_connections {
            issues.push(ConfigIssue::Inconsistent {
                keys: "telemetry.max_connections_per_ip, telemetry.max_connections".into(),
                message: format!(
                    "max_connections_per_ip ({}) must be at most max_connections ({})",
                    self.max_connections_per_ip, self.max_connections
                ),
            });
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
        key: "telemetry.foxglove_max_clients",
        min: 1.0,
        max: 256.0,
        unit: "",
        doc: "most Foxglove connections at once",
        live: false,
    },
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
        key: "telemetry.max_connections",
        min: 1.0,
        max: 65_536.0,
        unit: "",
        doc: "most open dashboard connections, HTTP and WebSocket",
        live: false,
    },
    ParamSpec {
        key: "telemetry.max_connections_per_ip",
        min: 1.0,
        max: 65_536.0,
        unit: "",
        doc: "most open dashboard connections from one IP address",
        live: false,
    },
    ParamSpec {
        key: "telemetry.header_timeout_s",
        min: 0.5,
        max: 300.0,
        unit: "s",
        doc: "time to send a request header; idle keep-alive connections close after it",
        live: false,
    },
    ParamSpec {
        key: "telemetry.request_timeout_s",
        min: 0.5,
        max: 600.0,
        unit: "s",
        doc: "time a request may take, body included",
        live: false,
    },
    ParamSpec {
        key: "telemetry.max_command_kib",
        min: 1.0,
        max: 1024.0,
        unit: "KiB",
        doc: "largest command, HTTP body or WebSocket message",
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

#[cfg(test)]
mod tests {
    use crate::config::{Config, ConfigIssue};

    #[test]
    fn more_clients_than_connections_is_refused_by_name() {
        let mut c = Config::default();
        assert!(c.check().is_empty());
        c.telemetry.max_connections = 16;
        let issues = c.check();
        let keys: Vec<_> = issues
            .iter()
            .filter_map(|i| match i {
                ConfigIssue::Inconsistent { keys, .. } => Some(keys.as_str()),
                _ => None,
            })
            .collect();
        assert_eq!(
            keys,
            [
                "telemetry.max_clients, telemetry.max_connections",
                "telemetry.max_connections_per_ip, telemetry.max_connections"
            ],
            "{issues:?}"
        );
        assert!(
            issues[0]
                .to_string()
                .contains("max_clients (64) must be below max_connections (16)"),
            "{}",
            issues[0]
        );
        // As many WebSockets as connections would leave no room for an e-stop by HTTP.
        let mut c = Config::default();
        c.telemetry.max_connections = c.telemetry.max_clients;
        assert_eq!(c.check().len(), 1, "{:?}", c.check());
    }
}
