//! The client side of the perception chain, called the way the task runner calls it: detect the
//! task's target and every other object, segment the other objects for the task's affordance and
//! choose one, propose grasps on the chosen one. Each call's round trip is timed, so the executor
//! and the benchmarks measure the same path.

use std::time::{Duration, Instant};

use crate::cell_node::{CellNode, StartError};
use crate::ros2_client::Client;
use affgrasp_core::task::Affordance;
use affgrasp_core::vocabulary::{library_class, resolve_class};
use affgrasp_wire::affgrasp::{
    AffordanceSegmentation, DetectObjects, DetectObjectsRequest, GraspCandidateArray,
    ObjectDetection, ObjectDetectionArray, ProposeGrasps, ProposeGraspsRequest, SegmentAffordances,
    SegmentAffordancesRequest,
};
use affgrasp_wire::RosService;

type Srv<S> = Client<<S as RosService>::Request, <S as RosService>::Response>;

pub const DETECT_SERVICE: &str = "/detector/detect_objects";
pub const SEGMENT_SERVICE: &str = "/gat_segmenter/segment_affordances";
pub const GRASPS_SERVICE: &str = "/grasp_proposer/propose_grasps";

/// Clients of the three perception services.
pub struct PerceptionClients {
    detect: Srv<DetectObjects>,
    segment: Srv<SegmentAffordances>,
    grasps: Srv<ProposeGrasps>,
    /// The services' names after remapping (detect, segment, grasps), for the error texts.
    names: [String; 3],
    /// The longest wait for one service's answer.
    pub timeout: Duration,
}

/// A stage that finished, reported while the chain goes on.
#[derive(Debug, Clone)]
pub enum Milestone<'a> {
    Detected {
        target: &'a ObjectDetection,
        others: usize,
    },
    Segmented {
        chosen: &'a AffordanceSegmentation,
    },
}

/// Who chooses the object to use among the candidates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectChoice {
    /// The GAT segmenter: the object whose predicted functional area scores best (the cell).
    #[default]
    Gat,
    /// The detector's target classifier alone: its most confident detection of a tool type that
    /// affords the verb, segmented then as the one candidate (the trials' `classifier_only`
    /// baseline).
    Classifier,
}

/// What a task asks of the chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PerceptionQuery<'a> {
    /// the task's target, as written ("the cake")
    pub target: &'a str,
    pub affordance: Affordance,
    /// a tool the task names ("with the scissors"): only it is considered
    pub tool: Option<&'a str>,
    /// grasp the chosen object by its functional part, to hand it over
    pub handover: bool,
    pub choice: ObjectChoice,
}

/// Where the chain stopped and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{stage}: {reason}")]
pub struct PerceptionError {
    /// "detect", "segment" or "choose grasp": the stage names of `/affgrasp/status`.
    pub stage: &'static str,
    pub reason: String,
    pub kind: FailureKind,
}

/// How a perception stage ended without its result.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailureKind {
    /// The task cannot be done in this scene (a named tool is not there).
    Refused,
    /// The service answered with a failure on the camera frame it read (no target found, no
    /// object affords the verb, too few points of the part to grasp): a newer frame, with its own
    /// noise, may give a result.
    Failed,
    /// The service gave no answer (its node gone or hung) or the call failed.
    Lost,
}

impl PerceptionError {
    /// Whether the chain may succeed on a newer camera frame.
    pub fn worth_another_look(&self) -> bool {
        self.kind == FailureKind::Failed
    }
}

/// Why no candidate is left for the segmenter: the task cannot be done in this scene.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ChoiceError {
    /// `seen`: the detections' labels.
    #[error("the task names `{tool}`, and there is none in view (seen: {})", seen.join(", "))]
    NamedToolNotInView { tool: String, seen: Vec<String> },
    #[error(
        "the classifier labels no object as a tool that affords {affordance} (seen: {})",
        seen.join(", ")
    )]
    NoClassifiedTool {
        affordance: &'static str,
        seen: Vec<String>,
    },
}

/// Why a service call has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CallError {
    /// The DDS layer's error, as it reports it.
    #[error("{0}")]
    Dds(String),
    #[error("no answer within {timeout_s:.0} s: the service is lost (its node gone or hung)")]
    Lost { timeout_s: f64 },
}

/// Why the detector is not ready.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReadyError {
    #[error(transparent)]
    Call(#[from] CallError),
    /// The detector answered with this failure (no frames yet, no target in view).
    #[error("{0}")]
    Refused(String),
}

/// Keeps, of `candidates`, the objects the detector labelled as the tool `tool` names ("the
/// shears": `scissors`). Err: why none is there, with what was seen.
pub fn keep_named_tool(
    candidates: &mut ObjectDetectionArray,
    tool: &str,
) -> Result<(), ChoiceError> {
    let labels: Vec<String> = candidates
        .detections
        .iter()
        .map(|d| d.label.clone())
        .collect();
    let Some(class) = resolve_class(tool, &labels) else {
        return Err(ChoiceError::NamedToolNotInView {
            tool: tool.to_string(),
            seen: labels,
        });
    };
    candidates.detections.retain(|d| d.label == class);
    Ok(())
}

