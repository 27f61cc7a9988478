//! One ProposeGrasps request answered from one depth frame, with no DDS.

use affgrasp_core::camera::{CameraError, PinholeCamera};
use affgrasp_core::image::{depth_metres, mask_in_image, ImageError};
use affgrasp_wire::affgrasp::{GraspCandidate, GraspCandidateArray, ProposeGraspsRequest};
use affgrasp_wire::standard::{CameraInfo, Header, Image, Pose};
use nalgebra::Isometry3;

use crate::antipodal::{propose_grasps, GraspError, GraspInput, GraspParams, Rejections};
use crate::grasp::gripper::GripperGeometry;

/// Why a request has no grasps. The text reaches `/affgrasp/status` unchanged.
#[derive(Debug, thiserror::Error)]
pub enum AnswerError {
    #[error("camera info: {0}")]
    CameraInfo(#[from] CameraError),
    #[error("depth image: {0}")]
    Depth(ImageError),
    #[error("the {part} mask does not fit its box: {source}")]
    MaskOutside { part: String, source: ImageError },
    #[error("the other part's mask does not fit its box: {0}")]
    OtherMaskOutside(ImageError),
    #[error("no grasp on the {part} part: {source}")]
    Sampling { part: String, source: GraspError },
    #[error(
        "no grasp on the {part} part of {object}: {candidates} candidates rejected (table {}, \
         collision {}, closes on nothing {}, another object between the fingers {}, too wide {})",
        rejected.table, rejected.collision, rejected.closes_on_nothing,
        rejected.other_object_between_fingers, rejected.too_wide
    )]
    AllRejected {
        part: String,
        object: String,
        candidates: usize,
        rejected: Rejections,
    },
}

/// How far (pixels) the object's segmented parts are widened to count as its own.
pub const OWN_MARGIN_PX: usize = 1;

/// `mask` with every pixel within `r` pixels (a square) of a set one set.
fn widen(mask: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    let mut rows = vec![false; mask.len()];
    for v in 0..h {
        for u in 0..w {
            if mask[v * w + u] {
                for uu in u.saturating_sub(r)..=(u + r).min(w - 1) {
                    rows[v * w + uu] = true;
                }
            }
        }
    }
    let mut out = vec![false; mask.len()];
    for v in 0..h {
        for u in 0..w {
            if rows[v * w + u] {
                for vv in v.saturating_sub(r)..=(v + r).min(h - 1) {
                    out[vv * w + u] = true;
                }
            }
        }
    }
    out
}

/// Which of the object's pixels grasps are sampled on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspArea {
    /// The requested part: the graspable one, the functional one for a handover (the cell).
    #[default]
    Part,
    /// Both predicted parts, the whole object, as grasp-only systems grasp: the trials'
    /// `whole_object` baseline.
    WholeObject,
}

/// Grasps for the requested part (or, with [`GraspArea::WholeObject`], anywhere on the object) in
/// `base_frame`, best first, or why there are none.
#[allow(clippy::too_many_arguments)]
pub fn answer(
    req: &ProposeGraspsRequest,
    depth: &Image,
    info: &CameraInfo,
    camera_in_base: &Isometry3<f64>,
    base_frame: &str,
    gripper: &GripperGeometry,
    params: &GraspParams,
    area: GraspArea,
) -> Result<GraspCandidateArray, AnswerError> {
    let seg = &req.segmentation;
    let (mask_img, mut part) = if req.handover {
        (&seg.functional_mask, seg.affordance.clone())
    } else {
        (&seg.graspable_mask, "grasp".to_string())
    };
    let camera = PinholeCamera::from_camera_info(info)?;
    let depth_m = depth_metres(depth).map_err(AnswerError::Depth)?;
    let b = &seg.r#box;
    let mask = mask_in_image(
        mask_img,
        (b.x_offset, b.y_offset, b.width, b.height),
        depth.width,
        depth.height,
    )
    .map_err(|source| AnswerError::MaskOutside {
        part: part.clone(),
        source,
    })?;
    // Obstacles: everything in view. The object's own pixels are those of its two segmented parts
    // (widened by OWN_MARGIN_PX for their edges): the other part (the handle next to a hammer's
    // head) must not be hit, but it is not another object between the fingers. Everything else
    // in the object's box is another object: a neighbour that reaches into the box is checked
    // as every other one is.
    let other = if req.handover {
        &seg.graspable_mask
    } else {
        &seg.functional_mask
    };
    let other = mask_in_image(
        other,
        (b.x_offset, b.y_offset, b.width, b.height),
        depth.width,
        depth.height,
    )
    .map_err(AnswerError::OtherMaskOutside)?;
    let (w, h) = (depth.width as usize, depth.height as usize);
    let object: Vec<bool> = mask.iter().zip(&other).map(|(a, b)| *a || *b).collect();
    let mask = match area {
        GraspArea::Part => mask,
        GraspArea::WholeObject => {
            part = "object".to_string();
            object.clone()
        }
    };
    let object = widen(&object, w, h, OWN_MARGIN_PX);
    let n = w * h;
    let scene: Vec<bool> = (0..n).map(|i| !object[i]).collect();
    let own: Vec<bool> = (0..n).map(|i| object[i] && !mask[i]).collect();
    let input = GraspInput {
        depth: &depth_m,
        camera: &camera,
        camera_in_base,
        part_mask: &mask,
        scene_mask: Some(&scene),
        own_mask: Some(&own),
    };
    let set = propose_grasps(&input, gripper, params).map_err(|source| AnswerError::Sampling {
        part: part.clone(),
        source,
    })?;
    if let Some(off) = set.seen_table_offset {
        tracing::debug!(
            offset_mm = off * 1e3,
            "the table around the part is seen this far over the URDF's"
        );
    }
    if set.grasps.is_empty() {
        return Err(AnswerError::AllRejected {
            part,
            object: seg.object_id.clone(),
            candidates: set.candidates,
            rejected: set.rejections,
        });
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
