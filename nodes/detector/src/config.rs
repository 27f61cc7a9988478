//! Parameters of the detector (see README.md).

use std::path::PathBuf;

use affgrasp_cell::camera_service::CameraServiceConfig;
use affgrasp_cell::params::Validate;
use affgrasp_core::depth_filter::DepthProfile;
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
    /// The depth it receives: `ideal` (the simulator's exact renders) or `rgbd` (a real RGB-D
    /// camera's), which the proposals are set for (`ProposalParams::for_depth`).
    #[serde(default)]
    pub depth_profile: DepthProfile,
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
        Ok(())
    }
}
