//! Where a value came from, so that every message can point at the line to fix.

use std::fmt;
use std::path::PathBuf;

/// The source of one configuration value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// Nobody set it: the built-in default.
    Default,
    /// A TOML file; `line` is 1-based where it could be found.
    File { path: PathBuf, line: Option<usize> },
    /// An environment variable (`SCOUT_SECTION__FIELD`).
    Env { var: String },
    /// A `--set key=value` argument, as given.
    Set { arg: String },
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Default => f.write_str("built-in default"),
            Self::File {
                path,
                line: Some(line),
            } => write!(f, "{}:{line}", path.display()),
            Self::File { path, line: None } => write!(f, "{}", path.display()),
            Self::Env { var } => write!(f, "environment variable {var}"),
            Self::Set { arg } => write!(f, "--set {arg}"),
        }
    }
}

/// Several origins, for a rule that involves more than one key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Origins(pub Vec<Origin>);

impl fmt::Display for Origins {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, o) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{o}")?;
        }
        Ok(())
    }
}
