//! The phrasing set (tests/data/phrasings): every string read through `parse_task` and the
//! vocabulary, against the reading it must get. The parser is tuned on the dev split only; the
//! test split holds the floors: at least 95 % read exactly right, and every string that must be
//! refused refused.

use affgrasp_core::task::{parse_task, Task};
use affgrasp_core::vocabulary::{library_class, normalise_words};
use affgrasp_fixtures::phrasings::load;

/// An object phrase as the object library's type, else its last word.
fn object(phrase: &str) -> String {
    library_class(phrase)
        .map(String::from)
        .or_else(|| normalise_words(phrase).pop())
        .unwrap_or_default()
}

/// How the cell reads `text`, in the set's notation.
fn reading(text: &str) -> String {
    match parse_task(text) {
        Ok(Task::Use {
            affordance,
            target,
            tool,
            ..
        }) => {
            let mut r = format!("{affordance} {}", object(&target));
            if let Some(t) = tool {
                r.push(' ');
                r.push_str(&object(&t));
            }
            r
        }
        Ok(Task::Handover { object: o }) => format!("hand {}", object(&o)),
        Err(_) => "refuse".to_string(),
    }
}

struct Score {
    right: usize,
    total: usize,
    refused: usize,
    to_refuse: usize,
}

fn score(split: &str) -> Score {
    let entries = load(split);
    let mut s = Score {
        right: 0,
        total: entries.len(),
        refused: 0,
        to_refuse: 0,
    };
    for (text, want) in &entries {
        let got = reading(text);
        if got == *want {
            s.right += 1;
        } else {
            println!("{split}: {text:?}: read as {got:?}, should be {want:?}");
        }
        if want == "refuse" {
            s.to_refuse += 1;
            s.refused += usize::from(got == "refuse");
        }
    }
    println!(
        "{split}: {} of {} read exactly right ({:.1} %); {} of {} that must be refused refused",
        s.right,
        s.total,
        100.0 * s.right as f64 / s.total as f64,
        s.refused,
        s.to_refuse
    );
    s
}

#[test]
fn the_dev_split_is_read_and_its_misreadings_listed() {
    let s = score("dev");
    // the dev split is what the parser was tuned on: it must stay at least as good as the test
    // split's floor
    assert!(
        s.right * 100 >= s.total * 95,
        "dev: {} of {}",
        s.right,
        s.total
    );
}

#[test]
fn the_test_split_reads_95_percent_right_and_refuses_every_string_it_must() {
    let s = score("test");
    assert!(
        s.right * 100 >= s.total * 95,
        "test: {} of {}",
        s.right,
        s.total
    );
    assert_eq!(s.refused, s.to_refuse, "test: strings that must be refused");
}
