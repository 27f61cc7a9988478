//! An open-vocabulary detector exported to ONNX (OWL-ViT style, [`OpenVocabDetector`]).

use std::collections::BTreeMap;
use std::path::Path;

use ndarray::{Array2, Array4, Ix3};
use ort::session::Session;
use ort::value::TensorRef;
use serde::Deserialize;

use affgrasp_core::rgbd_crop::PixelBox;
use affgrasp_core::vocabulary::{normalise_words, resolve_class};

use super::target::{RgbImage, TargetDetector, TargetMatch};
use super::{inference, open_session, read_json, require_names, RecognitionError};

// ------------------------------------------------------------------------------------------------
// Open-vocabulary detector (OWL-ViT style ONNX export)

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoxFormat {
    /// Centre x, centre y, width, height, normalised to 0..1 (OWL-ViT `pred_boxes`).
    Cxcywh,
    /// x0, y0, x1, y1 normalised to 0..1.
    Xyxy,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScoreActivation {
    Sigmoid,
    /// Logits are already scores.
    Identity,
}

fn default_pixel_values() -> String {
    "pixel_values".into()
}
fn default_input_ids() -> String {
    "input_ids".into()
}
fn default_attention_mask() -> Option<String> {
    Some("attention_mask".into())
}
fn default_logits() -> String {
    "logits".into()
}
fn default_boxes() -> String {
    "pred_boxes".into()
}
fn default_box_format() -> BoxFormat {
    BoxFormat::Cxcywh
}
fn default_activation() -> ScoreActivation {
    ScoreActivation::Sigmoid
}
fn default_ov_threshold() -> f32 {
    0.1
}
fn default_match_iou() -> f32 {
    0.3
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct OpenVocabConfig {
    schema: String,
    model: String,
    /// [height, width] of `pixel_values`.
    image_size: [u32; 2],
    mean: [f32; 3],
    std: [f32; 3],
    #[serde(default = "default_pixel_values")]
    pixel_values: String,
    #[serde(default = "default_input_ids")]
    input_ids: String,
    #[serde(default = "default_attention_mask")]
    attention_mask: Option<String>,
    #[serde(default = "default_logits")]
    logits: String,
    #[serde(default = "default_boxes")]
    boxes: String,
    #[serde(default = "default_box_format")]
    box_format: BoxFormat,
    #[serde(default = "default_activation")]
    activation: ScoreActivation,
    max_text_len: usize,
    pad_id: i64,
    #[serde(default = "default_ov_threshold")]
    threshold: f32,
    #[serde(default = "default_match_iou")]
    match_iou: f32,
    /// Query text -> token ids (with the tokenizer's begin/end tokens), made once with the model's
    /// own tokenizer.
    queries: BTreeMap<String, Vec<i64>>,
    #[serde(default)]
    description: Option<String>,
}

pub const OPEN_VOCAB_SCHEMA: &str = "affgrasp-open-vocab/1";
pub const OPEN_VOCAB_CONFIG: &str = "open_vocab.json";

/// One box of an open-vocabulary detector, in full-image pixels (x0, y0, x1, y1; edges).
#[derive(Debug, Clone, PartialEq)]
pub struct OpenVocabBox {
    pub query: String,
    pub score: f32,
    pub x0: f32,
    pub y0: f32,
    pub x1: f32,
    pub y1: f32,
}

impl OpenVocabBox {
    /// The pixel box covering the detection, clipped to the image; `None` when empty.
    pub fn pixel_box(&self, width: u32, height: u32) -> Option<PixelBox> {
        let x0 = self.x0.floor().clamp(0.0, width as f32) as u32;
        let y0 = self.y0.floor().clamp(0.0, height as f32) as u32;
        let x1 = self.x1.ceil().clamp(0.0, width as f32) as u32;
        let y1 = self.y1.ceil().clamp(0.0, height as f32) as u32;
        (x1 > x0 && y1 > y0).then_some(PixelBox {
            x: x0,
            y: y0,
            w: x1 - x0,
            h: y1 - y0,
        })
    }
}

/// Intersection over union of two pixel boxes. Edges are summed in u64 and areas in u128: a box
/// from a caller may reach past u32::MAX (`x + w`), and two areas of u32::MAX-sided boxes pass
/// u64::MAX.
pub fn box_iou(a: &PixelBox, b: &PixelBox) -> f64 {
    let end = |start: u32, len: u32| u64::from(start) + u64::from(len);
    let ix = end(a.x, a.w)
        .min(end(b.x, b.w))
        .saturating_sub(u64::from(a.x.max(b.x)));
    let iy = end(a.y, a.h)
        .min(end(b.y, b.h))
        .saturating_sub(u64::from(a.y.max(b.y)));
    let inter = u128::from(ix) * u128::from(iy);
    let union = u128::from(a.area()) + u128::from(b.area()) - inter;
    if union == 0 {
        0.0
    } else {
        inter as f64 / union as f64
    }
}

/// An open-vocabulary detector exported to ONNX in the layout of OWL-ViT's exports
/// (e.g. Hugging Face `optimum` `OwlViTForObjectDetection`). Bring the file; nothing here ships one.
///
/// Model directory: `open_vocab.json` (schema `affgrasp-open-vocab/1`) and the model it names.
///
/// Inputs (names configurable in `open_vocab.json`, these are the defaults):
/// - `pixel_values`: float32 `[1, 3, H, W]`, RGB, `(rgb / 255 - mean) / std`, the whole image
///   resized (bilinear, aspect not kept) to `image_size` = [H, W] (OWL-ViT B/32: 768 x 768).
/// - `input_ids`: int64 `[Q, L]`, one row per text query, padded with `pad_id` to
///   `max_text_len` = L (OWL-ViT: 16).
/// - `attention_mask` (optional, `null` to omit): int64 `[Q, L]`, 1 for tokens, 0 for padding.
///
/// Outputs:
/// - `logits`: float32 `[1, P, Q]`: per predicted box P, a score logit per query.
/// - `pred_boxes`: float32 `[1, P, 4]`, normalised to the input image, `box_format` `cxcywh`
///   (default) or `xyxy`.
///
/// Text is not tokenized here: `queries` in `open_vocab.json` maps each query text ("a photo of a
/// cake", or simply "cake") to its token ids, made once with the model's own tokenizer (CLIP BPE
/// for OWL-ViT). GroundingDINO exports, whose logits are per text token, need a wrapper graph that
/// reduces them to per-query logits first.
pub struct OpenVocabDetector {
    session: Session,
    cfg: OpenVocabConfig,
    /// Smallest score (after the activation) of a box that counts (default: `threshold` of the config).
    pub threshold: f32,
}

impl std::fmt::Debug for OpenVocabDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenVocabDetector")
            .field("image_size", &self.cfg.image_size)
            .field("queries", &self.cfg.queries.keys().collect::<Vec<_>>())
            .field("threshold", &self.threshold)
            .finish()
    }
}

