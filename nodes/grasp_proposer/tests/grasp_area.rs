//! `GraspArea`: the cell grasps the hammer (tests/data/frames/hammer_nail) by its graspable part
//! only; the `whole_object` baseline samples over both of its parts, and some of its grasps then
//! lie on the head.

use affgrasp_core::robot::RobotModel;
use affgrasp_fixtures::Fixture;
use affgrasp_wire::affgrasp::{AffordanceSegmentation, GraspCandidateArray, ProposeGraspsRequest};
use affgrasp_wire::standard::{Header, Image, RegionOfInterest};
use grasp_proposer::answer::{answer, GraspArea};
use grasp_proposer::antipodal::{GraspParams, GripperGeometry};
use nalgebra::Point3;

/// The mean base-frame point of a mask's pixels with depth.
fn centroid(fx: &Fixture, mask: &[bool]) -> Point3<f64> {
    let w = fx.camera.width as usize;
    let pts: Vec<Point3<f64>> = (0..mask.len())
        .filter(|k| mask[*k] && fx.depth[*k] > 0.0)
        .map(|k| {
            let (u, v) = ((k % w) as f64, (k / w) as f64);
            fx.camera_in_base * fx.camera.deproject(u, v, f64::from(fx.depth[k]))
        })
        .collect();
    assert!(!pts.is_empty());
    Point3::from(pts.iter().map(|p| p.coords).sum::<nalgebra::Vector3<f64>>() / pts.len() as f64)
}

fn propose(fx: &Fixture, area: GraspArea) -> GraspCandidateArray {
    let (w, h) = (fx.camera.width, fx.camera.height);
    let (handle, head) = (
        fx.part_mask("hammer_1", "grasp"),
        fx.part_mask("hammer_1", "pound"),
    );
    let px: Vec<(u32, u32)> = (0..w * h)
        .filter(|k| handle[*k as usize] || head[*k as usize])
        .map(|k| (k % w, k / w))
        .collect();
    let (u0, v0) = (
        px.iter().map(|p| p.0).min().unwrap(),
        px.iter().map(|p| p.1).min().unwrap(),
    );
    let (u1, v1) = (
        px.iter().map(|p| p.0).max().unwrap(),
        px.iter().map(|p| p.1).max().unwrap(),
    );
    let (bw, bh) = (u1 - u0 + 1, v1 - v0 + 1);
    let cut = |m: &[bool]| Image {
        width: bw,
        height: bh,
        encoding: "mono8".into(),
        step: bw,
        data: (0..bw * bh)
            .map(|k| {
                let (u, v) = (u0 + k % bw, v0 + k / bw);
                if m[(v * w + u) as usize] {
                    255
                } else {
                    0
                }
            })
            .collect(),
        ..Default::default()
    };
    let req = ProposeGraspsRequest {
        segmentation: AffordanceSegmentation {
            object_id: "hammer_1".into(),
            affordance: "pound".into(),
            r#box: RegionOfInterest {
                x_offset: u0,
                y_offset: v0,
                width: bw,
                height: bh,
                do_rectify: false,
            },
            graspable_mask: cut(&handle),
            functional_mask: cut(&head),
            ..Default::default()
        },
        handover: false,
    };
    let depth = fx.depth_image(&Header::default());
    let info = fx.camera_info(&Header::default());
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/affgrasp_arm.urdf");
    let gripper = GripperGeometry::from_robot(&RobotModel::from_file(urdf).unwrap()).unwrap();
    answer(
        &req,
        &depth,
        &info,
        &fx.camera_in_base,
        "base_link",
        &gripper,
        &GraspParams::default(),
        area,
    )
    .expect("grasps of the hammer")
}

/// How many grasps have their tcp, seen from above, nearer the head's centre than the handle's.
fn on_the_head(fx: &Fixture, grasps: &GraspCandidateArray) -> usize {
    let flat = |p: Point3<f64>| nalgebra::Vector2::new(p.x, p.y);
    let handle = flat(centroid(fx, &fx.part_mask("hammer_1", "grasp")));
    let head = flat(centroid(fx, &fx.part_mask("hammer_1", "pound")));
    grasps
        .grasps
        .iter()
        .filter(|g| {
            let p = flat(g.pose.to_isometry().translation.vector.into());
            (p - head).norm() < (p - handle).norm()
        })
        .count()
}

#[test]
fn the_cell_grasps_the_handle_and_the_whole_object_baseline_the_head_too() {
    let fx = Fixture::load("hammer_nail");
    let cell = propose(&fx, GraspArea::Part);
    assert_eq!(on_the_head(&fx, &cell), 0, "{} grasps", cell.grasps.len());
    assert!(cell.grasps.iter().all(|g| g.part == "grasp"));
    let whole = propose(&fx, GraspArea::WholeObject);
    let n = on_the_head(&fx, &whole);
    assert!(
        n > 0,
        "none of {} whole-object grasps on the head",
        whole.grasps.len()
    );
    assert!(whole.grasps.iter().all(|g| g.part == "object"));
}
