//! GAT inference per 224x224 crop through ort, with and without the depth feature injector.
//!
//!     cargo bench -p gat_segmenter --bench gat_infer            # the shipped model
//!     GAT_MODEL_DIR=<dir> GAT_BENCH_ITERS=50 cargo bench -p gat_segmenter --bench gat_infer
//!
//! Needs ONNX Runtime (AFFGRASP_VENV or ORT_DYLIB_PATH). Prints mean / median / p90 ms per crop
//! for batch 1 with 1 and 2 intra-op threads, and batch 8 with 2 threads; GAT_BENCH_JSON=<file>
//! also writes them as JSON. The machine and its load go beside any number you report.

use std::path::PathBuf;
use std::time::Instant;

use gat_segmenter::model::{Crop, DepthMode, GatModel, GatOptions};

fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (mean, v[v.len() / 2], v[(v.len() * 9 / 10).min(v.len() - 1)])
}

fn main() {
    let dir = std::env::var_os("GAT_MODEL_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("models")
                .join("gat_mobilenetv2_sim_v1")
        });
    let iters: usize = std::env::var("GAT_BENCH_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    let (w, h) = (224usize, 224usize);
    // a synthetic crop: a gradient image and a tilted plane of depth
    let rgb: Vec<u8> = (0..w * h * 3).map(|i| ((i * 7) % 251) as u8).collect();
    let depth: Vec<f32> = (0..w * h).map(|i| 0.6 + 0.001 * ((i / w) as f32)).collect();
    let mut rows = Vec::new();
    for (mode, name) in [
        (DepthMode::WithDepth, "with injector"),
        (DepthMode::NoDepth, "without injector"),
    ] {
        for (threads, batch) in [(1usize, 1usize), (2, 1), (2, 8)] {
            let opts = GatOptions {
                threads,
                depth: mode,
                runtime_library: None,
            };
            let mut model = match GatModel::load(&dir, &opts) {
                Ok(m) => m,
                Err(e) => {
                    eprintln!("gat_infer: skipped ({name}): {e}");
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
            let mut times = Vec::with_capacity(iters);
            for _ in 0..iters {
                let t = Instant::now();
                if let Err(e) = model.infer(&crops) {
                    eprintln!("gat_infer: {e}");
                    return;
                }
                times.push(t.elapsed().as_secs_f64() * 1000.0 / batch as f64);
            }
            let (mean, median, p90) = stats(times);
            println!("{name:<17} threads {threads} batch {batch}: mean {mean:7.2} ms/crop  median {median:7.2}  p90 {p90:7.2}");
            rows.push(format!(
                "{{\"mode\":\"{name}\",\"threads\":{threads},\"batch\":{batch},\"mean_ms\":{mean:.3},\"median_ms\":{median:.3},\"p90_ms\":{p90:.3},\"iters\":{iters}}}"
            ));
        }
    }
    if let Some(path) = std::env::var_os("GAT_BENCH_JSON") {
        let body = format!(
            "{{\"model_dir\":{:?},\"results\":[{}]}}\n",
            dir.display().to_string(),
            rows.join(",")
        );
        if let Err(e) = std::fs::write(&path, body) {
            eprintln!("gat_infer: writing {path:?}: {e}");
        }
    }
}
