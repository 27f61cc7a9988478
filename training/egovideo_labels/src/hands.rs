//! Hand detection for videos that come without a detections file: MediaPipe's palm detection
//! network (the `.tflite` in the PyPI wheel mediapipe==0.10.21, converted to ONNX by
//! `scripts/hand_models.sh`; never committed) run by ONNX Runtime, behind [`HandDetector`].
//!
//! The palm model (192 x 192 RGB in [0, 1], NHWC, the frame letterboxed with black borders, as
//! MediaPipe's palm detection graph feeds it) is an SSD: outputs `[1, 2016, 18]` regressors
//! (box centre x, y, width, height, then 7 keypoints x, y, in input pixels relative to the
//! anchor) and `[1, 2016, 1]` score logits. Its anchors ([`ssd_anchors`]) are MediaPipe's
//! SsdAnchors options for the 0.10 palm models: 4 layers with strides 8, 16, 16, 16, two anchors
//! per cell per layer (aspect 1 and the interpolated scale), fixed size 1 x 1, centred at
//! (cell + 0.5) / grid; layers of equal stride share a grid, so 24*24*2 + 12*12*6 = 2016, the
//! model's output length. Decoding ([`decode_palms`]): sigmoid of the clipped logit, box and
//! keypoints = raw / 192 * anchor size + anchor centre; weighted non-maximum suppression
//! ([`weighted_nms`], IoU 0.3: overlapping detections are averaged, weighted by score).
//!
//! A palm box covers the palm, not the fingers: the hand box ([`hand_box`]) is MediaPipe's
//! palm-to-hand rectangle: rotated so the wrist (keypoint 0) -> middle-finger base (keypoint 2)
//! points up, shifted half its height towards the fingers, scaled (default 2.0; MediaPipe's
//! landmark crop uses 2.6, a loose crop) and squared; the axis-aligned bounds of that rectangle.
//! The landmark model (a tighter box from the 21 landmarks, and handedness) is not run.
//!
//! Contact ([`contact_state`]) is a heuristic: a hand is in contact with an object when the hand
//! box covers at least `min_overlap` of the object box or the object box covers at least
//! `min_overlap` of the hand box; the object is the one with the largest overlap. 100DOH's
//! learned contact state is not reproduced. The side (left/right) is a guess from which half of
//! the frame the hand is in: the palm model does not say.

use std::path::{Path, PathBuf};

use ndarray::Array4;
use opencv::core::{Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;
use ort::session::Session;
use ort::value::TensorRef;

use crate::detections::{Hand, HandState, NormBox, Object, Offset, Side};
use crate::geometry::{BoxPx, Pt};

/// The palm model file names `scripts/hand_models.sh` writes.
pub const PALM_FULL: &str = "palm_detection_full.onnx";
pub const PALM_LITE: &str = "palm_detection_lite.onnx";

/// Where the converted models are: `$AFFGRASP_HAND_MODELS`, else `$AFFGRASP_CACHE/hand_models`,
/// else `~/.cache/affgrasp/hand_models` (what `scripts/hand_models.sh` writes).
pub fn default_model_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("AFFGRASP_HAND_MODELS") {
        return PathBuf::from(d);
    }
    let cache = std::env::var_os("AFFGRASP_CACHE")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(std::env::var_os("HOME").unwrap_or_else(|| "/root".into()))
                .join(".cache")
                .join("affgrasp")
        });
    cache.join("hand_models")
}

#[derive(Debug, thiserror::Error)]
pub enum HandError {
    #[error("hand model {path}: {reason}")]
    Model { path: String, reason: String },
    #[error("ONNX Runtime: {0}")]
    Runtime(String),
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// One detected hand, in frame pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct HandBox {
    pub bbox: BoxPx,
    pub score: f32,
    /// The palm model's 7 keypoints (wrist, finger bases, thumb), frame pixels.
    pub keypoints: Vec<Pt>,
}

