//! What the executor says on `/affgrasp/status`: a goal, a named stage and the stage's state.
//! The words are part of the cell's interface (clients and tests follow them): each enum's
//! `as_str` is the one place they are spelled, and the README's status table lists them.

use std::fmt;

use affgrasp_wire::affgrasp::GraspCandidate;
use affgrasp_wire::standard::Header;

/// The kind of goal a status belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalKind {
    /// a grasp pose on `~/pick_pose`
    Pick,
    /// a place pose on `~/place_pose`
    Place,
    /// a task string on `/affgrasp/task`
    Task,
}

impl GoalKind {
    pub fn as_str(self) -> &'static str {
        match self {
            GoalKind::Pick => "pick",
            GoalKind::Place => "place",
            GoalKind::Task => "task",
        }
    }
}

/// A named stage of a goal: the goal's own bookkeeping (accept, parse, plan, ...), the
/// perception chain of a task, and the motion stages the planner makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    // every goal
    Accept,
    Plan,
    AllStages,
    // a task's perception and choice
    Parse,
    Detect,
    Detected,
    Segment,
    Segmented,
    ChooseGrasp,
    GraspChosen,
    /// a grasp that missed or slipped: released, backed off, perceived and grasped again
    Retry,
    // pick
    OpenGripper,
    MoveToPreGrasp,
    Approach,
    CloseGripper,
    Grasped,
    Lift,
    Lifted,
    Hold,
    // place
    MoveAbovePlace,
    Lower,
    Retreat,
    // tool use
    MoveAboveTarget,
    LowerOntoTarget,
    Saw,
    Strike,
    Tip,
    Pour,
    Drain,
    Untip,
    MoveBesideTarget,
    LowerBesideTarget,
    SlideUnder,
    LiftOnBlade,
    LowerToSurface,
    TurnOver,
    PushOver,
    Raise,
    Applied,
    // handover
    MoveToHand,
    Offer,
    WaitForHand,
    Release,
    HandedOver,
}

impl Stage {
    pub const ALL: [Stage; 44] = [
        Stage::Accept,
        Stage::Plan,
        Stage::AllStages,
        Stage::Parse,
        Stage::Detect,
        Stage::Detected,
        Stage::Segment,
        Stage::Segmented,
        Stage::ChooseGrasp,
        Stage::GraspChosen,
        Stage::Retry,
        Stage::OpenGripper,
        Stage::MoveToPreGrasp,
        Stage::Approach,
        Stage::CloseGripper,
        Stage::Grasped,
        Stage::Lift,
        Stage::Lifted,
        Stage::Hold,
        Stage::MoveAbovePlace,
        Stage::Lower,
        Stage::Retreat,
        Stage::MoveAboveTarget,
        Stage::LowerOntoTarget,
        Stage::Saw,
        Stage::Strike,
        Stage::Tip,
        Stage::Pour,
        Stage::Drain,
        Stage::Untip,
        Stage::MoveBesideTarget,
        Stage::LowerBesideTarget,
        Stage::SlideUnder,
        Stage::LiftOnBlade,
        Stage::LowerToSurface,
        Stage::TurnOver,
        Stage::PushOver,
        Stage::Raise,
        Stage::Applied,
        Stage::MoveToHand,
        Stage::Offer,
        Stage::WaitForHand,
        Stage::Release,
        Stage::HandedOver,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Stage::Accept => "accept",
            Stage::Plan => "plan",
            Stage::AllStages => "all stages",
            Stage::Parse => "parse",
            Stage::Detect => "detect",
            Stage::Detected => "detected",
            Stage::Segment => "segment",
            Stage::Segmented => "segmented",
            Stage::ChooseGrasp => "choose grasp",
            Stage::GraspChosen => "grasp chosen",
            Stage::Retry => "retry",
            Stage::OpenGripper => "open gripper",
            Stage::MoveToPreGrasp => "move to pre-grasp",
            Stage::Approach => "approach",
            Stage::CloseGripper => "close gripper",
            Stage::Grasped => "grasped",
            Stage::Lift => "lift",
            Stage::Lifted => "lifted",
            Stage::Hold => "hold",
            Stage::MoveAbovePlace => "move above place",
            Stage::Lower => "lower",
            Stage::Retreat => "retreat",
            Stage::MoveAboveTarget => "move above target",
            Stage::LowerOntoTarget => "lower onto target",
            Stage::Saw => "saw",
            Stage::Strike => "strike",
            Stage::Tip => "tip",
            Stage::Pour => "pour",
            Stage::Drain => "drain",
            Stage::Untip => "untip",
            Stage::MoveBesideTarget => "move beside target",
            Stage::LowerBesideTarget => "lower beside target",
            Stage::SlideUnder => "slide under",
            Stage::LiftOnBlade => "lift on blade",
            Stage::LowerToSurface => "lower to surface",
            Stage::TurnOver => "turn over",
            Stage::PushOver => "push over",
            Stage::Raise => "raise",
            Stage::Applied => "applied",
            Stage::MoveToHand => "move to hand",
            Stage::Offer => "offer",
            Stage::WaitForHand => "wait for hand",
            Stage::Release => "release",
            Stage::HandedOver => "handed over",
        }
    }

    /// The stage a status word names, e.g. a perception failure's "choose grasp".
    pub fn from_name(name: &str) -> Option<Stage> {
        Stage::ALL.into_iter().find(|s| s.as_str() == name)
    }
}

