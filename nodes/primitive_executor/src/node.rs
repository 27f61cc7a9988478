//! The executor's ROS wiring: goals in, trajectories and statuses out.
//!
//! | direction | topic | type | QoS |
//! |---|---|---|---|
//! | in | `~/pick_pose` | geometry_msgs/PoseStamped | reliable, depth 10 |
//! | in | `~/place_pose` | geometry_msgs/PoseStamped | reliable, depth 10 |
//! | in | `/joint_states` | sensor_msgs/JointState | reliable, depth 10 |
//! | in | `/camera/depth/image_raw`, `/camera/depth/camera_info` | sensor_msgs/Image, CameraInfo | sensor data (best effort, depth 1), read when a task perceives |
//! | in (with `camera_pose: calibrated`) | `/camera_calibrator/camera_pose` | geometry_msgs/TransformStamped | reliable, transient local, depth 1 |
//! | out | `/arm_controller/joint_trajectory` | trajectory_msgs/JointTrajectory | reliable, depth 10 |
//! | out | `/gripper_controller/joint_trajectory` | trajectory_msgs/JointTrajectory | reliable, depth 10 |
//! | out | `/affgrasp/status` | diagnostic_msgs/DiagnosticStatus | reliable, depth 50 |
//! | out | `~/chosen_grasp` | geometry_msgs/PoseStamped (the tcp at the grasp a task chose) | reliable, transient local, depth 1 |
//! | out | `~/task` | std_msgs/String (the task string last accepted) | reliable, transient local, depth 1 |

use std::future::Future;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use affgrasp_cell::camera_pose::CameraPoses;
use affgrasp_cell::camera_service::{DEPTH_INFO_TOPIC, DEPTH_TOPIC};
use affgrasp_cell::cell_node::{shutdown_signal, CellNode};
use affgrasp_cell::params::load_config;
use affgrasp_cell::perception::{
    Milestone, Perceived, PerceptionClients, PerceptionError, PerceptionQuery,
};
use affgrasp_cell::qos;
use affgrasp_cell::ros2_client::{MessageInfo, Publisher, Subscription};
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_core::camera::PinholeCamera;
use affgrasp_core::image::depth_metres;
use affgrasp_core::robot::RobotModel;
use affgrasp_text::{default_model_dir, SentenceEncoder, TaskReader};
use affgrasp_wire::affgrasp::GraspCandidate;
use affgrasp_wire::standard::{
    CameraInfo, DiagnosticStatus, Duration as RosDuration, Header, Image, JointState,
    JointTrajectory, JointTrajectoryPoint, KeyValue, PoseStamped, TransformStamped,
};
use anyhow::Context as _;
use futures::StreamExt;
use tokio::sync::{mpsc, watch};

use crate::config::Config;
use crate::runner::{Arm, ArmState, Goal, Perception, Runner};
use crate::scene::DepthView;
use crate::stages::Planner;
use crate::status::{GoalState, Report, Stage, StatusSink};
use crate::trajectory::Trajectory;
use crate::watchdog::{silence, Silence, Waiting};

pub const NODE_NAME: &str = "primitive_executor";

/// Publishes `/affgrasp/status` (and `~/chosen_grasp`).
struct Status {
    publisher: Publisher<DiagnosticStatus>,
    chosen_grasp: Option<Publisher<PoseStamped>>,
    name: String,
    /// The worker's "a goal runs" flag: cleared before a goal's last status (refused, failed,
    /// stopped, or all stages done) goes out, so that a client that has seen it can send the next
    /// goal at once and not be refused as busy.
    running: Option<Arc<AtomicBool>>,
    /// Whether the current goal has said its last status (and so cleared `running`).
    ended: AtomicBool,
}

