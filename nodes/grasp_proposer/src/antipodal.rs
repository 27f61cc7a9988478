//! 6-DoF antipodal grasps for a parallel-jaw gripper from one depth image and a part mask.
//!
//! 1. The part's pixels and the scene around them (a window of the image that holds every point
//!    the gripper can reach) are back-projected into base_link; per-pixel normals of the part come
//!    from its depth-image neighbours.
//! 2. Each sample takes a part point, an approach direction (top-down within a cone around -z of
//!    base_link, or against the surface normal) and a closing axis across the part's local long
//!    axis.
//! 3. The gripper is slid along the approach from deep to shallow; the first depth where the
//!    fingertips clear the table, no scene point lies in a finger or the palm, the fingers close on
//!    enough part points, nothing but the part lies between them and the part fits the opening is
//!    kept, centred on the points between the fingers.
//! 4. Score in [0, 1]: antipodality of the contact normals, centring on the part, verticality of
//!    the approach, clearance around the fingers, grasp depth; best first, near-duplicates removed.

// `!(x > 0.0)` is meant: a NaN parameter must fail validation too.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use affgrasp_core::camera::PinholeCamera;
use affgrasp_core::depth_filter::{smooth_depth_over_plane, DepthProfile, DepthSmoothing};
use nalgebra::{
    Isometry3, Matrix3, Point3, Rotation3, SymmetricEigen, Translation3, Unit, UnitQuaternion,
    Vector3,
};

pub use crate::grasp::gripper::{GripperError, GripperGeometry, GripperLinks, TcpBox};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreWeights {
    pub antipodal: f64,
    pub centring: f64,
    pub verticality: f64,
    pub clearance: f64,
    pub depth: f64,
}

