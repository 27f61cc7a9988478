//! The GAT model behind one small type: load once, infer on batches of crops, decode score maps.
//!
//! A model folder (written by `python -m gat_training export`) holds `metadata.json`
//! (schema `affgrasp-gat-model/1`: classes, input size, RGB mean/std, tau, files) and one or two
//! ONNX files: `model.onnx` takes `rgb` (N,3,H,W float32, normalised) and `depth` (N,1,H,W float32,
//! metres, 0 = no return); `model_no_depth.onnx` takes `rgb` only (the depth feature injector
//! dropped). Both output `scores` (N,L,H,W) in [0, 1]. `python -m gat_training quantize` adds an
//! int8 file of each (`model_int8.onnx`, `model_no_depth_int8.onnx`: QDQ, the same inputs and
//! output) and names the folder's default [`Precision`], the one loaded unless
//! [`GatOptions::precision`] says otherwise.
//!
//! Crops of another size than the model's input are resized (RGB bilinear, depth nearest) and
//! the scores resized back to the crop (bilinear); pass square crops: the model was trained on
//! square crops around each object.
//!
//! ONNX Runtime is loaded at run time (ort `load-dynamic`) from where
//! [`affgrasp_core::onnx_runtime`] finds it (the cell venv's onnxruntime wheel, else
//! `$ORT_DYLIB_PATH`), else [`ModelError::RuntimeNotFound`].

use std::path::{Path, PathBuf};

pub use affgrasp_core::onnx_runtime::Precision;
use affgrasp_core::onnx_runtime::{self, OnnxRuntime, OnnxRuntimeError};
use ndarray::Array4;
use ort::session::Session;
use ort::value::TensorRef;
use serde::Deserialize;

pub const METADATA_FILE: &str = "metadata.json";
pub const METADATA_SCHEMA: &str = "affgrasp-gat-model/1";
/// The affordance vocabulary of the paper's release, in model-output order.
pub const AFFORDANCES: [&str; 8] = affgrasp_core::task::Affordance::NAMES;

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("model folder {0}: not found")]
    MissingDir(PathBuf),
    #[error("{0}: missing (export the model with `python -m gat_training export`)")]
    MissingFile(PathBuf),
    #[error("{path}: invalid model metadata: {reason}")]
    BadMetadata { path: PathBuf, reason: String },
    #[error(
        "ONNX Runtime library not found: set AFFGRASP_VENV to a venv with onnxruntime==1.31.1 \
         (scripts/setup.sh does) or ORT_DYLIB_PATH to libonnxruntime.so.*; looked at: {tried}"
    )]
    RuntimeNotFound { tried: String },
    #[error("ONNX Runtime {path}: {reason}")]
    Runtime { path: PathBuf, reason: String },
    #[error("{path}: ONNX Runtime could not load the model: {reason}")]
    Session { path: PathBuf, reason: String },
    #[error("{path}: the model's {what} do not match its metadata: {reason}")]
    Signature {
        path: PathBuf,
        what: &'static str,
        reason: String,
    },
    #[error("bad input: {0}")]
    BadInput(String),
    #[error("inference failed: {0}")]
    Inference(String),
}

/// Which of the exported graphs to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthMode {
    /// The full GAT: the depth feature injector runs; every crop needs a depth map.
    WithDepth,
    /// The injector dropped (as "injector in training only"): RGB only.
    NoDepth,
}

#[derive(Debug, Clone)]
pub struct GatOptions {
    /// ONNX Runtime intra-op threads (1 or 2 on the cell's machine).
    pub threads: usize,
    /// Let idle intra-op threads spin-wait for work (ONNX Runtime's default). Off by default here:
    /// spinning is fastest on idle cores (`cargo bench -p gat_segmenter`: 21 against 28 ms per crop
    /// at 2 threads), but a spinning thread takes a core that another process may need. The cell's
    /// launch files turn it on (`gat_spin`): there the sim runs under SCHED_IDLE and the perception
    /// stages run one after another, so nothing else waits for the core while the segmenter runs.
    pub spinning: bool,
    pub depth: DepthMode,
    /// The graph's arithmetic; `None`: the model folder's default (`metadata.json` `precision`).
    pub precision: Option<Precision>,
    /// An explicit path to libonnxruntime.so.* (else AFFGRASP_VENV, then ORT_DYLIB_PATH).
    pub runtime_library: Option<PathBuf>,
}

