//! The closed-vocabulary crop classifier ([`TargetRecognizer`]).

use std::path::Path;

use ndarray::{Array2, Array4, ArrayViewD, Ix2};
use ort::session::Session;
use ort::value::TensorRef;
use serde::Deserialize;

/// Which of a classifier directory's ONNX files to run: `model` (fp32) or `int8.model` (the
/// statically quantised file; its accuracy beside the fp32 one is in `metadata.json`; an error
/// when the directory has none).
pub use affgrasp_core::onnx_runtime::Precision;
use affgrasp_core::rgbd_crop::{crop_rgbd, Crop, CropParams, PixelBox};
use affgrasp_core::vocabulary::resolve_class;

use super::target::{match_target, RgbImage, TargetDetector, TargetMatch, TargetScore};
use super::{inference, open_session, read_json, require_names, RecognitionError};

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
