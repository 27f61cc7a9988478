//! The scene as motions see it: the height map perception built from the depth image (the object
//! to be grasped and the arm itself left out), and the margin every part keeps from it. Parts are
//! checked as chains of spheres that cover their collision shapes.

use affgrasp_cell::height_map::HeightMap;
use affgrasp_cell::robot::Shape;
use nalgebra::{Isometry3, Point3, Vector3};
use std::sync::Arc;

/// The collision model of the scene around the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub map: Arc<HeightMap>,
    /// how far every part stays from what the map holds, m
    pub margin: f64,
}

impl Scene {
    /// The top of what a sphere at `centre` of `radius` would touch (within the margin), if any.
    pub fn hit(&self, centre: &Point3<f64>, radius: f64) -> Option<Point3<f64>> {
        let r = radius + self.margin;
        let top = self
            .map
            .highest_in([centre.x - r, centre.y - r], [centre.x + r, centre.y + r])?;
        (top.z > centre.z - r).then_some(top)
    }
}

/// A sphere: centre and radius.
pub type Sphere = (Point3<f64>, f64);

/// Spheres that cover `shape` with its frame at `pose`: along its longest axis, at most half a
/// radius apart.
pub fn shape_spheres(shape: &Shape, pose: &Isometry3<f64>) -> Vec<Sphere> {
    let axis = |i: usize, half: f64| pose.rotation * (Vector3::ith(i, 1.0) * half);
    let c = Point3::from(pose.translation.vector);
    match *shape {
        Shape::Sphere { radius } => vec![(c, radius)],
        Shape::Cylinder { radius, length } | Shape::Capsule { radius, length } => {
            along(&c, &axis(2, length / 2.0), radius)
        }
        Shape::Box { size } => box_spheres(
            &c,
            [
                axis(0, size.x / 2.0),
                axis(1, size.y / 2.0),
                axis(2, size.z / 2.0),
            ],
        ),
    }
}

/// Spheres that cover the box at `centre` with half-edge vectors `half`.
pub fn box_spheres(centre: &Point3<f64>, mut half: [Vector3<f64>; 3]) -> Vec<Sphere> {
    half.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
    let radius = (half[1].norm_squared() + half[2].norm_squared()).sqrt();
    along(centre, &half[0], radius)
}

/// Spheres of `radius` from `centre - half` to `centre + half`, at most `radius / 2` apart.
fn along(centre: &Point3<f64>, half: &Vector3<f64>, radius: f64) -> Vec<Sphere> {
    let length = 2.0 * half.norm();
    let n = if radius > 0.0 {
        ((length / (radius / 2.0)).ceil() as usize).clamp(1, 200)
    } else {
        1
    };
    (0..=n)
        .map(|k| {
            let f = if n == 0 { 0.0 } else { k as f64 / n as f64 };
            (centre - half + half * (2.0 * f), radius)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use affgrasp_cell::height_map::GridSpec;

    fn scene_with_block() -> Scene {
        let mut map = HeightMap::new(GridSpec {
            min: [0.0, -0.5],
            max: [1.0, 0.5],
            resolution: 0.01,
        })
        .unwrap();
        map.add_box([0.5, -0.05], [0.6, 0.05], 0.2);
        Scene {
            map: Arc::new(map),
            margin: 0.01,
        }
    }

    #[test]
    fn a_sphere_hits_the_block_only_within_its_radius_and_the_margin() {
        let s = scene_with_block();
        assert!(s.hit(&Point3::new(0.55, 0.0, 0.25), 0.04).is_some()); // 1 cm inside the margin
        assert!(s.hit(&Point3::new(0.55, 0.0, 0.26), 0.04).is_none());
        assert!(s.hit(&Point3::new(0.40, 0.0, 0.1), 0.04).is_none()); // beside it, 5 cm clear
        assert!(s.hit(&Point3::new(0.45, 0.0, 0.1), 0.04).is_some());
    }

    #[test]
    fn spheres_cover_a_cylinder_end_to_end() {
        let pose = Isometry3::translation(0.3, 0.0, 0.5);
        let spheres = shape_spheres(
            &Shape::Cylinder {
                radius: 0.04,
                length: 0.3,
            },
            &pose,
        );
        let zs: Vec<f64> = spheres.iter().map(|(c, _)| c.z).collect();
        assert!((zs[0] - 0.35).abs() < 1e-9 && (zs[zs.len() - 1] - 0.65).abs() < 1e-9);
        assert!(zs.windows(2).all(|w| (w[1] - w[0]).abs() <= 0.02 + 1e-9));
        // a box 20 x 4 x 2 cm: spheres along x of the half-diagonal of its 4 x 2 cm section
        let b = shape_spheres(
            &Shape::Box {
                size: Vector3::new(0.2, 0.04, 0.02),
            },
            &pose,
        );
        assert!((b[0].1 - (0.02f64 * 0.02 + 0.01 * 0.01).sqrt()).abs() < 1e-9);
        assert!((b[0].0.x - 0.2).abs() < 1e-9 && (b[b.len() - 1].0.x - 0.4).abs() < 1e-9);
    }
}
