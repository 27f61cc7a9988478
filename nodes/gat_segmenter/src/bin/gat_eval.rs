//! gat_eval: evaluates a GAT model folder on a crop dataset (AED-sim) through ONNX Runtime, the
//! same code path as the node. Prints per-class IoU / F1 / Acc and the means, writes a JSON report
//! and a PNG grid of predictions next to the ground truth.
//!
//!     gat_eval --model nodes/gat_segmenter/models/<name> --data <aed_sim dir> \
//!         [--no-depth] [--threads 2] [--batch 8] [--json out.json] [--grid out.png]

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Parser;
use gat_segmenter::crops::{write_rgb, CropDataset, CropSample, Image};
use gat_segmenter::metrics::ConfusionMatrix;
use gat_segmenter::model::{Crop, DepthMode, GatModel, GatOptions, LabelMap, Precision};

#[derive(Parser, Debug)]
#[command(
    name = "gat_eval",
    about = "Evaluate a GAT model folder on a crop dataset (mIoU / F1 / Acc)"
)]
struct Args {
    /// Model folder (metadata.json + ONNX files)
    #[arg(long)]
    model: PathBuf,
    /// Crop dataset folder (index.json, rgb/, depth/, label/)
    #[arg(long)]
    data: PathBuf,
    /// Run the graph without the depth feature injector
    #[arg(long)]
    no_depth: bool,
    /// The graph's arithmetic: fp32 or int8 (default: the model folder's)
    #[arg(long)]
    precision: Option<Precision>,
    /// ONNX Runtime intra-op threads
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Crops per inference call
    #[arg(long, default_value_t = 8)]
    batch: usize,
    /// Evaluate only the first N crops
    #[arg(long)]
    limit: Option<usize>,
    /// Write the report here (JSON)
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write a PNG grid: rgb | ground truth | prediction, for `grid_rows` crops
    #[arg(long)]
    grid: Option<PathBuf>,
    #[arg(long, default_value_t = 24)]
    grid_rows: usize,
}

/// Colours per label (0 = background).
const PALETTE: [[u8; 3]; 9] = [
    [0, 0, 0],
    [230, 25, 75],  // grasp
    [60, 180, 75],  // cut
    [0, 130, 200],  // scoop
    [245, 130, 48], // pound
    [145, 30, 180], // support
    [70, 240, 240], // screw
    [255, 225, 25], // contain
    [240, 50, 230], // stick
];

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gat_eval: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn overlay(rgb: &Image<u8>, label: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(rgb.data.len());
    for (i, &l) in label.iter().enumerate() {
        let colour = PALETTE[l as usize % PALETTE.len()];
        for (c, &pc) in colour.iter().enumerate() {
            let v = rgb.data[i * 3 + c] as f32;
            let o = if l == 0 {
                v * 0.35
            } else {
                v * 0.3 + pc as f32 * 0.7
            };
            out.push(o.round().clamp(0.0, 255.0) as u8);
        }
    }
    out
}

