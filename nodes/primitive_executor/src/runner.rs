//! The task runner: takes one goal (a pick or place pose, or a task string), plans all of it,
//! then runs it stage by stage and says each stage on the status sink. It has no DDS in it: the
//! arm, the perception chain and the status sink are traits, implemented over DDS in `node` and
//! by test doubles in the tests.
//!
//! A task: parse, detect, segment, choose a grasp (the first candidate for which the pick and
//! the tool's primitive both plan within the limits), then pick, lift, and apply the tool. The
//! grasp is watched from the grasp onwards. A grasp that misses or is lost during the pick is
//! released and tried again on a new perception; a tool lost while in use is put down (or let
//! go), grasped again and its primitive resumed with what was not yet done. With no try left the
//! goal fails (in the pick) or the arm backs off and stops (`stopped`, in use), so that nothing
//! more is struck or cut.

use std::future::Future;
use std::time::{Duration, Instant};

use affgrasp_cell::perception::{
    FailureKind, Milestone, Perceived, PerceptionError, PerceptionQuery,
};
use affgrasp_core::robot::JointLimits;
use affgrasp_core::task::{Affordance, Task};
use affgrasp_text::TaskReader;
use affgrasp_wire::affgrasp::GraspCandidate;
use affgrasp_wire::standard::{Point, Vector3 as RosVector3};
use nalgebra::{Isometry3, Point3, Vector3};

use affgrasp_core::vocabulary::library_class;

use crate::body::HeldTool;
use crate::primitives::{plan_handover, plan_primitive, Motion, PrimitiveParams, ToolUse};
use crate::scene::{DepthView, TaskScene};
use crate::stages::{Planner, RefusedGoal, Step};
use crate::status::{GoalKind, GoalState, Stage, StatusSink};
use crate::trajectory::{check, Trajectory, TrajectoryPoint};
pub use crate::watchdog::Silence;

/// One piece of work for the executor; one runs at a time.
#[derive(Debug, Clone, PartialEq)]
pub enum Goal {
    /// Pick at a tcp pose given in `frame`.
    Pick { frame: String, pose: Isometry3<f64> },
    /// Place at a tcp pose given in `frame`.
    Place { frame: String, pose: Isometry3<f64> },
    /// A task string from `/affgrasp/task`.
    Task(String),
}

impl Goal {
    pub fn kind(&self) -> GoalKind {
        match self {
            Goal::Pick { .. } => GoalKind::Pick,
            Goal::Place { .. } => GoalKind::Place,
            Goal::Task(_) => GoalKind::Task,
        }
    }
}

/// The newest measurement of the arm and gripper.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmState {
    /// arm joint positions, in the planner's joint order (rad)
    pub positions: Vec<f64>,
    /// arm joint efforts, same order (N m), if measured: what the arm feels of outside forces
    pub efforts: Option<Vec<f64>>,
    /// the driven finger joint's position (m, opening per finger) and effort (N), if measured
    pub finger: Option<f64>,
    pub finger_effort: Option<f64>,
    /// the measurement's stamp (s, the robot's clock: sim time in simulation)
    pub stamp: f64,
}

/// The arm as the runner drives it: measured states in, trajectories out.
pub trait Arm {
    /// The newest state, if one has come.
    fn state(&self) -> Option<ArmState>;
    /// Waits for a state newer than the last one seen; the silence that ended the wait if none
    /// came (`timeout`: how long /joint_states may be silent, see [`crate::watchdog`]).
    fn next_state(&mut self, timeout: Duration)
        -> impl Future<Output = Result<(), Silence>> + Send;
    /// Sends a checked arm trajectory (starts on receipt).
    fn send_arm(&mut self, trajectory: &Trajectory);
    /// Sends the finger joint to `position` (m per finger) in `time` s with at most `effort` N.
    fn send_gripper(&mut self, position: f64, effort: f64, time: f64);
}

/// The perception chain as a task uses it.
pub trait Perception {
    /// Detect the query's target and the other objects, choose the object that best affords
    /// its affordance, propose grasps on it; `on_milestone` hears each finished stage.
    fn perceive<F>(
        &self,
        query: PerceptionQuery<'_>,
        on_milestone: F,
    ) -> impl Future<Output = Result<Perceived, PerceptionError>> + Send
    where
        F: FnMut(Milestone<'_>) + Send;

    /// The newest depth image with its camera, for the scene's collision model; None where there
    /// is none.
    fn depth(&self) -> Option<DepthView> {
        None
    }
}

/// A step that did not complete, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Halt {
    pub stage: Stage,
    pub error: StepError,
    /// how many of the steps run before it completed
    pub done: usize,
}

/// Why a running step stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    #[error("{0}: stopped")]
    Silent(Silence),
    #[error("the arm did not reach the goal within {0:.1} s")]
    NotArrived(f64),
    #[error("the gripper closed on nothing")]
    NothingGrasped,
    #[error("the object slipped out of the gripper")]
    Slipped,
    #[error("the gripper did not reach {0:.3} m")]
    GripperStuck(f64),
    #[error("the fingers closing on the object did not come to rest within {0:.1} s")]
    FingersUnsettled(f64),
    #[error("gripper command refused: {0}")]
    GripperRefused(String),
    #[error("nobody took the tool within {0:.0} s")]
    NotTaken(f64),
    #[error("/joint_states has no efforts for the arm's joints: a touch cannot be felt")]
    NoEfforts,
    #[error("no safe pose to back off to: {0}")]
    NoSafePose(String),
}

