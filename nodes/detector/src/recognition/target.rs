//! The detector interface: a task's target word matched to a class, in a colour image with
//! class-agnostic proposals.

use affgrasp_core::rgbd_crop::PixelBox;
use affgrasp_core::vocabulary::resolve_class;

use super::RecognitionError;

/// The proposal that best matches a target class.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetScore {
    /// Index into the proposals / crops given.
    pub proposal: usize,
    pub class: String,
    pub score: f32,
}

/// The proposal whose score for the class `target` names is highest among those that are that
/// class: whose score for it is at least `threshold`, or is their best score (a crop the
/// classifier calls a bowl at 0.46, with every other class below, is a bowl); `None` for an
/// unknown word or when no proposal is the class.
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
        let top = s.iter().all(|(_, q)| q <= p);
        if (*p >= threshold || top) && best.as_ref().is_none_or(|b| *p > b.score) {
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
    pub(crate) fn check(&self) -> Result<(), RecognitionError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn match_target_takes_the_best_proposal_above_threshold_or_top_of_its_own() {
        let c: Vec<String> = ["knife", "cake", "bowl"].map(String::from).to_vec();
        let s =
            |cake: f32, knife: f32| vec![("cake".to_string(), cake), ("knife".to_string(), knife)];
        let scores = vec![s(0.2, 0.7), s(0.9, 0.05), s(0.6, 0.1)];
        let m = match_target("cake", &c, &scores, 0.5).unwrap();
        assert_eq!((m.proposal, m.class.as_str()), (1, "cake"));
        assert_eq!(match_target("knife", &c, &scores, 0.5).unwrap().proposal, 0);
        // Below the threshold, proposal 0 is still a knife: knife is its best class.
        assert_eq!(match_target("knife", &c, &scores, 0.8).unwrap().proposal, 0);
        // A crop that is a cake at 0.6 and a bowl at 0.4 is no bowl, and a cake below 0.9.
        let bowl = vec![vec![("cake".to_string(), 0.6), ("bowl".to_string(), 0.4)]];
        assert_eq!(match_target("bowl", &c, &bowl, 0.5), None);
        assert_eq!(match_target("cake", &c, &bowl, 0.9).unwrap().score, 0.6);
        assert_eq!(match_target("unicorn", &c, &scores, 0.0), None);
        assert_eq!(match_target("cake", &c, &[], 0.0), None);
    }
}
