//! Layering and validation: defaults < file < environment < `--set`, then every leaf is
//! checked on its own (so one run reports every problem, not only the first), then
//! [`Config::check`] for ranges and cross-field rules.

use crate::error::{ConfigError, ConfigErrors};
use crate::layer::{self, Layer, leaves};
use crate::origin::{Origin, Origins};
use figment::error::{Actual, Kind};
use figment::providers::Serialized;
use figment::value::{Dict, Value};
use figment::{Figment, Profile, Provider};
use scout_types::config::{Config, ConfigIssue, all_keys, display_number, spec};
use serde_json::Value as Json;
use std::path::{Path, PathBuf};

/// The config file used when none is named: relative to the working directory, and only if
/// it exists (a fresh machine runs on the built-in defaults).
pub const DEFAULT_FILE: &str = "config/scout.toml";

/// The largest config file read. Every parameter with a comment is about 30 kB; a file far
/// beyond that is not a config (or never ends, like a link to `/dev/zero`), and reading it
/// whole would take the memory of the process with it.
pub const MAX_FILE_BYTES: u64 = 1024 * 1024;

/// Which config file to read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FileChoice {
    /// [`DEFAULT_FILE`] if it exists, otherwise none.
    Default,
    /// This file; an error if it cannot be read.
    Path(PathBuf),
    /// No file: defaults, environment and `--set` only.
    None,
}

/// What to layer over the defaults.
#[derive(Debug, Clone)]
pub struct Sources {
    pub file: FileChoice,
    /// Environment variables (only `SCOUT_SECTION__FIELD` ones are used).
    pub env: Vec<(String, String)>,
    /// `--set key=value` arguments, in command-line order.
    pub sets: Vec<String>,
}

impl Sources {
    /// The sources of a normal start: `--config FILE` (or the default file), the process
    /// environment, and the `--set` arguments.
    pub fn from_process(file: Option<PathBuf>, sets: Vec<String>) -> Self {
        Self {
            file: file.map_or(FileChoice::Default, FileChoice::Path),
            env: std::env::vars_os()
                .filter_map(|(k, v)| Some((k.into_string().ok()?, v.into_string().ok()?)))
                .collect(),
            sets,
        }
    }

    /// Only the built-in defaults.
    pub fn defaults_only() -> Self {
        Self {
            file: FileChoice::None,
            env: Vec::new(),
            sets: Vec::new(),
        }
    }
}

/// A valid, merged configuration and where each value came from.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub config: Config,
    /// The config file that was read, if any.
    pub file: Option<PathBuf>,
    layers: Vec<Layer>,
    figment: Figment,
}

impl Loaded {
    /// Where the effective value of `key` came from.
    pub fn origin(&self, key: &str) -> Origin {
        origin_of(&self.layers, key)
    }

    /// Every key set by the file, the environment or `--set`, with where its value came
    /// from (the layer that won), in key order.
    pub fn overrides(&self) -> Vec<(String, Origin)> {
        let mut keys: Vec<&str> = self
            .layers
            .iter()
            .flat_map(|l| l.origins().map(|(k, _)| k))
            .collect();
        keys.sort_unstable();
        keys.dedup();
        keys.into_iter()
            .map(|k| (k.to_owned(), self.origin(k)))
            .collect()
    }

    /// The merged figment (for its metadata).
    pub fn figment(&self) -> &Figment {
        &self.figment
    }
}

/// Loads, merges and validates. On error, every problem found is returned.
pub fn load(sources: &Sources) -> Result<Loaded, ConfigErrors> {
    let defaults = Config::default();
    let default_tree = serde_json::to_value(&defaults).unwrap_or(Json::Null);
    let mut errors = Vec::new();
    let mut layers = Vec::new();

    let file = match &sources.file {
        FileChoice::Default => Some(PathBuf::from(DEFAULT_FILE)).filter(|p| p.is_file()),
        FileChoice::Path(p) => Some(p.clone()),
        FileChoice::None => None,
    };
    if let Some(path) = &file {
        match layer::file_layer(path) {
            Ok(l) => layers.push(l),
            Err(e) => errors.push(e),
        }
    }
    layers.push(layer::env_layer(&sources.env, &default_tree, &mut errors));
    layers.push(layer::set_layer(&sources.sets, &default_tree, &mut errors));

    let mut figment = Figment::from(Serialized::defaults(&defaults));
    for l in &layers {
        figment = figment.merge(l);
    }
    let mut merged = match Provider::data(&figment) {
        Ok(mut data) => data.remove(&Profile::Default).unwrap_or_default(),
        Err(e) => {
            errors.push(figment_error(&layers, e));
            Dict::new()
        }
    };

    // Each leaf on its own: unknown keys with a suggestion, then type and variant errors.
    let mut bad = Vec::new();
    let mut unknown = UnknownKeys::default();
    for (key, value) in leaves(&merged) {
        let origin = origin_of(&layers, &key);
        if origin == Origin::Default {
            continue;
        }
        let issue = if !is_known(&default_tree, &key) {
            if !unknown.listed(&key, &origin) {
                bad.push(key);
                continue;
            }
            Some(ConfigIssue::UnknownKey {
                suggestion: crate::suggest::did_you_mean(&key),
                key: key.clone(),
            })
        } else {
            type_issue(&defaults, &key, value)
        };
        if let Some(issue) = issue {
            errors.push(ConfigError::Value {
                issue,
                origins: Origins(vec![origin]),
            });
            bad.push(key);
        }
    }
    errors.extend(unknown.rest());
    for key in &bad {
        remove(&mut merged, key);
    }

    // Ranges and cross-field rules, on what is left (so a type error elsewhere does not hide them).
    let config = if bad.is_empty() {
        figment.extract::<Config>()
    } else {
        Figment::from(Serialized::defaults(&merged)).extract::<Config>()
    };
    let config = match config {
        Ok(c) => Some(c),
        Err(e) => {
            errors.push(figment_error(&layers, e));
            None
        }
    };
    if let Some(c) = &config {
        for issue in c.check() {
            let origins = issue_origins(&layers, &issue);
            errors.push(ConfigError::Value { issue, origins });
        }
    }

    match config {
        Some(config) if errors.is_empty() => Ok(Loaded {
            config,
            file,
            layers,
            figment,
        }),
        _ => {
            errors.sort_by_key(ConfigError::rank);
            Err(ConfigErrors(errors))
        }
    }
}

