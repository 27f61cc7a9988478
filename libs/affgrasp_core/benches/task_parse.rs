//! Task-string parsing latency: every string of the phrasing set (tests/data/phrasings, both
//! splits) read by `parse_task` and its words mapped to the object library, many times over.
//! Prints p50 / p99 / max per parse and writes out/bench/task_parse.json.
//!
//!     cargo bench -p affgrasp_cell --bench task_parse [-- --rounds N]

use std::path::PathBuf;
use std::time::Instant;

use affgrasp_core::task::{parse_task, Task};
use affgrasp_core::vocabulary::library_class;
use affgrasp_fixtures::phrasings::strings;

/// One reading as the cell makes it: the parse, then the target and tool as library types.
fn read(text: &str) -> usize {
    match parse_task(text) {
        Ok(Task::Use { target, tool, .. }) => {
            usize::from(library_class(&target).is_some())
                + usize::from(tool.as_deref().and_then(library_class).is_some())
        }
        Ok(Task::Handover { object }) => usize::from(library_class(&object).is_some()),
        Err(e) => e.to_string().len() % 2,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rounds: usize = args
        .iter()
        .position(|a| a == "--rounds")
        .and_then(|i| args.get(i + 1))
        .map(|v| v.parse().expect("--rounds takes a number"))
        .unwrap_or(200);
    let texts = strings(&["dev", "test"]);
    let mut ns: Vec<u64> = Vec::with_capacity(texts.len() * rounds);
    let mut sink = 0usize;
    for _ in 0..rounds {
        for t in &texts {
            let t0 = Instant::now();
            sink += read(std::hint::black_box(t));
            ns.push(t0.elapsed().as_nanos() as u64);
        }
    }
    ns.sort_unstable();
    let q = |p: f64| ns[((ns.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0;
    let (p50, p99, max) = (q(0.5), q(0.99), q(1.0));
    println!(
        "task parse + vocabulary: {} strings x {rounds} rounds: p50 {p50:.1} us, p99 {p99:.1} us, max {max:.1} us ({sink} names resolved)",
        texts.len()
    );
    let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../out/bench");
    std::fs::create_dir_all(&out).expect("out/bench");
    let json = format!(
        "{{\"strings\": {}, \"rounds\": {rounds}, \"p50_us\": {p50:.2}, \"p99_us\": {p99:.2}, \"max_us\": {max:.2}}}\n",
        texts.len()
    );
    std::fs::write(out.join("task_parse.json"), json).expect("out/bench/task_parse.json");
}
