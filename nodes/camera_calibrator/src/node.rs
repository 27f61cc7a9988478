//! The calibrator's ROS wiring. With the arm at rest it registers one depth frame against the
//! table and the robot's collision shapes at that moment's joint states, and publishes where the
//! camera is, latched; a frame that cannot place the camera is logged with the reason and the
//! next still frame is tried, up to `attempts`. Then it unsubscribes (the camera's frames cost
//! every reader CPU) and keeps the latched pose served until it is stopped.
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `/camera/depth/image_raw` | sensor_msgs/Image (32FC1 m or 16UC1 mm) | sensor data |
//! | in | `/camera/depth/camera_info` | sensor_msgs/CameraInfo | sensor data |
//! | in | `/joint_states` | sensor_msgs/JointState | reliable, depth 10 |
//! | out | `/camera_calibrator/camera_pose` | geometry_msgs/TransformStamped: the depth image's frame in the base frame | reliable, transient local, depth 1 |

use std::collections::HashMap;
use std::path::PathBuf;

use affgrasp_cell::camera_pose::CALIBRATED_POSE_TOPIC;
use affgrasp_cell::camera_service::{DEPTH_INFO_TOPIC, DEPTH_TOPIC};
use affgrasp_cell::cell_node::{shutdown_signal, CellNode};
use affgrasp_cell::params::{load_config, Validate};
use affgrasp_cell::qos;
use affgrasp_cell::ros2_client::{Publisher, Subscription};
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_core::camera::PinholeCamera;
use affgrasp_core::image::depth_metres;
use affgrasp_core::robot::RobotModel;
use affgrasp_wire::standard::{CameraInfo, Header, Image, JointState, Transform, TransformStamped};
use anyhow::Context as _;
use futures::StreamExt;
use serde::Deserialize;

use crate::registration::{register, Registration, RegistrationParams};
use crate::signed_distance::robot_shapes;
use crate::stillness::Stillness;

pub const NODE_NAME: &str = "camera_calibrator";

fn d_base() -> String {
    "base_link".into()
}
fn d_max_speed() -> f64 {
    0.005
}
fn d_settle() -> f64 {
    0.5
}
fn d_attempts() -> u32 {
    20
}
fn d_stride() -> usize {
    2
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The robot description: the camera's pose to start from, the links' collision shapes.
    pub urdf_path: PathBuf,
    /// The frame the camera's pose is given in.
    #[serde(default = "d_base")]
    pub base_frame: String,
    /// The table top's height in the base frame, m.
    #[serde(default)]
    pub table_z: f64,
    /// The arm is at rest when every joint is slower than this, rad/s.
    #[serde(default = "d_max_speed")]
    pub max_joint_speed: f64,
    /// ... and has been for this long before the frame, s.
    #[serde(default = "d_settle")]
    pub settle_s: f64,
    /// Still frames tried before giving up.
    #[serde(default = "d_attempts")]
    pub attempts: u32,
    /// Every `stride`-th depth pixel each way.
    #[serde(default = "d_stride")]
    pub stride: usize,
}

impl Validate for Config {
    fn validate(&self) -> Result<(), String> {
        let positive = |v: f64| v > 0.0 && v.is_finite();
        if !positive(self.max_joint_speed) {
            return Err("`max_joint_speed` must be a positive number of rad/s".into());
        }
        if !(self.settle_s >= 0.0 && self.settle_s.is_finite()) {
            return Err("`settle_s` must be zero or a positive number of seconds".into());
        }
        if !self.table_z.is_finite() {
            return Err("`table_z` must be a number of metres".into());
        }
        if self.attempts == 0 {
            return Err("`attempts` must be at least 1".into());
        }
        if !(1..=16).contains(&self.stride) {
            return Err("`stride` must be 1 to 16 pixels".into());
        }
        Ok(())
    }
}

