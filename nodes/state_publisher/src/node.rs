//! The state publisher's ROS wiring: what ROS 2's robot_state_publisher serves, from the one URDF.
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `/joint_states` | sensor_msgs/JointState | reliable, depth 10 |
//! | in | `/camera_calibrator/camera_pose` | geometry_msgs/TransformStamped (the camera's calibrated pose: `/tf_static` again with the camera's mount moved) | reliable, transient local, depth 1 |
//! | out | `/robot_description` | std_msgs/String (the URDF file) | reliable, transient local, depth 1 |
//! | out | `/tf_static` | tf2_msgs/TFMessage (every fixed joint, one message) | reliable, transient local, depth 1 |
//! | out | `/tf` | tf2_msgs/TFMessage (every moving joint, stamped as the joint state) | reliable, depth 100 |

use std::path::PathBuf;

use affgrasp_cell::camera_pose::{CameraPoseSource, CameraPoses, CALIBRATED_POSE_TOPIC};
use affgrasp_cell::cell_node::{shutdown_signal, CellNode};
use affgrasp_cell::params::{load_config, Validate};
use affgrasp_cell::qos;
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_core::robot::{JointKind, RobotModel};
use affgrasp_wire::standard::{JointState, TFMessage, Time, TransformStamped};
use anyhow::Context as _;
use futures::StreamExt;
use serde::Deserialize;

use crate::tf_tree::TfTree;

pub const NODE_NAME: &str = "state_publisher";

fn d_frequency() -> f64 {
    20.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The robot description, served on `/robot_description` as it is on disk.
    pub urdf_path: PathBuf,
    /// Most `/tf` messages a second, Hz (joint states that come faster are skipped).
    #[serde(default = "d_frequency")]
    pub publish_frequency: f64,
    /// Put before every frame id (`left/` makes `left/base_link`).
    #[serde(default)]
    pub frame_prefix: String,
}

impl Validate for Config {
    fn validate(&self) -> Result<(), String> {
        if !(self.publish_frequency > 0.0 && self.publish_frequency.is_finite()) {
            return Err(format!(
                "`publish_frequency` must be a positive number of Hz, not {}",
                self.publish_frequency
            ));
        }
        Ok(())
    }
}

pub async fn run(args: RosArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.program_args.is_empty(),
        "unknown arguments {:?} (usage: state_publisher --ros-args -p urdf_path:=...)",
        args.program_args
    );
    let (cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn(NODE_NAME))?;
    let urdf = std::fs::read_to_string(&cfg.urdf_path)
        .with_context(|| format!("reading the URDF {}", cfg.urdf_path.display()))?;
    let robot = RobotModel::from_urdf_str(&urdf, &cfg.urdf_path.display().to_string())?;

    let mut node = CellNode::start(NODE_NAME, &args, sim_time)?;
    let description = node.publisher::<String>("/robot_description", qos::latched())?;
    let tf_static = node.publisher::<TFMessage>("/tf_static", qos::latched())?;
    let tf = node.publisher::<TFMessage>("/tf", qos::reliable(100))?;
    let joint_states = node.subscription::<JointState>("/joint_states", qos::reliable(10))?;
    let calibration =
        node.subscription::<TransformStamped>(CALIBRATED_POSE_TOPIC, qos::latched())?;
    // the robot whose camera mount a calibration moves: the tree is read from it
    let base = robot.root.clone();
    let mut poses = CameraPoses::new(robot.clone(), &base, CameraPoseSource::Calibrated);
    let prefix = cfg.frame_prefix.as_str();

    description
        .publish(urdf)
        .map_err(|e| anyhow::anyhow!("publishing /robot_description: {e:?}"))?;
    let statics = TFMessage {
        transforms: TfTree::new(poses.robot(), prefix).static_transforms(Time::default()),
    };
    let n_static = statics.transforms.len();
    tf_static
        .publish(statics)
        .map_err(|e| anyhow::anyhow!("publishing /tf_static: {e:?}"))?;
    tracing::info!(
        "ready: {} on /robot_description, {n_static} fixed frames on /tf_static, \
         {} moving joints on /tf at most {} Hz",
        robot.name,
        robot
            .joints
            .iter()
            .filter(|j| j.kind != JointKind::Fixed)
            .count(),
        cfg.publish_frequency
    );

    let period = 1.0 / cfg.publish_frequency;
    let mut last_stamp: Option<f64> = None;
    let mut warned_unknown = false;
    let mut warned_missing = false;
    let states = joint_states.async_stream();
    let calibrations = calibration.async_stream();
    tokio::pin!(states, calibrations);
    let stop = shutdown_signal();
    tokio::pin!(stop);
    loop {
        let js = tokio::select! {
            _ = &mut stop => return Ok(()),
            c = calibrations.next() => {
                match c {
                    Some(Ok((msg, _))) => match poses.apply(&msg) {
                        Ok((m, rad)) => {
                            let statics = TFMessage { transforms: TfTree::new(poses.robot(), prefix).static_transforms(Time::default()) };
                            match tf_static.publish(statics) {
                                Ok(()) => tracing::info!(
                                    "/tf_static again: `{}` calibrated, {:.1} mm and {:.3} deg from the URDF's pose",
                                    msg.child_frame_id, m * 1e3, rad.to_degrees()
                                ),
                                Err(e) => tracing::warn!("/tf_static not published: {e:?}"),
                            }
                        }
                        Err(e) => tracing::error!("{e}"),
                    },
                    Some(Err(e)) => tracing::warn!("{CALIBRATED_POSE_TOPIC}: {e:?}"),
                    None => {}
                }
                continue;
            }
            m = states.next() => match m {
                Some(Ok((js, _))) => js,
                Some(Err(e)) => {
                    tracing::warn!("/joint_states: {e:?}");
                    continue;
                }
                None => return Ok(()),
            },
        };
        let t = js.header.stamp.as_secs_f64();
        // a stamp that goes back (a reset sim, a looped bag) starts the rate over
        if matches!(last_stamp, Some(l) if t >= l && t - l < period - 1e-9) {
            continue;
        }
        match TfTree::new(poses.robot(), prefix).joint_transforms(&js) {
            Ok(out) => {
                if !out.unknown.is_empty() && !warned_unknown {
                    tracing::warn!(
                        "/joint_states names joints the URDF lacks (ignored): {:?}",
                        out.unknown
                    );
                    warned_unknown = true;
                }
                if !out.missing.is_empty() && !warned_missing {
                    tracing::warn!(
                        "/joint_states leaves out {:?}: their links get no transform",
                        out.missing
                    );
                    warned_missing = true;
                }
                last_stamp = Some(t);
                if let Err(e) = tf.publish(TFMessage {
                    transforms: out.transforms,
                }) {
                    tracing::warn!("/tf not published: {e:?}");
                }
            }
            Err(e) => tracing::warn!("no transforms for this joint state: {e}"),
        }
    }
}
