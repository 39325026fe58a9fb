//! What can be wrong with a mission file, and where.

use crate::Format;
use std::fmt;

/// A place in a mission file: the item (`"rtept 3 of rte 1 \"gate\""`, `"feature 2"`,
/// `"waypoint 4"`) and, where the format gives one, its line (1-based).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Place {
    pub what: String,
    pub line: Option<usize>,
    pub column: Option<usize>,
}

impl Place {
    /// An item without a line.
    pub fn item(what: impl Into<String>) -> Self {
        Self {
            what: what.into(),
            line: None,
            column: None,
        }
    }

    /// An item on `line`.
    pub fn on_line(what: impl Into<String>, line: Option<usize>) -> Self {
        Self {
            what: what.into(),
            line,
            column: None,
        }
    }

    /// `what` at byte `offset` of `bytes` (its line and column).
    pub fn at_byte(bytes: &[u8], offset: usize, what: impl Into<String>) -> Self {
        let before = &bytes[..offset.min(bytes.len())];
        let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
        let column = before.iter().rev().take_while(|&&b| b != b'\n').count() + 1;
        Self {
            what: what.into(),
            line: Some(line),
            column: Some(column),
        }
    }
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.what)?;
        match (self.line, self.column) {
            (Some(l), Some(c)) => write!(f, " (line {l}, column {c})"),
            (Some(l), None) => write!(f, " (line {l})"),
            _ => Ok(()),
        }
    }
}

/// A mission file that cannot be flown.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MissionError {
    /// The file does not parse as its format (XML, JSON, TOML syntax, or the format's own
    /// structure).
    #[error("{format}: {message}{}", at.as_ref().map(|p| format!(" at {p}")).unwrap_or_default())]
    Syntax {
        format: Format,
        at: Option<Place>,
        message: String,
    },
    /// Not UTF-8.
    #[error("{format}: not UTF-8 text, from {at}")]
    Encoding { format: Format, at: Place },
    /// A waypoint (or an option of one) that cannot be.
    #[error("{at}: {message}")]
    Invalid { at: Place, message: String },
    /// No waypoint at all.
    #[error("{format}: no waypoints (in {what})")]
    Empty { format: Format, what: String },
    #[error("{count} waypoints: at most {max} are accepted")]
    TooMany { count: usize, max: usize },
    #[error("{bytes} bytes: a mission file may have at most {max}")]
    TooLarge { bytes: usize, max: usize },
}

impl MissionError {
    /// The place the error names, if any.
    pub fn place(&self) -> Option<&Place> {
        match self {
            Self::Syntax { at, .. } => at.as_ref(),
            Self::Encoding { at, .. } | Self::Invalid { at, .. } => Some(at),
            _ => None,
        }
    }
}
