//! Class-agnostic object proposals from one depth image: support-plane removal, then connected
//! components of the points above the plane.
//!
//! 1. Every pixel with depth is back-projected and moved into base_link.
//! 2. The support plane is the known table plane, or fitted by RANSAC (seeded, deterministic).
//!    Then, for a real camera's depth, the points may be smoothed: each moves along its camera ray
//!    to the median height of its neighbours (`affgrasp_core::depth_filter`, edge-preserving),
//!    since a real camera's noise is as high as a knife blade lying on the table stands above it.
//! 3. Pixels higher than `grow_height` above the plane (and below `max_height`, inside the
//!    optional workspace box, not in the optional ignore mask) are joined into 8-connected image
//!    components; two neighbours join only when their 3-D distance is below `max_neighbour_gap`
//!    (a depth-discontinuity break).
//! 4. A component is kept when it has at least one pixel higher than `seed_height` (hysteresis:
//!    thin parts such as a knife blade lying flat stay attached to their object, flat noise does
//!    not start one) and at least `min_pixels` pixels; with `attach_fragments`, a smaller one
//!    over a kept object's footprint joins that object.

// `!(x > 0.0)` is meant: a NaN parameter must fail validation too.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use affgrasp_core::camera::PinholeCamera;
use affgrasp_core::depth_filter::{smooth_depth_over_plane, DepthProfile, DepthSmoothing};
use affgrasp_core::rgbd_crop::PixelBox;
use nalgebra::{
    Isometry3, Matrix3, Point3, SymmetricEigen, Translation3, Unit, UnitQuaternion, Vector3,
};

/// A plane `normal . p + offset = 0` in base_link; `normal` points up, away from the support.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub normal: Unit<Vector3<f64>>,
    pub offset: f64,
}

impl Plane {
    /// The table top of the cell: z = 0 in base_link.
    pub fn table() -> Self {
        Plane {
            normal: Vector3::z_axis(),
            offset: 0.0,
        }
    }

    /// Signed height of `p` above the plane (metres).
    pub fn height(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&p.coords) + self.offset
    }
}

/// Where the support plane comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SupportPlane {
    /// Known in base_link (e.g. [`Plane::table`]).
    Known(Plane),
    /// Fitted by RANSAC on the back-projected points.
    Fit(RansacParams),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacParams {
    pub iterations: u32,
    /// Point-to-plane distance of an inlier (m).
    pub inlier_threshold: f64,
    /// Largest angle between the fitted normal and base_link z (rad); rejects walls.
    pub max_tilt: f64,
    /// Every `stride`-th pixel in both directions takes part in the fit.
    pub stride: u32,
    /// Smallest fraction of the sampled points that must lie on the plane.
    pub min_inlier_fraction: f64,
    pub seed: u64,
}

impl Default for RansacParams {
    fn default() -> Self {
        RansacParams {
            iterations: 150,
            inlier_threshold: 0.003,
            max_tilt: 30f64.to_radians(),
            stride: 4,
            min_inlier_fraction: 0.15,
            seed: 0x5eed,
        }
    }
}

/// An axis-aligned box in base_link coordinates (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min: Point3<f64>,
    pub max: Point3<f64>,
}

