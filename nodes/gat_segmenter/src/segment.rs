//! One SegmentAffordances request answered from one RGB-D frame with no DDS: crop every
//! candidate, run GAT on the batch, score each object for the task's affordance, and return the
//! chosen object's parts as full-image masks with their 3-D centroids in the base frame.

use affgrasp_core::camera::{CameraError, PinholeCamera};
use affgrasp_core::image::{box_in_image, depth_metres, mask_image, rgb_bytes, ImageError};
use affgrasp_core::rgbd_crop::{crop_rgbd, CropError, CropParams, CropWindow, PixelBox};
use affgrasp_wire::affgrasp::{AffordanceSegmentation, ObjectDetection, SegmentAffordancesRequest};
use affgrasp_wire::standard::{CameraInfo, Image, Point};
use nalgebra::{Isometry3, Point3};

use crate::model::{Crop, GatModel, ModelError};
use crate::selection::{choose, object_parts, worth_segmenting, Candidate};

/// Why a request has no segmentation. The text reaches `/affgrasp/status` unchanged.
#[derive(Debug, thiserror::Error)]
pub enum SegmentError {
    /// A colour node's frame always has its colour image; this is a wiring fault.
    #[error("the frame has no colour image")]
    NoColour,
    #[error("the model knows no `{affordance}` affordance (it has {})", classes.join(", "))]
    UnknownAffordance {
        affordance: String,
        classes: Vec<String>,
    },
    #[error("the model has no `grasp` class")]
    NoGraspClass,
    #[error("no candidate objects")]
    NoCandidates,
    #[error("camera info is {info_w}x{info_h} but the colour image is {color_w}x{color_h}")]
    InfoSize {
        info_w: u32,
        info_h: u32,
        color_w: u32,
        color_h: u32,
    },
    #[error("the depth image is {depth_w}x{depth_h} but the colour image is {color_w}x{color_h}")]
    DepthSize {
        depth_w: u32,
        depth_h: u32,
        color_w: u32,
        color_h: u32,
    },
    #[error("detection {id}: {source}")]
    BoxOutside { id: String, source: ImageError },
    #[error("camera info: {0}")]
    CameraInfo(#[from] CameraError),
    #[error("depth image: {0}")]
    Depth(ImageError),
    #[error("colour image: {0}")]
    Color(ImageError),
    #[error("crop of {id}: {source}")]
    Crop { id: String, source: CropError },
    #[error("GAT: {0}")]
    Gat(#[from] ModelError),
    /// `scores`: each candidate's id and score.
    #[error(
        "no object affords {affordance} (scores: {}; at least {min_score:.2} needed)",
        scores.join(", ")
    )]
    NoObjectAffords {
        affordance: String,
        scores: Vec<String>,
        min_score: f32,
    },
    #[error("{0} has no graspable part in view")]
    NoGraspablePart(String),
    #[error("the {part} part of {id} has no valid depth")]
    PartWithoutDepth { part: String, id: String },
}

#[derive(Debug)]
pub struct Segmented {
    pub chosen: AffordanceSegmentation,
    pub scores: Vec<f32>,
}

/// Full-image mask of a detection (its mask is local to its box). The mask comes from a request:
/// where its size, step or data do not cover the box, those pixels are not the object's. Its
/// byte offsets are added up in u64, which any u32 size and step fit.
fn full_mask(d: &ObjectDetection, width: u32, height: u32) -> Vec<bool> {
    let mut m = vec![false; (width as usize) * (height as usize)];
    let b = &d.r#box;
    let step = u64::from(d.mask.step);
    for r in 0..b.height.min(d.mask.height) {
        for c in 0..b.width.min(d.mask.width) {
            let (u, v) = (b.x_offset + c, b.y_offset + r);
            let at = u64::from(r) * step + u64::from(c);
            if u < width
                && v < height
                && usize::try_from(at)
                    .ok()
                    .and_then(|at| d.mask.data.get(at))
                    .is_some_and(|x| *x != 0)
            {
                m[v as usize * width as usize + u as usize] = true;
            }
        }
    }
    m
}

