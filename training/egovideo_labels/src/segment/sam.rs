//! A SAM-style promptable segmenter exported to ONNX as two graphs, for users who have the files
//! (no SAM / EfficientSAM weights can be had here).
//!
//! - Encoder: one input `[1, 3, S, S]` float32 (S from the graph, 1024 for SAM): the frame resized
//!   so its longer side is S, RGB normalised with SAM's pixel mean (123.675, 116.28, 103.53) and
//!   std (58.395, 57.12, 57.375), zero-padded right and bottom; its first output is the image
//!   embedding (any shape), computed once per frame and cached.
//! - Decoder: the inputs of segment-anything's `export_onnx_model.py`, fed by name when the graph
//!   has them: `image_embeddings`, `point_coords` `[1, N, 2]` (pixels of the resized frame),
//!   `point_labels` `[1, N]` (1 positive, 0 negative, 2/3 box corners, -1 padding),
//!   `mask_input` `[1, 1, 256, 256]` zeros, `has_mask_input` `[1]` zero, `orig_im_size` `[2]`
//!   (h, w). Output `masks` (else the first output) `[1, K, H, W]` logits; with
//!   `iou_predictions` `[1, K]` the best of K is taken. H x W is either the frame's size, or a
//!   low-resolution map over the padded S x S input (cropped to the frame's part and resized).
//!   A pixel is in the mask when its logit is > 0.

use std::path::{Path, PathBuf};

use ndarray::{Array2, Array3, Array4, ArrayD, IxDyn};
use opencv::core::{Mat, Size, CV_32FC1};
use opencv::imgproc;
use opencv::prelude::*;
use ort::session::Session;
use ort::value::TensorRef;

use super::{FrameRef, Prompt, PromptSegmenter, SegmentError};
use crate::geometry::Mask;

const MEAN: [f32; 3] = [123.675, 116.28, 103.53];
const STD: [f32; 3] = [58.395, 57.12, 57.375];

fn environment() -> Result<&'static ort::environment::Environment, SegmentError> {
    affgrasp_core::onnx_runtime::environment().map_err(|e| SegmentError::Runtime(e.to_string()))
}

pub struct SamSegmenter {
    encoder: Session,
    decoder: Session,
    decoder_path: PathBuf,
    input_size: usize,
    decoder_inputs: Vec<String>,
    cached: Option<(String, ArrayD<f32>)>,
}

fn load(path: &Path) -> Result<Session, SegmentError> {
    let env = environment()?;
    let err = |e: String| SegmentError::Model {
        path: path.display().to_string(),
        reason: e,
    };
    Session::builder(env)
        .map_err(|e| err(e.to_string()))?
        .with_intra_threads(2)
        .map_err(|e| err(e.to_string()))?
        .commit_from_file(path)
        .map_err(|e| err(e.to_string()))
}

impl SamSegmenter {
    pub fn load(encoder: &Path, decoder: &Path) -> Result<Self, SegmentError> {
        let enc = load(encoder)?;
        let dec = load(decoder)?;
        let bad = |p: &Path, r: String| SegmentError::Model {
            path: p.display().to_string(),
            reason: r,
        };
        if enc.inputs().len() != 1 {
            return Err(bad(
                encoder,
                format!("{} inputs, expected one image input", enc.inputs().len()),
            ));
        }
        let shape: Vec<i64> = match enc.inputs()[0].dtype() {
            ort::value::ValueType::Tensor { shape, .. } => shape.iter().copied().collect(),
            other => {
                return Err(bad(
                    encoder,
                    format!("input is {other:?}, expected a tensor"),
                ))
            }
        };
        if shape.len() != 4 || shape[1] != 3 {
            return Err(bad(
                encoder,
                format!("input shape {shape:?}, expected [1, 3, S, S]"),
            ));
        }
        let input_size = if shape[2] > 0 {
            shape[2] as usize
        } else {
            1024
        };
        let decoder_inputs: Vec<String> =
            dec.inputs().iter().map(|i| i.name().to_string()).collect();
        for need in ["image_embeddings", "point_coords", "point_labels"] {
            if !decoder_inputs.iter().any(|n| n == need) {
                return Err(bad(
                    decoder,
                    format!("no input {need:?} (inputs: {decoder_inputs:?})"),
                ));
            }
        }
        Ok(Self {
            encoder: enc,
            decoder: dec,
            decoder_path: decoder.to_path_buf(),
            input_size,
            decoder_inputs,
            cached: None,
        })
    }

