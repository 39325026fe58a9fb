//! Robot profiles (`config/robots/*.toml`): a TOML file with some sections of the config
//! (`[robot]`, `[speed]`, ...) laid over a configuration, e.g. the BARN Jackal for the
//! benchmark.

use scout_types::config::Config;

/// `config` with every key of the profile `text` replaced; `path` names it in errors.
pub fn apply(config: &Config, text: &str, path: &str) -> Result<Config, String> {
    let overlay: toml::Table = toml::from_str(text).map_err(|e| {
        let line = e.span().map_or(1, |s| {
            text[..s.start.min(text.len())].matches('\n').count() + 1
        });
        format!("{path}:{line}: {}", e.message())
    })?;
    let mut tree = toml::Table::try_from(config).map_err(|e| format!("{path}: {e}"))?;
    for (section, fields) in overlay {
        let (Some(toml::Value::Table(dst)), toml::Value::Table(src)) =
            (tree.get_mut(&section), fields)
        else {
            return Err(format!(
                "{path}: [{section}] is not a section of the configuration"
            ));
        };
        for (k, v) in src {
            if !dst.contains_key(&k) {
                return Err(format!("{path}: unknown key {section}.{k}"));
            }
            dst.insert(k, v);
        }
    }
    let next: Config = toml::Value::Table(tree)
        .try_into()
        .map_err(|e: toml::de::Error| format!("{path}: {}", e.message()))?;
    match next.check().into_iter().next() {
        Some(issue) => Err(format!("{path}: {issue}")),
        None => Ok(next),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_jackal_profile_applies() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/robots/jackal.toml"
        );
        let text = std::fs::read_to_string(path).unwrap();
        let c = apply(&Config::default(), &text, "jackal.toml").unwrap();
        assert!(
            (c.robot.length_m - 0.508).abs() < 0.05,
            "{}",
            c.robot.length_m
        );
        assert_eq!(c.fuzzy, Config::default().fuzzy);
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused() {
        let e = apply(&Config::default(), "[robot]\nlenght_m = 1.0\n", "p.toml").unwrap_err();
        assert!(e.contains("unknown key robot.lenght_m"), "{e}");
        let e = apply(&Config::default(), "[robot]\nlength_m = -1.0\n", "p.toml").unwrap_err();
        assert!(e.contains("robot.length_m"), "{e}");
        let e = apply(&Config::default(), "[robut]\nx = 1\n", "p.toml").unwrap_err();
        assert!(e.contains("[robut]"), "{e}");
    }
}