impl Default for GatOptions {
    fn default() -> Self {
        Self {
            threads: 2,
            spinning: false,
            depth: DepthMode::WithDepth,
            precision: None,
            runtime_library: None,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
pub struct RgbNormalisation {
    pub input: String,
    pub scale: f32,
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

#[derive(Debug, Clone, Deserialize)]
pub struct DepthInput {
    pub input: String,
    pub unit: String,
}

#[derive(Debug, Clone, Deserialize)]
pub struct ModelFile {
    pub file: String,
    pub inputs: Vec<String>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct ModelFiles {
    pub with_depth: Option<ModelFile>,
    pub no_depth: Option<ModelFile>,
    #[serde(default)]
    pub with_depth_int8: Option<ModelFile>,
    #[serde(default)]
    pub no_depth_int8: Option<ModelFile>,
}

impl ModelFiles {
    /// The file for a depth mode and a precision, with the key it has in `files`.
    pub fn get(
        &self,
        depth: DepthMode,
        precision: Precision,
    ) -> (&'static str, Option<&ModelFile>) {
        match (depth, precision) {
            (DepthMode::WithDepth, Precision::Fp32) => ("with_depth", self.with_depth.as_ref()),
            (DepthMode::NoDepth, Precision::Fp32) => ("no_depth", self.no_depth.as_ref()),
            (DepthMode::WithDepth, Precision::Int8) => {
                ("with_depth_int8", self.with_depth_int8.as_ref())
            }
            (DepthMode::NoDepth, Precision::Int8) => ("no_depth_int8", self.no_depth_int8.as_ref()),
        }
    }
}

/// The parts of `metadata.json` the node relies on.
#[derive(Debug, Clone, Deserialize)]
pub struct ModelMetadata {
    pub schema: String,
    pub name: String,
    pub classes: Vec<String>,
    /// Linear-head models of the ablation: channel 0 is background, decode by argmax.
    pub background_channel: bool,
    pub output: String,
    pub output_channels: usize,
    /// [height, width]
    pub input_size: [usize; 2],
    pub rgb: RgbNormalisation,
    pub depth: DepthInput,
    pub tau: f32,
    pub files: ModelFiles,
    /// The precision loaded by default (absent in folders exported before int8: fp32).
    #[serde(default)]
    pub precision: Precision,
    /// The model card (training/gat_training/card.py), absent in folders exported before it.
    #[serde(default)]
    pub card: Option<ModelCard>,
}

/// What a model learned from, as its card says (the rest of the card: its numbers on the
/// held-out sets, read by people and the training tools).
#[derive(Debug, Clone, Deserialize)]
pub struct ModelCard {
    pub learned_from: String,
}

impl ModelMetadata {
    pub fn read(path: &Path) -> Result<Self, ModelError> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(ModelError::MissingFile(path.into()))
            }
            Err(e) => return Err(bad(path, format!("unreadable: {e}"))),
        };
        let meta: ModelMetadata =
            serde_json::from_str(&text).map_err(|e| bad(path, e.to_string()))?;
        meta.validate().map_err(|r| bad(path, r))?;
        Ok(meta)
    }

    pub fn validate(&self) -> Result<(), String> {
        if self.schema != METADATA_SCHEMA {
            return Err(format!(
                "schema {:?}, expected {METADATA_SCHEMA:?}",
                self.schema
            ));
        }
        if self.classes.is_empty() || self.classes.len() > 254 {
            return Err(format!("{} classes (1..=254 allowed)", self.classes.len()));
        }
        let want = self.classes.len() + usize::from(self.background_channel);
        if self.output_channels != want {
            return Err(format!(
                "output_channels {} but {} classes (background channel: {})",
                self.output_channels,
                self.classes.len(),
                self.background_channel
            ));
        }
        let [h, w] = self.input_size;
        if !(16..=4096).contains(&h) || !(16..=4096).contains(&w) {
            return Err(format!("input_size {h}x{w} out of range"));
        }
        if !self.tau.is_finite() || self.tau <= 0.0 || self.tau >= 1.0 {
            return Err(format!("tau {} not in (0, 1)", self.tau));
        }
        let positive = |v: f32| v.is_finite() && v > 0.0;
        if !self.rgb.std.iter().all(|s| positive(*s)) || !positive(self.rgb.scale) {
            return Err("rgb std and scale must be > 0".into());
        }
        if self.depth.unit != "m" {
            return Err(format!("depth unit {:?}, expected \"m\"", self.depth.unit));
        }
        if self.files.with_depth.is_none() && self.files.no_depth.is_none() {
            return Err("files lists no model".into());
        }
        let default_listed = [DepthMode::WithDepth, DepthMode::NoDepth]
            .into_iter()
            .any(|d| self.files.get(d, self.precision).1.is_some());
        if !default_listed {
            return Err(format!(
                "precision {} is the default but files lists no {} model",
                self.precision, self.precision
            ));
        }
        Ok(())
    }
}

fn bad(path: &Path, reason: String) -> ModelError {
    ModelError::BadMetadata {
        path: path.into(),
        reason,
    }
}

/// One crop: RGB u8 (height x width x 3, row-major) and optional metric depth (height x width).
#[derive(Debug, Clone, Copy)]
pub struct Crop<'a> {
    pub width: usize,
    pub height: usize,
    pub rgb: &'a [u8],
    pub depth: Option<&'a [f32]>,
}

/// Per-class scores of one crop: `channels x height x width`, row-major, in [0, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreMap {
    pub channels: usize,
    pub height: usize,
    pub width: usize,
    pub data: Vec<f32>,
}

