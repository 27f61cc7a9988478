//! The scene as motions see it: the height map perception built from the depth image (the object
//! to be grasped and the arm itself left out), and the margin every part keeps from it. Parts are
//! checked as chains of spheres that cover their collision shapes.

use affgrasp_core::camera::PinholeCamera;
use affgrasp_core::depth_filter::{smooth_depth_over_plane, DepthFilterError};
use affgrasp_core::height_map::{depth_points, GridSpec, HeightMap, HeightMapError};
use affgrasp_core::robot::Shape;
use nalgebra::{Isometry3, Point3, Vector3};
use std::sync::Arc;

use crate::stages::Planner;

/// The size of a height map cell, m.
pub const RESOLUTION: f64 = 0.01;
/// Points this close above the table top are the table, m.
pub const TABLE_TOLERANCE: f64 = 0.01;
/// Points this close above the table top are the table for the tool's outline, which holds its
/// flat parts too (a blade 3 mm thin), m.
pub const OUTLINE_TOLERANCE: f64 = 0.0015;
/// How far around a left-out object's box its points are left out too, m.
pub const LEAVE_OUT_MARGIN: f64 = 0.02;
/// How far around the arm's own shapes its points are left out (the arm in view), m.
pub const SELF_MARGIN: f64 = 0.03;
/// Every `STRIDE`-th pixel of the depth image each way goes into the map.
pub const STRIDE: usize = 2;

/// The scenes a task's motions are checked against: the pick's leaves the object to be grasped
/// out; the primitive's (or handover's) also leaves out its target, which the tool is meant to
/// touch. None: no depth image, motions are checked against the table and the cell's box only.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TaskScene {
    pub pick: Option<Scene>,
    pub apply: Option<Scene>,
    /// the box the object to be grasped fills, fitted to its points in the depth image: what the
    /// held tool is checked as (None: the detector's axis-aligned box)
    pub tool: Option<ToolBox>,
    /// the same fitted to its points down to [`OUTLINE_TOLERANCE`] above the table: its flat
    /// parts too, for how far the tool reaches (a spatula's blade)
    pub tool_outline: Option<ToolBox>,
}

/// A box standing on the table, turned about z: centre, yaw (rad), edge lengths (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolBox {
    pub centre: Point3<f64>,
    pub yaw: f64,
    pub size: Vector3<f64>,
}

impl ToolBox {
    /// How far the box reaches past `from` along the horizontal unit vector `axis` (m): its
    /// furthest corner's distance.
    pub fn reach_along(&self, from: &Point3<f64>, axis: &Vector3<f64>) -> f64 {
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        let (u, v) = (Vector3::new(c, s, 0.0), Vector3::new(-s, c, 0.0));
        let d = (self.centre - from).dot(axis);
        d + (self.size.x * u.dot(axis).abs() + self.size.y * v.dot(axis).abs()) / 2.0
    }
}

/// The box, turned about z along the points' main direction in x, y, from the table (`floor`) up
/// to the highest, that holds `points`; None for fewer than 10.
pub fn fit_box(points: &[Point3<f64>], floor: f64) -> Option<ToolBox> {
    if points.len() < 10 {
        return None;
    }
    let n = points.len() as f64;
    let mean = points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p.x - mean.x, p.y - mean.y);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let yaw = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (c, s) = (yaw.cos(), yaw.sin());
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    let mut top = f64::MIN;
    for p in points {
        let (dx, dy) = (p.x - mean.x, p.y - mean.y);
        let (a, b) = (c * dx + s * dy, -s * dx + c * dy);
        lo = [lo[0].min(a), lo[1].min(b)];
        hi = [hi[0].max(a), hi[1].max(b)];
        top = top.max(p.z);
    }
    let (ma, mb) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
    let centre = Point3::new(
        mean.x + c * ma - s * mb,
        mean.y + s * ma + c * mb,
        (floor + top) / 2.0,
    );
    Some(ToolBox {
        centre,
        yaw,
        size: Vector3::new(hi[0] - lo[0], hi[1] - lo[1], (top - floor).max(0.0)),
    })
}

