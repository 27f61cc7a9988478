//! The robot as the URDF describes it (the one description: the sim bridge loads the same file):
//! the kinematic tree, joint limits, gripper geometry and forward kinematics.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum RobotError {
    #[error("cannot read URDF {path}: {reason}")]
    Parse { path: String, reason: String },
    #[error("URDF {path}: {what}")]
    Invalid { path: String, what: String },
    #[error("no link named `{0}` in the URDF")]
    UnknownLink(String),
    #[error("`{tip}` is not below `{base}` in the URDF tree")]
    NotAChain { base: String, tip: String },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub lower: f64,
    pub upper: f64,
    /// rad/s or m/s
    pub velocity: f64,
    /// N m or N
    pub effort: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    pub parent: String,
    pub child: String,
    /// Child frame relative to the parent link frame at q = 0.
    pub origin: Isometry3<f64>,
    pub axis: Unit<Vector3<f64>>,
    pub limits: Option<JointLimits>,
    /// (joint it follows, multiplier, offset)
    pub mimic: Option<(String, f64, f64)>,
}

impl Joint {
    pub fn is_movable(&self) -> bool {
        self.kind != JointKind::Fixed && self.mimic.is_none()
    }

    /// The child frame in the parent link frame at joint value `q`.
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Fixed => self.origin,
            JointKind::Revolute | JointKind::Continuous => {
                self.origin * UnitQuaternion::from_axis_angle(&self.axis, q)
            }
            JointKind::Prismatic => self.origin * Translation3::from(self.axis.into_inner() * q),
        }
    }
}

/// A collision shape of a link, as the URDF gives it (meshes are not read).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// full edge lengths
    Box {
        size: Vector3<f64>,
    },
    /// along the shape frame's z
    Cylinder {
        radius: f64,
        length: f64,
    },
    /// a cylinder of `length` along z with hemispheres on its ends
    Capsule {
        radius: f64,
        length: f64,
    },
    Sphere {
        radius: f64,
    },
}

impl Shape {
    /// The shape's axis-aligned bounding box in the frame `pose` is given in (`pose`: the shape
    /// frame there): exact for boxes, cylinders and spheres.
    pub fn bounds(&self, pose: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let c = pose.translation.vector;
        let r = pose.rotation.to_rotation_matrix();
        let m = r.matrix();
        let half = Vector3::from_fn(|i, _| match *self {
            Shape::Box { size } => (0..3).map(|j| m[(i, j)].abs() * size[j] / 2.0).sum(),
            Shape::Cylinder { radius, length } => {
                let a = m[(i, 2)]; // the axis' component along i
                a.abs() * length / 2.0 + radius * (1.0 - a * a).max(0.0).sqrt()
            }
            Shape::Capsule { radius, length } => m[(i, 2)].abs() * length / 2.0 + radius,
            Shape::Sphere { radius } => radius,
        });
        (c - half, c + half)
    }
}

/// A collision shape of a link, placed in the link frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionShape {
    pub link: String,
    pub origin: Isometry3<f64>,
    pub shape: Shape,
}

#[derive(Debug, Clone)]
pub struct RobotModel {
    pub name: String,
    pub root: String,
    pub links: Vec<String>,
    pub joints: Vec<Joint>,
    /// every box, cylinder, capsule and sphere collision shape
    pub collision_shapes: Vec<CollisionShape>,
    /// links with a mesh collision shape, which [`RobotModel::collision_shapes`] leaves out
    pub mesh_collision_links: Vec<String>,
    /// link name -> index of the joint whose child it is
    parent_joint: HashMap<String, usize>,
}

