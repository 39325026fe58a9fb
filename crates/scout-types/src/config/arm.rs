//! `[arm]`: the link to the ARM board. Owned by `scout-arm`.

use super::{ConfigIssue, ParamSpec};
use serde::{Deserialize, Serialize};

/// How the board is reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmTransport {
    #[default]
    Serial,
    /// The board is the TCP server, as in the seed.
    Tcp,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmConfig {
    pub transport: ArmTransport,
    pub serial_path: String,
    pub serial_baud: u32,
    pub tcp_addr: String,
    /// TCP connect (and handshake) timeout, s.
    pub connect_timeout_s: f64,
    /// The board stops the motors when no drive command arrives within this, ms.
    pub drive_ttl_ms: u32,
    /// The drive repeat, ms: a drive command goes out when its wheel speeds change, and the
    /// command in force again each time this long has passed since the last drive frame,
    /// whether the board's sensor frames come or not. The repeat only matters when decisions
    /// stop changing the wheels or stop coming: at 80 ms it stays just above the 15 Hz
    /// decision period (67 ms), so while decisions flow it adds no frame between them, and
    /// two frames in a row may still be lost within the default 250 ms TTL (at 50 ms: three,
    /// for 15 more frames and wake-ups a second). Must be below drive_ttl_ms; at most half
    /// of it lets a lost frame pass without a watchdog stop.
    pub drive_repeat_ms: u32,
    pub backoff_initial_s: f64,
    pub backoff_max_s: f64,
    /// The link counts as lost when no valid frame arrived for this long, ms (the board sends
    /// a sensor frame every 50 ms).
    pub link_timeout_ms: u32,
}

impl Default for ArmConfig {
    fn default() -> Self {
        Self {
            transport: ArmTransport::Serial,
            serial_path: "/dev/ttyUSB0".into(),
            serial_baud: 115_200,
            tcp_addr: "192.168.0.2:5000".into(),
            connect_timeout_s: 2.0,
            drive_ttl_ms: 250,
            drive_repeat_ms: 80,
            backoff_initial_s: 0.2,
            backoff_max_s: 5.0,
            link_timeout_ms: 500,
        }
    }
}

impl ArmConfig {
    pub(super) fn check(&self, issues: &mut Vec<ConfigIssue>) {
        if let Some(issue) = super::backoff_issue("arm", self.backoff_initial_s, self.backoff_max_s)
        {
            issues.push(issue);
        }
        // The board stops the motors when no drive command came for the TTL: a repeat that is
        // not shorter than that could never keep it driving.
        if self.drive_repeat_ms >= self.drive_ttl_ms {
            issues.push(ConfigIssue::Inconsistent {
                keys: "arm.drive_repeat_ms, arm.drive_ttl_ms".into(),
                message: format!(
                    "drive_repeat_ms ({} ms) must be below drive_ttl_ms ({} ms), or the board's \
                     watchdog stops the motors between two commands",
                    self.drive_repeat_ms, self.drive_ttl_ms
                ),
            });
        }
    }
}

pub(super) const SPECS: &[ParamSpec] = &[
    ParamSpec {
        key: "arm.serial_baud",
        min: 1200.0,
        max: 4_000_000.0,
        unit: "baud",
        doc: "board serial baud rate",
        live: false,
    },
    ParamSpec {
        key: "arm.connect_timeout_s",
        min: 0.05,
        max: 60.0,
        unit: "s",
        doc: "connect and handshake timeout",
        live: false,
    },
    ParamSpec {
        key: "arm.drive_ttl_ms",
        min: 20.0,
        max: 5000.0,
        unit: "ms",
        doc: "board watchdog: stop without a drive command for this long",
        live: false,
    },
    ParamSpec {
        key: "arm.drive_repeat_ms",
        min: 5.0,
        max: 1000.0,
        unit: "ms",
        doc: "repeat the drive command in force this often",
        live: false,
    },
    ParamSpec {
        key: "arm.backoff_initial_s",
        min: 0.01,
        max: 60.0,
        unit: "s",
        doc: "first reconnect delay",
        live: false,
    },
    ParamSpec {
        key: "arm.backoff_max_s",
        min: 0.01,
        max: 600.0,
        unit: "s",
        doc: "longest reconnect delay",
        live: false,
    },
    ParamSpec {
        key: "arm.link_timeout_ms",
        min: 60.0,
        max: 10_000.0,
        unit: "ms",
        doc: "link lost after this long without a valid frame from the board",
        live: false,
    },
];