impl Aabb {
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct ProposalParams {
    pub plane: SupportPlane,
    /// A component needs one pixel at least this high above the plane (m).
    pub seed_height: f64,
    /// Pixels at least this high above the plane belong to objects (m).
    pub grow_height: f64,
    /// Pixels higher than this above the plane are ignored (m): the arm above the workspace.
    pub max_height: f64,
    /// Depth readings beyond this are ignored (m).
    pub max_range: f64,
    /// Largest 3-D distance between neighbouring pixels of one object (m).
    pub max_neighbour_gap: f64,
    /// Smallest proposal (pixels).
    pub min_pixels: usize,
    /// Components closer than `merge_radius_px` in the image and `merge_gap` in 3-D are one
    /// object (m, pixels).
    pub merge_gap: f64,
    pub merge_radius_px: u32,
    /// Merge a lower component lying inside another's footprint (a container's floor).
    pub merge_contained: bool,
    /// A component too small to be an object (under `min_pixels`) that lies inside an object's
    /// footprint is part of it rather than dropped: a nail's head over its board, whose dark,
    /// 4 mm shank a real camera loses.
    pub attach_fragments: bool,
    /// Only points inside this box (base_link) count, when given.
    pub workspace: Option<Aabb>,
    /// The points' smoothing once the plane is known (off by default: an ideal camera).
    pub smoothing: DepthSmoothing,
}

impl Default for ProposalParams {
    fn default() -> Self {
        ProposalParams {
            plane: SupportPlane::Known(Plane::table()),
            seed_height: 0.006,
            grow_height: 0.0012,
            max_height: 0.40,
            max_range: 4.0,
            max_neighbour_gap: 0.012,
            min_pixels: 40,
            merge_gap: 0.025,
            merge_radius_px: 3,
            merge_contained: true,
            attach_fragments: false,
            workspace: None,
            smoothing: DepthSmoothing::OFF,
        }
    }
}

impl ProposalParams {
    /// The settings for `depth`: for a real camera's, a fitted table plane (its calibration is
    /// millimetres off), the median smoothing, and pieces up to 6 px apart merged (holes split a
    /// thin rim); for exact depth, the defaults.
    pub fn for_depth(depth: DepthProfile) -> Self {
        match depth {
            DepthProfile::Ideal => ProposalParams::default(),
            DepthProfile::Rgbd => ProposalParams {
                plane: SupportPlane::Fit(RansacParams::default()),
                smoothing: depth.smoothing(),
                merge_radius_px: 6,
                attach_fragments: true,
                ..ProposalParams::default()
            },
        }
    }

    pub fn validate(&self) -> Result<(), ProposalError> {
        let bad = |what: &str| Err(ProposalError::InvalidParams(what.to_string()));
        if !(self.grow_height > 0.0 && self.grow_height <= self.seed_height) {
            return bad("need 0 < grow_height <= seed_height");
        }
        if !(self.max_height > self.seed_height) {
            return bad("need max_height > seed_height");
        }
        if !(self.max_range > 0.0) || !(self.max_neighbour_gap > 0.0) {
            return bad("max_range and max_neighbour_gap must be positive");
        }
        self.smoothing
            .validate()
            .map_err(|e| ProposalError::InvalidParams(e.to_string()))?;
        if let SupportPlane::Fit(r) = &self.plane {
            if r.iterations == 0 || r.stride == 0 || !(r.inlier_threshold > 0.0) {
                return bad("RANSAC needs iterations > 0, stride > 0 and inlier_threshold > 0");
            }
        }
        Ok(())
    }
}

/// A proposal's oriented box in base_link: `pose` maps box coordinates to base_link, the box spans
/// `-half_extents ..= half_extents`; its z axis is base_link z, x the longest horizontal direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientedBox {
    pub pose: Isometry3<f64>,
    pub half_extents: Vector3<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Proposal {
    pub bbox: PixelBox,
    /// Row-major `bbox.w * bbox.h` mask inside `bbox`.
    pub mask: Vec<bool>,
    pub pixel_count: usize,
    pub centroid_camera: Point3<f64>,
    pub centroid_base: Point3<f64>,
    /// Extent in base_link; the bottom reaches down to the support plane.
    pub obb: OrientedBox,
    /// Highest point above the support plane (m).
    pub max_height: f64,
}

impl Proposal {
    /// Whether full-image pixel (u, v) belongs to the proposal.
    pub fn contains(&self, u: u32, v: u32) -> bool {
        self.bbox.contains(u, v)
            && self.mask[((v - self.bbox.y) * self.bbox.w + (u - self.bbox.x)) as usize]
    }

