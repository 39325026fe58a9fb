use std::net::SocketAddr;
use std::path::PathBuf;

/// Why the telemetry server could not start (or a recording could not be written).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TelemetryError {
    /// The dashboard address could not be bound (in use, no permission).
    #[error("cannot bind the dashboard to {addr}: {source}")]
    HttpBind {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    /// The Foxglove protocol has no authentication; a LAN bind needs an explicit opt-in.
    #[error(
        "refusing to serve Foxglove on non-loopback {addr}: the protocol has no authentication; \
         set telemetry.foxglove_allow_remote = true to allow it"
    )]
    FoxgloveRemoteRefused { addr: SocketAddr },
    /// An address in the config does not parse.
    #[error("{key}: {value:?} is not an address like 127.0.0.1:8080")]
    BadAddress { key: &'static str, value: String },
    /// The Foxglove server failed to start.
    #[error("foxglove server: {0}")]
    Foxglove(#[from] foxglove::FoxgloveError),
    /// A recording file or folder could not be created or written.
    #[error("recording {path}: {source}")]
    Record {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}