impl StatusSink for Status {
    fn report(&self, report: Report) {
        if let Some(running) = &self.running {
            if report.is_final() && !self.ended.swap(true, Ordering::SeqCst) {
                running.store(false, Ordering::SeqCst);
            }
        }
        let message = report.message();
        let level = if report.state.is_error() {
            tracing::error!("{message}");
            DiagnosticStatus::ERROR
        } else {
            tracing::info!("{message}");
            DiagnosticStatus::OK
        };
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
                kv("goal", report.goal.as_str()),
                kv("stage", report.stage.as_str()),
                kv("state", report.state.as_str()),
                kv("detail", &report.detail),
            ],
        };
        if let Err(e) = self.publisher.publish(msg) {
            tracing::warn!("status not published: {e:?}");
        }
    }

    fn grasp_chosen(&self, header: &Header, grasp: &GraspCandidate) {
        let Some(p) = &self.chosen_grasp else { return };
        let msg = PoseStamped {
            header: header.clone(),
            pose: grasp.pose,
        };
        if let Err(e) = p.publish(msg) {
            tracing::warn!("chosen grasp not published: {e:?}");
        }
    }
}

/// The arm over DDS: `/joint_states` in (the arm's joints and the gripper's finger, with its
/// effort, as a gripper driver reports them), the two controllers' trajectory topics out.
struct DdsArm {
    joint_names: Vec<String>,
    gripper_joint: String,
    arm: Publisher<JointTrajectory>,
    gripper: Publisher<JointTrajectory>,
    joints: watch::Receiver<Option<JointState>>,
    /// On sim time, the node whose clock follows `/clock`, and that clock's last reading (s)
    /// with when (wall) it last changed.
    clock: Option<(Arc<CellNode>, f64, Instant)>,
    clock_timeout: f64,
}

/// How often a wait for a joint state looks at the clocks, s.
const WATCH_PERIOD: Duration = Duration::from_millis(50);

pub fn positions_of(js: &JointState, names: &[String]) -> Option<Vec<f64>> {
    values_of(js, &js.position, names)
}

