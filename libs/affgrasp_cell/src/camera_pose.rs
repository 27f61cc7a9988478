//! The camera's pose in the base frame, as the cell's nodes use it: the URDF's, or the one
//! `camera_calibrator` found from what the camera sees of the table and the robot. A calibration
//! moves the URDF's camera mount in the node's robot model, as a hand-eye calibration updates a
//! URDF, so every frame of the camera moves with it.
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in (with `calibrated`) | `/camera_calibrator/camera_pose` | geometry_msgs/TransformStamped (the camera's optical frame in the base frame) | reliable, transient local, depth 1 |

use std::collections::BTreeSet;

use affgrasp_core::robot::{RobotError, RobotModel};
use affgrasp_wire::standard::TransformStamped;
use nalgebra::Isometry3;
use ros2_client::Subscription;

use crate::cell_node::{CellNode, StartError};
use crate::qos;

/// Where `camera_calibrator` publishes the camera's pose.
pub const CALIBRATED_POSE_TOPIC: &str = "/camera_calibrator/camera_pose";

/// Whose camera pose a node uses.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraPoseSource {
    /// the URDF's camera mount as it is on disk
    #[default]
    Urdf,
    /// the one on [`CALIBRATED_POSE_TOPIC`]: nothing is answered from a camera frame before it
    Calibrated,
}

#[derive(Debug, thiserror::Error)]
pub enum CameraPoseError {
    #[error("camera frame `{frame}`: {source}")]
    Robot { frame: String, source: RobotError },
    #[error("no calibrated pose of camera frame `{frame}` has come on {topic} (is camera_calibrator running, with the arm in view?)")]
    NotCalibrated { frame: String, topic: String },
}

#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("a calibrated camera pose in `{got}`, but this node's base frame is `{base}`")]
    WrongBase { got: String, base: String },
    #[error("a calibrated pose of `{0}` that is not a rigid motion (numbers not finite, or a quaternion not of unit length)")]
    NotRigid(String),
    #[error("a calibrated pose of `{frame}`: {source}")]
    Robot { frame: String, source: RobotError },
}

/// The robot model with the camera where the node's source puts it.
#[derive(Debug, Clone)]
pub struct CameraPoses {
    robot: RobotModel,
    base: String,
    source: CameraPoseSource,
    calibrated: BTreeSet<String>,
}

impl CameraPoses {
    pub fn new(robot: RobotModel, base: &str, source: CameraPoseSource) -> Self {
        CameraPoses {
            robot,
            base: base.to_string(),
            source,
            calibrated: BTreeSet::new(),
        }
    }

    pub fn source(&self) -> CameraPoseSource {
        self.source
    }

    /// The robot model, its camera mount moved by the calibrations applied.
    pub fn robot(&self) -> &RobotModel {
        &self.robot
    }

    /// Whether camera frames can be answered from: always with the URDF's pose, after the first
    /// calibration with the calibrated one.
    pub fn ready(&self) -> bool {
        self.source == CameraPoseSource::Urdf || !self.calibrated.is_empty()
    }

    /// Takes a calibration: the camera frame it names moves to its pose (and the frames fixed to
    /// it with it). Returns how far the frame moved, m and rad, for the log. A calibration that
    /// cannot be used changes nothing.
    pub fn apply(&mut self, msg: &TransformStamped) -> Result<(f64, f64), CalibrationError> {
        let frame = &msg.child_frame_id;
        if msg.header.frame_id != self.base {
            return Err(CalibrationError::WrongBase {
                got: msg.header.frame_id.clone(),
                base: self.base.clone(),
            });
        }
        let pose = msg
            .transform
            .to_isometry()
            .ok_or_else(|| CalibrationError::NotRigid(frame.clone()))?;
        let robot_error = |source| CalibrationError::Robot {
            frame: frame.clone(),
            source,
        };
        let before = self
            .robot
            .fixed_transform(&self.base, frame)
            .map_err(robot_error)?;
        self.robot
            .set_fixed_transform(&self.base, frame, &pose)
            .map_err(robot_error)?;
        self.calibrated.insert(frame.clone());
        let moved = before.inverse() * pose;
        Ok((moved.translation.vector.norm(), moved.rotation.angle()))
    }

    /// [`CameraPoses::apply`], logged: how far the camera moved, or why the calibration was
    /// refused.
    pub fn apply_logged(&mut self, msg: &TransformStamped) {
        match self.apply(msg) {
            Ok((moved, turned)) => tracing::info!(
                "camera `{}` calibrated: {:.1} mm and {:.3} deg from the URDF's pose",
                msg.child_frame_id,
                moved * 1e3,
                turned.to_degrees()
            ),
            Err(e) => tracing::error!("{e}"),
        }
    }

