//! The executor's ROS wiring: goals in, trajectories and statuses out.
//!
//! | direction | topic | type | QoS |
//! |---|---|---|---|
//! | in | `~/pick_pose` | geometry_msgs/PoseStamped | reliable, depth 10 |
//! | in | `~/place_pose` | geometry_msgs/PoseStamped | reliable, depth 10 |
//! | in | `/joint_states` | sensor_msgs/JointState | reliable, depth 10 |
//! | in | `/gripper/holding` | std_msgs/Bool | reliable, depth 10 |
//! | out | `/arm_controller/joint_trajectory` | trajectory_msgs/JointTrajectory | reliable, depth 10 |
//! | out | `/gripper_controller/joint_trajectory` | trajectory_msgs/JointTrajectory | reliable, depth 10 |
//! | out | `/affgrasp/status` | diagnostic_msgs/DiagnosticStatus | reliable, depth 50 |

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use affgrasp_cell::cell_node::{shutdown_signal, CellNode};
use affgrasp_cell::msgs::standard::{
    Bool, DiagnosticStatus, Duration as RosDuration, Header, JointState, JointTrajectory,
    JointTrajectoryPoint, KeyValue, PoseStamped,
};
use affgrasp_cell::params::load_config;
use affgrasp_cell::perception::{Milestone, Perceived, PerceptionClients};
use affgrasp_cell::qos;
use affgrasp_cell::robot::RobotModel;
use affgrasp_cell::ros2_client::{MessageInfo, Publisher};
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_cell::task::{parse_task, Affordance, Task};
use anyhow::Context as _;
use futures::StreamExt;
use nalgebra::{Point3, Vector3};
use tokio::sync::{mpsc, watch};

use crate::config::Config;
use crate::primitives::{plan_primitive, PrimitiveParams, ToolUse};
use crate::stages::{Planner, Step};
use crate::trajectory::Trajectory;

pub const NODE_NAME: &str = "primitive_executor";

/// One piece of work for the executor; one runs at a time.
#[derive(Debug, Clone)]
enum Job {
    Pick(PoseStamped),
    Place(PoseStamped),
    /// A task string from `/affgrasp/task`.
    Task(String),
}

impl Job {
    fn word(&self) -> &'static str {
        match self {
            Job::Pick(_) => "pick",
            Job::Place(_) => "place",
            Job::Task(_) => "task",
        }
    }
}

/// Publishes `/affgrasp/status`.
struct Status {
    publisher: Publisher<DiagnosticStatus>,
    name: String,
    /// The worker's "a goal runs" flag: cleared before a goal's last status (refused, failed,
    /// stopped, or all stages done) goes out, so that a client that has seen it can send the next
    /// goal at once and not be refused as busy.
    running: Option<Arc<AtomicBool>>,
    /// Whether the current goal has said its last status (and so cleared `running`).
    ended: AtomicBool,
}

/// A goal's last status: nothing of it runs after this one.
fn is_final(stage: &str, state: &str) -> bool {
    matches!(state, "failed" | "refused" | "stopped") || (stage == "all stages" && state == "done")
}

impl Status {
    fn say(&self, goal: &str, stage: &str, state: &str, detail: &str) {
        if let Some(running) = &self.running {
            if is_final(stage, state) && !self.ended.swap(true, Ordering::SeqCst) {
                running.store(false, Ordering::SeqCst);
            }
        }
        let level = match state {
            "failed" | "refused" | "stopped" => DiagnosticStatus::ERROR,
            _ => DiagnosticStatus::OK,
        };
        let message = if detail.is_empty() {
            format!("{goal}: {stage}: {state}")
        } else {
            format!("{goal}: {stage}: {state}: {detail}")
        };
        if level == DiagnosticStatus::ERROR {
            tracing::error!("{message}");
        } else {
            tracing::info!("{message}");
        }
        let kv = |k: &str, v: &str| KeyValue {
            key: k.into(),
            value: v.into(),
        };
        let msg = DiagnosticStatus {
            level,
            name: self.name.clone(),
            message,
            hardware_id: String::new(),
            values: vec![
                kv("goal", goal),
                kv("stage", stage),
                kv("state", state),
                kv("detail", detail),
            ],
        };
        if let Err(e) = self.publisher.publish(msg) {
            tracing::warn!("status not published: {e:?}");
        }
    }
}

