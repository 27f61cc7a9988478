//! Parameters of the grasp proposer (see README.md).

use std::path::PathBuf;

use affgrasp_cell::camera_service::CameraServiceConfig;
use affgrasp_cell::params::Validate;
use affgrasp_core::depth_filter::DepthProfile;
use serde::Deserialize;

use crate::answer::GraspArea;

fn d_samples() -> usize {
    160
}
fn d_seed() -> u64 {
    7
}
fn d_max() -> usize {
    20
}
fn d_stamp_tolerance() -> f64 {
    0.05
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The robot description: gripper geometry and the camera's pose come from it.
    pub urdf_path: PathBuf,
    /// Grasp samples per request.
    #[serde(default = "d_samples")]
    pub samples: usize,
    /// Sampling seed (the same request and frame give the same grasps).
    #[serde(default = "d_seed")]
    pub seed: u64,
    /// At most this many grasps per answer, best first.
    #[serde(default = "d_max")]
    pub max_grasps: usize,
    /// The camera service's shared settings; grasps are given in `camera.base_frame` (`camera.base_frame`, `camera.max_frame_age_s`,
    /// `camera.first_frame_wait_s`).
    #[serde(default)]
    pub camera: CameraServiceConfig,
    /// With no depth frame at the masks' stamp (one was lost), the nearest within this many
    /// seconds of it is used; none: the request is refused.
    #[serde(default = "d_stamp_tolerance")]
    pub depth_stamp_tolerance_s: f64,
    /// Where grasps are sampled: `part` (the graspable part; the functional one for a
    /// handover) or `whole_object` (both predicted parts: the trials' grasp-only baseline).
    #[serde(default)]
    pub grasp_area: GraspArea,
    /// The depth it receives: `ideal` (the simulator's exact renders) or `rgbd` (a real RGB-D
    /// camera's): smoothed, and heights taken from the table seen around the part
    /// (`GraspParams::for_depth`).
    #[serde(default)]
    pub depth_profile: DepthProfile,
}

impl Validate for Config {
    fn validate(&self) -> Result<(), String> {
        if self.samples == 0 || self.max_grasps == 0 {
            return Err("`samples` and `max_grasps` must be at least 1".into());
        }
        self.camera.validate()?;
        if !(self.depth_stamp_tolerance_s >= 0.0 && self.depth_stamp_tolerance_s.is_finite()) {
            return Err("`depth_stamp_tolerance_s` must be zero or positive".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_negative_or_non_finite_depth_stamp_tolerance_is_refused() {
        let ok: Config = serde_json::from_str(r#"{"urdf_path": "a.urdf"}"#).unwrap();
        assert_eq!(ok.validate(), Ok(()));
        assert_eq!(ok.depth_stamp_tolerance_s, 0.05);
        assert_eq!(ok.grasp_area, GraspArea::Part);
        for bad in [-0.1, f64::NAN, f64::INFINITY] {
            let c = Config {
                depth_stamp_tolerance_s: bad,
                ..ok.clone()
            };
            let e = c.validate().unwrap_err();
            assert!(e.contains("depth_stamp_tolerance_s"), "{bad}: {e}");
        }
    }

    #[test]
    fn the_grasp_area_is_part_or_whole_object() {
        let c: Config =
            serde_json::from_str(r#"{"urdf_path": "a.urdf", "grasp_area": "whole_object"}"#)
                .unwrap();
        assert_eq!(c.grasp_area, GraspArea::WholeObject);
        let e =
            serde_json::from_str::<Config>(r#"{"urdf_path": "a.urdf", "grasp_area": "handle"}"#)
                .unwrap_err()
                .to_string();
        assert!(e.contains("part") && e.contains("whole_object"), "{e}");
    }
}
