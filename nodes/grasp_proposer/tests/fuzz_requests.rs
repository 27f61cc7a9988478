//! Property tests (proptest) on the grasp proposer's request handler (`answer`, what the node
//! runs for every ProposeGrasps request) with a real sim frame (tests/data/frames/knife_cake) and the
//! knife's handle as the part, then random boxes (any u32, past the image, overflowing sums),
//! masks of the wrong size, encoding or length, camera info with NaN, zero or mismatched
//! intrinsics, and depth images of the wrong size or encoding. Every request gets grasps or a
//! clear error; none panics; every grasp is finite and fits the gripper (cases per target:
//! `affgrasp_fuzz`).

use affgrasp_core::robot::RobotModel;
use affgrasp_fixtures::Fixture;
use affgrasp_fuzz::fuzz;
use affgrasp_fuzz::proptest::prelude::*;
use affgrasp_wire::affgrasp::{AffordanceSegmentation, ProposeGraspsRequest};
use affgrasp_wire::standard::{CameraInfo, Header, Image, RegionOfInterest};
use grasp_proposer::answer::{answer, GraspArea};
use grasp_proposer::antipodal::{GraspParams, GripperGeometry};

struct Base {
    fx: Fixture,
    request: ProposeGraspsRequest,
    depth: Image,
    info: CameraInfo,
}

fn base() -> Base {
    let fx = Fixture::load("knife_cake");
    let (w, h) = (fx.camera.width, fx.camera.height);
    let ids = fx.label_ids(|l| l["instance"] == "knife_1" && l["part"] == "grasp");
    let part = fx.mask_of(&ids);
    let (mut u0, mut v0, mut u1, mut v1) = (w, h, 0, 0);
    for (i, _) in part.iter().enumerate().filter(|(_, m)| **m) {
        let (u, v) = (i as u32 % w, i as u32 / w);
        (u0, v0, u1, v1) = (u0.min(u), v0.min(v), u1.max(u), v1.max(v));
    }
    let (bw, bh) = (u1 - u0 + 1, v1 - v0 + 1);
    let mut mask = vec![0u8; (bw * bh) as usize];
    for v in 0..bh {
        for u in 0..bw {
            if part[((v0 + v) * w + u0 + u) as usize] {
                mask[(v * bw + u) as usize] = 255;
            }
        }
    }
    let mono = |width: u32, height: u32, data: Vec<u8>| Image {
        width,
        height,
        encoding: "mono8".into(),
        step: width,
        data,
        ..Default::default()
    };
    let request = ProposeGraspsRequest {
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
            graspable_mask: mono(bw, bh, mask.clone()),
            functional_mask: mono(bw, bh, mask),
            ..Default::default()
        },
        handover: false,
    };
    let depth = fx.depth_image(&Header::default());
    let info = fx.camera_info(&Header::default());
    Base {
        fx,
        request,
        depth,
        info,
    }
}

