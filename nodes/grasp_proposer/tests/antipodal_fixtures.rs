//! Grasps on sim-rendered scenes, checked against the renderer's ground-truth geometry.

use affgrasp_core::depth_filter::DepthProfile;
use affgrasp_core::robot::RobotModel;
use affgrasp_fixtures::Fixture;
use grasp_proposer::antipodal::{
    propose_grasps, Grasp, GraspError, GraspInput, GraspParams, GripperGeometry, TcpBox,
};
use nalgebra::{Matrix3, Point3, Vector3};

fn gripper() -> GripperGeometry {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/affgrasp_arm.urdf");
    GripperGeometry::from_robot(&RobotModel::from_file(path).unwrap()).unwrap()
}

/// A ground-truth geom: centre, rotation (geom frame in base_link), half extents of its bounding box.
struct GeomBox {
    instance: String,
    part: String,
    center: Point3<f64>,
    rot: Matrix3<f64>,
    half: Vector3<f64>,
}

fn geoms(fx: &Fixture) -> Vec<GeomBox> {
    fx.meta["geoms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| {
            let v = |k: &str| -> Vec<f64> { serde_json::from_value(g[k].clone()).unwrap() };
            let (s, p, r) = (v("size"), v("pos"), v("rot"));
            // MuJoCo geom types: 2 sphere, 3 capsule, 4 ellipsoid, 5 cylinder, 6 box
            let half = match g["type"].as_i64().unwrap() {
                2 => Vector3::repeat(s[0]),
                3 => Vector3::new(s[0], s[0], s[1] + s[0]),
                5 => Vector3::new(s[0], s[0], s[1]),
                _ => Vector3::new(s[0], s[1], s[2]),
            };
            GeomBox {
                instance: g["instance"].as_str().unwrap().into(),
                part: g["part"].as_str().unwrap().into(),
                center: Point3::new(p[0], p[1], p[2]),
                rot: Matrix3::from_row_slice(&r),
                half,
            }
        })
        .collect()
}

fn in_geom(g: &GeomBox, p: &Point3<f64>, tol: f64) -> bool {
    let q = g.rot.transpose() * (p - g.center);
    (0..3).all(|i| q[i].abs() <= g.half[i] + tol)
}

fn in_tcp_box(grasp: &Grasp, b: &TcpBox, p: &Point3<f64>) -> bool {
    let q = grasp.pose.inverse_transform_point(p).coords - b.center;
    (0..3).all(|i| q[i].abs() <= b.half[i])
}

fn check(scene: &str, instance: &str) {
    let fx = Fixture::load(scene);
    let g = gripper();
    let part = fx.part_mask(instance, "grasp");
    let objects = fx.mask_of(&fx.label_ids(|l| l["kind"] == "object"));
    let input = GraspInput {
        depth: &fx.depth,
        camera: &fx.camera,
        camera_in_base: &fx.camera_in_base,
        part_mask: &part,
        scene_mask: Some(&objects),
        own_mask: None,
    };
    let params = GraspParams::default();
    let set = propose_grasps(&input, &g, &params).unwrap();
    println!(
        "{scene}/{instance}: {} grasps of {} candidates, rejected {:?}",
        set.grasps.len(),
        set.candidates,
        set.rejections
    );
    let best = set.grasps.first().expect("a grasp");
    let t = best.pose.translation.vector;
    let r = best.pose.rotation.to_rotation_matrix();
    println!(
        "best: tcp {:.3?} approach {:.2?} closing {:.2?} width {:.3} score {:.3} {:?}",
        t.as_slice(),
        r.matrix().column(2).as_slice(),
        r.matrix().column(1).as_slice(),
        best.width,
        best.score,
        best.terms
    );
    for w in set.grasps.windows(2) {
        assert!(w[0].score >= w[1].score);
    }
    assert!(set.grasps.iter().all(|g| (0.0..=1.0).contains(&g.score)));
    assert!(best.width > 0.0 && best.width <= 0.09 && best.opening <= g.max_opening + 1e-9);
    // the tcp lies within the handle
    let gt = geoms(&fx);
    let tcp = Point3::from(t);
    let handle: Vec<&GeomBox> = gt
        .iter()
        .filter(|b| b.instance == instance && b.part == "grasp")
        .collect();
    assert!(
        handle.iter().any(|b| in_geom(b, &tcp, 0.003)),
        "tcp {tcp:?} is not within the handle"
    );
    // the contacts are on the handle
    for c in &best.contacts {
        assert!(
            handle.iter().any(|b| in_geom(b, c, 0.004)),
            "contact {c:?} off the handle"
        );
    }
    // the fingers and palm at the pre-grasp opening hold no point of another object (sampled
    // densely through each other geom's bounding box) and stay above the table
    let yc = 0.0;
    let fingers = g.fingers(best.opening, yc);
    for b in gt.iter().filter(|b| b.instance != instance) {
        let n = 8;
        for i in 0..=n {
            for j in 0..=n {
                for k in 0..=n {
                    let f = |a: usize| 2.0 * a as f64 / n as f64 - 1.0;
                    let q = Vector3::new(f(i) * b.half.x, f(j) * b.half.y, f(k) * b.half.z);
                    let p = b.center + b.rot * q;
                    for fb in fingers.iter().chain(std::iter::once(&g.palm)) {
                        assert!(
                            !in_tcp_box(best, fb, &p),
                            "gripper hits {} at {p:?}",
                            b.instance
                        );
                    }
                }
            }
        }
    }
    for fb in &fingers {
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    let c = fb.center + fb.half.component_mul(&Vector3::new(sx, sy, sz));
                    let p = best.pose * Point3::from(c);
                    assert!(p.z >= 0.002 - 1e-9, "finger corner below 2 mm: {p:?}");
                }
            }
        }
    }
    // deterministic for a seed
    assert_eq!(propose_grasps(&input, &g, &params).unwrap(), set);
}