/// Checks what a request and its frame must agree on before any pixel is read: the camera info
/// describes the colour image, the depth image has its size, and every candidate's box lies inside.
pub fn check_request(
    dets: &[ObjectDetection],
    color: &Image,
    depth: &Image,
    info: &CameraInfo,
) -> Result<(), SegmentError> {
    if (info.width, info.height) != (color.width, color.height) {
        return Err(SegmentError::InfoSize {
            info_w: info.width,
            info_h: info.height,
            color_w: color.width,
            color_h: color.height,
        });
    }
    if (depth.width, depth.height) != (color.width, color.height) {
        return Err(SegmentError::DepthSize {
            depth_w: depth.width,
            depth_h: depth.height,
            color_w: color.width,
            color_h: color.height,
        });
    }
    for d in dets {
        let b = &d.r#box;
        box_in_image(
            (b.x_offset, b.y_offset, b.width, b.height),
            color.width,
            color.height,
        )
        .map_err(|source| SegmentError::BoxOutside {
            id: d.id.clone(),
            source,
        })?;
    }
    Ok(())
}

/// The centroid of an object's part, or why it has none: a part with no valid depth has no
/// place in the base frame (never the origin).
fn part_point(
    what: &str,
    id: &str,
    mask: &[bool],
    depth: &[f32],
    camera: &PinholeCamera,
    camera_in_base: &Isometry3<f64>,
) -> Result<Point, SegmentError> {
    centroid(mask, depth, camera, camera_in_base).ok_or_else(|| SegmentError::PartWithoutDepth {
        part: what.to_string(),
        id: id.to_string(),
    })
}

/// Mean of the mask's back-projected points, in the base frame.
fn centroid(
    mask: &[bool],
    depth: &[f32],
    camera: &PinholeCamera,
    camera_in_base: &Isometry3<f64>,
) -> Option<Point> {
    let w = camera.width as usize;
    let (mut sum, mut n) = (nalgebra::Vector3::zeros(), 0usize);
    for (i, m) in mask.iter().enumerate() {
        if *m && depth[i] > 0.0 && depth[i].is_finite() {
            let p = camera.deproject((i % w) as f64, (i / w) as f64, f64::from(depth[i]));
            sum += (camera_in_base * p).coords;
            n += 1;
        }
    }
    (n > 0).then(|| {
        let c = Point3::from(sum / n as f64);
        Point {
            x: c.x,
            y: c.y,
            z: c.z,
        }
    })
}

/// How a request is segmented and its object chosen (the node's parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentParams {
    /// Margin around an object's box in its crop, as a fraction of the box's long side.
    pub crop_margin: f64,
    /// An object needs at least this many pixels decoded as the affordance to score.
    pub min_area_px: usize,
    /// No object is chosen below this score.
    pub min_score: f32,
    /// Candidates the detector's classifier names at least this confidently as no tool are not
    /// segmented (`selection::worth_segmenting`); `None`: every candidate is.
    pub skip_non_tools_above: Option<f32>,
}