pub trait HandDetector {
    fn name(&self) -> &str;
    /// Hands in an 8-bit BGR frame.
    fn detect(&mut self, image: &Mat) -> Result<Vec<HandBox>, HandError>;
}

// --- anchors --------------------------------------------------------------------------------

/// An SSD anchor in normalised input coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchor {
    pub cx: f32,
    pub cy: f32,
    pub w: f32,
    pub h: f32,
}

/// SSD anchors with fixed 1 x 1 size (MediaPipe's `fixed_anchor_size`): for each run of layers
/// with the same stride, a grid of ceil(input / stride) cells, each with `per_layer` anchors per
/// layer of the run, centred at (cell + offset) / grid.
pub fn ssd_anchors(
    input_w: usize,
    input_h: usize,
    strides: &[usize],
    per_layer: usize,
    offset: f32,
) -> Vec<Anchor> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < strides.len() {
        let stride = strides[i];
        let mut j = i;
        while j < strides.len() && strides[j] == stride {
            j += 1;
        }
        let per_cell = per_layer * (j - i);
        let gw = input_w.div_ceil(stride);
        let gh = input_h.div_ceil(stride);
        for y in 0..gh {
            for x in 0..gw {
                for _ in 0..per_cell {
                    out.push(Anchor {
                        cx: (x as f32 + offset) / gw as f32,
                        cy: (y as f32 + offset) / gh as f32,
                        w: 1.0,
                        h: 1.0,
                    });
                }
            }
        }
        i = j;
    }
    out
}

/// The 0.10 palm models' anchors (192 x 192, strides 8, 16, 16, 16, 2 per cell per layer).
pub fn palm_anchors() -> Vec<Anchor> {
    ssd_anchors(192, 192, &[8, 16, 16, 16], 2, 0.5)
}

// --- decoding -------------------------------------------------------------------------------

/// A decoded palm, normalised input coordinates ([0, 1] over the 192 x 192 input).
#[derive(Debug, Clone, PartialEq)]
pub struct Palm {
    pub cx: f32,
    pub cy: f32,
    pub w: f32,
    pub h: f32,
    pub score: f32,
    pub keypoints: Vec<(f32, f32)>,
}