impl ScoreMap {
    pub fn channel(&self, c: usize) -> &[f32] {
        let n = self.height * self.width;
        &self.data[c * n..(c + 1) * n]
    }
}

/// A decoded label map: 0 = background, k = classes[k - 1].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabelMap {
    pub height: usize,
    pub width: usize,
    pub data: Vec<u8>,
}

/// Load ONNX Runtime once per process (later calls return the first result): the workspace's
/// one environment, [`affgrasp_core::onnx_runtime::runtime`], from `explicit` when it is given on
/// the process's first load, else from where [`affgrasp_core::onnx_runtime`] finds it.
pub fn init_runtime(explicit: Option<&Path>) -> Result<&'static Path, ModelError> {
    Ok(load_runtime(explicit)?.library.as_path())
}

fn load_runtime(explicit: Option<&Path>) -> Result<&'static OnnxRuntime, ModelError> {
    onnx_runtime::runtime(explicit).map_err(|e| match e {
        OnnxRuntimeError::NotFound(e) => ModelError::RuntimeNotFound { tried: e.tried },
        OnnxRuntimeError::Load { path, reason } => ModelError::Runtime { path, reason },
    })
}

pub struct GatModel {
    session: Session,
    meta: ModelMetadata,
    depth_mode: DepthMode,
    precision: Precision,
    model_path: PathBuf,
    depth_input: Option<String>,
}

impl std::fmt::Debug for GatModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GatModel")
            .field("model", &self.model_path)
            .field("depth", &self.depth_mode)
            .field("precision", &self.precision)
            .finish()
    }
}

impl GatModel {
    /// Read `metadata.json` and the ONNX file for `opts.depth` from `dir`; start ONNX Runtime
    /// with `opts.threads` intra-op threads. Checks the graph's inputs and output against the
    /// metadata.
    pub fn load(dir: impl AsRef<Path>, opts: &GatOptions) -> Result<Self, ModelError> {
        let dir = dir.as_ref();
        if !dir.is_dir() {
            return Err(ModelError::MissingDir(dir.into()));
        }
        let meta_path = dir.join(METADATA_FILE);
        let meta = ModelMetadata::read(&meta_path)?;
        let precision = opts.precision.unwrap_or(meta.precision);
        let (key, file) = meta.files.get(opts.depth, precision);
        let file = file.ok_or_else(|| {
            let hint = match (opts.depth, precision) {
                (DepthMode::WithDepth, Precision::Fp32) => {
                    " (this model has no depth injector: use NoDepth)"
                }
                (_, Precision::Int8) => " (add it with `python -m gat_training quantize`)",
                _ => "",
            };
            bad(&meta_path, format!("no {key} model listed{hint}"))
        })?;
        let model_path = dir.join(&file.file);
        if !model_path.is_file() {
            return Err(ModelError::MissingFile(model_path));
        }
        let depth_input = match opts.depth {
            DepthMode::WithDepth => Some(meta.depth.input.clone()),
            DepthMode::NoDepth => None,
        };
        let rt = load_runtime(opts.runtime_library.as_deref())?;
        let threads = opts.threads.clamp(1, 16);
        let sess_err = |e: String| ModelError::Session {
            path: model_path.clone(),
            reason: e,
        };
        let session = Session::builder(&rt.environment)
            .map_err(|e| sess_err(e.to_string()))?
            .with_intra_threads(threads)
            .map_err(|e| sess_err(e.to_string()))?
            .with_inter_threads(1)
            .map_err(|e| sess_err(e.to_string()))?
            .with_intra_op_spinning(opts.spinning)
            .map_err(|e| sess_err(e.to_string()))?
            .commit_from_file(&model_path)
            .map_err(|e| sess_err(e.to_string()))?;
        // the graph must have the inputs the metadata names, and the output
        let names: Vec<String> = session
            .inputs()
            .iter()
            .map(|i| i.name().to_string())
            .collect();
        let mut want = vec![meta.rgb.input.clone()];
        want.extend(depth_input.iter().cloned());
        let mut sorted_names = names.clone();
        sorted_names.sort();
        let mut sorted_want = want.clone();
        sorted_want.sort();
        if sorted_names != sorted_want {
            return Err(ModelError::Signature {
                path: model_path,
                what: "inputs",
                reason: format!("graph has {names:?}, expected {want:?}"),
            });
        }
        if !session.outputs().iter().any(|o| o.name() == meta.output) {
            return Err(ModelError::Signature {
                path: model_path,
                what: "outputs",
                reason: format!("no output named {:?}", meta.output),
            });
        }
        Ok(Self {
            session,
            meta,
            depth_mode: opts.depth,
            precision,
            model_path,
            depth_input,
        })
    }

