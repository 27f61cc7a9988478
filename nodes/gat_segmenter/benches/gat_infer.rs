//! GAT inference per 224x224 crop through ort, fp32 and int8 (the model folder's QDQ files), with
//! and without the depth feature injector, 1 and 2 intra-op threads (and 2 with ONNX Runtime's
//! spin-waiting on, its default; the node turns it off) side by side in one run.
//!
//!     cargo bench -p gat_segmenter --bench gat_infer            # the shipped model
//!     GAT_MODEL_DIR=<dir> GAT_BENCH_ITERS=50 GAT_BENCH_JSON=bench.json cargo bench -p gat_segmenter --bench gat_infer
//!
//! Needs ONNX Runtime (AFFGRASP_VENV or ORT_DYLIB_PATH). Measures batch 1 with 1 and 2 threads and
//! batch 8 with 2 threads, for each graph, in the same process, in turns (every row a share of its
//! calls in each of five rounds); prints a table of
//! mean / median / p90 ms per crop with the ratios (1 thread / 2 threads; with / without the
//! injector; fp32 / int8), and GAT_BENCH_JSON=<file> writes the same as JSON. Put the machine and its load beside
//! any number you report: this is a wall-clock measurement, not a test.

use std::path::PathBuf;
use std::time::Instant;

use gat_segmenter::model::{Crop, DepthMode, GatModel, GatOptions, Precision};

/// Turns in which every row's calls are timed.
const ROUNDS: usize = 5;

/// (threads, batch, spin-waiting)
const CONFIGS: [(usize, usize, bool); 4] =
    [(1, 1, false), (2, 1, false), (2, 1, true), (2, 8, false)];

struct Row {
    mode: &'static str,
    threads: usize,
    batch: usize,
    spinning: bool,
    mean: f64,
    median: f64,
    p90: f64,
}

fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (mean, v[v.len() / 2], v[(v.len() * 9 / 10).min(v.len() - 1)])
}

fn find(rows: &[Row], mode: &str, threads: usize, batch: usize, spinning: bool) -> Option<f64> {
    rows.iter()
        .find(|r| {
            r.mode == mode && r.threads == threads && r.batch == batch && r.spinning == spinning
        })
        .map(|r| r.median)
}

fn ratio(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    Some(a? / b?)
}

fn fmt(x: Option<f64>) -> String {
    x.map_or_else(|| "-".to_string(), |v| format!("{v:.2}"))
}