impl StepError {
    /// A grasp that missed (the fingers closed on nothing, or kept moving on an object that
    /// turned or slid between them) or did not hold on the lift: a new try may succeed.
    pub fn is_missed_grasp(&self) -> bool {
        matches!(
            self,
            StepError::NothingGrasped | StepError::Slipped | StepError::FingersUnsettled(_)
        )
    }
}

/// The gripper's limit gate: a finger position inside the joint's URDF limits, an effort in
/// [0, the URDF effort limit], a positive finite time. Every gripper command passes it.
pub fn check_gripper(
    limits: &JointLimits,
    position: f64,
    effort: f64,
    time: f64,
) -> Result<(), StepError> {
    let refuse = |why: String| Err(StepError::GripperRefused(why));
    if !(position.is_finite() && position >= limits.lower && position <= limits.upper) {
        return refuse(format!(
            "finger position {position} outside [{}, {}] m",
            limits.lower, limits.upper
        ));
    }
    if !(effort.is_finite() && effort >= 0.0 && effort <= limits.effort) {
        return refuse(format!("effort {effort} outside [0, {}] N", limits.effort));
    }
    if !(time.is_finite() && time > 0.0) {
        return refuse(format!("time {time} s is not a positive number"));
    }
    Ok(())
}

/// Whether the gripper holds something, judged as a real parallel gripper reports it: the
/// finger stopped short of closing (`min_opening`, m per finger) and still squeezes
/// (`min_effort`, N, either sign). A gripper that closed on nothing, or whose object slipped
/// out, ends fully closed with no effort.
pub fn grasp_held(state: &ArmState, min_opening: f64, min_effort: f64) -> bool {
    match (state.finger, state.finger_effort) {
        (Some(f), Some(e)) => f > min_opening && e.abs() >= min_effort,
        _ => false,
    }
}

/// Whether a step that may take `limit` s of the robot's clock from `t0` is overdue at `stamp`.
/// A loaded machine slows a simulator (real-time factors of 0.3 on CI), so steps are timed on its
/// clock; the wall clock only backs that up, [`WALL_SLACK`] times longer plus 30 s, for a
/// robot clock that stops while states keep coming. (A silent one is the watchdog's.)
fn overdue(stamp: f64, t0: f64, limit: f64, wall_start: Instant) -> bool {
    stamp > t0 + limit || wall_start.elapsed().as_secs_f64() > limit * WALL_SLACK + 30.0
}

/// How much longer than its limit on the robot's clock a step may take on the wall's.
const WALL_SLACK: f64 = 10.0;

/// How long the grasp must read as lost before a step says so (s of the robot's clock), so that
/// one jolted sample does not stop a primitive.
const GRASP_LOST_AFTER: f64 = 0.05;

/// How long the fingers must keep still to count as stopped (s), and the longest wait for that.
const FINGERS_STILL: f64 = 0.2;
const FINGERS_SETTLE_MAX: f64 = 2.0;

/// A wait for a touch takes the arm's efforts over its first this many s as the untouched ones.
const TOUCH_BASELINE: f64 = 0.3;
/// and a touch must last this long (s).
const TOUCH_AFTER: f64 = 0.05;

/// The change of the outside force on the tcp (N) that turns the arm's joint efforts from
/// `baseline` to `now` at joints `q`: the efforts balance J^T w (w: force and moment at the tcp),
/// so the change solves J^T dw = d(tau) (least squares). Only the force part is returned: a held
/// tool that turns in the fingers shifts the moment its weight makes, not the force; a hand
/// pushing on it changes the force. None where it cannot be solved (NaN, a singular arm).
pub fn tcp_force_change(
    chain: &affgrasp_core::robot::Chain,
    q: &[f64],
    now: &[f64],
    baseline: &[f64],
) -> Option<f64> {
    let n = q.len();
    if now.len() != n || baseline.len() != n {
        return None;
    }
    let (_, jac) = chain.forward_with_jacobian(q);
    let d_tau = nalgebra::DVector::from_iterator(n, now.iter().zip(baseline).map(|(a, b)| a - b));
    let w = jac.transpose().svd(true, true).solve(&d_tau, 1e-6).ok()?;
    let f = Vector3::new(w[0], w[1], w[2]).norm();
    f.is_finite().then_some(f)
}

/// A task's motion, planned before anything moves.
#[derive(Debug, Clone)]
pub struct TaskPlan {
    /// index of the chosen grasp candidate, and its score
    pub grasp: usize,
    pub score: f32,
    /// candidates planned, the chosen one included (the others were refused)
    pub tried: usize,
    /// open gripper .. hold
    pub pick: Vec<Step>,
    /// the tool's primitive, from the lifted arm
    pub apply: Vec<Step>,
}

/// Runs goals on an arm, with a perception chain for tasks, saying each stage on `status`.
pub struct Runner<A, P, S> {
    pub planner: Planner,
    pub primitive: PrimitiveParams,
    pub arm: A,
    perception: P,
    status: S,
    /// How long a goal that arrives before the first joint state waits for one.
    pub first_state_wait: Duration,
    /// Whether the gripper is meant to hold something: from a close that grasped (or a goal
    /// that started holding) until the next open.
    carrying: bool,
    /// Since when (robot clock) the grasp has read as lost while carrying.
    lost_since: Option<f64>,
    /// The finger position last commanded: a gripper controller moves on from its setpoint (a
    /// close on an object commands past it), so a command's time counts from there too.
    gripper_setpoint: Option<f64>,
    /// Reads task strings: the exact parser, with a sentence encoder behind it or not.
    reader: TaskReader,
}

fn point(p: &Point) -> Point3<f64> {
    Point3::new(p.x, p.y, p.z)
}

