//! Task reading with and without the sentence encoder, side by side in one run: every string of
//! the phrasing sets (tests/data/phrasings: the exact parser's and the open-vocabulary one) read
//! by the exact parser alone and by the reader with all-MiniLM-L6-v2 behind it, and the cost of
//! loading the encoder (time, and the process's resident memory before and after). Prints p50 /
//! p99 per reading and writes out/bench/task_read.json. Needs scripts/text_model.sh's model.
//!
//!     cargo bench -p affgrasp_text --bench task_read [-- --rounds N]

use std::path::PathBuf;
use std::time::Instant;

use affgrasp_fixtures::phrasings::strings;
use affgrasp_text::{default_model_dir, SentenceEncoder, TaskReader};

/// The process's resident memory, MiB (Linux).
fn rss_mib() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

struct Latency {
    p50: f64,
    p99: f64,
    max: f64,
    n: usize,
}

fn latency(reader: &mut TaskReader, texts: &[String], rounds: usize) -> Latency {
    let mut us = Vec::with_capacity(texts.len() * rounds);
    for _ in 0..rounds {
        for t in texts {
            let t0 = Instant::now();
            let r = reader.read(std::hint::black_box(t));
            us.push(t0.elapsed().as_secs_f64() * 1e6);
            std::hint::black_box(r.is_ok());
        }
    }
    us.sort_by(f64::total_cmp);
    let q = |p: f64| us[((us.len() - 1) as f64 * p).round() as usize];
    Latency {
        p50: q(0.5),
        p99: q(0.99),
        max: q(1.0),
        n: us.len(),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rounds: usize = args
        .iter()
        .position(|a| a == "--rounds")
        .and_then(|i| args.get(i + 1))
        .map(|v| v.parse().expect("--rounds takes a number"))
        .unwrap_or(5);
    let exact_set = strings(&["dev", "test"]);
    let open_set = strings(&["open_vocabulary_dev", "open_vocabulary_test"]);

    let rss0 = rss_mib();
    let t0 = Instant::now();
    let dir = default_model_dir().expect("no HOME or AFFGRASP_CACHE");
    let enc = SentenceEncoder::load(&dir, 1).unwrap_or_else(|e| panic!("{e}"));
    let load_ms = t0.elapsed().as_secs_f64() * 1e3;
    let t1 = Instant::now();
    let mut with = TaskReader::with_encoder(enc).expect("embedding the vocabulary");
    let anchors_ms = t1.elapsed().as_secs_f64() * 1e3;
    let rss1 = rss_mib();
    let mut exact = TaskReader::exact();

    let rows = [
        (
            "exact parser",
            "exact set",
            latency(&mut exact, &exact_set, rounds * 20),
        ),
        (
            "with encoder",
            "exact set",
            latency(&mut with, &exact_set, rounds),
        ),
        (
            "exact parser",
            "open-vocabulary set",
            latency(&mut exact, &open_set, rounds * 20),
        ),
        (
            "with encoder",
            "open-vocabulary set",
            latency(&mut with, &open_set, rounds),
        ),
    ];
    println!(
        "encoder load {load_ms:.0} ms + vocabulary embedded {anchors_ms:.0} ms; resident memory {rss0:.0} -> {rss1:.0} MiB (+{:.0})",
        rss1 - rss0
    );
    let mut json = format!(
        "{{\"load_ms\": {load_ms:.1}, \"anchors_ms\": {anchors_ms:.1}, \"rss_before_mib\": {rss0:.1}, \"rss_after_mib\": {rss1:.1}, \"rows\": ["
    );
    for (i, (reader, set, l)) in rows.iter().enumerate() {
        println!(
            "{reader:>12} on the {set:<20} {:>6} readings: p50 {:>8.1} us, p99 {:>8.1} us, max {:>8.1} us",
            l.n, l.p50, l.p99, l.max
        );
        json.push_str(&format!(
            "{}{{\"reader\": \"{reader}\", \"set\": \"{set}\", \"readings\": {}, \"p50_us\": {:.2}, \"p99_us\": {:.2}, \"max_us\": {:.2}}}",
            if i > 0 { ", " } else { "" },
            l.n,
            l.p50,
            l.p99,
            l.max
        ));
    }
    json.push_str("]}\n");
    let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../out/bench");
    std::fs::create_dir_all(&out).expect("out/bench");
    std::fs::write(out.join("task_read.json"), json).expect("out/bench/task_read.json");
}
