//! One DetectObjects request answered from one RGB-D frame, with no DDS: proposals from depth,
//! a class for each from the recognizer (the crop classifier, or an open-vocabulary detector),
//! and the task's target among them.

use affgrasp_core::camera::{CameraError, PinholeCamera};
use affgrasp_core::image::{depth_metres, rgb_bytes, ImageError};
use affgrasp_wire::affgrasp::{ObjectDetection, ObjectDetectionArray};
use affgrasp_wire::standard::{CameraInfo, Image, Point, RegionOfInterest, Vector3 as RosVector3};
use nalgebra::{Isometry3, Point3};

use crate::proposals::{propose, Proposal, ProposalError, ProposalParams};
use crate::recognition::{RecognitionError, RgbImage};
use crate::recognizer::Recognizer;

/// Why a frame gives no detections. The text reaches `/affgrasp/status` unchanged.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    #[error("colour {color_w}x{color_h} and depth {depth_w}x{depth_h} differ")]
    SizesDiffer {
        color_w: u32,
        color_h: u32,
        depth_w: u32,
        depth_h: u32,
    },
    /// A colour node's frame always has its colour image; this is a wiring fault.
    #[error("the frame has no colour image")]
    NoColour,
    #[error("camera info: {0}")]
    CameraInfo(#[from] CameraError),
    #[error("depth image: {0}")]
    Depth(ImageError),
    #[error("colour image: {0}")]
    Color(ImageError),
    #[error("proposals: {0}")]
    Proposals(#[from] ProposalError),
    #[error("no object on the table")]
    NothingOnTheTable,
    #[error("crops: {0}")]
    Crops(RecognitionError),
    #[error("classifier: {0}")]
    Classifier(RecognitionError),
    #[error("open-vocabulary detector: {0}")]
    OpenVocab(RecognitionError),
    /// `seen`: each detection's label and score.
    #[error("no `{target}` in the scene (seen: {})", seen.join(", "))]
    NoTarget { target: String, seen: Vec<String> },
}

fn point(p: &Point3<f64>) -> Point {
    Point {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

/// Axis-aligned size in base_link of a proposal's oriented box.
fn base_size(p: &Proposal) -> RosVector3 {
    let h = p.obb.half_extents;
    let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut hi = -lo;
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                let c = p.obb.pose * Point3::new(sx * h.x, sy * h.y, sz * h.z);
                for i in 0..3 {
                    lo[i] = lo[i].min(c[i]);
                    hi[i] = hi[i].max(c[i]);
                }
            }
        }
    }
    RosVector3 {
        x: hi.x - lo.x,
        y: hi.y - lo.y,
        z: hi.z - lo.z,
    }
}

/// Detections in `color`/`depth` (the same render), with `target` recognised among them when it
/// is not empty. Errors say why nothing can be detected.
pub fn detect(
    color: &Image,
    depth: &Image,
    info: &CameraInfo,
    camera_in_base: &Isometry3<f64>,
    params: &ProposalParams,
    recognizer: &mut Recognizer,
    target: &str,
) -> Result<ObjectDetectionArray, DetectError> {
    if (color.width, color.height) != (depth.width, depth.height) {
        return Err(DetectError::SizesDiffer {
            color_w: color.width,
            color_h: color.height,
            depth_w: depth.width,
            depth_h: depth.height,
        });
    }
    let camera = PinholeCamera::from_camera_info(info)?;
    let depth_m = depth_metres(depth).map_err(DetectError::Depth)?;
    let rgb = rgb_bytes(color).map_err(DetectError::Color)?;
    let t0 = std::time::Instant::now();
    let proposals = propose(&depth_m, &camera, camera_in_base, None, params)?;
    if proposals.is_empty() {
        return Err(DetectError::NothingOnTheTable);
    }
    let image = RgbImage {
        rgb: &rgb,
        width: color.width,
        height: color.height,
    };
    let t_proposals = t0.elapsed();
    let boxes: Vec<_> = proposals.iter().map(|p| p.bbox).collect();
    let scores = recognizer.label(&image, &boxes)?;
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
    tracing::debug!(
        proposals_ms = ms(t_proposals),
        label_ms = ms(t0.elapsed() - t_proposals),
        objects = proposals.len(),
        "detect stages"
    );
    let detections: Vec<ObjectDetection> = proposals
        .iter()
        .zip(&scores)
        .enumerate()
        .map(|(i, (p, s))| {
            let (label, score) = s
                .iter()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(l, v)| (l.clone(), *v))
                .unwrap_or_else(|| ("object".into(), 0.0));
            ObjectDetection {
                id: format!("obj_{i}"),
                label,
                score,
                r#box: RegionOfInterest {
                    x_offset: p.bbox.x,
                    y_offset: p.bbox.y,
                    width: p.bbox.w,
                    height: p.bbox.h,
                    do_rectify: false,
                },
                mask: Image {
                    header: color.header.clone(),
                    height: p.bbox.h,
                    width: p.bbox.w,
                    encoding: "mono8".into(),
                    is_bigendian: 0,
                    step: p.bbox.w,
                    data: p.mask.iter().map(|m| if *m { 255 } else { 0 }).collect(),
                },
                centroid: point(&p.centroid_camera),
                base_centroid: point(&Point3::from(p.obb.pose.translation.vector)),
                base_size: base_size(p),
            }
        })
        .collect();
    let target_id = if target.is_empty() {
        String::new()
    } else {
        recognizer
            .target(&image, &boxes, &scores, target)?
            .map(|i| detections[i].id.clone())
            .ok_or_else(|| DetectError::NoTarget {
                target: target.to_string(),
                seen: (detections.iter())
                    .map(|d| format!("{} ({:.2})", d.label, d.score))
                    .collect(),
            })?
    };
    Ok(ObjectDetectionArray {
        header: color.header.clone(),
        target_id,
        detections,
    })
}
