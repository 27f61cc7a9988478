//! The property-test (fuzz) harness of the cell's input handlers. Each fuzz test runs a
//! proptest strategy through [`fuzz`], whose check returns whether the input was accepted
//! (`Ok(true)`), refused with a clear error (`Ok(false)`), or broke a property (`Err`); a panic
//! anywhere fails the test with the input proptest shrank it to. The number of cases comes from
//! `AFFGRASP_FUZZ_CASES` (default [`DEFAULT_CASES`]); `scripts/test.sh` runs the fuzz tests
//! with more and shows the count lines they print.

pub use proptest;
use proptest::arbitrary::any;
use proptest::strategy::Strategy;
use proptest::test_runner::{Config, TestCaseError, TestRunner};

/// Cases per target when `AFFGRASP_FUZZ_CASES` is not set (the plain `cargo test`).
pub const DEFAULT_CASES: u32 = 300;

/// Cases per target: `AFFGRASP_FUZZ_CASES`, else [`DEFAULT_CASES`].
pub fn cases() -> u32 {
    std::env::var("AFFGRASP_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|n| *n > 0)
        .unwrap_or(DEFAULT_CASES)
}

/// What one target's run saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FuzzCount {
    pub accepted: usize,
    pub refused: usize,
}

/// Runs `check` on [`cases`] inputs of `strategy` and prints
/// `fuzz TARGET: N cases, A accepted, R refused with an error, 0 panics`. Panics (failing the
/// test) with the shrunk input when a check fails or panics.
pub fn fuzz<S: Strategy>(
    target: &str,
    strategy: S,
    check: impl Fn(S::Value) -> Result<bool, TestCaseError>,
) -> FuzzCount {
    let config = Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    };
    let count = std::cell::Cell::new(FuzzCount {
        accepted: 0,
        refused: 0,
    });
    let mut runner = TestRunner::new(config);
    let result = runner.run(&strategy, |v| {
        let accepted = check(v)?;
        let mut c = count.get();
        if accepted {
            c.accepted += 1;
        } else {
            c.refused += 1;
        }
        count.set(c);
        Ok(())
    });
    if let Err(e) = result {
        panic!("fuzz {target}: {e}");
    }
    let c = count.get();
    println!(
        "fuzz {target}: {} cases, {} accepted, {} refused with an error, 0 panics",
        c.accepted + c.refused,
        c.accepted,
        c.refused
    );
    c
}

/// A real input file with random edits: characters deleted, inserted or replaced, runs repeated.
pub fn edited(original: &'static str) -> impl Strategy<Value = String> {
    let edit = (
        0usize..4,
        any::<proptest::sample::Index>(),
        0usize..12,
        ".{0,6}",
    );
    proptest::collection::vec(edit, 0..4).prop_map(move |edits| {
        let mut s: Vec<char> = original.chars().collect();
        for (kind, at, len, text) in edits {
            let i = at.index(s.len().max(1)).min(s.len());
            let j = (i + len).min(s.len());
            match kind {
                0 => {
                    s.drain(i..j);
                }
                1 => {
                    s.splice(i..i, text.chars());
                }
                2 => {
                    s.splice(i..j, text.chars());
                }
                _ => {
                    let dup: Vec<char> = s[i..j].to_vec();
                    s.splice(j..j, dup);
                }
            }
        }
        s.into_iter().collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn every_case_is_counted_once() {
        let c = fuzz("evens", 0u32..1000, |n| Ok(n % 2 == 0));
        // failing cases are shrunk and re-run, passing ones are not: the counts add to the cases
        assert_eq!(c.accepted + c.refused, cases() as usize);
        assert!(c.accepted > 0 && c.refused > 0, "{c:?}");
    }

    #[test]
    #[should_panic(expected = "fuzz broken: ")]
    fn a_broken_property_fails_the_test() {
        fuzz("broken", 0u32..1000, |n| {
            prop_assert!(n < 500);
            Ok(true)
        });
    }

    #[test]
    #[should_panic(expected = "fuzz panics: ")]
    fn a_panic_in_the_code_under_test_fails_the_test() {
        fuzz("panics", 0u32..1000, |n| {
            let v = [0u8; 10];
            Ok(v[n as usize] == 0)
        });
    }
}
