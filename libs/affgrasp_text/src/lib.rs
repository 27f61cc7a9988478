//! Text for the cell, offline: a WordPiece tokenizer, a sentence encoder through ONNX Runtime
//! (all-MiniLM-L6-v2, installed by scripts/text_model.sh), and the task reader that falls back on
//! it for words outside the exact parser's lexicon.

use std::path::PathBuf;

pub mod encoder;
pub mod open_vocabulary;
pub mod wordpiece;

pub use encoder::SentenceEncoder;
pub use open_vocabulary::{Guess, ReadError, Reading, TaskReader};

/// Where scripts/text_model.sh puts the model: `$AFFGRASP_TEXT_MODEL`, else
/// `$AFFGRASP_CACHE/text_model/all-minilm-l6-v2`, `AFFGRASP_CACHE` defaulting to `~/.cache/affgrasp`.
pub fn default_model_dir() -> Option<PathBuf> {
    if let Some(d) = std::env::var_os("AFFGRASP_TEXT_MODEL") {
        return Some(PathBuf::from(d));
    }
    let cache = std::env::var_os("AFFGRASP_CACHE")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/affgrasp")))?;
    Some(cache.join("text_model/all-minilm-l6-v2"))
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum TextModelError {
    #[error("{0}: missing (scripts/text_model.sh installs the model)")]
    Missing(PathBuf),
    #[error("{path}: {reason}")]
    Io { path: PathBuf, reason: String },
    #[error("{path}: not a WordPiece vocabulary: {reason}")]
    BadVocabulary { path: PathBuf, reason: String },
    #[error("{0}")]
    Runtime(String),
    #[error("{path}: ONNX Runtime cannot use the model: {reason}")]
    Model { path: PathBuf, reason: String },
    #[error("encoding failed: {0}")]
    Inference(String),
}
