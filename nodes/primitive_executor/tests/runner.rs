//! The task runner driven by test doubles, with no DDS: a kinematic arm that follows the
//! trajectories it is sent (and a gripper that closes on an object of a given width), a
//! perception chain with a canned answer, and a status sink that keeps every report.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

use affgrasp_cell::perception::{
    FailureKind, Milestone, Perceived, PerceptionError, PerceptionQuery, StageTimes,
};
use affgrasp_wire::affgrasp::{
    AffordanceSegmentation, GraspCandidate, GraspCandidateArray, ObjectDetection,
    ObjectDetectionArray,
};
use affgrasp_wire::standard::{Header, Point, Pose, Vector3 as RosVector3};
use primitive_executor::primitives::PrimitiveParams;
use primitive_executor::runner::{plan_task, Arm, ArmState, Goal, Perception, Runner, Silence};
use primitive_executor::scene::TaskScene;
use primitive_executor::status::{GoalKind, GoalState, Report, Stage, StatusSink};
use primitive_executor::trajectory::{check, Trajectory};

mod common;
use common::{planner, top_grasp, HOME};

/// Clock step of the stand-in arm's states (s), as the sim's 100 Hz joint states.
const DT: f64 = 0.01;

/// A kinematic stand-in for the arm: it is where its trajectory says at each state's stamp,
/// and its finger moves to the commanded position, stopping at `object` (m per finger) when
/// one is between the fingers.
struct KinematicArm {
    q: Vec<f64>,
    finger: f64,
    stamp: f64,
    holding: bool,
    object: Option<f64>,
    trajectory: Option<(Trajectory, f64)>,
    finger_goal: f64,
    /// every arm trajectory with the positions it was sent from
    sent: Vec<(Vec<f64>, Trajectory)>,
    gripper_commands: usize,
    /// every gripper command: position, time
    gripper_sent: Vec<(f64, f64)>,
    /// the object falls out of the gripper once this many arm trajectories were sent: gone for
    /// good, or with `regain`, lying where the next close finds it (it was perceived again)
    drop_after_moves: Option<usize>,
    regain: bool,
    dropped: Option<f64>,
    /// the grasp loosens once this many arm trajectories were sent: the object stays between
    /// the fingers, which no longer squeeze it (`loose`), until they open
    loosen_after_moves: Option<usize>,
    loose: bool,
    /// the first this many closes of the gripper find nothing between the fingers (the object
    /// moved after it was perceived); `missing` while one of them is closed
    misses: usize,
    missing: bool,
    /// closes on the object that many times with the fingers never at rest on it (they creep
    /// back and forth: the object turns between them)
    creeps: usize,
    creeping: bool,
    /// no more states after this stamp
    silent_after: Option<f64>,
    /// report NaN joint positions from this stamp on
    nan_after: Option<f64>,
    /// from this stamp on, an outside wrench (force N, moment N m, base frame) acts at the tcp
    /// and the joint efforts carry it (J^T w): a hand pushing on the tool, or a tool turning in
    /// the fingers (a moment alone)
    wrench_after: Option<(f64, [f64; 6])>,
    chain: affgrasp_core::robot::Chain,
}

/// The stand-in arm's joint efforts at rest (N m, gravity).
const EFFORTS: [f64; 6] = [0.0, 4.0, 2.0, 0.0, 0.5, 0.0];

impl KinematicArm {
    fn new(object: Option<f64>) -> Self {
        KinematicArm {
            q: HOME.to_vec(),
            finger: 0.04,
            stamp: 10.0,
            holding: false,
            object,
            trajectory: None,
            finger_goal: 0.04,
            sent: vec![],
            gripper_commands: 0,
            gripper_sent: vec![],
            drop_after_moves: None,
            regain: false,
            dropped: None,
            loosen_after_moves: None,
            loose: false,
            misses: 0,
            missing: false,
            creeps: 0,
            creeping: false,
            silent_after: None,
            nan_after: None,
            wrench_after: None,
            chain: planner().ik.chain,
        }
    }

    fn step(&mut self) {
        self.stamp += DT;
        if let Some((t, t0)) = &self.trajectory {
            let elapsed = self.stamp - t0;
            if let Some(p) = t.points.iter().find(|p| p.time >= elapsed) {
                self.q = p.positions.clone();
            } else if let Some(last) = t.last_positions() {
                self.q = last.to_vec();
            }
        }
        let v = 0.1 * DT; // m/s per finger
        let mut f = self.finger + (self.finger_goal - self.finger).clamp(-v, v);
        if let Some(w) = self.object.filter(|_| !self.missing) {
            if self.finger >= w && f < w {
                f = w;
                self.holding = true;
            }
            if self.creeping && self.holding && self.finger_goal < w {
                f = w - 5e-4 * (self.stamp * 20.0).sin().abs();
            }
        }
        if f > self.object.unwrap_or(f64::INFINITY) + 1e-3 {
            self.holding = false;
        }
        self.finger = f;
        if self.drop_after_moves.is_some_and(|n| self.sent.len() >= n) {
            self.holding = false;
            self.dropped = self.object.take();
            if self.regain {
                self.drop_after_moves = None;
            }
        }
        if self
            .loosen_after_moves
            .is_some_and(|n| self.sent.len() >= n)
        {
            self.loose = true;
            self.loosen_after_moves = None;
        }
    }
}

