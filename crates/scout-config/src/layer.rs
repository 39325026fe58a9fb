//! The three layers above the defaults — a TOML file, `SCOUT_` environment variables and
//! `--set key=value` arguments — each as a figment [`Provider`] that also remembers, per
//! dotted key, exactly where it got the value (file line, variable name, argument).

use crate::error::ConfigError;
use crate::origin::{Origin, Origins};
use figment::value::{Dict, Map, Tag, Value};
use figment::{Metadata, Profile, Provider};
use scout_types::config::ConfigIssue;
use serde_json::Value as Json;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Prefix of the configuration environment variables.
pub const ENV_PREFIX: &str = "SCOUT_";
/// Separates the section from the field in a variable name (`SCOUT_FUZZY__K_A`), as figment's
/// `Env::prefixed("SCOUT_").split("__")` does: a single `_` is part of a name.
pub const ENV_SEPARATOR: &str = "__";

pub(crate) const FILE_LAYER: &str = "config file";
pub(crate) const ENV_LAYER: &str = "environment variables";
pub(crate) const SET_LAYER: &str = "--set arguments";

/// One layer of values and where each came from.
#[derive(Debug, Clone)]
pub(crate) struct Layer {
    name: &'static str,
    file: Option<PathBuf>,
    data: Dict,
    /// Dotted key of every leaf (see [`leaves`]) to its origin.
    origins: BTreeMap<String, Origin>,
}

impl Layer {
    fn new(name: &'static str, file: Option<PathBuf>) -> Self {
        Self {
            name,
            file,
            data: Dict::new(),
            origins: BTreeMap::new(),
        }
    }

    pub(crate) fn origin(&self, key: &str) -> Option<&Origin> {
        self.origins
            .get(key)
            .or_else(|| {
                // A key inside a table given whole (`fuzzy = { k_a = 1 }` on the command line).
                let (section, _) = key.split_once('.')?;
                self.origins.get(section)
            })
            .or_else(|| {
                // A value made a table by what was set inside it (`[fuzzy.k_a]` in a file):
                // the first of those.
                let prefix = format!("{key}.");
                let (k, o) = self.origins.range(prefix.clone()..).next()?;
                k.starts_with(&prefix).then_some(o)
            })
    }

    /// Every key this layer sets and its origin.
    pub(crate) fn origins(&self) -> impl Iterator<Item = (&str, &Origin)> {
        self.origins.iter().map(|(k, o)| (k.as_str(), o))
    }
}

impl Provider for Layer {
    fn metadata(&self) -> Metadata {
        let md = Metadata::named(self.name);
        match &self.file {
            Some(path) => md.source(figment::Source::File(path.clone())),
            None if self.name == ENV_LAYER => md.interpolater(|_: &Profile, keys: &[&str]| {
                format!(
                    "{ENV_PREFIX}{}",
                    keys.join(ENV_SEPARATOR).to_ascii_uppercase()
                )
            }),
            None => md,
        }
    }

    fn data(&self) -> figment::Result<Map<Profile, Dict>> {
        Ok(Map::from([(Profile::Default, self.data.clone())]))
    }
}

/// The leaves of a config tree: `section.field` for every field, and `section` alone where the
/// section is not a table or is an empty one (so an unknown empty `[fuzy]` is still seen).
pub(crate) fn leaves(data: &Dict) -> Vec<(String, &Value)> {
    let mut out = Vec::new();
    for (section, value) in data {
        match value {
            Value::Dict(_, fields) if !fields.is_empty() => {
                out.extend(fields.iter().map(|(f, v)| (format!("{section}.{f}"), v)));
            }
            other => out.push((section.clone(), other)),
        }
    }
    out
}

/// Reads and parses a TOML file into a layer, keeping the line of every key.
pub(crate) fn file_layer(path: &Path) -> Result<Layer, ConfigError> {
    let text = scout_types::limited::read_string_limited(
        path,
        "config file",
        crate::load::MAX_FILE_BYTES,
        None,
    )?;
    let syntax = |e: toml::de::Error| {
        let (line, column) = e.span().map(|s| line_col(&text, s.start)).unwrap_or((1, 1));
        ConfigError::Syntax {
            path: path.to_owned(),
            line,
            column,
            message: e.message().trim().to_owned(),
        }
    };
    let table: toml::Table = toml::from_str(&text).map_err(syntax)?;
    let spans = toml::de::DeTable::parse(&text).map_err(syntax)?;
    let data = match Value::serialize(&table) {
        Ok(Value::Dict(_, dict)) => dict,
        _ => Dict::new(),
    };
    let mut layer = Layer::new(FILE_LAYER, Some(path.to_owned()));
    // One pass over the document and a sorted index of its newlines: looking each key up
    // from the start instead made a file of n keys cost n² (40,000 keys took 42 s).
    let offsets = key_offsets(spans.get_ref());
    let lines = LineIndex::new(&text);
    for (key, _) in leaves(&data) {
        let line = offsets.get(&key).map(|&at| lines.line(at));
        layer.origins.insert(
            key,
            Origin::File {
                path: path.to_owned(),
                line,
            },
        );
    }
    layer.data = data;
    Ok(layer)
}

