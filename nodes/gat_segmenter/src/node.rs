//! The segmenter's ROS wiring: a camera service ([`affgrasp_cell::camera_service`]) whose
//! handler segments the request's candidates in the frame their detections came from.
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `/camera/color/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/depth/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/color/camera_info` | sensor_msgs/CameraInfo | sensor data |
//! | out | `~/affordance_masks` | affgrasp_msgs/AffordanceSegmentation | reliable, transient local, depth 1 |
//! | service | `~/segment_affordances` | affgrasp_msgs/SegmentAffordances | services |

use affgrasp_cell::camera_frames::Streams;
use affgrasp_cell::camera_service::{self, CameraFrame, CameraHandler};
use affgrasp_cell::cell_node::CellNode;
use affgrasp_cell::params::load_config;
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_cell::startup;
use affgrasp_core::robot::RobotModel;
use affgrasp_wire::affgrasp::{
    AffordanceSegmentation, SegmentAffordances, SegmentAffordancesRequest,
    SegmentAffordancesResponse,
};
use affgrasp_wire::standard::Time;
use anyhow::Context as _;

use crate::config::Config;
use crate::model::{DepthMode, GatModel, GatOptions};
use crate::segment::{segment, SegmentError, Segmented};

pub const NODE_NAME: &str = "gat_segmenter";

/// Segments a request's candidates and chooses the one that best affords its verb.
struct Segmenter {
    model: GatModel,
    cfg: Config,
}

impl CameraHandler for Segmenter {
    type Service = SegmentAffordances;
    type Published = AffordanceSegmentation;
    type Answer = Segmented;
    type Error = SegmentError;

    fn warm_up(&mut self) -> anyhow::Result<()> {
        let model = &mut self.model;
        let n = self.cfg.warmup_crops;
        startup::warm_up(n, &format!("batches of 1 to {n} crops"), |n| {
            model.warm_up(n)
        })
        .context("warming the GAT model up")
    }

    fn describe(&self) -> String {
        let m = self.model.metadata();
        let depth = if self.cfg.use_depth {
            "depth injector on"
        } else {
            "RGB only"
        };
        let card = m.card.as_ref().map_or("no model card".into(), |c| {
            format!("learned from {}", c.learned_from)
        });
        format!(
            "{} ({depth}, classes {}; {card})",
            m.name,
            m.classes.join(", ")
        )
    }

    /// The frame the detections came from.
    fn frame_stamp(&self, req: &SegmentAffordancesRequest) -> Option<Time> {
        Some(req.detections.header.stamp)
    }

    fn handle(
        &mut self,
        req: &SegmentAffordancesRequest,
        f: &CameraFrame<'_>,
    ) -> Result<Segmented, SegmentError> {
        let color = f.frame.color.ok_or(SegmentError::NoColour)?;
        segment(
            req,
            color,
            f.frame.depth,
            f.frame.info,
            &f.camera_in_base,
            &mut self.model,
            &self.cfg.segment_params(),
        )
    }

    fn published(s: &Segmented) -> AffordanceSegmentation {
        s.chosen.clone()
    }

    fn answered(s: Segmented) -> SegmentAffordancesResponse {
        SegmentAffordancesResponse {
            chosen: s.chosen,
            scores: s.scores,
            success: true,
            message: String::new(),
        }
    }

    fn log_answer(req: &SegmentAffordancesRequest, s: &Segmented, ms: f64) {
        tracing::info!(
            affordance = %req.affordance,
            chosen = %s.chosen.object_id,
            score = s.chosen.score,
            scores = ?s.scores,
            ms,
            "segmented"
        );
    }

    fn failure(req: &SegmentAffordancesRequest) -> String {
        format!("segmentation for `{}` failed", req.affordance)
    }
}

pub async fn run(args: RosArgs) -> anyhow::Result<()> {
    let (cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn(NODE_NAME))?;
    let robot = RobotModel::from_file(&cfg.urdf_path).context("loading the robot description")?;
    let opts = GatOptions {
        threads: cfg.threads,
        spinning: cfg.spin_wait,
        depth: if cfg.use_depth {
            DepthMode::WithDepth
        } else {
            DepthMode::NoDepth
        },
        precision: cfg.precision,
        runtime_library: None,
    };
    let model = GatModel::load(&cfg.model_dir, &opts)
        .with_context(|| format!("loading the GAT model from {}", cfg.model_dir.display()))?;
    tracing::info!(
        file = %model.model_path().display(),
        precision = %model.precision(),
        depth = ?model.depth_mode(),
        "GAT model loaded"
    );
    let node = CellNode::start(NODE_NAME, &args, sim_time)?;
    // the detections' frame, else the nearest complete one kept: the scene is still while the
    // cell perceives, and a lost image must not fail the task
    let spec = (cfg.camera).spec(
        "~/segment_affordances",
        "~/affordance_masks",
        Streams::ColorAndDepth,
        f64::INFINITY,
    );
    camera_service::serve(node, &robot, spec, Segmenter { model, cfg }).await
}
