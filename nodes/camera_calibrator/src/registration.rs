//! Where the camera really is: the depth image registered against what the cell knows for
//! certain, the table's plane and the robot's own links at their joint states (the URDF's
//! collision shapes placed by forward kinematics), starting from the URDF's camera pose.
//!
//! The table fixes the camera's height and tilt, the robot its position along the table and its
//! heading. Each Gauss-Newton step takes the points within a band of either (robot points nearer
//! the robot than anything else, the band narrowing as the estimate settles), weighs them by a
//! Huber loss of their distance, and solves for a small motion of the camera in its own optical
//! frame: `true pose = URDF pose * correction`.

use affgrasp_core::camera::PinholeCamera;
use nalgebra::{
    Isometry3, Matrix6, Point3, SymmetricEigen, Translation3, UnitQuaternion, Vector3, Vector6,
};

use crate::signed_distance::{nearest, PlacedShape};

#[derive(Debug, Clone, PartialEq)]
pub struct RegistrationParams {
    /// every `stride`-th pixel each way
    pub stride: usize,
    /// the bands of the steps, m: a point is the table's or the robot's within this distance
    pub bands_m: Vec<f64>,
    /// robot points lie at least this far above the table, m
    pub robot_min_height_m: f64,
    /// table points lie at least this far from the robot, m
    pub table_clearance_m: f64,
    /// Huber loss: residuals beyond this count linearly, m
    pub huber_m: f64,
    pub min_table_points: usize,
    pub min_robot_points: usize,
    /// the largest correction believed: a calibration error, not a camera elsewhere
    pub max_translation_m: f64,
    pub max_rotation_rad: f64,
    /// the largest standard error of the estimate along its worst direction (translation m,
    /// rotation rad) before it is refused as not determined by what the camera sees
    pub max_std_translation_m: f64,
    pub max_std_rotation_rad: f64,
}

impl Default for RegistrationParams {
    fn default() -> Self {
        Self {
            stride: 2,
            bands_m: vec![0.02, 0.02, 0.012, 0.008, 0.006, 0.006, 0.006, 0.006],
            robot_min_height_m: 0.02,
            table_clearance_m: 0.03,
            huber_m: 0.003,
            min_table_points: 2000,
            min_robot_points: 300,
            max_translation_m: 0.05,
            max_rotation_rad: 5f64.to_radians(),
            // through the RGB-D sensor model with the arm at home: 0.55 mm / 0.038 deg
            max_std_translation_m: 0.002,
            max_std_rotation_rad: 0.1f64.to_radians(),
        }
    }
}

