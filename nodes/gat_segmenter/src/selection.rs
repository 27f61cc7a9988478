//! From GAT score maps of every candidate's crop to the object chosen for a task, with its
//! graspable and functional parts in full-image coordinates. No DDS, no model: plain data in.
//!
//! The score of an object for an affordance is the mean GAT score of that affordance over the
//! object's pixels that decode to it (score >= tau and the largest of all affordances), taken
//! only when at least `min_area` of the object's pixels decode to it (else 0): how certain the
//! model is about the area it would use. The object with the highest score is chosen.

use affgrasp_core::rgbd_crop::CropWindow;
use affgrasp_core::task::Affordance;
use affgrasp_core::vocabulary::library_class;

use crate::model::{LabelMap, ScoreMap};

/// One candidate as the segmenter sees it.
pub struct Candidate<'a> {
    /// Full-image mask of the object (from the detector), row-major `width x height`.
    pub mask: &'a [bool],
    /// Bounding box of the mask: (x, y, w, h).
    pub bbox: (u32, u32, u32, u32),
    /// The crop the model saw.
    pub window: CropWindow,
    pub scores: &'a ScoreMap,
    pub labels: &'a LabelMap,
}

/// An object's parts and its score for one affordance.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectParts {
    pub score: f32,
    /// Pixels of the object decoded as the affordance / as `grasp`, full image.
    pub functional: Vec<bool>,
    pub graspable: Vec<bool>,
    pub functional_pixels: usize,
    pub graspable_pixels: usize,
    pub object_pixels: usize,
}

/// The parts of one candidate. `affordance` and `grasp` are channel indices of the model's
/// classes (label k + 1 in the label map).
pub fn object_parts(
    c: &Candidate<'_>,
    width: u32,
    height: u32,
    affordance: usize,
    grasp: usize,
    min_area: usize,
) -> ObjectParts {
    let n = (width as usize) * (height as usize);
    let mut functional = vec![false; n];
    let mut graspable = vec![false; n];
    let (mut sum, mut f_px, mut g_px, mut obj_px) = (0.0f64, 0usize, 0usize, 0usize);
    let (bx, by, bw, bh) = c.bbox;
    let (sw, sh) = (c.scores.width, c.scores.height);
    let channel = c.scores.channel(affordance);
    for v in by..(by + bh).min(height) {
        for u in bx..(bx + bw).min(width) {
            let i = (v as usize) * (width as usize) + u as usize;
            if !c.mask[i] {
                continue;
            }
            obj_px += 1;
            let (cu, cv) = c.window.image_to_crop(f64::from(u), f64::from(v));
            let (cu, cv) = (cu.round(), cv.round());
            if cu < 0.0 || cv < 0.0 || cu as usize >= sw || cv as usize >= sh {
                continue;
            }
            let k = (cv as usize) * sw + cu as usize;
            let label = c.labels.data[k] as usize;
            if label == affordance + 1 {
                functional[i] = true;
                f_px += 1;
                sum += f64::from(channel[k]);
            } else if label == grasp + 1 {
                graspable[i] = true;
                g_px += 1;
            }
        }
    }
    let score = if f_px >= min_area.max(1) {
        (sum / f_px as f64) as f32
    } else {
        0.0
    };
    ObjectParts {
        score,
        functional,
        graspable,
        functional_pixels: f_px,
        graspable_pixels: g_px,
        object_pixels: obj_px,
    }
}

/// Index of the best-scoring object, or None when every score is below `min_score`.
pub fn choose(parts: &[ObjectParts], min_score: f32) -> Option<usize> {
    parts
        .iter()
        .enumerate()
        .filter(|(_, p)| p.score >= min_score && p.score > 0.0)
        .max_by(|a, b| a.1.score.total_cmp(&b.1.score))
        .map(|(i, _)| i)
}