fn vector(v: &RosVector3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

impl<A, P, S> Runner<A, P, S>
where
    A: Arm + Send,
    P: Perception + Sync,
    S: StatusSink + Sync,
{
    pub fn new(planner: Planner, arm: A, perception: P, status: S) -> Self {
        Runner {
            planner,
            primitive: PrimitiveParams::default(),
            arm,
            perception,
            status,
            first_state_wait: Duration::from_secs(10),
            carrying: false,
            lost_since: None,
            gripper_setpoint: None,
            reader: TaskReader::exact(),
        }
    }

    /// Reads tasks with `reader` (the exact parser by default).
    pub fn with_reader(mut self, reader: TaskReader) -> Self {
        self.reader = reader;
        self
    }

    pub fn status(&self) -> &S {
        &self.status
    }

    pub fn perception(&self) -> &P {
        &self.perception
    }

    /// Holds the arm where it was last measured (a one-point trajectory at those positions),
    /// if that passes the limit gate; if it does not (a measured position outside the limits,
    /// NaN), nothing is sent and the arm ends the last trajectory it got, which passed it.
    pub fn safe_stop(&mut self) {
        let Some(s) = self.arm.state() else { return };
        let n = s.positions.len();
        let hold = Trajectory {
            points: vec![TrajectoryPoint {
                time: 0.25,
                positions: s.positions.clone(),
                velocities: vec![0.0; n],
            }],
        };
        match check(
            &hold,
            &s.positions,
            &self.planner.ik.chain,
            &self.planner.limits,
        ) {
            Ok(()) => self.arm.send_arm(&hold),
            Err(e) => tracing::error!(
                "safe stop not sent: holding the measured position fails the limit gate: {e}"
            ),
        }
    }

    /// Plans the whole goal, then runs it stage by stage.
    pub async fn execute(&mut self, goal: Goal) {
        let kind = goal.kind();
        // A goal that arrives with the robot just starting waits a little for its first state.
        let deadline = Instant::now() + self.first_state_wait;
        while self.arm.state().is_none() && Instant::now() < deadline {
            // silence here only means: look at the deadline again
            let _ = self.arm.next_state(Duration::from_millis(200)).await;
        }
        let Some(state) = self.arm.state() else {
            let why = format!(
                "no /joint_states received within {:.0} s",
                self.first_state_wait.as_secs_f64()
            );
            return self.say(kind, Stage::Plan, GoalState::Refused, &why);
        };
        self.carrying = self.holds(&state);
        self.lost_since = None;
        let q_now = state.positions;
        let planned = match &goal {
            Goal::Task(text) => return self.run_task(text, q_now).await,
            Goal::Pick { frame, pose } => self
                .planner
                .to_base(frame, pose)
                .and_then(|pose| self.planner.plan_pick(&q_now, &pose)),
            Goal::Place { frame, pose } => self
                .planner
                .to_base(frame, pose)
                .and_then(|pose| self.planner.plan_place(&q_now, &pose)),
        };
        let steps = match planned {
            Ok(s) => s,
            Err(e) => return self.say(kind, Stage::Plan, GoalState::Refused, &e.to_string()),
        };
        let detail = format!("{} stages", steps.len());
        self.say(kind, Stage::Plan, GoalState::Done, &detail);
        match self.run_steps(kind, &steps).await {
            Ok(()) => self.say(kind, Stage::AllStages, GoalState::Done, ""),
            Err(h) => self.say_halt(kind, &h, GoalState::Failed),
        }
    }

    fn say(&self, kind: GoalKind, stage: Stage, state: GoalState, detail: &str) {
        self.status.say(kind, stage, state, detail);
    }

    /// A task: parse, detect, segment, choose a grasp, then pick, lift and apply the tool.
    async fn run_task(&mut self, text: &str, q_now: Vec<f64>) {
        let kind = GoalKind::Task;
        let (task, guesses) = match self.reader.read(text) {
            Ok(r) => (r.task, r.guesses),
            Err(e) => return self.say(kind, Stage::Parse, GoalState::Refused, &e.to_string()),
        };
        let (affordance, target, tool, handover) = match &task {
            Task::Use {
                affordance,
                target,
                tool,
                ..
            } => (*affordance, target.clone(), tool.clone(), false),
            // The person's hand is the target; the object is grasped by its functional part.
            Task::Handover { object } => {
                let Some(affordance) = library_class(object).and_then(Affordance::of_tool) else {
                    let why = format!("`{object}` is not a tool the cell knows");
                    return self.say(kind, Stage::Parse, GoalState::Refused, &why);
                };
                (affordance, "hand".to_string(), Some(object.clone()), true)
            }
        };
        // what the tool does: None, handed over
        let motion = match &task {
            Task::Use { verb, .. } => match Motion::of(affordance, verb) {
                Ok(m) => Some(m),
                Err(why) => {
                    return self.say(kind, Stage::Parse, GoalState::Refused, &why.to_string())
                }
            },
            Task::Handover { .. } => None,
        };
        let mut read = task.to_string();
        for g in &guesses {
            read.push_str(&format!("; {g}"));
        }
        self.say(kind, Stage::Parse, GoalState::Done, &read);
        let query = PerceptionQuery {
            target: &target,
            affordance,
            tool: tool.as_deref(),
            handover,
            choice: self.planner.config.object_choice,
        };
        let tries = self.planner.config.grasp_tries;
        let (mut q_now, mut attempt) = (q_now, 1);
        // what is left of the primitive: all of it, until the tool slips out in use
        let mut params = self.primitive;
        loop {
            let Some(plan) = self
                .pick_with_tries(query, q_now, motion, &params, &mut attempt)
                .await
            else {
                return;
            };
            // From here on the tool is in use: losing it stops the arm, and it is put down (or
            // the arm backs off), grasped again and the primitive resumed.
            let halt = match self.run_steps(kind, &plan.apply).await {
                Ok(()) => {
                    if !handover {
                        let detail = format!("{affordance} {target}");
                        self.say(kind, Stage::Applied, GoalState::Done, &detail);
                    }
                    return self.say(kind, Stage::AllStages, GoalState::Done, "");
                }
                Err(h) => h,
            };
            if halt.error != StepError::Slipped {
                return self.say_halt(kind, &halt, GoalState::Failed);
            }
            let grasp = grasp_tcp(&self.planner, &plan.pick);
            if attempt == tries {
                // No try left: the arm goes to a safe pose, then stops with the reason.
                let mut detail = halt.error.to_string();
                if tries > 1 {
                    detail += &format!(" (try {attempt} of {tries})");
                }
                if let Err(h) = self.put_down(grasp).await {
                    return self.say_halt(kind, &h, GoalState::Stopped);
                }
                detail += "; the arm backed off";
                return self.say(kind, halt.stage, GoalState::Stopped, &detail);
            }
            attempt += 1;
            let done: Vec<Stage> = plan.apply[..halt.done].iter().map(Step::stage).collect();
            params = params.resumed(&done);
            let next = format!("try {attempt} of {tries}");
            let why = format!("{next} after {}: {}", halt.stage, halt.error);
            self.say(kind, Stage::Retry, GoalState::Running, &why);
            q_now = match self.put_down(grasp).await {
                Ok(q) => q,
                Err(h) => return self.say_halt(kind, &h, GoalState::Stopped),
            };
            let left = what_is_left(motion, &params);
            self.say(
                kind,
                Stage::Retry,
                GoalState::Done,
                &format!("{next}: {left}"),
            );
        }
    }

    /// Perceives, plans and picks from the arm at `q_now`, trying again after a grasp that
    /// missed or slipped on the lift while tries are left (`attempt`: this try's number, counted
    /// on). The plan whose pick succeeded, or None once a failure was reported.
    async fn pick_with_tries(
        &mut self,
        query: PerceptionQuery<'_>,
        mut q_now: Vec<f64>,
        motion: Option<Motion>,
        params: &PrimitiveParams,
        attempt: &mut u32,
    ) -> Option<TaskPlan> {
        let kind = GoalKind::Task;
        let tries = self.planner.config.grasp_tries;
        loop {
            let plan = self
                .perceive_and_plan(query, &q_now, motion, params)
                .await?;
            let halt = match self.run_steps(kind, &plan.pick).await {
                Ok(()) => return Some(plan),
                Err(h) => h,
            };
            if !halt.error.is_missed_grasp() || *attempt == tries {
                let mut detail = halt.error.to_string();
                if tries > 1 {
                    detail += &format!(" (try {attempt} of {tries})");
                }
                self.say(kind, halt.stage, GoalState::Failed, &detail);
                return None;
            }
            *attempt += 1;
            // Release, back off, then perceive the scene again: the object may have moved.
            let next = format!("try {attempt} of {tries}");
            let why = format!("{next} after {}: {}", halt.stage, halt.error);
            self.say(kind, Stage::Retry, GoalState::Running, &why);
            let Some(state) = self.arm.state() else {
                let why = "no joint state to back off from";
                self.say(kind, Stage::Retry, GoalState::Failed, why);
                return None;
            };
            let recovery = match self.planner.plan_recovery(&state.positions) {
                Ok(steps) => steps,
                Err(e) => {
                    self.say(kind, Stage::Retry, GoalState::Failed, &e.to_string());
                    return None;
                }
            };
            if let Err(h) = self.run_steps(kind, &recovery).await {
                self.say_halt(kind, &h, GoalState::Failed);
                return None;
            }
            self.say(kind, Stage::Retry, GoalState::Done, &next);
            q_now = last_arm_positions(&recovery).unwrap_or(q_now);
        }
    }

    /// After the tool slipped in use: a tool still between the fingers (they stopped short of
    /// closing) is put down where it was grasped (`grasp`, the tcp there) and let go; fingers
    /// that closed on nothing open. Then the arm backs off, up from a top grasp. The arm's
    /// positions at the end, or the halted step.
    async fn put_down(&mut self, grasp: Option<Isometry3<f64>>) -> Result<Vec<f64>, Halt> {
        let kind = GoalKind::Task;
        // the grasp reads as lost: nothing is carried, whatever is still between the fingers
        self.carrying = false;
        self.lost_since = None;
        let state = self.fingers_settled().await.map_err(|error| Halt {
            stage: Stage::Retreat,
            error,
            done: 0,
        })?;
        let in_fingers = state
            .finger
            .is_some_and(|f| f > self.planner.config.grasp_min_opening);
        let planned = match grasp {
            Some(g) if in_fingers => self.planner.plan_place(&state.positions, &g),
            _ => self.planner.plan_recovery(&state.positions),
        };
        let steps = planned.map_err(|e| {
            tracing::error!("no way to put the tool down or back off: {e}");
            Halt {
                stage: Stage::Retreat,
                error: StepError::NoSafePose(e.to_string()),
                done: 0,
            }
        })?;
        self.run_steps(kind, &steps).await?;
        Ok(last_arm_positions(&steps).unwrap_or(state.positions))
    }

    /// Detects, segments and proposes grasps (each milestone reported; a stage that failed on
    /// one frame is looked at again, up to `perception_looks`), then plans the pick and the
    /// primitive (or handover) from the arm at `q_now`; None once a failure was reported.
    async fn perceive_and_plan(
        &mut self,
        query: PerceptionQuery<'_>,
        q_now: &[f64],
        motion: Option<Motion>,
        params: &PrimitiveParams,
    ) -> Option<TaskPlan> {
        let kind = GoalKind::Task;
        let looks = self.planner.config.perception_looks;
        let mut look = 1;
        let perceived = loop {
            match self.perceive_once(query).await {
                Err(e) if e.worth_another_look() && look < looks => {
                    look += 1;
                    let next = format!("look {look} of {looks}");
                    let why = format!("{next} after {}: {}", e.stage, e.reason);
                    self.say(kind, Stage::Retry, GoalState::Running, &why);
                    self.say(kind, Stage::Retry, GoalState::Done, &next);
                }
                other => break other,
            }
        };
        let perceived = match perceived {
            Ok(p) => p,
            Err(e) => {
                let stage = Stage::from_name(e.stage).unwrap_or(Stage::Detect);
                let state = match e.kind {
                    FailureKind::Refused => GoalState::Refused,
                    FailureKind::Failed | FailureKind::Lost => GoalState::Failed,
                };
                self.say(kind, stage, state, &e.reason);
                return None;
            }
        };
        let started = std::time::Instant::now();
        let scene = self.scene_of(&perceived, q_now);
        let scene_ms = started.elapsed().as_secs_f64() * 1e3;
        let plan = match plan_task(&self.planner, params, q_now, motion, &perceived, &scene) {
            Ok(p) => p,
            Err(why) => {
                self.say(
                    kind,
                    Stage::ChooseGrasp,
                    GoalState::Failed,
                    &why.to_string(),
                );
                return None;
            }
        };
        tracing::info!(
            scene_ms,
            plan_ms = started.elapsed().as_secs_f64() * 1e3 - scene_ms,
            grasp = plan.grasp,
            tried = plan.tried,
            candidates = perceived.grasps.grasps.len(),
            "planned the task among the scene"
        );
        if let Some(g) = perceived.grasps.grasps.get(plan.grasp) {
            let p = &g.pose.position;
            tracing::info!(
                frame = %perceived.grasps.header.frame_id,
                x = p.x,
                y = p.y,
                z = p.z,
                graspable = ?perceived.chosen.graspable_point,
                "the chosen grasp's tcp"
            );
            self.status.grasp_chosen(&perceived.grasps.header, g);
        }
        let detail = format!(
            "grasp {} (score {:.2}), {} stages",
            plan.grasp,
            plan.score,
            plan.pick.len() + plan.apply.len()
        );
        self.say(kind, Stage::GraspChosen, GoalState::Done, &detail);
        Some(plan)
    }

    /// One look: detects, segments and proposes grasps on the perception nodes' newest frames,
    /// each milestone reported.
    async fn perceive_once(
        &self,
        query: PerceptionQuery<'_>,
    ) -> Result<Perceived, PerceptionError> {
        let kind = GoalKind::Task;
        let affordance = query.affordance;
        let status = &self.status;
        self.perception
            .perceive(query, |m| match m {
                Milestone::Detected { target, others } => status.say(
                    kind,
                    Stage::Detected,
                    GoalState::Done,
                    &format!("target {} and {others} other objects", target.id),
                ),
                Milestone::Segmented { chosen } => status.say(
                    kind,
                    Stage::Segmented,
                    GoalState::Done,
                    &format!(
                        "{} affords {affordance} (score {:.2})",
                        chosen.object_id, chosen.score
                    ),
                ),
            })
            .await
    }

    /// The collision model of the scene perception saw, with the arm at `q_now`, the chosen
    /// object left out (and the target, for the tool's use); none without a depth image.
    fn scene_of(&self, perceived: &Perceived, q_now: &[f64]) -> TaskScene {
        let Some(view) = self.perception.depth() else {
            tracing::warn!("no depth image: the motions are checked against the table only");
            return TaskScene::default();
        };
        let boxed = |id: &str| {
            perceived
                .detections
                .detections
                .iter()
                .find(|d| d.id == id)
                .map(|d| (point(&d.base_centroid), vector(&d.base_size)))
        };
        let target = (
            point(&perceived.target.base_centroid),
            vector(&perceived.target.base_size),
        );
        let Some(tool) = boxed(&perceived.chosen.object_id) else {
            return TaskScene::default(); // plan_task refuses it, naming why
        };
        match TaskScene::build(&self.planner, &view, q_now, tool, target) {
            Ok(scene) => {
                let cells = scene.pick.as_ref().map_or(0, |s| s.map.occupied());
                tracing::info!("collision model: {cells} cells of 1 cm above the table, the chosen object left out");
                scene
            }
            Err(e) => {
                tracing::warn!("no collision model of the scene: {e}");
                TaskScene::default()
            }
        }
    }

    /// Runs planned steps in order, reporting each as running and done (and the milestones
    /// after them). A step that fails holds the arm where it is and is returned, unreported.
    async fn run_steps(&mut self, kind: GoalKind, steps: &[Step]) -> Result<(), Halt> {
        for (done, step) in steps.iter().enumerate() {
            self.say(kind, step.stage(), GoalState::Running, "");
            let r = match step {
                Step::Move { trajectory, .. } => self.run_move(trajectory).await,
                Step::Gripper {
                    width,
                    effort,
                    expect_object,
                    ..
                } => self.run_gripper(*width, *effort, *expect_object).await,
                Step::Hold {
                    seconds, holding, ..
                } => self.run_hold(*seconds, *holding).await,
                Step::WaitForTouch {
                    timeout, threshold, ..
                } => self.run_wait_for_touch(*timeout, *threshold).await,
            };
            if let Step::Gripper { expect_object, .. } = step {
                self.carrying = r.is_ok() && *expect_object;
                self.lost_since = None;
            }
            if let Err(error) = r {
                self.safe_stop();
                return Err(Halt {
                    stage: step.stage(),
                    error,
                    done,
                });
            }
            self.say(kind, step.stage(), GoalState::Done, "");
            // Milestones a task's client follows.
            match step {
                Step::Gripper {
                    expect_object: true,
                    ..
                } => self.say(kind, Stage::Grasped, GoalState::Done, ""),
                Step::Move {
                    stage: Stage::Lift, ..
                } => self.say(kind, Stage::Lifted, GoalState::Done, ""),
                Step::Gripper {
                    stage: Stage::Release,
                    ..
                } => self.say(kind, Stage::HandedOver, GoalState::Done, ""),
                _ => {}
            }
        }
        Ok(())
    }

    /// Reports a halted step: `on_lost` when the held object was lost, else failed.
    fn say_halt(&self, kind: GoalKind, h: &Halt, on_lost: GoalState) {
        let state = match h.error {
            StepError::Slipped => on_lost,
            _ => GoalState::Failed,
        };
        self.say(kind, h.stage, state, &h.error.to_string());
    }

    fn holds(&self, s: &ArmState) -> bool {
        let c = &self.planner.config;
        grasp_held(s, c.grasp_min_opening, c.grasp_min_effort)
    }

    /// Whether a carried object is lost at state `s`: the grasp has read as lost for
    /// [`GRASP_LOST_AFTER`].
    fn carried_lost(&mut self, s: &ArmState) -> bool {
        if !self.carrying || self.holds(s) {
            self.lost_since = None;
            return false;
        }
        let since = *self.lost_since.get_or_insert(s.stamp);
        s.stamp - since >= GRASP_LOST_AFTER
    }

    /// Waits until the fingers closed or stopped (still for [`FINGERS_STILL`] s, at most
    /// [`FINGERS_SETTLE_MAX`] s of the robot's clock): fingers that closed on an object that
    /// slipped out are still closing when the lost grasp is read. The state then.
    async fn fingers_settled(&mut self) -> Result<ArmState, StepError> {
        let min = self.planner.config.grasp_min_opening;
        let mut s = self.next_state().await?;
        let (t0, start) = (s.stamp, Instant::now());
        let mut still_since = (s.finger, s.stamp);
        loop {
            let closed = s.finger.is_none_or(|f| f <= min);
            let moved = match (s.finger, still_since.0) {
                (Some(a), Some(b)) => (a - b).abs() >= 2e-4,
                _ => false,
            };
            if moved {
                still_since = (s.finger, s.stamp);
            }
            if closed
                || s.stamp - still_since.1 >= FINGERS_STILL
                || overdue(s.stamp, t0, FINGERS_SETTLE_MAX, start)
            {
                return Ok(s);
            }
            s = self.next_state().await?;
        }
    }

    /// Waits for the next joint state; errors when the topic has gone silent.
    async fn next_state(&mut self) -> Result<ArmState, StepError> {
        let timeout = Duration::from_secs_f64(self.planner.config.joint_states_timeout_s);
        self.arm
            .next_state(timeout)
            .await
            .map_err(StepError::Silent)?;
        self.arm
            .state()
            .ok_or(StepError::Silent(Silence::JointStates(
                timeout.as_secs_f64(),
            )))
    }

    async fn run_move(&mut self, t: &Trajectory) -> Result<(), StepError> {
        let t0 = self
            .arm
            .state()
            .ok_or(StepError::Silent(Silence::JointStates(0.0)))?
            .stamp;
        let goal = t.last_positions().unwrap_or(&[]).to_vec();
        self.arm.send_arm(t);
        let limit = t.duration() * 5.0 + 5.0;
        let start = Instant::now();
        loop {
            let s = self.next_state().await?;
            if self.carried_lost(&s) {
                return Err(StepError::Slipped);
            }
            // A NaN error counts as not arrived.
            let arrived = s.positions.len() == goal.len()
                && s.positions
                    .iter()
                    .zip(&goal)
                    .all(|(a, b)| (a - b).abs() < self.planner.config.goal_tolerance);
            if s.stamp >= t0 + t.duration() && arrived {
                return Ok(());
            }
            if overdue(s.stamp, t0, limit, start) {
                return Err(StepError::NotArrived(limit));
            }
        }
    }

    async fn run_gripper(
        &mut self,
        width: f64,
        effort: f64,
        expect_object: bool,
    ) -> Result<(), StepError> {
        let target = width / 2.0;
        let measured = self.arm.state().and_then(|s| s.finger).unwrap_or(target);
        let distance = [Some(measured), self.gripper_setpoint]
            .into_iter()
            .flatten()
            .map(|from| (target - from).abs())
            .fold(0.0, f64::max);
        let v = self.planner.gripper_limits.velocity * 0.8;
        let time = (distance / v).max(0.1);
        check_gripper(&self.planner.gripper_limits, target, effort, time)?;
        self.arm.send_gripper(target, effort, time);
        self.gripper_setpoint = Some(target);
        let start = Instant::now();
        let mut t0 = self.arm.state().map_or(f64::NAN, |s| s.stamp);
        let limit = time * 3.0 + 3.0;
        let mut still_since: Option<(f64, f64)> = None; // (finger position, stamp)
        loop {
            let s = self.next_state().await?;
            if t0.is_nan() {
                t0 = s.stamp;
            }
            let Some(f) = s.finger else { continue };
            if !expect_object && (f - target).abs() < 0.0015 {
                return Ok(());
            }
            if expect_object {
                if f <= self.planner.config.grasp_min_opening {
                    return Err(StepError::NothingGrasped);
                }
                // Closed on something: the fingers stopped moving for 0.3 s with contact.
                match still_since {
                    Some((p, since)) if (p - f).abs() < 2e-4 => {
                        if s.stamp - since > 0.3 {
                            return if self.holds(&s) {
                                Ok(())
                            } else {
                                Err(StepError::NothingGrasped)
                            };
                        }
                    }
                    _ => still_since = Some((f, s.stamp)),
                }
            }
            if overdue(s.stamp, t0, limit, start) {
                return Err(if expect_object {
                    StepError::FingersUnsettled(limit)
                } else {
                    StepError::GripperStuck(width)
                });
            }
        }
    }

    /// Holds still until the outside force on the tcp, read from the joint efforts
    /// ([`tcp_force_change`]), differs from that over the first [`TOUCH_BASELINE`] s by more
    /// than `threshold` N for [`TOUCH_AFTER`]: something outside the arm (a person's hand)
    /// pushes on what it holds.
    async fn run_wait_for_touch(&mut self, timeout: f64, threshold: f64) -> Result<(), StepError> {
        let t0 = self
            .arm
            .state()
            .ok_or(StepError::Silent(Silence::JointStates(0.0)))?
            .stamp;
        let start = Instant::now();
        let mut sum: Vec<f64> = Vec::new();
        let mut n = 0usize;
        let mut baseline: Option<Vec<f64>> = None;
        let mut touched_since: Option<f64> = None;
        loop {
            let s = self.next_state().await?;
            if self.carried_lost(&s) {
                return Err(StepError::Slipped);
            }
            let e = s.efforts.as_ref().ok_or(StepError::NoEfforts)?;
            if s.stamp < t0 + TOUCH_BASELINE {
                if sum.is_empty() {
                    sum = vec![0.0; e.len()];
                }
                for (acc, v) in sum.iter_mut().zip(e) {
                    *acc += v;
                }
                n += 1;
            } else {
                let base = baseline
                    .get_or_insert_with(|| sum.iter().map(|v| v / n.max(1) as f64).collect());
                let force = tcp_force_change(&self.planner.ik.chain, &s.positions, e, base);
                if force.is_some_and(|f| f > threshold) {
                    let since = *touched_since.get_or_insert(s.stamp);
                    if s.stamp - since >= TOUCH_AFTER {
                        return Ok(());
                    }
                } else {
                    touched_since = None;
                }
            }
            if overdue(s.stamp, t0, timeout, start) {
                return Err(StepError::NotTaken(timeout));
            }
        }
    }

    async fn run_hold(&mut self, seconds: f64, holding: bool) -> Result<(), StepError> {
        let t0 = self
            .arm
            .state()
            .ok_or(StepError::Silent(Silence::JointStates(0.0)))?
            .stamp;
        let start = Instant::now();
        loop {
            let s = self.next_state().await?;
            if holding && self.carried_lost(&s) {
                return Err(StepError::Slipped);
            }
            if s.stamp >= t0 + seconds {
                return Ok(());
            }
            if overdue(s.stamp, t0, seconds * 5.0 + 5.0, start) {
                return Err(StepError::NotArrived(seconds));
            }
        }
    }
}

/// How much a blade's grasp a millimetre higher counts against it, as millimetres further from
/// the functional part.
const HOLD_HEIGHT_WEIGHT: f64 = 2.0;

/// How far past the centroid of a container's handle, away from the container, its grasp is
/// aimed (m): the visible handle's centroid lies toward the wall, and a 2 cm finger pad centred
/// closer than about 1.5 cm to the wall touches it.
const HANDLE_OUTWARD: f64 = 0.01;

/// Why a task has no plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TaskPlanError {
    #[error("the chosen object `{0}` is not among the detections: its shape is unknown")]
    UnknownObject(String),
    /// `first_refusal`: why the best-ranked grasp could not be carried out.
    #[error(
        "none of {grasps} grasps can be carried out within the limits: {}",
        first_refusal.as_deref().unwrap_or("no grasps")
    )]
    NoGraspPlans {
        grasps: usize,
        first_refusal: Option<String>,
    },
}