struct Executor {
    planner: Planner,
    joint_names: Vec<String>,
    arm: Publisher<JointTrajectory>,
    gripper: Publisher<JointTrajectory>,
    status: Status,
    joints: watch::Receiver<Option<JointState>>,
    holding: watch::Receiver<Option<bool>>,
    perception: Option<PerceptionClients>,
    primitive: PrimitiveParams,
}

/// Why a running primitive stopped.
#[derive(Debug, thiserror::Error)]
enum ExecError {
    #[error("/joint_states silent for {0:.1} s: stopped")]
    Silent(f64),
    #[error("the arm did not reach the goal within {0:.1} s")]
    NotArrived(f64),
    #[error("the gripper closed on nothing")]
    NothingGrasped,
    #[error("the object slipped out of the gripper")]
    Slipped,
    #[error("the gripper did not reach {0:.3} m")]
    GripperStuck(f64),
}

pub fn positions_of(js: &JointState, names: &[String]) -> Option<Vec<f64>> {
    names
        .iter()
        .map(|n| {
            js.name
                .iter()
                .position(|x| x == n)
                .and_then(|i| js.position.get(i).copied())
        })
        .collect()
}

pub fn to_message(names: &[String], t: &Trajectory) -> JointTrajectory {
    JointTrajectory {
        // A zero stamp means "start on receipt".
        header: Header::default(),
        joint_names: names.to_vec(),
        points: t
            .points
            .iter()
            .map(|p| JointTrajectoryPoint {
                positions: p.positions.clone(),
                velocities: p.velocities.clone(),
                accelerations: vec![],
                effort: vec![],
                time_from_start: RosDuration::from_secs_f64(p.time),
            })
            .collect(),
    }
}

impl Executor {
    fn current(&self) -> Option<(Vec<f64>, f64)> {
        let js = self.joints.borrow();
        let js = js.as_ref()?;
        Some((
            positions_of(js, &self.joint_names)?,
            js.header.stamp.as_secs_f64(),
        ))
    }

    fn finger(&self) -> Option<f64> {
        let js = self.joints.borrow();
        positions_of(
            js.as_ref()?,
            std::slice::from_ref(&self.planner.config.gripper_joint),
        )
        .map(|v| v[0])
    }

    fn holding(&self) -> bool {
        self.holding.borrow().unwrap_or(false)
    }

    /// Waits for the next joint state; errors when the topic has gone silent.
    async fn next_state(&mut self) -> Result<(), ExecError> {
        let timeout = Duration::from_secs_f64(self.planner.config.joint_states_timeout_s);
        match tokio::time::timeout(timeout, self.joints.changed()).await {
            Ok(Ok(())) => Ok(()),
            _ => Err(ExecError::Silent(timeout.as_secs_f64())),
        }
    }

    /// Holds the arm where it is (a one-point trajectory at the measured positions).
    fn safe_stop(&self) {
        if let Some((q, _)) = self.current() {
            let t = Trajectory {
                points: vec![crate::trajectory::TrajectoryPoint {
                    time: 0.25,
                    positions: q.clone(),
                    velocities: vec![0.0; q.len()],
                }],
            };
            let _ = self.arm.publish(to_message(&self.joint_names, &t));
        }
    }

    async fn run_move(&mut self, t: &Trajectory) -> Result<(), ExecError> {
        let (_, t0) = self.current().ok_or(ExecError::Silent(0.0))?;
        let goal = t.last_positions().unwrap_or(&[]).to_vec();
        let _ = self.arm.publish(to_message(&self.joint_names, t));
        let wall_limit = t.duration() * 5.0 + 5.0;
        let start = Instant::now();
        loop {
            self.next_state().await?;
            if let Some((q, stamp)) = self.current() {
                let err = q
                    .iter()
                    .zip(&goal)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                if stamp >= t0 + t.duration() && err < self.planner.config.goal_tolerance {
                    return Ok(());
                }
            }
            if start.elapsed().as_secs_f64() > wall_limit {
                return Err(ExecError::NotArrived(wall_limit));
            }
        }
    }

