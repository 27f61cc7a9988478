//! Recognition of the task's target (and of tools) among class-agnostic proposals.
//!
//! Two implementations of [`TargetDetector`]:
//!
//! - [`TargetRecognizer`]: a closed-vocabulary crop classifier (ImageNet MobileNetV2 + a linear head
//!   over the object library's types, trained on sim-rendered crops by
//!   `training/target_classifier`). Each proposal's box is cut with the crate's crop rule
//!   ([`crate::crops`]), classified, and the task's target word is mapped to classes
//!   ([`resolve_class`]: synonyms such as "nail" -> `board_with_nail`, "bread" -> `loaf`).
//! - [`OpenVocabDetector`]: an open-vocabulary detector exported to ONNX (OWL-ViT style), for users
//!   who have such a file. See its documentation for the expected inputs and outputs.
//!
//! Both run on ONNX Runtime through `ort` with the runtime library loaded at run time: see
//! [`onnx_runtime_library`] and [`onnx_environment`] (reusable by other nodes).
//!
//! # Classifier model directory
//! `metadata.json` (schema `affgrasp-target-classifier/1`) next to the `.onnx` file it names:
//! `classes`, `input` {`name`, `shape` [batch, 3, S, S], `layout` NCHW, `dtype` float32, `colour`
//! RGB, `mean`, `std`}: the input is `(rgb / 255 - mean) / std` per channel; `output` {`name`,
//! `shape` [batch, classes], `kind` "logits"}; `crop` {`size`, `margin`, `min_side`, `pad_rgb`}.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ndarray::{Array2, Array4, ArrayViewD, Ix2, Ix3};
use ort::environment::Environment;
use ort::session::Session;
use ort::value::TensorRef;
use serde::Deserialize;

use affgrasp_cell::onnx_runtime::OnnxRuntimeError;
use affgrasp_cell::vocabulary::{normalise_words, resolve_class};

use affgrasp_cell::rgbd_crop::{crop_rgbd, Crop, CropError, CropParams, PixelBox};

/// The ONNX Runtime release the `ort` binding targets (`api-31`), as the PyPI wheel names its library.
pub use affgrasp_cell::onnx_runtime::ONNX_RUNTIME_LIBRARY_NAME;

/// Why ONNX Runtime could not be found or started (cloneable: the outcome is cached per process).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RuntimeError {
    #[error(
        "ONNX Runtime library not found: {tried}. Set AFFGRASP_VENV to a venv with onnxruntime==1.31.1 \
         (scripts/setup.sh makes one) or ORT_DYLIB_PATH to {ONNX_RUNTIME_LIBRARY_NAME}"
    )]
    NotFound { tried: String },
    #[error("could not load ONNX Runtime from {path}: {message}")]
    Load { path: PathBuf, message: String },
}

/// The ONNX Runtime shared library to load (see [`affgrasp_cell::onnx_runtime`]: the cell venv's
/// onnxruntime wheel, else `$ORT_DYLIB_PATH`), else [`RuntimeError::NotFound`] saying what was tried.
pub fn onnx_runtime_library() -> Result<PathBuf, RuntimeError> {
    affgrasp_cell::onnx_runtime::onnx_runtime_library()
        .map_err(|e| RuntimeError::NotFound { tried: e.tried })
}

/// The process's ONNX Runtime environment (ort allows one per process): the workspace's one,
/// [`affgrasp_cell::onnx_runtime::environment`], started on first use from the library
/// [`onnx_runtime_library`] finds. Later calls return the same environment, or the same error.
pub fn onnx_environment() -> Result<&'static Environment, RuntimeError> {
    affgrasp_cell::onnx_runtime::environment().map_err(|e| match e {
        OnnxRuntimeError::NotFound(e) => RuntimeError::NotFound { tried: e.tried },
        OnnxRuntimeError::Load { path, reason } => RuntimeError::Load {
            path,
            message: reason,
        },
    })
}

