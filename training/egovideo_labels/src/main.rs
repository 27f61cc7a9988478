//! `egovideo_labels run|score|bench`: see the crate README.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::{Parser, Subcommand};

use egovideo_labels::narrations::read_narrations;
use egovideo_labels::output::CropWriter;
use egovideo_labels::pipeline::{
    log_summary, Config, FunctionalMode, HandDetection, HandSource, Inputs, Pipeline,
};
use egovideo_labels::report::STEPS;
use egovideo_labels::score::score;
use egovideo_labels::segment::geodesic::GeodesicSegmenter;
use egovideo_labels::segment::grabcut::GrabCutSegmenter;
use egovideo_labels::segment::PromptSegmenter;

#[derive(Parser)]
#[command(
    name = "egovideo_labels",
    about = "Affordance pseudo-labels from egocentric video"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Args, Clone)]
struct RunArgs {
    /// frames folder: <frames>/<video_id>/frame_<10 digits>.jpg
    #[arg(long)]
    frames: PathBuf,
    /// narrations CSV in the EPIC-KITCHENS-100 layout
    #[arg(long)]
    narrations: PathBuf,
    /// detections folder: <detections>/<video_id>.jsonl
    #[arg(long)]
    detections: Option<PathBuf>,
    /// hand boxes: auto = the file's, or the hand detector for a video whose file is missing or has
    /// no hands; file = the file's only; detect = the detector always (object boxes still come
    /// from the file: there is no object detector)
    #[arg(long, value_enum, default_value = "auto")]
    hands: HandSource,
    /// folder with the converted MediaPipe palm model (default: $AFFGRASP_HAND_MODELS, else
    /// $AFFGRASP_CACHE/hand_models, else ~/.cache/affgrasp/hand_models; scripts/hand_models.sh)
    #[arg(long)]
    hand_models: Option<PathBuf>,
    /// output crops folder (GAT training layout)
    #[arg(long)]
    out: PathBuf,
    /// where the functional point comes from
    #[arg(long, value_enum, default_value = "auto")]
    functional: FunctionalMode,
    /// pipeline parameters as JSON (any subset of the config keys; `--print-config` shows them)
    #[arg(long)]
    config: Option<PathBuf>,
    /// the offline segmenter (ignored with --sam-encoder/--sam-decoder)
    #[arg(long, value_enum, default_value = "geodesic")]
    segmenter: SegmenterKind,
    /// SAM-style encoder ONNX (with --sam-decoder): segment with it instead
    #[arg(long, requires = "sam_decoder")]
    sam_encoder: Option<PathBuf>,
    #[arg(long, requires = "sam_encoder")]
    sam_decoder: Option<PathBuf>,
    /// the report as JSON (default <out>/report.json)
    #[arg(long)]
    report: Option<PathBuf>,
    #[arg(long)]
    no_progress: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum SegmenterKind {
    /// GrabCut seeded by the point prompts
    Grabcut,
    /// GrabCut for the object, colour-weighted geodesic split for the parts
    Geodesic,
}

#[derive(Subcommand)]
enum Cmd {
    /// run the pipeline and write crops, masks and the report
    Run(RunArgs),
    /// score written crops against simulated ground truth (egoclips gt/ folder)
    Score {
        #[arg(long)]
        crops: PathBuf,
        #[arg(long)]
        gt: PathBuf,
        #[arg(long)]
        json: Option<PathBuf>,
        /// also write the same crops with ground-truth labels here
        #[arg(long)]
        gt_crops_out: Option<PathBuf>,
    },
    /// run the pipeline and print clips per second by step (JSON with --json)
    Bench {
        #[command(flatten)]
        run: RunArgs,
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// print the default pipeline parameters as JSON
    PrintConfig,
}

fn load_config(a: &RunArgs) -> anyhow::Result<Config> {
    let mut c = serde_json::to_value(Config::default())?;
    if let Some(p) = &a.config {
        let text = std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?;
        let over: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{}", p.display()))?;
        let obj = over
            .as_object()
            .with_context(|| format!("{}: not a JSON object", p.display()))?;
        for (k, v) in obj {
            let slot = c
                .get_mut(k)
                .with_context(|| format!("{}: unknown key {k:?}", p.display()))?;
            *slot = v.clone();
        }
    }
    let mut c: Config = serde_json::from_value(c)?;
    c.functional = a.functional;
    Ok(c)
}

fn run(a: &RunArgs) -> anyhow::Result<egovideo_labels::report::Report> {
    let config = load_config(a)?;
    let narrations = read_narrations(&a.narrations)?;
    let mut seg: Box<dyn PromptSegmenter> = match (&a.sam_encoder, &a.sam_decoder) {
        (Some(e), Some(d)) => Box::new(egovideo_labels::segment::sam::SamSegmenter::load(e, d)?),
        _ => match a.segmenter {
            SegmenterKind::Grabcut => Box::new(GrabCutSegmenter::default()),
            SegmenterKind::Geodesic => Box::new(GeodesicSegmenter::default()),
        },
    };
    let generator = serde_json::json!({
        "package": "egovideo_labels", "narrations": a.narrations, "frames": a.frames,
        "detections": a.detections, "hands": a.hands, "segmenter": seg.name(), "config": config,
    });
    let mut writer = CropWriter::create(&a.out, config.crop_size, generator)?;
    let inputs = Inputs {
        frames: &a.frames,
        detections: a.detections.as_deref(),
        narrations: &narrations,
    };
    let model_dir = a
        .hand_models
        .clone()
        .unwrap_or_else(egovideo_labels::hands::default_model_dir);
    let report = Pipeline::new(config, seg.as_mut())
        .with_hands(HandDetection::new(a.hands, model_dir))
        .run(&inputs, &mut writer, !a.no_progress);
    writer.finish()?;
    let rp = a
        .report
        .clone()
        .unwrap_or_else(|| a.out.join("report.json"));
    std::fs::write(&rp, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("{}", rp.display()))?;
    log_summary(&report);
    Ok(report)
}

fn main() -> anyhow::Result<()> {
    affgrasp_core::logging::init("egovideo_labels");
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Run(a) => {
            let r = run(&a)?;
            print!("{}", r.table());
        }
        Cmd::Score {
            crops,
            gt,
            json,
            gt_crops_out,
        } => {
            let s = score(&crops, &gt, gt_crops_out.as_deref())?;
            print!("{}", s.table());
            if let Some(p) = json {
                std::fs::write(&p, serde_json::to_string_pretty(&s)?)?;
            }
        }
        Cmd::Bench { run: a, json } => {
            let t = Instant::now();
            let r = run(&a)?;
            let wall = t.elapsed().as_secs_f64();
            println!(
                "{:<18} {:>8} {:>10} {:>10}",
                "step", "clips", "seconds", "clips/s"
            );
            let mut rows = Vec::new();
            for step in STEPS {
                if let Some(c) = r.steps.get(step) {
                    let rate = if c.seconds > 0.0 {
                        c.entered as f64 / c.seconds
                    } else {
                        f64::INFINITY
                    };
                    println!(
                        "{:<18} {:>8} {:>10.3} {:>10.1}",
                        step, c.entered, c.seconds, rate
                    );
                    rows.push(serde_json::json!({"step": step, "clips": c.entered, "seconds": c.seconds, "clips_per_s": if rate.is_finite() { rate } else { -1.0 }}));
                }
            }
            let whole = r.take_clips as f64 / wall;
            println!(
                "{:<18} {:>8} {:>10.3} {:>10.2}",
                "whole pipeline", r.take_clips, wall, whole
            );
            if let Some(p) = json {
                let machine = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|s| {
                    s.lines()
                        .find(|l| l.starts_with("model name"))
                        .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
                });
                let v = serde_json::json!({"take_clips": r.take_clips, "written": r.written, "wall_s": wall,
                    "clips_per_s": whole, "steps": rows, "segmenter": r.segmenter,
                    "machine": {"cpu": machine, "threads": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0)}});
                std::fs::write(&p, serde_json::to_string_pretty(&v)?)?;
            }
        }
        Cmd::PrintConfig => println!("{}", serde_json::to_string_pretty(&Config::default())?),
    }
    Ok(())
}