impl Arm for KinematicArm {
    fn state(&self) -> Option<ArmState> {
        let nan = self.nan_after.is_some_and(|t| self.stamp >= t);
        Some(ArmState {
            positions: if nan {
                vec![f64::NAN; self.q.len()]
            } else {
                self.q.clone()
            },
            efforts: Some({
                let mut e = nalgebra::DVector::from_row_slice(&EFFORTS);
                if let Some((_, w)) = self.wrench_after.filter(|(t, _)| self.stamp >= *t) {
                    let (_, jac) = self.chain.forward_with_jacobian(&self.q);
                    e += jac.transpose() * nalgebra::DVector::from_row_slice(&w);
                }
                e.iter().copied().collect()
            }),
            finger: Some(self.finger),
            // a position servo squeezing the object; nothing when free
            finger_effort: Some(if self.holding && !self.loose {
                -15.0
            } else {
                0.0
            }),
            stamp: self.stamp,
        })
    }

    async fn next_state(&mut self, timeout: Duration) -> Result<(), Silence> {
        if self.silent_after.is_some_and(|t| self.stamp >= t) {
            return Err(Silence::JointStates(timeout.as_secs_f64()));
        }
        self.step();
        Ok(())
    }

    fn send_arm(&mut self, trajectory: &Trajectory) {
        self.sent.push((self.q.clone(), trajectory.clone()));
        self.trajectory = Some((trajectory.clone(), self.stamp));
    }

    fn send_gripper(&mut self, position: f64, _effort: f64, time: f64) {
        self.gripper_commands += 1;
        self.gripper_sent.push((position, time));
        if position < self.finger {
            self.missing = self.misses > 0;
            self.misses = self.misses.saturating_sub(1);
            self.creeping = self.creeps > 0;
            self.creeps = self.creeps.saturating_sub(1);
            if self.regain && self.object.is_none() {
                self.object = self.dropped.take();
            }
        } else {
            self.loose = false;
        }
        self.finger_goal = position;
    }
}

/// Perception with a canned answer (after `first`, the first call's failure, where set); counts
/// its calls and keeps what each asked for: target, named tool, handover.
struct CannedPerception {
    answer: Result<Perceived, PerceptionError>,
    first: Mutex<Option<PerceptionError>>,
    calls: AtomicUsize,
    queries: Mutex<Vec<(String, Option<String>, bool)>>,
}