    async fn run_gripper(
        &mut self,
        width: f64,
        effort: f64,
        expect_object: bool,
    ) -> Result<(), ExecError> {
        let target = width / 2.0;
        let from = self.finger().unwrap_or(target);
        let v = self.planner.gripper_limits.velocity * 0.8;
        let time = ((target - from).abs() / v).max(0.1);
        let msg = JointTrajectory {
            header: Header::default(),
            joint_names: vec![self.planner.config.gripper_joint.clone()],
            points: vec![JointTrajectoryPoint {
                positions: vec![target],
                velocities: vec![0.0],
                accelerations: vec![],
                effort: vec![effort],
                time_from_start: RosDuration::from_secs_f64(time),
            }],
        };
        let _ = self.gripper.publish(msg);
        let start = Instant::now();
        let limit = time * 3.0 + 3.0;
        let mut still_since: Option<(f64, f64)> = None; // (finger position, stamp)
        loop {
            self.next_state().await?;
            let Some(f) = self.finger() else { continue };
            let stamp = self.current().map_or(0.0, |c| c.1);
            if !expect_object && (f - target).abs() < 0.0015 {
                return Ok(());
            }
            if expect_object {
                if f < 0.001 {
                    return Err(ExecError::NothingGrasped);
                }
                // Closed on something: the fingers stopped moving for 0.3 s with contact.
                match still_since {
                    Some((p, s)) if (p - f).abs() < 2e-4 => {
                        if stamp - s > 0.3 {
                            return if self.holding() {
                                Ok(())
                            } else {
                                Err(ExecError::NothingGrasped)
                            };
                        }
                    }
                    _ => still_since = Some((f, stamp)),
                }
            }
            if start.elapsed().as_secs_f64() > limit {
                return Err(ExecError::GripperStuck(width));
            }
        }
    }

    async fn run_hold(&mut self, seconds: f64, holding: bool) -> Result<(), ExecError> {
        let (_, t0) = self.current().ok_or(ExecError::Silent(0.0))?;
        let start = Instant::now();
        loop {
            self.next_state().await?;
            if holding && !self.holding() {
                return Err(ExecError::Slipped);
            }
            if self.current().is_some_and(|(_, s)| s >= t0 + seconds) {
                return Ok(());
            }
            if start.elapsed().as_secs_f64() > seconds * 5.0 + 5.0 {
                return Err(ExecError::NotArrived(seconds));
            }
        }
    }

