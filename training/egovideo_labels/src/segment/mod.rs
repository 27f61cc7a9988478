//! Promptable segmentation behind one trait: a box and/or positive and negative points in, a
//! binary mask of the frame out. Implementations: [`grabcut::GrabCutSegmenter`] (OpenCV GrabCut
//! seeded by the prompts), [`geodesic::GeodesicSegmenter`] (GrabCut for the object, a
//! colour-weighted geodesic split for the parts: the offline default, measured better) and
//! [`sam::SamSegmenter`] (a SAM / EfficientSAM style encoder + prompt decoder exported to ONNX,
//! for users who have those files).

pub mod geodesic;
pub mod grabcut;
pub mod sam;

use opencv::core::Mat;

use crate::geometry::{BoxPx, Mask, Pt};

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Prompt {
    pub boxes: Option<BoxPx>,
    pub positive: Vec<Pt>,
    pub negative: Vec<Pt>,
}

impl Prompt {
    pub fn from_box(b: BoxPx) -> Self {
        Self {
            boxes: Some(b),
            ..Default::default()
        }
    }
    pub fn points(b: BoxPx, positive: Vec<Pt>, negative: Vec<Pt>) -> Self {
        Self {
            boxes: Some(b),
            positive,
            negative,
        }
    }
}

/// One frame to segment: the image (8-bit BGR) and a key naming it, so an implementation may cache
/// per-frame work (SAM's image embedding) across prompts.
pub struct FrameRef<'a> {
    pub key: &'a str,
    pub image: &'a Mat,
}

#[derive(Debug, thiserror::Error)]
pub enum SegmentError {
    #[error("prompt has neither a box nor a positive point")]
    EmptyPrompt,
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
    #[error("model {path}: {reason}")]
    Model { path: String, reason: String },
    #[error("ONNX Runtime: {0}")]
    Runtime(String),
}

pub trait PromptSegmenter {
    fn name(&self) -> &str;
    fn segment(&mut self, frame: &FrameRef<'_>, prompt: &Prompt) -> Result<Mask, SegmentError>;
}