/// Chooses the grasp and plans the task's motion from the arm at `q_now`: the primitive doing
/// `motion`, or with `None` the handover of the object to the target (the hand; candidates
/// deepest and closing along the handle first). Candidates are tried
/// nearest the functional part first (a grasp near a heavy head keeps the tool from turning in
/// the fingers; a blade's, deepest too, [`HOLD_HEIGHT_WEIGHT`]; a container's: nearest a point [`HANDLE_OUTWARD`] past its handle's middle,
/// closing across the handle), the proposer's score breaking near-ties; the first for which the
/// pick and the primitive both plan within the limits wins. Err: why none did.
pub fn plan_task(
    planner: &Planner,
    params: &PrimitiveParams,
    q_now: &[f64],
    motion: Option<Motion>,
    perceived: &Perceived,
    scene: &TaskScene,
) -> Result<TaskPlan, TaskPlanError> {
    let picking = planner.among(scene.pick.clone());
    let chosen = &perceived.chosen;
    let grasps = &perceived.grasps;
    let functional = point(&chosen.functional_point);
    let handle_axis = ToolUse::axis_between(point(&chosen.graspable_point), functional);
    let key = |g: &GraspCandidate| {
        let Ok(p) = planner.to_base(&grasps.header.frame_id, &g.pose.to_isometry()) else {
            return f64::INFINITY;
        };
        let at = Point3::from(p.translation.vector);
        let fit = match motion {
            // A container is held a little outward of its handle's middle, the fingers closing
            // across it: at the handle's root, or closing along it, a finger touches the wall.
            Some(Motion::Pour) => {
                let middle = point(&chosen.graspable_point) - handle_axis * HANDLE_OUTWARD;
                (at - middle).norm() + 0.1 * (p.rotation * Vector3::y()).dot(&handle_axis).abs()
            }
            // a blade slid under a flat target is held by as much of its handle as the fingers
            // take: held higher, it turns in the fingers under its weight, and a front 3 mm
            // higher than planned pushes the pancake along
            Some(Motion::Support | Motion::Flip) => {
                (at - functional).norm() + HOLD_HEIGHT_WEIGHT * at.z
            }
            Some(_) => (at - functional).norm(),
            // A handover holds the tool by its functional part alone, and the handle's weight
            // turns it about the fingers' closing line: the deepest grasp (lowest tcp) encloses
            // most of the part, and fingers that close along the handle hold that turn by their
            // pads' width (closed across it, they are its pivot).
            None => p.translation.z + 0.1 * (p.rotation * Vector3::y()).cross(&handle_axis).norm(),
        };
        fit - 0.05 * f64::from(g.score)
    };
    // The tool's box from the detector: what the limit gate checks of it once it is held.
    let tool_box = perceived
        .detections
        .detections
        .iter()
        .find(|d| d.id == chosen.object_id)
        .map(|d| (point(&d.base_centroid), vector(&d.base_size)))
        .ok_or_else(|| TaskPlanError::UnknownObject(chosen.object_id.clone()))?;
    // how far the tool reaches past its functional part, from its outline with the flat parts
    let reach = scene
        .tool_outline
        .map(|b| b.reach_along(&functional, &handle_axis));
    if let Some(r) = reach {
        tracing::info!(
            reach_mm = r * 1e3,
            "the tool's outline reaches past its functional part"
        );
    }
    let mut order: Vec<usize> = (0..grasps.grasps.len()).collect();
    order.sort_by(|a, b| key(&grasps.grasps[*a]).total_cmp(&key(&grasps.grasps[*b])));
    let mut first_refusal = None;
    for (tried, i) in order.into_iter().enumerate() {
        let g = &grasps.grasps[i];
        let planned = planner
            .to_base(&grasps.header.frame_id, &g.pose.to_isometry())
            .and_then(|grasp| {
                let tool = ToolUse {
                    grasp,
                    functional_point: functional,
                    graspable_point: point(&chosen.graspable_point),
                    target_centre: point(&perceived.target.base_centroid),
                    target_size: vector(&perceived.target.base_size),
                    reach,
                };
                let pick = picking.plan_pick(q_now, &grasp)?;
                let q_lifted = last_arm_positions(&pick).unwrap_or_else(|| q_now.to_vec());
                // the tool is carried from where the fingers close on it: the tcp at the end of
                // the approach as the arm's joints put it (the IK's answer, not the asked pose)
                let carried = planner
                    .ik
                    .chain
                    .forward(&approach_end(&pick).unwrap_or_else(|| q_lifted.clone()));
                let held = match &scene.tool {
                    Some(b) => HeldTool::from_oriented_box(&carried, &b.centre, b.yaw, &b.size),
                    None => HeldTool::from_box(&carried, &tool_box.0, &tool_box.1),
                }
                .ok_or(RefusedGoal::BadToolBox)?;
                let holding = planner.holding(held).among(scene.apply.clone());
                let apply = match motion {
                    Some(m) => plan_primitive(&holding, &q_lifted, m, &tool, params)?,
                    None => plan_handover(&holding, &q_lifted, &tool, params)?,
                };
                Ok((pick, apply))
            });
        match planned {
            Ok((pick, apply)) => {
                return Ok(TaskPlan {
                    grasp: i,
                    score: g.score,
                    tried: tried + 1,
                    pick,
                    apply,
                })
            }
            Err(e) => {
                first_refusal.get_or_insert(e.to_string());
            }
        }
    }
    Err(TaskPlanError::NoGraspPlans {
        grasps: grasps.grasps.len(),
        first_refusal,
    })
}