    /// Runs planned steps in order, reporting each; on a failure the arm holds where it is.
    async fn run_steps(&mut self, word: &str, steps: &[Step]) -> bool {
        for step in steps {
            self.status.say(word, step.stage(), "running", "");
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
            };
            if let Err(e) = r {
                self.safe_stop();
                self.status
                    .say(word, step.stage(), "failed", &e.to_string());
                return false;
            }
            self.status.say(word, step.stage(), "done", "");
            // Milestones a task's client follows.
            match step {
                Step::Gripper {
                    expect_object: true,
                    ..
                } => self.status.say(word, "grasped", "done", ""),
                Step::Move { stage: "lift", .. } => self.status.say(word, "lifted", "done", ""),
                _ => {}
            }
        }
        true
    }

    /// Plans the whole goal, then runs it stage by stage.
    async fn execute(&mut self, job: Job) {
        let word = job.word();
        // A goal that arrives with the robot just starting waits a little for its first state.
        let deadline = Instant::now() + Duration::from_secs(10);
        while self.current().is_none() && Instant::now() < deadline {
            let _ = tokio::time::timeout(Duration::from_millis(200), self.joints.changed()).await;
        }
        let Some((q_now, _)) = self.current() else {
            self.status.say(
                word,
                "plan",
                "refused",
                "no /joint_states received within 10 s",
            );
            return;
        };
        let steps = match job {
            Job::Task(text) => return self.run_task(&text, q_now).await,
            Job::Pick(goal) | Job::Place(goal) => {
                let pick = word == "pick";
                self.planner
                    .to_base(&goal.header.frame_id, &goal.pose.to_isometry())
                    .and_then(|pose| {
                        if pick {
                            self.planner.plan_pick(&q_now, &pose)
                        } else {
                            self.planner.plan_place(&q_now, &pose)
                        }
                    })
            }
        };
        let steps = match steps {
            Ok(s) => s,
            Err(e) => {
                self.status.say(word, "plan", "refused", &e.to_string());
                return;
            }
        };
        self.status
            .say(word, "plan", "done", &format!("{} stages", steps.len()));
        if self.run_steps(word, &steps).await {
            self.status.say(word, "all stages", "done", "");
        }
    }

    /// A task: parse, detect, segment, choose a grasp, then pick, lift and apply the tool.
    async fn run_task(&mut self, text: &str, q_now: Vec<f64>) {
        let word = "task";
        let task = match parse_task(text) {
            Ok(t) => t,
            Err(e) => return self.status.say(word, "parse", "refused", &e.to_string()),
        };
        let (affordance, target) = match &task {
            Task::Use {
                affordance, target, ..
            } => (*affordance, target.clone()),
            Task::Handover { object } => {
                let why = format!("handing over `{object}` is not built yet (cut and pound work)");
                return self.status.say(word, "parse", "refused", &why);
            }
        };
        if !matches!(affordance, Affordance::Cut | Affordance::Pound) {
            let why = format!("there is no `{affordance}` primitive yet (cut and pound work)");
            return self.status.say(word, "parse", "refused", &why);
        }
        self.status.say(word, "parse", "done", &task.to_string());
        let Some(perception) = self.perception.as_ref() else {
            return self.status.say(
                word,
                "detect",
                "failed",
                "no perception services configured",
            );
        };
        let status = &self.status;
        let perceived = perception
            .perceive(&target, affordance, false, |m| match m {
                Milestone::Detected { target, others } => status.say(
                    word,
                    "detected",
                    "done",
                    &format!("target {} and {others} other objects", target.id),
                ),
                Milestone::Segmented { chosen } => status.say(
                    word,
                    "segmented",
                    "done",
                    &format!(
                        "{} affords {affordance} (score {:.2})",
                        chosen.object_id, chosen.score
                    ),
                ),
            })
            .await;
        let Perceived {
            target: target_det,
            chosen,
            grasps,
            ..
        } = match perceived {
            Ok(p) => p,
            Err(e) => return self.status.say(word, e.stage, "failed", &e.reason),
        };
        let point = |p: &affgrasp_cell::msgs::standard::Point| Point3::new(p.x, p.y, p.z);
        let vector = |v: &affgrasp_cell::msgs::standard::Vector3| Vector3::new(v.x, v.y, v.z);
        // The tool hangs from the grasp: a grasp near the functional part (and so near a heavy
        // head) keeps it from turning in the fingers. Candidates are tried nearest first, the
        // proposer's score breaking near-ties.
        let functional = point(&chosen.functional_point);
        let mut order: Vec<usize> = (0..grasps.grasps.len()).collect();
        let key = |g: &affgrasp_cell::msgs::affgrasp::GraspCandidate| {
            let p = &g.pose.position;
            (Point3::new(p.x, p.y, p.z) - functional).norm() - 0.05 * f64::from(g.score)
        };
        order.sort_by(|a, b| key(&grasps.grasps[*a]).total_cmp(&key(&grasps.grasps[*b])));
        let mut first_refusal = None;
        let mut plan = None;
        for i in order {
            let g = &grasps.grasps[i];
            let grasp = match self
                .planner
                .to_base(&grasps.header.frame_id, &g.pose.to_isometry())
            {
                Ok(p) => p,
                Err(e) => {
                    first_refusal.get_or_insert(e.to_string());
                    continue;
                }
            };
            let tool = ToolUse {
                grasp,
                functional_point: point(&chosen.functional_point),
                graspable_point: point(&chosen.graspable_point),
                target_centre: point(&target_det.base_centroid),
                target_size: vector(&target_det.base_size),
            };
            let steps = self.planner.plan_pick(&q_now, &grasp).and_then(|mut pick| {
                let q_lifted = last_arm_positions(&pick).unwrap_or_else(|| q_now.clone());
                let apply =
                    plan_primitive(&self.planner, &q_lifted, affordance, &tool, &self.primitive)?;
                pick.extend(apply);
                Ok(pick)
            });
            match steps {
                Ok(s) => {
                    plan = Some((i, g.score, s));
                    break;
                }
                Err(e) => {
                    first_refusal.get_or_insert(e.to_string());
                }
            }
        }
        let Some((i, score, steps)) = plan else {
            let why = format!(
                "none of {} grasps can be carried out within the limits: {}",
                grasps.grasps.len(),
                first_refusal.unwrap_or_else(|| "no grasps".into())
            );
            return self.status.say(word, "choose grasp", "failed", &why);
        };
        self.status.say(
            word,
            "grasp chosen",
            "done",
            &format!("grasp {i} (score {score:.2}), {} stages", steps.len()),
        );
        if self.run_steps(word, &steps).await {
            self.status
                .say(word, "applied", "done", &format!("{affordance} {target}"));
            self.status.say(word, "all stages", "done", "");
        }
    }
}

