//! The collision model on sim-rendered depth frames (tests/data/frames): what goes into the height map,
//! and the pick planned around a tall bottle that stands between the arm and the knife.

use nalgebra::{Point3, Vector3};
use primitive_executor::scene::{build, view_points, Scene, TaskScene, TABLE_TOLERANCE};
use primitive_executor::stages::{Planner, Step};
use primitive_executor::trajectory::{check, PlanError};

mod common;
use common::fixture::{depth_view, Fixture, CAMERA_FRAME, SIM_HOME as HOME};
use common::{planner, planner_with, top_grasp};

fn scene_without(p: &Planner, fx: &Fixture, left_out: &[&str]) -> Scene {
    let boxes: Vec<_> = left_out.iter().map(|o| fx.object_box(o)).collect();
    build(
        p,
        &view_points(p, &depth_view(fx), TABLE_TOLERANCE).unwrap(),
        &HOME,
        &boxes,
    )
    .unwrap()
}

/// Grasps across the knife's handle in knife_cake_tall.yaml, from above: every 1.5 cm along it
/// from its middle outward, either way round.
fn knife_grasps() -> Vec<nalgebra::Isometry3<f64>> {
    let (c, yaw) = ((0.3627, 0.1123), 0.3f64);
    let mut out = Vec::new();
    for k in [0.0, -0.015, 0.015, -0.03, 0.03] {
        for turn in [0.0, std::f64::consts::PI] {
            let (x, y) = (c.0 + k * yaw.cos(), c.1 + k * yaw.sin());
            out.push(top_grasp(
                x,
                y,
                0.02,
                yaw + std::f64::consts::FRAC_PI_2 + turn,
            ));
        }
    }
    out
}

#[test]
fn the_fixture_camera_is_where_the_urdf_puts_it() {
    let fx = Fixture::load("knife_cake_tall");
    let urdf = planner()
        .robot
        .fixed_transform("base_link", CAMERA_FRAME)
        .unwrap();
    let d = (urdf.translation.vector - fx.camera_in_base.translation.vector).norm();
    assert!(
        d < 1e-4 && urdf.rotation.angle_to(&fx.camera_in_base.rotation) < 1e-4,
        "{urdf} vs {}",
        fx.camera_in_base
    );
}

#[test]
fn the_map_holds_the_bottle_and_the_cake_and_not_the_knife_or_the_arm() {
    let p = planner();
    let fx = Fixture::load("knife_cake_tall");
    let scene = scene_without(&p, &fx, &["knife_1"]);
    let map = &scene.map;
    let near = |x: f64, y: f64, r: f64| map.highest_in([x - r, y - r], [x + r, y + r]);
    // the bottle (variant 2: 20 cm body, neck to 25.4 cm) at (0.24, 0.07)
    let bottle = near(0.24, 0.07, 0.05).expect("the bottle is in the map");
    assert!((0.22..0.27).contains(&bottle.z), "{bottle}");
    let cake = near(0.50, -0.12, 0.05).expect("the cake is in the map");
    assert!((0.03..0.12).contains(&cake.z), "{cake}");
    // the knife is left out: nothing over the middle of its box
    let (c, size) = fx.object_box("knife_1");
    assert!(size.x > 0.15, "{size}");
    assert_eq!(near(c.x, c.y, 0.03), None);
    // nor is the robot's base in it
    assert_eq!(near(0.0, 0.0, 0.08), None);
    // with the knife in it, its handle is there, a centimetre or two high
    let all = scene_without(&p, &fx, &[]);
    let handle = all
        .map
        .highest_in([0.34, 0.09], [0.38, 0.13])
        .expect("the handle");
    assert!((0.01..0.04).contains(&handle.z), "{handle}");
}