/// Answers one request from its frame: crops the candidates worth segmenting, runs the GAT on
/// them in one batch and chooses the object that best affords the request's affordance. The
/// scores are in the request's order; a candidate not segmented scores NaN.
pub fn segment(
    req: &SegmentAffordancesRequest,
    color: &Image,
    depth: &Image,
    info: &CameraInfo,
    camera_in_base: &Isometry3<f64>,
    model: &mut GatModel,
    params: &SegmentParams,
) -> Result<Segmented, SegmentError> {
    let SegmentParams {
        crop_margin,
        min_area_px,
        min_score,
        skip_non_tools_above,
    } = *params;
    let classes = model.metadata().classes.clone();
    let aff = classes
        .iter()
        .position(|c| *c == req.affordance)
        .ok_or_else(|| SegmentError::UnknownAffordance {
            affordance: req.affordance.clone(),
            classes: classes.clone(),
        })?;
    let grasp = classes
        .iter()
        .position(|c| c == "grasp")
        .ok_or(SegmentError::NoGraspClass)?;
    let dets: &[ObjectDetection] = if req.handover {
        &req.detections.detections[..req.detections.detections.len().min(1)]
    } else {
        &req.detections.detections
    };
    if dets.is_empty() {
        return Err(SegmentError::NoCandidates);
    }
    check_request(dets, color, depth, info)?;
    // a handover segments the one object it hands over, whatever the classifier calls it
    let labels: Vec<(&str, f32)> = dets.iter().map(|d| (d.label.as_str(), d.score)).collect();
    let worth = worth_segmenting(&labels, skip_non_tools_above.filter(|_| !req.handover));
    let all = dets;
    let dets: Vec<&ObjectDetection> = (all.iter().zip(&worth))
        .filter_map(|(d, w)| w.then_some(d))
        .collect();
    let (w, h) = (color.width, color.height);
    let camera = PinholeCamera::from_camera_info(info)?;
    let depth_m = depth_metres(depth).map_err(SegmentError::Depth)?;
    let rgb = rgb_bytes(color).map_err(SegmentError::Color)?;
    let [size_h, size_w] = model.metadata().input_size;
    let crop = CropParams {
        size: size_w.max(size_h) as u32,
        margin: crop_margin,
        min_side: 32,
        pad_rgb: [0, 0, 0],
    };
    let t0 = std::time::Instant::now();
    let masks: Vec<Vec<bool>> = dets.iter().map(|d| full_mask(d, w, h)).collect();
    let mut crops = Vec::with_capacity(dets.len());
    for d in &dets {
        let b = PixelBox {
            x: d.r#box.x_offset,
            y: d.r#box.y_offset,
            w: d.r#box.width,
            h: d.r#box.height,
        };
        crops.push(
            crop_rgbd(&rgb, Some(&depth_m), w, h, b, &crop).map_err(|source| {
                SegmentError::Crop {
                    id: d.id.clone(),
                    source,
                }
            })?,
        );
    }
    let inputs: Vec<Crop<'_>> = crops
        .iter()
        .map(|c| Crop {
            width: crop.size as usize,
            height: crop.size as usize,
            rgb: &c.rgb,
            depth: c.depth.as_deref(),
        })
        .collect();
    let t_crops = t0.elapsed();
    let maps = model.infer(&inputs)?;
    let t_infer = t0.elapsed();
    let labels: Vec<_> = maps.iter().map(|m| model.decode(m)).collect();
    let parts: Vec<_> = dets
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let window: CropWindow = crops[i].window;
            let c = Candidate {
                mask: &masks[i],
                bbox: (
                    d.r#box.x_offset,
                    d.r#box.y_offset,
                    d.r#box.width,
                    d.r#box.height,
                ),
                window,
                scores: &maps[i],
                labels: &labels[i],
            };
            object_parts(&c, w, h, aff, grasp, min_area_px)
        })
        .collect();
    let mut segmented = parts.iter().map(|p| p.score);
    let scores: Vec<f32> = (worth.iter())
        .map(|w| match w {
            true => segmented.next().unwrap_or(f32::NAN),
            false => f32::NAN,
        })
        .collect();
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
    tracing::debug!(
        crops_ms = ms(t_crops),
        infer_ms = ms(t_infer - t_crops),
        parts_ms = ms(t0.elapsed() - t_infer),
        crops = dets.len(),
        skipped = all.len() - dets.len(),
        "segment stages"
    );
    let best = choose(&parts, min_score).ok_or_else(|| SegmentError::NoObjectAffords {
        affordance: req.affordance.clone(),
        scores: (all.iter().zip(&scores))
            .map(|(d, s)| match s.is_nan() {
                true => format!("{} not segmented ({} {:.2})", d.id, d.label, d.score),
                false => format!("{} {:.2}", d.id, s),
            })
            .collect(),
        min_score,
    })?;
    let p = &parts[best];
    if p.graspable_pixels == 0 {
        return Err(SegmentError::NoGraspablePart(dets[best].id.clone()));
    }
    let b = dets[best].r#box;
    let local = |m: &[bool]| -> Vec<bool> {
        (b.y_offset..b.y_offset + b.height)
            .flat_map(|v| (b.x_offset..b.x_offset + b.width).map(move |u| (u, v)))
            .map(|(u, v)| u < w && v < h && m[v as usize * w as usize + u as usize])
            .collect()
    };
    let chosen = AffordanceSegmentation {
        header: color.header.clone(),
        object_id: dets[best].id.clone(),
        affordance: req.affordance.clone(),
        score: p.score,
        r#box: b,
        graspable_mask: mask_image(
            color.header.clone(),
            b.width,
            b.height,
            &local(&p.graspable),
        ),
        functional_mask: mask_image(
            color.header.clone(),
            b.width,
            b.height,
            &local(&p.functional),
        ),
        graspable_point: part_point(
            "graspable",
            &dets[best].id,
            &p.graspable,
            &depth_m,
            &camera,
            camera_in_base,
        )?,
        functional_point: part_point(
            "functional",
            &dets[best].id,
            &p.functional,
            &depth_m,
            &camera,
            camera_in_base,
        )?,
    };
    Ok(Segmented { chosen, scores })
}