#[derive(Debug, thiserror::Error)]
pub enum RecognitionError {
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    #[error("model directory {dir}: {file} is missing")]
    MissingFile { dir: PathBuf, file: PathBuf },
    #[error("{path}: invalid model metadata: {message}")]
    Metadata { path: PathBuf, message: String },
    #[error("{path}: ONNX Runtime cannot load the model: {message}")]
    Model { path: PathBuf, message: String },
    #[error("{path}: the model does not match its metadata: {message}")]
    Mismatch { path: PathBuf, message: String },
    #[error("crop {index} is {got} bytes, the model needs {size}x{size} RGB ({expected} bytes)")]
    CropSize {
        index: usize,
        got: usize,
        expected: usize,
        size: u32,
    },
    #[error("image has {got} bytes, expected {expected} for {width}x{height} RGB")]
    ImageSize {
        got: usize,
        expected: usize,
        width: u32,
        height: u32,
    },
    #[error(transparent)]
    Crop(#[from] CropError),
    #[error("no query for {0:?} in the open-vocabulary detector's query table")]
    UnknownQuery(String),
    #[error("inference failed: {0}")]
    Inference(String),
    #[error("unexpected model output {name}: {message}")]
    Output { name: String, message: String },
}

fn inference(e: impl std::fmt::Display) -> RecognitionError {
    RecognitionError::Inference(e.to_string())
}

fn read_json<T: for<'de> Deserialize<'de>>(dir: &Path, file: &str) -> Result<T, RecognitionError> {
    let path = dir.join(file);
    if !path.is_file() {
        return Err(RecognitionError::MissingFile {
            dir: dir.to_path_buf(),
            file: PathBuf::from(file),
        });
    }
    let text = std::fs::read_to_string(&path).map_err(|e| RecognitionError::Metadata {
        path: path.clone(),
        message: e.to_string(),
    })?;
    serde_json::from_str(&text).map_err(|e| RecognitionError::Metadata {
        path,
        message: e.to_string(),
    })
}

fn open_session(
    dir: &Path,
    file: &str,
    threads: usize,
) -> Result<(Session, PathBuf), RecognitionError> {
    let path = dir.join(file);
    if !path.is_file() {
        return Err(RecognitionError::MissingFile {
            dir: dir.to_path_buf(),
            file: PathBuf::from(file),
        });
    }
    let env = onnx_environment()?;
    let model_err = |message: String| RecognitionError::Model {
        path: path.clone(),
        message,
    };
    let mut builder = Session::builder(env)
        .map_err(|e| model_err(e.to_string()))?
        .with_intra_threads(threads.max(1))
        .map_err(|e| model_err(e.to_string()))?;
    let session = builder
        .commit_from_file(&path)
        .map_err(|e| model_err(e.to_string()))?;
    Ok((session, path))
}

fn require_names(
    session: &Session,
    path: &Path,
    inputs: &[&str],
    outputs: &[&str],
) -> Result<(), RecognitionError> {
    let have_in: Vec<&str> = session.inputs().iter().map(|o| o.name()).collect();
    let have_out: Vec<&str> = session.outputs().iter().map(|o| o.name()).collect();
    for (what, want, have) in [("input", inputs, &have_in), ("output", outputs, &have_out)] {
        for w in want {
            if !have.contains(w) {
                return Err(RecognitionError::Mismatch {
                    path: path.to_path_buf(),
                    message: format!("no {what} named {w:?} (the model has {have:?})"),
                });
            }
        }
    }
    Ok(())
}

/// The proposal that best matches a target class.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetScore {
    /// Index into the proposals / crops given.
    pub proposal: usize,
    pub class: String,
    pub score: f32,
}

/// The proposal whose score for the class `target` names is highest, if that score is at least
/// `threshold`; `None` for an unknown word or when no proposal scores high enough.
/// `scores[i]` are proposal i's (class, score) pairs (as [`TargetRecognizer::classify`] gives).
pub fn match_target(
    target: &str,
    classes: &[String],
    scores: &[Vec<(String, f32)>],
    threshold: f32,
) -> Option<TargetScore> {
    let class = resolve_class(target, classes)?;
    let mut best: Option<TargetScore> = None;
    for (i, s) in scores.iter().enumerate() {
        let Some((_, p)) = s.iter().find(|(c, _)| *c == class) else {
            continue;
        };
        if *p >= threshold && best.as_ref().is_none_or(|b| *p > b.score) {
            best = Some(TargetScore {
                proposal: i,
                class: class.clone(),
                score: *p,
            });
        }
    }
    best
}

