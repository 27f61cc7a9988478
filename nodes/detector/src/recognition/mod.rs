//! Recognition of the task's target (and of tools) among class-agnostic proposals.
//!
//! Two implementations of [`TargetDetector`] ([`target`]: the interface and the word-to-class match):
//!
//! - [`TargetRecognizer`]: a closed-vocabulary crop classifier (ImageNet MobileNetV2 + a linear head
//!   over the object library's types, trained on sim-rendered crops by
//!   `training/target_classifier`). Each proposal's box is cut with the crate's crop rule
//!   (`affgrasp_core::rgbd_crop`), classified, and the task's target word is mapped to classes
//!   ([`resolve_class`]: synonyms such as "nail" -> `board_with_nail`, "bread" -> `loaf`).
//! - [`OpenVocabDetector`]: an open-vocabulary detector exported to ONNX (OWL-ViT style), for users
//!   who have such a file (the node's `recognizer: open_vocab`, [`crate::recognizer`]). See its
//!   documentation for the expected inputs and outputs.
//!
//! Both run on ONNX Runtime through `ort` with the runtime library loaded at run time: see
//! [`onnx_runtime_library`] and [`onnx_environment`] (reusable by other nodes).
//!
//! # Classifier model directory
//! `metadata.json` (schema `affgrasp-target-classifier/1`) next to the `.onnx` file it names:
//! `classes`, `input` {`name`, `shape` [batch, 3, S, S], `layout` NCHW, `dtype` float32, `colour`
//! RGB, `mean`, `std`}: the input is `(rgb / 255 - mean) / std` per channel; `output` {`name`,
//! `shape` [batch, classes], `kind` "logits"}; `crop` {`size`, `margin`, `min_side`, `pad_rgb`}.
//!
//! The modules: [`runtime`] (the process's one ONNX Runtime environment, from `affgrasp_core`),
//! [`target`], [`classifier`], [`open_vocab`]; this file holds their errors and model-file loading.

use std::path::{Path, PathBuf};

use ort::session::Session;
use serde::Deserialize;

use affgrasp_core::rgbd_crop::CropError;

pub mod classifier;
pub mod open_vocab;
pub mod runtime;
pub mod target;

pub use classifier::{Precision, TargetRecognizer, CLASSIFIER_METADATA, CLASSIFIER_SCHEMA};
pub use open_vocab::{box_iou, BoxFormat, OpenVocabDetector, ScoreActivation, OPEN_VOCAB_SCHEMA};
pub use runtime::{
    onnx_environment, onnx_runtime_library, RuntimeError, ONNX_RUNTIME_LIBRARY_NAME,
};
pub use target::{match_target, RgbImage, TargetDetector, TargetMatch, TargetScore};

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

pub(crate) fn inference(e: impl std::fmt::Display) -> RecognitionError {
    RecognitionError::Inference(e.to_string())
}

pub(crate) fn read_json<T: for<'de> Deserialize<'de>>(
    dir: &Path,
    file: &str,
) -> Result<T, RecognitionError> {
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

pub(crate) fn open_session(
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

pub(crate) fn require_names(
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