/// The registered camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Registration {
    /// where the camera is in the base frame: the URDF's pose times `correction`
    pub camera_in_base: Isometry3<f64>,
    /// the URDF's camera frame to the one found, in the URDF's camera frame
    pub correction: Isometry3<f64>,
    pub table_points: usize,
    pub robot_points: usize,
    /// RMS distance of the last step's points, m, with the URDF's pose and with the one found
    pub rms_before_m: RobotAndTable,
    pub rms_after_m: RobotAndTable,
    /// standard error along the worst-determined direction (translation m, rotation rad)
    pub std_translation_m: f64,
    pub std_rotation_rad: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotAndTable {
    pub robot: f64,
    pub table: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegistrationError {
    #[error("depth image has {got} values, its camera info says {width} x {height}")]
    DepthSize { got: usize, width: u32, height: u32 },
    #[error("registration needs at least {need} depth points on the table, found {got} (is the table in view?)")]
    TooFewTablePoints { got: usize, need: usize },
    #[error("registration needs at least {need} depth points on the robot, found {got} (is the arm in view, and are the joint states the arm's?)")]
    TooFewRobotPoints { got: usize, need: usize },
    #[error("the camera's pose is not determined by what it sees: standard error {std_translation_mm:.2} mm / {std_rotation_deg:.3} deg along the worst direction (limits {limit_mm:.2} mm / {limit_deg:.3} deg)")]
    Undetermined {
        std_translation_mm: f64,
        std_rotation_deg: f64,
        limit_mm: f64,
        limit_deg: f64,
    },
    #[error("the registration moves the camera {translation_mm:.1} mm and {rotation_deg:.2} deg from the URDF's pose, more than a calibration error ({limit_mm:.0} mm / {limit_deg:.1} deg): the URDF's camera or the scene is wrong")]
    TooFar {
        translation_mm: f64,
        rotation_deg: f64,
        limit_mm: f64,
        limit_deg: f64,
    },
}

/// One point's residual and its row of the Jacobian.
struct Row {
    r: f64,
    j: Vector6<f64>,
    robot: bool,
}

/// Registers the camera. `depth`: m along the optical axis, row-major, 0 or not finite where
/// there is no reading. `robot`: the robot's shapes in the base frame at the frame's joint states.
pub fn register(
    depth: &[f32],
    camera: &PinholeCamera,
    urdf_camera_in_base: &Isometry3<f64>,
    robot: &[PlacedShape],
    table_z: f64,
    params: &RegistrationParams,
) -> Result<Registration, RegistrationError> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    if depth.len() != w * h {
        return Err(RegistrationError::DepthSize {
            got: depth.len(),
            width: camera.width,
            height: camera.height,
        });
    }
    let stride = params.stride.max(1);
    let points: Vec<Point3<f64>> = (0..h)
        .step_by(stride)
        .flat_map(|v| (0..w).step_by(stride).map(move |u| (u, v)))
        .filter_map(|(u, v)| {
            let z = depth[v * w + u];
            (z > 0.0 && z.is_finite()).then(|| camera.deproject(u as f64, v as f64, f64::from(z)))
        })
        .collect();

    let mut correction = Isometry3::identity();
    let mut last_band = params.bands_m.first().copied().unwrap_or(0.01);
    for &band in &params.bands_m {
        last_band = band;
        let rows = rows(
            &points,
            urdf_camera_in_base * correction,
            robot,
            table_z,
            band,
            params,
        );
        let (h, g) = normal_equations(&rows, params.huber_m);
        let Some(step) = h.cholesky().map(|c| c.solve(&g)) else {
            break;
        };
        correction *= exp(&-step);
    }

    let final_rows = rows(
        &points,
        urdf_camera_in_base * correction,
        robot,
        table_z,
        last_band,
        params,
    );
    let table_points = final_rows.iter().filter(|r| !r.robot).count();
    let robot_points = final_rows.len() - table_points;
    if table_points < params.min_table_points {
        return Err(RegistrationError::TooFewTablePoints {
            got: table_points,
            need: params.min_table_points,
        });
    }
    if robot_points < params.min_robot_points {
        return Err(RegistrationError::TooFewRobotPoints {
            got: robot_points,
            need: params.min_robot_points,
        });
    }

    let (translation, rotation) = (
        correction.translation.vector.norm(),
        correction.rotation.angle(),
    );
    if translation > params.max_translation_m || rotation > params.max_rotation_rad {
        return Err(RegistrationError::TooFar {
            translation_mm: translation * 1e3,
            rotation_deg: rotation.to_degrees(),
            limit_mm: params.max_translation_m * 1e3,
            limit_deg: params.max_rotation_rad.to_degrees(),
        });
    }

    let (std_translation_m, std_rotation_rad) = standard_errors(&final_rows);
    if !(std_translation_m <= params.max_std_translation_m
        && std_rotation_rad <= params.max_std_rotation_rad)
    {
        return Err(RegistrationError::Undetermined {
            std_translation_mm: std_translation_m * 1e3,
            std_rotation_deg: std_rotation_rad.to_degrees(),
            limit_mm: params.max_std_translation_m * 1e3,
            limit_deg: params.max_std_rotation_rad.to_degrees(),
        });
    }

    // The same points' distances with the URDF's pose, for the log.
    let before = rms(&rows(
        &points,
        *urdf_camera_in_base,
        robot,
        table_z,
        last_band,
        params,
    ));
    Ok(Registration {
        camera_in_base: urdf_camera_in_base * correction,
        correction,
        table_points,
        robot_points,
        rms_before_m: before,
        rms_after_m: rms(&final_rows),
        std_translation_m,
        std_rotation_rad,
    })
}

