//! The detector's ROS wiring: a camera service ([`affgrasp_cell::camera_service`]) whose
//! handler detects the objects of the newest RGB-D frame.
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `/camera/color/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/depth/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/color/camera_info` | sensor_msgs/CameraInfo | sensor data |
//! | out | `~/detections` | affgrasp_msgs/ObjectDetectionArray | reliable, transient local, depth 1 |
//! | service | `~/detect_objects` | affgrasp_msgs/DetectObjects | services |

use affgrasp_cell::camera_frames::Streams;
use affgrasp_cell::camera_service::{self, CameraFrame, CameraHandler};
use affgrasp_cell::cell_node::CellNode;
use affgrasp_cell::params::load_config;
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_cell::startup;
use affgrasp_core::robot::RobotModel;
use affgrasp_wire::affgrasp::{
    DetectObjects, DetectObjectsRequest, DetectObjectsResponse, ObjectDetectionArray,
};
use affgrasp_wire::standard::Time;
use anyhow::Context as _;
use nalgebra::Point3;

use crate::config::Config;
use crate::detect::{detect, DetectError};
use crate::proposals::{Aabb, ProposalParams};
use crate::recognizer::Recognizer;

pub const NODE_NAME: &str = "detector";

/// Detects the objects of a frame, and the request's target among them.
struct Detector {
    recognizer: Recognizer,
    params: ProposalParams,
    warmup_crops: usize,
}

impl CameraHandler for Detector {
    type Service = DetectObjects;
    type Published = ObjectDetectionArray;
    type Answer = ObjectDetectionArray;
    type Error = DetectError;

    fn warm_up(&mut self) -> anyhow::Result<()> {
        let recognizer = &mut self.recognizer;
        let what = recognizer.warm_up_scope(self.warmup_crops);
        startup::warm_up(self.warmup_crops, &what, |n| recognizer.warm_up(n))
            .context("warming the recognizer up")
    }

    fn describe(&self) -> String {
        self.recognizer.describe()
    }

    /// Detection answers from the newest frame.
    fn frame_stamp(&self, _req: &DetectObjectsRequest) -> Option<Time> {
        None
    }

    fn handle(
        &mut self,
        req: &DetectObjectsRequest,
        f: &CameraFrame<'_>,
    ) -> Result<ObjectDetectionArray, DetectError> {
        let color = f.frame.color.ok_or(DetectError::NoColour)?;
        detect(
            color,
            f.frame.depth,
            f.frame.info,
            &f.camera_in_base,
            &self.params,
            &mut self.recognizer,
            &req.target,
        )
    }

    fn published(answer: &ObjectDetectionArray) -> ObjectDetectionArray {
        answer.clone()
    }

    fn answered(detections: ObjectDetectionArray) -> DetectObjectsResponse {
        DetectObjectsResponse {
            detections,
            success: true,
            message: String::new(),
        }
    }

    fn log_answer(req: &DetectObjectsRequest, d: &ObjectDetectionArray, ms: f64) {
        tracing::info!(
            target = %req.target,
            objects = d.detections.len(),
            target_id = %d.target_id,
            ms,
            "detected"
        );
    }

    fn failure(req: &DetectObjectsRequest) -> String {
        format!("detection for `{}` failed", req.target)
    }
}

pub async fn run(args: RosArgs) -> anyhow::Result<()> {
    let (cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn(NODE_NAME))?;
    let robot = RobotModel::from_file(&cfg.urdf_path).context("loading the robot description")?;
    let recognizer = Recognizer::load(cfg.recognizer, &cfg.model_dir, cfg.threads, cfg.precision)
        .with_context(|| {
        format!(
            "loading the recognizer ({:?}) from {}",
            cfg.recognizer,
            cfg.model_dir.display()
        )
    })?;
    let params = ProposalParams {
        max_height: cfg.max_object_height,
        workspace: Some(Aabb {
            min: Point3::from(cfg.workspace_min),
            max: Point3::from(cfg.workspace_max),
        }),
        ..ProposalParams::for_depth(cfg.depth_profile)
    };
    params
        .validate()
        .map_err(|e| anyhow::anyhow!("proposal parameters: {e}"))?;
    let node = CellNode::start(NODE_NAME, &args, sim_time)?;
    // no stamp is asked for (the newest complete frame): no tolerance
    let spec = (cfg.camera).spec(
        "~/detect_objects",
        "~/detections",
        Streams::ColorAndDepth,
        0.0,
    );
    let detector = Detector {
        recognizer,
        params,
        warmup_crops: cfg.warmup_crops,
    };
    camera_service::serve(node, &robot, spec, detector).await
}
