//! Property tests (proptest) on the text a user hands the cell: task strings and parameter files
//! (launch files: affgrasp_launch's tests). Whatever the input, the parsers answer Ok or a typed
//! error with a message, and never panic (cases per target: `affgrasp_fuzz`).

use affgrasp_cell::params::Parameters;
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_core::task::{parse_task, Task};
use affgrasp_fuzz::proptest::prelude::*;
use affgrasp_fuzz::{edited, fuzz};

/// Tasks as people type them: a polite start, a verb, fillers, a target, a named tool, end
/// punctuation, in random case and spacing; now and then a word from outside the vocabulary or
/// an odd character.
fn task_like() -> impl Strategy<Value = String> {
    let polite = prop::sample::select(vec![
        "",
        "please ",
        "could you ",
        "robot, ",
        "can you please ",
    ]);
    let verb = prop::sample::select(vec![
        "cut", "slice", "chop", "pound", "hammer", "hit", "hand me", "pass", "give me", "pass me",
        "use", "scoop", "saw", "",
    ]);
    let filler = prop::sample::select(vec!["", "the ", "a ", "some ", "that "]);
    let noun = prop::sample::select(vec![
        "cake",
        "nail",
        "bread",
        "knife",
        "hammer",
        "scissors",
        "loaf",
        "with",
        "",
        "the",
        "ß",
        "ＣＡＫＥ",
        "🔪",
        "nail\u{0}",
        "über-cake",
        "o'brien",
        "a_b",
    ]);
    let tool = prop::option::of((
        prop::sample::select(vec![" with ", " using ", " with the "]),
        noun.clone(),
    ));
    let end = prop::sample::select(vec!["", ".", "!", "?", " for me", ",", "..", " !"]);
    let spacing = prop::sample::select(vec![" ", "  ", "\t", " \n "]);
    (
        polite,
        verb,
        filler,
        noun,
        tool,
        end,
        spacing,
        any::<bool>(),
    )
        .prop_map(|(p, v, f, n, t, e, sp, upper)| {
            let (with, tool) = t.unwrap_or(("", ""));
            let s = format!("{p}{v} {f}{n}{with}{tool}{e}").replace(' ', sp);
            if upper {
                s.to_uppercase()
            } else {
                s
            }
        })
}

fn check_task(text: &str) -> Result<bool, TestCaseError> {
    match parse_task(text) {
        Ok(task) => {
            let words: Vec<&str> = match &task {
                Task::Use { target, tool, .. } => std::iter::once(target.as_str())
                    .chain(tool.as_deref())
                    .collect(),
                Task::Handover { object } => vec![object.as_str()],
            };
            for w in words {
                prop_assert!(!w.trim().is_empty(), "{text:?} -> {task:?}: an empty name");
                prop_assert!(w == w.trim(), "{text:?} -> {task:?}: untrimmed");
            }
            prop_assert!(!task.to_string().is_empty());
            Ok(true)
        }
        Err(e) => {
            prop_assert!(!e.to_string().is_empty(), "{text:?}: an empty error");
            Ok(false)
        }
    }
}

#[test]
fn fuzz_parse_task_any_text() {
    fuzz("parse_task (any text)", any::<String>(), |s| check_task(&s));
}

#[test]
fn fuzz_parse_task_task_like_text() {
    fuzz("parse_task (task-like text)", task_like(), |s| {
        let first = check_task(&s)?;
        // ASCII case never matters
        if s.is_ascii() {
            let a = parse_task(&s).map_err(|e| e.to_string());
            let b = parse_task(&s.to_ascii_uppercase()).map_err(|e| e.to_string());
            prop_assert_eq!(a.is_ok(), b.is_ok(), "{:?}", s);
            if let (Ok(a), Ok(b)) = (a, b) {
                prop_assert_eq!(a.to_string(), b.to_string());
            }
        }
        Ok(first)
    });
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct SomeConfig {
    urdf_path: String,
    #[serde(default)]
    rate_hz: f64,
    #[serde(default)]
    names: Vec<String>,
}

const PARAMS: &str = "/some_node:\n  ros__parameters:\n    urdf_path: urdf/affgrasp_arm.urdf\n    \
                      rate_hz: 30.0\n    names: [a, b]\n    use_sim_time: true\n";

#[test]
fn fuzz_parameter_files_and_overrides() {
    let dir = std::env::temp_dir().join(format!("affgrasp_fuzz_params_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("params.yaml");
    let override_value = prop::option::of((
        prop::sample::select(vec![
            "rate_hz",
            "urdf_path",
            "use_sim_time",
            "a.b.c",
            "",
            "names",
        ]),
        ".{0,12}",
    ));
    let strategy = (prop_oneof![edited(PARAMS), any::<String>()], override_value);
    fuzz("parameter files", strategy, |(text, over)| {
        std::fs::write(&file, &text).unwrap();
        let args = RosArgs {
            params_files: vec![file.clone()],
            params: over.into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
            ..RosArgs::default()
        };
        let loaded = Parameters::load(&args, "/some_node")
            .and_then(|p| p.into_config::<SomeConfig>("some_node"));
        match loaded {
            Ok(_) => Ok(true),
            Err(e) => {
                prop_assert!(!e.to_string().is_empty());
                Ok(false)
            }
        }
    });
    std::fs::remove_dir_all(&dir).ok();
}
