//! The grasp proposer's ROS wiring.
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `/camera/depth/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/depth/camera_info` | sensor_msgs/CameraInfo | sensor data |
//! | out | `~/grasp_candidates` | affgrasp_msgs/GraspCandidateArray | reliable, depth 5 |
//! | service | `~/propose_grasps` | affgrasp_msgs/ProposeGrasps | services |

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use affgrasp_cell::cell_node::{shutdown_signal, CellNode};
use affgrasp_cell::msgs::affgrasp::{
    GraspCandidateArray, ProposeGrasps, ProposeGraspsRequest, ProposeGraspsResponse,
};
use affgrasp_cell::msgs::standard::{CameraInfo, Image};
use affgrasp_cell::params::load_config;
use affgrasp_cell::qos;
use affgrasp_cell::robot::RobotModel;
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_cell::startup::FirstFrameGate;
use anyhow::Context as _;
use futures::StreamExt;

use crate::answer::answer;
use crate::antipodal::GraspParams;
use crate::config::Config;
use crate::depth_frames::depth_at;
use crate::grasp::gripper::GripperGeometry;

pub const NODE_NAME: &str = "grasp_proposer";

/// The last few depth frames, so that a request is answered from the frame its masks came from.
struct Frames {
    /// each with the node's clock when it came (sim time on sim time: a simulator that stalls
    /// stops its clock too, and its frames do not age meanwhile)
    depth: VecDeque<(Image, f64)>,
    info: Option<CameraInfo>,
}

impl Frames {
    fn for_request(
        &self,
        req: &ProposeGraspsRequest,
        now: f64,
        max_age: f64,
        tolerance: f64,
    ) -> Result<&Image, String> {
        let (_, at) = self.depth.back().ok_or("no depth image received yet")?;
        let age = now - at;
        if age > max_age {
            return Err(format!("the depth camera has been silent for {age:.1} s"));
        }
        let stamp = &req.segmentation.header.stamp;
        let (depth, offset) = depth_at(&self.depth, stamp, tolerance).map_err(|e| e.to_string())?;
        if offset > 0.0 {
            tracing::warn!(
                "no depth frame at the masks' stamp {}.{:09}; using the one {offset:.3} s away",
                stamp.sec,
                stamp.nanosec
            );
        }
        Ok(depth)
    }
}

pub async fn run(args: RosArgs) -> anyhow::Result<()> {
    let (cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn(NODE_NAME))?;
    let robot = RobotModel::from_file(&cfg.urdf_path).context("loading the robot description")?;
    let gripper = GripperGeometry::from_robot(&robot).context("the gripper in the URDF")?;
    let params = GraspParams {
        samples: cfg.samples,
        seed: cfg.seed,
        max_grasps: cfg.max_grasps,
        ..GraspParams::default()
    };
    params
        .validate()
        .map_err(|e| anyhow::anyhow!("grasp parameters: {e}"))?;
    let mut node = CellNode::start(NODE_NAME, &args, sim_time)?;
    let depth_sub = node.subscription::<Image>("/camera/depth/image_raw", qos::sensor_data())?;
    let info_sub =
        node.subscription::<CameraInfo>("/camera/depth/camera_info", qos::sensor_data())?;
    let grasps_pub =
        node.publisher::<GraspCandidateArray>("~/grasp_candidates", qos::reliable(5))?;
    let server = node.server::<ProposeGrasps>("~/propose_grasps")?;
    tracing::info!(
        "ready: {} on {}",
        node.resolve("~/propose_grasps"),
        node.resolve("/camera/depth/image_raw")
    );

    let mut frames = Frames {
        depth: VecDeque::new(),
        info: None,
    };
    let depth = depth_sub.async_stream();
    let infos = info_sub.async_stream();
    let requests = server.receive_request_stream();
    tokio::pin!(depth, infos, requests);
    let stop = shutdown_signal();
    tokio::pin!(stop);
    // requests that come before the camera's first frames wait for them (`first_frame_wait_s`)
    let mut gate = FirstFrameGate::new(Duration::from_secs_f64(cfg.first_frame_wait_s));
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    loop {
        let request = tokio::select! {
            _ = &mut stop => return Ok(()),
            d = depth.next() => match d {
                Some(Ok((img, _))) => {
                    frames.depth.push_back((img, node.clock_now()));
                    if frames.depth.len() > 8 {
                        frames.depth.pop_front();
                    }
                    None
                }
                Some(Err(e)) => {
                    tracing::warn!("depth frame dropped: {e:?}");
                    None
                }
                None => return Ok(()),
            },
            i = infos.next() => { if let Some(Ok((info, _))) = i { frames.info = Some(info) } None },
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
        let ready = !frames.depth.is_empty() && frames.info.is_some();
        for (id, req) in gate.admit(request, ready) {
            let started = Instant::now();
            let result = frames
                .for_request(
                    &req,
                    node.clock_now(),
                    cfg.max_frame_age_s,
                    cfg.depth_stamp_tolerance_s,
                )
                .and_then(|depth| {
                    let info = frames.info.as_ref().ok_or("no camera info received yet")?;
                    let camera_in_base = robot
                        .fixed_transform(&cfg.base_frame, &depth.header.frame_id)
                        .map_err(|e| format!("camera frame `{}`: {e}", depth.header.frame_id))?;
                    answer(
                        &req,
                        depth,
                        info,
                        &camera_in_base,
                        &cfg.base_frame,
                        &gripper,
                        &params,
                        cfg.grasp_area,
                    )
                });
            let resp = match result {
                Ok(grasps) => {
                    tracing::info!(
                        object = %req.segmentation.object_id,
                        grasps = grasps.grasps.len(),
                        best = grasps.grasps[0].score,
                        ms = started.elapsed().as_secs_f64() * 1e3,
                        "grasps proposed"
                    );
                    if let Err(e) = grasps_pub.publish(grasps.clone()) {
                        tracing::warn!("grasps not published: {e:?}");
                    }
                    ProposeGraspsResponse {
                        grasps,
                        success: true,
                        message: String::new(),
                    }
                }
                Err(message) => {
                    tracing::error!("no grasps for `{}`: {message}", req.segmentation.object_id);
                    ProposeGraspsResponse {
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