    /// The mask as a full `width x height` row-major image.
    pub fn full_mask(&self, width: u32, height: u32) -> Vec<bool> {
        let mut out = vec![false; (width as usize) * (height as usize)];
        for r in 0..self.bbox.h {
            let v = self.bbox.y + r;
            if v >= height {
                break;
            }
            for c in 0..self.bbox.w {
                let u = self.bbox.x + c;
                if u < width && self.mask[(r * self.bbox.w + c) as usize] {
                    out[(v * width + u) as usize] = true;
                }
            }
        }
        out
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ProposalError {
    #[error("depth image has {got} values, camera is {width}x{height}")]
    DepthSize { got: usize, width: u32, height: u32 },
    #[error("ignore mask has {got} values, camera is {width}x{height}")]
    MaskSize { got: usize, width: u32, height: u32 },
    #[error("the depth image has no valid reading (all zero, non-finite or beyond max_range)")]
    NoDepth,
    #[error("no support plane found: best candidate holds {inliers} of {sampled} sampled points")]
    NoPlane { inliers: usize, sampled: usize },
    #[error("invalid proposal parameters: {0}")]
    InvalidParams(String),
}

/// Deterministic SplitMix64 generator (the fit must not depend on a crate's RNG version).
#[derive(Debug, Clone)]
pub(crate) struct SplitMix64(u64);

impl SplitMix64 {
    pub(crate) fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (n > 0).
    pub(crate) fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * n as f64) as usize % n.max(1)
    }
}

/// Back-projected points in base_link, one per pixel; `valid[i]` says whether pixel i has depth.
pub struct Cloud {
    pub width: u32,
    pub height: u32,
    pub points: Vec<Point3<f32>>,
    pub valid: Vec<bool>,
}

impl Cloud {
    pub fn from_depth(
        depth: &[f32],
        camera: &PinholeCamera,
        camera_in_base: &Isometry3<f64>,
        max_range: f64,
    ) -> Result<Self, ProposalError> {
        let (w, h) = (camera.width, camera.height);
        if depth.len() != (w as usize) * (h as usize) {
            return Err(ProposalError::DepthSize {
                got: depth.len(),
                width: w,
                height: h,
            });
        }
        let r = camera_in_base.rotation.to_rotation_matrix();
        let m: Matrix3<f32> = r.matrix().cast();
        let t: Vector3<f32> = camera_in_base.translation.vector.cast();
        let (fx, fy, cx, cy) = (
            camera.fx as f32,
            camera.fy as f32,
            camera.cx as f32,
            camera.cy as f32,
        );
        let mut points = Vec::with_capacity(depth.len());
        let mut valid = Vec::with_capacity(depth.len());
        for v in 0..h {
            let yn = (v as f32 - cy) / fy;
            for u in 0..w {
                let z = depth[(v * w + u) as usize];
                if z.is_finite() && z > 0.0 && f64::from(z) <= max_range {
                    let pc = Vector3::new((u as f32 - cx) / fx * z, yn * z, z);
                    points.push(Point3::from(m * pc + t));
                    valid.push(true);
                } else {
                    points.push(Point3::origin());
                    valid.push(false);
                }
            }
        }
        Ok(Cloud {
            width: w,
            height: h,
            points,
            valid,
        })
    }