// ------------------------------------------------------------------------------------------------
// The detector interface

/// A colour image: `width * height * 3` bytes, row-major RGB8.
#[derive(Debug, Clone, Copy)]
pub struct RgbImage<'a> {
    pub rgb: &'a [u8],
    pub width: u32,
    pub height: u32,
}

impl RgbImage<'_> {
    fn check(&self) -> Result<(), RecognitionError> {
        // saturating: a size from a message is untrusted, and no buffer holds usize::MAX bytes
        let expected = (self.width as usize)
            .saturating_mul(self.height as usize)
            .saturating_mul(3);
        if self.rgb.len() != expected || expected == 0 {
            return Err(RecognitionError::ImageSize {
                got: self.rgb.len(),
                expected,
                width: self.width,
                height: self.height,
            });
        }
        Ok(())
    }
}

/// Where the target is.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetMatch {
    /// The proposal (index into the boxes given) that is the target; `None` when an open-vocabulary
    /// detector's box overlaps no proposal.
    pub proposal: Option<usize>,
    /// The target's box in the image (the proposal's box, or the detector's own).
    pub bbox: PixelBox,
    /// The class or query that matched.
    pub label: String,
    pub score: f32,
}

/// Finds a task's target, named by a word or phrase, in a colour image with class-agnostic proposals.
pub trait TargetDetector {
    /// The best match for `target` among `proposals`, or `None` when the target word is unknown to
    /// the detector or nothing scores above its threshold.
    fn find_target(
        &mut self,
        image: &RgbImage<'_>,
        proposals: &[PixelBox],
        target: &str,
    ) -> Result<Option<TargetMatch>, RecognitionError>;
}

// ------------------------------------------------------------------------------------------------
// The crop classifier

#[derive(Debug, Clone, Deserialize)]
struct TensorSpec {
    name: String,
    shape: Vec<serde_json::Value>,
    #[serde(default)]
    layout: Option<String>,
    #[serde(default)]
    dtype: Option<String>,
    #[serde(default)]
    colour: Option<String>,
    #[serde(default)]
    mean: Option<[f32; 3]>,
    #[serde(default)]
    std: Option<[f32; 3]>,
    #[serde(default)]
    kind: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
struct CropSpec {
    size: u32,
    margin: f64,
    min_side: u32,
    pad_rgb: [u8; 3],
}

/// `metadata.json` of a classifier model directory (unknown keys are allowed: accuracy, golden ...).
#[derive(Debug, Clone, Deserialize)]
struct ClassifierMetadata {
    schema: String,
    model: String,
    /// The int8 file (`python -m target_classifier quantize`), same inputs and outputs.
    #[serde(default)]
    int8: Option<Int8Spec>,
    classes: Vec<String>,
    input: TensorSpec,
    output: TensorSpec,
    crop: CropSpec,
}

#[derive(Debug, Clone, Deserialize)]
struct Int8Spec {
    model: String,
}

/// Which of a classifier directory's ONNX files to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// `model`: the float32 export.
    Fp32,
    /// `int8.model`: the statically quantised file (about 3x faster on CPUs with VNNI; its
    /// accuracy beside the fp32 one is in `metadata.json`). An error when the directory has none.
    Int8,
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Precision::Fp32 => "fp32",
            Precision::Int8 => "int8",
        })
    }
}

pub const CLASSIFIER_SCHEMA: &str = "affgrasp-target-classifier/1";
pub const CLASSIFIER_METADATA: &str = "metadata.json";