pub fn pose_to_isometry(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    // URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z: R = Rz Ry Rx.
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

impl RobotModel {
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, RobotError> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| RobotError::Parse {
            path: shown.clone(),
            reason: e.to_string(),
        })?;
        Self::from_urdf_str(&text, &shown)
    }

    /// `source` names the file in error messages.
    pub fn from_urdf_str(text: &str, source: &str) -> Result<Self, RobotError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| RobotError::Parse {
            path: source.to_string(),
            reason: e.to_string(),
        })?;
        let invalid = |what: String| RobotError::Invalid {
            path: source.to_string(),
            what,
        };
        let links: Vec<String> = robot.links.iter().map(|l| l.name.clone()).collect();
        if links.is_empty() {
            return Err(invalid("it has no links".into()));
        }
        let mut joints = Vec::new();
        let mut parent_joint = HashMap::new();
        for j in &robot.joints {
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                ref other => {
                    return Err(invalid(format!(
                        "joint `{}` is of type {other:?}, which the cell does not support",
                        j.name
                    )))
                }
            };
            for l in [&j.parent.link, &j.child.link] {
                if !links.contains(l) {
                    return Err(invalid(format!(
                        "joint `{}` names unknown link `{l}`",
                        j.name
                    )));
                }
            }
            let axis = Vector3::from(j.axis.xyz.0);
            let axis = Unit::try_new(axis, 1e-9)
                .ok_or_else(|| invalid(format!("joint `{}` has a zero axis", j.name)))?;
            let limits = match kind {
                JointKind::Revolute | JointKind::Prismatic => {
                    let l = &j.limit;
                    if !(l.lower <= l.upper) || !(l.velocity > 0.0) || !(l.effort > 0.0) {
                        return Err(invalid(format!(
                            "joint `{}` needs lower <= upper and positive velocity and effort limits",
                            j.name
                        )));
                    }
                    Some(JointLimits {
                        lower: l.lower,
                        upper: l.upper,
                        velocity: l.velocity,
                        effort: l.effort,
                    })
                }
                JointKind::Continuous => Some(JointLimits {
                    lower: f64::NEG_INFINITY,
                    upper: f64::INFINITY,
                    velocity: j.limit.velocity,
                    effort: j.limit.effort,
                }),
                JointKind::Fixed => None,
            };
            let mimic = j.mimic.as_ref().map(|m| {
                (
                    m.joint.clone(),
                    m.multiplier.unwrap_or(1.0),
                    m.offset.unwrap_or(0.0),
                )
            });
            if parent_joint
                .insert(j.child.link.clone(), joints.len())
                .is_some()
            {
                return Err(invalid(format!(
                    "link `{}` has two parent joints",
                    j.child.link
                )));
            }
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                parent: j.parent.link.clone(),
                child: j.child.link.clone(),
                origin: pose_to_isometry(&j.origin),
                axis,
                limits,
                mimic,
            });
        }
        let roots: Vec<&String> = links
            .iter()
            .filter(|l| !parent_joint.contains_key(*l))
            .collect();
        if roots.len() != 1 {
            return Err(invalid(format!("expected one root link, found {roots:?}")));
        }
        let root = roots[0].clone();
        let collision_shapes = robot
            .links
            .iter()
            .flat_map(|l| {
                l.collision.iter().filter_map(move |c| {
                    let shape = match &c.geometry {
                        urdf_rs::Geometry::Box { size } => Shape::Box {
                            size: Vector3::from(size.0),
                        },
                        urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
                            radius: *radius,
                            length: *length,
                        },
                        urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
                            radius: *radius,
                            length: *length,
                        },
                        urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius: *radius },
                        urdf_rs::Geometry::Mesh { .. } => return None,
                    };
                    Some(CollisionShape {
                        link: l.name.clone(),
                        origin: pose_to_isometry(&c.origin),
                        shape,
                    })
                })
            })
            .collect();
        let mesh_collision_links = robot
            .links
            .iter()
            .filter(|l| {
                l.collision
                    .iter()
                    .any(|c| matches!(c.geometry, urdf_rs::Geometry::Mesh { .. }))
            })
            .map(|l| l.name.clone())
            .collect();
        let model = RobotModel {
            name: robot.name,
            root,
            links,
            joints,
            collision_shapes,
            mesh_collision_links,
            parent_joint,
        };
        // Every link must reach the root (no cycles).
        for l in &model.links {
            model
                .path_from_root(l)
                .map_err(|_| invalid(format!("link `{l}` is in a cycle")))?;
        }
        Ok(model)
    }

    pub fn joint(&self, name: &str) -> Option<&Joint> {
        self.joints.iter().find(|j| j.name == name)
    }

    /// Joint indices from the root down to `link`.
    fn path_from_root(&self, link: &str) -> Result<Vec<usize>, RobotError> {
        if !self.links.iter().any(|l| l == link) {
            return Err(RobotError::UnknownLink(link.to_string()));
        }
        let mut path = Vec::new();
        let mut cur = link.to_string();
        while let Some(&j) = self.parent_joint.get(&cur) {
            if path.len() > self.joints.len() {
                return Err(RobotError::NotAChain {
                    base: self.root.clone(),
                    tip: link.to_string(),
                });
            }
            path.push(j);
            cur = self.joints[j].parent.clone();
        }
        path.reverse();
        Ok(path)
    }

    /// The serial chain from `base` to `tip`.
    pub fn chain(&self, base: &str, tip: &str) -> Result<Chain, RobotError> {
        let to_base = self.path_from_root(base)?;
        let to_tip = self.path_from_root(tip)?;
        if to_tip.len() < to_base.len() || to_tip[..to_base.len()] != to_base[..] {
            return Err(RobotError::NotAChain {
                base: base.to_string(),
                tip: tip.to_string(),
            });
        }
        let joints: Vec<Joint> = to_tip[to_base.len()..]
            .iter()
            .map(|&j| self.joints[j].clone())
            .collect();
        Ok(Chain {
            base: base.to_string(),
            tip: tip.to_string(),
            joints,
        })
    }

    /// The pose of every link in the root frame. Joints missing from `q` are at 0; mimic joints
    /// follow their leader.
    pub fn link_poses(&self, q: &HashMap<String, f64>) -> HashMap<String, Isometry3<f64>> {
        let value = |j: &Joint| -> f64 {
            match &j.mimic {
                Some((leader, m, o)) => q.get(leader).copied().unwrap_or(0.0) * m + o,
                None => q.get(&j.name).copied().unwrap_or(0.0),
            }
        };
        let mut out = HashMap::new();
        for l in &self.links {
            let pose = self
                .path_from_root(l)
                .map(|path| {
                    path.iter().fold(Isometry3::identity(), |acc, &j| {
                        acc * self.joints[j].transform(value(&self.joints[j]))
                    })
                })
                .unwrap_or_else(|_| Isometry3::identity());
            out.insert(l.clone(), pose);
        }
        out
    }

    /// The pose of `link` relative to `base` with every joint at 0 (for fixed frames such as the
    /// camera).
    pub fn fixed_transform(&self, base: &str, link: &str) -> Result<Isometry3<f64>, RobotError> {
        let chain = self.chain(base, link)?;
        if chain.joints.iter().any(|j| j.kind != JointKind::Fixed) {
            return Err(RobotError::NotAChain {
                base: base.to_string(),
                tip: link.to_string(),
            });
        }
        Ok(chain.forward(&[]))
    }

    /// Puts `link`, fixed to `base`, at `pose` in `base`, as a calibration updates a URDF: the
    /// origin of the first joint below `base` on the way moves, so that every frame below it
    /// moves with it. Returns that joint's name.
    pub fn set_fixed_transform(
        &mut self,
        base: &str,
        link: &str,
        pose: &Isometry3<f64>,
    ) -> Result<String, RobotError> {
        let chain = self.chain(base, link)?;
        let not_fixed = || RobotError::NotAChain {
            base: base.to_string(),
            tip: link.to_string(),
        };
        if chain.joints.is_empty() || chain.joints.iter().any(|j| j.kind != JointKind::Fixed) {
            return Err(not_fixed());
        }
        let rest = chain.joints[1..]
            .iter()
            .fold(Isometry3::identity(), |acc, j| acc * j.origin);
        let name = chain.joints[0].name.clone();
        let joint = self
            .joints
            .iter_mut()
            .find(|j| j.name == name)
            .ok_or_else(not_fixed)?;
        joint.origin = pose * rest.inverse();
        Ok(name)
    }
}

