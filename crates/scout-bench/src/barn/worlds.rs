//! The BARN worlds from a folder of grid files, and their official optimal times.

use crate::BenchError;
use scout_sim::World;
use scout_types::limited::read_string_limited;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Every `.txt` grid in `dir`, in the numeric order of their names (world_2 before world_10).
pub(super) fn load_worlds(dir: &Path) -> Result<Vec<World>, BenchError> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| BenchError::Read {
            path: dir.to_owned(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        .collect();
    paths.sort_by_key(|p| {
        let stem = p
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("")
            .to_owned();
        let n: Option<u64> = stem.rsplit('_').next().and_then(|n| n.parse().ok());
        (n, stem)
    });
    paths
        .iter()
        .map(|p| World::load(p).map_err(BenchError::from))
        .collect()
}

/// The BARN index has a line per world: a file larger than this is not one.
const MAX_INDEX_BYTES: u64 = 16 << 20;

/// The optimal time of each world by name, from the `index.csv` beside the worlds' folder
/// (its sixth column); empty when there is none.
pub(super) fn official_ot(worlds_dir: &Path) -> HashMap<String, f64> {
    let Some(index) = worlds_dir.parent().map(|p| p.join("index.csv")) else {
        return HashMap::new();
    };
    // A missing or unreadable index only means no official times; one that is too large
    // for an index of a few hundred worlds is not one.
    let Ok(text) = read_string_limited(&index, "world index", MAX_INDEX_BYTES, None) else {
        return HashMap::new();
    };
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            Some((format!("world_{}", f.first()?), f.get(5)?.parse().ok()?))
        })
        .collect()
}
