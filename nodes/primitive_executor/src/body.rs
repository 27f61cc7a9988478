//! The arm's body as the limit gate sees it: the URDF's collision shapes of every link an arm
//! joint moves (the fingers at both ends of their travel), and the held tool as perception saw it
//! (the corners of its box, fixed in the tcp frame at the grasp). [`Body::violation`] says which
//! part of it would go below the table (plus a clearance) or out of the cell's box.

use affgrasp_core::robot::{Chain, JointKind, RobotModel, Shape};
use nalgebra::{Isometry3, Point3, Vector3};
use thiserror::Error;

use crate::scene::{box_spheres, shape_spheres, Scene, Sphere};

/// What a part of the body is, for its clearance above the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// the arm's links, up to the gripper
    Arm,
    /// the gripper's body and fingers
    Gripper,
    /// the tool the gripper holds
    Tool,
}

/// One collision shape placed relative to a link of the chain.
#[derive(Debug, Clone, PartialEq)]
struct PlacedShape {
    link: String,
    part: Part,
    /// index into [`Chain::link_poses`]: the pose of the chain link the shape is fixed to
    chain_link: usize,
    /// the shape's frame in that link's frame
    offset: Isometry3<f64>,
    shape: Shape,
}

#[derive(Debug, Error, PartialEq)]
pub enum BodyError {
    #[error("link `{0}` moves with the arm and has a mesh collision shape, which the limit gate cannot check (give it boxes, cylinders, capsules or spheres)")]
    MeshCollision(String),
    #[error("link `{link}` moves with the arm through joint `{joint}`, which is neither an arm joint nor the gripper's: the limit gate cannot place it")]
    UnknownJoint { link: String, joint: String },
    #[error("the gripper joint `{0}` is not in the URDF")]
    NoGripperJoint(String),
}

/// The box every part stays in and the table's clearances (base frame, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyLimits {
    /// lower corner of the cell's box: its z is the table top
    pub cell_min: Point3<f64>,
    pub cell_max: Point3<f64>,
    /// how far above the table top the arm's links stay
    pub arm_clearance: f64,
    /// how far above it the gripper and fingers stay
    pub gripper_clearance: f64,
    /// how far above it the held tool stays
    pub tool_clearance: f64,
}

impl BodyLimits {
    fn floor(&self, part: Part) -> f64 {
        self.cell_min.z
            + match part {
                Part::Arm => self.arm_clearance,
                Part::Gripper => self.gripper_clearance,
                Part::Tool => self.tool_clearance,
            }
    }
}

/// A part that would leave the allowed space, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    /// "link `wrist_2_link`" or "the held tool"
    pub part: String,
    pub kind: ViolationKind,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ViolationKind {
    /// its lowest point would be at `z`, below `floor` (the table top plus the part's clearance)
    BelowTable { z: f64, floor: f64 },
    /// a point of it would be at `at`, outside the cell's box
    OutsideCell { at: Vector3<f64> },
    /// it would come within the scene's margin of what the depth camera saw: an obstacle whose
    /// top is at `top`
    HitsScene { at: Point3<f64>, top: Point3<f64> },
}

/// The held tool: points of it fixed in the tcp frame.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldTool {
    pub points_in_tcp: Vec<Vector3<f64>>,
}

impl HeldTool {
    /// The tool whose box (base frame, axis-aligned: `centre`, edge lengths `size`) the gripper
    /// grasped with the tcp at `grasp`: its 8 corners, carried rigidly from then on. None when
    /// a value is not finite or a size is negative.
    pub fn from_box(
        grasp: &Isometry3<f64>,
        centre: &Point3<f64>,
        size: &Vector3<f64>,
    ) -> Option<HeldTool> {
        HeldTool::from_oriented_box(grasp, centre, 0.0, size)
    }

