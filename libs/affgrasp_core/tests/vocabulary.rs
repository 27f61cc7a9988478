//! The cell's one vocabulary (msgs/vocabulary.yaml) against its copies on the Rust side: the
//! affordances and the tool table of `task`, the object words of `vocabulary`, and the shipped
//! models' metadata (the target classifier's classes, the GAT's output classes).

use std::path::{Path, PathBuf};

use affgrasp_core::task::Affordance;
use affgrasp_core::vocabulary::{known_types, library_class};
use serde::Deserialize;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Vocabulary {
    affordances: Vec<String>,
    tools: Vec<(String, String)>,
    targets: Vec<String>,
    distractors: Vec<String>,
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn vocabulary() -> Vocabulary {
    let path = repo().join("msgs/vocabulary.yaml");
    serde_yaml::from_str(&read(&path)).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn json(rel: &str) -> serde_json::Value {
    let path = repo().join(rel);
    serde_json::from_str(&read(&path)).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn strings(v: &serde_json::Value, what: &str) -> Vec<String> {
    v.as_array()
        .unwrap_or_else(|| panic!("{what}: not a list"))
        .iter()
        .map(|s| {
            s.as_str()
                .unwrap_or_else(|| panic!("{what}: {s}"))
                .to_string()
        })
        .collect()
}

#[test]
fn the_task_affordances_and_tool_table_are_the_vocabulary() {
    let v = vocabulary();
    let names: Vec<&str> = Affordance::ALL.iter().map(|a| a.name()).collect();
    assert_eq!(names, v.affordances);
    for (tool, aff) in &v.tools {
        assert_eq!(
            Affordance::of_tool(tool).map(Affordance::name),
            Some(aff.as_str()),
            "{tool}"
        );
    }
    for other in v.targets.iter().chain(&v.distractors) {
        assert_eq!(Affordance::of_tool(other), None, "{other} is not a tool");
    }
}

#[test]
fn every_object_word_names_a_type_of_the_library_and_every_type_is_named() {
    let v = vocabulary();
    let library: Vec<&str> = v
        .tools
        .iter()
        .map(|(t, _)| t.as_str())
        .chain(v.targets.iter().map(String::as_str))
        .chain(v.distractors.iter().map(String::as_str))
        .collect();
    let mut known = known_types();
    known.sort_unstable();
    let mut sorted = library.clone();
    sorted.sort_unstable();
    assert_eq!(known, sorted);
    for t in library {
        assert_eq!(library_class(t), Some(t));
    }
}

#[test]
fn the_shipped_models_use_the_vocabulary() {
    let v = vocabulary();
    let classifier = json("nodes/detector/models/target_classifier/metadata.json");
    let want: Vec<String> = v
        .tools
        .iter()
        .map(|(t, _)| t.clone())
        .chain(v.targets.iter().cloned())
        .chain(v.distractors.iter().cloned())
        .collect();
    assert_eq!(strings(&classifier["classes"], "classifier classes"), want);
    let models = repo().join("nodes/gat_segmenter/models");
    let mut gats = 0;
    for dir in std::fs::read_dir(&models).unwrap_or_else(|e| panic!("{}: {e}", models.display())) {
        let meta = dir.unwrap().path().join("metadata.json");
        if meta.is_file() {
            let gat = json(meta.strip_prefix(repo()).unwrap().to_str().unwrap());
            assert_eq!(
                strings(&gat["classes"], "GAT classes"),
                v.affordances,
                "{}",
                meta.display()
            );
            gats += 1;
        }
    }
    assert!(gats > 0, "no GAT model in {}", models.display());
}
