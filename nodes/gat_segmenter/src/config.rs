//! Parameters of the GAT segmenter (see README.md).

use std::path::PathBuf;

use affgrasp_cell::camera_service::CameraServiceConfig;
use affgrasp_cell::params::Validate;
use serde::Deserialize;

use crate::model::Precision;
use crate::segment::SegmentParams;

fn d_true() -> bool {
    true
}
/// Two intra-op threads (the 2026-12-16 benchmark: replay task to grasps 235 against 286 ms p50
/// with one).
fn d_threads() -> usize {
    2
}
/// Batches of 1 to 8 crops at start-up (docs/measurements.md, "Task latency").
fn d_warmup() -> usize {
    8
}
fn d_area() -> usize {
    20
}
fn d_min_score() -> f32 {
    0.75
}
fn d_margin() -> f64 {
    0.15
}
fn d_non_tool_score() -> f32 {
    0.9
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The robot description: the camera's pose in the base frame comes from it.
    pub urdf_path: PathBuf,
    /// The GAT model directory (ONNX files + metadata.json: classes, input size, normalisation, tau).
    pub model_dir: PathBuf,
    /// Run the graph with the depth feature injector (false: the RGB-only export).
    #[serde(default = "d_true")]
    pub use_depth: bool,
    /// The graph's arithmetic, `fp32` or `int8` (absent: the model folder's default,
    /// `metadata.json` `precision`; the shipped model's is int8).
    #[serde(default)]
    pub precision: Option<Precision>,
    /// ONNX Runtime intra-op threads.
    #[serde(default = "d_threads")]
    pub threads: usize,
    /// Let idle ONNX Runtime threads spin-wait during a run (off: they sleep and yield the cores
    /// to other processes; the cell's launch files turn it on, see `GatOptions::spinning`).
    #[serde(default)]
    pub spin_wait: bool,
    /// Run the model at start-up for each batch size up to this many crops, so that the first
    /// task is as fast as the next ones (0: no warm-up).
    #[serde(default = "d_warmup")]
    pub warmup_crops: usize,
    /// An object needs at least this many of its pixels decoded as the affordance to score.
    #[serde(default = "d_area")]
    pub min_area_px: usize,
    /// No object is chosen below this score (0..1).
    #[serde(default = "d_min_score")]
    pub min_score: f32,
    /// Margin around an object's box in its crop, as a fraction of the box's long side.
    #[serde(default = "d_margin")]
    pub crop_margin: f64,
    /// Skip the crops of candidates the detector's classifier names as no tool (a target or a
    /// distractor kind of the object library) with at least `non_tool_min_score`.
    #[serde(default = "d_true")]
    pub skip_non_tools: bool,
    /// The least classifier score for `skip_non_tools` (0..1).
    #[serde(default = "d_non_tool_score")]
    pub non_tool_min_score: f32,
    /// The camera service's shared settings (`camera.base_frame`, `camera.max_frame_age_s`,
    /// `camera.first_frame_wait_s`).
    #[serde(default)]
    pub camera: CameraServiceConfig,
}

impl Validate for Config {
    fn validate(&self) -> Result<(), String> {
        if self.threads == 0 {
            return Err("`threads` must be at least 1".into());
        }
        if !(0.0..=1.0).contains(&self.min_score) {
            return Err("`min_score` must be in [0, 1]".into());
        }
        if !(0.0..=1.0).contains(&self.non_tool_min_score) {
            return Err("`non_tool_min_score` must be in [0, 1]".into());
        }
        self.camera.validate()?;
        if !(self.crop_margin >= 0.0) {
            return Err("`crop_margin` must not be negative".into());
        }
        Ok(())
    }
}

impl Config {
    /// The parameters of each request's segmentation.
    pub fn segment_params(&self) -> SegmentParams {
        SegmentParams {
            crop_margin: self.crop_margin,
            min_area_px: self.min_area_px,
            min_score: self.min_score,
            skip_non_tools_above: self.skip_non_tools.then_some(self.non_tool_min_score),
        }
    }
}
