//! Proposals on sim-rendered scenes against the renderer's per-pixel object labels.

use affgrasp_core::depth_filter::DepthProfile;
use affgrasp_fixtures::{iou, Fixture};
use detector::proposals::{propose, ProposalError, ProposalParams, RansacParams, SupportPlane};

fn check_scene(name: &str, expected_objects: usize, params: &ProposalParams) {
    let fx = Fixture::load(name);
    let robot = fx.robot_mask();
    let props = propose(
        &fx.depth,
        &fx.camera,
        &fx.camera_in_base,
        Some(&robot),
        params,
    )
    .unwrap();
    let instances = fx.instances();
    assert_eq!(instances.len(), expected_objects);
    let (w, h) = (fx.camera.width, fx.camera.height);
    let masks: Vec<Vec<bool>> = props.iter().map(|p| p.full_mask(w, h)).collect();
    let mut used = vec![false; props.len()];
    for inst in &instances {
        let truth = fx.instance_mask(inst);
        let (best, score) = masks
            .iter()
            .enumerate()
            .map(|(i, m)| (i, iou(m, &truth)))
            .fold((usize::MAX, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        println!("{name}: {inst}: IoU {score:.3} (proposal {best})");
        assert!(score >= 0.7, "{name}: {inst} best IoU {score:.3}");
        assert!(!used[best], "{name}: two objects share proposal {best}");
        used[best] = true;
    }
    assert_eq!(props.len(), expected_objects, "{name}: extra proposals");
    // none is the table: every proposal is mostly object pixels
    let table = fx.mask_of(&fx.label_ids(|l| l["kind"] == "table"));
    for (p, m) in props.iter().zip(&masks) {
        let on_table = m.iter().zip(&table).filter(|(a, b)| **a && **b).count();
        assert!(
            on_table * 10 < p.pixel_count,
            "{name}: proposal {:?} is table",
            p.bbox
        );
        assert!(p.max_height > 0.0 && p.obb.half_extents.iter().all(|e| *e > 0.0));
    }
}

/// The proposals of a fixture's frame, the robot left out.
fn proposals(fx: &Fixture, params: &ProposalParams) -> Vec<detector::proposals::Proposal> {
    propose(
        &fx.depth,
        &fx.camera,
        &fx.camera_in_base,
        Some(&fx.robot_mask()),
        params,
    )
    .unwrap()
}

#[test]
fn knife_cake_has_four_objects() {
    check_scene("knife_cake", 4, &ProposalParams::default());
}

#[test]
fn clutter_has_seven_objects() {
    check_scene("clutter", 7, &ProposalParams::default());
}

#[test]
fn ransac_plane_gives_the_same_objects() {
    let params = ProposalParams {
        plane: SupportPlane::Fit(RansacParams::default()),
        ..Default::default()
    };
    check_scene("knife_cake", 4, &params);
    check_scene("clutter", 7, &params);
}

/// The frames as `camera_model:=rgbd` delivers them (tests/data/frames, `--camera rgbd`): the
/// RGB-D sensor model's noise and holes, and the camera 3 mm and 0.3 degrees off the pose the URDF
/// gives. Set for such depth (a fitted table plane, a median over 5 x 5 pixels, pieces up to
/// 6 px apart merged), the proposals find each object once and nothing else.
#[test]
fn a_real_cameras_frames_give_the_same_objects() {
    let params = ProposalParams::for_depth(DepthProfile::Rgbd);
    check_scene("knife_cake_rgbd", 4, &params);
    check_scene("clutter_rgbd", 7, &params);
    check_scene("spatula_pancake_rgbd", 3, &params);
    // the cup's rim, split by the holes along it, is one object (the 4 objects, and a bean that
    // shows over the rim: no proposal of its own)
    let fx = Fixture::load("cup_beans_bowl_rgbd");
    let props = proposals(&fx, &params);
    assert_eq!(props.len(), 4);
    let (w, h) = (fx.camera.width, fx.camera.height);
    for inst in ["cup_1", "bowl_1", "knife_1", "block_1"] {
        let truth = fx.instance_mask(inst);
        let best = props
            .iter()
            .map(|p| iou(&p.full_mask(w, h), &truth))
            .fold(0.0, f64::max);
        assert!(
            best >= 0.7,
            "cup_beans_bowl_rgbd: {inst} best IoU {best:.3}"
        );
    }
}

/// Why the node smooths and fits: on the same frames, the noise alone starts objects of its own,
/// and the table the URDF gives is millimetres off the one the camera sees.
#[test]
fn a_real_cameras_frames_need_the_smoothing_and_the_fitted_plane() {
    let count = |name: &str, params: &ProposalParams| {
        let fx = Fixture::load(name);
        let robot = fx.robot_mask();
        propose(
            &fx.depth,
            &fx.camera,
            &fx.camera_in_base,
            Some(&robot),
            params,
        )
        .unwrap()
        .len()
    };
    let unsmoothed = ProposalParams {
        plane: SupportPlane::Fit(RansacParams::default()),
        ..Default::default()
    };
    let n = count("knife_cake_rgbd", &unsmoothed);
    assert!(n >= 8, "{n} proposals for 4 objects without smoothing");
    let unfitted = ProposalParams::default();
    let fx = Fixture::load("spatula_pancake_rgbd");
    let props = proposals(&fx, &unfitted);
    let table = fx.mask_of(&fx.label_ids(|l| l["kind"] == "table"));
    let (w, h) = (fx.camera.width, fx.camera.height);
    let most_table = props
        .iter()
        .map(|p| {
            let m = p.full_mask(w, h);
            m.iter().zip(&table).filter(|(a, b)| **a && **b).count() as f64 / p.pixel_count as f64
        })
        .fold(0.0, f64::max);
    assert!(
        most_table > 0.5,
        "with the URDF's table a proposal is table: {most_table:.2}"
    );
}

#[test]
fn proposals_are_deterministic() {
    let fx = Fixture::load("clutter");
    let params = ProposalParams {
        plane: SupportPlane::Fit(RansacParams::default()),
        ..Default::default()
    };
    let a = propose(&fx.depth, &fx.camera, &fx.camera_in_base, None, &params).unwrap();
    let b = propose(&fx.depth, &fx.camera, &fx.camera_in_base, None, &params).unwrap();
    assert_eq!(a, b);
}

#[test]
fn empty_table_gives_none() {
    let fx = Fixture::load("empty");
    let robot = fx.robot_mask();
    for plane in [
        SupportPlane::Known(detector::proposals::Plane::table()),
        SupportPlane::Fit(RansacParams::default()),
    ] {
        let params = ProposalParams {
            plane,
            ..Default::default()
        };
        let props = propose(
            &fx.depth,
            &fx.camera,
            &fx.camera_in_base,
            Some(&robot),
            &params,
        )
        .unwrap();
        assert!(props.is_empty(), "{props:?}");
    }
}

#[test]
fn all_zero_depth_is_an_error() {
    let fx = Fixture::load("empty");
    let zero = vec![0.0f32; fx.depth.len()];
    let err = propose(
        &zero,
        &fx.camera,
        &fx.camera_in_base,
        None,
        &ProposalParams::default(),
    );
    assert_eq!(err, Err(ProposalError::NoDepth));
    assert!(err.unwrap_err().to_string().contains("no valid reading"));
}

#[test]
fn without_a_robot_mask_the_arm_is_the_only_extra_proposal() {
    let fx = Fixture::load("knife_cake");
    let props = propose(
        &fx.depth,
        &fx.camera,
        &fx.camera_in_base,
        None,
        &ProposalParams::default(),
    )
    .unwrap();
    let robot = fx.robot_mask();
    let robotic: Vec<_> = props
        .iter()
        .filter(|p| {
            let m = p.full_mask(fx.camera.width, fx.camera.height);
            m.iter().zip(&robot).filter(|(a, b)| **a && **b).count() * 2 > p.pixel_count
        })
        .collect();
    println!("{} proposals, {} on the robot", props.len(), robotic.len());
    assert!(props.len() - robotic.len() == 4);
}