    /// [`HeldTool::from_box`] for a box turned by `yaw` (rad) about the base's z.
    pub fn from_oriented_box(
        grasp: &Isometry3<f64>,
        centre: &Point3<f64>,
        yaw: f64,
        size: &Vector3<f64>,
    ) -> Option<HeldTool> {
        let finite = grasp.translation.vector.iter().all(|v| v.is_finite())
            && grasp.rotation.coords.iter().all(|v| v.is_finite())
            && centre.iter().all(|v| v.is_finite())
            && yaw.is_finite()
            && size.iter().all(|v| v.is_finite() && *v >= 0.0);
        if !finite {
            return None;
        }
        let turn = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
        let to_tcp = grasp.inverse();
        let points_in_tcp = (0..8)
            .map(|c| {
                let half = Vector3::from_fn(|i, _| {
                    let sign = if c & (1 << i) == 0 { -0.5 } else { 0.5 };
                    sign * size[i]
                });
                (to_tcp * (centre + turn * half)).coords
            })
            .collect();
        Some(HeldTool { points_in_tcp })
    }

    /// Spheres that cover the tool's box with the tcp at `tcp`.
    pub fn spheres(&self, tcp: &Isometry3<f64>) -> Vec<Sphere> {
        let w: Vec<Point3<f64>> = self
            .points_in_tcp
            .iter()
            .map(|p| tcp * Point3::from(*p))
            .collect();
        if w.len() != 8 {
            return w.into_iter().map(|p| (p, 0.0)).collect();
        }
        let centre = Point3::from(w.iter().map(|p| p.coords).sum::<Vector3<f64>>() / 8.0);
        box_spheres(&centre, [1, 2, 4].map(|c| (w[c] - w[0]) / 2.0))
    }
}

/// The moving collision shapes of an arm chain and its gripper.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    shapes: Vec<PlacedShape>,
}

impl Body {
    /// The shapes of every link below the chain's first movable joint; links the gripper joint
    /// (and the joints that mimic it) moves are taken at both ends of its travel.
    pub fn new(robot: &RobotModel, chain: &Chain, gripper_joint: &str) -> Result<Body, BodyError> {
        let gripper = robot
            .joint(gripper_joint)
            .ok_or_else(|| BodyError::NoGripperJoint(gripper_joint.to_string()))?;
        let travel = gripper.limits.map_or((0.0, 0.0), |l| (l.lower, l.upper));
        let first_movable = chain.joints.iter().position(|j| j.is_movable());
        let Some(first_movable) = first_movable else {
            return Ok(Body { shapes: Vec::new() });
        };
        let chain_joints: Vec<&str> = chain.joints.iter().map(|j| j.name.as_str()).collect();
        let mut shapes = Vec::new();
        for link in &robot.links {
            // the deepest chain link that carries this one
            let Some((k, rest)) = chain
                .joints
                .iter()
                .enumerate()
                .rev()
                .find_map(|(k, j)| robot.chain(&j.child, link).ok().map(|c| (k, c)))
            else {
                continue;
            };
            if k < first_movable {
                continue; // fixed to the base
            }
            if robot.mesh_collision_links.contains(link) {
                return Err(BodyError::MeshCollision(link.clone()));
            }
            let mut moved_by_gripper = false;
            for j in rest.joints.iter().filter(|j| j.kind != JointKind::Fixed) {
                let follows = j.name == gripper_joint
                    || j.mimic
                        .as_ref()
                        .is_some_and(|(leader, _, _)| leader == gripper_joint);
                if !follows || chain_joints.contains(&j.name.as_str()) {
                    return Err(BodyError::UnknownJoint {
                        link: link.clone(),
                        joint: j.name.clone(),
                    });
                }
                moved_by_gripper = true;
            }
            let part = if robot.chain(&gripper.parent, link).is_ok() {
                Part::Gripper
            } else {
                Part::Arm
            };
            let ends: &[f64] = if moved_by_gripper {
                &[travel.0, travel.1]
            } else {
                &[travel.0]
            };
            for &finger in ends {
                let q = [(gripper_joint.to_string(), finger)].into_iter().collect();
                let poses = robot.link_poses(&q);
                let base = poses[&chain.joints[k].child];
                for s in robot.collision_shapes.iter().filter(|s| &s.link == link) {
                    shapes.push(PlacedShape {
                        link: link.clone(),
                        part,
                        chain_link: k,
                        offset: base.inverse() * poses[link] * s.origin,
                        shape: s.shape,
                    });
                }
            }
        }
        Ok(Body { shapes })
    }

