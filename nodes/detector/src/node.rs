//! The detector's ROS wiring.
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `/camera/color/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/depth/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/color/camera_info` | sensor_msgs/CameraInfo | sensor data |
//! | out | `~/detections` | affgrasp_msgs/ObjectDetectionArray | reliable, depth 5 |
//! | service | `~/detect_objects` | affgrasp_msgs/DetectObjects | services |

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use affgrasp_cell::cell_node::{shutdown_signal, CellNode};
use affgrasp_cell::msgs::affgrasp::{DetectObjects, DetectObjectsResponse, ObjectDetectionArray};
use affgrasp_cell::msgs::standard::{CameraInfo, Image};
use affgrasp_cell::params::load_config;
use affgrasp_cell::qos;
use affgrasp_cell::robot::RobotModel;
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_cell::startup::{self, FirstFrameGate};
use anyhow::Context as _;
use futures::StreamExt;
use nalgebra::Point3;

use crate::config::Config;
use crate::detect::detect;
use crate::proposals::{Aabb, ProposalParams};
use crate::recognition::TargetRecognizer;

pub const NODE_NAME: &str = "detector";

/// The newest frames; colour is kept a little longer so that it can be paired with the depth
/// image of the same render.
#[derive(Default)]
struct Frames {
    color: VecDeque<Image>,
    /// the newest depth image and the node's clock when it came (sim time on sim time: a
    /// simulator that stalls stops its clock too, and its frames do not age meanwhile)
    depth: Option<(Image, f64)>,
    info: Option<CameraInfo>,
}

impl Frames {
    fn pair(&self, now: f64, max_age: f64) -> Result<(&Image, &Image, &CameraInfo), String> {
        let (depth, at) = self.depth.as_ref().ok_or("no depth image received yet")?;
        let age = now - at;
        if age > max_age {
            return Err(format!("the camera has been silent for {age:.1} s"));
        }
        let color = self
            .color
            .iter()
            .rev()
            .find(|c| c.header.stamp == depth.header.stamp)
            .ok_or("no colour image with the depth image's stamp")?;
        let info = self.info.as_ref().ok_or("no camera info received yet")?;
        Ok((color, depth, info))
    }
}

pub async fn run(args: RosArgs) -> anyhow::Result<()> {
    let (cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn(NODE_NAME))?;
    let robot = RobotModel::from_file(&cfg.urdf_path).context("loading the robot description")?;
    let mut recognizer = TargetRecognizer::load_with(&cfg.model_dir, cfg.threads, cfg.precision)
        .with_context(|| {
            format!(
                "loading the target classifier from {}",
                cfg.model_dir.display()
            )
        })?;
    let params = ProposalParams {
        max_height: cfg.max_object_height,
        workspace: Some(Aabb {
            min: Point3::from(cfg.workspace_min),
            max: Point3::from(cfg.workspace_max),
        }),
        ..ProposalParams::default()
    };
    params
        .validate()
        .map_err(|e| anyhow::anyhow!("proposal parameters: {e}"))?;
    let mut node = CellNode::start(NODE_NAME, &args, sim_time)?;
    let color_sub = node.subscription::<Image>("/camera/color/image_raw", qos::sensor_data())?;
    let depth_sub = node.subscription::<Image>("/camera/depth/image_raw", qos::sensor_data())?;
    let info_sub =
        node.subscription::<CameraInfo>("/camera/color/camera_info", qos::sensor_data())?;
    let detections_pub =
        node.publisher::<ObjectDetectionArray>("~/detections", qos::reliable(5))?;
    let server = node.server::<DetectObjects>("~/detect_objects")?;
    // after subscribing: the camera's first frames arrive while the model warms up
    startup::warm_up(cfg.warmup_crops, |n| recognizer.warm_up(n))
        .context("warming the target classifier up")?;
    tracing::info!(
        "ready: {} with {} classes ({} classifier)",
        node.resolve("~/detect_objects"),
        recognizer.classes().len(),
        cfg.precision
    );

    let mut frames = Frames::default();
    let colors = color_sub.async_stream();
    let depths = depth_sub.async_stream();
    let infos = info_sub.async_stream();
    let requests = server.receive_request_stream();
    tokio::pin!(colors, depths, infos, requests);
    let stop = shutdown_signal();
    tokio::pin!(stop);
    // Requests that came before the camera's first frames, answered when they are there (or when
    // `first_frame_wait_s` after start-up is over).
    let mut gate = FirstFrameGate::new(Duration::from_secs_f64(cfg.first_frame_wait_s));
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    loop {
        let request = tokio::select! {
            _ = &mut stop => return Ok(()),
            c = colors.next() => {
                if let Some(Ok((img, _))) = c {
                    frames.color.push_back(img);
                    if frames.color.len() > 4 {
                        frames.color.pop_front();
                    }
                }
                None
            },
            d = depths.next() => {
                if let Some(Ok((img, _))) = d {
                    frames.depth = Some((img, node.clock_now()));
                }
                None
            },
            i = infos.next() => {
                if let Some(Ok((info, _))) = i {
                    frames.info = Some(info);
                }
                None
            },
            _ = tick.tick() => None,
            r = requests.next() => match r {
                Some(Ok(request)) => Some(request),
                Some(Err(e)) => {
                    tracing::warn!("request dropped: {e:?}");
                    None
                }
                None => return Ok(()),
            },
        };
        let ready = frames.pair(node.clock_now(), cfg.max_frame_age_s).is_ok();
        for (id, req) in gate.admit(request, ready) {
            let started = Instant::now();
            let result = frames.pair(node.clock_now(), cfg.max_frame_age_s).and_then(
                |(color, depth, info)| {
                    let camera_in_base = robot
                        .fixed_transform(&cfg.base_frame, &depth.header.frame_id)
                        .map_err(|e| format!("camera frame `{}`: {e}", depth.header.frame_id))?;
                    detect(
                        color,
                        depth,
                        info,
                        &camera_in_base,
                        &params,
                        &mut recognizer,
                        &req.target,
                    )
                },
            );
            let resp = match result {
                Ok(d) => {
                    tracing::info!(
                        target = %req.target,
                        objects = d.detections.len(),
                        target_id = %d.target_id,
                        ms = started.elapsed().as_secs_f64() * 1e3,
                        "detected"
                    );
                    if let Err(e) = detections_pub.publish(d.clone()) {
                        tracing::warn!("detections not published: {e:?}");
                    }
                    DetectObjectsResponse {
                        detections: d,
                        success: true,
                        message: String::new(),
                    }
                }
                Err(message) => {
                    tracing::error!("detection for `{}` failed: {message}", req.target);
                    DetectObjectsResponse {
                        success: false,
                        message,
                        ..Default::default()
                    }
                }
            };
            if let Err(e) = server.async_send_response(id, resp).await {
                tracing::warn!("response not sent: {e:?}");
            }
        }
    }
}