    /// Run the graph once for each batch size 1..=`max_batch` on synthetic crops (mid grey, a
    /// tilted plane 0.8 m away), so that the first task does not pay ONNX Runtime's first-run
    /// costs (allocations, per-shape memory plans). Leaves no state that changes later outputs.
    pub fn warm_up(&mut self, max_batch: usize) -> Result<(), ModelError> {
        let [h, w] = self.meta.input_size;
        let rgb = vec![128u8; h * w * 3];
        let depth: Vec<f32> = (0..h * w).map(|i| 0.8 + 0.0002 * (i / w) as f32).collect();
        let with_depth = self.depth_input.is_some();
        for n in 1..=max_batch {
            let crop = Crop {
                width: w,
                height: h,
                rgb: &rgb,
                depth: with_depth.then_some(depth.as_slice()),
            };
            self.infer(&vec![crop; n])?;
        }
        Ok(())
    }

    pub fn metadata(&self) -> &ModelMetadata {
        &self.meta
    }

    pub fn precision(&self) -> Precision {
        self.precision
    }

    pub fn depth_mode(&self) -> DepthMode {
        self.depth_mode
    }

    pub fn model_path(&self) -> &Path {
        &self.model_path
    }

    /// Score maps for a batch of crops, each at its crop's size.
    pub fn infer(&mut self, crops: &[Crop<'_>]) -> Result<Vec<ScoreMap>, ModelError> {
        if crops.is_empty() {
            return Ok(Vec::new());
        }
        let [ih, iw] = self.meta.input_size;
        let n = crops.len();
        let mut rgb = Array4::<f32>::zeros((n, 3, ih, iw));
        let mut depth = self
            .depth_input
            .as_ref()
            .map(|_| Array4::<f32>::zeros((n, 1, ih, iw)));
        for (b, c) in crops.iter().enumerate() {
            if c.width == 0 || c.height == 0 || c.rgb.len() != c.width * c.height * 3 {
                return Err(ModelError::BadInput(format!(
                    "crop {b}: {} RGB bytes for {}x{}x3",
                    c.rgb.len(),
                    c.height,
                    c.width
                )));
            }
            let src = if c.width == iw && c.height == ih {
                std::borrow::Cow::Borrowed(c.rgb)
            } else {
                std::borrow::Cow::Owned(resize_rgb_bilinear(c.rgb, c.width, c.height, iw, ih))
            };
            let norm = &self.meta.rgb;
            let scale = norm.scale;
            for ch in 0..3 {
                let (m, s) = (norm.mean[ch], norm.std[ch]);
                let mut plane = rgb.slice_mut(ndarray::s![b, ch, .., ..]);
                for y in 0..ih {
                    for x in 0..iw {
                        let v = f32::from(src[(y * iw + x) * 3 + ch]) * scale;
                        plane[[y, x]] = (v - m) / s;
                    }
                }
            }
            if let Some(d) = depth.as_mut() {
                let Some(cd) = c.depth else {
                    return Err(ModelError::BadInput(format!(
                        "crop {b}: no depth, but {} runs the depth injector (load it with DepthMode::NoDepth)",
                        self.model_path.display())));
                };
                if cd.len() != c.width * c.height {
                    return Err(ModelError::BadInput(format!(
                        "crop {b}: {} depth values for {}x{}",
                        cd.len(),
                        c.height,
                        c.width
                    )));
                }
                let mut plane = d.slice_mut(ndarray::s![b, 0, .., ..]);
                for y in 0..ih {
                    let sy = nearest_index(y, ih, c.height);
                    for x in 0..iw {
                        let sx = nearest_index(x, iw, c.width);
                        let v = cd[sy * c.width + sx];
                        plane[[y, x]] = if v.is_finite() && v > 0.0 { v } else { 0.0 };
                    }
                }
            }
        }
        let rgb_t =
            TensorRef::from_array_view(&rgb).map_err(|e| ModelError::Inference(e.to_string()))?;
        let rgb_name = self.meta.rgb.input.as_str();
        let out_name = self.meta.output.clone();
        let outputs = match (&depth, &self.depth_input) {
            (Some(d), Some(dn)) => {
                let d_t = TensorRef::from_array_view(d)
                    .map_err(|e| ModelError::Inference(e.to_string()))?;
                self.session
                    .run(ort::inputs![rgb_name => rgb_t, dn.as_str() => d_t])
            }
            _ => self.session.run(ort::inputs![rgb_name => rgb_t]),
        }
        .map_err(|e| ModelError::Inference(e.to_string()))?;
        let (shape, data) = outputs[out_name.as_str()]
            .try_extract_tensor::<f32>()
            .map_err(|e| ModelError::Inference(e.to_string()))?;
        let l = self.meta.output_channels;
        let dims: Vec<i64> = shape.iter().copied().collect();
        if dims != [n as i64, l as i64, ih as i64, iw as i64] {
            return Err(ModelError::Inference(format!(
                "output shape {dims:?}, expected [{n}, {l}, {ih}, {iw}]"
            )));
        }
        let per = l * ih * iw;
        let mut maps = Vec::with_capacity(n);
        for (b, c) in crops.iter().enumerate() {
            let chunk = &data[b * per..(b + 1) * per];
            let map = if c.width == iw && c.height == ih {
                ScoreMap {
                    channels: l,
                    height: ih,
                    width: iw,
                    data: chunk.to_vec(),
                }
            } else {
                let mut out = Vec::with_capacity(l * c.width * c.height);
                for ch in 0..l {
                    out.extend(resize_plane_bilinear(
                        &chunk[ch * ih * iw..(ch + 1) * ih * iw],
                        iw,
                        ih,
                        c.width,
                        c.height,
                    ));
                }
                ScoreMap {
                    channels: l,
                    height: c.height,
                    width: c.width,
                    data: out,
                }
            };
            maps.push(map);
        }
        Ok(maps)
    }

    /// Decode with the model's own tau and head type.
    pub fn decode(&self, scores: &ScoreMap) -> LabelMap {
        decode(scores, self.meta.tau, self.meta.background_channel)
    }
}

/// Label map from scores: without a background channel, background where every score is below
/// `tau`, else 1 + argmax; with one (channel 0), argmax. Ties go to the lower channel.
pub fn decode(scores: &ScoreMap, tau: f32, background_channel: bool) -> LabelMap {
    let n = scores.height * scores.width;
    let mut data = vec![0u8; n];
    for (i, out) in data.iter_mut().enumerate() {
        let mut best = f32::NEG_INFINITY;
        let mut arg = 0usize;
        for c in 0..scores.channels {
            let v = scores.data[c * n + i];
            if v > best {
                best = v;
                arg = c;
            }
        }
        *out = if background_channel {
            arg as u8
        } else if best >= tau {
            (arg + 1) as u8
        } else {
            0
        };
    }
    LabelMap {
        height: scores.height,
        width: scores.width,
        data,
    }
}

/// Nearest source index for destination `i` of `dn` from `sn` samples (pixel centres, as PIL).
fn nearest_index(i: usize, dn: usize, sn: usize) -> usize {
    ((((i as f64) + 0.5) * sn as f64 / dn as f64) as usize).min(sn - 1)
}

/// Bilinear resize with half-pixel centres (PyTorch `align_corners=False`, no antialiasing).
fn resize_plane_bilinear(src: &[f32], sw: usize, sh: usize, dw: usize, dh: usize) -> Vec<f32> {
    let mut out = vec![0f32; dw * dh];
    let (xs, ys) = (sw as f32 / dw as f32, sh as f32 / dh as f32);
    for y in 0..dh {
        let fy = ((y as f32 + 0.5) * ys - 0.5).max(0.0);
        let y0 = (fy as usize).min(sh - 1);
        let y1 = (y0 + 1).min(sh - 1);
        let wy = fy - y0 as f32;
        for x in 0..dw {
            let fx = ((x as f32 + 0.5) * xs - 0.5).max(0.0);
            let x0 = (fx as usize).min(sw - 1);
            let x1 = (x0 + 1).min(sw - 1);
            let wx = fx - x0 as f32;
            let top = src[y0 * sw + x0] * (1.0 - wx) + src[y0 * sw + x1] * wx;
            let bot = src[y1 * sw + x0] * (1.0 - wx) + src[y1 * sw + x1] * wx;
            out[y * dw + x] = top * (1.0 - wy) + bot * wy;
        }
    }
    out
}

fn resize_rgb_bilinear(src: &[u8], sw: usize, sh: usize, dw: usize, dh: usize) -> Vec<u8> {
    let mut out = vec![0u8; dw * dh * 3];
    for ch in 0..3 {
        let plane: Vec<f32> = (0..sw * sh).map(|i| f32::from(src[i * 3 + ch])).collect();
        let r = resize_plane_bilinear(&plane, sw, sh, dw, dh);
        for (i, v) in r.into_iter().enumerate() {
            out[i * 3 + ch] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(channels: usize, h: usize, w: usize, data: Vec<f32>) -> ScoreMap {
        ScoreMap {
            channels,
            height: h,
            width: w,
            data,
        }
    }

    #[test]
    fn decode_thresholds_at_tau_without_background() {
        // 3 pixels, 2 classes: below tau everywhere; class 1 wins; class 0 exactly at tau
        let s = map(2, 1, 3, vec![0.5, 0.2, 0.7, 0.6, 0.9, 0.1]);
        assert_eq!(decode(&s, 0.7, false).data, vec![0, 2, 1]);
    }

    #[test]
    fn decode_argmax_with_background_channel() {
        let s = map(3, 1, 2, vec![0.9, 0.1, 0.05, 0.8, 0.01, 0.3]);
        assert_eq!(decode(&s, 0.7, true).data, vec![0, 1]);
    }

    #[test]
    fn bilinear_identity_and_constant() {
        let src: Vec<f32> = (0..12).map(|v| v as f32).collect();
        assert_eq!(resize_plane_bilinear(&src, 4, 3, 4, 3), src);
        let c = vec![2.5f32; 20];
        assert!(resize_plane_bilinear(&c, 5, 4, 9, 7)
            .iter()
            .all(|v| (*v - 2.5).abs() < 1e-6));
    }

    #[test]
    fn bilinear_upsample_matches_half_pixel_convention() {
        // 2 -> 4 along x: torch (align_corners=False) gives [0, 0.25, 0.75, 1] * (b - a) + a
        let out = resize_plane_bilinear(&[0.0, 4.0], 2, 1, 4, 1);
        assert_eq!(out, vec![0.0, 1.0, 3.0, 4.0]);
    }

    #[test]
    fn metadata_validation_names_the_problem() {
        let good = r#"{"schema":"affgrasp-gat-model/1","name":"x","classes":["a","b"],"background_channel":false,
            "output":"scores","output_channels":2,"input_size":[224,224],
            "rgb":{"input":"rgb","scale":0.00392,"mean":[0.5,0.5,0.5],"std":[0.2,0.2,0.2]},
            "depth":{"input":"depth","unit":"m"},"tau":0.7,
            "files":{"with_depth":{"file":"model.onnx","inputs":["rgb","depth"]}}}"#;
        let m: ModelMetadata = serde_json::from_str(good).expect("parses");
        assert!(m.validate().is_ok());
        let mut b = m.clone();
        b.output_channels = 3;
        assert!(b.validate().unwrap_err().contains("output_channels"));
        let mut b = m.clone();
        b.tau = 1.5;
        assert!(b.validate().unwrap_err().contains("tau"));
        let mut b = m;
        b.schema = "other".into();
        assert!(b.validate().unwrap_err().contains("schema"));
    }
}
