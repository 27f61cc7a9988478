//! Segmentation metrics as the paper's release defines them (shared/notes/reference.md).
//!
//! One confusion matrix over all evaluated pixels (rows: ground truth, columns: prediction;
//! class 0 = background). Means run over the affordance classes (1..n) that occur in the ground
//! truth; background is excluded:
//! - IoU_k = TP / (TP + FP + FN), mIoU = mean IoU_k;
//! - F1_k = 2 P R / (P + R), P = TP / (TP + FP) (0 when the class is never predicted),
//!   R = TP / (TP + FN); F1_k = 0 when P + R = 0; F1 = mean F1_k;
//! - Acc = mean R_k (per-class accuracy).
//!
//! The Python training package (`gat_training.metrics`) implements the same definitions.

use serde::Serialize;

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfusionMatrix {
    n: usize,
    counts: Vec<u64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassScores {
    pub iou: f64,
    pub f1: f64,
    pub acc: f64,
    pub precision: f64,
    pub gt_pixels: u64,
    pub pred_pixels: u64,
    pub occurs: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scores {
    pub miou: f64,
    pub f1: f64,
    pub acc: f64,
    /// Affordance classes 1..n (index 0 here is class 1).
    pub per_class: Vec<ClassScores>,
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum MetricsError {
    #[error("ground truth has {gt} pixels, prediction {pred}")]
    SizeMismatch { gt: usize, pred: usize },
    #[error("label {label} out of range 0..{n}")]
    LabelOutOfRange { label: u8, n: usize },
}

impl ConfusionMatrix {
    /// `n` classes including background (class 0).
    pub fn new(n: usize) -> Self {
        Self {
            n,
            counts: vec![0; n * n],
        }
    }

    pub fn from_counts(n: usize, counts: Vec<u64>) -> Option<Self> {
        (counts.len() == n * n).then_some(Self { n, counts })
    }

    pub fn classes(&self) -> usize {
        self.n
    }

    pub fn get(&self, gt: usize, pred: usize) -> u64 {
        self.counts[gt * self.n + pred]
    }

    pub fn counts(&self) -> &[u64] {
        &self.counts
    }

    pub fn add(&mut self, gt: &[u8], pred: &[u8]) -> Result<(), MetricsError> {
        if gt.len() != pred.len() {
            return Err(MetricsError::SizeMismatch {
                gt: gt.len(),
                pred: pred.len(),
            });
        }
        for (&g, &p) in gt.iter().zip(pred) {
            for l in [g, p] {
                if usize::from(l) >= self.n {
                    return Err(MetricsError::LabelOutOfRange {
                        label: l,
                        n: self.n,
                    });
                }
            }
            self.counts[usize::from(g) * self.n + usize::from(p)] += 1;
        }
        Ok(())
    }

    pub fn merge(&mut self, other: &ConfusionMatrix) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
    }

    pub fn scores(&self) -> Scores {
        let n = self.n;
        let mut per_class = Vec::with_capacity(n.saturating_sub(1));
        for k in 1..n {
            let tp = self.get(k, k);
            let gt: u64 = (0..n).map(|p| self.get(k, p)).sum();
            let pr: u64 = (0..n).map(|g| self.get(g, k)).sum();
            let union = gt + pr - tp;
            let iou = if union > 0 {
                tp as f64 / union as f64
            } else {
                f64::NAN
            };
            let precision = if pr > 0 { tp as f64 / pr as f64 } else { 0.0 };
            let recall = if gt > 0 {
                tp as f64 / gt as f64
            } else {
                f64::NAN
            };
            let f1 = if gt == 0 {
                f64::NAN
            } else if precision + recall > 0.0 {
                2.0 * precision * recall / (precision + recall)
            } else {
                0.0
            };
            per_class.push(ClassScores {
                iou,
                f1,
                acc: recall,
                precision,
                gt_pixels: gt,
                pred_pixels: pr,
                occurs: gt > 0,
            });
        }
        let occ: Vec<&ClassScores> = per_class.iter().filter(|c| c.occurs).collect();
        let mean = |f: fn(&ClassScores) -> f64| {
            if occ.is_empty() {
                f64::NAN
            } else {
                occ.iter().map(|c| f(c)).sum::<f64>() / occ.len() as f64
            }
        };
        Scores {
            miou: mean(|c| c.iou),
            f1: mean(|c| c.f1),
            acc: mean(|c| c.acc),
            per_class,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn perfect_prediction_scores_one() {
        let mut cm = ConfusionMatrix::new(3);
        cm.add(&[0, 1, 1, 2, 2, 2], &[0, 1, 1, 2, 2, 2])
            .expect("same size");
        let s = cm.scores();
        assert!(close(s.miou, 1.0) && close(s.f1, 1.0) && close(s.acc, 1.0));
    }

    #[test]
    fn known_confusion_matrix() {
        // rows gt, cols pred; classes bg, A, B
        //        bg  A  B
        // bg     50  5  0
        // A       5 30  5
        // B       0 10 20
        let cm = ConfusionMatrix::from_counts(3, vec![50, 5, 0, 5, 30, 5, 0, 10, 20]).expect("3x3");
        let s = cm.scores();
        // A: tp 30, gt 40, pred 45 -> IoU 30/55, P 30/45, R 30/40
        // B: tp 20, gt 30, pred 25 -> IoU 20/35, P 20/25, R 20/30
        let (ia, ib) = (30.0 / 55.0, 20.0 / 35.0);
        let (pa, ra, pb, rb) = (30.0 / 45.0, 30.0 / 40.0, 20.0 / 25.0, 20.0 / 30.0);
        let f = |p: f64, r: f64| 2.0 * p * r / (p + r);
        assert!(close(s.miou, (ia + ib) / 2.0));
        assert!(close(s.f1, (f(pa, ra) + f(pb, rb)) / 2.0));
        assert!(close(s.acc, (ra + rb) / 2.0));
        assert!(close(s.per_class[0].precision, pa));
    }

    #[test]
    fn absent_classes_are_left_out_and_unpredicted_classes_score_zero() {
        // classes bg, A, B, C: C never occurs (left out of the means); B occurs but is never predicted
        //        bg  A  B  C
        // bg     10  0  0  2
        // A       0  8  0  0
        // B       4  0  0  0
        // C       0  0  0  0
        let cm =
            ConfusionMatrix::from_counts(4, vec![10, 0, 0, 2, 0, 8, 0, 0, 4, 0, 0, 0, 0, 0, 0, 0])
                .expect("4x4");
        let s = cm.scores();
        assert!(!s.per_class[2].occurs);
        assert!(close(s.per_class[1].f1, 0.0) && close(s.per_class[1].iou, 0.0));
        assert!(close(s.miou, 0.5) && close(s.f1, 0.5) && close(s.acc, 0.5));
    }

    #[test]
    fn bad_input_is_an_error() {
        let mut cm = ConfusionMatrix::new(3);
        assert_eq!(
            cm.add(&[0, 1], &[0]),
            Err(MetricsError::SizeMismatch { gt: 2, pred: 1 })
        );
        assert_eq!(
            cm.add(&[3], &[0]),
            Err(MetricsError::LabelOutOfRange { label: 3, n: 3 })
        );
    }
}