impl Default for ScoreWeights {
    fn default() -> Self {
        ScoreWeights {
            antipodal: 0.3,
            centring: 0.25,
            verticality: 0.2,
            clearance: 0.15,
            depth: 0.1,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct GraspParams {
    /// Grasp candidates sampled.
    pub samples: usize,
    pub seed: u64,
    /// Half angle of the top-down approach cone around -z of base_link (rad).
    pub approach_cone: f64,
    /// Fraction of samples approaching against the surface normal.
    pub normal_fraction: f64,
    /// Largest angle of a normal approach from straight down (rad).
    pub max_approach_tilt: f64,
    /// Random turn of the closing axis about the approach (rad, +-).
    pub closing_jitter: f64,
    /// Pre-grasp clearance on each side between the part and a finger (m).
    pub finger_clearance: f64,
    /// Lowest height of any gripper box above the table (m).
    pub min_table_clearance: f64,
    /// The table plane z in base_link (m).
    pub table_z: f64,
    /// Scene points lower than this above the table are the table (m).
    pub min_point_height: f64,
    /// Part points needed between the fingers.
    pub min_contact_points: usize,
    /// Non-part points tolerated between the fingers.
    pub max_foreign_points: usize,
    /// Step of the approach-depth search (m).
    pub depth_step: f64,
    /// How far the fingertips may go past the sampled surface point, at most (m).
    pub max_depth: f64,
    /// How far the fingertips must go past it, at least (m).
    pub min_depth: f64,
    /// Radius of the local neighbourhood for the closing axis (m).
    pub local_radius: f64,
    /// Distance to the fingers at which clearance scores 1 (m).
    pub clearance_full: f64,
    /// Near-duplicate suppression: position (m) and angle (rad).
    pub nms_distance: f64,
    pub nms_angle: f64,
    /// Grasps returned at most.
    pub max_grasps: usize,
    pub weights: ScoreWeights,
    /// The depth's smoothing before anything else (off: an ideal camera's depth).
    pub smoothing: DepthSmoothing,
    /// Heights are taken from the table seen around the part rather than from `table_z`: the
    /// window's points within [`SEEN_TABLE_BAND`] of `table_z`, outside the grasped object, give
    /// the table's height there (their median), and every point is moved by its difference to
    /// `table_z`. A camera whose calibration is millimetres off sees the table, and the part on
    /// it, millimetres higher or lower than the arm has it: table points seen 3 mm high stop the
    /// fingers 3 mm above the table, as if they were an obstacle.
    pub seen_table: bool,
}

/// How close to `table_z` a point must be to count towards the table seen around the part (m).
pub const SEEN_TABLE_BAND: f64 = 0.01;

impl Default for GraspParams {
    fn default() -> Self {
        GraspParams {
            samples: 160,
            seed: 7,
            approach_cone: 25f64.to_radians(),
            normal_fraction: 0.25,
            max_approach_tilt: 50f64.to_radians(),
            closing_jitter: 10f64.to_radians(),
            finger_clearance: 0.008,
            min_table_clearance: 0.002,
            table_z: 0.0,
            min_point_height: 0.001,
            min_contact_points: 8,
            max_foreign_points: 3,
            depth_step: 0.003,
            max_depth: 0.05,
            min_depth: 0.006,
            local_radius: 0.03,
            clearance_full: 0.01,
            nms_distance: 0.01,
            nms_angle: 20f64.to_radians(),
            max_grasps: 20,
            weights: ScoreWeights::default(),
            smoothing: DepthSmoothing::OFF,
            seen_table: false,
        }
    }
}

impl GraspParams {
    /// The settings for `depth`: for a real camera's, smoothed depth, heights from the table seen
    /// around the part, and points up to 3 mm over it taken as the table (the smoothed noise is
    /// under a millimetre); for exact depth, the defaults.
    pub fn for_depth(depth: DepthProfile) -> Self {
        match depth {
            DepthProfile::Ideal => GraspParams::default(),
            DepthProfile::Rgbd => GraspParams {
                smoothing: depth.smoothing(),
                seen_table: true,
                min_point_height: 0.003,
                ..GraspParams::default()
            },
        }
    }

    pub fn validate(&self) -> Result<(), GraspError> {
        let bad = |s: &str| Err(GraspError::InvalidParams(s.to_string()));
        self.smoothing
            .validate()
            .map_err(|e| GraspError::InvalidParams(e.to_string()))?;
        if self.samples == 0 || self.max_grasps == 0 {
            return bad("samples and max_grasps must be positive");
        }
        if !(self.depth_step > 0.0) || !(self.max_depth >= self.min_depth) {
            return bad("need depth_step > 0 and max_depth >= min_depth");
        }
        if !(0.0..=1.0).contains(&self.normal_fraction) {
            return bad("normal_fraction must be in [0, 1]");
        }
        let w = &self.weights;
        let ws = [w.antipodal, w.centring, w.verticality, w.clearance, w.depth];
        if ws.iter().any(|x| !(*x >= 0.0)) || ws.iter().sum::<f64>() <= 0.0 {
            return bad("score weights must be non-negative with a positive sum");
        }
        Ok(())
    }
}

/// What the grasps are computed from. Masks are full-image, row-major, `width * height`.
#[derive(Debug, Clone, Copy)]
pub struct GraspInput<'a> {
    pub depth: &'a [f32],
    pub camera: &'a PinholeCamera,
    pub camera_in_base: &'a Isometry3<f64>,
    /// The part to grasp (e.g. the handle).
    pub part_mask: &'a [bool],
    /// Every object pixel (collisions); None: every point above the table.
    pub scene_mask: Option<&'a [bool]>,
    /// The grasped object's pixels outside the part (the hammer's handle next to its head):
    /// the gripper must not hit them, but they are not another object between the fingers.
    pub own_mask: Option<&'a [bool]>,
}

/// The terms of a grasp's score, each in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreTerms {
    pub antipodal: f64,
    pub centring: f64,
    pub verticality: f64,
    pub clearance: f64,
    pub depth: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Grasp {
    /// Tcp pose in base_link: z = approach, y = closing axis.
    pub pose: Isometry3<f64>,
    /// Width of the part between the fingers (m).
    pub width: f64,
    /// Pre-grasp opening (inner faces, m).
    pub opening: f64,
    pub score: f64,
    pub terms: ScoreTerms,
    /// Contact points in base_link: (left finger side, +y; right finger side, -y).
    pub contacts: [Point3<f64>; 2],
}

/// Why candidates were dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rejections {
    pub table: usize,
    pub collision: usize,
    pub closes_on_nothing: usize,
    pub other_object_between_fingers: usize,
    pub too_wide: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct GraspSet {
    /// Best first.
    pub grasps: Vec<Grasp>,
    pub candidates: usize,
    pub rejections: Rejections,
    /// With [`GraspParams::seen_table`], how far the table seen around the part was above
    /// `table_z` (m; None: no table in view there, or not asked).
    pub seen_table_offset: Option<f64>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GraspError {
    #[error("depth image has {got} values, camera is {width}x{height}")]
    DepthSize { got: usize, width: u32, height: u32 },
    #[error("{what} mask has {got} values, camera is {width}x{height}")]
    MaskSize {
        what: &'static str,
        got: usize,
        width: u32,
        height: u32,
    },
    #[error("the part mask is empty")]
    EmptyPart,
    #[error("none of the part mask's {pixels} pixels has depth")]
    NoDepthInPart { pixels: usize },
    #[error("the part has {points} points with depth, {needed} needed for a grasp")]
    TooFewPartPoints { points: usize, needed: usize },
    #[error("invalid grasp parameters: {0}")]
    InvalidParams(String),
    #[error("the depth's smoothing: {0}")]
    Smoothing(String),
}

/// SplitMix64: deterministic for a seed, independent of any crate's RNG version.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn below(&mut self, n: usize) -> usize {
        ((self.unit() * n as f64) as usize).min(n.saturating_sub(1))
    }
}

/// A back-projected point of the window.
struct Pt {
    p: Point3<f64>,
    u: usize,
    v: usize,
    part: bool,
    /// of the grasped object, outside the part
    own: bool,
    /// Unit normal, pointing towards the camera (part points only).
    normal: Option<Vector3<f64>>,
}

/// Part points and the collision cloud around them, in base_link.
struct Scene {
    points: Vec<Pt>,
    /// Indices into `points` of the part.
    part: Vec<usize>,
    /// how far the table seen around the part was above `table_z` (m), when looked for
    seen_table_offset: Option<f64>,
}

fn check_size(got: usize, cam: &PinholeCamera, what: &'static str) -> Result<(), GraspError> {
    if got != (cam.width as usize) * (cam.height as usize) {
        return Err(GraspError::MaskSize {
            what,
            got,
            width: cam.width,
            height: cam.height,
        });
    }
    Ok(())
}

fn build_scene(
    input: &GraspInput,
    gripper: &GripperGeometry,
    params: &GraspParams,
) -> Result<Scene, GraspError> {
    let cam = input.camera;
    let (w, h) = (cam.width as usize, cam.height as usize);
    if input.depth.len() != w * h {
        return Err(GraspError::DepthSize {
            got: input.depth.len(),
            width: cam.width,
            height: cam.height,
        });
    }
    check_size(input.part_mask.len(), cam, "part")?;
    if let Some(m) = input.scene_mask {
        check_size(m.len(), cam, "scene")?;
    }
    if let Some(m) = input.own_mask {
        check_size(m.len(), cam, "own")?;
    }
    let valid = |i: usize| {
        let z = input.depth[i];
        z.is_finite() && z > 0.0
    };
    let (mut u0, mut v0, mut u1, mut v1) = (usize::MAX, usize::MAX, 0, 0);
    let (mut pixels, mut with_depth) = (0usize, 0usize);
    let mut zmin = f64::INFINITY;
    for (i, _) in input.part_mask.iter().enumerate().filter(|(_, m)| **m) {
        pixels += 1;
        if !valid(i) {
            continue;
        }
        with_depth += 1;
        let (u, v) = (i % w, i / w);
        u0 = u0.min(u);
        v0 = v0.min(v);
        u1 = u1.max(u);
        v1 = v1.max(v);
        zmin = zmin.min(f64::from(input.depth[i]));
    }
    if pixels == 0 {
        return Err(GraspError::EmptyPart);
    }
    if with_depth == 0 {
        return Err(GraspError::NoDepthInPart { pixels });
    }
    // Window: every pixel whose point can be within the gripper's reach of a part point.
    let reach = gripper.reach() + params.max_depth;
    let near = (zmin - reach).max(0.1);
    let mu = (reach * cam.fx / near).ceil() as usize;
    let mv = (reach * cam.fy / near).ceil() as usize;
    let (wu0, wv0) = (u0.saturating_sub(mu), v0.saturating_sub(mv));
    let (wu1, wv1) = ((u1 + mu).min(w - 1), (v1 + mv).min(h - 1));
    let rot = input.camera_in_base.rotation.to_rotation_matrix();
    let tr = input.camera_in_base.translation.vector;
    let cam_pos = Point3::from(tr);
    let to_base = |u: usize, v: usize, z: f32| -> Point3<f64> {
        let pc = cam.deproject(u as f64, v as f64, f64::from(z));
        Point3::from(rot * pc.coords + tr)
    };
    let ww = wu1 - wu0 + 1;
    let mut slot = vec![usize::MAX; ww * (wv1 - wv0 + 1)];
    let mut points = Vec::new();
    let mut part = Vec::new();
    let seen_table_offset = if params.seen_table {
        let mut near: Vec<f64> = Vec::new();
        for v in wv0..=wv1 {
            for u in wu0..=wu1 {
                let i = v * w + u;
                if !valid(i) || input.part_mask[i] || input.own_mask.is_some_and(|m| m[i]) {
                    continue;
                }
                let dz = to_base(u, v, input.depth[i]).z - params.table_z;
                if dz.abs() < SEEN_TABLE_BAND {
                    near.push(dz);
                }
            }
        }
        median(&mut near)
    } else {
        None
    };
    let shift = Vector3::z() * -seen_table_offset.unwrap_or(0.0);
    let min_z = params.table_z + params.min_point_height;
    for v in wv0..=wv1 {
        for u in wu0..=wu1 {
            let i = v * w + u;
            if !valid(i) {
                continue;
            }
            let is_part = input.part_mask[i];
            let own = !is_part && input.own_mask.is_some_and(|m| m[i]);
            let in_scene = is_part || own || input.scene_mask.is_none_or(|m| m[i]);
            if !in_scene {
                continue;
            }
            let p = to_base(u, v, input.depth[i]) + shift;
            if p.z < min_z {
                continue;
            }
            slot[(v - wv0) * ww + (u - wu0)] = points.len();
            if is_part {
                part.push(points.len());
            }
            points.push(Pt {
                p,
                u,
                v,
                part: is_part,
                own,
                normal: None,
            });
        }
    }
    if part.len() < params.min_contact_points {
        return Err(GraspError::TooFewPartPoints {
            points: part.len(),
            needed: params.min_contact_points,
        });
    }
    // Normals of part points from the window's neighbours (central differences, 2 px apart,
    // one-sided where a neighbour is missing or across a depth break).
    let at = |u: isize, v: isize| -> Option<usize> {
        if u < wu0 as isize || v < wv0 as isize || u > wu1 as isize || v > wv1 as isize {
            return None;
        }
        let s = slot[(v as usize - wv0) * ww + (u as usize - wu0)];
        (s != usize::MAX).then_some(s)
    };
    let max_gap = 0.012;
    for &k in &part {
        let p = points[k].p;
        let (u, v) = (points[k].u as isize, points[k].v as isize);
        let diff = |a: Option<usize>, b: Option<usize>| -> Option<Vector3<f64>> {
            let ok = |s: Option<usize>| s.filter(|s| (points[*s].p - p).norm() < max_gap);
            match (ok(a), ok(b)) {
                (Some(a), Some(b)) => Some(points[a].p - points[b].p),
                (Some(a), None) => Some(points[a].p - p),
                (None, Some(b)) => Some(p - points[b].p),
                (None, None) => None,
            }
        };
        let du = diff(at(u + 2, v), at(u - 2, v));
        let dv = diff(at(u, v + 2), at(u, v - 2));
        if let (Some(du), Some(dv)) = (du, dv) {
            if let Some(n) = Unit::try_new(du.cross(&dv), 1e-12) {
                let n = n.into_inner();
                let n = if n.dot(&(cam_pos - p)) < 0.0 { -n } else { n };
                points[k].normal = Some(n);
            }
        }
    }
    Ok(Scene {
        points,
        part,
        seen_table_offset,
    })
}

/// The median of `values` (reordered), None for none.
fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

/// Principal axes of points (columns, largest variance first) and their mean.
fn principal_axes<'a>(
    pts: impl Iterator<Item = &'a Point3<f64>>,
) -> Option<(Point3<f64>, Matrix3<f64>, Vector3<f64>)> {
    let pts: Vec<&Point3<f64>> = pts.collect();
    if pts.len() < 3 {
        return None;
    }
    let mean = pts.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / pts.len() as f64;
    let mut cov = Matrix3::zeros();
    for p in &pts {
        let d = p.coords - mean;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov / pts.len() as f64);
    let mut order = [0usize, 1, 2];
    order.sort_by(|a, b| eig.eigenvalues[*b].total_cmp(&eig.eigenvalues[*a]));
    let axes = Matrix3::from_columns(&[
        eig.eigenvectors.column(order[0]).into_owned(),
        eig.eigenvectors.column(order[1]).into_owned(),
        eig.eigenvectors.column(order[2]).into_owned(),
    ]);
    let vals = Vector3::new(
        eig.eigenvalues[order[0]],
        eig.eigenvalues[order[1]],
        eig.eigenvalues[order[2]],
    );
    Some((Point3::from(mean), axes, vals))
}