    fn scale(&self, w: usize, h: usize) -> f32 {
        self.input_size as f32 / w.max(h) as f32
    }

    fn embed(&mut self, frame: &FrameRef<'_>) -> Result<ArrayD<f32>, SegmentError> {
        if let Some((k, e)) = &self.cached {
            if k == frame.key {
                return Ok(e.clone());
            }
        }
        let img = frame.image;
        let (w, h) = (img.cols() as usize, img.rows() as usize);
        let s = self.scale(w, h);
        let (nw, nh) = (
            ((w as f32 * s).round() as i32).max(1),
            ((h as f32 * s).round() as i32).max(1),
        );
        let mut resized = Mat::default();
        imgproc::resize(
            img,
            &mut resized,
            Size::new(nw, nh),
            0.0,
            0.0,
            imgproc::INTER_LINEAR,
        )?;
        let n = self.input_size;
        let mut x = Array4::<f32>::zeros((1, 3, n, n));
        let data = resized.data_bytes()?;
        for yy in 0..nh as usize {
            for xx in 0..nw as usize {
                let i = (yy * nw as usize + xx) * 3;
                // BGR -> RGB
                for c in 0..3 {
                    x[[0, c, yy, xx]] = (data[i + 2 - c] as f32 - MEAN[c]) / STD[c];
                }
            }
        }
        let name = self.encoder.inputs()[0].name().to_string();
        let t = TensorRef::from_array_view(&x).map_err(|e| SegmentError::Runtime(e.to_string()))?;
        let out = self
            .encoder
            .run(ort::inputs![name.as_str() => t])
            .map_err(|e| SegmentError::Runtime(e.to_string()))?;
        let (shape, d) = out[0]
            .try_extract_tensor::<f32>()
            .map_err(|e| SegmentError::Runtime(e.to_string()))?;
        let dims: Vec<usize> = shape.iter().map(|&v| v as usize).collect();
        let e = ArrayD::from_shape_vec(IxDyn(&dims), d.to_vec())
            .map_err(|e| SegmentError::Runtime(e.to_string()))?;
        self.cached = Some((frame.key.to_string(), e.clone()));
        Ok(e)
    }
}

impl PromptSegmenter for SamSegmenter {
    fn name(&self) -> &str {
        "sam-onnx"
    }