/// The closed-vocabulary crop classifier. [`TargetRecognizer::load`] a model directory (see the
/// module documentation), then [`classify`](Self::classify) crops or
/// [`find_target`](TargetDetector::find_target) in an image.
pub struct TargetRecognizer {
    session: Session,
    classes: Vec<String>,
    input_name: String,
    output_name: String,
    mean: [f32; 3],
    std: [f32; 3],
    crop: CropParams,
    /// Smallest softmax score for the target's class that counts as a match (default 0.5).
    pub threshold: f32,
}

impl std::fmt::Debug for TargetRecognizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TargetRecognizer")
            .field("classes", &self.classes)
            .field("input", &self.input_name)
            .field("output", &self.output_name)
            .field("crop", &self.crop)
            .field("threshold", &self.threshold)
            .finish()
    }
}

impl TargetRecognizer {
    pub const DEFAULT_THRESHOLD: f32 = 0.5;

    /// Loads `model_dir/metadata.json` and the fp32 ONNX model it names (2 intra-op threads).
    pub fn load(model_dir: impl AsRef<Path>) -> Result<Self, RecognitionError> {
        Self::load_with(model_dir, 2, Precision::Fp32)
    }

    pub fn load_with(
        model_dir: impl AsRef<Path>,
        threads: usize,
        precision: Precision,
    ) -> Result<Self, RecognitionError> {
        let dir = model_dir.as_ref();
        let meta: ClassifierMetadata = read_json(dir, CLASSIFIER_METADATA)?;
        let meta_path = dir.join(CLASSIFIER_METADATA);
        let bad = |message: String| RecognitionError::Metadata {
            path: meta_path.clone(),
            message,
        };
        if meta.schema != CLASSIFIER_SCHEMA {
            return Err(bad(format!(
                "schema {:?}, expected {CLASSIFIER_SCHEMA:?}",
                meta.schema
            )));
        }
        if meta.classes.is_empty() {
            return Err(bad("no classes".into()));
        }
        let mut sorted = meta.classes.clone();
        sorted.sort();
        sorted.dedup();
        if sorted.len() != meta.classes.len() {
            return Err(bad("duplicate class names".into()));
        }
        let size = meta.crop.size;
        let dims: Vec<Option<i64>> = meta.input.shape.iter().map(|v| v.as_i64()).collect();
        if dims.len() != 4
            || dims[1] != Some(3)
            || dims[2] != Some(i64::from(size))
            || dims[3] != Some(i64::from(size))
        {
            return Err(bad(format!(
                "input shape {:?} is not [batch, 3, {size}, {size}] (crop size {size})",
                meta.input.shape
            )));
        }
        for (what, got, want) in [
            ("input layout", meta.input.layout.as_deref(), "NCHW"),
            ("input dtype", meta.input.dtype.as_deref(), "float32"),
            ("input colour", meta.input.colour.as_deref(), "RGB"),
            ("output kind", meta.output.kind.as_deref(), "logits"),
        ] {
            if got.is_some_and(|g| g != want) {
                return Err(bad(format!(
                    "{what} {got:?} is not supported (only {want})"
                )));
            }
        }
        let (Some(mean), Some(std)) = (meta.input.mean, meta.input.std) else {
            return Err(bad("input mean and std are required".into()));
        };
        if std.iter().any(|s| !(s.is_finite() && *s > 0.0)) || mean.iter().any(|m| !m.is_finite()) {
            return Err(bad("input std must be positive and mean finite".into()));
        }
        let crop = CropParams {
            size,
            margin: meta.crop.margin,
            min_side: meta.crop.min_side,
            pad_rgb: meta.crop.pad_rgb,
        };
        if size == 0 || crop.margin.is_nan() || crop.margin < 0.0 {
            return Err(bad(
                "crop size must be positive and margin non-negative".into()
            ));
        }
        let file = match (precision, &meta.int8) {
            (Precision::Fp32, _) => &meta.model,
            (Precision::Int8, Some(q)) => &q.model,
            (Precision::Int8, None) => {
                return Err(bad(
                    "no `int8` model (make one with `python -m target_classifier quantize`, \
                     or run at precision fp32)"
                        .into(),
                ))
            }
        };
        let (session, path) = open_session(dir, file, threads)?;
        require_names(&session, &path, &[&meta.input.name], &[&meta.output.name])?;
        if let Some(out) = session
            .outputs()
            .iter()
            .find(|o| o.name() == meta.output.name)
        {
            if let Some(shape) = out.dtype().tensor_shape() {
                let n = shape.len();
                let last = if n > 0 { shape[n - 1] } else { -1 };
                if n != 2 || (last >= 0 && last as usize != meta.classes.len()) {
                    return Err(RecognitionError::Mismatch {
                        path,
                        message: format!(
                            "output {:?} has shape {:?}, expected [batch, {}]",
                            meta.output.name,
                            &shape[..],
                            meta.classes.len()
                        ),
                    });
                }
            }
        }
        Ok(TargetRecognizer {
            session,
            classes: meta.classes,
            input_name: meta.input.name,
            output_name: meta.output.name,
            mean,
            std,
            crop,
            threshold: Self::DEFAULT_THRESHOLD,
        })
    }

