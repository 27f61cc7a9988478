//! The overlay's ROS wiring. It listens to the camera and to what perception publishes, and
//! publishes the overlay on `~/image` (bgr8, at most `rate_hz`) and the same in 3-D as markers on
//! `~/markers` (each time a result or the task changes); with `--once PATH` it writes the next
//! overlay that has detections in it as a PNG and exits (0, or 1 on timeout).
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `/camera/color/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/color/camera_info` | sensor_msgs/CameraInfo | sensor data |
//! | in | `/camera/depth/image_raw`, `/camera/depth/camera_info` | sensor_msgs | sensor data |
//! | in | `/primitive_executor/task` | std_msgs/String (the task the executor accepted) | reliable, transient local, depth 1 |
//! | in | `/primitive_executor/chosen_grasp` | geometry_msgs/PoseStamped | reliable, transient local, depth 1 |
//! | in | `/detector/detections` | affgrasp_msgs/ObjectDetectionArray | reliable, transient local, depth 1 |
//! | in | `/gat_segmenter/affordance_masks` | affgrasp_msgs/AffordanceSegmentation | reliable, transient local, depth 1 |
//! | in | `/grasp_proposer/grasp_candidates` | affgrasp_msgs/GraspCandidateArray | reliable, transient local, depth 1 |
//! | in (with `camera_pose: calibrated`) | `/camera_calibrator/camera_pose` | geometry_msgs/TransformStamped | reliable, transient local, depth 1 |
//! | out | `~/image` | sensor_msgs/Image (bgr8) | sensor data |
//! | out | `~/markers` | visualization_msgs/MarkerArray | reliable, transient local, depth 1 |

use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use affgrasp_cell::camera_pose::{CameraPoseSource, CameraPoses};
use affgrasp_cell::camera_service::{
    next_of, COLOR_INFO_TOPIC, COLOR_TOPIC, DEPTH_INFO_TOPIC, DEPTH_TOPIC,
};
use affgrasp_cell::cell_node::{shutdown_signal, CellNode};
use affgrasp_cell::params::{load_config, Validate};
use affgrasp_cell::qos;
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_core::camera::PinholeCamera;
use affgrasp_core::robot::RobotModel;
use affgrasp_wire::affgrasp::{AffordanceSegmentation, GraspCandidateArray, ObjectDetectionArray};
use affgrasp_wire::standard::{CameraInfo, Image, MarkerArray, PoseStamped};
use anyhow::Context as _;
use futures::StreamExt;
use serde::Deserialize;

use crate::draw::{draw, to_message, write_png, Layers};
use crate::markers::{markers, part_points, GripperSketch, PartPoints, Scene};

pub const NODE_NAME: &str = "debug_overlay";

fn d_rate() -> f64 {
    5.0
}
fn d_base() -> String {
    "base_link".into()
}
fn d_grasps() -> usize {
    3
}
fn d_tcp() -> String {
    "tcp".into()
}
fn d_finger() -> String {
    "left_finger_link".into()
}
fn d_stride() -> u32 {
    2
}

/// Depth frames kept to find the one a segmentation was made from (by its stamp).
const DEPTH_FRAMES: usize = 8;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The robot description: where the camera is, to draw grasps given in the base frame.
    pub urdf_path: PathBuf,
    #[serde(default = "d_base")]
    pub base_frame: String,
    /// Most overlays per second on `~/image`, Hz.
    #[serde(default = "d_rate")]
    pub rate_hz: f64,
    /// How many of the best grasps to draw.
    #[serde(default = "d_grasps")]
    pub max_grasps: usize,
    /// The tool-centre-point link and a finger link: the grasp markers' gripper sketch.
    #[serde(default = "d_tcp")]
    pub tcp_link: String,
    #[serde(default = "d_finger")]
    pub finger_link: String,
    /// The part markers take every `part_stride`-th pixel of each mask, in both directions.
    #[serde(default = "d_stride")]
    pub part_stride: u32,
    /// Whose camera pose: `urdf`, or `calibrated` (camera_calibrator's; nothing is drawn before it).
    #[serde(default)]
    pub camera_pose: CameraPoseSource,
}

impl Validate for Config {
    fn validate(&self) -> Result<(), String> {
        if !(self.rate_hz > 0.0) {
            return Err("`rate_hz` must be positive".into());
        }
        if self.part_stride == 0 {
            return Err("`part_stride` must be at least 1".into());
        }
        Ok(())
    }
}