fn main() {
    let dir = std::env::var_os("GAT_MODEL_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("models")
                .join("gat_mobilenetv2_sim_v5")
        });
    let iters: usize = std::env::var("GAT_BENCH_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30)
        .max(1);
    let (w, h) = (224usize, 224usize);
    // a synthetic crop: a gradient image and a tilted plane of depth
    let rgb: Vec<u8> = (0..w * h * 3).map(|i| ((i * 7) % 251) as u8).collect();
    let depth: Vec<f32> = (0..w * h).map(|i| 0.6 + 0.001 * ((i / w) as f32)).collect();
    let modes = [
        (DepthMode::WithDepth, Precision::Fp32, "fp32, injector"),
        (DepthMode::NoDepth, Precision::Fp32, "fp32, no injector"),
        (DepthMode::WithDepth, Precision::Int8, "int8, injector"),
        (DepthMode::NoDepth, Precision::Int8, "int8, no injector"),
    ];
    // every graph and setting loaded first, then timed in turns (ROUNDS rounds of iters / ROUNDS
    // calls each), so that a change in the machine's speed meets every row alike
    struct Timed<'a> {
        name: &'static str,
        threads: usize,
        batch: usize,
        spinning: bool,
        model: GatModel,
        crops: Vec<Crop<'a>>,
        times: Vec<f64>,
    }
    let mut timed: Vec<Timed<'_>> = Vec::new();
    for (mode, precision, name) in modes {
        for (threads, batch, spinning) in CONFIGS {
            let opts = GatOptions {
                threads,
                spinning,
                depth: mode,
                precision: Some(precision),
                runtime_library: None,
            };
            let mut model = match GatModel::load(&dir, &opts) {
                Ok(m) => m,
                Err(e) => {
                    eprintln!("gat_infer: skipped ({name}, {threads} threads): {e}");
                    continue;
                }
            };
            let crop = Crop {
                width: w,
                height: h,
                rgb: &rgb,
                depth: (mode == DepthMode::WithDepth).then_some(&depth[..]),
            };
            let crops = vec![crop; batch];
            for _ in 0..3 {
                let _ = model.infer(&crops);
            }
            timed.push(Timed {
                name,
                threads,
                batch,
                spinning,
                model,
                crops,
                times: Vec::with_capacity(iters),
            });
        }
    }
    let per_round = iters.div_ceil(ROUNDS);
    for _ in 0..ROUNDS {
        for t in &mut timed {
            for _ in 0..per_round {
                let start = Instant::now();
                if let Err(e) = t.model.infer(&t.crops) {
                    eprintln!("gat_infer: {}: {e}", t.name);
                    return;
                }
                t.times
                    .push(start.elapsed().as_secs_f64() * 1000.0 / t.batch as f64);
            }
        }
    }
    let iters = per_round * ROUNDS;
    let rows: Vec<Row> = timed
        .into_iter()
        .map(|t| {
            let (mean, median, p90) = stats(t.times);
            Row {
                mode: t.name,
                threads: t.threads,
                batch: t.batch,
                spinning: t.spinning,
                mean,
                median,
                p90,
            }
        })
        .collect();
    if rows.is_empty() {
        eprintln!("gat_infer: nothing measured");
        return;
    }

    println!(
        "GAT inference, ms per 224x224 crop ({iters} timed calls each, model {})",
        dir.display()
    );
    println!(
        "{:<18} {:>5} {:>7} {:>5} {:>9} {:>9} {:>9}",
        "graph", "batch", "threads", "spin", "mean", "median", "p90"
    );
    for r in &rows {
        println!(
            "{:<18} {:>5} {:>7} {:>5} {:>9.2} {:>9.2} {:>9.2}",
            r.mode, r.batch, r.threads, r.spinning, r.mean, r.median, r.p90
        );
    }
    println!();
    println!("side by side, median ms per crop, batch 1:");
    println!(
        "{:<18} {:>9} {:>9} {:>13} {:>14} {:>14}",
        "graph", "1 thread", "2 threads", "1t/2t ratio", "2t spinning", "batch 8 (2t)"
    );
    let mut json_modes = Vec::new();
    for (_, _, name) in modes {
        let t1 = find(&rows, name, 1, 1, false);
        let t2 = find(&rows, name, 2, 1, false);
        let t2s = find(&rows, name, 2, 1, true);
        let b8 = find(&rows, name, 2, 8, false);
        println!(
            "{:<18} {:>9} {:>9} {:>13} {:>14} {:>14}",
            name,
            fmt(t1),
            fmt(t2),
            fmt(ratio(t1, t2)),
            fmt(t2s),
            fmt(b8)
        );
        json_modes.push(format!(
            "{{\"mode\":\"{name}\",\"median_ms_1_thread\":{},\"median_ms_2_threads\":{},\"ratio_1_over_2_threads\":{},\"median_ms_2_threads_spinning\":{},\"median_ms_batch8_2_threads\":{}}}",
            json_num(t1),
            json_num(t2),
            json_num(ratio(t1, t2)),
            json_num(t2s),
            json_num(b8)
        ));
    }
    // (what, numerator graph, denominator graph)
    let pairs = [
        (
            "with / without injector, fp32",
            "fp32, injector",
            "fp32, no injector",
        ),
        (
            "with / without injector, int8",
            "int8, injector",
            "int8, no injector",
        ),
        ("fp32 / int8, injector", "fp32, injector", "int8, injector"),
        (
            "fp32 / int8, no injector",
            "fp32, no injector",
            "int8, no injector",
        ),
    ];
    let mut json_ratios = Vec::new();
    for (what, num, den) in pairs {
        for (threads, batch, spinning) in CONFIGS {
            let r = ratio(
                find(&rows, num, threads, batch, spinning),
                find(&rows, den, threads, batch, spinning),
            );
            println!(
                "{what}, batch {batch}, {threads} thread(s), spinning {spinning}: {}",
                fmt(r)
            );
            json_ratios.push(format!(
                "{{\"ratio\":\"{what}\",\"threads\":{threads},\"batch\":{batch},\"spinning\":{spinning},\"value\":{}}}",
                json_num(r)
            ));
        }
    }

    if let Some(path) = std::env::var_os("GAT_BENCH_JSON") {
        let results: Vec<String> = rows
            .iter()
            .map(|r| {
                format!(
                    "{{\"mode\":\"{}\",\"threads\":{},\"batch\":{},\"spinning\":{},\"mean_ms\":{:.3},\"median_ms\":{:.3},\"p90_ms\":{:.3},\"iters\":{iters}}}",
                    r.mode, r.threads, r.batch, r.spinning, r.mean, r.median, r.p90
                )
            })
            .collect();
        let body = format!(
            "{{\"model_dir\":{:?},\"input\":[224,224],\"unit\":\"ms per crop\",\"results\":[{}],\"side_by_side\":[{}],\"ratios\":[{}]}}\n",
            dir.display().to_string(),
            results.join(","),
            json_modes.join(","),
            json_ratios.join(",")
        );
        if let Err(e) = std::fs::write(&path, body) {
            eprintln!("gat_infer: writing {path:?}: {e}");
        }
    }
}

fn json_num(x: Option<f64>) -> String {
    x.map_or_else(|| "null".to_string(), |v| format!("{v:.3}"))
}
