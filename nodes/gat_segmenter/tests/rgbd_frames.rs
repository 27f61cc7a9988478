//! The segmenter on the kept frames of the same scenes through the exact camera and through the
//! RGB-D sensor model (`camera_model: rgbd`: noise, holes, exposure and white balance, the camera
//! off its nominal pose; tests/data/frames/*_rgbd): for every tool in view, given its true mask
//! as the detector would, the graspable and functional parts it finds overlap the true parts as
//! well on the sensor's frame as on the exact one, and most of the graspable part has depth.
//!
//! Needs ONNX Runtime: AFFGRASP_VENV (scripts/setup.sh) or ORT_DYLIB_PATH.

use affgrasp_fixtures::{iou, Fixture};
use affgrasp_wire::affgrasp::{ObjectDetectionArray, SegmentAffordancesRequest};
use affgrasp_wire::standard::{Header, Image, Time};
use gat_segmenter::model::GatModel;
use gat_segmenter::segment::{segment, SegmentParams};

mod common;
use common::{shipped_model, true_detection};

/// Scenes kept through both cameras.
const PAIRS: [&str; 2] = ["knife_cake", "clutter"];
/// The lowest IoU of a part with its true pixels, on either frame.
const MIN_IOU: f64 = 0.75;
/// How much lower a part's IoU may be on the sensor's frame than on the exact one.
const MAX_IOU_LOSS: f64 = 0.05;
/// The share of the graspable part's pixels that must have a depth reading on the sensor's frame.
const MIN_DEPTH_SHARE: f64 = 0.8;

/// What the segmenter found of one tool: the IoU of its graspable and functional parts with the
/// true ones, and the share of its graspable pixels with depth.
#[derive(Debug, Clone, Copy)]
struct Found {
    graspable_iou: f64,
    functional_iou: f64,
    depth_share: f64,
}

/// Every tool of the fixture (an instance with a graspable and a functional part), segmented
/// alone for its functional affordance from its true mask and box.
fn segment_tools(fx: &Fixture, model: &mut GatModel) -> Vec<(String, String, Found)> {
    let w = fx.camera.width;
    let header = Header {
        stamp: Time { sec: 1, nanosec: 0 },
        frame_id: "camera_color_optical_frame".into(),
    };
    let (color, depth, info) = (
        fx.color_image(&header),
        fx.depth_image(&header),
        fx.camera_info(&header),
    );
    let params = SegmentParams {
        crop_margin: 0.15,
        min_area_px: 20,
        min_score: 0.0,
        skip_non_tools_above: None,
    };
    let mut out = Vec::new();
    for id in fx.instances() {
        let parts: Vec<String> = (fx.meta["labels"].as_array().unwrap().iter())
            .filter(|l| l["instance"] == id.as_str())
            .map(|l| l["part"].as_str().unwrap().to_string())
            .collect();
        let functional = parts
            .iter()
            .find(|p| !matches!(p.as_str(), "grasp" | "target" | "distractor" | "item"));
        let (Some(functional), true) = (functional, parts.iter().any(|p| p == "grasp")) else {
            continue;
        };
        let full = fx.instance_mask(&id);
        let det = true_detection(fx, &id, &header);
        let (x0, y0) = (det.r#box.x_offset, det.r#box.y_offset);
        let (bw, bh) = (det.r#box.width, det.r#box.height);
        let req = SegmentAffordancesRequest {
            detections: ObjectDetectionArray {
                header: header.clone(),
                target_id: String::new(),
                detections: vec![det],
            },
            affordance: functional.clone(),
            handover: false,
        };
        let seg = segment(
            &req,
            &color,
            &depth,
            &info,
            &fx.camera_in_base,
            model,
            &params,
        )
        .unwrap_or_else(|e| panic!("{} {id}: {e}", fx.meta["scene"]))
        .chosen;
        let to_full = |m: &Image| -> Vec<bool> {
            let mut f = vec![false; full.len()];
            for r in 0..bh {
                for c in 0..bw {
                    if m.data[(r * bw + c) as usize] != 0 {
                        f[((y0 + r) * w + x0 + c) as usize] = true;
                    }
                }
            }
            f
        };
        let graspable = to_full(&seg.graspable_mask);
        let with_depth = (graspable.iter().zip(&fx.depth))
            .filter(|(m, d)| **m && **d > 0.0)
            .count();
        let pixels = graspable.iter().filter(|m| **m).count().max(1);
        let found = Found {
            graspable_iou: iou(&graspable, &fx.part_mask(&id, "grasp")),
            functional_iou: iou(
                &to_full(&seg.functional_mask),
                &fx.part_mask(&id, functional),
            ),
            depth_share: with_depth as f64 / pixels as f64,
        };
        out.push((id, functional.clone(), found));
    }
    out
}

#[test]
fn the_sensors_noise_and_holes_cost_the_segmented_parts_little() {
    let mut model = shipped_model();
    for scene in PAIRS {
        let exact = segment_tools(&Fixture::load(scene), &mut model);
        let sensed = segment_tools(&Fixture::load(&format!("{scene}_rgbd")), &mut model);
        let names = |v: &[(String, String, Found)]| -> Vec<String> {
            v.iter().map(|(id, _, _)| id.clone()).collect()
        };
        assert_eq!(names(&exact), names(&sensed), "{scene}: the same tools");
        assert!(!exact.is_empty(), "{scene}: no tool in the frame");
        for ((id, part, e), (_, _, s)) in exact.iter().zip(&sensed) {
            println!("{scene} {id} ({part}): exact {e:?}, rgbd {s:?}");
            for (what, a, b) in [
                ("graspable", e.graspable_iou, s.graspable_iou),
                ("functional", e.functional_iou, s.functional_iou),
            ] {
                assert!(
                    a >= MIN_IOU && b >= MIN_IOU,
                    "{scene} {id} {what}: IoU {a:.2} / {b:.2}"
                );
                assert!(
                    a - b <= MAX_IOU_LOSS,
                    "{scene} {id} {what}: {a:.2} exact, {b:.2} rgbd"
                );
            }
            assert!(
                s.depth_share >= MIN_DEPTH_SHARE,
                "{scene} {id}: {:.2} of the graspable part has depth",
                s.depth_share
            );
        }
    }
}