/// `--once PATH [--timeout S]` from the program arguments.
fn once_args(args: &[String]) -> anyhow::Result<Option<(PathBuf, Duration)>> {
    let mut once = None;
    let mut timeout = Duration::from_secs(60);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--once" => once = Some(PathBuf::from(it.next().context("--once needs a PNG path")?)),
            "--timeout" => {
                let s = it.next().context("--timeout needs seconds")?;
                timeout = Duration::from_secs_f64(s.parse().with_context(|| format!("--timeout {s:?}"))?);
            }
            other => anyhow::bail!("unknown argument {other:?} (usage: debug_overlay [--once PATH [--timeout S]] [--ros-args ...])"),
        }
    }
    Ok(once.map(|p| (p, timeout)))
}

pub async fn run(args: RosArgs) -> anyhow::Result<()> {
    let once = once_args(&args.program_args)?;
    let (cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn(NODE_NAME))?;
    let robot = RobotModel::from_file(&cfg.urdf_path).context("loading the robot description")?;
    let gripper = GripperSketch::from_robot(&robot, &cfg.tcp_link, &cfg.finger_link)
        .context("the gripper for the grasp markers")?;
    let mut node = CellNode::start(NODE_NAME, &args, sim_time)?;
    let color_sub = node.subscription::<Image>(COLOR_TOPIC, qos::sensor_data())?;
    let info_sub = node.subscription::<CameraInfo>(COLOR_INFO_TOPIC, qos::sensor_data())?;
    let det_sub =
        node.subscription::<ObjectDetectionArray>("/detector/detections", qos::latched())?;
    let seg_sub = node.subscription::<AffordanceSegmentation>(
        "/gat_segmenter/affordance_masks",
        qos::latched(),
    )?;
    let grasp_sub = node
        .subscription::<GraspCandidateArray>("/grasp_proposer/grasp_candidates", qos::latched())?;
    let depth_sub = node.subscription::<Image>(DEPTH_TOPIC, qos::sensor_data())?;
    let depth_info_sub = node.subscription::<CameraInfo>(DEPTH_INFO_TOPIC, qos::sensor_data())?;
    let task_sub = node.subscription::<String>("/primitive_executor/task", qos::latched())?;
    let chosen_sub =
        node.subscription::<PoseStamped>("/primitive_executor/chosen_grasp", qos::latched())?;
    let image_pub = node.publisher::<Image>("~/image", qos::sensor_data())?;
    let marker_pub = node.publisher::<MarkerArray>("~/markers", qos::latched())?;
    let mut poses = CameraPoses::new(robot.clone(), &cfg.base_frame, cfg.camera_pose);
    let calibration_sub = CameraPoses::subscribe(&mut node, cfg.camera_pose)?;
    let mut calibrations = calibration_sub.as_ref().map(|s| Box::pin(s.async_stream()));
    tracing::info!(
        "ready: overlays on {}, markers on {}",
        node.resolve("~/image"),
        node.resolve("~/markers")
    );
    let mut depths: VecDeque<Image> = VecDeque::with_capacity(DEPTH_FRAMES);
    let (mut depth_info, mut task, mut parts) =
        (None::<CameraInfo>, None::<String>, None::<PartPoints>);
    let mut chosen = None::<PoseStamped>;
    // The part points of a segmentation, from the depth frame it was made from (else the newest).
    let place_parts = |seg: &AffordanceSegmentation,
                       depths: &VecDeque<Image>,
                       info: Option<&CameraInfo>,
                       poses: &CameraPoses|
     -> anyhow::Result<Option<PartPoints>> {
        let (Some(info), Some(newest)) = (info, depths.back()) else {
            return Ok(None);
        };
        let depth = depths
            .iter()
            .find(|d| d.header.stamp == seg.header.stamp)
            .unwrap_or(newest);
        let camera = PinholeCamera::from_camera_info(info)?;
        let camera_in_base = poses.camera_in_base(&depth.header.frame_id)?;
        Ok(Some(part_points(
            seg,
            depth,
            &camera,
            &camera_in_base,
            cfg.part_stride,
        )?))
    };

    let (mut info, mut dets, mut seg, mut grasps) = (None::<CameraInfo>, None, None, None);
    let mut last = Instant::now() - Duration::from_secs(10);
    let period = Duration::from_secs_f64(1.0 / cfg.rate_hz);
    let deadline = once.as_ref().map(|(_, t)| Instant::now() + *t);
    let colors = color_sub.async_stream();
    let infos = info_sub.async_stream();
    let det_s = det_sub.async_stream();
    let seg_s = seg_sub.async_stream();
    let grasp_s = grasp_sub.async_stream();
    let depth_s = depth_sub.async_stream();
    let depth_info_s = depth_info_sub.async_stream();
    let task_s = task_sub.async_stream();
    let chosen_s = chosen_sub.async_stream();
    tokio::pin!(
        colors,
        infos,
        det_s,
        seg_s,
        grasp_s,
        depth_s,
        depth_info_s,
        task_s,
        chosen_s
    );
    let stop = shutdown_signal();
    tokio::pin!(stop);
    // ros2-client counts a publisher's readers only once one has matched (before that it logs an
    // error and says 0): until the first reader comes, no one is listening and nothing is asked.
    let first_reader = image_pub.wait_for_subscription(&node.node);
    tokio::pin!(first_reader);
    let mut had_reader = false;
    let mut dirty = false;
    loop {
        if std::mem::take(&mut dirty) {
            let scene = Scene {
                detections: dets.as_ref(),
                segmentation: seg.as_ref(),
                parts: parts.as_ref(),
                grasps: grasps.as_ref(),
                max_grasps: cfg.max_grasps,
                chosen_grasp: chosen.as_ref(),
                task: task.as_deref(),
            };
            let stamp = dets.as_ref().map(|d| d.header.stamp).unwrap_or_default();
            if let Err(e) = marker_pub.publish(markers(&scene, &gripper, &cfg.base_frame, stamp)) {
                tracing::warn!("markers not published: {e:?}");
            }
        }
        let timeout = deadline.map_or(Duration::from_secs(3600), |d| {
            d.saturating_duration_since(Instant::now())
        });
        tokio::select! {
            _ = &mut stop => return Ok(()),
            _ = tokio::time::sleep(timeout) => anyhow::bail!("no frame with detections within the timeout"),
            _ = &mut first_reader, if !had_reader => had_reader = true,
            i = infos.next() => if let Some(Ok((m, _))) = i { info = Some(m) },
            i = depth_info_s.next() => if let Some(Ok((m, _))) = i { depth_info = Some(m) },
            d = depth_s.next() => if let Some(Ok((m, _))) = d {
                if depths.len() == DEPTH_FRAMES {
                    depths.pop_front();
                }
                depths.push_back(m);
            },
            d = det_s.next() => if let Some(Ok((m, _))) = d { dets = Some(m); dirty = true },
            s = seg_s.next() => if let Some(Ok((m, _))) = s {
                parts = place_parts(&m, &depths, depth_info.as_ref(), &poses).unwrap_or_else(|e| {
                    tracing::warn!("no part markers: {e:#}");
                    None
                });
                seg = Some(m);
                dirty = true;
            },
            g = grasp_s.next() => if let Some(Ok((m, _))) = g { grasps = Some(m); dirty = true },
            t = task_s.next() => if let Some(Ok((m, _))) = t { task = Some(m); chosen = None; dirty = true },
            c = chosen_s.next() => if let Some(Ok((m, _))) = c { chosen = Some(m); dirty = true },
            c = next_of(&mut calibrations) => if let Some(Ok((m, _))) = c { poses.apply_logged(&m) },
            c = colors.next() => {
                let Some(Ok((color, _))) = c else { continue };
                if last.elapsed() < period && once.is_none() {
                    continue;
                }
                // lazy, as image_transport publishers are: no one listening, no drawing
                if once.is_none() && (!had_reader || image_pub.get_subscription_count(&node.node) == 0) {
                    continue;
                }
                let Some(cam_info) = info.as_ref() else { continue };
                if !poses.ready() {
                    continue;
                }
                if once.is_some() && dets.is_none() {
                    continue;
                }
                last = Instant::now();
                let camera = PinholeCamera::from_camera_info(cam_info)?;
                let base_in_camera = poses.camera_in_base(&color.header.frame_id)?.inverse();
                let layers = Layers { detections: dets.as_ref(), segmentation: seg.as_ref(), grasps: grasps.as_ref(), max_grasps: cfg.max_grasps };
                let img = draw(&color, &layers, &camera, &base_in_camera)?;
                if let Some((path, _)) = &once {
                    write_png(path, &img)?;
                    tracing::info!("wrote {}", path.display());
                    return Ok(());
                }
                if let Err(e) = image_pub.publish(to_message(&img, color.header.clone())?) {
                    tracing::warn!("overlay not published: {e:?}");
                }
            }
        }
    }
}