#[test]
fn the_pick_goes_around_the_tall_bottle_and_the_blind_one_would_not() {
    let fx = Fixture::load("knife_cake_tall");
    let blind = planner();
    let seeing = blind.among(Some(scene_without(&blind, &fx, &["knife_1"])));
    let moves = |steps: &[Step]| -> Vec<_> {
        steps
            .iter()
            .filter_map(|s| match s {
                Step::Move { trajectory, .. } => Some(trajectory.clone()),
                _ => None,
            })
            .collect()
    };
    // the plan made without the scene, checked against it, runs into the bottle
    let blind_pick = blind.plan_pick(&HOME, &knife_grasps()[0]).unwrap();
    let mut q = HOME.to_vec();
    let mut hit = None;
    for t in moves(&blind_pick) {
        if let Err(e) = check(&t, &q, &seeing.ik.chain, &seeing.limits) {
            hit.get_or_insert(e);
        }
        q = t.last_positions().unwrap().to_vec();
    }
    let Some(PlanError::HitsScene { top_x, top_y, .. }) = hit else {
        panic!("the blind pick does not come near the bottle: {hit:?}");
    };
    assert!((Point3::new(top_x, top_y, 0.0) - Point3::new(0.24, 0.07, 0.0)).norm() < 0.06);
    // the seeing plan clears it with one of the grasps, every move checked against the scene
    let pick = knife_grasps()
        .iter()
        .find_map(|g| seeing.plan_pick(&HOME, g).ok())
        .expect("no grasp of the handle clears the bottle");
    let mut q = HOME.to_vec();
    for t in moves(&pick) {
        check(&t, &q, &seeing.ik.chain, &seeing.limits).unwrap();
        q = t.last_positions().unwrap().to_vec();
    }
}

/// The labelled pixels of `mask` in the base frame, by the camera pose the cell knows (the
/// URDF's), where the frame has a depth reading.
fn labelled_points(fx: &Fixture, mask: &[bool]) -> Vec<Point3<f64>> {
    let w = fx.camera.width as usize;
    (mask.iter().enumerate())
        .filter(|(k, m)| **m && fx.depth[*k] > 0.0)
        .map(|(k, _)| {
            let (u, v) = ((k % w) as f64, (k / w) as f64);
            fx.camera_in_base * fx.camera.deproject(u, v, f64::from(fx.depth[k]))
        })
        .collect()
}

/// How far the spatula's outline reaches past its blade's middle along the handle-to-blade axis,
/// as the executor fits it (`TaskScene::tool_outline`) and as the labels give it, on the frame
/// the cell's launch files deliver with `camera_model: rgbd` (the sensor's noise and holes, the
/// camera 3 mm and 0.3 degrees off the URDF's pose) and the executor set for it.
fn outline_reach_on_rgbd_frame(profile: &str) -> (f64, f64) {
    let p = planner_with(&[("depth_profile", profile)]);
    let fx = Fixture::load("spatula_pancake_rgbd");
    let blade = labelled_points(&fx, &fx.part_mask("spatula_1", "support"));
    let handle = labelled_points(&fx, &fx.part_mask("spatula_1", "grasp"));
    let mean = |ps: &[Point3<f64>]| {
        Point3::from(ps.iter().map(|p| p.coords).sum::<Vector3<f64>>() / ps.len() as f64)
    };
    let (functional, graspable) = (mean(&blade), mean(&handle));
    let axis =
        Vector3::new(functional.x - graspable.x, functional.y - graspable.y, 0.0).normalize();
    let truth = blade
        .iter()
        .map(|q| (q - functional).dot(&axis))
        .fold(f64::MIN, f64::max);
    let scene = TaskScene::build(
        &p,
        &depth_view(&fx),
        &HOME,
        fx.object_box("spatula_1"),
        fx.object_box("pancake_1"),
    )
    .unwrap();
    let outline = scene.tool_outline.expect("an outline of the spatula");
    (outline.reach_along(&functional, &axis), truth)
}

#[test]
fn the_spatulas_outline_on_a_real_cameras_frame_reaches_as_far_as_its_blade() {
    let (reach, truth) = outline_reach_on_rgbd_frame("rgbd");
    assert!(
        (reach - truth).abs() < 0.004,
        "the outline reaches {:.1} mm past the blade's middle, the blade {:.1} mm",
        reach * 1e3,
        truth * 1e3
    );
}
