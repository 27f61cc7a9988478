//! The robot's transforms as tf2 reads them, computed from the URDF alone: one transform per joint,
//! from the joint's parent link to its child link. Fixed joints go on `/tf_static` once; the
//! others follow `/joint_states`. No DDS here.

use std::collections::HashMap;

use affgrasp_core::robot::{Joint, JointKind, RobotModel};
use affgrasp_wire::standard::{Header, JointState, Time, Transform, TransformStamped};
use thiserror::Error;

/// Why a `/joint_states` message gives no transforms. Nothing is published for it: a transform
/// built from a bad value would mislead every reader of `/tf`.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum JointStateError {
    #[error("joint_states has {names} names but {positions} positions")]
    Lengths { names: usize, positions: usize },
    #[error("joint_states gives `{joint}` as {value}, not a finite number")]
    NotFinite { joint: String, value: f64 },
    #[error("joint_states names `{0}` twice")]
    Duplicate(String),
}

/// The transforms of one `/joint_states` message.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTransforms {
    /// For every moving joint the message gives (mimic joints: or their leader), in URDF order.
    pub transforms: Vec<TransformStamped>,
    /// Names in the message that are no joint of the URDF (ignored, as robot_state_publisher does).
    pub unknown: Vec<String>,
    /// Moving joints of the URDF the message does not give: their child links get no transform.
    pub missing: Vec<String>,
}

/// The robot's tree as tf2 frames, with an optional prefix on every frame id (several robots in
/// one TF tree, as robot_state_publisher's `frame_prefix`).
pub struct TfTree<'a> {
    robot: &'a RobotModel,
    prefix: String,
}

impl<'a> TfTree<'a> {
    pub fn new(robot: &'a RobotModel, frame_prefix: &str) -> Self {
        TfTree {
            robot,
            prefix: frame_prefix.to_string(),
        }
    }

    fn stamped(&self, joint: &Joint, q: f64, stamp: Time) -> TransformStamped {
        TransformStamped {
            header: Header {
                stamp,
                frame_id: format!("{}{}", self.prefix, joint.parent),
            },
            child_frame_id: format!("{}{}", self.prefix, joint.child),
            transform: Transform::from_isometry(&joint.transform(q)),
        }
    }

    /// Every fixed joint's transform (for `/tf_static`: valid at all times, whatever `stamp`).
    pub fn static_transforms(&self, stamp: Time) -> Vec<TransformStamped> {
        self.robot
            .joints
            .iter()
            .filter(|j| j.kind == JointKind::Fixed)
            .map(|j| self.stamped(j, 0.0, stamp))
            .collect()
    }