/// Loads exactly one file over the defaults, without environment or `--set`.
pub fn load_file(path: &Path) -> Result<Loaded, ConfigErrors> {
    load(&Sources {
        file: FileChoice::Path(path.to_owned()),
        ..Sources::defaults_only()
    })
}

/// Unknown keys listed one by one (each with its "did you mean"); the rest are counted.
pub const MAX_UNKNOWN_LISTED: usize = 20;

/// The unknown keys found: the first [`MAX_UNKNOWN_LISTED`] are listed, the others only
/// counted, so that a file of thousands of stray keys gives a readable report and does not
/// pay for a suggestion per key.
#[derive(Debug, Default)]
struct UnknownKeys {
    listed: usize,
    /// The first key not listed, and where it is.
    first_unlisted: Option<(String, Origin)>,
    unlisted: usize,
}

impl UnknownKeys {
    /// Counts one unknown key; true if it is to be listed.
    fn listed(&mut self, key: &str, origin: &Origin) -> bool {
        if self.listed < MAX_UNKNOWN_LISTED {
            self.listed += 1;
            return true;
        }
        self.unlisted += 1;
        self.first_unlisted
            .get_or_insert_with(|| (key.to_owned(), origin.clone()));
        false
    }

    fn rest(self) -> Option<ConfigError> {
        let (first, origin) = self.first_unlisted?;
        Some(ConfigError::MoreUnknown {
            count: self.unlisted,
            first,
            origin,
        })
    }
}

fn origin_of(layers: &[Layer], key: &str) -> Origin {
    layers
        .iter()
        .rev()
        .find_map(|l| l.origin(key))
        .cloned()
        .unwrap_or(Origin::Default)
}

fn issue_origins(layers: &[Layer], issue: &ConfigIssue) -> Origins {
    let keys: Vec<&str> = match issue {
        ConfigIssue::Inconsistent { keys, .. } => keys.split(',').map(str::trim).collect(),
        other => vec![other.key()],
    };
    let mut origins: Vec<Origin> = Vec::new();
    for k in keys {
        let o = origin_of(layers, k);
        if o != Origin::Default && !origins.contains(&o) {
            origins.push(o);
        }
    }
    if origins.is_empty() {
        origins.push(Origin::Default);
    }
    Origins(origins)
}

fn is_known(defaults: &Json, key: &str) -> bool {
    let mut parts = key.split('.');
    match (parts.next(), parts.next(), parts.next()) {
        (Some(section), Some(field), None) => {
            defaults.get(section).and_then(|s| s.get(field)).is_some()
        }
        // A bare section: known if it is one (its type is checked by the type probe).
        (Some(section), None, None) => defaults.get(section).is_some(),
        _ => false,
    }
}

/// Deserializes the defaults with only `key` replaced by `value`; the error, if any, is
/// about that value alone.
fn type_issue(defaults: &Config, key: &str, value: &Value) -> Option<ConfigIssue> {
    let probe =
        Figment::from(Serialized::defaults(defaults)).merge(Serialized::default(key, value));
    let err = probe.extract::<Config>().err()?;
    let shown = render(value);
    let message = match &err.kind {
        Kind::UnknownVariant(got, expected) => {
            let hint = crate::suggest::closest(got, expected.iter().copied())
                .map(|s| format!(" (did you mean {s:?}?)"))
                .unwrap_or_default();
            format!("{got:?} is not one of {}{hint}", quoted_list(expected))
        }
        Kind::InvalidType(actual, expected) | Kind::InvalidValue(actual, expected) => {
            let what = describe_expected(key, expected);
            match actual {
                // A whole number the key's type cannot hold (1e308 or 5000000000 for a u32):
                // its size is the problem, not its kind.
                Actual::Unsigned(_) | Actual::Signed(_) if is_integer(expected) => {
                    format!("{shown} is out of range: expected {what}")
                }
                Actual::Float(f) if f.is_finite() && f.fract() == 0.0 && is_integer(expected) => {
                    format!("{shown} is out of range: expected {what}")
                }
                _ => format!("{shown} is {}, expected {what}", describe_actual(actual)),
            }
        }
        other => format!("{shown}: {other}"),
    };
    Some(ConfigIssue::Invalid {
        key: key.to_owned(),
        message,
    })
}