impl Perception for CannedPerception {
    async fn perceive<F>(
        &self,
        query: PerceptionQuery<'_>,
        mut on_milestone: F,
    ) -> Result<Perceived, PerceptionError>
    where
        F: FnMut(Milestone<'_>) + Send,
    {
        self.calls.fetch_add(1, Ordering::SeqCst);
        self.queries.lock().unwrap().push((
            query.target.to_string(),
            query.tool.map(String::from),
            query.handover,
        ));
        if let Some(e) = self.first.lock().unwrap().take() {
            return Err(e);
        }
        let p = self.answer.clone()?;
        on_milestone(Milestone::Detected {
            target: &p.target,
            others: p.detections.detections.len() - 1,
        });
        on_milestone(Milestone::Segmented { chosen: &p.chosen });
        Ok(p)
    }
}

/// The statuses said, and the grasps said chosen.
#[derive(Default)]
struct Recorded(Mutex<Vec<Report>>, Mutex<Vec<(Header, GraspCandidate)>>);

impl StatusSink for Recorded {
    fn report(&self, report: Report) {
        self.0.lock().unwrap().push(report);
    }
    fn grasp_chosen(&self, header: &Header, grasp: &GraspCandidate) {
        self.1.lock().unwrap().push((header.clone(), grasp.clone()));
    }
}

impl Recorded {
    fn lines(&self) -> Vec<String> {
        self.0.lock().unwrap().iter().map(Report::message).collect()
    }
    fn finals(&self) -> Vec<Report> {
        let r = self.0.lock().unwrap();
        r.iter().filter(|r| r.is_final()).cloned().collect()
    }
    fn count(&self, stage: Stage, state: GoalState) -> usize {
        let r = self.0.lock().unwrap();
        r.iter()
            .filter(|r| r.stage == stage && r.state == state)
            .count()
    }
}

fn p(x: f64, y: f64, z: f64) -> Point {
    Point { x, y, z }
}

/// A tool lying along x with its handle at x = 0.40 and its functional part 12 cm further; a
/// 7 cm target at (0.45, 0.15); two grasp candidates on the handle, in `base_link`.
fn perceived(tool: &str) -> Perceived {
    let target = ObjectDetection {
        id: "target_0".into(),
        label: "cake".into(),
        base_centroid: p(0.45, 0.15, 0.035),
        base_size: RosVector3 {
            x: 0.12,
            y: 0.12,
            z: 0.07,
        },
        ..Default::default()
    };
    let tool_det = ObjectDetection {
        id: "object_1".into(),
        label: tool.into(),
        base_centroid: p(0.46, -0.10, 0.01),
        base_size: RosVector3 {
            x: 0.24,
            y: 0.03,
            z: 0.02,
        },
        ..Default::default()
    };
    let grasp = |x: f64, score: f32| GraspCandidate {
        pose: Pose::from_isometry(&top_grasp(x, -0.10, 0.02, std::f64::consts::FRAC_PI_2)),
        width: 0.02,
        score,
        object_id: "object_1".into(),
        part: "graspable".into(),
    };
    Perceived {
        detections: ObjectDetectionArray {
            header: Header::default(),
            target_id: "target_0".into(),
            detections: vec![target.clone(), tool_det],
        },
        target,
        chosen: AffordanceSegmentation {
            object_id: "object_1".into(),
            affordance: "cut".into(),
            score: 0.9,
            graspable_point: p(0.40, -0.10, 0.02),
            functional_point: p(0.52, -0.10, 0.015),
            ..Default::default()
        },
        grasps: GraspCandidateArray {
            header: Header {
                frame_id: "base_link".into(),
                ..Default::default()
            },
            grasps: vec![grasp(0.38, 0.8), grasp(0.41, 0.7)],
        },
        crops: 1,
        times: StageTimes::default(),
    }
}

type TestRunner = Runner<KinematicArm, CannedPerception, Recorded>;

fn runner(arm: KinematicArm, answer: Result<Perceived, PerceptionError>) -> TestRunner {
    let perception = CannedPerception {
        answer,
        first: Mutex::default(),
        calls: AtomicUsize::new(0),
        queries: Mutex::default(),
    };
    Runner::new(planner(), arm, perception, Recorded::default())
}

fn run(r: &mut TestRunner, goal: Goal) {
    tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .unwrap()
        .block_on(r.execute(goal));
}

/// Every trajectory the arm was sent passes the limit gate from where the arm was.
fn assert_all_gated(r: &TestRunner) {
    for (q0, t) in &r.arm.sent {
        if t.points.len() == 1 {
            // a hold where the arm is
            assert_eq!(&t.points[0].positions, q0);
            continue;
        }
        check(t, q0, &r.planner.ik.chain, &r.planner.limits).unwrap();
    }
}

#[test]
fn a_cut_task_runs_its_named_stages_in_order_and_ends_all_stages_done() {
    let mut r = runner(KinematicArm::new(Some(0.01)), Ok(perceived("knife")));
    run(&mut r, Goal::Task("cut the cake".into()));
    let lines = r.status().lines();
    let finals = r.status().finals();
    assert_eq!(finals.len(), 1, "{lines:#?}");
    assert_eq!(finals[0].stage, Stage::AllStages, "{lines:#?}");
    assert_eq!(finals[0].state, GoalState::Done);
    // the stages that finished, in order (the sawing strokes as one)
    let mut done: Vec<&str> = vec![];
    for r in r.status().0.lock().unwrap().iter() {
        assert_eq!(r.goal, GoalKind::Task);
        if r.state == GoalState::Done && done.last() != Some(&r.stage.as_str()) {
            done.push(r.stage.as_str());
        }
    }
    assert_eq!(
        done,
        [
            "parse",
            "detected",
            "segmented",
            "grasp chosen",
            "open gripper",
            "move to pre-grasp",
            "approach",
            "close gripper",
            "grasped",
            "lift",
            "lifted",
            "hold",
            "move above target",
            "lower onto target",
            "saw",
            "raise",
            "applied",
            "all stages"
        ],
        "{lines:#?}"
    );
    assert_eq!(r.status().count(Stage::Saw, GoalState::Done), 6);
    assert!(
        lines[0].starts_with("task: parse: done: cut cake"),
        "{lines:#?}"
    );
    let said = lines
        .iter()
        .find_map(|l| l.strip_prefix("task: grasp chosen: done: grasp "))
        .expect("grasp chosen");
    // the grasp said chosen is the candidate the status names, in the candidates' frame
    let index: usize = said.split(' ').next().unwrap().parse().unwrap();
    let chosen = r.status().1.lock().unwrap().clone();
    assert_eq!(chosen.len(), 1);
    assert_eq!(chosen[0].0.frame_id, "base_link");
    assert_eq!(chosen[0].1, perceived("knife").grasps.grasps[index]);
    // every motion went through the gate; the gripper opened and closed
    // pre-grasp, approach, lift; move above target, lower, six strokes, raise
    assert_eq!(r.arm.sent.len(), 3 + 9);
    assert_all_gated(&r);
    assert_eq!(r.arm.gripper_commands, 2);
}

#[test]
fn verbs_without_a_primitive_and_tools_the_library_lacks_are_refused_at_parse_before_anything_moves(
) {
    for (task, why) in [
        ("scoop the beans", "no `scoop` primitive"),
        (
            "hand me the lightsaber",
            "\"lightsaber\" is not a tool the cell knows",
        ),
        ("pass me the cake", "\"cake\" is not a tool the cell knows"),
        (
            "cut the cake with the chainsaw",
            "\"chainsaw\" is not a tool the cell knows",
        ),
        ("", "empty"),
        ("cut", "needs a target"),
    ] {
        let mut r = runner(KinematicArm::new(Some(0.01)), Ok(perceived("knife")));
        run(&mut r, Goal::Task(task.into()));
        let finals = r.status().finals();
        assert_eq!(finals.len(), 1, "{task}");
        assert_eq!(
            (finals[0].stage, finals[0].state),
            (Stage::Parse, GoalState::Refused),
            "{task}"
        );
        assert!(finals[0].detail.contains(why), "{task}: {:?}", finals[0]);
        assert_eq!(r.perception().calls.load(Ordering::SeqCst), 0, "{task}");
        assert!(
            r.arm.sent.is_empty() && r.arm.gripper_commands == 0,
            "{task}"
        );
    }
}

#[test]
fn a_tool_the_task_names_is_asked_of_perception_and_its_absence_refuses_the_task() {
    let mut r = runner(KinematicArm::new(Some(0.01)), Ok(perceived("scissors")));
    run(&mut r, Goal::Task("cut the cake with the scissors".into()));
    run(&mut r, Goal::Task("cut cake".into()));
    let tools: Vec<_> = r
        .perception()
        .queries
        .lock()
        .unwrap()
        .iter()
        .map(|q| q.1.clone())
        .collect();
    assert_eq!(tools, [Some("scissors".to_string()), None]);

    let err = PerceptionError {
        stage: "segment",
        reason: "the task names `scissors`, and there is none in view (seen: knife)".into(),
        kind: FailureKind::Refused,
    };
    let mut r = runner(KinematicArm::new(Some(0.01)), Err(err.clone()));
    run(&mut r, Goal::Task("cut the cake with the scissors".into()));
    let finals = r.status().finals();
    assert_eq!(finals.len(), 1);
    assert_eq!(finals[0].stage, Stage::Segment);
    assert_eq!(finals[0].state, GoalState::Refused);
    assert_eq!(finals[0].detail, err.reason);
    assert!(r.arm.sent.is_empty());
    // a refusal is final: no second look
    assert_eq!(r.perception().calls.load(Ordering::SeqCst), 1);
}

#[test]
fn a_perception_failure_ends_the_task_at_its_stage_with_the_reason_after_its_looks() {
    // a stage that answered with a failure is asked again on a newer frame (2 looks by default);
    // a lost service is not
    for (stage, reason, kind, looks) in [
        ("detect", "no `cake` in the scene", FailureKind::Failed, 2),
        ("segment", "no object affords cut", FailureKind::Failed, 2),
        (
            "choose grasp",
            "no grasp on the graspable part",
            FailureKind::Failed,
            2,
        ),
        (
            "segment",
            "the segmenter: no answer within 10 s",
            FailureKind::Lost,
            1,
        ),
    ] {
        let err = PerceptionError {
            stage,
            reason: reason.into(),
            kind,
        };
        let mut r = runner(KinematicArm::new(Some(0.01)), Err(err));
        run(&mut r, Goal::Task("cut cake".into()));
        let finals = r.status().finals();
        assert_eq!(finals.len(), 1);
        assert_eq!(finals[0].stage.as_str(), stage);
        assert_eq!(finals[0].state, GoalState::Failed);
        assert_eq!(finals[0].detail, reason);
        assert!(r.arm.sent.is_empty());
        assert_eq!(
            r.perception().calls.load(Ordering::SeqCst),
            looks,
            "{reason}"
        );
        let again = format!("task: retry: running: look 2 of 2 after {stage}: {reason}");
        assert_eq!(
            r.status().lines().contains(&again),
            looks == 2,
            "{:?}",
            r.status().lines()
        );
    }
}

#[test]
fn a_part_too_small_on_one_frame_is_looked_at_again_and_the_task_goes_on() {
    let mut r = runner(KinematicArm::new(Some(0.01)), Ok(perceived("knife")));
    *r.perception().first.lock().unwrap() = Some(PerceptionError {
        stage: "choose grasp",
        reason: "no grasp on the grasp part: the part has 1 points with depth, 8 needed".into(),
        kind: FailureKind::Failed,
    });
    run(&mut r, Goal::Task("cut cake".into()));
    assert_eq!(r.perception().calls.load(Ordering::SeqCst), 2);
    let lines = r.status().lines();
    let look = lines.iter().position(|l| {
        l.starts_with("task: retry: running: look 2 of 2 after choose grasp: no grasp")
    });
    let done = lines
        .iter()
        .position(|l| l == "task: retry: done: look 2 of 2");
    let chosen = lines
        .iter()
        .position(|l| l.starts_with("task: grasp chosen: done"));
    assert!(look < done && done < chosen && look.is_some(), "{lines:?}");
    let finals = r.status().finals();
    assert_eq!(finals.len(), 1);
    assert_eq!(
        (finals[0].stage, finals[0].state),
        (Stage::AllStages, GoalState::Done),
        "{lines:?}"
    );
    assert_all_gated(&r);
}

#[test]
fn grasps_that_cannot_be_carried_out_are_refused_before_any_motion() {
    let mut far = perceived("knife");
    for g in &mut far.grasps.grasps {
        g.pose.position.x = 1.6; // out of reach
    }
    let mut r = runner(KinematicArm::new(Some(0.01)), Ok(far));
    run(&mut r, Goal::Task("cut cake".into()));
    let finals = r.status().finals();
    assert_eq!(
        (finals[0].stage, finals[0].state),
        (Stage::ChooseGrasp, GoalState::Failed)
    );
    assert!(
        finals[0]
            .detail
            .starts_with("none of 2 grasps can be carried out"),
        "{:?}",
        finals[0]
    );
    assert!(r.arm.sent.is_empty() && r.arm.gripper_commands == 0);
}

#[test]
fn a_grasp_that_closes_on_nothing_every_try_fails_and_the_arm_holds_where_it_is() {
    let mut r = runner(KinematicArm::new(None), Ok(perceived("knife")));
    run(&mut r, Goal::Task("cut cake".into()));
    let finals = r.status().finals();
    let lines = r.status().lines();
    assert_eq!(
        (finals[0].stage, finals[0].state),
        (Stage::CloseGripper, GoalState::Failed),
        "{lines:#?}"
    );
    assert_eq!(
        finals[0].detail,
        "the gripper closed on nothing (try 3 of 3)"
    );
    // each try perceived the scene again and was announced
    assert_eq!(r.perception().calls.load(Ordering::SeqCst), 3);
    assert_eq!(r.status().count(Stage::Retry, GoalState::Running), 2);
    // the last arm command holds the measured positions; no lift was sent
    let (q0, last) = r.arm.sent.last().unwrap();
    assert_eq!(last.points.len(), 1);
    assert_eq!(&last.points[0].positions, q0);
    assert_eq!(r.status().count(Stage::Lift, GoalState::Running), 0);
    assert_all_gated(&r);
}

/// The stages of the lines from `from` on that were reported done, in order.
fn done_stages(lines: &[String], from: usize) -> Vec<&str> {
    lines[from..]
        .iter()
        .filter(|l| l.ends_with(": done") || l.contains(": done: "))
        .map(|l| l.split(": done").next().unwrap())
        .collect()
}

/// The index of the first `retry: running` line.
fn first_retry(lines: &[String]) -> usize {
    lines
        .iter()
        .position(|l| l.starts_with("task: retry: running"))
        .unwrap_or_else(|| panic!("no retry: {lines:#?}"))
}

/// Runs "cut cake" with a knife in view on `arm`; asserts it ended once, all stages done, and
/// returns the runner and its status lines.
fn cut_cake_done(arm: KinematicArm) -> (TestRunner, Vec<String>) {
    let mut r = runner(arm, Ok(perceived("knife")));
    run(&mut r, Goal::Task("cut cake".into()));
    let lines = r.status().lines();
    let finals = r.status().finals();
    assert_eq!(finals.len(), 1, "{lines:#?}");
    assert_eq!(finals[0].stage, Stage::AllStages, "{lines:#?}");
    (r, lines)
}

#[test]
fn a_missed_grasp_is_released_backed_off_perceived_again_and_the_next_try_succeeds() {
    let mut arm = KinematicArm::new(Some(0.01));
    arm.misses = 1;
    let (r, lines) = cut_cake_done(arm);
    let retry = first_retry(&lines);
    assert_eq!(
        lines[retry],
        "task: retry: running: try 2 of 3 after close gripper: the gripper closed on nothing"
    );
    // then: open, back off, a new perception and grasp, and the pick again
    assert_eq!(
        done_stages(&lines, retry + 1)[..6],
        [
            "task: open gripper",
            "task: retreat",
            "task: retry",
            "task: detected",
            "task: segmented",
            "task: grasp chosen"
        ],
        "{lines:#?}"
    );
    assert_eq!(r.perception().calls.load(Ordering::SeqCst), 2);
    assert_eq!(r.status().count(Stage::Grasped, GoalState::Done), 1);
    // the retreat went up, away from the table (the approach is top-down)
    let planner = &r.planner;
    let retreat = r
        .arm
        .sent
        .iter()
        .map(|(q0, t)| {
            (
                planner.ik.chain.forward(q0),
                planner.ik.chain.forward(t.last_positions().unwrap()),
            )
        })
        .find(|(a, b)| b.translation.z - a.translation.z > 0.9 * planner.config.approach_distance)
        .is_some();
    assert!(retreat, "no move backed off by the approach distance");
    assert_all_gated(&r);
}

#[test]
fn fingers_that_never_come_to_rest_on_the_object_are_a_missed_grasp_tried_again() {
    let mut arm = KinematicArm::new(Some(0.01));
    arm.creeps = 1;
    let (r, lines) = cut_cake_done(arm);
    let retry = &lines[first_retry(&lines)];
    assert!(
        retry.starts_with(
            "task: retry: running: try 2 of 3 after close gripper: the fingers closing on the \
             object did not come to rest within"
        ),
        "{retry}"
    );
    assert_eq!(r.perception().calls.load(Ordering::SeqCst), 2);
    assert_all_gated(&r);
}

#[test]
fn with_one_grasp_try_a_miss_fails_at_once() {
    let mut arm = KinematicArm::new(Some(0.01));
    arm.misses = 1;
    let mut r = runner(arm, Ok(perceived("knife")));
    r.planner.config.grasp_tries = 1;
    run(&mut r, Goal::Task("cut cake".into()));
    let finals = r.status().finals();
    assert_eq!(
        (finals[0].stage, finals[0].state, finals[0].detail.as_str()),
        (
            Stage::CloseGripper,
            GoalState::Failed,
            "the gripper closed on nothing"
        )
    );
    assert_eq!(r.perception().calls.load(Ordering::SeqCst), 1);
}

#[test]
fn a_tool_lost_in_use_with_no_try_left_backs_off_and_stops_and_nothing_more_is_struck() {
    let mut arm = KinematicArm::new(Some(0.01));
    // pre-grasp, approach, lift, move above target, then the first strike: lost during it
    arm.drop_after_moves = Some(5);
    let mut r = runner(arm, Ok(perceived("hammer")));
    r.planner.config.grasp_tries = 1;
    run(&mut r, Goal::Task("pound the nail".into()));
    let lines = r.status().lines();
    let finals = r.status().finals();
    assert_eq!(finals.len(), 1, "{lines:#?}");
    assert_eq!(
        (finals[0].stage, finals[0].state, finals[0].detail.as_str()),
        (
            Stage::Strike,
            GoalState::Stopped,
            "the object slipped out of the gripper; the arm backed off"
        ),
        "{lines:#?}"
    );
    assert_eq!(r.status().count(Stage::Strike, GoalState::Running), 1);
    assert_eq!(r.status().count(Stage::Applied, GoalState::Done), 0);
    // after the strike that lost the tool: a hold where the arm was, then the back-off, up
    assert_eq!(r.arm.sent.len(), 7, "{lines:#?}");
    assert_eq!(r.arm.sent[5].1.points.len(), 1);
    let (q0, back) = &r.arm.sent[6];
    let fk = |q: &[f64]| r.planner.ik.chain.forward(q).translation.z;
    let up = fk(back.last_positions().unwrap()) - fk(q0);
    assert!(
        up > 0.9 * r.planner.config.approach_distance,
        "backed off {up} m up"
    );
    assert_all_gated(&r);
}

#[test]
fn a_tool_lost_in_use_is_grasped_again_and_the_primitive_resumes_with_the_strikes_left() {
    let mut arm = KinematicArm::new(Some(0.01));
    // pre-grasp, approach, lift, move above target, strike, raise, then the second strike
    arm.drop_after_moves = Some(7);
    arm.regain = true;
    let mut r = runner(arm, Ok(perceived("hammer")));
    run(&mut r, Goal::Task("pound the nail".into()));
    let lines = r.status().lines();
    let finals = r.status().finals();
    assert_eq!(finals.len(), 1, "{lines:#?}");
    assert_eq!(finals[0].stage, Stage::AllStages, "{lines:#?}");
    let retry = first_retry(&lines);
    assert_eq!(
        lines[retry],
        "task: retry: running: try 2 of 3 after strike: the object slipped out of the gripper"
    );
    // the fingers closed on nothing: open, back off, look again, grasp and resume
    let after = done_stages(&lines, retry + 1);
    assert_eq!(
        after[..8],
        [
            "task: open gripper",
            "task: retreat",
            "task: retry",
            "task: detected",
            "task: segmented",
            "task: grasp chosen",
            "task: open gripper",
            "task: move to pre-grasp"
        ],
        "{lines:#?}"
    );
    assert!(
        lines.contains(&"task: retry: done: try 2 of 3: pound resumes, 2 strikes left".into()),
        "{lines:#?}"
    );
    // 1 strike before the slip, the one it cut short, then the 2 left
    assert_eq!(r.status().count(Stage::Strike, GoalState::Running), 4);
    assert_eq!(r.status().count(Stage::Strike, GoalState::Done), 3);
    assert_eq!(r.status().count(Stage::Grasped, GoalState::Done), 2);
    assert_eq!(r.perception().calls.load(Ordering::SeqCst), 2);
    assert_all_gated(&r);
}

#[test]
fn a_tool_still_in_the_fingers_when_its_grasp_loosens_is_put_down_where_it_was_grasped() {
    let mut arm = KinematicArm::new(Some(0.01));
    // loosens during the first strike: the fingers stay open on it, squeezing nothing
    arm.loosen_after_moves = Some(5);
    let mut r = runner(arm, Ok(perceived("hammer")));
    run(&mut r, Goal::Task("pound the nail".into()));
    let lines = r.status().lines();
    let finals = r.status().finals();
    assert_eq!(finals[0].stage, Stage::AllStages, "{lines:#?}");
    let retry = first_retry(&lines);
    assert_eq!(
        done_stages(&lines, retry + 1)[..5],
        [
            "task: move above place",
            "task: lower",
            "task: open gripper",
            "task: retreat",
            "task: retry"
        ],
        "{lines:#?}"
    );
    // lowered to where the approach ended: the tool lies where it was grasped
    let approach_end = r.arm.sent[1].1.last_positions().unwrap().to_vec();
    let lower = r
        .arm
        .sent
        .iter()
        .skip(6)
        .map(|(_, t)| t.last_positions().unwrap().to_vec())
        .nth(1)
        .unwrap();
    let at = |q: &[f64]| r.planner.ik.chain.forward(q).translation.vector;
    assert!(
        (at(&lower) - at(&approach_end)).norm() < 1e-3,
        "{:?} vs {:?}",
        at(&lower),
        at(&approach_end)
    );
    assert_eq!(r.status().count(Stage::Strike, GoalState::Done), 3);
    assert_all_gated(&r);
}

#[test]
fn an_object_lost_during_the_pick_is_tried_again_and_with_one_try_fails_the_goal() {
    let lost_on_lift = || {
        let mut arm = KinematicArm::new(Some(0.01));
        arm.drop_after_moves = Some(3); // during the lift; gone for good
        arm
    };
    let mut r = runner(lost_on_lift(), Ok(perceived("knife")));
    run(&mut r, Goal::Task("cut cake".into()));
    let lines = r.status().lines();
    assert!(
        lines.contains(
            &"task: retry: running: try 2 of 3 after lift: the object slipped out of the gripper"
                .to_string()
        ),
        "{lines:#?}"
    );
    let mut r = runner(lost_on_lift(), Ok(perceived("knife")));
    r.planner.config.grasp_tries = 1;
    run(&mut r, Goal::Task("cut cake".into()));
    let finals = r.status().finals();
    assert_eq!(
        (finals[0].stage, finals[0].state),
        (Stage::Lift, GoalState::Failed),
        "{:?}",
        r.status().lines()
    );
}

#[test]
fn silent_joint_states_fail_the_running_stage() {
    let mut arm = KinematicArm::new(Some(0.01));
    arm.silent_after = Some(11.0);
    let mut r = runner(arm, Ok(perceived("knife")));
    let grasp = top_grasp(0.45, 0.05, 0.03, 0.4);
    run(
        &mut r,
        Goal::Pick {
            frame: "base_link".into(),
            pose: grasp,
        },
    );
    let finals = r.status().finals();
    assert_eq!(finals[0].state, GoalState::Failed);
    assert!(
        finals[0]
            .detail
            .starts_with("arm driver lost: /joint_states silent for"),
        "{:?}",
        finals[0]
    );
    assert_eq!(finals[0].goal, GoalKind::Pick);
}

#[test]
fn nan_joint_states_never_count_as_arrived() {
    let mut arm = KinematicArm::new(Some(0.01));
    arm.nan_after = Some(10.5);
    let mut r = runner(arm, Ok(perceived("knife")));
    run(
        &mut r,
        Goal::Pick {
            frame: "base_link".into(),
            pose: top_grasp(0.45, 0.05, 0.03, 0.4),
        },
    );
    let finals = r.status().finals();
    assert_eq!(
        (finals[0].stage, finals[0].state),
        (Stage::MoveToPreGrasp, GoalState::Failed),
        "{:?}",
        r.status().lines()
    );
    assert!(
        finals[0].detail.contains("did not reach"),
        "{:?}",
        finals[0]
    );
    // the safe stop at the NaN positions fails the gate and is not sent: the arm got the
    // pre-grasp move only, and every value it got is finite
    assert_eq!(r.arm.sent.len(), 1, "{:?}", r.arm.sent.last());
    let (from, t) = &r.arm.sent[0];
    check(t, from, &r.planner.ik.chain, &r.planner.limits).unwrap();
}

#[test]
fn a_pick_in_an_unknown_frame_is_refused_at_plan() {
    let mut r = runner(KinematicArm::new(Some(0.01)), Ok(perceived("knife")));
    run(
        &mut r,
        Goal::Pick {
            frame: "no_such_frame".into(),
            pose: top_grasp(0.45, 0.05, 0.03, 0.4),
        },
    );
    let finals = r.status().finals();
    assert_eq!(
        (finals[0].stage, finals[0].state),
        (Stage::Plan, GoalState::Refused)
    );
    assert!(finals[0].detail.contains("no_such_frame"));
    assert!(r.arm.sent.is_empty());
}

#[test]
fn the_gripper_gate_refuses_commands_outside_the_urdf_limits() {
    use primitive_executor::runner::{check_gripper, StepError};
    let limits = planner().gripper_limits;
    assert!(check_gripper(&limits, limits.upper, limits.effort, 0.5).is_ok());
    assert!(check_gripper(&limits, limits.lower, 0.0, 0.1).is_ok());
    for (pos, effort, time) in [
        (limits.upper + 1e-3, 1.0, 0.5),
        (limits.lower - 1e-3, 1.0, 0.5),
        (f64::NAN, 1.0, 0.5),
        (0.01, limits.effort + 1.0, 0.5),
        (0.01, -1.0, 0.5),
        (0.01, f64::NAN, 0.5),
        (0.01, 1.0, 0.0),
        (0.01, 1.0, f64::INFINITY),
    ] {
        let e = check_gripper(&limits, pos, effort, time).unwrap_err();
        assert!(
            matches!(e, StepError::GripperRefused(_)),
            "{pos} {effort} {time}: {e}"
        );
    }
}

/// Every gripper command the runner sends passes the gate: with the finger's lower limit raised
/// above the close's target (0 m), the open goes out, the close is refused and never sent.
#[test]
fn a_gripper_command_outside_the_limits_is_never_sent_and_fails_its_stage() {
    let mut r = runner(KinematicArm::new(Some(0.01)), Ok(perceived("knife")));
    r.planner.gripper_limits.lower = 0.005;
    run(&mut r, Goal::Task("cut cake".into()));
    let finals = r.status().finals();
    assert_eq!(
        (finals[0].stage, finals[0].state),
        (Stage::CloseGripper, GoalState::Failed),
        "{:#?}",
        r.status().lines()
    );
    assert!(
        finals[0]
            .detail
            .starts_with("gripper command refused: finger position 0 outside [0.005,"),
        "{}",
        finals[0].detail
    );
    let lower = r.planner.gripper_limits.lower;
    assert_eq!(r.arm.gripper_commands, 1, "{:?}", r.arm.gripper_sent);
    assert!(r.arm.gripper_sent.iter().all(|(p, _)| *p >= lower));
}

/// A handover's perception: the hand as the target at (0.50, -0.30), the hammer's grasps on its
/// head (the functional part).
fn perceived_handover() -> Perceived {
    let mut p = perceived("hammer");
    p.target.label = "hand".into();
    p.target.base_centroid = self::p(0.50, -0.30, 0.032);
    p.target.base_size = RosVector3 {
        x: 0.13,
        y: 0.30,
        z: 0.064,
    };
    p.detections.detections[0] = p.target.clone();
    for (g, x) in p.grasps.grasps.iter_mut().zip([0.52, 0.50]) {
        g.pose = Pose::from_isometry(&top_grasp(x, -0.10, 0.02, std::f64::consts::FRAC_PI_2));
        g.part = "functional".into();
    }
    p
}

#[test]
fn a_handover_offers_the_handle_and_lets_go_only_once_the_hand_touches_it() {
    let mut arm = KinematicArm::new(Some(0.01));
    // the hand pushes the handle up with 3 N
    arm.wrench_after = Some((40.0, [0.0, 0.0, 3.0, 0.0, 0.0, 0.0]));
    let mut r = runner(arm, Ok(perceived_handover()));
    run(&mut r, Goal::Task("hand me the hammer".into()));
    let lines = r.status().lines();
    assert_eq!(
        *r.perception().queries.lock().unwrap(),
        [("hand".to_string(), Some("hammer".to_string()), true)]
    );
    let finals = r.status().finals();
    assert_eq!(finals.len(), 1, "{lines:#?}");
    assert_eq!(
        (finals[0].stage, finals[0].state),
        (Stage::AllStages, GoalState::Done),
        "{lines:#?}"
    );
    for stage in [
        Stage::MoveToHand,
        Stage::Offer,
        Stage::WaitForHand,
        Stage::Release,
        Stage::Retreat,
    ] {
        assert_eq!(r.status().count(stage, GoalState::Done), 1, "{stage}");
    }
    assert_eq!(r.status().count(Stage::HandedOver, GoalState::Done), 1);
    assert_eq!(r.status().count(Stage::Applied, GoalState::Done), 0);
    // opened, closed on the head, opened again after the touch; every motion gated
    assert_eq!(r.arm.gripper_commands, 3);
    // each gripper command is timed from the previous command's setpoint as well as from where
    // the fingers are (the close commanded 0, past the object): within the finger's speed limit
    let v = r.planner.gripper_limits.velocity;
    for w in r.arm.gripper_sent.windows(2) {
        let ((from, _), (to, time)) = (w[0], w[1]);
        assert!((to - from).abs() / time <= v, "{:?}", r.arm.gripper_sent);
    }
    assert!(r.arm.stamp >= 40.0);
    assert_all_gated(&r);
}

#[test]
fn a_handover_nobody_takes_fails_holding_the_tool_still() {
    // the tool turns in the fingers: its weight's moment at the tcp changes, the force does not
    let mut arm = KinematicArm::new(Some(0.01));
    // (from the stamp the touch of the test above came at: during the wait for the hand)
    arm.wrench_after = Some((40.0, [0.0, 0.0, 0.0, 0.4, -0.3, 0.0]));
    let mut r = runner(arm, Ok(perceived_handover()));
    r.primitive.take_timeout_s = 20.0;
    run(&mut r, Goal::Task("pass me the hammer".into()));
    let finals = r.status().finals();
    assert_eq!(finals.len(), 1);
    assert_eq!(
        (finals[0].stage, finals[0].state),
        (Stage::WaitForHand, GoalState::Failed)
    );
    assert!(finals[0].detail.contains("nobody took"), "{:?}", finals[0]);
    // the moment came during the wait, and the gripper never let go: open, close
    assert!(r.arm.stamp > 40.0);
    assert_eq!(r.arm.gripper_commands, 2);
    assert!(r.arm.holding);
}

#[test]
fn a_handover_takes_the_deepest_grasp_whose_fingers_close_along_the_handle() {
    // the hammer lies along x: fingers closing along x hold the handle's weight by their pads;
    // closing along y, they are the pivot it turns about on the carry
    let mut p = perceived_handover();
    let template = p.grasps.grasps[0].clone();
    let head = |x: f64, z: f64, yaw: f64, score: f32| GraspCandidate {
        pose: Pose::from_isometry(&top_grasp(x, -0.10, z, yaw)),
        score,
        ..template.clone()
    };
    let along = std::f64::consts::FRAC_PI_2;
    p.grasps.grasps = vec![head(0.50, 0.03, 0.0, 0.9), head(0.52, 0.03, along, 0.6)];
    let params = PrimitiveParams::default();
    let plan = |p: &Perceived| {
        plan_task(&planner(), &params, &HOME, None, p, &TaskScene::default())
            .unwrap()
            .grasp
    };
    assert_eq!(
        plan(&p),
        1,
        "closing along the handle beats a better score across it"
    );
    p.grasps.grasps.push(head(0.51, 0.022, along, 0.6));
    assert_eq!(plan(&p), 2, "and among those along it, the deepest");
}
