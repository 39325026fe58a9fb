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
    /// The config file could not be read (missing when named with `--config`, unreadable).
    #[error("cannot read config file {}: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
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
            Self::Read { .. } => (0, 0),
            Self::Syntax { line, .. } => (1, *line),
            Self::EnvName { .. } => (3, 0),
            Self::BadSet { .. } => (4, 0),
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
