//! One ProposeGrasps request answered from one depth frame, with no DDS.

use affgrasp_cell::camera::PinholeCamera;
use affgrasp_cell::image::{depth_metres, mask_in_image};
use affgrasp_cell::msgs::affgrasp::{GraspCandidate, GraspCandidateArray, ProposeGraspsRequest};
use affgrasp_cell::msgs::standard::{CameraInfo, Header, Image, Pose};
use nalgebra::Isometry3;

use crate::antipodal::{propose_grasps, GraspInput, GraspParams};
use crate::grasp::gripper::GripperGeometry;

/// Grasps for the requested part in `base_frame`, best first, or why there are none.
pub fn answer(
    req: &ProposeGraspsRequest,
    depth: &Image,
    info: &CameraInfo,
    camera_in_base: &Isometry3<f64>,
    base_frame: &str,
    gripper: &GripperGeometry,
    params: &GraspParams,
) -> Result<GraspCandidateArray, String> {
    let seg = &req.segmentation;
    let (mask_img, part) = if req.handover {
        (&seg.functional_mask, seg.affordance.clone())
    } else {
        (&seg.graspable_mask, "grasp".to_string())
    };
    let camera = PinholeCamera::from_camera_info(info).map_err(|e| format!("camera info: {e}"))?;
    let depth_m = depth_metres(depth).map_err(|e| format!("depth image: {e}"))?;
    let b = &seg.r#box;
    let mask = mask_in_image(
        mask_img,
        (b.x_offset, b.y_offset, b.width, b.height),
        depth.width,
        depth.height,
    )
    .map_err(|e| format!("the {part} mask does not fit its box: {e}"))?;
    // Obstacles: everything in view but the object itself. The object's other part (the blade
    // next to the handle) is not "another object between the fingers". The segmentation has the
    // object's box, not its exact outline, so the whole box counts as the object.
    let (w, h) = (depth.width, depth.height);
    let scene: Vec<bool> = (0..h)
        .flat_map(|v| (0..w).map(move |u| (u, v)))
        .map(|(u, v)| {
            !(u >= b.x_offset
                && u < b.x_offset + b.width
                && v >= b.y_offset
                && v < b.y_offset + b.height)
        })
        .collect();
    let input = GraspInput {
        depth: &depth_m,
        camera: &camera,
        camera_in_base,
        part_mask: &mask,
        scene_mask: Some(&scene),
    };
    let set = propose_grasps(&input, gripper, params)
        .map_err(|e| format!("no grasp on the {part} part: {e}"))?;
    if set.grasps.is_empty() {
        let r = &set.rejections;
        return Err(format!(
            "no grasp on the {part} part of {}: {} candidates rejected (table {}, collision {}, closes on nothing {}, \
             another object between the fingers {}, too wide {})",
            seg.object_id, set.candidates, r.table, r.collision, r.closes_on_nothing, r.other_object_between_fingers,
            r.too_wide
        ));
    }
    Ok(GraspCandidateArray {
        header: Header {
            stamp: depth.header.stamp,
            frame_id: base_frame.to_string(),
        },
        grasps: set
            .grasps
            .iter()
            .map(|g| GraspCandidate {
                pose: Pose::from_isometry(&g.pose),
                width: g.width,
                score: g.score as f32,
                object_id: seg.object_id.clone(),
                part: part.clone(),
            })
            .collect(),
    })
}