    /// The moving joints' transforms at the message's positions, stamped with its stamp. A mimic
    /// joint the message leaves out follows its leader, as the URDF says.
    pub fn joint_transforms(&self, js: &JointState) -> Result<JointTransforms, JointStateError> {
        if js.name.len() != js.position.len() {
            return Err(JointStateError::Lengths {
                names: js.name.len(),
                positions: js.position.len(),
            });
        }
        let mut q: HashMap<&str, f64> = HashMap::with_capacity(js.name.len());
        for (n, &v) in js.name.iter().zip(&js.position) {
            if !v.is_finite() {
                return Err(JointStateError::NotFinite {
                    joint: n.clone(),
                    value: v,
                });
            }
            if q.insert(n.as_str(), v).is_some() {
                return Err(JointStateError::Duplicate(n.clone()));
            }
        }
        let unknown = js
            .name
            .iter()
            .filter(|n| self.robot.joint(n).is_none())
            .cloned()
            .collect();
        let mut out = JointTransforms {
            transforms: vec![],
            unknown,
            missing: vec![],
        };
        for j in self
            .robot
            .joints
            .iter()
            .filter(|j| j.kind != JointKind::Fixed)
        {
            let value = q.get(j.name.as_str()).copied().or_else(|| {
                j.mimic
                    .as_ref()
                    .and_then(|(leader, m, o)| q.get(leader.as_str()).map(|v| v * m + o))
            });
            match value {
                Some(v) => out.transforms.push(self.stamped(j, v, js.header.stamp)),
                None => out.missing.push(j.name.clone()),
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

    const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/affgrasp_arm.urdf");

    fn iso(t: &TransformStamped) -> Isometry3<f64> {
        let (v, r) = (t.transform.translation, t.transform.rotation);
        Isometry3::from_parts(
            Translation3::new(v.x, v.y, v.z),
            UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z)),
        )
    }

    /// Composes transforms from `root` down to `frame` as a tf2 buffer would.
    fn lookup(all: &[TransformStamped], root: &str, frame: &str) -> Isometry3<f64> {
        let mut pose = Isometry3::identity();
        let mut cur = frame.to_string();
        while cur != root {
            let t = all
                .iter()
                .find(|t| t.child_frame_id == cur)
                .unwrap_or_else(|| panic!("no transform to {cur}"));
            pose = iso(t) * pose;
            cur = t.header.frame_id.clone();
        }
        pose
    }

    fn state(names: &[&str], q: &[f64]) -> JointState {
        JointState {
            header: Header {
                stamp: Time { sec: 7, nanosec: 5 },
                frame_id: String::new(),
            },
            name: names.iter().map(|s| s.to_string()).collect(),
            position: q.to_vec(),
            ..Default::default()
        }
    }

    #[test]
    fn the_tree_composes_to_the_urdf_forward_kinematics_of_every_link() {
        let robot = RobotModel::from_file(URDF).unwrap();
        let tree = TfTree::new(&robot, "");
        // every joint that moves on its own; the right finger (a mimic) is left out
        let names: Vec<&str> = robot
            .joints
            .iter()
            .filter(|j| j.is_movable())
            .map(|j| j.name.as_str())
            .collect();
        assert!(names.contains(&"left_finger_joint"));
        let q: Vec<f64> = names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                if n.contains("finger") {
                    0.02
                } else {
                    0.3 - 0.17 * i as f64
                }
            })
            .collect();
        let js = state(&names, &q);
        let moving = tree.joint_transforms(&js).unwrap();
        assert!(moving.missing.is_empty(), "{:?}", moving.missing);
        assert!(moving
            .transforms
            .iter()
            .all(|t| t.header.stamp == js.header.stamp));
        let mut all = tree.static_transforms(Time::default());
        all.extend(moving.transforms);
        let qmap: HashMap<String, f64> = js.name.iter().cloned().zip(js.position.clone()).collect();
        let fk = robot.link_poses(&qmap);
        for link in &robot.links {
            if *link == robot.root {
                continue;
            }
            let got = lookup(&all, &robot.root, link);
            let want = fk[link];
            let dt = (got.translation.vector - want.translation.vector).norm();
            let dr = got.rotation.angle_to(&want.rotation);
            assert!(dt < 1e-9 && dr < 1e-9, "{link}: {dt} m, {dr} rad");
        }
        // every link but the root is some transform's child, once
        assert_eq!(all.len(), robot.links.len() - 1);
    }

    #[test]
    fn static_transforms_are_the_fixed_joints_with_the_prefix() {
        let robot = RobotModel::from_file(URDF).unwrap();
        let tree = TfTree::new(&robot, "left/");
        let s = tree.static_transforms(Time::default());
        let cam = s
            .iter()
            .find(|t| t.child_frame_id == "left/camera_optical_frame")
            .expect("the optical frame is static");
        assert_eq!(cam.header.frame_id, "left/camera_link");
        assert!(s.iter().any(|t| t.child_frame_id == "left/tcp"));
        assert!(!s.iter().any(|t| t.child_frame_id == "left/shoulder_link"));
    }

    #[test]
    fn bad_joint_states_give_errors_and_no_transforms() {
        let robot = RobotModel::from_file(URDF).unwrap();
        let tree = TfTree::new(&robot, "");
        let mut short = state(&["shoulder_pan_joint", "elbow_joint"], &[0.1]);
        assert_eq!(
            tree.joint_transforms(&short),
            Err(JointStateError::Lengths {
                names: 2,
                positions: 1
            })
        );
        short.position.push(f64::NAN);
        assert!(matches!(
            tree.joint_transforms(&short),
            Err(JointStateError::NotFinite { ref joint, .. }) if joint == "elbow_joint"
        ));
        let twice = state(&["elbow_joint", "elbow_joint"], &[0.1, 0.2]);
        assert_eq!(
            tree.joint_transforms(&twice),
            Err(JointStateError::Duplicate("elbow_joint".into()))
        );
    }

    #[test]
    fn unknown_names_are_ignored_and_missing_joints_named() {
        let robot = RobotModel::from_file(URDF).unwrap();
        let tree = TfTree::new(&robot, "");
        let js = state(&["elbow_joint", "conveyor_joint"], &[0.4, 1.0]);
        let out = tree.joint_transforms(&js).unwrap();
        assert_eq!(out.unknown, vec!["conveyor_joint".to_string()]);
        assert_eq!(out.transforms.len(), 1);
        assert_eq!(out.transforms[0].child_frame_id, "forearm_link");
        assert!(out.missing.contains(&"shoulder_pan_joint".to_string()));
        assert!(out.missing.contains(&"right_finger_joint".to_string()));
    }
}