/// A serial chain of joints from a base link to a tip link.
#[derive(Debug, Clone)]
pub struct Chain {
    pub base: String,
    pub tip: String,
    /// All joints on the way, fixed ones included.
    pub joints: Vec<Joint>,
}

impl Chain {
    /// The joints that move (not fixed, not mimic), in order from base to tip.
    pub fn movable(&self) -> impl Iterator<Item = &Joint> {
        self.joints.iter().filter(|j| j.is_movable())
    }

    pub fn dof(&self) -> usize {
        self.movable().count()
    }

    pub fn joint_names(&self) -> Vec<String> {
        self.movable().map(|j| j.name.clone()).collect()
    }

    pub fn limits(&self) -> Vec<JointLimits> {
        self.movable()
            .map(|j| {
                j.limits.unwrap_or(JointLimits {
                    lower: f64::NEG_INFINITY,
                    upper: f64::INFINITY,
                    velocity: f64::INFINITY,
                    effort: f64::INFINITY,
                })
            })
            .collect()
    }

    /// Tip pose in the base frame; `q` holds one value per movable joint (missing ones are 0).
    pub fn forward(&self, q: &[f64]) -> Isometry3<f64> {
        let mut i = 0;
        self.joints.iter().fold(Isometry3::identity(), |acc, j| {
            if j.is_movable() {
                let v = q.get(i).copied().unwrap_or(0.0);
                i += 1;
                acc * j.transform(v)
            } else {
                acc * j.transform(0.0)
            }
        })
    }

