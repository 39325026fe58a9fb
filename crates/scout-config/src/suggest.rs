//! "Did you mean": the closest known key to a misspelt one.

use crate::load::known_keys;

/// The known key closest to `key`, if one is close enough to be a likely typo.
///
/// A field name that exists in exactly one section is suggested even when the section is
/// missing or wrong (`k_a` or `speed.k_a` -> `fuzzy.k_a`); otherwise the closest key by edit
/// distance, within about a third of its length.
pub fn did_you_mean(key: &str) -> Option<String> {
    let keys = known_keys();
    let field = key.rsplit('.').next().unwrap_or(key);
    let same_field: Vec<&String> = keys
        .iter()
        .filter(|k| k.rsplit('.').next() == Some(field))
        .collect();
    if let [only] = same_field.as_slice() {
        return Some((*only).clone());
    }
    if !key.contains('.') {
        // A bare section name.
        let mut sections: Vec<&str> = keys.iter().filter_map(|k| k.split('.').next()).collect();
        sections.dedup();
        if let Some(s) = closest(key, sections.into_iter()) {
            return Some(s.to_owned());
        }
    }
    closest(key, keys.iter().map(String::as_str)).map(str::to_owned)
}

/// The candidate closest to `word` by edit distance, if within a third of its length (at
/// least 2 edits allowed).
pub fn closest<'a>(word: &str, candidates: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .map(|c| (strsim::damerau_levenshtein(word, c), c))
        .filter(|(d, c)| *d <= 2.max(c.chars().count() / 3))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn typos_in_section_or_field() {
        assert_eq!(did_you_mean("fuzy.k_a").as_deref(), Some("fuzzy.k_a"));
        assert_eq!(
            did_you_mean("laser.max_rnage_m").as_deref(),
            Some("laser.max_range_m")
        );
        assert_eq!(
            did_you_mean("speed.v_max").as_deref(),
            Some("speed.v_max_mps")
        );
    }

    #[test]
    fn field_in_the_wrong_section() {
        assert_eq!(did_you_mean("speed.k_a").as_deref(), Some("fuzzy.k_a"));
        assert_eq!(did_you_mean("k_a").as_deref(), Some("fuzzy.k_a"));
    }

    #[test]
    fn bare_section() {
        assert_eq!(did_you_mean("fuzy").as_deref(), Some("fuzzy"));
    }

    #[test]
    fn nothing_close() {
        assert_eq!(did_you_mean("completely.unrelated_thing"), None);
    }

    #[test]
    fn closest_variant() {
        assert_eq!(closest("usbb", ["usb", "tcp"].into_iter()), Some("usb"));
        assert_eq!(closest("serial", ["usb", "tcp"].into_iter()), None);
    }
}
