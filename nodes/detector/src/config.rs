//! Parameters of the detector (see README.md).

use std::path::PathBuf;

use affgrasp_cell::camera_service::CameraServiceConfig;
use affgrasp_cell::params::Validate;
use affgrasp_core::depth_filter::DepthSmoothing;
use serde::Deserialize;

use crate::recognition::Precision;
use crate::recognizer::RecognizerKind;

fn d_height() -> f64 {
    0.25
}
fn d_ws_min() -> [f64; 3] {
    [0.15, -0.60, -0.05]
}
fn d_ws_max() -> [f64; 3] {
    [0.90, 0.60, 0.40]
}
/// Batches of 1 to 8 crops at start-up (docs/measurements.md, "Task latency").
fn d_warmup() -> usize {
    8
}
fn d_threads() -> usize {
    1
}
fn d_precision() -> Precision {
    Precision::Int8
}
fn d_smoothing_radius() -> u32 {
    DepthSmoothing::OFF.radius
}
fn d_smoothing_step() -> f32 {
    DepthSmoothing::default().max_step
}

/// Where the detector takes the table plane from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TablePlane {
    /// z = 0 in the base frame, exactly: the camera pose in the URDF is taken as true.
    #[default]
    Known,
    /// Fitted to each depth image (RANSAC): right also where the camera's calibration is a few
    /// millimetres off, as a real one's is.
    Fit,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The robot description: the camera's pose in the base frame comes from it.
    pub urdf_path: PathBuf,
    /// What names the proposals: `classifier` (the crop classifier, default) or `open_vocab` (an
    /// open-vocabulary detector exported to ONNX).
    #[serde(default)]
    pub recognizer: RecognizerKind,
    /// The recognizer's model directory: the classifier's (model ONNX + metadata.json), or the
    /// open-vocabulary detector's (open_vocab.json + its model).
    pub model_dir: PathBuf,
    /// The camera service's shared settings (`camera.base_frame`, `camera.max_frame_age_s`,
    /// `camera.first_frame_wait_s`).
    #[serde(default)]
    pub camera: CameraServiceConfig,
    /// Points higher than this above the table are not objects (the arm at home), m.
    #[serde(default = "d_height")]
    pub max_object_height: f64,
    /// Objects are looked for in this box of base_link (leaves out the robot's base), m.
    #[serde(default = "d_ws_min")]
    pub workspace_min: [f64; 3],
    #[serde(default = "d_ws_max")]
    pub workspace_max: [f64; 3],
    /// ONNX Runtime intra-op threads.
    #[serde(default = "d_threads")]
    pub threads: usize,
    /// Run the classifier at start-up for each batch size up to this many crops, so that the
    /// first task is as fast as the next ones (0: no warm-up).
    #[serde(default = "d_warmup")]
    pub warmup_crops: usize,
    /// The classifier file to run: `int8` (the quantised one, default) or `fp32` (the classifier only).
    #[serde(default = "d_precision")]
    pub precision: Precision,
    /// The table plane: z = 0 (`known`) or fitted to each depth image (`fit`).
    #[serde(default)]
    pub table_plane: TablePlane,
    /// Edge-preserving median smoothing of the depth before proposals, window half-size in
    /// pixels (0: none; 2 for a real camera's depth).
    #[serde(default = "d_smoothing_radius")]
    pub depth_smoothing_radius: u32,
    /// Readings further than this from a pixel's take no part in its median, m.
    #[serde(default = "d_smoothing_step")]
    pub depth_smoothing_step: f32,
}

impl Config {
    pub fn depth_smoothing(&self) -> DepthSmoothing {
        DepthSmoothing {
            radius: self.depth_smoothing_radius,
            max_step: self.depth_smoothing_step,
        }
    }
}

impl Validate for Config {
    fn validate(&self) -> Result<(), String> {
        self.camera.validate()?;
        if !(self.max_object_height > 0.0) {
            return Err("`max_object_height` must be positive".into());
        }
        if (0..3).any(|i| self.workspace_min[i] >= self.workspace_max[i]) {
            return Err("`workspace_min` must be below `workspace_max` on every axis".into());
        }
        if self.threads == 0 {
            return Err("`threads` must be at least 1".into());
        }
        self.depth_smoothing()
            .validate()
            .map_err(|e| e.to_string())?;
        Ok(())
    }
}