impl TaskScene {
    /// Both scenes of a task that grasps the object in box `tool` to apply it to the one in box
    /// `target` (centre and edge lengths, base frame).
    pub fn build(
        planner: &Planner,
        view: &DepthView,
        q_now: &[f64],
        tool: (Point3<f64>, Vector3<f64>),
        target: (Point3<f64>, Vector3<f64>),
    ) -> Result<TaskScene, SceneError> {
        let floor = planner.config.cell_min[2];
        // one pass over the depth image: the outline's points, and of them those above the
        // table's tolerance for the scenes and the held tool's box
        let low = view_points(planner, view, OUTLINE_TOLERANCE)?;
        let points: Vec<Point3<f64>> = (low.iter())
            .filter(|p| p.z > floor + TABLE_TOLERANCE)
            .copied()
            .collect();
        Ok(TaskScene {
            pick: Some(build(planner, &points, q_now, &[tool])?),
            apply: Some(build(planner, &points, q_now, &[tool, target])?),
            tool: fit_box(&points_in_box(&points, tool), floor),
            tool_outline: fit_box(&points_in_box(&low, tool), floor),
        })
    }
}

/// One depth image with its camera: what the scene is built from.
#[derive(Debug, Clone)]
pub struct DepthView {
    /// metres along the optical axis, row-major
    pub depth: Vec<f32>,
    pub camera: PinholeCamera,
    /// the optical frame the image is in (fixed to the base in the URDF)
    pub frame: String,
    /// that frame's pose in the base frame: the URDF's, or the calibrated one
    pub camera_in_base: Isometry3<f64>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    #[error(transparent)]
    Map(#[from] HeightMapError),
    #[error("the depth image's smoothing: {0}")]
    Smoothing(#[from] DepthFilterError),
}

/// The points `view` saw more than `above` over the table, in the base frame: every
/// [`STRIDE`]-th pixel each way.
pub fn view_points(
    planner: &Planner,
    view: &DepthView,
    above: f64,
) -> Result<Vec<Point3<f64>>, SceneError> {
    let cfg = &planner.config;
    let camera_in_base = view.camera_in_base;
    let table = cfg.cell_min[2];
    let smoothing = cfg.depth_profile.smoothing();
    let smoothed;
    let depth = if smoothing.radius > 0 {
        smoothed = smooth_depth_over_plane(
            &view.depth,
            &view.camera,
            &camera_in_base,
            &Vector3::z_axis(),
            -table,
            &smoothing,
        )?;
        &smoothed
    } else {
        &view.depth
    };
    Ok(depth_points(
        depth,
        &view.camera,
        &camera_in_base,
        STRIDE,
        table + above,
    )?)
}

/// Whether `p` lies in the box `of` (centre, edge lengths, base frame) or within
/// [`LEAVE_OUT_MARGIN`] of it.
fn in_box(p: &Point3<f64>, of: &(Point3<f64>, Vector3<f64>)) -> bool {
    (0..3).all(|i| (p[i] - of.0[i]).abs() <= of.1[i] / 2.0 + LEAVE_OUT_MARGIN)
}

/// The `points` in the box `of`, or within [`LEAVE_OUT_MARGIN`] of it.
fn points_in_box(points: &[Point3<f64>], of: (Point3<f64>, Vector3<f64>)) -> Vec<Point3<f64>> {
    points.iter().filter(|p| in_box(p, &of)).copied().collect()
}

/// Spheres that cover every collision shape of the robot, its base included, with the arm at
/// `q_now` and the gripper at either end of its travel.
fn robot_spheres(planner: &Planner, q_now: &[f64]) -> Vec<Sphere> {
    let robot = &planner.robot;
    let arm = planner.joint_names().into_iter().zip(q_now.iter().copied());
    let gripper = &planner.config.gripper_joint;
    let ends = [planner.gripper_limits.lower, planner.gripper_limits.upper];
    ends.iter()
        .flat_map(|&g| {
            let q = arm.clone().chain([(gripper.clone(), g)]).collect();
            let poses = robot.link_poses(&q);
            // link_poses are in the URDF's root frame; the scene is in the base frame
            let to_base = poses
                .get(&planner.config.base_link)
                .map_or(Isometry3::identity(), |b| b.inverse());
            robot
                .collision_shapes
                .iter()
                .filter_map(move |s| {
                    Some(shape_spheres(
                        &s.shape,
                        &(to_base * poses.get(&s.link)? * s.origin),
                    ))
                })
                .flatten()
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The scene of `points` (above the table, base frame: [`view_points`]) with the arm at `q_now`:
/// all of them but those of the arm itself and of the boxes `leave_out` (base frame,
/// axis-aligned: centre and edge lengths; the object to be grasped, the target a tool is applied
/// to).
pub fn build(
    planner: &Planner,
    points: &[Point3<f64>],
    q_now: &[f64],
    leave_out: &[(Point3<f64>, Vector3<f64>)],
) -> Result<Scene, SceneError> {
    let cfg = &planner.config;
    let arm = robot_spheres(planner, q_now);
    let left_out = |p: &Point3<f64>| {
        leave_out.iter().any(|b| in_box(p, b))
            || arm
                .iter()
                .any(|(c, r)| (p - c).norm_squared() <= (r + SELF_MARGIN).powi(2))
    };
    let spec = GridSpec {
        min: [cfg.cell_min[0], cfg.cell_min[1]],
        max: [cfg.cell_max[0], cfg.cell_max[1]],
        resolution: RESOLUTION,
    };
    let map = HeightMap::from_points(spec, points.iter().filter(|p| !left_out(p)))?;
    Ok(Scene {
        map: Arc::new(map),
        margin: cfg.scene_margin,
    })
}

/// The collision model of the scene around the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub map: Arc<HeightMap>,
    /// how far every part stays from what the map holds, m
    pub margin: f64,
}

impl Scene {
    /// The top of what a sphere at `centre` of `radius` would touch (within the margin), if any:
    /// each cell of the map is a column from the table up to its top.
    pub fn hit(&self, centre: &Point3<f64>, radius: f64) -> Option<Point3<f64>> {
        let r = radius + self.margin;
        let (lo, hi) = ([centre.x - r, centre.y - r], [centre.x + r, centre.y + r]);
        // a column whose top is not above centre.z - r is at least r below the centre
        self.map
            .columns_above(lo, hi, centre.z - r)
            .find_map(|(a, b, top)| {
                let dx = (a[0] - centre.x).max(centre.x - b[0]).max(0.0);
                let dy = (a[1] - centre.y).max(centre.y - b[1]).max(0.0);
                let dz = (centre.z - top).max(0.0);
                (dx * dx + dy * dy + dz * dz < r * r)
                    .then(|| Point3::new((a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0, top))
            })
    }
}

/// A sphere: centre and radius.
pub type Sphere = (Point3<f64>, f64);

/// Spheres that cover `shape` with its frame at `pose`: along its longest axis, at most half a
/// radius apart. The end spheres of a box or a cylinder sit half a radius inside its flat ends,
/// so that they do not reach a whole radius past them (they leave its end corners uncovered by
/// at most 12 % of the radius, which the scene's margin covers); a capsule's are on its ends.
pub fn shape_spheres(shape: &Shape, pose: &Isometry3<f64>) -> Vec<Sphere> {
    let axis = |i: usize, half: f64| pose.rotation * (Vector3::ith(i, 1.0) * half);
    let c = Point3::from(pose.translation.vector);
    match *shape {
        Shape::Sphere { radius } => vec![(c, radius)],
        Shape::Cylinder { radius, length } => {
            along(&c, &axis(2, inset(length / 2.0, radius)), radius)
        }
        Shape::Capsule { radius, length } => along(&c, &axis(2, length / 2.0), radius),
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
    let long = half[0].norm();
    let axis = if long > 0.0 {
        half[0] * (inset(long, radius) / long)
    } else {
        half[0]
    };
    along(centre, &axis, radius)
}

/// A half-length less half of `radius` (not below 0): where the end spheres of a flat-ended
/// shape sit.
fn inset(half_length: f64, radius: f64) -> f64 {
    (half_length - radius / 2.0).max(0.0)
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

    #[test]
    fn a_turned_box_reaches_its_furthest_corner_along_an_axis() {
        let b = ToolBox {
            centre: Point3::new(0.5, 0.0, 0.01),
            yaw: std::f64::consts::FRAC_PI_2,
            size: Vector3::new(0.30, 0.06, 0.02),
        };
        // long along y: 15 cm past its centre along y, 3 cm along x
        let from = Point3::new(0.5, -0.05, 0.0);
        assert!((b.reach_along(&from, &Vector3::y()) - 0.20).abs() < 1e-12);
        assert!((b.reach_along(&from, &Vector3::x()) - 0.03).abs() < 1e-12);
    }
    use affgrasp_core::height_map::GridSpec;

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
        assert!(s.hit(&Point3::new(0.46, 0.0, 0.1), 0.04).is_some()); // 4 cm beside it
                                                                      // over its edge, but diagonally off its corner by more than radius and margin
        assert!(s.hit(&Point3::new(0.46, 0.09, 0.22), 0.04).is_none());
        assert!(s.hit(&Point3::new(0.48, 0.07, 0.21), 0.04).is_some());
    }

    #[test]
    fn a_box_fitted_to_a_diagonal_tool_is_turned_with_it() {
        // a 24 x 3 cm tool, 2 cm high, lying at 30 degrees: its axis-aligned box is 22 x 15 cm
        let yaw: f64 = 30f64.to_radians();
        let (c, s) = (yaw.cos(), yaw.sin());
        let mut points = Vec::new();
        for i in 0..=24 {
            for j in 0..=3 {
                let (a, b) = (-0.12 + 0.01 * i as f64, -0.015 + 0.01 * j as f64);
                points.push(Point3::new(0.4 + c * a - s * b, 0.1 + s * a + c * b, 0.02));
            }
        }
        let b = fit_box(&points, 0.0).unwrap();
        assert!((b.yaw - yaw).abs() < 1e-6, "{b:?}");
        assert!(
            (b.size.x - 0.24).abs() < 1e-6 && (b.size.y - 0.03).abs() < 1e-6,
            "{b:?}"
        );
        assert!((b.size.z - 0.02).abs() < 1e-9 && (b.centre.z - 0.01).abs() < 1e-9);
        assert!(
            (b.centre - Point3::new(0.4, 0.1, 0.01)).norm() < 1e-6,
            "{b:?}"
        );
        assert_eq!(fit_box(&points[..9], 0.0), None);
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
        // the end spheres half a radius (2 cm) inside the flat ends at 0.35 and 0.65
        assert!((zs[0] - 0.37).abs() < 1e-9 && (zs[zs.len() - 1] - 0.63).abs() < 1e-9);
        assert!(zs.windows(2).all(|w| (w[1] - w[0]).abs() <= 0.02 + 1e-9));
        // a box 20 x 4 x 2 cm: spheres along x of the half-diagonal of its 4 x 2 cm section
        let b = shape_spheres(
            &Shape::Box {
                size: Vector3::new(0.2, 0.04, 0.02),
            },
            &pose,
        );
        let r = (0.02f64 * 0.02 + 0.01 * 0.01).sqrt();
        assert!((b[0].1 - r).abs() < 1e-9);
        assert!((b[0].0.x - (0.2 + r / 2.0)).abs() < 1e-9);
        assert!((b[b.len() - 1].0.x - (0.4 - r / 2.0)).abs() < 1e-9);
    }
}
