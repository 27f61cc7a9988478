//! The grasp proposer's ROS wiring: a camera service ([`affgrasp_cell::camera_service`], depth
//! only) whose handler samples grasps in the depth frame the request's masks came from.
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `/camera/depth/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/depth/camera_info` | sensor_msgs/CameraInfo | sensor data |
//! | out | `~/grasp_candidates` | affgrasp_msgs/GraspCandidateArray | reliable, transient local, depth 1 |
//! | service | `~/propose_grasps` | affgrasp_msgs/ProposeGrasps | services |

use affgrasp_cell::camera_frames::Streams;
use affgrasp_cell::camera_service::{self, CameraFrame, CameraHandler};
use affgrasp_cell::cell_node::CellNode;
use affgrasp_cell::params::load_config;
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_core::robot::RobotModel;
use affgrasp_wire::affgrasp::{
    GraspCandidateArray, ProposeGrasps, ProposeGraspsRequest, ProposeGraspsResponse,
};
use affgrasp_wire::standard::Time;
use anyhow::Context as _;

use crate::answer::{answer, AnswerError, GraspArea};
use crate::antipodal::GraspParams;
use crate::config::Config;
use crate::grasp::gripper::GripperGeometry;

pub const NODE_NAME: &str = "grasp_proposer";

/// Samples grasps on the requested part of the segmented object.
struct Proposer {
    gripper: GripperGeometry,
    params: GraspParams,
    base_frame: String,
    area: GraspArea,
}

impl CameraHandler for Proposer {
    type Service = ProposeGrasps;
    type Published = GraspCandidateArray;
    type Answer = GraspCandidateArray;
    type Error = AnswerError;

    fn warm_up(&mut self) -> anyhow::Result<()> {
        Ok(())
    }

    fn describe(&self) -> String {
        format!("{} samples a request", self.params.samples)
    }

    /// The frame the masks came from.
    fn frame_stamp(&self, req: &ProposeGraspsRequest) -> Option<Time> {
        Some(req.segmentation.header.stamp)
    }

    fn handle(
        &mut self,
        req: &ProposeGraspsRequest,
        f: &CameraFrame<'_>,
    ) -> Result<GraspCandidateArray, AnswerError> {
        answer(
            req,
            f.frame.depth,
            f.frame.info,
            &f.camera_in_base,
            &self.base_frame,
            &self.gripper,
            &self.params,
            self.area,
        )
    }

    fn published(grasps: &GraspCandidateArray) -> GraspCandidateArray {
        grasps.clone()
    }

    fn answered(grasps: GraspCandidateArray) -> ProposeGraspsResponse {
        ProposeGraspsResponse {
            grasps,
            success: true,
            message: String::new(),
        }
    }

    fn log_answer(req: &ProposeGraspsRequest, grasps: &GraspCandidateArray, ms: f64) {
        tracing::info!(
            object = %req.segmentation.object_id,
            grasps = grasps.grasps.len(),
            best = grasps.grasps.first().map_or(0.0, |g| g.score),
            ms,
            "grasps proposed"
        );
    }

    fn failure(req: &ProposeGraspsRequest) -> String {
        format!("no grasps for `{}`", req.segmentation.object_id)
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
        ..GraspParams::for_depth(cfg.depth_profile)
    };
    params
        .validate()
        .map_err(|e| anyhow::anyhow!("grasp parameters: {e}"))?;
    let node = CellNode::start(NODE_NAME, &args, sim_time)?;
    let spec = (cfg.camera).spec(
        "~/propose_grasps",
        "~/grasp_candidates",
        Streams::DepthOnly,
        cfg.depth_stamp_tolerance_s,
    );
    let proposer = Proposer {
        gripper,
        params,
        base_frame: cfg.camera.base_frame,
        area: cfg.grasp_area,
    };
    camera_service::serve(node, &robot, spec, proposer).await
}