#[derive(Debug, Clone)]
enum Damage {
    Box(u32, u32, u32, u32),
    BoxShift(i64, i64, i64, i64),
    MaskSize(u32, u32),
    MaskEncoding(&'static str),
    MaskTruncated(usize),
    MaskStep(u32),
    Intrinsic(usize, f64),
    InfoSize(u32, u32),
    DepthSize(u32, u32),
    DepthEncoding(&'static str),
    DepthTruncated(usize),
    Handover,
}

fn damage() -> impl Strategy<Value = Damage> {
    let any_u32 = prop_oneof![
        any::<u32>(),
        Just(u32::MAX),
        Just(u32::MAX - 1),
        Just(0u32),
        0u32..700
    ];
    let shift = || -50i64..50;
    let number = prop::sample::select(vec![f64::NAN, f64::INFINITY, 0.0, -1.0, 1e12, 1e-12]);
    prop_oneof![
        (
            any_u32.clone(),
            any_u32.clone(),
            any_u32.clone(),
            any_u32.clone()
        )
            .prop_map(|(a, b, c, d)| Damage::Box(a, b, c, d)),
        (shift(), shift(), shift(), shift()).prop_map(|(a, b, c, d)| Damage::BoxShift(a, b, c, d)),
        (0u32..200, 0u32..200).prop_map(|(w, h)| Damage::MaskSize(w, h)),
        prop::sample::select(vec!["mono16", "rgb8", "", "32FC1", "8UC1"])
            .prop_map(Damage::MaskEncoding),
        any::<usize>().prop_map(Damage::MaskTruncated),
        any_u32.clone().prop_map(Damage::MaskStep),
        (0usize..9, number).prop_map(|(i, v)| Damage::Intrinsic(i, v)),
        (any_u32.clone(), any_u32.clone()).prop_map(|(w, h)| Damage::InfoSize(w, h)),
        (0u32..1000, 0u32..1000).prop_map(|(w, h)| Damage::DepthSize(w, h)),
        prop::sample::select(vec!["16UC1", "mono16", "rgb8", "", "64FC1"])
            .prop_map(Damage::DepthEncoding),
        any::<usize>().prop_map(Damage::DepthTruncated),
        Just(Damage::Handover),
    ]
}

fn apply(b: &Base, damages: &[Damage]) -> (ProposeGraspsRequest, Image, CameraInfo) {
    let (mut req, mut depth, mut info) = (b.request.clone(), b.depth.clone(), b.info.clone());
    for d in damages {
        let seg = &mut req.segmentation;
        let bx = &mut seg.r#box;
        let shifted = |v: u32, by: i64| (i64::from(v) + by).clamp(0, i64::from(u32::MAX)) as u32;
        match *d {
            Damage::Box(x, y, w, h) => {
                (bx.x_offset, bx.y_offset, bx.width, bx.height) = (x, y, w, h)
            }
            Damage::BoxShift(x, y, w, h) => {
                bx.x_offset = shifted(bx.x_offset, x);
                bx.y_offset = shifted(bx.y_offset, y);
                bx.width = shifted(bx.width, w);
                bx.height = shifted(bx.height, h);
            }
            Damage::MaskSize(w, h) => {
                seg.graspable_mask.width = w;
                seg.graspable_mask.height = h;
            }
            Damage::MaskEncoding(e) => seg.graspable_mask.encoding = e.into(),
            Damage::MaskTruncated(n) => {
                let len = seg.graspable_mask.data.len();
                seg.graspable_mask.data.truncate(n % (len + 1));
            }
            Damage::MaskStep(s) => seg.graspable_mask.step = s,
            Damage::Intrinsic(i, v) => info.k[i] = v,
            Damage::InfoSize(w, h) => (info.width, info.height) = (w, h),
            Damage::DepthSize(w, h) => (depth.width, depth.height) = (w, h),
            Damage::DepthEncoding(e) => depth.encoding = e.into(),
            Damage::DepthTruncated(n) => {
                let len = depth.data.len();
                depth.data.truncate(n % (len + 1));
            }
            Damage::Handover => req.handover = !req.handover,
        }
    }
    (req, depth, info)
}

#[test]
fn fuzz_propose_grasps_requests_with_damaged_boxes_masks_and_images() {
    let b = base();
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/affgrasp_arm.urdf");
    let gripper = GripperGeometry::from_robot(&RobotModel::from_file(urdf).unwrap()).unwrap();
    let params = GraspParams::default();
    // the undamaged request has grasps: the damaged ones start from a working request
    let propose = |damages: &[Damage]| {
        let (req, depth, info) = apply(&b, damages);
        answer(
            &req,
            &depth,
            &info,
            &b.fx.camera_in_base,
            "base_link",
            &gripper,
            &params,
            GraspArea::Part,
        )
        .map_err(|e| e.to_string())
    };
    assert!(propose(&[]).is_ok_and(|a| !a.grasps.is_empty()));
    let strategy = prop::collection::vec(damage(), 0..3);
    fuzz(
        "grasp proposer requests",
        strategy,
        |damages| match propose(&damages) {
            Ok(a) => {
                for g in &a.grasps {
                    let p = &g.pose.position;
                    let q = &g.pose.orientation;
                    prop_assert!([p.x, p.y, p.z, q.x, q.y, q.z, q.w]
                        .iter()
                        .all(|v| v.is_finite()));
                    prop_assert!(
                        g.width > 0.0 && g.width <= gripper.max_opening + 1e-9,
                        "{}",
                        g.width
                    );
                }
                Ok(true)
            }
            Err(e) => {
                prop_assert!(!e.is_empty());
                Ok(false)
            }
        },
    );
}