/// `values` (a JointState's positions or efforts) of the joints `names`, in that order; None if
/// one is missing.
fn values_of(js: &JointState, values: &[f64], names: &[String]) -> Option<Vec<f64>> {
    names
        .iter()
        .map(|n| {
            js.name
                .iter()
                .position(|x| x == n)
                .and_then(|i| values.get(i).copied())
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

impl Arm for DdsArm {
    fn state(&self) -> Option<ArmState> {
        let js = self.joints.borrow();
        let js = js.as_ref()?;
        let finger = js.name.iter().position(|n| *n == self.gripper_joint);
        Some(ArmState {
            positions: positions_of(js, &self.joint_names)?,
            efforts: values_of(js, &js.effort, &self.joint_names),
            finger: finger.and_then(|i| js.position.get(i).copied()),
            finger_effort: finger.and_then(|i| js.effort.get(i).copied()),
            stamp: js.header.stamp.as_secs_f64(),
        })
    }

    fn next_state(
        &mut self,
        timeout: Duration,
    ) -> impl Future<Output = Result<(), Silence>> + Send {
        let (timeout, clock_timeout) = (timeout.as_secs_f64(), self.clock_timeout);
        let joints = &mut self.joints;
        let clock = &mut self.clock;
        async move {
            let start = Instant::now();
            let sim0 = clock.as_ref().map(|(node, _, _)| node.clock_now());
            loop {
                match tokio::time::timeout(WATCH_PERIOD, joints.changed()).await {
                    Ok(Ok(())) => return Ok(()),
                    // the subscription's task ended: nothing will come
                    Ok(Err(_)) => return Err(Silence::JointStates(0.0)),
                    Err(_) => {}
                }
                let now = Instant::now();
                let clock = clock
                    .as_mut()
                    .zip(sim0)
                    .map(|((node, last, changed), sim0)| {
                        let t = node.clock_now();
                        if t != *last {
                            (*last, *changed) = (t, now);
                        }
                        let quiet = now.duration_since((*changed).max(start));
                        (t - sim0, quiet.as_secs_f64())
                    });
                let waited = now.duration_since(start).as_secs_f64();
                if let Some(s) = silence(Waiting { waited, clock }, timeout, clock_timeout) {
                    return Err(s);
                }
            }
        }
    }

    fn send_arm(&mut self, trajectory: &Trajectory) {
        if let Err(e) = self.arm.publish(to_message(&self.joint_names, trajectory)) {
            tracing::error!("arm trajectory not published: {e:?}");
        }
    }

    fn send_gripper(&mut self, position: f64, effort: f64, time: f64) {
        let msg = JointTrajectory {
            header: Header::default(),
            joint_names: vec![self.gripper_joint.clone()],
            points: vec![JointTrajectoryPoint {
                positions: vec![position],
                velocities: vec![0.0],
                accelerations: vec![],
                effort: vec![effort],
                time_from_start: RosDuration::from_secs_f64(time),
            }],
        };
        if let Err(e) = self.gripper.publish(msg) {
            tracing::error!("gripper trajectory not published: {e:?}");
        }
    }
}

/// The perception services, and the depth camera the scene's collision model is built from.
/// The camera's frames are decoded only when a task asks for the scene: the readers keep the
/// newest (sensor-data QoS, depth 1), and the last one taken stands in until a newer one comes.
struct CellPerception {
    clients: PerceptionClients,
    depth: Subscription<Image>,
    info: Subscription<CameraInfo>,
    last: std::sync::Mutex<(Option<Image>, Option<CameraInfo>)>,
    /// with `camera_pose: calibrated`, camera_calibrator's pose
    calibration: Option<Subscription<TransformStamped>>,
    poses: std::sync::Mutex<CameraPoses>,
}

/// The newest message a reader holds, if one came since the last take.
fn newest<M: 'static + serde::de::DeserializeOwned>(sub: &Subscription<M>) -> Option<M> {
    let mut last = None;
    loop {
        match sub.take() {
            Ok(Some((m, _))) => last = Some(m),
            Ok(None) => return last,
            Err(e) => {
                tracing::warn!("camera message dropped: {e:?}");
                return last;
            }
        }
    }
}

impl Perception for CellPerception {
    fn perceive<F>(
        &self,
        query: PerceptionQuery<'_>,
        on_milestone: F,
    ) -> impl Future<Output = Result<Perceived, PerceptionError>> + Send
    where
        F: FnMut(Milestone<'_>) + Send,
    {
        self.clients.perceive(query, on_milestone)
    }

    fn depth(&self) -> Option<DepthView> {
        let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(d) = newest(&self.depth) {
            last.0 = Some(d);
        }
        if let Some(i) = newest(&self.info) {
            last.1 = Some(i);
        }
        let (Some(image), Some(info)) = (&last.0, &last.1) else {
            return None;
        };
        let unusable = |e: &dyn std::fmt::Display| {
            tracing::warn!("depth image not usable for the collision model: {e}")
        };
        let camera = PinholeCamera::from_camera_info(info)
            .inspect_err(|e| unusable(e))
            .ok()?;
        let depth = depth_metres(image).inspect_err(|e| unusable(e)).ok()?;
        let mut poses = self.poses.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(c) = self.calibration.as_ref().and_then(newest) {
            poses.apply_logged(&c);
        }
        let camera_in_base = poses
            .camera_in_base(&image.header.frame_id)
            .inspect_err(|e| unusable(e))
            .ok()?;
        Some(DepthView {
            camera,
            depth,
            frame: image.header.frame_id.clone(),
            camera_in_base,
        })
    }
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

/// The task reader: the exact parser, with the sentence encoder behind it where it is installed.
fn task_reader(config: &Config) -> TaskReader {
    if config.exact_task_parsing {
        tracing::info!("tasks read by the exact parser alone (exact_task_parsing)");
        return TaskReader::exact();
    }
    let dir = match (
        config.text_model_dir.as_os_str().is_empty(),
        default_model_dir(),
    ) {
        (false, _) => Some(config.text_model_dir.clone()),
        (true, d) => d,
    };
    let started = Instant::now();
    let loaded = dir
        .as_deref()
        .ok_or_else(|| "no HOME or AFFGRASP_CACHE to find it under".to_string())
        .and_then(|d| SentenceEncoder::load(d, 1).map_err(|e| e.to_string()))
        .and_then(|enc| TaskReader::with_encoder(enc).map_err(|e| e.to_string()));
    match loaded {
        Ok(r) => {
            tracing::info!(
                ms = started.elapsed().as_secs_f64() * 1e3,
                "words outside the task lexicon read by the sentence encoder in {}",
                dir.unwrap_or_default().display()
            );
            r
        }
        Err(e) => {
            tracing::warn!("tasks read by the exact parser alone: the sentence encoder: {e}");
            TaskReader::exact()
        }
    }
}

pub async fn run(args: RosArgs) -> anyhow::Result<()> {
    let fqn = args.node_fqn(NODE_NAME);
    let (config, sim_time) = load_config::<Config>(&args, &fqn)?;
    let robot =
        RobotModel::from_file(&config.urdf_path).context("loading the robot description")?;
    let poses = CameraPoses::new(robot.clone(), &config.base_link, config.camera_pose);
    let planner = Planner::new(robot, config).context("the arm chain in the URDF")?;
    let mut node = CellNode::start(NODE_NAME, &args, sim_time)?;
    let arm =
        node.publisher::<JointTrajectory>("/arm_controller/joint_trajectory", qos::reliable(10))?;
    let gripper = node
        .publisher::<JointTrajectory>("/gripper_controller/joint_trajectory", qos::reliable(10))?;
    // Set while a goal runs; a goal that comes meanwhile is refused as busy.
    let busy = Arc::new(AtomicBool::new(false));
    let status = Status {
        publisher: node.publisher::<DiagnosticStatus>("/affgrasp/status", qos::reliable(50))?,
        chosen_grasp: Some(node.publisher::<PoseStamped>("~/chosen_grasp", qos::latched())?),
        name: node.name().to_string(),
        running: Some(busy.clone()),
        ended: AtomicBool::new(false),
    };
    let joints = watch_topic(
        node.subscription::<JointState>("/joint_states", qos::reliable(10))?,
        |m| m,
    );
    let pick = node.subscription::<PoseStamped>("~/pick_pose", qos::reliable(10))?;
    let place = node.subscription::<PoseStamped>("~/place_pose", qos::reliable(10))?;
    tracing::info!(
        "ready: arm {} ({} joints), goals on {} and {}",
        planner.robot.name,
        planner.joint_names().len(),
        node.resolve("~/pick_pose"),
        node.resolve("~/place_pose")
    );

    // Tasks: two readers, one transient local (a task published once before this node matched its
    // publisher is still delivered) and one volatile (matches `ros2 topic pub` with default QoS);
    // a message both deliver is taken once (same publisher and sequence number).
    let task_latched = node.subscription::<String>("/affgrasp/task", qos::transient_local(10))?;
    let task_volatile = node.subscription::<String>("/affgrasp/task", qos::reliable(10))?;
    let perception = CellPerception {
        clients: PerceptionClients::new(
            &mut node,
            Duration::from_secs_f64(planner.config.perception_timeout_s),
        )?,
        depth: node.subscription::<Image>(DEPTH_TOPIC, qos::sensor_data())?,
        info: node.subscription::<CameraInfo>(DEPTH_INFO_TOPIC, qos::sensor_data())?,
        last: Default::default(),
        calibration: CameraPoses::subscribe(&mut node, poses.source())?,
        poses: std::sync::Mutex::new(poses),
    };

    // The task being run, latched: a viewer that matched `/affgrasp/task`'s publisher late (or
    // started after it) still labels the scene with it.
    let accepted_task = node.publisher::<String>("~/task", qos::latched())?;
    let (job_tx, mut job_rx) = mpsc::channel::<Goal>(1);
    let refusals = Status {
        publisher: node.publisher::<DiagnosticStatus>("/affgrasp/status", qos::reliable(50))?,
        chosen_grasp: None,
        name: status.name.clone(),
        running: None,
        ended: AtomicBool::new(false),
    };
    // Every endpoint is made: the node is shared from here on (its clock, for the arm's waits).
    let node = Arc::new(node);
    let dds_arm = DdsArm {
        joint_names: planner.joint_names(),
        gripper_joint: planner.config.gripper_joint.clone(),
        arm,
        gripper,
        joints,
        clock: sim_time.then(|| (node.clone(), 0.0, Instant::now())),
        clock_timeout: planner.config.clock_timeout_s,
    };
    let reader = task_reader(&planner.config);
    let mut runner = Runner::new(planner, dds_arm, perception, status).with_reader(reader);
    let worker_busy = busy.clone();
    let worker = tokio::spawn(async move {
        while let Some(goal) = job_rx.recv().await {
            runner.status().ended.store(false, Ordering::SeqCst);
            runner.execute(goal).await;
            // A goal that ended without a last status frees the executor here; one that said it
            // was freed then, and a next goal may have been accepted since.
            if !runner.status().ended.load(Ordering::SeqCst) {
                worker_busy.store(false, Ordering::SeqCst);
            }
        }
        runner.safe_stop();
    });

    let picks = pick.async_stream();
    let places = place.async_stream();
    let tasks_a = task_latched.async_stream();
    let tasks_b = task_volatile.async_stream();
    tokio::pin!(picks, places, tasks_a, tasks_b);
    let stop = shutdown_signal();
    tokio::pin!(stop);
    let mut seen_tasks: std::collections::VecDeque<(String, i64)> = Default::default();
    let pick_goal = |g: PoseStamped| Goal::Pick {
        frame: g.header.frame_id,
        pose: g.pose.to_isometry(),
    };
    let place_goal = |g: PoseStamped| Goal::Place {
        frame: g.header.frame_id,
        pose: g.pose.to_isometry(),
    };
    loop {
        let received = tokio::select! {
            _ = &mut stop => break,
            m = picks.next() => m.map(|r| r.map(|(g, i)| (pick_goal(g), i))),
            m = places.next() => m.map(|r| r.map(|(g, i)| (place_goal(g), i))),
            m = tasks_a.next() => m.map(|r| r.map(|(t, i)| (Goal::Task(t), i))),
            m = tasks_b.next() => m.map(|r| r.map(|(t, i)| (Goal::Task(t), i))),
        };
        let job = match received {
            Some(Ok((job @ Goal::Task(_), info))) if !first_delivery(&mut seen_tasks, &info) => {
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
        if let Goal::Task(t) = &job {
            tracing::info!("task {t:?}");
        }
        if busy.swap(true, Ordering::SeqCst) {
            refusals.say(
                job.kind(),
                Stage::Accept,
                GoalState::Refused,
                "busy with another goal; send it again when this one is done",
            );
            continue;
        }
        refusals.say(job.kind(), Stage::Accept, GoalState::Done, "");
        if let Goal::Task(t) = &job {
            if let Err(e) = accepted_task.publish(t.clone()) {
                tracing::warn!("accepted task not published: {e:?}");
            }
        }
        if job_tx.send(job).await.is_err() {
            break;
        }
    }
    drop(job_tx);
    worker.abort();
    // The worker holds the node (the arm's clock): dropped here, while the node's spinner still
    // runs, the node stops it; dropped after the runtime's tasks, it cannot and logs an error.
    let _ = worker.await;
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