    /// Names of the links whose shapes are checked, in URDF order.
    pub fn links(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for s in &self.shapes {
            if !out.contains(&s.link.as_str()) {
                out.push(&s.link);
            }
        }
        out
    }

    /// Spheres that cover every shape with the chain's links at `link_poses`.
    pub fn spheres(&self, link_poses: &[Isometry3<f64>]) -> Vec<Sphere> {
        self.shapes
            .iter()
            .flat_map(|s| shape_spheres(&s.shape, &(link_poses[s.chain_link] * s.offset)))
            .collect()
    }

    /// The first part that is below its floor, out of the cell, or (with a `scene`) within its
    /// margin of an obstacle, with the chain's links at `link_poses` ([`Chain::link_poses`]; the
    /// last is the tcp) holding `held`.
    pub fn violation(
        &self,
        link_poses: &[Isometry3<f64>],
        held: Option<&HeldTool>,
        limits: &BodyLimits,
        scene: Option<&Scene>,
    ) -> Option<Violation> {
        let hit = |spheres: Vec<Sphere>| {
            let scene = scene?;
            spheres.iter().find_map(|(c, r)| {
                scene.hit(c, *r).map(|top| ViolationKind::HitsScene {
                    at: c - Vector3::z() * *r,
                    top,
                })
            })
        };
        let outside = |lo: &Vector3<f64>, hi: &Vector3<f64>| {
            (0..3).find_map(|i| {
                if lo[i] < limits.cell_min[i] {
                    Some(*lo)
                } else if hi[i] > limits.cell_max[i] {
                    Some(*hi)
                } else {
                    None
                }
            })
        };
        for s in &self.shapes {
            let (lo, hi) = s.shape.bounds(&(link_poses[s.chain_link] * s.offset));
            let part = || format!("link `{}`", s.link);
            let floor = limits.floor(s.part);
            if lo.z < floor {
                return Some(Violation {
                    part: part(),
                    kind: ViolationKind::BelowTable { z: lo.z, floor },
                });
            }
            if let Some(at) = outside(&lo, &hi) {
                return Some(Violation {
                    part: part(),
                    kind: ViolationKind::OutsideCell { at },
                });
            }
            if let Some(kind) = hit(shape_spheres(
                &s.shape,
                &(link_poses[s.chain_link] * s.offset),
            )) {
                return Some(Violation { part: part(), kind });
            }
        }
        let (Some(tool), Some(tcp)) = (held, link_poses.last()) else {
            return None;
        };
        if let Some(kind) = hit(tool.spheres(tcp)) {
            return Some(Violation {
                part: "the held tool".into(),
                kind,
            });
        }
        let floor = limits.floor(Part::Tool);
        for p in &tool.points_in_tcp {
            let w = (tcp * Point3::from(*p)).coords;
            let kind = if w.z < floor {
                ViolationKind::BelowTable { z: w.z, floor }
            } else if outside(&w, &w).is_some() {
                ViolationKind::OutsideCell { at: w }
            } else {
                continue;
            };
            return Some(Violation {
                part: "the held tool".into(),
                kind,
            });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/affgrasp_arm.urdf");

    fn limits() -> BodyLimits {
        BodyLimits {
            cell_min: Point3::new(-0.45, -0.75, 0.0),
            cell_max: Point3::new(0.95, 0.75, 1.2),
            arm_clearance: 0.02,
            gripper_clearance: 0.001,
            tool_clearance: 0.001,
        }
    }

    #[test]
    fn the_moving_links_are_the_arms_and_the_grippers() {
        let robot = RobotModel::from_file(URDF).unwrap();
        let chain = robot.chain("base_link", "tcp").unwrap();
        let body = Body::new(&robot, &chain, "left_finger_joint").unwrap();
        assert_eq!(
            body.links(),
            [
                "shoulder_link",
                "upper_arm_link",
                "forearm_link",
                "wrist_1_link",
                "wrist_2_link",
                "wrist_3_link",
                "gripper_base_link",
                "left_finger_link",
                "right_finger_link"
            ]
        );
        // each finger at both ends of its travel
        let fingers = body
            .shapes
            .iter()
            .filter(|s| s.link.ends_with("finger_link"));
        assert_eq!(fingers.count(), 4);
        let parts: Vec<Part> = body.shapes.iter().map(|s| s.part).collect();
        assert_eq!(parts.iter().filter(|p| **p == Part::Arm).count(), 6);
    }

    #[test]
    fn the_fingertips_of_a_top_down_gripper_are_15_mm_beyond_the_tcp() {
        let robot = RobotModel::from_file(URDF).unwrap();
        let chain = robot.chain("base_link", "tcp").unwrap();
        let body = Body::new(&robot, &chain, "left_finger_joint").unwrap();
        let ik = crate::kinematics::IkSolver::new(chain.clone());
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let at = |z: f64| {
            let q = ik
                .solve(
                    &Isometry3::from_parts(Translation3::new(0.42, 0.13, z), down),
                    &[0.0, 0.2, 1.6, 0.0, 1.34, 0.0],
                )
                .unwrap();
            chain.link_poses(&q)
        };
        // tcp 16 mm up: the fingertips 1 mm above the table, at the gripper's floor
        assert_eq!(body.violation(&at(0.0165), None, &limits(), None), None);
        let v = body.violation(&at(0.0155), None, &limits(), None).unwrap();
        assert!(v.part.ends_with("finger_link`"), "{v:?}");
        let ViolationKind::BelowTable { z, floor } = v.kind else {
            panic!("{v:?}")
        };
        assert!((z - 0.0005).abs() < 1e-4 && floor == 0.001, "{z} {floor}");
    }

    #[test]
    fn a_held_tool_is_carried_with_the_tcp() {
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let grasp = Isometry3::from_parts(Translation3::new(0.4, 0.1, 0.02), down);
        // a 20 cm long tool lying on the table, 2 cm high, grasped 5 cm from its end
        let tool = HeldTool::from_box(
            &grasp,
            &Point3::new(0.45, 0.1, 0.01),
            &Vector3::new(0.2, 0.03, 0.02),
        )
        .unwrap();
        let body = Body { shapes: Vec::new() };
        let lifted = Translation3::new(0.0, 0.0, 0.05) * grasp;
        assert_eq!(
            body.violation(&[lifted], Some(&tool), &limits(), None),
            None
        );
        // tipped 29 degrees about y: the far end (15 cm from the tcp) dips below the table
        let tipped = lifted * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -0.5);
        let v = body
            .violation(&[tipped], Some(&tool), &limits(), None)
            .unwrap();
        assert_eq!(v.part, "the held tool");
        assert!(matches!(v.kind, ViolationKind::BelowTable { .. }), "{v:?}");
        // out of the cell in +x
        let far = Translation3::new(0.45, 0.0, 0.0) * lifted;
        let v = body
            .violation(&[far], Some(&tool), &limits(), None)
            .unwrap();
        assert!(
            matches!(v.kind, ViolationKind::OutsideCell { at } if at.x > 0.95),
            "{v:?}"
        );
        assert_eq!(
            HeldTool::from_box(&grasp, &Point3::new(f64::NAN, 0.0, 0.0), &Vector3::zeros()),
            None
        );
    }

    #[test]
    fn a_moving_mesh_link_is_refused() {
        let text = std::fs::read_to_string(URDF).unwrap().replacen(
            r#"<collision><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><cylinder radius="0.035" length="0.08"/></geometry></collision>"#,
            r#"<collision><geometry><mesh filename="wrist.stl"/></geometry></collision>"#,
            1,
        );
        let robot = RobotModel::from_urdf_str(&text, "test").unwrap();
        let chain = robot.chain("base_link", "tcp").unwrap();
        assert_eq!(
            Body::new(&robot, &chain, "left_finger_joint"),
            Err(BodyError::MeshCollision("wrist_2_link".into()))
        );
    }
}