impl Palm {
    fn corners(&self) -> (f32, f32, f32, f32) {
        (
            self.cx - self.w / 2.0,
            self.cy - self.h / 2.0,
            self.cx + self.w / 2.0,
            self.cy + self.h / 2.0,
        )
    }
    pub fn iou(&self, o: &Palm) -> f32 {
        let (a0, a1, a2, a3) = self.corners();
        let (b0, b1, b2, b3) = o.corners();
        let iw = (a2.min(b2) - a0.max(b0)).max(0.0);
        let ih = (a3.min(b3) - a1.max(b1)).max(0.0);
        let inter = iw * ih;
        let union = self.w * self.h + o.w * o.h - inter;
        if union <= 0.0 {
            0.0
        } else {
            inter / union
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PalmParams {
    /// regressors are in input pixels: divided by this (192)
    pub scale: f32,
    pub num_keypoints: usize,
    /// logits are clipped to +-this before the sigmoid (MediaPipe: 100)
    pub score_clip: f32,
    pub min_score: f32,
    pub nms_iou: f32,
}

impl Default for PalmParams {
    fn default() -> Self {
        Self {
            scale: 192.0,
            num_keypoints: 7,
            score_clip: 100.0,
            min_score: 0.5,
            nms_iou: 0.3,
        }
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Palms over `min_score` from the raw outputs (`boxes`: anchors x (4 + 2 * keypoints) values,
/// `scores`: one logit per anchor), before NMS.
pub fn decode_palms(
    boxes: &[f32],
    scores: &[f32],
    anchors: &[Anchor],
    p: &PalmParams,
) -> Vec<Palm> {
    let stride = 4 + 2 * p.num_keypoints;
    let n = anchors.len().min(scores.len()).min(boxes.len() / stride);
    let mut out = Vec::new();
    for i in 0..n {
        let score = sigmoid(scores[i].clamp(-p.score_clip, p.score_clip));
        if score < p.min_score {
            continue;
        }
        let a = &anchors[i];
        let r = &boxes[i * stride..(i + 1) * stride];
        let keypoints = (0..p.num_keypoints)
            .map(|k| {
                (
                    r[4 + 2 * k] / p.scale * a.w + a.cx,
                    r[5 + 2 * k] / p.scale * a.h + a.cy,
                )
            })
            .collect();
        let palm = Palm {
            cx: r[0] / p.scale * a.w + a.cx,
            cy: r[1] / p.scale * a.h + a.cy,
            w: r[2] / p.scale * a.w,
            h: r[3] / p.scale * a.h,
            score,
            keypoints,
        };
        if palm.w > 0.0 && palm.h > 0.0 {
            out.push(palm);
        }
    }
    out
}

/// Weighted NMS: the best remaining detection and every other one overlapping it by more than
/// `iou` form a cluster; the output is the cluster's score-weighted mean box and keypoints, with
/// the best score.
pub fn weighted_nms(mut dets: Vec<Palm>, iou: f32) -> Vec<Palm> {
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut out = Vec::new();
    while !dets.is_empty() {
        let top = dets[0].clone();
        let (cluster, rest): (Vec<Palm>, Vec<Palm>) = dets
            .into_iter()
            .partition(|d| d.iou(&top) > iou || d == &top);
        dets = rest;
        let total: f32 = cluster.iter().map(|d| d.score).sum();
        let mut m = Palm {
            cx: 0.0,
            cy: 0.0,
            w: 0.0,
            h: 0.0,
            score: top.score,
            keypoints: vec![(0.0, 0.0); top.keypoints.len()],
        };
        for d in &cluster {
            let wgt = d.score / total;
            m.cx += d.cx * wgt;
            m.cy += d.cy * wgt;
            m.w += d.w * wgt;
            m.h += d.h * wgt;
            for (k, kp) in d.keypoints.iter().enumerate() {
                m.keypoints[k].0 += kp.0 * wgt;
                m.keypoints[k].1 += kp.1 * wgt;
            }
        }
        out.push(m);
    }
    out
}

// --- letterbox and the hand box ---------------------------------------------------------------

/// How a frame was fitted into the square model input: scaled by `scale`, centred with
/// `pad_x`, `pad_y` input pixels of padding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    pub size: usize,
    pub scale: f32,
    pub pad_x: f32,
    pub pad_y: f32,
}

impl Letterbox {
    pub fn new(frame_w: usize, frame_h: usize, size: usize) -> Self {
        let scale = size as f32 / frame_w.max(frame_h) as f32;
        Self {
            size,
            scale,
            pad_x: (size as f32 - frame_w as f32 * scale) / 2.0,
            pad_y: (size as f32 - frame_h as f32 * scale) / 2.0,
        }
    }
    /// Normalised input coordinates -> frame pixels.
    pub fn to_frame(&self, x: f32, y: f32) -> Pt {
        Pt::new(
            (x * self.size as f32 - self.pad_x) / self.scale,
            (y * self.size as f32 - self.pad_y) / self.scale,
        )
    }
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HandBoxParams {
    /// the palm rectangle's side is multiplied by this
    pub scale: f32,
    /// shift towards the fingers, in palm heights
    pub shift: f32,
}

impl Default for HandBoxParams {
    fn default() -> Self {
        Self {
            scale: 2.0,
            shift: 0.5,
        }
    }
}

/// The hand box of a palm (frame pixels, clipped to the frame): the palm rectangle rotated so the
/// wrist -> middle-finger-base direction is "up", shifted `shift` heights that way, squared on its
/// longer side times `scale`; its axis-aligned bounds.
pub fn hand_box(
    palm: &Palm,
    lb: &Letterbox,
    frame_w: usize,
    frame_h: usize,
    p: &HandBoxParams,
) -> BoxPx {
    let c = lb.to_frame(palm.cx, palm.cy);
    let w = palm.w * lb.size as f32 / lb.scale;
    let h = palm.h * lb.size as f32 / lb.scale;
    // direction wrist -> middle finger base (unit), "up" for an upright hand
    let (dx, dy) = match (palm.keypoints.first(), palm.keypoints.get(2)) {
        (Some(a), Some(b)) => {
            let a = lb.to_frame(a.0, a.1);
            let b = lb.to_frame(b.0, b.1);
            let (dx, dy) = (b.x - a.x, b.y - a.y);
            let n = (dx * dx + dy * dy).sqrt();
            if n > 1e-6 {
                (dx / n, dy / n)
            } else {
                (0.0, -1.0)
            }
        }
        _ => (0.0, -1.0),
    };
    let centre = Pt::new(c.x + dx * h * p.shift, c.y + dy * h * p.shift);
    let side = w.max(h) * p.scale;
    // the square's corners: +-side/2 along (dx, dy) and its normal
    let (nx, ny) = (-dy, dx);
    let mut x0 = f32::INFINITY;
    let mut y0 = f32::INFINITY;
    let mut x1 = f32::NEG_INFINITY;
    let mut y1 = f32::NEG_INFINITY;
    for (su, sn) in [(-0.5f32, -0.5f32), (-0.5, 0.5), (0.5, -0.5), (0.5, 0.5)] {
        let x = centre.x + (dx * su + nx * sn) * side;
        let y = centre.y + (dy * su + ny * sn) * side;
        x0 = x0.min(x);
        y0 = y0.min(y);
        x1 = x1.max(x);
        y1 = y1.max(y);
    }
    BoxPx::new(x0, y0, x1, y1).clip(frame_w, frame_h)
}

// --- contact (heuristic) ----------------------------------------------------------------------

/// The contact heuristic: the object whose box overlaps the hand box most, when the overlap covers
/// at least `min_overlap` of the smaller of the two boxes; `None` is no contact. Returns the
/// object's index.
pub fn contact_object(hand: &BoxPx, objects: &[BoxPx], min_overlap: f32) -> Option<usize> {
    objects
        .iter()
        .enumerate()
        .filter_map(|(i, o)| {
            let inter = hand.intersection(o)?.area();
            let small = hand.area().min(o.area());
            (small > 0.0 && inter / small >= min_overlap).then_some((i, inter / small))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// A detections-file hand for a detected hand box (normalised), its contact state from
/// [`contact_object`] against `objects`: `portable_object` with the offset to the object's centre,
/// or `no_contact`. The side is a guess: the half of the frame the hand is in.
pub fn contact_state(
    hand: &HandBox,
    objects: &[Object],
    frame_w: usize,
    frame_h: usize,
    min_overlap: f32,
) -> Hand {
    let (fw, fh) = (frame_w as f32, frame_h as f32);
    let obj_px: Vec<BoxPx> = objects
        .iter()
        .map(|o| o.bbox.to_px(frame_w, frame_h))
        .collect();
    let hit = contact_object(&hand.bbox, &obj_px, min_overlap);
    let c = hand.bbox.centre();
    let (state, offset) = match hit {
        Some(i) => {
            let oc = obj_px[i].centre();
            (
                HandState::PortableObject,
                Offset {
                    x: (oc.x - c.x) / fw,
                    y: (oc.y - c.y) / fh,
                },
            )
        }
        None => (HandState::NoContact, Offset { x: 0.0, y: 0.0 }),
    };
    Hand {
        bbox: NormBox {
            left: hand.bbox.x0 / fw,
            top: hand.bbox.y0 / fh,
            right: hand.bbox.x1 / fw,
            bottom: hand.bbox.y1 / fh,
        },
        score: hand.score,
        side: if c.x < fw / 2.0 {
            Side::Left
        } else {
            Side::Right
        },
        state,
        object_offset: Some(offset),
    }
}

// --- the palm model through ONNX Runtime --------------------------------------------------------

/// MediaPipe's palm detector as ONNX: input `[1, S, S, 3]` float RGB in [0, 1] (S = 192), outputs
/// the regressors `[1, N, 4 + 2K]` and the score logits `[1, N, 1]` (told apart by their last
/// dimension), N = the anchors' count.
pub struct PalmOnnxDetector {
    session: Session,
    path: PathBuf,
    input: String,
    size: usize,
    anchors: Vec<Anchor>,
    pub params: PalmParams,
    pub box_params: HandBoxParams,
}

impl PalmOnnxDetector {
    /// The palm model in `dir` (`palm_detection_full.onnx`, else `palm_detection_lite.onnx`).
    pub fn from_dir(dir: &Path) -> Result<Self, HandError> {
        for name in [PALM_FULL, PALM_LITE] {
            let p = dir.join(name);
            if p.is_file() {
                return Self::load(&p);
            }
        }
        Err(HandError::Model {
            path: dir.display().to_string(),
            reason: format!(
                "neither {PALM_FULL} nor {PALM_LITE} here: run scripts/hand_models.sh \
                 (or point --hand-models / AFFGRASP_HAND_MODELS at the folder)"
            ),
        })
    }

    pub fn load(path: &Path) -> Result<Self, HandError> {
        let bad = |r: String| HandError::Model {
            path: path.display().to_string(),
            reason: r,
        };
        let env = affgrasp_core::onnx_runtime::environment()
            .map_err(|e| HandError::Runtime(e.to_string()))?;
        let session = Session::builder(env)
            .map_err(|e| bad(e.to_string()))?
            .with_intra_threads(2)
            .map_err(|e| bad(e.to_string()))?
            .commit_from_file(path)
            .map_err(|e| bad(e.to_string()))?;
        if session.inputs().len() != 1 || session.outputs().len() != 2 {
            return Err(bad(format!(
                "{} inputs, {} outputs; expected one image input and two outputs",
                session.inputs().len(),
                session.outputs().len()
            )));
        }
        let shape: Vec<i64> = match session.inputs()[0].dtype() {
            ort::value::ValueType::Tensor { shape, .. } => shape.iter().copied().collect(),
            other => return Err(bad(format!("input is {other:?}, expected a tensor"))),
        };
        if shape.len() != 4 || shape[3] != 3 || shape[1] != shape[2] || shape[1] <= 0 {
            return Err(bad(format!("input shape {shape:?}, expected [1, S, S, 3]")));
        }
        let size = shape[1] as usize;
        let anchors = if size == 192 {
            palm_anchors()
        } else {
            return Err(bad(format!(
                "input {size} x {size}: only the 192 x 192 palm models' anchors are known"
            )));
        };
        let input = session.inputs()[0].name().to_string();
        Ok(Self {
            session,
            path: path.to_path_buf(),
            input,
            size,
            anchors,
            params: PalmParams::default(),
            box_params: HandBoxParams::default(),
        })
    }

    /// The model's NMS-ed palms for a frame (normalised input coordinates) and the letterbox.
    pub fn palms(&mut self, image: &Mat) -> Result<(Vec<Palm>, Letterbox), HandError> {
        let (w, h) = crate::cvutil::size_of(image);
        let lb = Letterbox::new(w, h, self.size);
        let nw = ((w as f32 * lb.scale).round() as i32).clamp(1, self.size as i32);
        let nh = ((h as f32 * lb.scale).round() as i32).clamp(1, self.size as i32);
        let mut resized = Mat::default();
        imgproc::resize(
            image,
            &mut resized,
            Size::new(nw, nh),
            0.0,
            0.0,
            imgproc::INTER_AREA,
        )?;
        let (ox, oy) = (
            ((self.size as i32 - nw) / 2) as usize,
            ((self.size as i32 - nh) / 2) as usize,
        );
        let lb = Letterbox {
            pad_x: ox as f32,
            pad_y: oy as f32,
            ..lb
        };
        // padding is black (0)
        let mut x = Array4::<f32>::zeros((1, self.size, self.size, 3));
        let data = resized.data_bytes()?;
        for yy in 0..nh as usize {
            for xx in 0..nw as usize {
                let i = (yy * nw as usize + xx) * 3;
                for c in 0..3 {
                    // BGR -> RGB, [0, 255] -> [0, 1]
                    x[[0, oy + yy, ox + xx, c]] = data[i + 2 - c] as f32 / 255.0;
                }
            }
        }
        let rt = |e: ort::Error| HandError::Runtime(e.to_string());
        let t = TensorRef::from_array_view(&x).map_err(rt)?;
        let out = self
            .session
            .run(ort::inputs![self.input.as_str() => t])
            .map_err(rt)?;
        let mut boxes: Option<Vec<f32>> = None;
        let mut scores: Option<Vec<f32>> = None;
        let want = 4 + 2 * self.params.num_keypoints;
        for (_, v) in out.iter() {
            let (shape, d) = v.try_extract_tensor::<f32>().map_err(rt)?;
            let last = shape.last().copied().unwrap_or(0) as usize;
            let rows = d.len() / last.max(1);
            if rows != self.anchors.len() {
                continue;
            }
            if last == want {
                boxes = Some(d.to_vec());
            } else if last == 1 {
                scores = Some(d.to_vec());
            }
        }
        let (Some(boxes), Some(scores)) = (boxes, scores) else {
            return Err(HandError::Model {
                path: self.path.display().to_string(),
                reason: format!(
                    "outputs are not [1, {n}, {want}] and [1, {n}, 1]",
                    n = self.anchors.len()
                ),
            });
        };
        let palms = decode_palms(&boxes, &scores, &self.anchors, &self.params);
        Ok((weighted_nms(palms, self.params.nms_iou), lb))
    }
}

impl HandDetector for PalmOnnxDetector {
    fn name(&self) -> &str {
        "mediapipe-palm-onnx"
    }

    fn detect(&mut self, image: &Mat) -> Result<Vec<HandBox>, HandError> {
        let (w, h) = crate::cvutil::size_of(image);
        let (palms, lb) = self.palms(image)?;
        Ok(palms
            .iter()
            .map(|p| HandBox {
                bbox: hand_box(p, &lb, w, h, &self.box_params),
                score: p.score,
                keypoints: p.keypoints.iter().map(|k| lb.to_frame(k.0, k.1)).collect(),
            })
            .filter(|b| b.bbox.area() > 0.0)
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn palm_anchors_match_the_models_output_length() {
        let a = palm_anchors();
        assert_eq!(a.len(), 2016);
        assert_eq!(a.len(), 24 * 24 * 2 + 12 * 12 * 6);
        // first stride-8 cell, both anchors at (0.5 / 24, 0.5 / 24)
        assert!((a[0].cx - 0.5 / 24.0).abs() < 1e-6 && a[1] == a[0]);
        // second cell moves in x
        assert!((a[2].cx - 1.5 / 24.0).abs() < 1e-6 && (a[2].cy - a[0].cy).abs() < 1e-6);
        // the stride-16 grid starts at 1152 with 6 anchors per cell
        assert!((a[1152].cx - 0.5 / 12.0).abs() < 1e-6);
        assert_eq!(a[1152], a[1157]);
        assert!((a[1158].cx - 1.5 / 12.0).abs() < 1e-6);
        let last = a.last().unwrap();
        assert!((last.cx - 11.5 / 12.0).abs() < 1e-6 && (last.cy - 11.5 / 12.0).abs() < 1e-6);
        assert!(a.iter().all(|x| x.w == 1.0 && x.h == 1.0));
    }

    fn raw(n: usize, set: &[(usize, [f32; 4], f32)]) -> (Vec<f32>, Vec<f32>) {
        let mut b = vec![0.0; n * 18];
        let mut s = vec![-10.0; n];
        for (i, bx, logit) in set {
            b[i * 18..i * 18 + 4].copy_from_slice(bx);
            for k in 0..7 {
                b[i * 18 + 4 + 2 * k] = bx[0] + k as f32;
                b[i * 18 + 5 + 2 * k] = bx[1] - k as f32;
            }
            s[*i] = *logit;
        }
        (b, s)
    }

    #[test]
    fn decoding_puts_boxes_at_anchor_plus_offset() {
        let a = palm_anchors();
        // anchor 1152 (stride 16, cell 0,0: centre 1/24): box 9.6 px right, 19.2 px down, 38.4 wide
        let (b, s) = raw(
            a.len(),
            &[(1152, [9.6, 19.2, 38.4, 19.2], 2.0), (5, [0.0; 4], 0.0)],
        );
        let p = decode_palms(&b, &s, &a, &PalmParams::default());
        // anchor 5's sigmoid(0) = 0.5 passes 0.5 but its box has zero size: dropped
        assert_eq!(p.len(), 1, "{p:?}");
        let p = &p[0];
        assert!((p.cx - (1.0 / 24.0 + 0.05)).abs() < 1e-5);
        assert!((p.cy - (1.0 / 24.0 + 0.1)).abs() < 1e-5);
        assert!((p.w - 0.2).abs() < 1e-5 && (p.h - 0.1).abs() < 1e-5);
        assert!((p.score - 1.0 / (1.0 + (-2.0f32).exp())).abs() < 1e-6);
        // keypoint k: (9.6 + k, 19.2 - k) px from the anchor centre
        assert!((p.keypoints[3].0 - (1.0 / 24.0 + 12.6 / 192.0)).abs() < 1e-5);
        assert!((p.keypoints[3].1 - (1.0 / 24.0 + 16.2 / 192.0)).abs() < 1e-5);
        // logits are clipped before the sigmoid
        let (b, s) = raw(a.len(), &[(0, [0.0, 0.0, 10.0, 10.0], 1e9)]);
        let p = decode_palms(&b, &s, &a, &PalmParams::default());
        assert_eq!(p.len(), 1);
        assert!(p[0].score.is_finite() && p[0].score <= 1.0);
    }

    fn palm(cx: f32, cy: f32, w: f32, score: f32) -> Palm {
        Palm {
            cx,
            cy,
            w,
            h: w,
            score,
            keypoints: vec![(cx, cy)],
        }
    }

    #[test]
    fn weighted_nms_averages_clusters_by_score() {
        let d = vec![
            palm(0.50, 0.5, 0.2, 0.6),
            palm(0.52, 0.5, 0.2, 0.9), // overlaps the first (IoU ~0.82)
            palm(0.10, 0.1, 0.1, 0.7), // alone
        ];
        let out = weighted_nms(d, 0.3);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].score, 0.9);
        let cx = (0.50 * 0.6 + 0.52 * 0.9) / 1.5;
        assert!((out[0].cx - cx).abs() < 1e-6, "{}", out[0].cx);
        assert!((out[0].keypoints[0].0 - cx).abs() < 1e-6);
        assert_eq!(out[1], palm(0.10, 0.1, 0.1, 0.7));
        // below the threshold: kept apart
        let out = weighted_nms(
            vec![palm(0.5, 0.5, 0.2, 0.9), palm(0.65, 0.5, 0.2, 0.8)],
            0.3,
        );
        assert_eq!(out.len(), 2);
    }

    #[test]
    fn letterbox_and_hand_box_geometry() {
        // 640 x 360 into 192: scale 0.3, 192 x 108 centred, pad_y 42
        let lb = Letterbox::new(640, 360, 192);
        assert!((lb.scale - 0.3).abs() < 1e-6 && lb.pad_x == 0.0 && (lb.pad_y - 42.0).abs() < 1e-4);
        let c = lb.to_frame(0.5, 0.5);
        assert!((c.x - 320.0).abs() < 1e-3 && (c.y - 180.0).abs() < 1e-3);
        // an upright palm (wrist below the middle finger base), 0.1 of the input = 64 px square
        let up = Palm {
            cx: 0.5,
            cy: 0.5,
            w: 0.1,
            h: 0.1,
            score: 0.9,
            keypoints: vec![(0.5, 0.55), (0.48, 0.47), (0.5, 0.45)],
        };
        let p = HandBoxParams {
            scale: 2.0,
            shift: 0.5,
        };
        let b = hand_box(&up, &lb, 640, 360, &p);
        // centre moved 32 px up to (320, 148), side 128
        assert!(
            (b.x0 - 256.0).abs() < 1e-2 && (b.x1 - 384.0).abs() < 1e-2,
            "{b:?}"
        );
        assert!(
            (b.y0 - 84.0).abs() < 1e-2 && (b.y1 - 212.0).abs() < 1e-2,
            "{b:?}"
        );
        // the same palm pointing right: the shift goes right
        let right = Palm {
            keypoints: vec![(0.45, 0.5), (0.5, 0.52), (0.55, 0.5)],
            ..up.clone()
        };
        let b = hand_box(&right, &lb, 640, 360, &p);
        assert!(
            (b.centre().x - 352.0).abs() < 1e-2 && (b.centre().y - 180.0).abs() < 1e-2,
            "{b:?}"
        );
        // a 45-degree palm: the square's bounds grow by sqrt 2
        let diag = Palm {
            keypoints: vec![(0.45, 0.55), (0.5, 0.5), (0.55, 0.45 * 640.0 / 640.0)],
            ..up
        };
        let lb_sq = Letterbox::new(192, 192, 192);
        let b = hand_box(
            &diag,
            &lb_sq,
            192,
            192,
            &HandBoxParams {
                scale: 1.0,
                shift: 0.0,
            },
        );
        assert!((b.width() - 19.2 * 2f32.sqrt()).abs() < 0.05, "{b:?}");
    }

    #[test]
    fn contact_is_the_largest_sufficient_overlap() {
        let hand = BoxPx::new(100.0, 100.0, 200.0, 200.0);
        let far = BoxPx::new(300.0, 300.0, 350.0, 350.0);
        let touch = BoxPx::new(180.0, 150.0, 260.0, 230.0); // covers 20 x 50 of its 80 x 80
        let inside = BoxPx::new(120.0, 120.0, 160.0, 160.0); // wholly under the hand
        assert_eq!(contact_object(&hand, &[far], 0.1), None);
        assert_eq!(contact_object(&hand, &[far, touch], 0.1), Some(1));
        assert_eq!(contact_object(&hand, &[far, touch], 0.2), None);
        assert_eq!(contact_object(&hand, &[touch, inside], 0.1), Some(1));
        let hb = HandBox {
            bbox: hand,
            score: 0.8,
            keypoints: vec![],
        };
        let obj = |b: BoxPx| Object {
            bbox: NormBox {
                left: b.x0 / 400.0,
                top: b.y0 / 400.0,
                right: b.x1 / 400.0,
                bottom: b.y1 / 400.0,
            },
            score: 0.5,
        };
        let h = contact_state(&hb, &[obj(far), obj(touch)], 400, 400, 0.1);
        assert_eq!(h.state, HandState::PortableObject);
        let off = h.object_offset.unwrap();
        assert!((off.x - 70.0 / 400.0).abs() < 1e-6 && (off.y - 40.0 / 400.0).abs() < 1e-6);
        assert_eq!(h.side, Side::Left);
        assert!((h.bbox.left - 0.25).abs() < 1e-6 && (h.bbox.bottom - 0.5).abs() < 1e-6);
        let h = contact_state(&hb, &[obj(far)], 400, 400, 0.1);
        assert_eq!(h.state, HandState::NoContact);
    }
}