impl fmt::Display for Stage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The state of a stage. A goal ends with its first `Failed`, `Refused` or `Stopped`, or with
/// `AllStages` `Done`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalState {
    Running,
    Done,
    /// the goal was not taken up, or not planned: nothing moved for it
    Refused,
    /// a stage did not complete; the arm holds where it was last measured
    Failed,
    /// the executor stopped the arm on a hazard (the held tool was lost while in use); the arm
    /// holds where it was last measured and nothing more of the goal runs
    Stopped,
}

impl GoalState {
    pub fn as_str(self) -> &'static str {
        match self {
            GoalState::Running => "running",
            GoalState::Done => "done",
            GoalState::Refused => "refused",
            GoalState::Failed => "failed",
            GoalState::Stopped => "stopped",
        }
    }

    pub fn is_error(self) -> bool {
        matches!(
            self,
            GoalState::Refused | GoalState::Failed | GoalState::Stopped
        )
    }
}

/// One line on `/affgrasp/status`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Report {
    pub goal: GoalKind,
    pub stage: Stage,
    pub state: GoalState,
    pub detail: String,
}

impl Report {
    /// A goal's last status: nothing of it runs after this one.
    pub fn is_final(&self) -> bool {
        self.state.is_error() || (self.stage == Stage::AllStages && self.state == GoalState::Done)
    }

    /// `<goal>: <stage>: <state>[: <detail>]`, the status message's text.
    pub fn message(&self) -> String {
        let head = format!(
            "{}: {}: {}",
            self.goal.as_str(),
            self.stage,
            self.state.as_str()
        );
        if self.detail.is_empty() {
            head
        } else {
            format!("{head}: {}", self.detail)
        }
    }
}

/// Where the runner's statuses go: `/affgrasp/status` in the node, a list in tests.
pub trait StatusSink {
    fn report(&self, report: Report);

    /// The grasp a task chose (said before its `grasp chosen`), with the candidates' header (the
    /// frame of its tool-centre-point pose). The node publishes it on `~/chosen_grasp`.
    fn grasp_chosen(&self, _header: &Header, _grasp: &GraspCandidate) {}

    fn say(&self, goal: GoalKind, stage: Stage, state: GoalState, detail: &str) {
        self.report(Report {
            goal,
            stage,
            state,
            detail: detail.to_string(),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_names_are_unique_and_read_back() {
        for s in Stage::ALL {
            assert_eq!(Stage::from_name(s.as_str()), Some(s));
        }
        let mut names: Vec<_> = Stage::ALL.iter().map(|s| s.as_str()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), Stage::ALL.len());
        assert_eq!(Stage::from_name("no such stage"), None);
    }

    #[test]
    fn a_goal_ends_on_a_refusal_a_failure_a_stop_or_all_stages_done() {
        let r = |stage, state| Report {
            goal: GoalKind::Task,
            stage,
            state,
            detail: String::new(),
        };
        for (stage, state) in [
            (Stage::Plan, GoalState::Refused),
            (Stage::Detect, GoalState::Failed),
            (Stage::Strike, GoalState::Stopped),
            (Stage::AllStages, GoalState::Done),
        ] {
            assert!(r(stage, state).is_final(), "{stage}: {state:?}");
        }
        for (stage, state) in [
            (Stage::Plan, GoalState::Done),
            (Stage::GraspChosen, GoalState::Done),
            (Stage::Applied, GoalState::Done),
            (Stage::AllStages, GoalState::Running),
            (Stage::Approach, GoalState::Running),
        ] {
            assert!(!r(stage, state).is_final(), "{stage}: {state:?}");
        }
    }

    #[test]
    fn the_message_is_goal_stage_state_and_detail() {
        let mut r = Report {
            goal: GoalKind::Pick,
            stage: Stage::MoveToPreGrasp,
            state: GoalState::Failed,
            detail: "the arm did not reach the goal".into(),
        };
        assert_eq!(
            r.message(),
            "pick: move to pre-grasp: failed: the arm did not reach the goal"
        );
        r.detail.clear();
        assert_eq!(r.message(), "pick: move to pre-grasp: failed");
    }
}
