//! Pseudo-labels against ground truth: each written crop is compared with the simulator's part
//! labels of the same frame cut the same way (`egoclips`: `gt/<video_id>/frame_<n>.png`, 0 = not
//! the tool, k = AFFORDANCES[k - 1]). Two figures: IoU of the graspable and of the functional
//! part (any functional affordance) and their mean; and the release's mIoU over the affordance
//! classes that occur.

use std::path::{Path, PathBuf};

use opencv::core::Mat;
use opencv::imgproc;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

use crate::geometry::BoxPx;
use crate::output::cut;

#[derive(Debug, thiserror::Error)]
pub enum ScoreError {
    #[error("{path}: {reason}")]
    Bad { path: PathBuf, reason: String },
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

#[derive(Debug, Deserialize)]
struct Sample {
    id: String,
    video_id: String,
    frame: u32,
    crop_box: BoxPx,
    #[serde(default)]
    functional_source: String,
}

#[derive(Debug, Deserialize)]
struct Index {
    samples: Vec<Sample>,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Scores {
    pub samples: usize,
    pub iou_graspable: f64,
    pub iou_functional: f64,
    /// mean of the two above, in percent
    pub miou_parts: f64,
    /// the release's metric: mean IoU over the affordance classes that occur in the ground truth
    pub miou_classes: f64,
    pub per_class: Vec<(String, f64)>,
    /// mean of the two part IoUs per functional-point source
    pub by_source: Vec<(String, usize, f64)>,
}

fn read_u8(path: &Path) -> Result<Mat, ScoreError> {
    let m = opencv::imgcodecs::imread(path, opencv::imgcodecs::IMREAD_UNCHANGED)?;
    if m.empty() {
        return Err(ScoreError::Bad {
            path: path.to_path_buf(),
            reason: "missing or does not decode".into(),
        });
    }
    Ok(m)
}

fn iou(conf: &[[u64; 3]; 3], k: usize) -> f64 {
    let tp = conf[k][k] as f64;
    let fp: f64 = (0..3).filter(|&i| i != k).map(|i| conf[i][k] as f64).sum();
    let fneg: f64 = (0..3).filter(|&j| j != k).map(|j| conf[k][j] as f64).sum();
    if tp + fp + fneg == 0.0 {
        0.0
    } else {
        tp / (tp + fp + fneg)
    }
}

/// Scores `crops` against `gt`. With `gt_crops_out`, also writes the same crops with their
/// ground-truth labels (a crops folder of the same layout: the GAT trained on it is the
/// hand-labelled reference for the GAT trained on the pseudo-labels).
pub fn score(crops: &Path, gt: &Path, gt_crops_out: Option<&Path>) -> Result<Scores, ScoreError> {
    let ip = crops.join("index.json");
    let text = std::fs::read_to_string(&ip).map_err(|e| ScoreError::Bad {
        path: ip.clone(),
        reason: e.to_string(),
    })?;
    let index: Index = serde_json::from_str(&text).map_err(|e| ScoreError::Bad {
        path: ip.clone(),
        reason: e.to_string(),
    })?;
    let mut conf3 = [[0u64; 3]; 3]; // [gt][pred]: background, graspable, functional
    let mut conf9 = vec![[0u64; 9]; 9];
    let mut by_source: std::collections::BTreeMap<String, [[u64; 3]; 3]> = Default::default();
    let part = |v: u8| match v {
        0 => 0usize,
        1 => 1,
        _ => 2,
    };
    for s in &index.samples {
        let pred = read_u8(&crops.join("label").join(format!("{}.png", s.id)))?;
        let g = read_u8(
            &gt.join(&s.video_id)
                .join(format!("frame_{:010}.png", s.frame)),
        )?;
        let g = cut(&g, &s.crop_box, pred.cols(), imgproc::INTER_NEAREST)?;
        if let Some(out) = gt_crops_out {
            write_gt_crop(crops, out, &s.id, &g)?;
        }
        let (pb, gb) = (pred.data_bytes()?, g.data_bytes()?);
        let src = by_source.entry(s.functional_source.clone()).or_default();
        for (p, t) in pb.iter().zip(gb) {
            conf3[part(*t)][part(*p)] += 1;
            src[part(*t)][part(*p)] += 1;
            conf9[(*t as usize).min(8)][(*p as usize).min(8)] += 1;
        }
    }
    if let Some(out) = gt_crops_out {
        let mut v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| ScoreError::Bad {
                path: ip.clone(),
                reason: e.to_string(),
            })?;
        v["label"] = serde_json::json!("uint8 PNG, 0 = background, k = classes[k-1] (simulator ground truth of the same crops)");
        let p = out.join("index.json");
        std::fs::write(&p, serde_json::to_string_pretty(&v).unwrap_or_default()).map_err(|e| {
            ScoreError::Bad {
                path: p.clone(),
                reason: e.to_string(),
            }
        })?;
    }
    let (ig, ifn) = (iou(&conf3, 1), iou(&conf3, 2));
    let mut per_class = Vec::new();
    #[allow(clippy::needless_range_loop)] // k indexes rows and columns of the confusion matrix
    for k in 1..9 {
        let gt_k: u64 = conf9[k].iter().sum();
        if gt_k == 0 {
            continue;
        }
        let tp = conf9[k][k] as f64;
        let fp: f64 = (0..9).filter(|&i| i != k).map(|i| conf9[i][k] as f64).sum();
        per_class.push((
            crate::vocab::AFFORDANCES[k - 1].to_string(),
            100.0 * tp / (gt_k as f64 + fp),
        ));
    }
    let miou_classes = if per_class.is_empty() {
        0.0
    } else {
        per_class.iter().map(|(_, v)| v).sum::<f64>() / per_class.len() as f64
    };
    Ok(Scores {
        samples: index.samples.len(),
        iou_graspable: 100.0 * ig,
        iou_functional: 100.0 * ifn,
        miou_parts: 50.0 * (ig + ifn),
        miou_classes,
        per_class,
        by_source: by_source
            .iter()
            .map(|(k, c)| {
                (
                    k.clone(),
                    index
                        .samples
                        .iter()
                        .filter(|s| &s.functional_source == k)
                        .count(),
                    50.0 * (iou(c, 1) + iou(c, 2)),
                )
            })
            .collect(),
    })
}

fn write_gt_crop(crops: &Path, out: &Path, id: &str, label: &Mat) -> Result<(), ScoreError> {
    let io = |path: PathBuf, e: std::io::Error| ScoreError::Bad {
        path,
        reason: e.to_string(),
    };
    for sub in ["rgb", "depth", "label"] {
        std::fs::create_dir_all(out.join(sub)).map_err(|e| io(out.join(sub), e))?;
    }
    for sub in ["rgb", "depth"] {
        let (from, to) = (
            crops.join(sub).join(format!("{id}.png")),
            out.join(sub).join(format!("{id}.png")),
        );
        std::fs::copy(&from, &to).map_err(|e| io(from.clone(), e))?;
    }
    let p = out.join("label").join(format!("{id}.png"));
    if !opencv::imgcodecs::imwrite(&p, label, &opencv::core::Vector::new())? {
        return Err(ScoreError::Bad {
            path: p,
            reason: "could not write".into(),
        });
    }
    Ok(())
}

impl Scores {
    pub fn table(&self) -> String {
        let mut s = format!(
            "{} crops: graspable IoU {:.1}, functional IoU {:.1}, mIoU (graspable, functional) {:.1}; mIoU over affordance classes {:.1}\n",
            self.samples, self.iou_graspable, self.iou_functional, self.miou_parts, self.miou_classes
        );
        for (k, v) in &self.per_class {
            s.push_str(&format!("  {k:<8} IoU {v:.1}\n"));
        }
        for (k, n, v) in &self.by_source {
            s.push_str(&format!(
                "  functional point from {k}: {n} crops, mIoU {v:.1}\n"
            ));
        }
        s
    }
}