    /// Class names in the model's output order.
    pub fn classes(&self) -> &[String] {
        &self.classes
    }

    /// The crop rule the model was trained with: use it to cut the crops given to
    /// [`classify`](Self::classify).
    pub fn crop_params(&self) -> &CropParams {
        &self.crop
    }

    /// The model input for `size x size` RGB crops: N x 3 x size x size, `(v / 255 - mean) / std`.
    pub fn preprocess(&self, crops: &[&[u8]]) -> Result<Array4<f32>, RecognitionError> {
        let s = self.crop.size as usize;
        let plane = s * s;
        let mut data = vec![0f32; crops.len() * 3 * plane];
        for (i, rgb) in crops.iter().enumerate() {
            if rgb.len() != 3 * plane {
                return Err(RecognitionError::CropSize {
                    index: i,
                    got: rgb.len(),
                    expected: 3 * plane,
                    size: self.crop.size,
                });
            }
            let dst = &mut data[i * 3 * plane..(i + 1) * 3 * plane];
            for (p, px) in rgb.chunks_exact(3).enumerate() {
                for c in 0..3 {
                    dst[c * plane + p] = (f32::from(px[c]) / 255.0 - self.mean[c]) / self.std[c];
                }
            }
        }
        Array4::from_shape_vec((crops.len(), 3, s, s), data).map_err(inference)
    }

    /// Raw logits (N x classes) for a preprocessed input.
    pub fn logits(&mut self, input: &Array4<f32>) -> Result<Array2<f32>, RecognitionError> {
        if input.shape()[0] == 0 {
            return Ok(Array2::zeros((0, self.classes.len())));
        }
        let tensor = TensorRef::from_array_view(input).map_err(inference)?;
        let outputs = self
            .session
            .run(ort::inputs![self.input_name.as_str() => tensor])
            .map_err(inference)?;
        let name = self.output_name.clone();
        let value = outputs.get(&name).ok_or_else(|| RecognitionError::Output {
            name: name.clone(),
            message: "missing".into(),
        })?;
        let view: ArrayViewD<'_, f32> = value.try_extract_array::<f32>().map_err(inference)?;
        let arr = view
            .into_dimensionality::<Ix2>()
            .map_err(|e| RecognitionError::Output {
                name: name.clone(),
                message: e.to_string(),
            })?;
        if arr.shape() != [input.shape()[0], self.classes.len()] {
            return Err(RecognitionError::Output {
                name,
                message: format!(
                    "shape {:?}, expected [{}, {}]",
                    arr.shape(),
                    input.shape()[0],
                    self.classes.len()
                ),
            });
        }
        Ok(arr.to_owned())
    }

    /// Classify mid-grey crops once for each batch size 1..=`max_batch`, so that the first task
    /// does not pay ONNX Runtime's first-run costs (allocations, per-shape memory plans).
    pub fn warm_up(&mut self, max_batch: usize) -> Result<(), RecognitionError> {
        let s = self.crop.size as usize;
        let grey = vec![128u8; s * s * 3];
        for n in 1..=max_batch {
            self.classify_rgb(&vec![grey.as_slice(); n])?;
        }
        Ok(())
    }

