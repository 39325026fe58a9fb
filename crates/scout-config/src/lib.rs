//! Layered configuration loading for Scout, with errors that say what to fix and where.
//!
//! Layers, lowest first (a higher one wins key by key):
//! 1. the built-in defaults (`Config::default()` in `scout-types`);
//! 2. a TOML file: `--config FILE`, or [`DEFAULT_FILE`] (`config/scout.toml`) if it exists;
//! 3. environment variables `SCOUT_<SECTION>__<FIELD>` (figment's
//!    `Env::prefixed("SCOUT_").split("__")` convention: `SCOUT_FUZZY__K_A=0.5` sets
//!    `fuzzy.k_a`). Other `SCOUT_` variables (`SCOUT_REQUIRE_FIXTURES`, ...) are not config;
//!    one that looks like a key with a single `_` (`SCOUT_FUZZY_K_A`) is an error;
//! 4. `--set key=value` arguments, in order; the value is TOML (`0.5`, `true`, `"text"`) or,
//!    when it does not parse as TOML, the bare text (`--set laser.transport=tcp`).
//!
//! Then every value is validated: unknown keys ("did you mean"), wrong types, unknown enum
//! variants, ranges (`ParamSpec`; `nan` and `inf`, valid TOML, are in none) and cross-field
//! rules (`Config::check`). Each problem names the key, the value, what is valid and the
//! origin (file and line, variable, or argument), and all of them are reported at once.
//!
//! # Layout
//! - [`load`](mod@load): [`Sources`], [`load()`], [`Loaded`] (the config and each key's origin).
//! - `layer`: the file, environment and `--set` layers as figment providers with origins.
//! - [`origin`]: [`Origin`], where a value came from.
//! - [`error`]: [`ConfigError`], [`ConfigErrors`].
//! - [`suggest`]: "did you mean" by edit distance (`strsim`).
//! - [`generate`]: the config as TOML, plain or commented (the source of `config/scout.toml`).

pub mod error;
pub mod generate;
mod layer;
pub mod load;
pub mod origin;
pub mod suggest;

pub use error::{ConfigError, ConfigErrors};
pub use generate::{commented_toml, commented_toml_with_origins, to_toml};
pub use layer::{ENV_PREFIX, ENV_SEPARATOR, env_var_name};
pub use load::{
    DEFAULT_FILE, FileChoice, Loaded, MAX_FILE_BYTES, MAX_UNKNOWN_LISTED, Sources, load, load_file,
    variants,
};
pub use origin::{Origin, Origins};