fn in_box(q: &Vector3<f64>, b: &TcpBox) -> bool {
    (q - b.center)
        .abs()
        .iter()
        .zip(b.half.iter())
        .all(|(d, h)| d <= h)
}

fn box_distance(q: &Vector3<f64>, b: &TcpBox) -> f64 {
    let d = (q - b.center).abs() - b.half;
    d.sup(&Vector3::zeros()).norm()
}

/// Lowest base-frame z of a tcp-frame box under the gripper pose.
fn lowest_z(pose: &Isometry3<f64>, b: &TcpBox) -> f64 {
    let r = pose.rotation.to_rotation_matrix();
    let m = r.matrix();
    let c = pose * Point3::from(b.center);
    c.z - (m[(2, 0)].abs() * b.half.x + m[(2, 1)].abs() * b.half.y + m[(2, 2)].abs() * b.half.z)
}

/// Grasps on the masked part, best first; deterministic for a seed.
pub fn propose_grasps(
    input: &GraspInput,
    gripper: &GripperGeometry,
    params: &GraspParams,
) -> Result<GraspSet, GraspError> {
    params.validate()?;
    let smoothed;
    let input = if params.smoothing.radius > 0 {
        smoothed = smooth_depth_over_plane(
            input.depth,
            input.camera,
            input.camera_in_base,
            &Vector3::z_axis(),
            -params.table_z,
            &params.smoothing,
        )
        .map_err(|e| GraspError::Smoothing(e.to_string()))?;
        &GraspInput {
            depth: &smoothed,
            ..*input
        }
    } else {
        input
    };
    let scene = build_scene(input, gripper, params)?;
    let part_pts = || scene.part.iter().map(|&k| &scene.points[k].p);
    let (part_mean, part_axes, _) =
        principal_axes(part_pts()).ok_or(GraspError::TooFewPartPoints {
            points: scene.part.len(),
            needed: 3,
        })?;
    let part_long: Vector3<f64> = part_axes.column(0).into_owned();
    let half_len = part_pts()
        .map(|p| (p - part_mean).dot(&part_long).abs())
        .fold(0.0f64, f64::max)
        .max(1e-3);
    let reach = gripper.reach() + params.max_depth;
    let reach2 = reach * reach;
    let down = -Vector3::z();
    let mut rng = Rng(params.seed);
    let mut rej = Rejections::default();
    let mut found: Vec<(Grasp, usize)> = Vec::new();
    let mut local: Vec<(Vector3<f64>, usize)> = Vec::new();
    let cos_tilt = params.max_approach_tilt.cos();
    let w = &params.weights;
    let wsum = w.antipodal + w.centring + w.verticality + w.clearance + w.depth;
    let [lf0, _] = gripper.fingers(0.0, 0.0);
    let tip = gripper.finger_z.1;
    for sample in 0..params.samples {
        let k = scene.part[rng.below(scene.part.len())];
        let p = scene.points[k].p;
        // approach
        let use_normal = rng.unit() < params.normal_fraction;
        let (r1, r2) = (rng.unit(), rng.unit());
        let mut z = match scene.points[k].normal {
            Some(n) if use_normal && (-n).dot(&down) >= cos_tilt => -n,
            _ => {
                let theta = params.approach_cone * r1.sqrt();
                let phi = 2.0 * std::f64::consts::PI * r2;
                Vector3::new(
                    theta.sin() * phi.cos(),
                    theta.sin() * phi.sin(),
                    -theta.cos(),
                )
            }
        };
        z.normalize_mut();
        // closing axis across the local long axis
        let r2loc = params.local_radius * params.local_radius;
        let long = principal_axes(part_pts().filter(|q| (*q - p).norm_squared() < r2loc))
            .map(|(_, a, _)| a.column(0).into_owned())
            .unwrap_or(part_long);
        let mut y = z.cross(&long);
        if y.norm() < 0.2 {
            y = z.cross(&part_axes.column(1).into_owned());
        }
        let Some(y0) = Unit::try_new(y, 1e-9) else {
            continue;
        };
        let jitter = (rng.unit() * 2.0 - 1.0) * params.closing_jitter;
        let mut y = Rotation3::from_axis_angle(&Unit::new_unchecked(z), jitter) * y0.into_inner();
        let mut x = y.cross(&z);
        // canonical sign: x points away from the robot base (horizontally)
        let radial = Vector3::new(p.x, p.y, 0.0);
        if x.dot(&radial) < 0.0 {
            x = -x;
            y = -y;
        }
        let rot = Rotation3::from_basis_unchecked(&[x, y, z]);
        let rt = rot.transpose();
        local.clear();
        for (j, pt) in scene.points.iter().enumerate() {
            let d = pt.p - p;
            if d.norm_squared() <= reach2 {
                local.push((rt * d, j));
            }
        }
        // slide along the approach, deepest first; `d` is the fingertips' depth past p
        let mut depth = params.max_depth;
        let mut last_reason: Option<fn(&mut Rejections)> = None;
        let mut accepted = None;
        while depth >= params.min_depth - 1e-9 {
            let tcp_off = depth - tip; // tcp = p + z * tcp_off
            depth -= params.depth_step;
            let pose0 = Isometry3::from_parts(
                Translation3::from(p.coords + z * tcp_off),
                UnitQuaternion::from_rotation_matrix(&rot),
            );
            // table: fingers at their widest and the palm
            let [lfw, rfw] = gripper.fingers(gripper.max_opening, 0.0);
            let floor = params.table_z + params.min_table_clearance;
            if lowest_z(&pose0, &lfw) < floor
                || lowest_z(&pose0, &rfw) < floor
                || lowest_z(&pose0, &lf0) < floor
                || lowest_z(&pose0, &gripper.palm) < floor
            {
                last_reason = Some(|r| r.table += 1);
                continue;
            }
            // points between the fingers
            let (mut ylo, mut yhi) = (f64::INFINITY, f64::NEG_INFINITY);
            let (mut n_part, mut n_foreign) = (0usize, 0usize);
            let half_open = gripper.max_opening / 2.0;
            for (q, j) in &local {
                let qz = q.z - tcp_off;
                if q.x.abs() <= gripper.finger_half_x
                    && qz >= gripper.finger_z.0
                    && qz <= gripper.finger_z.1
                    && q.y.abs() <= half_open
                {
                    if scene.points[*j].part {
                        n_part += 1;
                    } else if !scene.points[*j].own {
                        n_foreign += 1;
                    }
                    ylo = ylo.min(q.y);
                    yhi = yhi.max(q.y);
                }
            }
            if n_part < params.min_contact_points {
                last_reason = Some(|r| r.closes_on_nothing += 1);
                continue;
            }
            if n_foreign > params.max_foreign_points {
                last_reason = Some(|r| r.other_object_between_fingers += 1);
                continue;
            }
            let width = yhi - ylo;
            let opening = width + 2.0 * params.finger_clearance;
            if opening > gripper.max_opening {
                last_reason = Some(|r| r.too_wide += 1);
                continue;
            }
            let yc = (yhi + ylo) / 2.0;
            let fingers = gripper.fingers(opening, yc);
            let palm = TcpBox {
                center: gripper.palm.center + Vector3::new(0.0, yc, 0.0),
                half: gripper.palm.half,
            };
            let pose = Isometry3::from_parts(
                Translation3::from(p.coords + z * tcp_off + y * yc),
                UnitQuaternion::from_rotation_matrix(&rot),
            );
            if fingers.iter().any(|f| lowest_z(&pose, f) < floor) || lowest_z(&pose, &palm) < floor
            {
                last_reason = Some(|r| r.table += 1);
                continue;
            }
            let mut collides = false;
            let mut clearance = f64::INFINITY;
            let (mut best_l, mut best_r) = (
                (f64::NEG_INFINITY, usize::MAX),
                (f64::NEG_INFINITY, usize::MAX),
            );
            let band = 0.003;
            for (q, j) in &local {
                let qv = Vector3::new(q.x, q.y, q.z - tcp_off);
                if in_box(&qv, &palm) || fingers.iter().any(|f| in_box(&qv, f)) {
                    collides = true;
                    break;
                }
                let between = qv.x.abs() <= gripper.finger_half_x
                    && qv.z >= gripper.finger_z.0
                    && qv.z <= gripper.finger_z.1
                    && (qv.y - yc).abs() < opening / 2.0;
                if between {
                    let pt = &scene.points[*j];
                    let n = pt.normal.unwrap_or_else(Vector3::zeros);
                    let ny = n.dot(&y);
                    if qv.y >= yhi - band {
                        let s = ny + 1e-3 * (qv.y - yhi);
                        if s > best_l.0 {
                            best_l = (s, *j);
                        }
                    }
                    if qv.y <= ylo + band {
                        let s = -ny + 1e-3 * (ylo - qv.y);
                        if s > best_r.0 {
                            best_r = (s, *j);
                        }
                    }
                } else {
                    for f in &fingers {
                        clearance = clearance.min(box_distance(&qv, f));
                    }
                }
            }
            if collides {
                last_reason = Some(|r| r.collision += 1);
                continue;
            }
            if best_l.1 == usize::MAX || best_r.1 == usize::MAX {
                last_reason = Some(|r| r.closes_on_nothing += 1);
                continue;
            }
            let antipodal = (best_l.0.clamp(0.0, 1.0) + best_r.0.clamp(0.0, 1.0)) / 2.0;
            let tcp = Point3::from(pose.translation.vector);
            let centring =
                (1.0 - ((tcp - part_mean).dot(&part_long).abs() / half_len)).clamp(0.0, 1.0);
            let verticality = ((z.dot(&down) - cos_tilt) / (1.0 - cos_tilt)).clamp(0.0, 1.0);
            let clearance = (clearance / params.clearance_full).clamp(0.0, 1.0);
            let depth_term = if params.max_depth > params.min_depth {
                ((depth + params.depth_step - params.min_depth)
                    / (params.max_depth - params.min_depth))
                    .clamp(0.0, 1.0)
            } else {
                1.0
            };
            let terms = ScoreTerms {
                antipodal,
                centring,
                verticality,
                clearance,
                depth: depth_term,
            };
            let score = (w.antipodal * antipodal
                + w.centring * centring
                + w.verticality * verticality
                + w.clearance * clearance
                + w.depth * depth_term)
                / wsum;
            accepted = Some(Grasp {
                pose,
                width,
                opening,
                score,
                terms,
                contacts: [scene.points[best_l.1].p, scene.points[best_r.1].p],
            });
            break;
        }
        match (accepted, last_reason) {
            (Some(g), _) => found.push((g, sample)),
            (None, Some(f)) => f(&mut rej),
            (None, None) => rej.table += 1,
        }
    }
    found.sort_by(|a, b| b.0.score.total_cmp(&a.0.score).then(a.1.cmp(&b.1)));
    let mut grasps: Vec<Grasp> = Vec::new();
    for (g, _) in found {
        let dup = grasps.iter().any(|k| {
            (k.pose.translation.vector - g.pose.translation.vector).norm() < params.nms_distance
                && k.pose.rotation.angle_to(&g.pose.rotation) < params.nms_angle
        });
        if !dup {
            grasps.push(g);
            if grasps.len() >= params.max_grasps {
                break;
            }
        }
    }
    Ok(GraspSet {
        grasps,
        candidates: params.samples,
        rejections: rej,
        seen_table_offset: scene.seen_table_offset,
    })
}
