//! What can be wrong with a configuration, each naming the key, the value, the valid range
//! (where there is one) and where the value came from.

use crate::origin::{Origin, Origins};
use scout_types::config::ConfigIssue;
use std::fmt;
use std::path::PathBuf;

/// One problem found while loading.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The config file could not be read: missing when named with `--config`, unreadable,
    /// not a file, or larger than [`MAX_FILE_BYTES`](crate::load::MAX_FILE_BYTES).
    #[error(transparent)]
    Read(#[from] scout_types::limited::InputError),
    /// The file is not valid TOML.
    #[error("{}:{line}:{column}: not valid TOML: {message}", path.display())]
    Syntax {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    /// A `--set` argument that is not `key=value`.
    #[error("--set {arg}: {message}")]
    BadSet { arg: String, message: String },
    /// A `SCOUT_` variable that names a key with a single underscore between section and field.
    #[error(
        "environment variable {var}: looks like {key}, but section and field are separated by \
         two underscores: {expected}"
    )]
    EnvName {
        var: String,
        key: String,
        expected: String,
    },
    /// Unknown keys beyond the ones listed one by one: counted, with the first of them.
    #[error(
        "{origin}: {count} more unknown keys, not listed one by one (the first: {first}); \
         `scout config show --commented --defaults` lists every valid key"
    )]
    MoreUnknown {
        count: usize,
        first: String,
        origin: Origin,
    },
    /// A value that is unknown, of the wrong type, out of range or inconsistent with another.
    #[error("{origins}: {issue}")]
    Value {
        issue: ConfigIssue,
        origins: Origins,
    },
}

impl ConfigError {
    /// The key the problem is about, if it is about one.
    pub fn key(&self) -> Option<&str> {
        match self {
            Self::Value { issue, .. } => Some(issue.key()),
            Self::EnvName { key, .. } => Some(key),
            _ => None,
        }
    }

    /// Where the offending value came from (the first, when several keys are involved).
    pub fn origin(&self) -> Option<&Origin> {
        match self {
            Self::Value { origins, .. } => origins.0.first(),
            _ => None,
        }
    }

    /// Sort key: file problems by line first, then environment, then command line.
    pub(crate) fn rank(&self) -> (u8, usize) {
        match self {
            Self::Read(_) => (0, 0),
            Self::Syntax { line, .. } => (1, *line),
            Self::EnvName { .. } => (3, 0),
            Self::BadSet { .. } => (4, 0),
            // After every listed problem of its layer.
            Self::MoreUnknown { origin, .. } => match origin {
                Origin::File { .. } => (1, usize::MAX),
                Origin::Env { .. } => (3, usize::MAX),
                _ => (4, usize::MAX),
            },
            Self::Value { origins, .. } => match origins.0.last() {
                Some(Origin::File { line, .. }) => (1, line.unwrap_or(0)),
                Some(Origin::Env { .. }) => (3, 0),
                Some(Origin::Set { .. }) => (4, 0),
                Some(Origin::Default) | None => (5, 0),
            },
        }
    }
}

/// Every problem found (loading goes on after the first, so one run lists them all).
#[derive(Debug)]
pub struct ConfigErrors(pub Vec<ConfigError>);

impl ConfigErrors {
    pub fn iter(&self) -> impl Iterator<Item = &ConfigError> {
        self.0.iter()
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl fmt::Display for ConfigErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0.as_slice() {
            [one] => write!(f, "invalid configuration: {one}"),
            many => {
                write!(f, "invalid configuration ({} problems):", many.len())?;
                for e in many {
                    write!(f, "\n  {e}")?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for ConfigErrors {}