impl OpenVocabDetector {
    pub fn load(model_dir: impl AsRef<Path>) -> Result<Self, RecognitionError> {
        let dir = model_dir.as_ref();
        let cfg: OpenVocabConfig = read_json(dir, OPEN_VOCAB_CONFIG)?;
        let cfg_path = dir.join(OPEN_VOCAB_CONFIG);
        let bad = |message: String| RecognitionError::Metadata {
            path: cfg_path.clone(),
            message,
        };
        if cfg.schema != OPEN_VOCAB_SCHEMA {
            return Err(bad(format!(
                "schema {:?}, expected {OPEN_VOCAB_SCHEMA:?}",
                cfg.schema
            )));
        }
        if cfg.image_size.contains(&0) || cfg.max_text_len == 0 {
            return Err(bad("image_size and max_text_len must be positive".into()));
        }
        if cfg.std.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(bad("std must be positive".into()));
        }
        if let Some((q, _)) = cfg
            .queries
            .iter()
            .find(|(_, ids)| ids.is_empty() || ids.len() > cfg.max_text_len)
        {
            return Err(bad(format!(
                "query {q:?} must have 1..={} token ids",
                cfg.max_text_len
            )));
        }
        let (session, path) = open_session(dir, &cfg.model, 2)?;
        let mut inputs = vec![cfg.pixel_values.as_str(), cfg.input_ids.as_str()];
        if let Some(m) = &cfg.attention_mask {
            inputs.push(m.as_str());
        }
        require_names(&session, &path, &inputs, &[&cfg.logits, &cfg.boxes])?;
        let threshold = cfg.threshold;
        Ok(OpenVocabDetector {
            session,
            cfg,
            threshold,
        })
    }

    /// The smallest IoU of a detected box with a proposal for the two to be the same object.
    pub fn match_iou(&self) -> f32 {
        self.cfg.match_iou
    }

    /// The config's free-text description of the model, if any.
    pub fn description(&self) -> Option<&str> {
        self.cfg.description.as_deref()
    }

    /// The query texts the config has token ids for.
    pub fn queries(&self) -> impl Iterator<Item = &str> {
        self.cfg.queries.keys().map(String::as_str)
    }

    fn pixel_values(&self, image: &RgbImage<'_>) -> Array4<f32> {
        let [h, w] = self.cfg.image_size;
        let (h, w) = (h as usize, w as usize);
        let (sw, sh) = (image.width as usize, image.height as usize);
        let (fx, fy) = (sw as f32 / w as f32, sh as f32 / h as f32);
        let mut x = Array4::<f32>::zeros((1, 3, h, w));
        let at = |xx: usize, yy: usize, c: usize| f32::from(image.rgb[(yy * sw + xx) * 3 + c]);
        for v in 0..h {
            let sy = ((v as f32 + 0.5) * fy - 0.5).clamp(0.0, (sh - 1) as f32);
            let (y0, ay) = (sy.floor() as usize, sy - sy.floor());
            let y1 = (y0 + 1).min(sh - 1);
            for u in 0..w {
                let sx = ((u as f32 + 0.5) * fx - 0.5).clamp(0.0, (sw - 1) as f32);
                let (x0, ax) = (sx.floor() as usize, sx - sx.floor());
                let x1 = (x0 + 1).min(sw - 1);
                for c in 0..3 {
                    let top = at(x0, y0, c) * (1.0 - ax) + at(x1, y0, c) * ax;
                    let bot = at(x0, y1, c) * (1.0 - ax) + at(x1, y1, c) * ax;
                    let val = top * (1.0 - ay) + bot * ay;
                    x[[0, c, v, u]] = (val / 255.0 - self.cfg.mean[c]) / self.cfg.std[c];
                }
            }
        }
        x
    }

    /// Every box scoring at least [`threshold`](Self::threshold) for one of `queries` (texts of the
    /// query table), best first.
    pub fn detect(
        &mut self,
        image: &RgbImage<'_>,
        queries: &[&str],
    ) -> Result<Vec<OpenVocabBox>, RecognitionError> {
        image.check()?;
        if queries.is_empty() {
            return Ok(Vec::new());
        }
        let l = self.cfg.max_text_len;
        let mut ids = Array2::<i64>::from_elem((queries.len(), l), self.cfg.pad_id);
        let mut mask = Array2::<i64>::zeros((queries.len(), l));
        for (q, text) in queries.iter().enumerate() {
            let toks = self
                .cfg
                .queries
                .get(*text)
                .ok_or_else(|| RecognitionError::UnknownQuery((*text).to_string()))?;
            for (k, t) in toks.iter().enumerate() {
                ids[[q, k]] = *t;
                mask[[q, k]] = 1;
            }
        }
        let pixels = self.pixel_values(image);
        let mut feed = ort::inputs![
            self.cfg.pixel_values.as_str() => TensorRef::from_array_view(&pixels).map_err(inference)?,
            self.cfg.input_ids.as_str() => TensorRef::from_array_view(&ids).map_err(inference)?,
        ];
        if let Some(m) = &self.cfg.attention_mask {
            feed.push((
                m.clone().into(),
                TensorRef::from_array_view(&mask).map_err(inference)?.into(),
            ));
        }
        let outputs = self.session.run(feed).map_err(inference)?;
        let get = |name: &str| -> Result<ndarray::Array3<f32>, RecognitionError> {
            let v = outputs.get(name).ok_or_else(|| RecognitionError::Output {
                name: name.to_string(),
                message: "missing".into(),
            })?;
            let a = v.try_extract_array::<f32>().map_err(inference)?;
            a.into_dimensionality::<Ix3>()
                .map(|a| a.to_owned())
                .map_err(|e| RecognitionError::Output {
                    name: name.to_string(),
                    message: e.to_string(),
                })
        };
        let logits = get(&self.cfg.logits)?;
        let boxes = get(&self.cfg.boxes)?;
        let p = boxes.shape()[1];
        if logits.shape() != [1, p, queries.len()] || boxes.shape() != [1, p, 4] {
            return Err(RecognitionError::Output {
                name: format!("{} / {}", self.cfg.logits, self.cfg.boxes),
                message: format!(
                    "shapes {:?} / {:?}, expected [1, P, {}] / [1, P, 4]",
                    logits.shape(),
                    boxes.shape(),
                    queries.len()
                ),
            });
        }
        let (iw, ih) = (image.width as f32, image.height as f32);
        let mut out = Vec::new();
        for k in 0..p {
            let b = [
                boxes[[0, k, 0]],
                boxes[[0, k, 1]],
                boxes[[0, k, 2]],
                boxes[[0, k, 3]],
            ];
            let (x0, y0, x1, y1) = match self.cfg.box_format {
                BoxFormat::Cxcywh => (
                    b[0] - b[2] / 2.0,
                    b[1] - b[3] / 2.0,
                    b[0] + b[2] / 2.0,
                    b[1] + b[3] / 2.0,
                ),
                BoxFormat::Xyxy => (b[0], b[1], b[2], b[3]),
            };
            for (q, text) in queries.iter().enumerate() {
                let z = logits[[0, k, q]];
                let score = match self.cfg.activation {
                    ScoreActivation::Sigmoid => 1.0 / (1.0 + (-z).exp()),
                    ScoreActivation::Identity => z,
                };
                if score >= self.threshold {
                    out.push(OpenVocabBox {
                        query: (*text).to_string(),
                        score,
                        x0: x0 * iw,
                        y0: y0 * ih,
                        x1: x1 * iw,
                        y1: y1 * ih,
                    });
                }
            }
        }
        out.sort_by(|a, b| b.score.total_cmp(&a.score));
        Ok(out)
    }

    /// The query text for a task's target: the phrase itself when the table has it, else the class
    /// [`resolve_class`] finds among the table's queries.
    pub fn query_for(&self, target: &str) -> Option<String> {
        let phrase = normalise_words(target).join(" ");
        if self.cfg.queries.contains_key(&phrase) {
            return Some(phrase);
        }
        let keys: Vec<String> = self.cfg.queries.keys().cloned().collect();
        resolve_class(target, &keys)
    }
}