#[test]
fn knife_handle_grasp() {
    check("knife_cake", "knife_1");
}

#[test]
fn hammer_handle_grasp() {
    check("hammer_nail", "hammer_1");
}

#[test]
fn whole_cloud_above_the_table_as_scene() {
    let fx = Fixture::load("knife_cake");
    let part = fx.part_mask("knife_1", "grasp");
    let input = GraspInput {
        depth: &fx.depth,
        camera: &fx.camera,
        camera_in_base: &fx.camera_in_base,
        part_mask: &part,
        scene_mask: None,
        own_mask: None,
    };
    let set = propose_grasps(&input, &gripper(), &GraspParams::default()).unwrap();
    assert!(!set.grasps.is_empty(), "{:?}", set.rejections);
}

#[test]
fn mask_without_depth_gives_a_reason() {
    let fx = Fixture::load("knife_cake");
    let part = fx.part_mask("knife_1", "grasp");
    let mut depth = fx.depth.clone();
    for (d, m) in depth.iter_mut().zip(&part) {
        if *m {
            *d = 0.0;
        }
    }
    let input = GraspInput {
        depth: &depth,
        camera: &fx.camera,
        camera_in_base: &fx.camera_in_base,
        part_mask: &part,
        scene_mask: None,
        own_mask: None,
    };
    let err = propose_grasps(&input, &gripper(), &GraspParams::default()).unwrap_err();
    let pixels = part.iter().filter(|m| **m).count();
    assert_eq!(err, GraspError::NoDepthInPart { pixels });
    assert!(err.to_string().contains("has depth"));
    let empty = vec![false; part.len()];
    let input = GraspInput {
        part_mask: &empty,
        ..input
    };
    assert_eq!(
        propose_grasps(&input, &gripper(), &GraspParams::default()).unwrap_err(),
        GraspError::EmptyPart
    );
}

/// The best grasp of the spatula's handle on the frame the cell's launch files deliver with
/// `camera_model: rgbd` (the sensor's noise and holes, the camera 3 mm and 0.3 degrees off the
/// URDF's pose), its scene everything in view but the spatula, as the node asks: the grasp, and
/// the lowest of its fingers' corners (m, base frame).
fn spatula_grasp_on_rgbd_frame(params: &GraspParams) -> (Grasp, f64, Option<f64>) {
    let fx = Fixture::load("spatula_pancake_rgbd");
    let g = gripper();
    let part = fx.part_mask("spatula_1", "grasp");
    let spatula = fx.instance_mask("spatula_1");
    let scene: Vec<bool> = spatula.iter().map(|m| !m).collect();
    let own: Vec<bool> = spatula.iter().zip(&part).map(|(s, p)| *s && !p).collect();
    let input = GraspInput {
        depth: &fx.depth,
        camera: &fx.camera,
        camera_in_base: &fx.camera_in_base,
        part_mask: &part,
        scene_mask: Some(&scene),
        own_mask: Some(&own),
    };
    let set = propose_grasps(&input, &g, params).unwrap();
    let best = set.grasps.first().expect("a grasp").clone();
    let lowest = g
        .fingers(best.opening, 0.0)
        .iter()
        .flat_map(|f| {
            let best = &best;
            [-1.0, 1.0].into_iter().flat_map(move |sx| {
                [-1.0, 1.0].into_iter().flat_map(move |sy| {
                    [-1.0, 1.0].into_iter().map(move |sz| {
                        let c = f.center + f.half.component_mul(&Vector3::new(sx, sy, sz));
                        (best.pose * Point3::from(c)).z
                    })
                })
            })
        })
        .fold(f64::INFINITY, f64::min);
    (best, lowest, set.seen_table_offset)
}

#[test]
fn on_a_real_cameras_frame_the_fingers_go_down_the_handle_to_the_table() {
    // the handle stands 25 mm high on the table
    let rgbd = GraspParams::for_depth(DepthProfile::Rgbd);
    let (best, lowest, seen) = spatula_grasp_on_rgbd_frame(&rgbd);
    let seen = seen.expect("the table seen around the handle");
    assert!(seen.abs() < 0.005, "the table seen {seen} m off");
    assert!(
        (0.002 - 1e-9..0.004).contains(&lowest),
        "the fingers' lowest corner {lowest:.4} m over the table (tcp {:.4})",
        best.pose.translation.z
    );
    // set for exact depth, the noise and the calibration's offset stop the fingers higher up:
    // table readings 1 mm over the table are obstacles
    let (_, lowest, _) = spatula_grasp_on_rgbd_frame(&GraspParams::default());
    assert!(lowest > 0.005, "{lowest}");
}