fn run(a: Args) -> anyhow::Result<()> {
    let data = CropDataset::open(&a.data)?;
    let depth = if a.no_depth {
        DepthMode::NoDepth
    } else {
        DepthMode::WithDepth
    };
    let opts = GatOptions {
        threads: a.threads,
        spinning: false,
        depth,
        precision: a.precision,
        runtime_library: None,
    };
    let mut model = GatModel::load(&a.model, &opts)?;
    let meta = model.metadata().clone();
    if data.classes != meta.classes {
        bail!(
            "dataset classes {:?} differ from the model's {:?}",
            data.classes,
            meta.classes
        );
    }
    let n_classes = meta.classes.len() + 1;
    let n = a.limit.map_or(data.len(), |l| l.min(data.len()));
    if n == 0 {
        bail!("{}: no samples", a.data.display());
    }
    let mut cm = ConfusionMatrix::new(n_classes);
    let mut per_tool: std::collections::BTreeMap<String, ConfusionMatrix> = Default::default();
    // the grid shows crops spread over the whole set (the sets cycle through the 12 tools)
    let grid_rows = a.grid.as_ref().map_or(0, |_| a.grid_rows.min(n));
    let grid_pick: Vec<usize> = (0..grid_rows).map(|k| k * n / grid_rows.max(1)).collect();
    let mut grid_tiles: Vec<(CropSample, LabelMap)> = Vec::new();
    let mut infer_s = 0.0f64;
    let batch = a.batch.max(1);
    let t_all = Instant::now();
    for start in (0..n).step_by(batch) {
        let end = (start + batch).min(n);
        let samples: Vec<CropSample> = (start..end)
            .map(|i| data.load(i))
            .collect::<Result<_, _>>()?;
        let crops: Vec<Crop<'_>> = samples
            .iter()
            .map(|s| Crop {
                width: s.rgb.width,
                height: s.rgb.height,
                rgb: &s.rgb.data,
                depth: (depth == DepthMode::WithDepth).then_some(s.depth_m.as_slice()),
            })
            .collect();
        let t = Instant::now();
        let scores = model.infer(&crops)?;
        infer_s += t.elapsed().as_secs_f64();
        for (k, (s, sc)) in samples.into_iter().zip(scores).enumerate() {
            let pred = model.decode(&sc);
            cm.add(&s.label.data, &pred.data)
                .with_context(|| format!("sample {}", s.info.id))?;
            let tool = s.info.tool.clone().unwrap_or_else(|| "?".into());
            per_tool
                .entry(tool)
                .or_insert_with(|| ConfusionMatrix::new(n_classes))
                .add(&s.label.data, &pred.data)?;
            if grid_pick.contains(&(start + k)) {
                grid_tiles.push((s, pred));
            }
        }
    }
    let wall = t_all.elapsed().as_secs_f64();
    let s = cm.scores();
    println!(
        "gat_eval: {} on {} ({} crops, depth injector {})",
        meta.name,
        a.data.display(),
        n,
        if depth == DepthMode::WithDepth {
            "on"
        } else {
            "off"
        }
    );
    println!(
        "{:<10} {:>7} {:>7} {:>7} {:>10}",
        "class", "IoU", "F1", "Acc", "gt pixels"
    );
    for (k, c) in s.per_class.iter().enumerate() {
        println!(
            "{:<10} {:>7.2} {:>7.2} {:>7.2} {:>10}",
            meta.classes[k],
            100.0 * c.iou,
            100.0 * c.f1,
            100.0 * c.acc,
            c.gt_pixels
        );
    }
    println!(
        "{:<10} {:>7.2} {:>7.2} {:>7.2}",
        "mean",
        100.0 * s.miou,
        100.0 * s.f1,
        100.0 * s.acc
    );
    println!(
        "inference: {:.2} ms per crop ({}, batch {batch}, {} threads); total {:.1} s",
        1000.0 * infer_s / n as f64,
        model.precision(),
        a.threads,
        wall
    );
    if let Some(path) = &a.json {
        let tools: serde_json::Map<String, serde_json::Value> = per_tool
            .iter()
            .map(|(t, m)| {
                let ts = m.scores();
                (
                    t.clone(),
                    serde_json::json!({"miou": ts.miou, "f1": ts.f1, "acc": ts.acc}),
                )
            })
            .collect();
        let report = serde_json::json!({
            "model": meta.name,
            "model_dir": a.model,
            "model_file": model.model_path(),
            "data": a.data,
            "dataset_generator": data.generator,
            "count": n,
            "depth_injector": depth == DepthMode::WithDepth,
            "precision": model.precision().name(),
            "classes": meta.classes,
            "miou": s.miou, "f1": s.f1, "acc": s.acc,
            "per_class": s.per_class.iter().enumerate().map(|(k, c)| serde_json::json!({
                "class": meta.classes[k], "iou": c.iou, "f1": c.f1, "acc": c.acc,
                "precision": c.precision, "gt_pixels": c.gt_pixels, "pred_pixels": c.pred_pixels,
            })).collect::<Vec<_>>(),
            "per_tool": tools,
            "confusion": cm.counts(),
            "ms_per_crop": 1000.0 * infer_s / n as f64,
            "threads": a.threads,
            "batch": batch,
        });
        std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = &a.grid {
        write_grid(path, &grid_tiles)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// Rows of [rgb | ground truth | prediction], two crops per row.
fn write_grid(path: &std::path::Path, tiles: &[(CropSample, LabelMap)]) -> anyhow::Result<()> {
    if tiles.is_empty() {
        bail!("no crops for the grid");
    }
    let (w, h) = (tiles[0].0.rgb.width, tiles[0].0.rgb.height);
    let per_row = 2;
    let gap = 4;
    let cell_w = 3 * w + 2 * gap;
    let rows = tiles.len().div_ceil(per_row);
    let gw = per_row * cell_w + (per_row - 1) * 3 * gap;
    let gh = rows * h + (rows - 1) * gap;
    let mut img = vec![255u8; gw * gh * 3];
    for (i, (s, pred)) in tiles.iter().enumerate() {
        if (s.rgb.width, s.rgb.height) != (w, h) {
            continue;
        }
        let (r, c) = (i / per_row, i % per_row);
        let x0 = c * (cell_w + 3 * gap);
        let y0 = r * (h + gap);
        let panels = [
            s.rgb.data.clone(),
            overlay(&s.rgb, &s.label.data),
            overlay(&s.rgb, &pred.data),
        ];
        for (p, panel) in panels.iter().enumerate() {
            let px = x0 + p * (w + gap);
            for y in 0..h {
                let dst = ((y0 + y) * gw + px) * 3;
                img[dst..dst + w * 3].copy_from_slice(&panel[y * w * 3..(y + 1) * w * 3]);
            }
        }
    }
    write_rgb(
        path,
        &Image {
            width: gw,
            height: gh,
            channels: 3,
            data: img,
        },
    )?;
    Ok(())
}
