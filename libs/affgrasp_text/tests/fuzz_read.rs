//! Fuzz: the task reader with the real sentence encoder behind it, on any text and on task-like
//! text with made-up verbs and objects. Whatever the input, a task with trimmed, non-empty names
//! (and similarities that are cosines) or an error with a message; never a panic, and never an
//! error of the model itself. Needs scripts/text_model.sh's model.

use std::cell::RefCell;

use affgrasp_core::task::Task;
use affgrasp_fuzz::fuzz;
use affgrasp_fuzz::proptest::prelude::*;
use affgrasp_text::{default_model_dir, ReadError, SentenceEncoder, TaskReader};

fn reader() -> RefCell<TaskReader> {
    let dir = default_model_dir().expect("no HOME or AFFGRASP_CACHE");
    let enc = SentenceEncoder::load(&dir, 1)
        .unwrap_or_else(|e| panic!("{e} (run scripts/text_model.sh, which scripts/setup.sh runs)"));
    RefCell::new(TaskReader::with_encoder(enc).unwrap())
}

fn check(reader: &RefCell<TaskReader>, text: &str) -> Result<bool, TestCaseError> {
    match reader.borrow_mut().read(text) {
        Ok(r) => {
            let names: Vec<String> = match &r.task {
                Task::Use { target, tool, .. } => std::iter::once(target.clone())
                    .chain(tool.clone())
                    .collect(),
                Task::Handover { object } => vec![object.clone()],
            };
            for n in names {
                prop_assert!(!n.is_empty() && n == n.trim(), "{text:?} -> {:?}", r.task);
            }
            for g in &r.guesses {
                prop_assert!(
                    (-1.001..=1.001).contains(&g.similarity),
                    "{text:?}: similarity {}",
                    g.similarity
                );
            }
            Ok(true)
        }
        Err(e @ ReadError::Model(_)) => Err(TestCaseError::fail(format!("{text:?}: {e}"))),
        Err(e) => {
            prop_assert!(!e.to_string().is_empty(), "{text:?}: an empty error");
            Ok(false)
        }
    }
}

#[test]
fn fuzz_read_any_text() {
    let r = reader();
    fuzz(
        "task reader with encoder (any text)",
        any::<String>(),
        |s| check(&r, &s),
    );
}

#[test]
fn fuzz_read_made_up_verbs_and_objects() {
    let r = reader();
    let text = "(please )?[a-zA-Z]{1,12}( up| out)?( the| a)? [a-z]{1,10}( with the [a-z]{2,9}| into the [a-z]{2,8})?";
    fuzz("task reader with encoder (made-up words)", text, |s| {
        check(&r, &s)
    });
}
