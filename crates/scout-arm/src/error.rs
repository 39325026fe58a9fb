use crate::session::BoardIdentity;
use std::io;
use std::time::Duration;

/// What went wrong on the link. Each variant is something a caller can act on; the actor
/// counts them in `LinkHealth::errors` under [`ArmError::kind`] and retries with backoff,
/// except [`ArmError::Refused`], which needs a firmware update.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ArmError {
    // The cause is part of the message (not a `source`) because the message is what the
    // link health shows; a source would print it twice in an error chain.
    #[error("cannot connect to {target}: {error}")]
    Connect { target: String, error: io::Error },
    #[error("{target} did not connect within {after:?}")]
    ConnectTimeout { target: String, after: Duration },
    #[error(
        "no hello from the board on {target} within {after:?} (is it powered, is the baud rate right?)"
    )]
    HandshakeTimeout { target: String, after: Duration },
    #[error(
        "refusing {board}: it speaks protocol {}, this host speaks protocol {host}; flash a firmware for protocol {host} or run a matching scout",
        board.protocol
    )]
    Refused { board: BoardIdentity, host: u16 },
    #[error("the board closed the link")]
    Closed,
    #[error("the board has been silent for {after:?}")]
    Silent { after: Duration },
    #[error("link {op} failed: {error}")]
    Io { op: &'static str, error: io::Error },
    #[error("writing to the board took longer than {after:?}")]
    WriteTimeout { after: Duration },
    #[error("invalid serial port {spec:?}: {reason} (expected PATH or PATH@BAUD)")]
    BadSerialSpec { spec: String, reason: String },
    #[error(transparent)]
    Encode(#[from] scout_link::LinkError),
}

impl ArmError {
    /// A short stable name for counting ("connect", "refused", ...).
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Connect { .. } => "connect",
            Self::ConnectTimeout { .. } => "connect-timeout",
            Self::HandshakeTimeout { .. } => "handshake-timeout",
            Self::Refused { .. } => "refused",
            Self::Closed => "closed",
            Self::Silent { .. } => "silent",
            Self::Io { .. } => "io",
            Self::WriteTimeout { .. } => "write-timeout",
            Self::BadSerialSpec { .. } => "bad-serial-spec",
            Self::Encode(_) => "encode",
        }
    }
}
