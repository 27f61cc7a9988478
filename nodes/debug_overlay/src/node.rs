//! The overlay's ROS wiring. It listens to the camera and to what perception publishes, and
//! publishes the overlay on `~/image` (bgr8, at most `rate_hz`); with `--once PATH` it writes the
//! next overlay that has detections in it as a PNG and exits (0, or 1 on timeout).
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `/camera/color/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/color/camera_info` | sensor_msgs/CameraInfo | sensor data |
//! | in | `/detector/detections` | affgrasp_msgs/ObjectDetectionArray | reliable, depth 5 |
//! | in | `/gat_segmenter/affordance_masks` | affgrasp_msgs/AffordanceSegmentation | reliable, depth 5 |
//! | in | `/grasp_proposer/grasp_candidates` | affgrasp_msgs/GraspCandidateArray | reliable, depth 5 |
//! | out | `~/image` | sensor_msgs/Image (bgr8) | sensor data |

use std::path::PathBuf;
use std::time::{Duration, Instant};

use affgrasp_cell::camera::PinholeCamera;
use affgrasp_cell::cell_node::{shutdown_signal, CellNode};
use affgrasp_cell::msgs::affgrasp::{
    AffordanceSegmentation, GraspCandidateArray, ObjectDetectionArray,
};
use affgrasp_cell::msgs::standard::{CameraInfo, Image};
use affgrasp_cell::params::{load_config, Validate};
use affgrasp_cell::qos;
use affgrasp_cell::robot::RobotModel;
use affgrasp_cell::ros_args::RosArgs;
use anyhow::Context as _;
use futures::StreamExt;
use serde::Deserialize;

use crate::draw::{draw, to_message, write_png, Layers};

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
}

impl Validate for Config {
    fn validate(&self) -> Result<(), String> {
        if !(self.rate_hz > 0.0) {
            return Err("`rate_hz` must be positive".into());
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
    let mut node = CellNode::start(NODE_NAME, &args, sim_time)?;
    let color_sub = node.subscription::<Image>("/camera/color/image_raw", qos::sensor_data())?;
    let info_sub =
        node.subscription::<CameraInfo>("/camera/color/camera_info", qos::sensor_data())?;
    let det_sub =
        node.subscription::<ObjectDetectionArray>("/detector/detections", qos::reliable(5))?;
    let seg_sub = node.subscription::<AffordanceSegmentation>(
        "/gat_segmenter/affordance_masks",
        qos::reliable(5),
    )?;
    let grasp_sub = node.subscription::<GraspCandidateArray>(
        "/grasp_proposer/grasp_candidates",
        qos::reliable(5),
    )?;
    let image_pub = node.publisher::<Image>("~/image", qos::sensor_data())?;
    tracing::info!("ready: overlays on {}", node.resolve("~/image"));

    let (mut info, mut dets, mut seg, mut grasps) = (None::<CameraInfo>, None, None, None);
    let mut last = Instant::now() - Duration::from_secs(10);
    let period = Duration::from_secs_f64(1.0 / cfg.rate_hz);
    let deadline = once.as_ref().map(|(_, t)| Instant::now() + *t);
    let colors = color_sub.async_stream();
    let infos = info_sub.async_stream();
    let det_s = det_sub.async_stream();
    let seg_s = seg_sub.async_stream();
    let grasp_s = grasp_sub.async_stream();
    tokio::pin!(colors, infos, det_s, seg_s, grasp_s);
    let stop = shutdown_signal();
    tokio::pin!(stop);
    // ros2-client counts a publisher's readers only once one has matched (before that it logs an
    // error and says 0): until the first reader comes, no one is listening and nothing is asked.
    let first_reader = image_pub.wait_for_subscription(&node.node);
    tokio::pin!(first_reader);
    let mut had_reader = false;
    loop {
        let timeout = deadline.map_or(Duration::from_secs(3600), |d| {
            d.saturating_duration_since(Instant::now())
        });
        tokio::select! {
            _ = &mut stop => return Ok(()),
            _ = tokio::time::sleep(timeout) => anyhow::bail!("no frame with detections within the timeout"),
            _ = &mut first_reader, if !had_reader => had_reader = true,
            i = infos.next() => if let Some(Ok((m, _))) = i { info = Some(m) },
            d = det_s.next() => if let Some(Ok((m, _))) = d { dets = Some(m) },
            s = seg_s.next() => if let Some(Ok((m, _))) = s { seg = Some(m) },
            g = grasp_s.next() => if let Some(Ok((m, _))) = g { grasps = Some(m) },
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
                if once.is_some() && dets.is_none() {
                    continue;
                }
                last = Instant::now();
                let camera = PinholeCamera::from_camera_info(cam_info)?;
                let base_in_camera = robot
                    .fixed_transform(&cfg.base_frame, &color.header.frame_id)
                    .with_context(|| format!("camera frame `{}`", color.header.frame_id))?
                    .inverse();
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