impl TargetDetector for OpenVocabDetector {
    fn find_target(
        &mut self,
        image: &RgbImage<'_>,
        proposals: &[PixelBox],
        target: &str,
    ) -> Result<Option<TargetMatch>, RecognitionError> {
        let Some(query) = self.query_for(target) else {
            return Ok(None);
        };
        let dets = self.detect(image, &[query.as_str()])?;
        let Some(best) = dets.first() else {
            return Ok(None);
        };
        let Some(bbox) = best.pixel_box(image.width, image.height) else {
            return Ok(None);
        };
        let matched = proposals
            .iter()
            .enumerate()
            .map(|(i, p)| (i, box_iou(p, &bbox)))
            .filter(|(_, iou)| *iou >= f64::from(self.cfg.match_iou))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        Ok(Some(match matched {
            Some((i, _)) => TargetMatch {
                proposal: Some(i),
                bbox: proposals[i],
                label: query,
                score: best.score,
            },
            None => TargetMatch {
                proposal: None,
                bbox,
                label: query,
                score: best.score,
            },
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_of_boxes() {
        let a = PixelBox {
            x: 0,
            y: 0,
            w: 10,
            h: 10,
        };
        let b = PixelBox {
            x: 5,
            y: 0,
            w: 10,
            h: 10,
        };
        assert!((box_iou(&a, &b) - 50.0 / 150.0).abs() < 1e-12);
        assert_eq!(
            box_iou(
                &a,
                &PixelBox {
                    x: 20,
                    y: 20,
                    w: 1,
                    h: 1
                }
            ),
            0.0
        );
    }
}