/// Keeps, of `candidates`, the one detection that the detector's classifier labels, most
/// confidently, as a tool type that affords `affordance`. Err: why there is none, with what was
/// seen; nothing is removed then.
pub fn keep_best_classified(
    candidates: &mut ObjectDetectionArray,
    affordance: Affordance,
) -> Result<(), ChoiceError> {
    let best = candidates
        .detections
        .iter()
        .filter(|d| library_class(&d.label).and_then(Affordance::of_tool) == Some(affordance))
        .max_by(|a, b| a.score.total_cmp(&b.score))
        .map(|d| d.id.clone());
    let Some(best) = best else {
        return Err(ChoiceError::NoClassifiedTool {
            affordance: affordance.name(),
            seen: (candidates.detections.iter())
                .map(|d| d.label.clone())
                .collect(),
        });
    };
    candidates.detections.retain(|d| d.id == best);
    Ok(())
}

/// Round trip of each service call.
#[derive(Debug, Clone, Copy, Default)]
pub struct StageTimes {
    pub detect: Duration,
    pub segment: Duration,
    pub grasps: Duration,
}

/// What the chain found for a task.
#[derive(Debug, Clone)]
pub struct Perceived {
    pub detections: ObjectDetectionArray,
    pub target: ObjectDetection,
    pub chosen: AffordanceSegmentation,
    pub grasps: GraspCandidateArray,
    /// How many candidates the segmenter ran the GAT on (those with a score: it skips the ones
    /// the classifier surely names as no tool).
    pub crops: usize,
    pub times: StageTimes,
}

impl PerceptionClients {
    /// Clients of the services at their default names, remapped as the node's rules say.
    pub fn new(node: &mut CellNode, timeout: Duration) -> Result<Self, StartError> {
        Ok(Self {
            detect: node.client::<DetectObjects>(DETECT_SERVICE)?,
            segment: node.client::<SegmentAffordances>(SEGMENT_SERVICE)?,
            grasps: node.client::<ProposeGrasps>(GRASPS_SERVICE)?,
            names: [DETECT_SERVICE, SEGMENT_SERVICE, GRASPS_SERVICE].map(|n| node.resolve(n)),
            timeout,
        })
    }

    /// Asks the detector for `target` once, waiting at most `timeout`: whether the detector is up
    /// and has camera frames. (A request sent before the service is matched is lost, so callers
    /// that start with the graph poll this with a short timeout rather than trusting discovery.)
    pub async fn detector_ready(&self, target: &str, timeout: Duration) -> Result<(), ReadyError> {
        let req = DetectObjectsRequest {
            target: target.to_string(),
        };
        let r = call::<DetectObjects>(&self.detect, req, timeout).await?;
        if r.success {
            Ok(())
        } else {
            Err(ReadyError::Refused(r.message))
        }
    }