    pub fn any_valid(&self) -> bool {
        self.valid.iter().any(|v| *v)
    }
}

fn plane_through(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> Option<Plane> {
    let n = (b - a).cross(&(c - a));
    let n = Unit::try_new(n, 1e-12)?;
    let n = if n.z < 0.0 { -n } else { n };
    Some(Plane {
        normal: n,
        offset: -n.dot(&a.coords),
    })
}

/// Least-squares plane through `pts` (normal = smallest principal axis, pointing up).
fn plane_least_squares(pts: &[Point3<f64>]) -> Option<Plane> {
    if pts.len() < 3 {
        return None;
    }
    let mean = pts.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / pts.len() as f64;
    let mut cov = Matrix3::zeros();
    for p in pts {
        let d = p.coords - mean;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov);
    let (mut k, mut best) = (0, f64::INFINITY);
    for i in 0..3 {
        if eig.eigenvalues[i] < best {
            best = eig.eigenvalues[i];
            k = i;
        }
    }
    let n = Unit::try_new(eig.eigenvectors.column(k).into_owned(), 1e-12)?;
    let n = if n.z < 0.0 { -n } else { n };
    Some(Plane {
        normal: n,
        offset: -n.dot(&mean),
    })
}

/// Fit the dominant near-horizontal plane of the cloud by RANSAC, then refine it by least squares
/// on its inliers. `ignore` pixels take no part.
pub fn fit_support_plane(
    cloud: &Cloud,
    ignore: Option<&[bool]>,
    params: &RansacParams,
) -> Result<Plane, ProposalError> {
    let stride = params.stride.max(1);
    let mut sample: Vec<Point3<f64>> = Vec::new();
    for v in (0..cloud.height).step_by(stride as usize) {
        for u in (0..cloud.width).step_by(stride as usize) {
            let i = (v * cloud.width + u) as usize;
            if cloud.valid[i] && !ignore.is_some_and(|m| m[i]) {
                sample.push(cloud.points[i].cast());
            }
        }
    }
    if sample.len() < 3 {
        return Err(ProposalError::NoDepth);
    }
    let cos_tilt = params.max_tilt.cos();
    let count = |pl: &Plane| {
        sample
            .iter()
            .filter(|p| pl.height(p).abs() < params.inlier_threshold)
            .count()
    };
    let mut rng = SplitMix64::new(params.seed);
    let mut best: Option<(usize, Plane)> = None;
    for _ in 0..params.iterations {
        let (a, b, c) = (
            rng.below(sample.len()),
            rng.below(sample.len()),
            rng.below(sample.len()),
        );
        let Some(pl) = plane_through(&sample[a], &sample[b], &sample[c]) else {
            continue;
        };
        if pl.normal.z < cos_tilt {
            continue;
        }
        let n = count(&pl);
        if best.as_ref().is_none_or(|(bn, _)| n > *bn) {
            best = Some((n, pl));
        }
    }
    let (mut n_best, mut plane) = best.ok_or(ProposalError::NoPlane {
        inliers: 0,
        sampled: sample.len(),
    })?;
    // Two least-squares refinements on the inliers.
    for _ in 0..2 {
        let inl: Vec<Point3<f64>> = sample
            .iter()
            .filter(|p| plane.height(p).abs() < params.inlier_threshold)
            .copied()
            .collect();
        if let Some(pl) = plane_least_squares(&inl) {
            let n = count(&pl);
            if n >= n_best {
                plane = pl;
                n_best = n;
            }
        }
    }
    if (n_best as f64) < params.min_inlier_fraction * sample.len() as f64 {
        return Err(ProposalError::NoPlane {
            inliers: n_best,
            sampled: sample.len(),
        });
    }
    Ok(plane)
}

/// Object proposals, largest first (ties by bounding box), from a depth image.
pub fn propose(
    depth: &[f32],
    camera: &PinholeCamera,
    camera_in_base: &Isometry3<f64>,
    ignore: Option<&[bool]>,
    params: &ProposalParams,
) -> Result<Vec<Proposal>, ProposalError> {
    params.validate()?;
    let n = (camera.width as usize) * (camera.height as usize);
    if let Some(m) = ignore {
        if m.len() != n {
            return Err(ProposalError::MaskSize {
                got: m.len(),
                width: camera.width,
                height: camera.height,
            });
        }
    }
    let mut cloud = Cloud::from_depth(depth, camera, camera_in_base, params.max_range)?;
    if !cloud.any_valid() {
        return Err(ProposalError::NoDepth);
    }
    let plane = match &params.plane {
        SupportPlane::Known(p) => *p,
        SupportPlane::Fit(r) => fit_support_plane(&cloud, ignore, r)?,
    };
    if params.smoothing.radius > 0 {
        let smoothed = smooth_depth_over_plane(
            depth,
            camera,
            camera_in_base,
            &plane.normal,
            plane.offset,
            &params.smoothing,
        )
        .map_err(|e| ProposalError::InvalidParams(e.to_string()))?;
        cloud = Cloud::from_depth(&smoothed, camera, camera_in_base, params.max_range)?;
    }
    Ok(propose_in_cloud(
        &cloud,
        &plane,
        ignore,
        params,
        camera_in_base,
    ))
}

/// Class 0: not an object pixel; 1: object (grow) pixel; 2: seed pixel.
fn classify(
    cloud: &Cloud,
    plane: &Plane,
    ignore: Option<&[bool]>,
    params: &ProposalParams,
) -> Vec<u8> {
    let nf: Vector3<f32> = plane.normal.into_inner().cast();
    let off = plane.offset as f32;
    let (grow, seed, top) = (
        params.grow_height as f32,
        params.seed_height as f32,
        params.max_height as f32,
    );
    let ws = params.workspace;
    (0..cloud.points.len())
        .map(|i| {
            if !cloud.valid[i] || ignore.is_some_and(|m| m[i]) {
                return 0;
            }
            let p = &cloud.points[i];
            let h = nf.dot(&p.coords) + off;
            if h < grow || h > top {
                return 0;
            }
            if let Some(b) = &ws {
                if !b.contains(&p.cast()) {
                    return 0;
                }
            }
            if h >= seed {
                2
            } else {
                1
            }
        })
        .collect()
}

fn propose_in_cloud(
    cloud: &Cloud,
    plane: &Plane,
    ignore: Option<&[bool]>,
    params: &ProposalParams,
    camera_in_base: &Isometry3<f64>,
) -> Vec<Proposal> {
    let (w, h) = (cloud.width as i64, cloud.height as i64);
    let class = classify(cloud, plane, ignore, params);
    let gap2 = (params.max_neighbour_gap * params.max_neighbour_gap) as f32;
    let mut label = vec![u32::MAX; class.len()];
    let mut stack: Vec<usize> = Vec::new();
    let mut members: Vec<usize> = Vec::new();
    let mut comps: Vec<Vec<usize>> = Vec::new();
    let mut fragments: Vec<Vec<usize>> = Vec::new();
    let base_to_camera = camera_in_base.inverse();
    for start in 0..class.len() {
        if class[start] == 0 || label[start] != u32::MAX {
            continue;
        }
        let id = start as u32;
        label[start] = id;
        stack.push(start);
        members.clear();
        let mut has_seed = false;
        while let Some(i) = stack.pop() {
            members.push(i);
            has_seed |= class[i] == 2;
            let (u, v) = ((i as i64) % w, (i as i64) / w);
            let p = cloud.points[i];
            for dv in -1..=1i64 {
                for du in -1..=1i64 {
                    let (nu, nv) = (u + du, v + dv);
                    if (du == 0 && dv == 0) || nu < 0 || nv < 0 || nu >= w || nv >= h {
                        continue;
                    }
                    let j = (nv * w + nu) as usize;
                    if class[j] == 0 || label[j] != u32::MAX {
                        continue;
                    }
                    if (cloud.points[j] - p).norm_squared() <= gap2 {
                        label[j] = id;
                        stack.push(j);
                    }
                }
            }
        }
        if has_seed && members.len() >= params.min_pixels {
            comps.push(std::mem::take(&mut members));
        } else if has_seed && params.attach_fragments {
            fragments.push(std::mem::take(&mut members));
        } else {
            for &i in &members {
                label[i] = u32::MAX - 1;
            }
        }
    }
    // Components are labelled by their index from here on.
    for (k, c) in comps.iter().enumerate() {
        for &i in c {
            label[i] = k as u32;
        }
    }
    let groups = merge_groups(cloud, &label, &comps, params);
    let mut objects: Vec<Vec<usize>> = (groups.iter())
        .map(|g| g.iter().flat_map(|&k| comps[k].iter().copied()).collect())
        .collect();
    attach(cloud, &mut objects, &fragments);
    let mut out = Vec::new();
    for all in &objects {
        out.push(build_proposal(cloud, plane, all, base_to_camera));
    }
    out.sort_by(|a, b| {
        b.pixel_count
            .cmp(&a.pixel_count)
            .then_with(|| (a.bbox.y, a.bbox.x).cmp(&(b.bbox.y, b.bbox.x)))
    });
    out
}

/// Groups of component indices to report as one object: components that come within
/// `merge_radius_px` pixels of each other in the image and `merge_gap` metres in 3-D (an object
/// whose thin or recessed parts are broken apart by self-occlusion: a ladle's neck behind its rim,
/// a bowl's floor inside its wall).
fn merge_groups(
    cloud: &Cloud,
    label: &[u32],
    comps: &[Vec<usize>],
    params: &ProposalParams,
) -> Vec<Vec<usize>> {
    let n = comps.len();
    let (w, h) = (cloud.width as i64, cloud.height as i64);
    let r = i64::from(params.merge_radius_px);
    let gap2 = (params.merge_gap * params.merge_gap) as f32;
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], mut a: usize) -> usize {
        while parent[a] != a {
            parent[a] = parent[parent[a]];
            a = parent[a];
        }
        a
    }
    let mut best: std::collections::BTreeMap<(u32, u32), f32> = Default::default();
    for v in 0..h {
        for u in 0..w {
            let i = (v * w + u) as usize;
            let a = label[i];
            if a as usize >= n {
                continue;
            }
            // only look forward (later rows, or this row to the right): each pair once
            for dv in 0..=r {
                for du in -r..=r {
                    if dv == 0 && du <= 0 {
                        continue;
                    }
                    let (nu, nv) = (u + du, v + dv);
                    if nu < 0 || nu >= w || nv >= h {
                        continue;
                    }
                    let j = (nv * w + nu) as usize;
                    let b = label[j];
                    if b as usize >= n || b == a {
                        continue;
                    }
                    let d2 = (cloud.points[j] - cloud.points[i]).norm_squared();
                    let key = (a.min(b), a.max(b));
                    let e = best.entry(key).or_insert(f32::INFINITY);
                    *e = e.min(d2);
                }
            }
        }
    }
    for (&(a, b), &d2) in &best {
        if d2 <= gap2 {
            let (ra, rb) = (find(&mut parent, a as usize), find(&mut parent, b as usize));
            parent[ra.max(rb)] = ra.min(rb);
        }
    }
    // Containment: a lower component whose footprint lies inside another's footprint (and whose
    // image box lies inside the other's) is part of it: the floor seen inside a bowl.
    if params.merge_contained {
        let prints: Vec<Footprint> = comps.iter().map(|c| Footprint::of(cloud, c)).collect();
        for a in 0..n {
            for b in 0..n {
                let (pa, pb) = (&prints[a], &prints[b]);
                if a == b || pb.top >= pa.top || !pa.bbox_contains(&pb.bbox) {
                    continue;
                }
                let inside = comps[b]
                    .iter()
                    .filter(|&&i| pa.contains_xy(&cloud.points[i], 0.005))
                    .count();
                if inside * 10 >= comps[b].len() * 9 {
                    let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
                    parent[ra.max(rb)] = ra.min(rb);
                }
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for k in 0..n {
        let root = find(&mut parent, k);
        groups.entry(root).or_default().push(k);
    }
    groups.into_values().collect()
}

/// Adds each of `fragments` (pixel indices) to the first of `objects` whose footprint holds 90 %
/// of its points and whose image box holds its own; drops the others.
fn attach(cloud: &Cloud, objects: &mut [Vec<usize>], fragments: &[Vec<usize>]) {
    let prints: Vec<Footprint> = objects.iter().map(|o| Footprint::of(cloud, o)).collect();
    for f in fragments {
        let box_of = Footprint::of(cloud, f).bbox;
        let holder = prints.iter().position(|p| {
            let inside = (f.iter())
                .filter(|&&i| p.contains_xy(&cloud.points[i], 0.005))
                .count();
            p.bbox_contains(&box_of) && inside * 10 >= f.len() * 9
        });
        if let Some(k) = holder {
            objects[k].extend_from_slice(f);
        }
    }
}

/// A component's horizontal footprint: a rectangle along its principal axes, its highest z and
/// its image box.
struct Footprint {
    cx: f64,
    cy: f64,
    cos: f64,
    sin: f64,
    lo: (f64, f64),
    hi: (f64, f64),
    top: f64,
    bbox: (usize, usize, usize, usize),
}

impl Footprint {
    fn of(cloud: &Cloud, members: &[usize]) -> Footprint {
        let w = cloud.width as usize;
        let n = members.len().max(1) as f64;
        let (mut sx, mut sy) = (0.0, 0.0);
        for &i in members {
            sx += f64::from(cloud.points[i].x);
            sy += f64::from(cloud.points[i].y);
        }
        let (cx, cy) = (sx / n, sy / n);
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for &i in members {
            let (dx, dy) = (
                f64::from(cloud.points[i].x) - cx,
                f64::from(cloud.points[i].y) - cy,
            );
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
        let yaw = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let (cos, sin) = (yaw.cos(), yaw.sin());
        let mut f = Footprint {
            cx,
            cy,
            cos,
            sin,
            lo: (f64::INFINITY, f64::INFINITY),
            hi: (f64::NEG_INFINITY, f64::NEG_INFINITY),
            top: f64::NEG_INFINITY,
            bbox: (usize::MAX, usize::MAX, 0, 0),
        };
        for &i in members {
            let (a, b) = f.local(&cloud.points[i]);
            f.lo = (f.lo.0.min(a), f.lo.1.min(b));
            f.hi = (f.hi.0.max(a), f.hi.1.max(b));
            f.top = f.top.max(f64::from(cloud.points[i].z));
            let (u, v) = (i % w, i / w);
            f.bbox = (
                f.bbox.0.min(u),
                f.bbox.1.min(v),
                f.bbox.2.max(u),
                f.bbox.3.max(v),
            );
        }
        f
    }

    fn local(&self, p: &Point3<f32>) -> (f64, f64) {
        let (dx, dy) = (f64::from(p.x) - self.cx, f64::from(p.y) - self.cy);
        (
            self.cos * dx + self.sin * dy,
            -self.sin * dx + self.cos * dy,
        )
    }

    fn contains_xy(&self, p: &Point3<f32>, tol: f64) -> bool {
        let (a, b) = self.local(p);
        a >= self.lo.0 - tol && a <= self.hi.0 + tol && b >= self.lo.1 - tol && b <= self.hi.1 + tol
    }

    fn bbox_contains(&self, o: &(usize, usize, usize, usize)) -> bool {
        o.0 >= self.bbox.0 && o.1 >= self.bbox.1 && o.2 <= self.bbox.2 && o.3 <= self.bbox.3
    }
}

fn build_proposal(
    cloud: &Cloud,
    plane: &Plane,
    members: &[usize],
    base_to_camera: Isometry3<f64>,
) -> Proposal {
    let w = cloud.width as usize;
    let (mut u0, mut v0, mut u1, mut v1) = (usize::MAX, usize::MAX, 0usize, 0usize);
    let mut sum = Vector3::<f64>::zeros();
    let mut top = f64::NEG_INFINITY;
    for &i in members {
        let (u, v) = (i % w, i / w);
        u0 = u0.min(u);
        v0 = v0.min(v);
        u1 = u1.max(u);
        v1 = v1.max(v);
        let p: Point3<f64> = cloud.points[i].cast();
        sum += p.coords;
        top = top.max(plane.height(&p));
    }
    let bbox = PixelBox {
        x: u0 as u32,
        y: v0 as u32,
        w: (u1 - u0 + 1) as u32,
        h: (v1 - v0 + 1) as u32,
    };
    let mut mask = vec![false; bbox.area() as usize];
    for &i in members {
        let (u, v) = (i % w, i / w);
        mask[(v - v0) * bbox.w as usize + (u - u0)] = true;
    }
    let n = members.len() as f64;
    let centroid_base = Point3::from(sum / n);
    // Horizontal principal axis of the footprint.
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for &i in members {
        let p: Point3<f64> = cloud.points[i].cast();
        let (dx, dy) = (p.x - centroid_base.x, p.y - centroid_base.y);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let yaw = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (c, s) = (yaw.cos(), yaw.sin());
    let (mut lo, mut hi) = (
        Vector3::repeat(f64::INFINITY),
        Vector3::repeat(f64::NEG_INFINITY),
    );
    for &i in members {
        let p: Point3<f64> = cloud.points[i].cast();
        let (dx, dy) = (p.x - centroid_base.x, p.y - centroid_base.y);
        let q = Vector3::new(c * dx + s * dy, -s * dx + c * dy, p.z);
        lo = lo.inf(&q);
        hi = hi.sup(&q);
    }
    // The unseen bottom rests on the support: extend the box down to the plane under the centroid.
    let floor = if plane.normal.z.abs() > 1e-6 {
        -(plane.normal.x * centroid_base.x + plane.normal.y * centroid_base.y + plane.offset)
            / plane.normal.z
    } else {
        lo.z
    };
    lo.z = lo.z.min(floor);
    let mid = (lo + hi) / 2.0;
    let half = (hi - lo) / 2.0;
    let center = Vector3::new(
        centroid_base.x + c * mid.x - s * mid.y,
        centroid_base.y + s * mid.x + c * mid.y,
        mid.z,
    );
    let obb = OrientedBox {
        pose: Isometry3::from_parts(
            Translation3::from(center),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        ),
        half_extents: half,
    };
    Proposal {
        bbox,
        mask,
        pixel_count: members.len(),
        centroid_camera: base_to_camera * centroid_base,
        centroid_base,
        obb,
        max_height: top,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> PinholeCamera {
        PinholeCamera {
            width: 64,
            height: 48,
            fx: 500.0,
            fy: 500.0,
            cx: 31.5,
            cy: 23.5,
        }
    }

    /// Camera 1 m above the table looking straight down (optical z = -base z).
    fn down() -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        )
    }

    fn scene_with_box() -> Vec<f32> {
        let cam = camera();
        let mut d = vec![1.0f32; 64 * 48];
        for v in 10..20 {
            for u in 30..45 {
                d[(v * cam.width + u) as usize] = 0.95;
            }
        }
        d
    }

    #[test]
    fn finds_one_box_on_a_flat_table() {
        let d = scene_with_box();
        let props = propose(&d, &camera(), &down(), None, &ProposalParams::default()).unwrap();
        assert_eq!(props.len(), 1);
        let p = &props[0];
        assert_eq!(
            p.bbox,
            PixelBox {
                x: 30,
                y: 10,
                w: 15,
                h: 10
            }
        );
        assert_eq!(p.pixel_count, 150);
        assert!((p.max_height - 0.05).abs() < 1e-4);
        assert!((p.obb.half_extents.z - 0.025).abs() < 1e-4);
        assert!((p.centroid_camera.z - 0.95).abs() < 1e-4);
    }

    #[test]
    fn a_fragment_over_an_objects_footprint_is_part_of_it_when_asked() {
        // the box, a 2 x 2 px nail head 5 cm over its middle (too far above it to join it) and
        // another 2 x 2 px piece standing alone on the table
        let mut d = scene_with_box();
        for (v, u) in [
            (14, 37),
            (14, 38),
            (15, 37),
            (15, 38),
            (30, 5),
            (30, 6),
            (31, 5),
            (31, 6),
        ] {
            d[v * 64 + u] = 0.90;
        }
        let run = |attach_fragments| {
            let params = ProposalParams {
                attach_fragments,
                ..ProposalParams::default()
            };
            propose(&d, &camera(), &down(), None, &params).unwrap()
        };
        let dropped = run(false);
        assert_eq!(dropped.len(), 1);
        assert_eq!(dropped[0].pixel_count, 146);
        assert!((dropped[0].max_height - 0.05).abs() < 1e-4);
        let attached = run(true);
        assert_eq!(attached.len(), 1);
        assert_eq!(attached[0].pixel_count, 150);
        assert!((attached[0].max_height - 0.10).abs() < 1e-4);
        assert!(ProposalParams::for_depth(DepthProfile::Rgbd).attach_fragments);
    }

    #[test]
    fn ransac_finds_the_table_and_is_deterministic() {
        let d = scene_with_box();
        let cam = camera();
        let cloud = Cloud::from_depth(&d, &cam, &down(), 4.0).unwrap();
        let a = fit_support_plane(
            &cloud,
            None,
            &RansacParams {
                stride: 1,
                ..Default::default()
            },
        )
        .unwrap();
        let b = fit_support_plane(
            &cloud,
            None,
            &RansacParams {
                stride: 1,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(a, b);
        assert!(a.normal.z > 0.9999 && a.offset.abs() < 1e-4, "{a:?}");
        let params = ProposalParams {
            plane: SupportPlane::Fit(RansacParams::default()),
            ..Default::default()
        };
        assert_eq!(propose(&d, &cam, &down(), None, &params).unwrap().len(), 1);
    }

    #[test]
    fn ignore_mask_and_errors() {
        let d = scene_with_box();
        let cam = camera();
        let ignore = vec![true; d.len()];
        let props = propose(&d, &cam, &down(), Some(&ignore), &ProposalParams::default()).unwrap();
        assert!(props.is_empty());
        assert_eq!(
            propose(&d[1..], &cam, &down(), None, &ProposalParams::default()),
            Err(ProposalError::DepthSize {
                got: d.len() - 1,
                width: 64,
                height: 48
            })
        );
        assert_eq!(
            propose(
                &vec![0.0; d.len()],
                &cam,
                &down(),
                None,
                &ProposalParams::default()
            ),
            Err(ProposalError::NoDepth)
        );
        let bad = ProposalParams {
            grow_height: 0.1,
            ..Default::default()
        };
        assert!(matches!(
            propose(&d, &cam, &down(), None, &bad),
            Err(ProposalError::InvalidParams(_))
        ));
    }
}