/// The residual rows of the points within `band` of the table or the robot, with the camera at
/// `camera_in_base`.
fn rows(
    points: &[Point3<f64>],
    camera_in_base: Isometry3<f64>,
    robot: &[PlacedShape],
    table_z: f64,
    band: f64,
    params: &RegistrationParams,
) -> Vec<Row> {
    let rot = camera_in_base.rotation;
    let row = |pc: &Point3<f64>, r: f64, normal_base: Vector3<f64>, robot: bool| {
        // d(n . p_base)/d(v, w) for p_base = T * exp(v, w) * pc: (m, pc x m), m the normal in
        // the camera frame.
        let m = rot.inverse_transform_vector(&normal_base);
        let c = pc.coords.cross(&m);
        Row {
            r,
            j: Vector6::new(m.x, m.y, m.z, c.x, c.y, c.z),
            robot,
        }
    };
    points
        .iter()
        .filter_map(|pc| {
            let pb = camera_in_base * pc;
            let near = nearest(robot, &pb);
            let robot_d = near.map_or(f64::INFINITY, |(_, d)| d);
            let height = pb.z - table_z;
            if height > params.robot_min_height_m && robot_d.abs() < band {
                let (shape, d) = near?;
                let n = shape.normal(&pb)?;
                Some(row(pc, d, n, true))
            } else if height.abs() < band && robot_d > params.table_clearance_m {
                Some(row(pc, height, Vector3::z(), false))
            } else {
                None
            }
        })
        .collect()
}

/// Huber-weighted normal equations `H x = g` of the rows.
fn normal_equations(rows: &[Row], huber: f64) -> (Matrix6<f64>, Vector6<f64>) {
    let mut h = Matrix6::zeros();
    let mut g = Vector6::zeros();
    for row in rows {
        let w = if row.r.abs() <= huber {
            1.0
        } else {
            huber / row.r.abs()
        };
        h += w * row.j * row.j.transpose();
        g += w * row.r * row.j;
    }
    (h, g)
}

/// The motion of a twist (v, w) in the camera frame.
fn exp(twist: &Vector6<f64>) -> Isometry3<f64> {
    let v = Vector3::new(twist[0], twist[1], twist[2]);
    let w = Vector3::new(twist[3], twist[4], twist[5]);
    Isometry3::from_parts(Translation3::from(v), UnitQuaternion::from_scaled_axis(w))
}

fn rms(rows: &[Row]) -> RobotAndTable {
    let of = |robot: bool| {
        let (n, s) = rows
            .iter()
            .filter(|r| r.robot == robot)
            .fold((0usize, 0.0), |(n, s), r| (n + 1, s + r.r * r.r));
        if n == 0 {
            f64::NAN
        } else {
            (s / n as f64).sqrt()
        }
    };
    RobotAndTable {
        robot: of(true),
        table: of(false),
    }
}

/// Standard errors of the estimate along its worst-determined translation and rotation
/// directions: sigma^2 H^-1 with sigma the robust spread (1.4826 MAD) of the residuals.
/// Infinite where `H` is singular.
fn standard_errors(rows: &[Row]) -> (f64, f64) {
    let mut abs: Vec<f64> = rows.iter().map(|r| r.r.abs()).collect();
    if abs.len() < 7 {
        return (f64::INFINITY, f64::INFINITY);
    }
    let mid = abs.len() / 2;
    abs.select_nth_unstable_by(mid, f64::total_cmp);
    let sigma = 1.4826 * abs[mid];
    let h: Matrix6<f64> = rows.iter().map(|r| r.j * r.j.transpose()).sum();
    let eig = SymmetricEigen::new(h);
    if eig.eigenvalues.min() <= 1e-12 * eig.eigenvalues.max().max(1e-300) {
        return (f64::INFINITY, f64::INFINITY);
    }
    let Some(cov) = h.try_inverse() else {
        return (f64::INFINITY, f64::INFINITY);
    };
    let cov = cov * sigma * sigma;
    let worst =
        |m: nalgebra::Matrix3<f64>| SymmetricEigen::new(m).eigenvalues.max().max(0.0).sqrt();
    (
        worst(cov.fixed_view::<3, 3>(0, 0).into_owned()),
        worst(cov.fixed_view::<3, 3>(3, 3).into_owned()),
    )
}