    /// Detect the query's target and the other objects, choose the object that best affords its
    /// affordance (among the named tool's detections when it names one), and propose grasps on
    /// it (on its functional part for a handover).
    pub async fn perceive(
        &self,
        query: PerceptionQuery<'_>,
        mut on_milestone: impl FnMut(Milestone<'_>),
    ) -> Result<Perceived, PerceptionError> {
        let PerceptionQuery {
            target,
            affordance,
            tool,
            handover,
            choice,
        } = query;
        let fail = |stage, reason: String| PerceptionError {
            stage,
            reason,
            kind: FailureKind::Failed,
        };
        let lost = |stage, reason: String| PerceptionError {
            stage,
            reason,
            kind: FailureKind::Lost,
        };
        let refuse = |e: ChoiceError| PerceptionError {
            stage: "segment",
            reason: e.to_string(),
            kind: FailureKind::Refused,
        };
        let mut times = StageTimes::default();

        let t = Instant::now();
        let req = DetectObjectsRequest {
            target: target.to_string(),
        };
        let r = call::<DetectObjects>(&self.detect, req, self.timeout)
            .await
            .map_err(|e| lost("detect", format!("the detector ({}): {e}", self.names[0])))?;
        times.detect = t.elapsed();
        if !r.success {
            return Err(fail("detect", r.message));
        }
        let detections = r.detections;
        let target_det = detections
            .detections
            .iter()
            .find(|d| d.id == detections.target_id)
            .cloned()
            .ok_or_else(|| fail("detect", format!("no `{target}` in the scene")))?;
        let mut candidates = detections.clone();
        candidates
            .detections
            .retain(|d| d.id != detections.target_id);
        candidates.target_id.clear();
        if candidates.detections.is_empty() {
            return Err(fail(
                "detect",
                "no object in view besides the target".into(),
            ));
        }
        on_milestone(Milestone::Detected {
            target: &target_det,
            others: candidates.detections.len(),
        });
        if let Some(tool) = tool {
            keep_named_tool(&mut candidates, tool).map_err(refuse)?;
        } else if choice == ObjectChoice::Classifier && !handover {
            keep_best_classified(&mut candidates, affordance).map_err(refuse)?;
        }

        let t = Instant::now();
        let req = SegmentAffordancesRequest {
            detections: candidates,
            affordance: affordance.name().to_string(),
            handover,
        };
        let r = call::<SegmentAffordances>(&self.segment, req, self.timeout)
            .await
            .map_err(|e| lost("segment", format!("the segmenter ({}): {e}", self.names[1])))?;
        times.segment = t.elapsed();
        if !r.success {
            return Err(fail("segment", r.message));
        }
        let chosen = r.chosen;
        let crops = r.scores.iter().filter(|s| !s.is_nan()).count();
        on_milestone(Milestone::Segmented { chosen: &chosen });

        let t = Instant::now();
        let req = ProposeGraspsRequest {
            segmentation: chosen.clone(),
            handover,
        };
        let r = call::<ProposeGrasps>(&self.grasps, req, self.timeout)
            .await
            .map_err(|e| {
                lost(
                    "choose grasp",
                    format!("the grasp proposer ({}): {e}", self.names[2]),
                )
            })?;
        times.grasps = t.elapsed();
        if !r.success {
            return Err(fail("choose grasp", r.message));
        }
        Ok(Perceived {
            detections,
            target: target_det,
            chosen,
            grasps: r.grasps,
            crops,
            times,
        })
    }
}

/// A service call with a time limit.
pub async fn call<S: RosService>(
    client: &Srv<S>,
    request: S::Request,
    timeout: Duration,
) -> Result<S::Response, CallError> {
    match tokio::time::timeout(timeout, client.async_call_service(request)).await {
        Ok(Ok(r)) => Ok(r),
        Ok(Err(e)) => Err(CallError::Dds(format!("{e:?}"))),
        Err(_) => Err(CallError::Lost {
            timeout_s: timeout.as_secs_f64(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scored(labelled: &[(&str, f32)]) -> ObjectDetectionArray {
        let mut d = detections(&labelled.iter().map(|(l, _)| *l).collect::<Vec<_>>());
        for (det, (_, s)) in d.detections.iter_mut().zip(labelled) {
            det.score = *s;
        }
        d
    }

    #[test]
    fn the_classifier_choice_keeps_its_most_confident_tool_of_the_verb() {
        let mut d = scored(&[
            ("knife", 0.7),
            ("hammer", 0.99),
            ("scissors", 0.9),
            ("bottle", 1.0),
        ]);
        keep_best_classified(&mut d, Affordance::Cut).unwrap();
        assert_eq!(ids(&d), ["obj_2"]);
        let mut d = scored(&[("knife", 0.7), ("hammer", 0.6)]);
        keep_best_classified(&mut d, Affordance::Pound).unwrap();
        assert_eq!(ids(&d), ["obj_1"]);
    }

    #[test]
    fn no_classified_tool_of_the_verb_is_an_error_and_keeps_every_candidate() {
        let mut d = scored(&[("knife", 0.9), ("bottle", 0.8), ("object", 0.5)]);
        let e = keep_best_classified(&mut d, Affordance::Pound)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("affords pound") && e.contains("knife, bottle, object"),
            "{e}"
        );
        assert_eq!(ids(&d), ["obj_0", "obj_1", "obj_2"]);
    }

    fn detections(labels: &[&str]) -> ObjectDetectionArray {
        ObjectDetectionArray {
            detections: labels
                .iter()
                .enumerate()
                .map(|(i, l)| ObjectDetection {
                    id: format!("obj_{i}"),
                    label: l.to_string(),
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        }
    }

    fn ids(d: &ObjectDetectionArray) -> Vec<&str> {
        d.detections.iter().map(|d| d.id.as_str()).collect()
    }

    #[test]
    fn a_named_tool_keeps_only_its_detections_by_any_of_its_words() {
        for word in ["scissors", "the scissors", "shears", "a pair of scissors"] {
            let mut d = detections(&["knife", "scissors", "bottle", "scissors"]);
            keep_named_tool(&mut d, word).unwrap();
            assert_eq!(ids(&d), ["obj_1", "obj_3"], "{word}");
        }
    }

    #[test]
    fn a_named_tool_not_in_view_is_an_error_that_says_what_was_seen() {
        for word in ["scissors", "lightsaber", ""] {
            let mut d = detections(&["knife", "bottle"]);
            let e = keep_named_tool(&mut d, word).unwrap_err().to_string();
            assert!(
                e.contains(&format!("`{word}`")) && e.contains("knife, bottle"),
                "{e}"
            );
            // nothing is lost on an error
            assert_eq!(ids(&d), ["obj_0", "obj_1"]);
        }
    }
}