    /// Softmax scores per class (in [`classes`](Self::classes) order) for each crop, in one batch.
    /// Crops must be `crop_params().size` square (their depth is not used).
    pub fn classify(
        &mut self,
        crops: &[Crop],
    ) -> Result<Vec<Vec<(String, f32)>>, RecognitionError> {
        let rgb: Vec<&[u8]> = crops.iter().map(|c| c.rgb.as_slice()).collect();
        self.classify_rgb(&rgb)
    }

    /// As [`classify`](Self::classify), for bare `size x size x 3` RGB buffers.
    pub fn classify_rgb(
        &mut self,
        crops: &[&[u8]],
    ) -> Result<Vec<Vec<(String, f32)>>, RecognitionError> {
        let x = self.preprocess(crops)?;
        let logits = self.logits(&x)?;
        Ok(logits
            .rows()
            .into_iter()
            .map(|row| {
                let m = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                let e: Vec<f32> = row.iter().map(|v| (v - m).exp()).collect();
                let z: f32 = e.iter().sum();
                self.classes
                    .iter()
                    .cloned()
                    .zip(e.iter().map(|v| v / z))
                    .collect()
            })
            .collect())
    }

    /// [`match_target`] with this model's classes and [`threshold`](Self::threshold).
    pub fn match_target(&self, target: &str, scores: &[Vec<(String, f32)>]) -> Option<TargetScore> {
        match_target(target, &self.classes, scores, self.threshold)
    }

    /// Cuts the crop of every box with the model's crop rule.
    pub fn crops(
        &self,
        image: &RgbImage<'_>,
        boxes: &[PixelBox],
    ) -> Result<Vec<Crop>, RecognitionError> {
        image.check()?;
        boxes
            .iter()
            .map(|b| {
                crop_rgbd(image.rgb, None, image.width, image.height, *b, &self.crop)
                    .map_err(Into::into)
            })
            .collect()
    }
}

impl TargetDetector for TargetRecognizer {
    fn find_target(
        &mut self,
        image: &RgbImage<'_>,
        proposals: &[PixelBox],
        target: &str,
    ) -> Result<Option<TargetMatch>, RecognitionError> {
        if resolve_class(target, &self.classes).is_none() || proposals.is_empty() {
            return Ok(None);
        }
        let crops = self.crops(image, proposals)?;
        let scores = self.classify(&crops)?;
        Ok(self.match_target(target, &scores).map(|m| TargetMatch {
            proposal: Some(m.proposal),
            bbox: proposals[m.proposal],
            label: m.class,
            score: m.score,
        }))
    }
}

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
    fn match_target_takes_the_best_proposal_above_threshold() {
        let c: Vec<String> = ["knife", "cake", "bowl"].map(String::from).to_vec();
        let s =
            |cake: f32, knife: f32| vec![("cake".to_string(), cake), ("knife".to_string(), knife)];
        let scores = vec![s(0.2, 0.7), s(0.9, 0.05), s(0.6, 0.1)];
        let m = match_target("cake", &c, &scores, 0.5).unwrap();
        assert_eq!((m.proposal, m.class.as_str()), (1, "cake"));
        assert_eq!(match_target("knife", &c, &scores, 0.5).unwrap().proposal, 0);
        assert_eq!(match_target("knife", &c, &scores, 0.8), None);
        assert_eq!(match_target("unicorn", &c, &scores, 0.0), None);
        assert_eq!(match_target("cake", &c, &[], 0.0), None);
    }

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

    #[test]
    fn the_runtime_is_found() {
        // the tests run with the cell venv (scripts/test.sh): a run without it fails here; what
        // a missing runtime says is affgrasp_cell::onnx_runtime's test
        onnx_runtime_library().unwrap_or_else(|e| {
            panic!("{e} (run the tests through scripts/test.sh, which sets AFFGRASP_VENV)")
        });
    }
}