/// Byte offset of every key written in a parsed document, by the dotted name [`leaves`] gives
/// it: `section` and `section.field` (where its last part is written).
fn key_offsets(table: &toml::de::DeTable<'_>) -> HashMap<String, usize> {
    let mut out = HashMap::new();
    for (k, v) in table.iter() {
        let section: &str = k.get_ref().as_ref();
        out.insert(section.to_owned(), k.span().start);
        if let toml::de::DeValue::Table(fields) = v.get_ref() {
            for (f, _) in fields.iter() {
                let field: &str = f.get_ref().as_ref();
                out.insert(format!("{section}.{field}"), f.span().start);
            }
        }
    }
    out
}

/// The 1-based line of a byte offset, by binary search over the newlines.
struct LineIndex {
    newlines: Vec<usize>,
}

impl LineIndex {
    fn new(text: &str) -> Self {
        Self {
            newlines: text.match_indices('\n').map(|(i, _)| i).collect(),
        }
    }

    fn line(&self, offset: usize) -> usize {
        self.newlines.partition_point(|&n| n < offset) + 1
    }
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// The `SCOUT_SECTION__FIELD` variables among `vars`. Other `SCOUT_` variables (such as
/// `SCOUT_REQUIRE_FIXTURES`) are not configuration and are ignored, unless one looks like a
/// key written with a single underscore (`SCOUT_FUZZY_K_A`): that is an error, not silence.
pub(crate) fn env_layer(
    vars: &[(String, String)],
    defaults: &Json,
    errors: &mut Vec<ConfigError>,
) -> Layer {
    let mut layer = Layer::new(ENV_LAYER, None);
    for (var, raw) in vars {
        let Some(rest) = var.strip_prefix(ENV_PREFIX) else {
            continue;
        };
        if !rest.contains(ENV_SEPARATOR) {
            let flat = rest.to_ascii_lowercase();
            if let Some(key) = crate::load::known_keys()
                .iter()
                .find(|k| k.replace('.', "_") == flat)
                .cloned()
            {
                errors.push(ConfigError::EnvName {
                    var: var.clone(),
                    expected: env_var_name(&key),
                    key,
                });
            }
            continue;
        }
        let key = rest
            .split(ENV_SEPARATOR)
            .map(str::to_ascii_lowercase)
            .collect::<Vec<_>>()
            .join(".");
        if let Some(message) = too_deep(&key, env_var_name) {
            errors.push(ConfigError::Value {
                issue: ConfigIssue::Invalid { key, message },
                origins: Origins(vec![Origin::Env { var: var.clone() }]),
            });
            continue;
        }
        let value = parse_value(raw, &key, defaults);
        insert(&mut layer.data, &key, value);
        layer.origins.insert(key, Origin::Env { var: var.clone() });
    }
    layer
}

/// Why `key` cannot be a key, if it has more than two parts (`fuzzy.k_a.x`): no value of the
/// config is a table inside a section. `spell` writes a key the way the layer names it (an
/// environment variable, or the dotted key for `--set`).
fn too_deep(key: &str, spell: impl Fn(&str) -> String) -> Option<String> {
    let mut parts = key.splitn(3, '.');
    let (section, field, _) = (parts.next()?, parts.next()?, parts.next()?);
    let parent = format!("{section}.{field}");
    let hint = if crate::load::known_keys().contains(&parent) {
        format!("{parent} is a single value, set it as {}", spell(&parent))
    } else {
        format!("e.g. {}", spell("fuzzy.k_a"))
    };
    Some(format!(
        "not a key: a key has two parts, section and field ({hint})"
    ))
}

/// The environment variable that sets `key` (`fuzzy.k_a` -> `SCOUT_FUZZY__K_A`).
pub fn env_var_name(key: &str) -> String {
    format!(
        "{ENV_PREFIX}{}",
        key.replace('.', ENV_SEPARATOR).to_ascii_uppercase()
    )
}

/// The `--set key=value` arguments, in order (a later one wins).
pub(crate) fn set_layer(sets: &[String], defaults: &Json, errors: &mut Vec<ConfigError>) -> Layer {
    let mut layer = Layer::new(SET_LAYER, None);
    for arg in sets {
        let Some((key, raw)) = arg.split_once('=') else {
            errors.push(ConfigError::BadSet {
                arg: arg.clone(),
                message: "expected key=value, e.g. --set fuzzy.k_a=0.5".into(),
            });
            continue;
        };
        let key = key.trim();
        let well_formed = !key.is_empty()
            && key.split('.').all(|p| {
                !p.is_empty()
                    && p.chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            });
        if !well_formed {
            errors.push(ConfigError::BadSet {
                arg: arg.clone(),
                message: format!("{key:?} is not a key like section.field (e.g. fuzzy.k_a)"),
            });
            continue;
        }
        if let Some(message) = too_deep(key, str::to_owned) {
            errors.push(ConfigError::BadSet {
                arg: arg.clone(),
                message: format!("{key}: {message}"),
            });
            continue;
        }
        let value = parse_value(raw, key, defaults);
        insert(&mut layer.data, key, value);
        // A later --set of a table replaces what was set inside it before.
        layer
            .origins
            .retain(|k, _| !k.starts_with(&format!("{key}.")));
        layer
            .origins
            .insert(key.to_owned(), Origin::Set { arg: arg.clone() });
    }
    layer
}

/// A value from the environment or the command line: parsed as a TOML value (`0.5`, `true`,
/// `"text"`, `[1, 2]`), and taken as a plain string when it is not one (`tcp`,
/// `10.0.0.1:2112`). For keys whose type is a string, the text is always the string (so
/// `telemetry.token=1234` is the string "1234").
fn parse_value(raw: &str, key: &str, defaults: &Json) -> Value {
    let raw = raw.trim();
    let string_key = key
        .split('.')
        .try_fold(defaults, |v, p| v.get(p))
        .is_some_and(Json::is_string);
    match raw.parse::<toml::Value>() {
        Ok(toml::Value::String(s)) => Value::from(s),
        Ok(_) if string_key => Value::from(raw.to_owned()),
        Ok(v) => Value::serialize(&v).unwrap_or_else(|_| Value::from(raw.to_owned())),
        // A whole number too large for TOML's 64 bits is a number, not text (so that the
        // message says it is out of range, not that it is a string).
        Err(_)
            if !string_key
                && raw
                    .trim_start_matches(['-', '+'])
                    .bytes()
                    .all(|b| b.is_ascii_digit())
                && raw.len() > 1 =>
        {
            raw.parse::<f64>()
                .map_or_else(|_| Value::from(raw.to_owned()), Value::from)
        }
        Err(_) => Value::from(raw.to_owned()),
    }
}

/// Sets the dotted `key` in `data`, creating tables on the way.
fn insert(data: &mut Dict, key: &str, value: Value) {
    let mut parts = key.split('.').peekable();
    let mut dict = data;
    while let Some(part) = parts.next() {
        if parts.peek().is_none() {
            dict.insert(part.to_owned(), value);
            return;
        }
        let slot = dict
            .entry(part.to_owned())
            .or_insert_with(|| Value::Dict(Tag::Default, Dict::new()));
        if !matches!(slot, Value::Dict(..)) {
            *slot = Value::Dict(Tag::Default, Dict::new());
        }
        let Value::Dict(_, next) = slot else { return };
        dict = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_index_agrees_with_line_col() {
        let text = "a\nbc\n\nd";
        let index = LineIndex::new(text);
        for offset in 0..=text.len() {
            assert_eq!(
                index.line(offset),
                line_col(text, offset).0,
                "offset {offset}"
            );
        }
    }

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("a\nbc\n", 0), (1, 1));
        assert_eq!(line_col("a\nbc\n", 3), (2, 2));
    }

    #[test]
    fn values_parse_as_toml_or_else_as_text() {
        let d = serde_json::to_value(scout_types::config::Config::default()).unwrap();
        assert_eq!(parse_value("0.5", "fuzzy.k_a", &d).to_f64(), Some(0.5));
        assert_eq!(
            parse_value("true", "laser.upside_down", &d).to_bool(),
            Some(true)
        );
        assert_eq!(
            parse_value("tcp", "laser.transport", &d).into_string(),
            Some("tcp".into())
        );
        assert_eq!(
            parse_value("\"tcp\"", "laser.transport", &d).into_string(),
            Some("tcp".into())
        );
        assert_eq!(
            parse_value("10.0.0.1:2112", "laser.tcp_addr", &d).into_string(),
            Some("10.0.0.1:2112".into())
        );
        assert_eq!(
            parse_value("1234", "telemetry.token", &d).into_string(),
            Some("1234".into())
        );
    }

    #[test]
    fn env_names_map_to_keys() {
        assert_eq!(env_var_name("fuzzy.k_a"), "SCOUT_FUZZY__K_A");
    }
}