#[cfg(test)]
mod tests {
    use super::*;
    use affgrasp_wire::standard::RegionOfInterest;

    fn image(w: u32, h: u32) -> Image {
        Image {
            width: w,
            height: h,
            ..Default::default()
        }
    }

    fn info(w: u32, h: u32) -> CameraInfo {
        CameraInfo {
            width: w,
            height: h,
            d: vec![0.0; 5],
            k: [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0],
            ..Default::default()
        }
    }

    fn det(x: u32, y: u32, w: u32, h: u32) -> ObjectDetection {
        ObjectDetection {
            id: "obj_0".into(),
            r#box: RegionOfInterest {
                x_offset: x,
                y_offset: y,
                width: w,
                height: h,
                do_rectify: false,
            },
            ..Default::default()
        }
    }

    #[test]
    fn requests_with_boxes_outside_or_sizes_that_disagree_are_refused() {
        let (c, d, i) = (image(640, 480), image(640, 480), info(640, 480));
        assert!(check_request(&[det(10, 10, 50, 50)], &c, &d, &i).is_ok());
        for bad in [
            det(u32::MAX, 0, 10, 10),
            det(0, 0, u32::MAX, 1),
            det(630, 0, 20, 5),
        ] {
            let e = check_request(&[bad], &c, &d, &i).unwrap_err().to_string();
            assert!(e.starts_with("detection obj_0: box at"), "{e}");
        }
        let e = check_request(&[], &c, &d, &info(320, 240))
            .unwrap_err()
            .to_string();
        assert!(e.contains("camera info is 320x240"), "{e}");
        let e = check_request(&[], &c, &image(320, 240), &i)
            .unwrap_err()
            .to_string();
        assert!(e.contains("the depth image is 320x240"), "{e}");
    }

    #[test]
    fn a_part_without_valid_depth_is_an_error_not_the_origin() {
        let cam = PinholeCamera::from_camera_info(&info(4, 1)).unwrap();
        let mask = [true, true, false, false];
        for depth in [[0.0f32, 0.0, 1.0, 1.0], [f32::INFINITY, 0.0, 1.0, 1.0]] {
            let e = part_point(
                "functional",
                "obj_3",
                &mask,
                &depth,
                &cam,
                &Isometry3::identity(),
            )
            .unwrap_err()
            .to_string();
            assert_eq!(e, "the functional part of obj_3 has no valid depth");
        }
        let p = part_point(
            "graspable",
            "obj_3",
            &mask,
            &[0.5, 0.0, 1.0, 1.0],
            &cam,
            &Isometry3::identity(),
        )
        .unwrap();
        assert!((p.z - 0.5).abs() < 1e-9, "{p:?}");
    }
}