    /// The subscription to the calibrated pose a node with `source` reads: none for `urdf`.
    pub fn subscribe(
        node: &mut CellNode,
        source: CameraPoseSource,
    ) -> Result<Option<Subscription<TransformStamped>>, StartError> {
        match source {
            CameraPoseSource::Calibrated => Ok(Some(
                node.subscription::<TransformStamped>(CALIBRATED_POSE_TOPIC, qos::latched())?,
            )),
            CameraPoseSource::Urdf => Ok(None),
        }
    }

    /// The pose of camera frame `frame` in the base frame.
    pub fn camera_in_base(&self, frame: &str) -> Result<Isometry3<f64>, CameraPoseError> {
        if self.source == CameraPoseSource::Calibrated && !self.calibrated.contains(frame) {
            return Err(CameraPoseError::NotCalibrated {
                frame: frame.to_string(),
                topic: CALIBRATED_POSE_TOPIC.to_string(),
            });
        }
        self.robot
            .fixed_transform(&self.base, frame)
            .map_err(|source| CameraPoseError::Robot {
                frame: frame.to_string(),
                source,
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use affgrasp_wire::standard::{Header, Transform};

    const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/affgrasp_arm.urdf");
    const CAMERA: &str = "camera_optical_frame";

    fn calibration(base: &str, frame: &str, pose: &Isometry3<f64>) -> TransformStamped {
        TransformStamped {
            header: Header {
                frame_id: base.into(),
                ..Default::default()
            },
            child_frame_id: frame.into(),
            transform: Transform::from_isometry(pose),
        }
    }

    fn poses(source: CameraPoseSource) -> CameraPoses {
        CameraPoses::new(RobotModel::from_file(URDF).unwrap(), "base_link", source)
    }

    #[test]
    fn a_calibrated_node_answers_only_after_the_calibration_and_then_from_it() {
        let mut p = poses(CameraPoseSource::Calibrated);
        let urdf = p.robot().fixed_transform("base_link", CAMERA).unwrap();
        assert!(!p.ready());
        let e = p.camera_in_base(CAMERA).unwrap_err();
        assert!(e.to_string().contains(CALIBRATED_POSE_TOPIC), "{e}");
        let found =
            urdf * Isometry3::new([0.003, -0.002, 0.002].into(), [0.004, -0.003, 0.002].into());
        let (moved, turned) = p.apply(&calibration("base_link", CAMERA, &found)).unwrap();
        assert!(
            (moved - 0.0041).abs() < 2e-4 && (turned - 0.0054).abs() < 2e-4,
            "{moved} {turned}"
        );
        assert!(p.ready());
        let now = p.camera_in_base(CAMERA).unwrap();
        assert!((now.to_homogeneous() - found.to_homogeneous()).abs().max() < 1e-9);
    }

    #[test]
    fn a_urdf_node_is_ready_at_once_with_the_urdfs_pose() {
        let p = poses(CameraPoseSource::Urdf);
        assert!(p.ready());
        assert_eq!(
            p.camera_in_base(CAMERA).unwrap(),
            p.robot().fixed_transform("base_link", CAMERA).unwrap()
        );
        assert!(matches!(
            p.camera_in_base("nowhere"),
            Err(CameraPoseError::Robot { .. })
        ));
    }

    #[test]
    fn a_calibration_that_cannot_be_used_is_refused_and_changes_nothing() {
        let mut p = poses(CameraPoseSource::Calibrated);
        let urdf = p.robot().fixed_transform("base_link", CAMERA).unwrap();
        let e = p.apply(&calibration("world", CAMERA, &urdf)).unwrap_err();
        assert!(matches!(e, CalibrationError::WrongBase { .. }), "{e}");
        let mut bad = calibration("base_link", CAMERA, &urdf);
        bad.transform.rotation.w = f64::NAN;
        assert!(matches!(
            p.apply(&bad).unwrap_err(),
            CalibrationError::NotRigid(_)
        ));
        let r = &mut bad.transform.rotation;
        (r.w, r.x, r.y, r.z) = (0.0, 0.0, 0.0, 0.0); // no rotation at all
        assert!(matches!(
            p.apply(&bad).unwrap_err(),
            CalibrationError::NotRigid(_)
        ));
        // a frame an arm joint moves is no camera mount
        let e = p
            .apply(&calibration("base_link", "tcp", &urdf))
            .unwrap_err();
        assert!(matches!(e, CalibrationError::Robot { .. }), "{e}");
        assert!(!p.ready());
        assert_eq!(
            p.robot().fixed_transform("base_link", CAMERA).unwrap(),
            urdf
        );
    }

    #[test]
    fn the_source_is_named_in_snake_case_and_others_are_refused() {
        let s: CameraPoseSource = serde_yaml::from_str("calibrated").unwrap();
        assert_eq!(s, CameraPoseSource::Calibrated);
        assert!(serde_yaml::from_str::<CameraPoseSource>("guess").is_err());
    }
}
