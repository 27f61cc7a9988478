//! The parallel-jaw gripper's collision geometry in the tcp frame, read from the URDF.
//!
//! Tcp frame: z = approach (from the palm towards the fingertips), y = closing axis (the left
//! finger moves along +y), x = y × z. All boxes here are axis-aligned in that frame.

// `!(x > 0.0)` is meant: a NaN parameter must fail validation too.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use affgrasp_core::robot::{JointKind, RobotError, RobotModel, Shape};
use nalgebra::{Isometry3, Vector3};

/// Link and joint names of the gripper in the URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct GripperLinks {
    pub palm_link: String,
    pub tcp_link: String,
    pub finger_link: String,
    pub finger_joint: String,
}

impl Default for GripperLinks {
    fn default() -> Self {
        GripperLinks {
            palm_link: "gripper_base_link".into(),
            tcp_link: "tcp".into(),
            finger_link: "left_finger_link".into(),
            finger_joint: "left_finger_joint".into(),
        }
    }
}

/// An axis-aligned box in the tcp frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TcpBox {
    pub center: Vector3<f64>,
    pub half: Vector3<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperGeometry {
    pub palm: TcpBox,
    /// Half size of a finger along x.
    pub finger_half_x: f64,
    /// Finger thickness along y.
    pub finger_thickness: f64,
    /// Finger extent along z: (top, towards the palm; tip).
    pub finger_z: (f64, f64),
    /// y of the left finger's inner face at joint value 0 (the right finger mirrors it).
    pub inner_face_at_zero: f64,
    /// Largest distance between the inner faces (m).
    pub max_opening: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum GripperError {
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error("gripper URDF: {0}")]
    Unsupported(String),
}

/// A collision box of a link: its frame in the link's, full edge lengths.
#[derive(Clone, Copy)]
struct Box3 {
    origin: Isometry3<f64>,
    size: Vector3<f64>,
}

impl GripperGeometry {
    pub fn from_robot(robot: &RobotModel) -> Result<Self, GripperError> {
        Self::from_robot_links(robot, &GripperLinks::default())
    }

    pub fn from_robot_links(
        robot: &RobotModel,
        links: &GripperLinks,
    ) -> Result<Self, GripperError> {
        let bad = |s: String| GripperError::Unsupported(s);
        let palm_to_tcp = robot.fixed_transform(&links.palm_link, &links.tcp_link)?;
        let tcp_from_palm = palm_to_tcp.inverse();
        let single_box = |link: &str| {
            let boxes: Vec<_> = robot
                .collision_shapes
                .iter()
                .filter(|s| s.link == link)
                .filter_map(|s| match s.shape {
                    Shape::Box { size } => Some(Box3 {
                        origin: s.origin,
                        size,
                    }),
                    _ => None,
                })
                .collect();
            match boxes.as_slice() {
                [b] => Ok(*b),
                _ => Err(bad(format!(
                    "link `{link}` needs exactly one collision box, has {}",
                    boxes.len()
                ))),
            }
        };
        let aligned = |iso: &Isometry3<f64>, what: &str| {
            if iso.rotation.angle() > 1e-6 {
                Err(bad(format!("{what} is rotated relative to the tcp frame")))
            } else {
                Ok(())
            }
        };
        let palm_box = single_box(&links.palm_link)?;
        let palm_pose = tcp_from_palm * palm_box.origin;
        aligned(&palm_pose, "the palm box")?;
        let joint = robot
            .joint(&links.finger_joint)
            .ok_or_else(|| bad(format!("no joint `{}`", links.finger_joint)))?;
        if joint.kind != JointKind::Prismatic
            || joint.parent != links.palm_link
            || joint.child != links.finger_link
        {
            return Err(bad(format!(
                "`{}` must be a prismatic joint from `{}` to `{}`",
                links.finger_joint, links.palm_link, links.finger_link
            )));
        }
        let axis = tcp_from_palm.rotation * (joint.origin.rotation * joint.axis.into_inner());
        if (axis - Vector3::y()).norm() > 1e-6 {
            return Err(bad(format!(
                "`{}` must move the finger along the tcp's +y, moves along {axis:?}",
                links.finger_joint
            )));
        }
        let upper = joint
            .limits
            .map(|l| l.upper)
            .ok_or_else(|| bad(format!("`{}` has no limits", links.finger_joint)))?;
        let finger_box = single_box(&links.finger_link)?;
        let finger_pose = tcp_from_palm * joint.origin * finger_box.origin;
        aligned(&finger_pose, "the finger box")?;
        let fc = finger_pose.translation.vector;
        let fh = finger_box.size / 2.0;
        let inner = fc.y - fh.y;
        let max_opening = 2.0 * (inner + upper);
        if !(max_opening > 0.0) {
            return Err(bad(format!(
                "maximum opening {max_opening} m is not positive"
            )));
        }
        Ok(GripperGeometry {
            palm: TcpBox {
                center: palm_pose.translation.vector,
                half: palm_box.size / 2.0,
            },
            finger_half_x: fh.x,
            finger_thickness: finger_box.size.y,
            finger_z: (fc.z - fh.z, fc.z + fh.z),
            inner_face_at_zero: inner,
            max_opening,
        })
    }

    /// The two finger boxes for an opening `opening` (distance between the inner faces), with the
    /// gripper's centre line at y = `y_offset` in the tcp frame: (left, right).
    pub fn fingers(&self, opening: f64, y_offset: f64) -> [TcpBox; 2] {
        let cz = (self.finger_z.0 + self.finger_z.1) / 2.0;
        let hz = (self.finger_z.1 - self.finger_z.0) / 2.0;
        let cy = opening / 2.0 + self.finger_thickness / 2.0;
        let half = Vector3::new(self.finger_half_x, self.finger_thickness / 2.0, hz);
        [
            TcpBox {
                center: Vector3::new(0.0, y_offset + cy, cz),
                half,
            },
            TcpBox {
                center: Vector3::new(0.0, y_offset - cy, cz),
                half,
            },
        ]
    }

    /// Radius of a sphere around the tcp holding the whole gripper at full opening.
    pub fn reach(&self) -> f64 {
        let corner = |b: &TcpBox| (b.center.abs() + b.half).norm();
        let [l, r] = self.fingers(self.max_opening, 0.0);
        corner(&self.palm).max(corner(&l)).max(corner(&r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_cell_gripper() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/affgrasp_arm.urdf");
        let robot = RobotModel::from_file(path).unwrap();
        let g = GripperGeometry::from_robot(&robot).unwrap();
        assert!((g.max_opening - 0.09).abs() < 1e-9);
        assert!((g.finger_z.0 + 0.04).abs() < 1e-9 && (g.finger_z.1 - 0.015).abs() < 1e-9);
        assert!((g.palm.center.z + 0.06).abs() < 1e-9);
        assert!((g.palm.half - Vector3::new(0.025, 0.055, 0.02)).norm() < 1e-9);
        assert!((g.finger_thickness - 0.012).abs() < 1e-9 && (g.finger_half_x - 0.01).abs() < 1e-9);
        assert!(g.inner_face_at_zero.abs() < 1e-9);
        assert!(g.reach() > 0.09 && g.reach() < 0.12);
    }
}