/// Why one frame did not place the camera.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    #[error("depth image: {0}")]
    Image(#[from] affgrasp_core::image::ImageError),
    #[error("camera info: {0}")]
    Camera(#[from] affgrasp_core::camera::CameraError),
    #[error("the depth image's frame `{frame}`: {source}")]
    Frame {
        frame: String,
        source: affgrasp_core::robot::RobotError,
    },
    #[error(transparent)]
    Registration(#[from] crate::registration::RegistrationError),
}

/// Registers one depth frame with the arm at `joints`.
pub fn calibrate_frame(
    robot: &RobotModel,
    cfg: &Config,
    depth: &Image,
    info: &CameraInfo,
    joints: &JointState,
) -> Result<Registration, FrameError> {
    let camera = PinholeCamera::from_camera_info(info)?;
    let metres = depth_metres(depth)?;
    let frame = &depth.header.frame_id;
    let urdf_pose = robot
        .fixed_transform(&cfg.base_frame, frame)
        .map_err(|source| FrameError::Frame {
            frame: frame.clone(),
            source,
        })?;
    let q: HashMap<String, f64> = joints
        .name
        .iter()
        .cloned()
        .zip(joints.position.iter().copied())
        .collect();
    let params = RegistrationParams {
        stride: cfg.stride,
        ..RegistrationParams::default()
    };
    Ok(register(
        &metres,
        &camera,
        &urdf_pose,
        &robot_shapes(robot, &q),
        cfg.table_z,
        &params,
    )?)
}

pub async fn run(args: RosArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.program_args.is_empty(),
        "unknown arguments {:?} (usage: camera_calibrator --ros-args -p urdf_path:=...)",
        args.program_args
    );
    let (cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn(NODE_NAME))?;
    let robot = RobotModel::from_file(&cfg.urdf_path).context("loading the robot description")?;
    let mut node = CellNode::start(NODE_NAME, &args, sim_time)?;
    let depth_sub = node.subscription::<Image>(DEPTH_TOPIC, qos::sensor_data())?;
    let info_sub = node.subscription::<CameraInfo>(DEPTH_INFO_TOPIC, qos::sensor_data())?;
    let joints_sub = node.subscription::<JointState>("/joint_states", qos::reliable(10))?;
    let out = node.publisher::<TransformStamped>(CALIBRATED_POSE_TOPIC, qos::latched())?;
    tracing::info!(
        "ready: registers {} against the table at z = {} m and {}'s links, publishes on {}",
        node.resolve(DEPTH_TOPIC),
        cfg.table_z,
        robot.name,
        node.resolve(CALIBRATED_POSE_TOPIC)
    );

    let stop = shutdown_signal();
    tokio::pin!(stop);
    match calibrate(
        &robot,
        &cfg,
        &depth_sub,
        &info_sub,
        &joints_sub,
        &out,
        &mut stop,
    )
    .await
    {
        Outcome::Published => {
            drop((depth_sub, info_sub, joints_sub));
            tracing::info!(
                "camera frames unsubscribed; the pose stays latched on {}",
                node.resolve(CALIBRATED_POSE_TOPIC)
            );
            stop.await;
            Ok(())
        }
        Outcome::Stopped => Ok(()),
        // exits non-zero: the launch file's respawn starts it again, later
        Outcome::Failed => anyhow::bail!(
            "the camera is not calibrated after {} frames; nodes that wait for its pose answer \
             nothing from the camera",
            cfg.attempts
        ),
    }
}

enum Outcome {
    Published,
    Failed,
    Stopped,
}

/// Registers still frames until one places the camera and is published, `attempts` failed, or
/// the node is stopped.
async fn calibrate(
    robot: &RobotModel,
    cfg: &Config,
    depth_sub: &Subscription<Image>,
    info_sub: &Subscription<CameraInfo>,
    joints_sub: &Subscription<JointState>,
    out: &Publisher<TransformStamped>,
    stop: &mut (impl std::future::Future<Output = ()> + Unpin),
) -> Outcome {
    let mut still = Stillness::new(cfg.max_joint_speed, cfg.settle_s);
    let mut info: Option<CameraInfo> = None;
    let mut tries = 0;
    let depths = depth_sub.async_stream();
    let infos = info_sub.async_stream();
    let joints = joints_sub.async_stream();
    tokio::pin!(depths, infos, joints);
    loop {
        let depth = tokio::select! {
            _ = &mut *stop => return Outcome::Stopped,
            j = joints.next() => match j {
                Some(Ok((js, _))) => { still.push(js); continue; }
                Some(Err(e)) => { tracing::warn!("/joint_states: {e:?}"); continue; }
                None => return Outcome::Stopped,
            },
            i = infos.next() => match i {
                Some(Ok((i, _))) => { info = Some(i); continue; }
                Some(Err(e)) => { tracing::warn!("camera info dropped: {e:?}"); continue; }
                None => return Outcome::Stopped,
            },
            d = depths.next() => match d {
                Some(Ok((d, _))) => d,
                Some(Err(e)) => { tracing::warn!("depth frame dropped: {e:?}"); continue; }
                None => return Outcome::Stopped,
            },
        };
        let (Some(info), Some(js)) = (&info, still.still_at(depth.header.stamp.as_secs_f64(), 0.1))
        else {
            continue;
        };
        tries += 1;
        let started = std::time::Instant::now();
        match calibrate_frame(robot, cfg, &depth, info, js) {
            Ok(r) => {
                let moved = r.correction;
                tracing::info!(
                    "camera `{}` at {:.1} mm and {:.3} deg from the URDF's pose \
                     (x {:+.1} y {:+.1} z {:+.1} mm in its frame); {} table and {} robot points, \
                     RMS {:.2} -> {:.2} mm on the robot, {:.2} -> {:.2} mm on the table; \
                     std {:.2} mm / {:.3} deg; {:.0} ms",
                    depth.header.frame_id,
                    moved.translation.vector.norm() * 1e3,
                    moved.rotation.angle().to_degrees(),
                    moved.translation.vector.x * 1e3,
                    moved.translation.vector.y * 1e3,
                    moved.translation.vector.z * 1e3,
                    r.table_points,
                    r.robot_points,
                    r.rms_before_m.robot * 1e3,
                    r.rms_after_m.robot * 1e3,
                    r.rms_before_m.table * 1e3,
                    r.rms_after_m.table * 1e3,
                    r.std_translation_m * 1e3,
                    r.std_rotation_rad.to_degrees(),
                    started.elapsed().as_secs_f64() * 1e3
                );
                let msg = TransformStamped {
                    header: Header {
                        stamp: depth.header.stamp,
                        frame_id: cfg.base_frame.clone(),
                    },
                    child_frame_id: depth.header.frame_id.clone(),
                    transform: Transform::from_isometry(&r.camera_in_base),
                };
                match out.publish(msg) {
                    Ok(()) => return Outcome::Published,
                    Err(e) => tracing::warn!("calibration not published: {e:?}"),
                }
            }
            Err(e) if tries < cfg.attempts => {
                tracing::warn!("frame {tries} of {}: {e}; trying the next", cfg.attempts)
            }
            Err(e) => {
                tracing::error!("frame {tries} of {}: {e}", cfg.attempts);
                return Outcome::Failed;
            }
        }
    }
}
