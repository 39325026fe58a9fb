//! How the telemetry server is set up: from `[telemetry]`/`[record]` of the config, with the
//! command-line overrides of `scout run`/`scout sim` (`--http`, `--token`, `--record`).

use crate::TelemetryError;
use scout_types::GeoPoint;
use scout_types::config::Config;
use serde::Serialize;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// Where recordings go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RecordTarget {
    /// A folder: one file per run, named by the UTC start time, rotated by size.
    Dir(PathBuf),
    /// One file (`--record run.mcap`); rotations continue as `run.1.mcap`, `run.2.mcap`, ...
    File(PathBuf),
}

/// The Foxglove WebSocket server.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FoxgloveOptions {
    pub bind: SocketAddr,
    /// Allow a non-loopback bind (the protocol has no authentication).
    pub allow_remote: bool,
}

/// What the track view draws besides the track: a reference point and obstacle outlines of a
/// simulated world, in metres east/north of `origin`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorldInfo {
    pub name: String,
    pub origin: GeoPoint,
    /// Outlines, each a list of `[east_m, north_m]`: areas (three or more points, closed
    /// implicitly) or walls (two points).
    pub obstacles: Vec<Vec<[f64; 2]>>,
}

/// Everything [`TelemetryHandle::spawn`](crate::TelemetryHandle::spawn) needs besides the bus.
#[derive(Debug, Clone, PartialEq)]
pub struct TelemetryOptions {
    /// Dashboard address (`telemetry.http_bind`, `--http`); port 0 picks a free port.
    pub http_bind: SocketAddr,
    /// Required bearer token; `None` = none on loopback, generated otherwise.
    pub token: Option<String>,
    /// `None` = no Foxglove server.
    pub foxglove: Option<FoxgloveOptions>,
    /// `None` = no recording.
    pub record: Option<RecordTarget>,
    /// Rotate a recording after this many bytes.
    pub max_file_bytes: u64,
    /// State messages per second to each dashboard client.
    pub rate_hz: f64,
    /// Most dashboard WebSocket clients at once; more get 503.
    pub max_clients: usize,
    /// A client that cannot take one message within this time is disconnected.
    pub send_timeout: Duration,
    /// Largest command message accepted, bytes (HTTP body and WebSocket message).
    pub max_command_bytes: usize,
    /// Open dashboard connections at most, HTTP and WebSocket; more are closed at once.
    pub max_connections: u32,
    /// Open dashboard connections at most from one client (IPv4 address or IPv6 /64).
    pub max_connections_per_ip: u32,
    /// Time to send a request header; idle keep-alive connections are closed after it too.
    pub header_timeout: Duration,
    /// Time a request may take, body included; it is answered 408 after it.
    pub request_timeout: Duration,
    /// Foxglove connections at most; more are closed at once.
    pub foxglove_max_clients: usize,
    pub world: Option<WorldInfo>,
}

