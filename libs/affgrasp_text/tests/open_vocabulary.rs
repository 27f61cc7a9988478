//! The task reader with the real sentence encoder over the phrasing sets (tests/data/phrasings):
//! the open-vocabulary set (verbs and objects outside the lexicon; thresholds set on its dev split
//! only) and the exact parser's set, which the encoder behind it must not break. Needs the model
//! scripts/text_model.sh installs; fails without it.
//!
//! `cargo test -p affgrasp_text --test open_vocabulary -- --nocapture` prints every split's score
//! and each string read wrong.

use affgrasp_core::task::{verbs, Task};
use affgrasp_core::vocabulary::{library_class, normalise_words};
use affgrasp_fixtures::phrasings::load;
use affgrasp_text::{default_model_dir, ReadError, SentenceEncoder, TaskReader};

fn object(phrase: &str) -> String {
    library_class(phrase)
        .map(String::from)
        .or_else(|| normalise_words(phrase).pop())
        .unwrap_or_default()
}

/// What a refusal says "did you mean" about ("verb" or "tool"), and what it suggests: the
/// affordances of the two verbs, or the two tools.
fn suggested(e: &ReadError) -> (&'static str, Vec<String>) {
    let ReadError::Unsure {
        what, candidates, ..
    } = e
    else {
        return ("", Vec::new());
    };
    let two = candidates.iter().take(2);
    let names = match *what {
        "verb" => two
            .filter_map(|(w, _)| verbs().iter().find(|(v, _)| v == w))
            .map(|(_, a)| a.name().to_string())
            .collect(),
        _ => two.map(|(w, _)| w.clone()).collect(),
    };
    (what, names)
}

fn reading(reader: &mut TaskReader, text: &str) -> (String, String, (&'static str, Vec<String>)) {
    match reader.read(text) {
        Ok(r) => {
            let how = r
                .guesses
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join("; ");
            let got = match r.task {
                Task::Use {
                    affordance,
                    target,
                    tool,
                    ..
                } => {
                    let mut s = format!("{affordance} {}", object(&target));
                    if let Some(t) = tool {
                        s.push(' ');
                        s.push_str(&object(&t));
                    }
                    s
                }
                Task::Handover { object: o } => format!("hand {}", object(&o)),
            };
            (got, how, ("", Vec::new()))
        }
        Err(e @ ReadError::Model(_)) => panic!("{text:?}: {e}"),
        Err(e) => ("refuse".to_string(), e.to_string(), suggested(&e)),
    }
}

struct Score {
    right: usize,
    total: usize,
    refused: usize,
    to_refuse: usize,
    /// read as a task of another affordance (or as a task where a refusal was asked for)
    wrongly_read: usize,
    /// tasks refused for a verb, and those with the verb's affordance among the two suggested
    refused_verbs: usize,
    verb_suggested_right: usize,
    /// tasks refused for a tool, and those with the tool asked for among the two suggested
    refused_tools: usize,
    tool_suggested_right: usize,
}

fn score(reader: &mut TaskReader, split: &str) -> Score {
    let mut s = Score {
        right: 0,
        total: 0,
        refused: 0,
        to_refuse: 0,
        wrongly_read: 0,
        refused_verbs: 0,
        verb_suggested_right: 0,
        refused_tools: 0,
        tool_suggested_right: 0,
    };
    for (text, want) in load(split) {
        let (got, how, (what, suggestions)) = reading(reader, &text);
        s.total += 1;
        if want == "refuse" {
            s.to_refuse += 1;
        }
        if got == want {
            s.right += 1;
            s.refused += usize::from(want == "refuse");
            if want != "refuse" && !how.is_empty() {
                println!("  {split}: {text:?} -> {got}, by similarity: {how}");
            }
        } else {
            // a task read with another affordance than the one asked for, or a string that must
            // be refused read as a task
            let first = |r: &str| r.split(' ').next().unwrap_or_default().to_string();
            s.wrongly_read += usize::from(got != "refuse" && first(&got) != first(&want));
            let affordance = want.split(' ').next().unwrap_or_default().to_string();
            let tool = want.split(' ').next_back().unwrap_or_default().to_string();
            match (got.as_str(), what) {
                ("refuse", "verb") => {
                    s.refused_verbs += 1;
                    s.verb_suggested_right += usize::from(suggestions.contains(&affordance));
                }
                ("refuse", "tool") => {
                    s.refused_tools += 1;
                    s.tool_suggested_right += usize::from(suggestions.contains(&tool));
                }
                _ => {}
            }
            println!("  {split}: {text:?} -> {got} (want {want}) {how}");
        }
    }
    println!(
        "{split}: {} of {} read exactly right ({:.1} %); {} of {} must-refuse strings refused; \
         {} read as another affordance; of {} tasks refused for the verb, {} with the right \
         affordance among the two verbs suggested; of {} refused for the tool, {} with the right tool \
         among the two suggested",
        s.right,
        s.total,
        100.0 * s.right as f64 / s.total as f64,
        s.refused,
        s.to_refuse,
        s.wrongly_read,
        s.refused_verbs,
        s.verb_suggested_right,
        s.refused_tools,
        s.tool_suggested_right
    );
    s
}

#[test]
fn phrasing_sets_through_the_encoder() {
    let dir = default_model_dir().expect("no HOME or AFFGRASP_CACHE to find the model under");
    let enc = SentenceEncoder::load(&dir, 1)
        .unwrap_or_else(|e| panic!("{e} (run scripts/text_model.sh, which scripts/setup.sh runs)"));
    let mut reader = TaskReader::with_encoder(enc).unwrap();

    // the exact parser's set: the encoder behind it keeps its floors
    let _ = score(&mut reader, "dev");
    let test = score(&mut reader, "test");
    assert!(test.right * 100 >= test.total * 95, "exact set, test split");
    assert_eq!(
        test.refused, test.to_refuse,
        "exact set, test split: refusals"
    );

    // the open-vocabulary set: every string that must be refused is refused on the test split
    let _ = score(&mut reader, "open_vocabulary_dev");
    let ov = score(&mut reader, "open_vocabulary_test");
    assert_eq!(
        ov.refused, ov.to_refuse,
        "open-vocabulary set, test split: refusals"
    );
}
