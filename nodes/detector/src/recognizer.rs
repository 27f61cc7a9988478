//! What names the detector's proposals, as its configuration picks it (`recognizer`): the crop
//! classifier the cell ships, or an open-vocabulary detector exported to ONNX that a user brings
//! (`model_dir` then holds `open_vocab.json` and its model; see [`OpenVocabDetector`]).

use std::collections::BTreeMap;
use std::path::Path;

use affgrasp_core::rgbd_crop::PixelBox;
use serde::Deserialize;

use crate::detect::DetectError;
use crate::recognition::{
    box_iou, OpenVocabDetector, Precision, RecognitionError, RgbImage, TargetDetector,
    TargetRecognizer,
};

/// The `recognizer` parameter.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecognizerKind {
    /// The closed-vocabulary crop classifier (`training/target_classifier`).
    #[default]
    Classifier,
    /// An OWL-ViT-style open-vocabulary detector: its query table is its vocabulary.
    OpenVocab,
}

/// Per proposal, its (class, score) pairs.
pub type Labels = Vec<Vec<(String, f32)>>;

/// The loaded recognizer.
#[derive(Debug)]
pub enum Recognizer {
    Classifier {
        model: TargetRecognizer,
        precision: Precision,
    },
    OpenVocab(OpenVocabDetector),
}

impl Recognizer {
    pub fn load(
        kind: RecognizerKind,
        model_dir: &Path,
        threads: usize,
        precision: Precision,
    ) -> Result<Self, RecognitionError> {
        Ok(match kind {
            RecognizerKind::Classifier => Recognizer::Classifier {
                model: TargetRecognizer::load_with(model_dir, threads, precision)?,
                precision,
            },
            RecognizerKind::OpenVocab => Recognizer::OpenVocab(OpenVocabDetector::load(model_dir)?),
        })
    }

    /// For the node's ready line: "22 classes (int8 classifier)", "3 queries (open-vocabulary
    /// detector: ...)".
    pub fn describe(&self) -> String {
        match self {
            Recognizer::Classifier { model, precision } => {
                format!("{} classes ({precision} classifier)", model.classes().len())
            }
            Recognizer::OpenVocab(det) => format!(
                "{} queries (open-vocabulary detector{})",
                det.queries().count(),
                det.description()
                    .map(|d| format!(": {d}"))
                    .unwrap_or_default()
            ),
        }
    }

    /// What [`warm_up`](Self::warm_up) runs, for its log line.
    pub fn warm_up_scope(&self, max_batch: usize) -> String {
        match self {
            Recognizer::Classifier { .. } => format!("batches of 1 to {max_batch} crops"),
            Recognizer::OpenVocab(det) => {
                format!("one image with all {} queries", det.queries().count())
            }
        }
    }

    /// Runs the model once for each batch size up to `max_batch` (the classifier), or once on the
    /// whole query table (the open-vocabulary detector, which sees the whole image each time).
    pub fn warm_up(&mut self, max_batch: usize) -> Result<(), RecognitionError> {
        match self {
            Recognizer::Classifier { model, .. } => model.warm_up(max_batch),
            Recognizer::OpenVocab(det) if max_batch > 0 => {
                let rgb = vec![128u8; 64 * 48 * 3];
                let image = RgbImage {
                    rgb: &rgb,
                    width: 64,
                    height: 48,
                };
                let queries: Vec<String> = det.queries().map(String::from).collect();
                let queries: Vec<&str> = queries.iter().map(String::as_str).collect();
                det.detect(&image, &queries).map(|_| ())
            }
            Recognizer::OpenVocab(_) => Ok(()),
        }
    }

    /// Every proposal's (class, score) pairs. The open-vocabulary detector scores each query once
    /// over the image; a proposal takes, per query, the best score of the boxes that overlap it
    /// by the model's `match_iou` or more (none: the proposal has no pair for that query).
    pub fn label(
        &mut self,
        image: &RgbImage<'_>,
        boxes: &[PixelBox],
    ) -> Result<Labels, DetectError> {
        match self {
            Recognizer::Classifier { model, .. } => {
                let crops = model.crops(image, boxes).map_err(DetectError::Crops)?;
                model.classify(&crops).map_err(DetectError::Classifier)
            }
            Recognizer::OpenVocab(det) => {
                let queries: Vec<String> = det.queries().map(String::from).collect();
                let queries: Vec<&str> = queries.iter().map(String::as_str).collect();
                let found = det
                    .detect(image, &queries)
                    .map_err(DetectError::OpenVocab)?;
                let min_iou = f64::from(det.match_iou());
                Ok(boxes
                    .iter()
                    .map(|b| {
                        let mut best = BTreeMap::<&str, f32>::new();
                        for d in &found {
                            let overlaps = d
                                .pixel_box(image.width, image.height)
                                .is_some_and(|db| box_iou(b, &db) >= min_iou);
                            if overlaps {
                                let s = best.entry(d.query.as_str()).or_insert(d.score);
                                *s = s.max(d.score);
                            }
                        }
                        best.into_iter().map(|(q, s)| (q.to_string(), s)).collect()
                    })
                    .collect())
            }
        }
    }

    /// The proposal that is `target`, if any: the classifier's best score for the word's class
    /// among `labels`; the open-vocabulary detector's best box for the word's query, matched to the
    /// proposal it overlaps.
    pub fn target(
        &mut self,
        image: &RgbImage<'_>,
        boxes: &[PixelBox],
        labels: &Labels,
        target: &str,
    ) -> Result<Option<usize>, DetectError> {
        match self {
            Recognizer::Classifier { model, .. } => {
                Ok(model.match_target(target, labels).map(|m| m.proposal))
            }
            Recognizer::OpenVocab(det) => Ok(det
                .find_target(image, boxes, target)
                .map_err(DetectError::OpenVocab)?
                .and_then(|m| m.proposal)),
        }
    }
}
