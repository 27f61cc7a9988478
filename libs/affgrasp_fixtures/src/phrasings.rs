//! The phrasing sets (`tests/data/phrasings/<split>.yaml`): task strings as people type them,
//! each with the reading it must get ("cut cake", "hand scissors", "refuse"). A split that is
//! missing, damaged or empty panics the test that loads it, naming the file.

use std::path::{Path, PathBuf};

/// Where the phrasing sets are.
pub fn phrasings_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/phrasings")
}

/// One split's `(task string, reading)` pairs, in file order.
pub fn load(split: &str) -> Vec<(String, String)> {
    let path = phrasings_dir().join(format!("{split}.yaml"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let entries: Vec<(String, String)> =
        serde_yaml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(!entries.is_empty(), "{}: no entries", path.display());
    entries
}

/// The task strings of `splits`, split after split.
pub fn strings(splits: &[&str]) -> Vec<String> {
    splits
        .iter()
        .flat_map(|split| load(split).into_iter().map(|(text, _)| text))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_split_loads() {
        for split in ["dev", "test", "open_vocabulary_dev", "open_vocabulary_test"] {
            // a task string may be empty (it must be refused); a reading never is
            assert!(load(split).iter().all(|(_, reading)| !reading.is_empty()));
        }
        assert_eq!(strings(&["dev"]).len(), load("dev").len());
    }
}
