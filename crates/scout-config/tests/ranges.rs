//! Every numeric key, through every layer (file, environment, `--set`): NaN and the
//! infinities are refused, and so is anything just outside the range, each with a message
//! that names the key, the value, where it came from and what is valid; the range's own
//! edges are accepted.
#![allow(clippy::unwrap_used)] // a test crate: helpers outside #[test] fns unwrap too

use scout_config::{ConfigError, FileChoice, Sources, env_var_name, load};
use scout_types::config::{Config, ConfigIssue, ParamSpec, display_number, specs};
use std::io::Write as _;

/// The values that are never valid, as TOML writes them.
const NON_FINITE: [&str; 4] = ["nan", "inf", "+inf", "-inf"];

fn set(arg: &str) -> Sources {
    Sources {
        sets: vec![arg.to_owned()],
        ..Sources::defaults_only()
    }
}

/// The problems of loading `sources`, as the user sees them (none when it loads).
fn problems(sources: &Sources) -> Vec<ConfigError> {
    load(sources).err().map(|e| e.0).unwrap_or_default()
}

/// Whether `key` holds a whole number (`u32`), so that its neighbours are whole too.
fn is_integer(key: &str) -> bool {
    let tree = serde_json::to_value(Config::default()).unwrap();
    let v = key.split('.').try_fold(&tree, |v, p| v.get(p)).unwrap();
    v.is_u64()
}

/// The nearest invalid values below and above the range.
fn just_outside(spec: &ParamSpec) -> [f64; 2] {
    if is_integer(spec.key) {
        [spec.min - 1.0, spec.max + 1.0]
    } else {
        [spec.min.next_down(), spec.max.next_up()]
    }
}

fn edges(spec: &ParamSpec) -> [String; 2] {
    if is_integer(spec.key) {
        [spec.min, spec.max].map(|v| format!("{v}"))
    } else {
        [spec.min, spec.max].map(|v| format!("{v:?}"))
    }
}

/// Asserts that `sources` is refused for `spec.key`, by a message naming the key, `shown`,
/// `origin` and the valid range.
fn assert_refused(sources: &Sources, spec: &ParamSpec, shown: &str, origin: &str) {
    let problems = problems(sources);
    let about_key: Vec<String> = problems
        .iter()
        .filter(|e| e.key() == Some(spec.key))
        .map(ToString::to_string)
        .collect();
    assert!(
        !about_key.is_empty(),
        "{} = {shown} from {origin} was accepted; problems: {problems:?}",
        spec.key
    );
    let range = format!("{} to {}", spec.min, spec.max);
    for m in &about_key {
        for part in [spec.key, shown, origin, range.as_str()] {
            assert!(m.contains(part), "{m:?} does not say {part:?}");
        }
    }
}

/// Asserts that setting `spec.key` to `raw` causes no problem but, perhaps, a cross-field
/// rule against another key's default.
fn assert_accepted(sources: &Sources, spec: &ParamSpec, raw: &str) {
    for e in problems(sources) {
        assert!(
            matches!(
                &e,
                ConfigError::Value {
                    issue: ConfigIssue::Inconsistent { .. },
                    ..
                }
            ),
            "{} = {raw} (an edge of its range) refused: {e}",
            spec.key
        );
    }
}

#[test]
fn set_refuses_non_finite_and_just_outside_and_accepts_the_edges() {
    for spec in specs() {
        for raw in NON_FINITE {
            let arg = format!("{}={raw}", spec.key);
            let shown = raw.trim_start_matches('+');
            assert_refused(&set(&arg), spec, shown, &format!("--set {arg}"));
        }
        for v in just_outside(spec) {
            // `{v:?}` is TOML for every finite float (`5.000000000000001`, `-5e-324`).
            let arg = format!("{}={v:?}", spec.key);
            let arg = arg.strip_suffix(".0").unwrap_or(&arg).to_owned();
            assert_refused(
                &set(&arg),
                spec,
                &display_number(v),
                &format!("--set {arg}"),
            );
        }
        for raw in edges(spec) {
            assert_accepted(&set(&format!("{}={raw}", spec.key)), spec, &raw);
        }
    }
}

#[test]
fn environment_refuses_non_finite() {
    for spec in specs() {
        for raw in NON_FINITE {
            let var = env_var_name(spec.key);
            let sources = Sources {
                env: vec![(var.clone(), raw.to_owned())],
                ..Sources::defaults_only()
            };
            let shown = raw.trim_start_matches('+');
            assert_refused(
                &sources,
                spec,
                shown,
                &format!("environment variable {var}"),
            );
        }
    }
}

#[test]
fn file_refuses_non_finite() {
    for spec in specs() {
        let (section, field) = spec.key.split_once('.').unwrap();
        for raw in NON_FINITE {
            let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
            write!(f, "[{section}]\n{field} = {raw}\n").unwrap();
            let sources = Sources {
                file: FileChoice::Path(f.path().to_owned()),
                ..Sources::defaults_only()
            };
            let origin = format!("{}:2", f.path().display());
            let shown = raw.trim_start_matches('+');
            assert_refused(&sources, spec, shown, &origin);
        }
    }
}