/// The variants of an enum key (`laser.transport` -> `["usb", "tcp"]`), found by asking serde.
pub fn variants(key: &str) -> Option<&'static [&'static str]> {
    let probe = Figment::from(Serialized::defaults(Config::default()))
        .merge(Serialized::default(key, "\u{1}not a variant"));
    match probe.extract::<Config>().err()?.kind {
        Kind::UnknownVariant(_, expected) => Some(expected),
        _ => None,
    }
}

fn describe_actual(actual: &Actual) -> String {
    match actual {
        Actual::Bool(_) => "a boolean".into(),
        Actual::Unsigned(_) | Actual::Signed(_) => "an integer".into(),
        Actual::Float(f) if !f.is_finite() => "not a finite number".into(),
        Actual::Float(_) => "a fractional number".into(),
        Actual::Str(_) | Actual::Char(_) => "a string".into(),
        Actual::Map => "a table".into(),
        Actual::Seq => "an array".into(),
        other => other.to_string(),
    }
}

fn is_integer(expected: &str) -> bool {
    matches!(
        expected,
        "u8" | "u16" | "u32" | "u64" | "usize" | "i8" | "i16" | "i32" | "i64" | "isize"
    )
}

fn describe_expected(key: &str, expected: &str) -> String {
    let integer = is_integer(expected);
    if let Some(s) = spec(key) {
        let unit = if s.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", s.unit)
        };
        let kind = if integer {
            "a whole number"
        } else {
            "a number"
        };
        return format!("{kind} from {} to {}{unit}", s.min, s.max);
    }
    if let Some(v) = variants(key) {
        return format!("one of {}", quoted_list(v));
    }
    match expected {
        "f64" | "f32" => "a number".into(),
        e if integer => format!("a whole number ({e})"),
        "a boolean" => "true or false".into(),
        "a string" => "a string (quoted in TOML)".into(),
        e if e.starts_with("struct ") => "a table of settings".into(),
        e => e.into(),
    }
}

fn quoted_list(items: &[&str]) -> String {
    items
        .iter()
        .map(|v| format!("{v:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A value as the user wrote it, in TOML: `"text"`, `1e308`, `[1, 2]`, `{ x = 1 }` (a long
/// table or array is cut short).
fn render(value: &Value) -> String {
    let full = render_full(value);
    if full.chars().count() <= 60 {
        return full;
    }
    let cut: String = full.chars().take(50).collect();
    match value {
        Value::Dict(_, d) => format!("{cut}… (a table of {} keys)", d.len()),
        Value::Array(_, a) => format!("{cut}… (an array of {})", a.len()),
        _ => format!("{cut}…"),
    }
}

fn render_full(value: &Value) -> String {
    match value {
        Value::String(_, s) => format!("{s:?}"),
        Value::Char(_, c) => format!("{:?}", c.to_string()),
        Value::Bool(_, b) => b.to_string(),
        Value::Num(..) => value
            .to_i128()
            .map(|i| i.to_string())
            .or_else(|| value.to_f64().map(display_number))
            .unwrap_or_else(|| "a number".into()),
        Value::Empty(..) => "nothing".into(),
        Value::Dict(_, d) if d.is_empty() => "{}".into(),
        Value::Dict(_, d) => format!(
            "{{ {} }}",
            d.iter()
                .map(|(k, v)| format!("{k} = {}", render_full(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Value::Array(_, a) => format!(
            "[{}]",
            a.iter().map(render_full).collect::<Vec<_>>().join(", ")
        ),
    }
}

fn remove(data: &mut Dict, key: &str) {
    match key.split_once('.') {
        None => {
            data.remove(key);
        }
        Some((section, field)) => {
            if let Some(Value::Dict(_, fields)) = data.get_mut(section) {
                fields.remove(field);
                if fields.is_empty() {
                    data.remove(section);
                }
            }
        }
    }
}

/// An error from figment itself (not expected once every leaf has been checked), mapped to
/// its key and origin.
fn figment_error(layers: &[Layer], e: figment::Error) -> ConfigError {
    let key = e.path.join(".");
    let origin = if key.is_empty() {
        Origin::Default
    } else {
        origin_of(layers, &key)
    };
    ConfigError::Value {
        issue: ConfigIssue::Invalid {
            key: if key.is_empty() { "config".into() } else { key },
            message: e.kind.to_string(),
        },
        origins: Origins(vec![origin]),
    }
}

/// Every key that the config knows, sorted (for suggestions and tests); computed once.
pub(crate) fn known_keys() -> &'static [String] {
    static KEYS: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
    KEYS.get_or_init(|| {
        let mut keys = all_keys();
        keys.sort();
        keys
    })
}
