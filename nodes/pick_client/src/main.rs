//! pick_client: the demo's driver. Publishes one grasp pose on the executor's `pick_pose`,
//! follows `/affgrasp/status` until the pick is done or fails, and asks the sim bridge to save
//! PNG frames before and after. Exits 0 on a successful pick, 1 otherwise.

use std::time::Duration;

use affgrasp_cell::cell_node::{run_main, CellNode};
use affgrasp_cell::msgs::standard::{
    DiagnosticStatus, Header, JointState, Pose, PoseStamped, Trigger, TriggerRequest,
};
use affgrasp_cell::params::{load_config, Validate};
use affgrasp_cell::qos;
use affgrasp_cell::ros_args::RosArgs;
use anyhow::{bail, Context as _};
use futures::StreamExt;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::Deserialize;

fn d_frame() -> String {
    "base_link".into()
}
fn d_rpy() -> [f64; 3] {
    [std::f64::consts::PI, 0.0, 0.0]
}
fn d_goal() -> String {
    "/primitive_executor/pick_pose".into()
}
fn d_frames() -> String {
    "/sim_bridge/save_frame".into()
}
fn d_timeout() -> f64 {
    120.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Config {
    /// Frame of the grasp pose.
    #[serde(default = "d_frame")]
    frame_id: String,
    /// Tool-centre point at the grasp, m.
    position: [f64; 3],
    /// Its orientation as roll, pitch, yaw (rad); the default points the approach axis down.
    #[serde(default = "d_rpy")]
    rpy: [f64; 3],
    #[serde(default = "d_goal")]
    goal_topic: String,
    /// The sim bridge's save-frame service; "" to save no frames.
    #[serde(default = "d_frames")]
    frame_service: String,
    /// Give up after this long, s.
    #[serde(default = "d_timeout")]
    timeout_s: f64,
}

impl Validate for Config {
    fn validate(&self) -> Result<(), String> {
        if !(self.timeout_s > 0.0) {
            return Err("`timeout_s` must be positive".into());
        }
        Ok(())
    }
}

async fn save_frame(node: &mut CellNode, service: &str, when: &str) {
    if service.is_empty() {
        return;
    }
    let result = async {
        let client = node.client::<Trigger>(service)?;
        tokio::time::timeout(Duration::from_secs(10), client.wait_for_service(&node.node))
            .await
            .context("no save-frame service")?;
        let r = tokio::time::timeout(
            Duration::from_secs(10),
            client.async_call_service(TriggerRequest::default()),
        )
        .await
        .context("save-frame call timed out")?
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        anyhow::Ok(r.message)
    }
    .await;
    match result {
        Ok(paths) => tracing::info!("frame {when} the pick: {paths}"),
        Err(e) => tracing::warn!("no frame {when} the pick: {e:#}"),
    }
}

async fn run(args: RosArgs) -> anyhow::Result<()> {
    let (cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn("pick_client"))?;
    let mut node = CellNode::start("pick_client", &args, sim_time)?;
    let status = node.subscription::<DiagnosticStatus>("/affgrasp/status", qos::reliable(50))?;
    let joints = node.subscription::<JointState>("/joint_states", qos::reliable(10))?;
    let goal = node.publisher::<PoseStamped>(&cfg.goal_topic, qos::reliable(10))?;

    tracing::info!(
        "waiting for /joint_states and for the executor to subscribe to {}",
        cfg.goal_topic
    );
    tokio::time::timeout(Duration::from_secs(60), async {
        let js = joints.async_stream();
        tokio::pin!(js);
        js.next().await;
        goal.wait_for_subscription(&node.node).await;
    })
    .await
    .context("the sim or the executor did not come up within 60 s")?;

    save_frame(&mut node, &cfg.frame_service, "before").await;
    let [r, p, y] = cfg.rpy;
    let pose = Isometry3::from_parts(
        Translation3::new(cfg.position[0], cfg.position[1], cfg.position[2]),
        UnitQuaternion::from_euler_angles(r, p, y),
    );
    let statuses = status.async_stream();
    tokio::pin!(statuses);
    goal.publish(PoseStamped {
        header: Header {
            stamp: Default::default(),
            frame_id: cfg.frame_id.clone(),
        },
        pose: Pose::from_isometry(&pose),
    })
    .map_err(|e| anyhow::anyhow!("cannot publish the goal: {e:?}"))?;
    tracing::info!("sent pick at {:?} in {}", cfg.position, cfg.frame_id);

    let outcome = tokio::time::timeout(Duration::from_secs_f64(cfg.timeout_s), async {
        while let Some(Ok((s, _))) = statuses.next().await {
            if s.value("goal") != Some("pick") {
                continue;
            }
            match (s.value("stage"), s.value("state")) {
                (Some("all stages"), Some("done")) => return Ok(()),
                (_, Some("failed" | "refused")) => return Err(s.message),
                _ => {}
            }
        }
        Err("the status topic closed".to_string())
    })
    .await;
    save_frame(&mut node, &cfg.frame_service, "after").await;
    match outcome {
        Ok(Ok(())) => {
            tracing::info!("pick done");
            Ok(())
        }
        Ok(Err(why)) => bail!("pick failed: {why}"),
        Err(_) => bail!("no result within {} s", cfg.timeout_s),
    }
}

fn main() -> std::process::ExitCode {
    run_main("pick_client", run)
}