/// Which candidates are worth a crop: not those the detector's classifier names, with at least
/// `min_label_score`, as a kind of the object library that is no tool (a target such as the cake
/// or the hand, a distractor such as a bottle): no such object affords a verb, and the GAT would
/// segment it for nothing. A label outside the library, or one named less confidently, keeps
/// its crop (an unseen tool is the GAT's to judge); `None` keeps every crop, and so does a scene
/// where the rule would keep none. `candidates`: each detection's (label, score).
pub fn worth_segmenting(candidates: &[(&str, f32)], min_label_score: Option<f32>) -> Vec<bool> {
    let Some(min) = min_label_score else {
        return vec![true; candidates.len()];
    };
    let keep: Vec<bool> = (candidates.iter())
        .map(|(label, score)| {
            let no_tool =
                library_class(label).is_some_and(|class| Affordance::of_tool(class).is_none());
            !(no_tool && *score >= min)
        })
        .collect();
    if keep.contains(&true) {
        keep
    } else {
        vec![true; candidates.len()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use affgrasp_core::rgbd_crop::{CropParams, PixelBox};

    /// A 20x10 image, one object filling columns 0..20 of rows 0..10; the crop is the identity
    /// (side 20 -> size 20). Classes: [grasp, cut].
    fn scene(
        label_of: impl Fn(usize) -> u8,
        cut_score: f32,
    ) -> (Vec<bool>, ScoreMap, LabelMap, CropWindow) {
        let (w, h) = (20usize, 20usize);
        let mask: Vec<bool> = (0..w * 10).map(|_| true).collect();
        let mut data = vec![0.0f32; 2 * w * h];
        let mut labels = vec![0u8; w * h];
        for i in 0..w * h {
            labels[i] = label_of(i % w);
            if labels[i] == 2 {
                data[w * h + i] = cut_score;
            }
        }
        let params = CropParams {
            size: 20,
            margin: 0.0,
            min_side: 1,
            pad_rgb: [0; 3],
        };
        let window = CropWindow::around(
            PixelBox {
                x: 0,
                y: 0,
                w: 20,
                h: 10,
            },
            20,
            10,
            &params,
        )
        .unwrap();
        (
            mask,
            ScoreMap {
                channels: 2,
                height: h,
                width: w,
                data,
            },
            LabelMap {
                height: h,
                width: w,
                data: labels,
            },
            window,
        )
    }

    #[test]
    fn functional_area_and_score_follow_the_labels() {
        let (mask, scores, labels, window) = scene(|x| if x < 8 { 1 } else { 2 }, 0.9);
        let c = Candidate {
            mask: &mask,
            bbox: (0, 0, 20, 10),
            window,
            scores: &scores,
            labels: &labels,
        };
        let p = object_parts(&c, 20, 10, 1, 0, 5);
        assert!(p.functional_pixels > 0 && p.graspable_pixels > 0);
        assert!((p.score - 0.9).abs() < 1e-6, "{}", p.score);
        assert!(p.functional[10] && !p.functional[2] && p.graspable[2]);
    }

    #[test]
    fn the_most_certain_object_wins_and_none_below_the_floor() {
        let (m1, s1, l1, w1) = scene(|x| if x < 8 { 1 } else { 2 }, 0.95);
        let (m2, s2, l2, w2) = scene(|x| if x < 8 { 1 } else { 2 }, 0.75);
        let (m3, s3, l3, w3) = scene(|_| 1, 0.0); // no cut area at all
        let parts: Vec<_> = [
            (&m1, &s1, &l1, w1),
            (&m2, &s2, &l2, w2),
            (&m3, &s3, &l3, w3),
        ]
        .into_iter()
        .map(|(m, s, l, w)| {
            let c = Candidate {
                mask: m,
                bbox: (0, 0, 20, 10),
                window: w,
                scores: s,
                labels: l,
            };
            object_parts(&c, 20, 10, 1, 0, 5)
        })
        .collect();
        assert_eq!(parts[2].score, 0.0);
        assert_eq!(choose(&parts, 0.5), Some(0));
        assert_eq!(choose(&parts[1..], 0.8), None);
        assert_eq!(choose(&parts[2..], 0.0), None);
    }

    #[test]
    fn confident_non_tools_are_not_worth_a_crop_and_the_rest_are() {
        let c = [
            ("knife", 0.61),  // a tool, however sure: the GAT's to judge
            ("bottle", 0.99), // a distractor, named surely
            ("bottle", 0.80), // named less surely than the least
            ("cake", 0.95),   // a target kind
            ("hand", 0.90),   // at the least score
            ("gizmo", 0.99),  // outside the library
        ];
        assert_eq!(
            worth_segmenting(&c, Some(0.9)),
            [true, false, true, false, false, true]
        );
        assert_eq!(worth_segmenting(&c, None), [true; 6]);
        // a scene the rule would empty keeps every crop
        assert_eq!(
            worth_segmenting(&[("bottle", 0.99), ("box", 0.95)], Some(0.9)),
            [true, true]
        );
        assert!(worth_segmenting(&[], Some(0.9)).is_empty());
    }
}
