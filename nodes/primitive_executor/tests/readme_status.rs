//! The README's status tables name exactly the stages and states of `status.rs`, the words
//! clients of `/affgrasp/status` follow.

use primitive_executor::status::{GoalState, Stage};

fn section() -> String {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    readme
        .split("### Status on `/affgrasp/status`")
        .nth(1)
        .expect("the README's status section")
        .split("\n## ")
        .next()
        .unwrap()
        .to_string()
}

/// The backticked words of a table's column `col` (0-based), over rows that start with `| `.
fn words(table_rows: &[&str], col: usize) -> Vec<String> {
    let mut out = vec![];
    for row in table_rows {
        let Some(cell) = row.split('|').nth(col + 1) else {
            continue;
        };
        for (i, part) in cell.split('`').enumerate() {
            if i % 2 == 1 {
                out.push(part.to_string());
            }
        }
    }
    out.sort();
    out.dedup();
    out
}

#[test]
fn the_readme_status_tables_list_every_stage_and_state() {
    let text = section();
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("| `")).collect();
    let goal_rows: Vec<&str> = rows
        .iter()
        .copied()
        .filter(|r| {
            ["| `pick`", "| `place`", "| `task`"]
                .iter()
                .any(|g| r.starts_with(g))
        })
        .collect();
    assert_eq!(goal_rows.len(), 3, "{text}");
    let mut stages: Vec<String> = Stage::ALL.iter().map(|s| s.as_str().to_string()).collect();
    stages.sort();
    assert_eq!(words(&goal_rows, 1), stages);

    let state_rows: Vec<&str> = rows
        .iter()
        .copied()
        .filter(|r| !goal_rows.contains(r))
        .collect();
    let mut states: Vec<String> = [
        GoalState::Running,
        GoalState::Done,
        GoalState::Refused,
        GoalState::Failed,
        GoalState::Stopped,
    ]
    .iter()
    .map(|s| s.as_str().to_string())
    .collect();
    states.sort();
    assert_eq!(words(&state_rows, 0), states);
}