/// What a resumed primitive (`None`: the handover) still does, for the status.
fn what_is_left(motion: Option<Motion>, params: &PrimitiveParams) -> String {
    match motion {
        Some(Motion::Pound) => format!("pound resumes, {} strikes left", params.strikes),
        Some(Motion::Cut) => format!("cut resumes, {} strokes left", params.strokes),
        Some(m) => format!("{} starts over", m.affordance()),
        None => "the handover starts over".into(),
    }
}

/// The tcp pose at the end of a pick's approach: where the object was grasped.
fn grasp_tcp(planner: &Planner, pick: &[Step]) -> Option<Isometry3<f64>> {
    pick.iter().find_map(|s| match s {
        Step::Move {
            stage: Stage::Approach,
            trajectory,
        } => trajectory
            .last_positions()
            .map(|q| planner.ik.chain.forward(q)),
        _ => None,
    })
}

/// Where the arm is when the fingers close: the end of the pick's approach.
fn approach_end(steps: &[Step]) -> Option<Vec<f64>> {
    steps.iter().find_map(|s| match s {
        Step::Move {
            stage: Stage::Approach,
            trajectory,
        } => trajectory.last_positions().map(<[f64]>::to_vec),
        _ => None,
    })
}

fn last_arm_positions(steps: &[Step]) -> Option<Vec<f64>> {
    steps.iter().rev().find_map(|s| match s {
        Step::Move { trajectory, .. } => trajectory.last_positions().map(<[f64]>::to_vec),
        _ => None,
    })
}
