//! A neighbour that reaches into the grasped object's box (tests/data/frames/knife_cake with a 6 cm
//! block pasted into the depth image 3 mm beside the knife's handle): `answer` treats it as
//! another object, so no grasp closes on the handle and the block together; without the block,
//! the handle is grasped there.

use affgrasp_core::robot::RobotModel;
use affgrasp_fixtures::Fixture;
use affgrasp_wire::affgrasp::{AffordanceSegmentation, GraspCandidateArray, ProposeGraspsRequest};
use affgrasp_wire::standard::{CameraInfo, Image, RegionOfInterest};
use grasp_proposer::answer::{answer, GraspArea};
use grasp_proposer::antipodal::{GraspParams, GripperGeometry};
use nalgebra::{Point3, Vector3};

/// The block's centre on the table: 1.9 cm beside the handle's middle, across it (the handle is
/// 2.2 cm wide: a 3 mm gap, then the 1 cm block).
fn block_centre() -> Point3<f64> {
    let yaw = 0.3f64;
    Point3::new(0.3627 - 0.019 * yaw.sin(), 0.1123 + 0.019 * yaw.cos(), 0.0)
}
const BLOCK_HALF: f64 = 0.005;
const BLOCK_HEIGHT: f64 = 0.06;

fn propose(with_block: bool) -> Result<GraspCandidateArray, String> {
    let fx = Fixture::load("knife_cake");
    let (w, h) = (fx.camera.width, fx.camera.height);
    let cam = &fx.camera;
    let mut depth = fx.depth.clone();
    let (rot, c) = (
        fx.camera_in_base.rotation,
        fx.camera_in_base.translation.vector,
    );
    let b = block_centre();
    let mut block_px = Vec::new();
    for v in 0..h {
        for u in 0..w {
            let d = rot
                * Vector3::new(
                    (f64::from(u) - cam.cx) / cam.fx,
                    (f64::from(v) - cam.cy) / cam.fy,
                    1.0,
                );
            let s = (BLOCK_HEIGHT - c.z) / d.z; // the ray meets the block's top plane
            let p = c + d * s;
            if (p.x - b.x).abs() < BLOCK_HALF && (p.y - b.y).abs() < BLOCK_HALF {
                block_px.push((u, v));
                if with_block {
                    depth[(v * w + u) as usize] = s as f32;
                }
            }
        }
    }
    assert!(block_px.len() > 10, "{}", block_px.len());
    // the box: the handle's pixels and the block's
    let ids = fx.label_ids(|l| l["instance"] == "knife_1" && l["part"] == "grasp");
    let part = fx.mask_of(&ids);
    let mut pts: Vec<(u32, u32)> = (0..w * h)
        .filter(|i| part[*i as usize])
        .map(|i| (i % w, i / w))
        .collect();
    let handle_px = pts.clone();
    pts.extend(&block_px);
    let (u0, v0) = (
        pts.iter().map(|p| p.0).min().unwrap(),
        pts.iter().map(|p| p.1).min().unwrap(),
    );
    let (u1, v1) = (
        pts.iter().map(|p| p.0).max().unwrap(),
        pts.iter().map(|p| p.1).max().unwrap(),
    );
    let (bw, bh) = (u1 - u0 + 1, v1 - v0 + 1);
    let mut mask = vec![0u8; (bw * bh) as usize];
    for (u, v) in handle_px {
        mask[((v - v0) * bw + u - u0) as usize] = 255;
    }
    let mono = |data: Vec<u8>| Image {
        width: bw,
        height: bh,
        encoding: "mono8".into(),
        step: bw,
        data,
        ..Default::default()
    };
    let req = ProposeGraspsRequest {
        segmentation: AffordanceSegmentation {
            object_id: "knife_1".into(),
            affordance: "cut".into(),
            r#box: RegionOfInterest {
                x_offset: u0,
                y_offset: v0,
                width: bw,
                height: bh,
                do_rectify: false,
            },
            graspable_mask: mono(mask),
            functional_mask: mono(vec![0; (bw * bh) as usize]),
            ..Default::default()
        },
        handover: false,
    };
    let image = Image {
        width: w,
        height: h,
        encoding: "32FC1".into(),
        step: w * 4,
        data: depth.iter().flat_map(|d| d.to_le_bytes()).collect(),
        ..Default::default()
    };
    let info = CameraInfo {
        width: w,
        height: h,
        k: [cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0],
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        ..Default::default()
    };
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/affgrasp_arm.urdf");
    let gripper = GripperGeometry::from_robot(&RobotModel::from_file(urdf).unwrap()).unwrap();
    let params = GraspParams {
        samples: 400,
        ..Default::default()
    };
    answer(
        &req,
        &image,
        &info,
        &fx.camera_in_base,
        "base_link",
        &gripper,
        &params,
        GraspArea::Part,
    )
    .map_err(|e| e.to_string())
}

/// Grasps whose fingers close with the block's centre between their pads (1 cm to each side of
/// the tcp along the handle; a pad that only overlaps the block's edge sees a few of its points,
/// which the proposer tolerates, `max_foreign_points`).
fn enclosing(grasps: &GraspCandidateArray) -> usize {
    let b = block_centre() + Vector3::new(0.0, 0.0, BLOCK_HEIGHT / 2.0);
    grasps
        .grasps
        .iter()
        .filter(|g| {
            let local = g.pose.to_isometry().inverse() * b;
            local.y.abs() < g.width / 2.0 && local.x.abs() < 0.01
        })
        .count()
}

/// Grasps whose fingers are beside the block along the handle (within its length).
fn beside(grasps: &GraspCandidateArray) -> usize {
    let b = block_centre();
    grasps
        .grasps
        .iter()
        .filter(|g| (g.pose.to_isometry().inverse() * b).x.abs() < 0.01 + BLOCK_HALF)
        .count()
}

#[test]
fn a_neighbour_inside_the_box_is_never_between_the_fingers() {
    let free = propose(false).expect("grasps on the bare handle");
    assert!(
        beside(&free) > 0,
        "no grasp of the bare handle where the block will stand"
    );
    match propose(true) {
        Ok(grasps) => assert_eq!(
            enclosing(&grasps),
            0,
            "widths {:?}",
            grasps.grasps.iter().map(|g| g.width).collect::<Vec<_>>()
        ),
        Err(why) => assert!(why.contains("another object between the fingers"), "{why}"),
    }
}