impl TelemetryOptions {
    /// The options a config describes (no overrides).
    pub fn from_config(config: &Config) -> Result<Self, TelemetryError> {
        let t = &config.telemetry;
        let parse = |key: &'static str, value: &str| {
            value
                .parse::<SocketAddr>()
                .map_err(|_| TelemetryError::BadAddress {
                    key,
                    value: value.to_owned(),
                })
        };
        let http_bind = parse("telemetry.http_bind", &t.http_bind)?;
        let foxglove = if t.foxglove {
            Some(FoxgloveOptions {
                bind: parse("telemetry.foxglove_bind", &t.foxglove_bind)?,
                allow_remote: t.foxglove_allow_remote,
            })
        } else {
            None
        };
        let record = (config.record.enabled && !config.record.dir.is_empty())
            .then(|| RecordTarget::Dir(PathBuf::from(&config.record.dir)));
        Ok(Self {
            http_bind,
            token: (!t.token.is_empty()).then(|| t.token.clone()),
            foxglove,
            record,
            max_file_bytes: mb_to_bytes(config.record.max_file_mb),
            rate_hz: t.rate_hz,
            max_clients: usize::try_from(t.max_clients).unwrap_or(usize::MAX),
            max_connections: t.max_connections,
            max_connections_per_ip: t.max_connections_per_ip,
            header_timeout: seconds(t.header_timeout_s, 5.0),
            request_timeout: seconds(t.request_timeout_s, 10.0),
            foxglove_max_clients: usize::try_from(t.foxglove_max_clients).unwrap_or(usize::MAX),
            max_command_bytes: usize::try_from(t.max_command_kib)
                .unwrap_or(usize::MAX)
                .saturating_mul(1024),
            ..Self::local()
        })
    }

    /// Loopback on a free port, no token, no Foxglove, no recording: for tests and examples.
    pub fn local() -> Self {
        Self {
            http_bind: SocketAddr::from(([127, 0, 0, 1], 0)),
            token: None,
            foxglove: None,
            record: None,
            max_file_bytes: mb_to_bytes(256.0),
            rate_hz: 15.0,
            max_clients: 64,
            send_timeout: Duration::from_secs(2),
            max_command_bytes: 64 * 1024,
            max_connections: 128,
            max_connections_per_ip: 32,
            header_timeout: Duration::from_secs(5),
            request_timeout: Duration::from_secs(10),
            foxglove_max_clients: 8,
            world: None,
        }
    }

    /// The state period, clamped so a bad value can neither spin nor starve.
    pub fn state_period(&self) -> Duration {
        let hz = if self.rate_hz.is_finite() {
            self.rate_hz.clamp(0.5, 60.0)
        } else {
            15.0
        };
        Duration::from_secs_f64(1.0 / hz)
    }
}

/// A validated config's seconds as a `Duration`; `fallback` for a value no check let through
/// (not finite, not positive), so building the options can never panic.
fn seconds(s: f64, fallback: f64) -> Duration {
    Duration::try_from_secs_f64(s)
        .ok()
        .filter(|d| !d.is_zero())
        .unwrap_or(Duration::from_secs_f64(fallback))
}

fn mb_to_bytes(mb: f64) -> u64 {
    if mb.is_finite() && mb > 0.0 {
        (mb * 1024.0 * 1024.0) as u64
    } else {
        256 * 1024 * 1024
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_from_config() {
        let o = TelemetryOptions::from_config(&Config::default()).unwrap();
        assert_eq!(o.http_bind, "127.0.0.1:8080".parse().unwrap());
        assert_eq!(o.token, None);
        assert_eq!(
            o.foxglove,
            Some(FoxgloveOptions {
                bind: "127.0.0.1:8765".parse().unwrap(),
                allow_remote: false
            })
        );
        assert_eq!(o.record, Some(RecordTarget::Dir("recordings".into())));
        assert_eq!(o.max_file_bytes, 256 * 1024 * 1024);
        assert_eq!(o.max_clients, 64);
        assert_eq!((o.max_connections, o.max_connections_per_ip), (128, 32));
        assert_eq!(o.header_timeout, Duration::from_secs(5));
        assert_eq!(o.request_timeout, Duration::from_secs(10));
        assert_eq!(o.foxglove_max_clients, 8);
        assert_eq!(o.max_command_bytes, 64 * 1024);
        assert!((o.state_period().as_secs_f64() - 1.0 / 15.0).abs() < 1e-9);
    }

    #[test]
    fn timeouts_never_panic_on_values_no_check_let_through() {
        let mut c = Config::default();
        for bad in [f64::NAN, f64::INFINITY, -1.0, 0.0, 1e300] {
            c.telemetry.header_timeout_s = bad;
            c.telemetry.request_timeout_s = bad;
            let o = TelemetryOptions::from_config(&c).unwrap();
            assert!(!o.header_timeout.is_zero() && !o.request_timeout.is_zero());
        }
        c.telemetry.header_timeout_s = 0.75;
        let o = TelemetryOptions::from_config(&c).unwrap();
        assert_eq!(o.header_timeout, Duration::from_millis(750));
    }

    #[test]
    fn bad_address_names_the_key() {
        let mut c = Config::default();
        c.telemetry.http_bind = "localhost".into();
        let e = TelemetryOptions::from_config(&c).unwrap_err();
        assert!(e.to_string().contains("telemetry.http_bind"), "{e}");
    }
}
