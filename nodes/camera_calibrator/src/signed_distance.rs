//! Signed distance from a point to the URDF's collision shapes: negative inside, positive
//! outside, and the surface normal there (the distance's gradient).

use std::collections::HashMap;

use affgrasp_core::robot::{RobotModel, Shape};
use nalgebra::{Isometry3, Point3, Vector2, Vector3};

/// A shape placed in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedShape {
    /// the shape frame in the base frame
    pub pose: Isometry3<f64>,
    pub shape: Shape,
}

/// Every collision shape of the robot, placed by forward kinematics at joint positions `q`
/// (joints missing from `q` at 0, mimic joints following their leader).
pub fn robot_shapes(robot: &RobotModel, q: &HashMap<String, f64>) -> Vec<PlacedShape> {
    let links = robot.link_poses(q);
    robot
        .collision_shapes
        .iter()
        .filter_map(|c| {
            Some(PlacedShape {
                pose: links.get(&c.link)? * c.origin,
                shape: c.shape,
            })
        })
        .collect()
}

/// Signed distance of `p` (in the shape frame) to the shape's surface.
pub fn local_distance(shape: &Shape, p: &Point3<f64>) -> f64 {
    match *shape {
        Shape::Box { size } => {
            let q = p.coords.abs() - size / 2.0;
            q.sup(&Vector3::zeros()).norm() + q.max().min(0.0)
        }
        Shape::Cylinder { radius, length } => {
            let d = Vector2::new(p.xy().coords.norm() - radius, p.z.abs() - length / 2.0);
            d.sup(&Vector2::zeros()).norm() + d.max().min(0.0)
        }
        Shape::Capsule { radius, length } => {
            let z = p.z.clamp(-length / 2.0, length / 2.0);
            (p.coords - Vector3::new(0.0, 0.0, z)).norm() - radius
        }
        Shape::Sphere { radius } => p.coords.norm() - radius,
    }
}

impl PlacedShape {
    /// Signed distance of `p` (base frame) to the surface.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        local_distance(&self.shape, &self.pose.inverse_transform_point(p))
    }

    /// The outward unit normal at the surface point nearest `p` (base frame), by central
    /// differences of the distance; `None` where they cancel (the shape's medial axis).
    pub fn normal(&self, p: &Point3<f64>) -> Option<Vector3<f64>> {
        const H: f64 = 1e-5;
        let local = self.pose.inverse_transform_point(p);
        let g = Vector3::from_fn(|i, _| {
            let mut e = Vector3::zeros();
            e[i] = H;
            local_distance(&self.shape, &(local + e)) - local_distance(&self.shape, &(local - e))
        });
        let n = g.try_normalize(1e-9)?;
        Some(self.pose.rotation * n)
    }
}

/// The shape nearest `p` and the signed distance to it; `None` with no shapes.
pub fn nearest<'a>(shapes: &'a [PlacedShape], p: &Point3<f64>) -> Option<(&'a PlacedShape, f64)> {
    shapes
        .iter()
        .map(|s| (s, s.distance(p)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn placed(shape: Shape) -> PlacedShape {
        PlacedShape {
            pose: Isometry3::from_parts(
                Translation3::new(0.1, 0.2, 0.3),
                UnitQuaternion::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0),
            ),
            shape,
        }
    }

    #[test]
    fn a_box_is_measured_from_its_faces_edges_and_inside() {
        let b = Shape::Box {
            size: Vector3::new(0.2, 0.1, 0.04),
        };
        assert!((local_distance(&b, &Point3::new(0.0, 0.0, 0.05)) - 0.03).abs() < 1e-12);
        assert!((local_distance(&b, &Point3::new(0.0, 0.0, 0.0)) + 0.02).abs() < 1e-12);
        let edge = local_distance(&b, &Point3::new(0.13, 0.09, 0.0));
        assert!((edge - (0.03f64.hypot(0.04))).abs() < 1e-12);
    }

    #[test]
    fn a_cylinder_lies_along_its_z_and_a_capsule_has_round_ends() {
        let c = Shape::Cylinder {
            radius: 0.05,
            length: 0.4,
        };
        assert!((local_distance(&c, &Point3::new(0.08, 0.0, 0.1)) - 0.03).abs() < 1e-12);
        assert!((local_distance(&c, &Point3::new(0.0, 0.0, 0.25)) - 0.05).abs() < 1e-12);
        let k = Shape::Capsule {
            radius: 0.05,
            length: 0.4,
        };
        assert!((local_distance(&k, &Point3::new(0.0, 0.0, 0.3)) - 0.05).abs() < 1e-12);
        assert!((local_distance(&k, &Point3::new(0.03, 0.04, 0.2)) - 0.0).abs() < 1e-12);
    }

    #[test]
    fn the_normal_points_out_of_the_placed_face() {
        // A box turned a quarter about y: its local +z face looks along the base frame's +x.
        let s = placed(Shape::Box {
            size: Vector3::new(0.2, 0.1, 0.04),
        });
        let p = Point3::new(0.1 + 0.05, 0.2, 0.3);
        assert!((s.distance(&p) - 0.03).abs() < 1e-9);
        let n = s.normal(&p).unwrap();
        assert!((n - Vector3::x()).norm() < 1e-6, "{n}");
        let shapes = [s, placed(Shape::Sphere { radius: 0.01 })];
        let (near, d) = nearest(&shapes, &p).unwrap();
        assert_eq!(near.shape, shapes[0].shape);
        assert!((d - 0.03).abs() < 1e-9);
    }
}
