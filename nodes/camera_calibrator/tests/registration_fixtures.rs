//! The registration on sim frames (tests/data/frames): those through the RGB-D sensor model
//! were rendered with the camera off by `cell_sim.yaml`'s extrinsic error, which the cell is not
//! told; the ideal frames with the camera where the URDF puts it.

use std::path::Path;

use affgrasp_core::robot::RobotModel;
use affgrasp_fixtures::Fixture;
use camera_calibrator::registration::{
    register, Registration, RegistrationError, RegistrationParams,
};
use camera_calibrator::signed_distance::{robot_shapes, PlacedShape};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};

const TABLE_Z: f64 = 0.0;

fn robot() -> RobotModel {
    RobotModel::from_file(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf/affgrasp_arm.urdf"),
    )
    .unwrap()
}

fn shapes(f: &Fixture) -> Vec<PlacedShape> {
    robot_shapes(&robot(), &f.joint_positions())
}

fn registered(name: &str) -> (Fixture, Registration) {
    let f = Fixture::load(name);
    let r = register(
        &f.depth,
        &f.camera,
        &f.camera_in_base,
        &shapes(&f),
        TABLE_Z,
        &RegistrationParams::default(),
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"));
    (f, r)
}

/// `cell_sim.yaml`'s `camera_extrinsic_error` default, [x y z roll pitch yaw], as a motion in
/// the optical frame (the sim bridge's convention: Rz Ry Rx).
fn launch_error() -> Isometry3<f64> {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../launch_configs/cell_sim.yaml"),
    )
    .unwrap();
    let line = text
        .lines()
        .find(|l| {
            l.trim_start()
                .starts_with("camera_extrinsic_error: {default:")
        })
        .unwrap();
    let list = &line[line.find('[').unwrap() + 1..line.find(']').unwrap()];
    let v: Vec<f64> = list.split(',').map(|s| s.trim().parse().unwrap()).collect();
    Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_euler_angles(v[3], v[4], v[5]),
    )
}

/// The largest distance, mm, between where two camera poses put what the camera sees of the
/// workspace (x 0.2-0.7, y -0.35-0.35 m, on the table and 10 cm over it).
fn workspace_disagreement_mm(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    let mut worst: f64 = 0.0;
    for x in [0.2, 0.45, 0.7] {
        for y in [-0.35, 0.0, 0.35] {
            for z in [0.0, 0.1] {
                let p = Point3::new(x, y, z);
                let seen = b.inverse_transform_point(&p); // in the camera b
                worst = worst.max((a * seen - p).norm());
            }
        }
    }
    worst * 1e3
}

#[test]
fn through_a_real_cameras_sensor_the_registration_finds_the_calibration_error() {
    let truth_error = launch_error();
    for name in [
        "knife_cake_rgbd",
        "cup_beans_bowl_rgbd",
        "spatula_pancake_rgbd",
        "clutter_rgbd",
    ] {
        let (f, r) = registered(name);
        let truth = f.camera_in_base * truth_error;
        let before = workspace_disagreement_mm(&f.camera_in_base, &truth);
        let after = workspace_disagreement_mm(&r.camera_in_base, &truth);
        println!(
            "{name}: {} table + {} robot points; RMS robot {:.2} -> {:.2} mm, table {:.2} -> {:.2} mm; \
             workspace off {before:.1} -> {after:.2} mm; std {:.2} mm / {:.3} deg",
            r.table_points, r.robot_points,
            r.rms_before_m.robot * 1e3, r.rms_after_m.robot * 1e3,
            r.rms_before_m.table * 1e3, r.rms_after_m.table * 1e3,
            r.std_translation_m * 1e3, r.std_rotation_rad.to_degrees()
        );
        assert!(
            before > 5.0,
            "{name}: the launch file's error moves the workspace {before:.1} mm"
        );
        assert!(
            after < 1.5,
            "{name}: after registration the workspace is {after:.2} mm off"
        );
        assert!(r.rms_after_m.robot < r.rms_before_m.robot, "{name}");
    }
}

#[test]
fn where_the_camera_is_where_the_urdf_says_the_registration_leaves_it_there() {
    for name in [
        "knife_cake",
        "hammer_nail",
        "empty",
        "knife_cake_tall",
        "knife_cake_clutter",
    ] {
        let (f, r) = registered(name);
        let off = workspace_disagreement_mm(&r.camera_in_base, &f.camera_in_base);
        println!("{name}: correction moves the workspace {off:.2} mm");
        assert!(off < 0.5, "{name}: an exact camera was moved {off:.2} mm");
    }
}

#[test]
fn a_frame_that_cannot_place_the_camera_is_refused_with_the_reason() {
    let f = Fixture::load("knife_cake_rgbd");
    let params = RegistrationParams::default();
    let shapes = shapes(&f);
    let run = |depth: &[f32], shapes: &[PlacedShape], camera_in_base: &Isometry3<f64>| {
        register(depth, &f.camera, camera_in_base, shapes, TABLE_Z, &params)
    };

    let e = run(&f.depth[1..], &shapes, &f.camera_in_base).unwrap_err();
    assert!(matches!(e, RegistrationError::DepthSize { .. }), "{e}");

    let nothing = vec![0.0f32; f.depth.len()];
    let e = run(&nothing, &shapes, &f.camera_in_base).unwrap_err();
    assert!(
        matches!(e, RegistrationError::TooFewTablePoints { got: 0, .. }),
        "{e}"
    );

    // Joint states that put the arm somewhere else: the camera sees no robot where they say.
    let mut q = f.joint_positions();
    q.insert("shoulder_pan_joint".into(), 2.5);
    let elsewhere = robot_shapes(&robot(), &q);
    let e = run(&f.depth, &elsewhere, &f.camera_in_base).unwrap_err();
    assert!(
        matches!(e, RegistrationError::TooFewRobotPoints { .. }),
        "{e}"
    );

    // A URDF whose camera is 15 cm from where it is: no calibration error, refused.
    let wrong = f.camera_in_base * Translation3::new(0.15, 0.0, 0.0);
    let e = run(&f.depth, &shapes, &wrong).unwrap_err();
    assert!(
        matches!(
            e,
            RegistrationError::TooFar { .. } | RegistrationError::TooFewRobotPoints { .. }
        ),
        "{e}"
    );
    println!("{e}");
}
