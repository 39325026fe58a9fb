//! Fuzzy free-space navigator and virtual-street speed control (the seed's chapter 3; the
//! method, its formulas and its conventions are written out in `docs/navigation.md`).
//!
//! One laser scan in, one [`scout_types::Avoidance`] out: the avoidance direction γ (robot
//! frame, counter-clockwise positive, so γ > 0 steers left) and the speed the virtual street
//! allows, with a rotation in place when the street is blocked. `docs/navigation.md`
//! explains the method with plots.
//!
//! # Layout
//! - [`navigator`]: the sans-I/O core [`Navigator`] (`step(&Scan) -> Avoidance`) and the
//!   membership functions [`mu_a`], [`mu_b`], [`beam_terms`].
//! - [`prefer`]: [`preferred_direction`], straight ahead or the local planner's carrot.
//! - [`actor`]: [`FuzzyHandle::spawn`], the thin task that runs the core on every new scan
//!   and re-reads its parameters when the config changes.
//! - [`avoid_cli`]: the logic of `scout nav avoid FILE` (text scans in, JSON lines out).

pub mod actor;
pub mod avoid_cli;
pub mod navigator;
pub mod prefer;

pub use actor::{FuzzyChannels, FuzzyHandle};
pub use navigator::{Navigator, beam_terms, mu_a, mu_b};
pub use prefer::preferred_direction;

/// What can be wrong with a scan given as text (`scout nav avoid`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FuzzyError {
    /// A value that is not a distance in mm.
    #[error("value {index} ({text:?}) at column {column}: {reason}")]
    BadValue {
        /// 0-based index of the value (the beam).
        index: usize,
        /// 1-based column (characters) where the value starts.
        column: usize,
        text: String,
        reason: String,
    },
    /// Two separating commas with no value between them (or a leading/trailing comma).
    #[error("value {index} is missing: empty field at the comma in column {column}")]
    EmptyValue { index: usize, column: usize },
    /// `[` without `]`, or a bracket inside the list.
    #[error("bracket at column {column}: {message}")]
    Brackets { column: usize, message: String },
    /// Fewer than two distances: no beam angles can be given to one value.
    #[error("{count} distance(s): a scan needs at least 2")]
    TooFewBeams { count: usize },
    /// The line is not UTF-8 text.
    #[error("not UTF-8 text (invalid byte at offset {byte} of the line)")]
    NotUtf8 { byte: usize },
}