    fn segment(&mut self, frame: &FrameRef<'_>, prompt: &Prompt) -> Result<Mask, SegmentError> {
        if prompt.boxes.is_none() && prompt.positive.is_empty() {
            return Err(SegmentError::EmptyPrompt);
        }
        let emb = self.embed(frame)?;
        let (w, h) = (frame.image.cols() as usize, frame.image.rows() as usize);
        let s = self.scale(w, h);
        let mut pts: Vec<([f32; 2], f32)> = Vec::new();
        for p in &prompt.positive {
            pts.push(([p.x * s, p.y * s], 1.0));
        }
        for p in &prompt.negative {
            pts.push(([p.x * s, p.y * s], 0.0));
        }
        match prompt.boxes {
            Some(b) => {
                pts.push(([b.x0 * s, b.y0 * s], 2.0));
                pts.push(([b.x1 * s, b.y1 * s], 3.0));
            }
            None => pts.push(([0.0, 0.0], -1.0)),
        }
        let n = pts.len();
        let coords = Array3::from_shape_fn((1, n, 2), |(_, i, k)| pts[i].0[k]);
        let labels = Array2::from_shape_fn((1, n), |(_, i)| pts[i].1);
        let mask_in = Array4::<f32>::zeros((1, 1, 256, 256));
        let has_mask = ndarray::Array1::<f32>::zeros(1);
        let orig = ndarray::Array1::from_vec(vec![h as f32, w as f32]);
        let rt = |e: ort::Error| SegmentError::Runtime(e.to_string());
        let mut inputs: Vec<(String, ort::session::SessionInputValue<'_>)> = Vec::new();
        for name in &self.decoder_inputs {
            let v: ort::session::SessionInputValue<'_> = match name.as_str() {
                "image_embeddings" => TensorRef::from_array_view(&emb).map_err(rt)?.into(),
                "point_coords" => TensorRef::from_array_view(&coords).map_err(rt)?.into(),
                "point_labels" => TensorRef::from_array_view(&labels).map_err(rt)?.into(),
                "mask_input" => TensorRef::from_array_view(&mask_in).map_err(rt)?.into(),
                "has_mask_input" => TensorRef::from_array_view(&has_mask).map_err(rt)?.into(),
                "orig_im_size" => TensorRef::from_array_view(&orig).map_err(rt)?.into(),
                other => {
                    return Err(SegmentError::Model {
                        path: self.decoder_path.display().to_string(),
                        reason: format!("unknown decoder input {other:?}"),
                    })
                }
            };
            inputs.push((name.clone(), v));
        }
        let out = self.decoder.run(inputs).map_err(rt)?;
        let masks_v = out.get("masks").unwrap_or(&out[0]);
        let (shape, data) = masks_v.try_extract_tensor::<f32>().map_err(rt)?;
        let dims: Vec<usize> = shape.iter().map(|&v| v as usize).collect();
        if dims.len() != 4 || dims[0] != 1 || dims[1] == 0 {
            return Err(SegmentError::Model {
                path: self.decoder_path.display().to_string(),
                reason: format!("masks shape {dims:?}, expected [1, K, H, W]"),
            });
        }
        let (k, mh, mw) = (dims[1], dims[2], dims[3]);
        let best = match out.get("iou_predictions") {
            Some(v) => {
                let (_, iou) = v.try_extract_tensor::<f32>().map_err(rt)?;
                (0..k.min(iou.len()))
                    .max_by(|a, b| iou[*a].total_cmp(&iou[*b]))
                    .unwrap_or(0)
            }
            None => 0,
        };
        let plane = &data[best * mh * mw..(best + 1) * mh * mw];
        let mut logits = Mat::new_rows_cols_with_default(
            mh as i32,
            mw as i32,
            CV_32FC1,
            opencv::core::Scalar::all(0.0),
        )?;
        logits.data_typed_mut::<f32>()?.copy_from_slice(plane);
        let full = if mh == h && mw == w {
            logits
        } else {
            // a map over the padded S x S input: keep the frame's part, resize to the frame
            let fx = mw as f32 / self.input_size as f32;
            let fy = mh as f32 / self.input_size as f32;
            let cw = ((w as f32 * s * fx).round() as i32).clamp(1, mw as i32);
            let ch = ((h as f32 * s * fy).round() as i32).clamp(1, mh as i32);
            let roi = Mat::roi(&logits, opencv::core::Rect::new(0, 0, cw, ch))?;
            let mut r = Mat::default();
            imgproc::resize(
                &roi,
                &mut r,
                Size::new(w as i32, h as i32),
                0.0,
                0.0,
                imgproc::INTER_LINEAR,
            )?;
            r
        };
        let vals = full.data_typed::<f32>()?;
        Ok(Mask {
            width: w,
            height: h,
            data: vals.iter().map(|&v| (v > 0.0) as u8).collect(),
        })
    }
}