    /// The pose in the base frame of each joint's child link, in chain order; `q` as in
    /// [`Chain::forward`] (whose result is the last of these).
    pub fn link_poses(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut i = 0;
        let mut acc = Isometry3::identity();
        self.joints
            .iter()
            .map(|j| {
                let v = if j.is_movable() {
                    i += 1;
                    q.get(i - 1).copied().unwrap_or(0.0)
                } else {
                    0.0
                };
                acc *= j.transform(v);
                acc
            })
            .collect()
    }

    /// Tip pose and the 6xN geometric Jacobian (linear rows first) in the base frame.
    pub fn forward_with_jacobian(&self, q: &[f64]) -> (Isometry3<f64>, nalgebra::DMatrix<f64>) {
        let n = self.dof();
        let mut frames: Vec<(Vector3<f64>, Vector3<f64>, JointKind)> = Vec::with_capacity(n);
        let mut acc = Isometry3::identity();
        let mut i = 0;
        for j in &self.joints {
            if j.is_movable() {
                let at_joint = acc * j.origin;
                let axis = at_joint.rotation * j.axis.into_inner();
                frames.push((at_joint.translation.vector, axis, j.kind));
                acc *= j.transform(q.get(i).copied().unwrap_or(0.0));
                i += 1;
            } else {
                acc *= j.transform(0.0);
            }
        }
        let tip = acc.translation.vector;
        let mut jac = nalgebra::DMatrix::zeros(6, n);
        for (c, (origin, axis, kind)) in frames.iter().enumerate() {
            let (lin, ang) = match kind {
                JointKind::Prismatic => (*axis, Vector3::zeros()),
                _ => (axis.cross(&(tip - origin)), *axis),
            };
            jac.fixed_view_mut::<3, 1>(0, c).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, c).copy_from(&ang);
        }
        (acc, jac)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> RobotModel {
        RobotModel::from_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../urdf/affgrasp_arm.urdf"
        ))
        .unwrap()
    }

    #[test]
    fn the_cell_urdf_has_a_six_dof_arm_to_the_tcp() {
        let m = model();
        assert_eq!(m.root, "base_link");
        let arm = m.chain("base_link", "tcp").unwrap();
        assert_eq!(arm.dof(), 6);
        assert!(m.joint("right_finger_joint").unwrap().mimic.is_some());
        let cam = m
            .fixed_transform("base_link", "camera_optical_frame")
            .unwrap();
        // The optical z axis looks down at the table.
        assert!((cam.rotation * Vector3::z()).z < -0.5);
    }

    #[test]
    fn shape_bounds_enclose_the_shape_tightly() {
        let pose = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.4, -0.7, 0.2));
        let r = pose.rotation;
        // Points on each shape's surface, in its frame.
        let mut cyl = Vec::new();
        let mut boxy = Vec::new();
        for k in 0..360 {
            let a = (k as f64).to_radians();
            for z in [-0.1, 0.1] {
                cyl.push(Vector3::new(0.05 * a.cos(), 0.05 * a.sin(), z));
            }
        }
        for c in 0..8 {
            let sign = |b: i32| if c & b == 0 { -1.0 } else { 1.0 };
            boxy.push(Vector3::new(0.02 * sign(1), 0.03 * sign(2), 0.04 * sign(4)));
        }
        for (shape, points) in [
            (
                Shape::Cylinder {
                    radius: 0.05,
                    length: 0.2,
                },
                cyl,
            ),
            (
                Shape::Box {
                    size: Vector3::new(0.04, 0.06, 0.08),
                },
                boxy,
            ),
        ] {
            let (lo, hi) = shape.bounds(&pose);
            let world: Vec<Vector3<f64>> = points
                .iter()
                .map(|p| pose.translation.vector + r * p)
                .collect();
            for i in 0..3 {
                let min = world.iter().map(|p| p[i]).fold(f64::INFINITY, f64::min);
                let max = world.iter().map(|p| p[i]).fold(f64::NEG_INFINITY, f64::max);
                assert!(
                    (min - lo[i]).abs() < 1e-4 && (max - hi[i]).abs() < 1e-4,
                    "{shape:?} axis {i}"
                );
            }
        }
        let (lo, hi) = Shape::Sphere { radius: 0.1 }.bounds(&pose);
        assert!((hi - lo - Vector3::repeat(0.2)).norm() < 1e-12);
    }

    #[test]
    fn a_calibrated_camera_moves_its_mount_and_the_frames_below_it() {
        let mut m = RobotModel::from_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../urdf/affgrasp_arm.urdf"
        ))
        .unwrap();
        let before = m
            .fixed_transform("base_link", "camera_optical_frame")
            .unwrap();
        let moved = before
            * Isometry3::new(
                Vector3::new(0.003, -0.002, 0.002),
                Vector3::new(0.004, -0.003, 0.002),
            );
        let joint = m
            .set_fixed_transform("base_link", "camera_optical_frame", &moved)
            .unwrap();
        assert_eq!(joint, "camera_mount_joint");
        let after = m
            .fixed_transform("base_link", "camera_optical_frame")
            .unwrap();
        assert!(
            (after.to_homogeneous() - moved.to_homogeneous())
                .abs()
                .max()
                < 1e-12
        );
        let link = m.fixed_transform("base_link", "camera_link").unwrap();
        let optical = m.joint("camera_optical_joint").unwrap().origin;
        assert!(
            ((link * optical).to_homogeneous() - moved.to_homogeneous())
                .abs()
                .max()
                < 1e-12
        );
        // A frame that a moving joint carries is no calibration target.
        assert!(matches!(
            m.set_fixed_transform("base_link", "tcp", &moved),
            Err(RobotError::NotAChain { .. })
        ));
        assert!(matches!(
            m.set_fixed_transform("base_link", "no_such_link", &moved),
            Err(RobotError::UnknownLink(_))
        ));
    }

    #[test]
    fn the_cell_urdf_collision_shapes_and_link_poses() {
        let m = model();
        assert!(m.mesh_collision_links.is_empty());
        let upper = m
            .collision_shapes
            .iter()
            .find(|s| s.link == "upper_arm_link")
            .unwrap();
        assert_eq!(
            upper.shape,
            Shape::Cylinder {
                radius: 0.05,
                length: 0.4
            }
        );
        let arm = m.chain("base_link", "tcp").unwrap();
        let q = [0.3, -0.4, 1.1, 0.2, 0.9, -0.5];
        let poses = arm.link_poses(&q);
        assert_eq!(poses.len(), arm.joints.len());
        let names: HashMap<String, f64> = arm.joint_names().into_iter().zip(q).collect();
        let tree = m.link_poses(&names);
        for (j, pose) in arm.joints.iter().zip(&poses) {
            let other = tree[&j.child];
            assert!(
                (pose.translation.vector - other.translation.vector).norm() < 1e-12,
                "{}",
                j.child
            );
        }
        assert_eq!(poses.last().copied(), Some(arm.forward(&q)));
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let arm = model().chain("base_link", "tcp").unwrap();
        let q = [0.3, -0.4, 1.1, 0.2, 0.9, -0.5];
        let (p0, jac) = arm.forward_with_jacobian(&q);
        for c in 0..6 {
            let mut dq = q;
            dq[c] += 1e-6;
            let p1 = arm.forward(&dq);
            let lin = (p1.translation.vector - p0.translation.vector) / 1e-6;
            let ang = (p1.rotation * p0.rotation.inverse()).scaled_axis() / 1e-6;
            for r in 0..3 {
                assert!((jac[(r, c)] - lin[r]).abs() < 1e-4, "lin {r},{c}");
                assert!((jac[(r + 3, c)] - ang[r]).abs() < 1e-4, "ang {r},{c}");
            }
        }
    }

    #[test]
    fn broken_urdfs_get_clear_errors() {
        let e =
            RobotModel::from_urdf_str("<robot name='x'><link name='a'>", "bad.urdf").unwrap_err();
        assert!(e.to_string().contains("bad.urdf"), "{e}");
        let e = RobotModel::from_urdf_str(
            "<robot name='x'><link name='a'/><joint name='j' type='fixed'><parent link='a'/><child link='b'/></joint></robot>",
            "dangling.urdf",
        )
        .unwrap_err();
        assert!(e.to_string().contains("unknown link `b`"), "{e}");
        assert!(matches!(
            RobotModel::from_file("/nonexistent.urdf"),
            Err(RobotError::Parse { .. })
        ));
        assert!(model().chain("tcp", "base_link").is_err());
    }
}