fn last_arm_positions(steps: &[Step]) -> Option<Vec<f64>> {
    steps.iter().rev().find_map(|s| match s {
        Step::Move { trajectory, .. } => trajectory.last_positions().map(<[f64]>::to_vec),
        _ => None,
    })
}

/// Forwards every message of a subscription into a watch channel (newest wins).
fn watch_topic<M, T>(
    sub: affgrasp_cell::ros2_client::Subscription<M>,
    map: impl Fn(M) -> T + Send + 'static,
) -> watch::Receiver<Option<T>>
where
    M: 'static + Send + Sync + serde::de::DeserializeOwned,
    T: Send + Sync + 'static,
{
    let (tx, rx) = watch::channel(None);
    tokio::spawn(async move {
        let stream = sub.async_stream();
        tokio::pin!(stream);
        while let Some(r) = stream.next().await {
            match r {
                Ok((m, _)) => {
                    if tx.send(Some(map(m))).is_err() {
                        return;
                    }
                }
                Err(e) => tracing::warn!("message dropped: {e:?}"),
            }
        }
    });
    rx
}

pub async fn run(args: RosArgs) -> anyhow::Result<()> {
    let fqn = args.node_fqn(NODE_NAME);
    let (config, sim_time) = load_config::<Config>(&args, &fqn)?;
    let robot =
        RobotModel::from_file(&config.urdf_path).context("loading the robot description")?;
    let planner = Planner::new(robot, config).context("the arm chain in the URDF")?;
    let joint_names = planner.joint_names();
    let mut node = CellNode::start(NODE_NAME, &args, sim_time)?;
    let arm =
        node.publisher::<JointTrajectory>("/arm_controller/joint_trajectory", qos::reliable(10))?;
    let gripper = node
        .publisher::<JointTrajectory>("/gripper_controller/joint_trajectory", qos::reliable(10))?;
    // Set while a goal runs; a goal that comes meanwhile is refused as busy.
    let busy = Arc::new(AtomicBool::new(false));
    let status = Status {
        publisher: node.publisher::<DiagnosticStatus>("/affgrasp/status", qos::reliable(50))?,
        name: node.name().to_string(),
        running: Some(busy.clone()),
        ended: AtomicBool::new(false),
    };
    let joints = watch_topic(
        node.subscription::<JointState>("/joint_states", qos::reliable(10))?,
        |m| m,
    );
    let holding = watch_topic(
        node.subscription::<Bool>("/gripper/holding", qos::reliable(10))?,
        |m| m.data,
    );
    let pick = node.subscription::<PoseStamped>("~/pick_pose", qos::reliable(10))?;
    let place = node.subscription::<PoseStamped>("~/place_pose", qos::reliable(10))?;
    tracing::info!(
        "ready: arm {} ({} joints), goals on {} and {}",
        planner.robot.name,
        joint_names.len(),
        node.resolve("~/pick_pose"),
        node.resolve("~/place_pose")
    );

    // Tasks: two readers, one transient local (a task published once before this node matched its
    // publisher is still delivered) and one volatile (matches `ros2 topic pub` with default QoS);
    // a message both deliver is taken once (same publisher and sequence number).
    let task_latched = node.subscription::<String>("/affgrasp/task", qos::transient_local(10))?;
    let task_volatile = node.subscription::<String>("/affgrasp/task", qos::reliable(10))?;
    let perception = PerceptionClients::new(
        &mut node,
        Duration::from_secs_f64(planner.config.perception_timeout_s),
    )?;

    let (job_tx, mut job_rx) = mpsc::channel::<Job>(1);
    let refusals = Status {
        publisher: node.publisher::<DiagnosticStatus>("/affgrasp/status", qos::reliable(50))?,
        name: status.name.clone(),
        running: None,
        ended: AtomicBool::new(false),
    };
    let mut executor = Executor {
        planner,
        joint_names,
        arm,
        gripper,
        status,
        joints,
        holding,
        perception: Some(perception),
        primitive: PrimitiveParams::default(),
    };
    let worker_busy = busy.clone();
    let worker = tokio::spawn(async move {
        while let Some(job) = job_rx.recv().await {
            executor.status.ended.store(false, Ordering::SeqCst);
            executor.execute(job).await;
            // A goal that ended without a last status frees the executor here; one that said it
            // was freed then, and a next goal may have been accepted since.
            if !executor.status.ended.load(Ordering::SeqCst) {
                worker_busy.store(false, Ordering::SeqCst);
            }
        }
        executor.safe_stop();
    });

    let picks = pick.async_stream();
    let places = place.async_stream();
    let tasks_a = task_latched.async_stream();
    let tasks_b = task_volatile.async_stream();
    tokio::pin!(picks, places, tasks_a, tasks_b);
    let stop = shutdown_signal();
    tokio::pin!(stop);
    let mut seen_tasks: std::collections::VecDeque<(String, i64)> = Default::default();
    loop {
        let received = tokio::select! {
            _ = &mut stop => break,
            m = picks.next() => m.map(|r| r.map(|(g, i)| (Job::Pick(g), i))),
            m = places.next() => m.map(|r| r.map(|(g, i)| (Job::Place(g), i))),
            m = tasks_a.next() => m.map(|r| r.map(|(t, i)| (Job::Task(t), i))),
            m = tasks_b.next() => m.map(|r| r.map(|(t, i)| (Job::Task(t), i))),
        };
        let job = match received {
            Some(Ok((job @ Job::Task(_), info))) if !first_delivery(&mut seen_tasks, &info) => {
                tracing::debug!("task {job:?} delivered by both readers; taken once");
                continue;
            }
            Some(Ok((job, _))) => job,
            Some(Err(e)) => {
                tracing::warn!("goal dropped: {e:?}");
                continue;
            }
            None => break,
        };
        if let Job::Task(t) = &job {
            tracing::info!("task {t:?}");
        }
        if busy.swap(true, Ordering::SeqCst) {
            refusals.say(
                job.word(),
                "accept",
                "refused",
                "busy with another goal; send it again when this one is done",
            );
            continue;
        }
        refusals.say(job.word(), "accept", "done", "");
        if job_tx.send(job).await.is_err() {
            break;
        }
    }
    drop(job_tx);
    worker.abort();
    Ok(())
}

/// True the first time a (publisher, sequence number) is seen.
fn first_delivery(
    seen: &mut std::collections::VecDeque<(String, i64)>,
    info: &MessageInfo,
) -> bool {
    let key = (
        format!("{:?}", info.publisher_gid()),
        info.sequence_number(),
    );
    if seen.contains(&key) {
        return false;
    }
    seen.push_back(key);
    if seen.len() > 64 {
        seen.pop_front();
    }
    true
}

#[cfg(test)]
mod tests {
    use super::is_final;

    #[test]
    fn a_goal_ends_on_a_refusal_a_failure_a_stop_or_all_stages_done() {
        for (stage, state) in [
            ("plan", "refused"),
            ("detect", "failed"),
            ("lift", "stopped"),
            ("all stages", "done"),
        ] {
            assert!(is_final(stage, state), "{stage}: {state}");
        }
        for (stage, state) in [
            ("plan", "done"),
            ("grasp chosen", "done"),
            ("applied", "done"),
            ("all stages", "running"),
            ("approach", "running"),
        ] {
            assert!(!is_final(stage, state), "{stage}: {state}");
        }
    }
}
