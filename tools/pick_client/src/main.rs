//! pick_client: the demos' driver. Publishes one goal, a task string on `/affgrasp/task` (`task`)
//! or a grasp pose on the executor's `pick_pose` (`position`), follows `/affgrasp/status` until it
//! is done or fails, and asks the sim bridge to save PNG frames before and after. Exits 0 when the
//! goal is done, 1 otherwise.

use std::time::Duration;

use affgrasp_cell::cell_node::{run_main, CellNode};
use affgrasp_cell::params::{load_config, Validate};
use affgrasp_cell::qos;
use affgrasp_cell::ros2_client::Publisher;
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_wire::standard::{
    DiagnosticStatus, Header, JointState, Pose, PoseStamped, Trigger, TriggerRequest,
};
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
fn d_task_topic() -> String {
    "/affgrasp/task".into()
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
    /// A task string ("cut cake"), published on `task_topic`; then `position` is not used.
    #[serde(default)]
    task: String,
    #[serde(default = "d_task_topic")]
    task_topic: String,
    /// Tool-centre point at the grasp, m (a pick goal, when `task` is empty).
    #[serde(default)]
    position: Option<[f64; 3]>,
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
        if self.task.is_empty() == self.position.is_none() {
            return Err(
                "give exactly one goal: `task` (a task string) or `position` (a pick)".into(),
            );
        }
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
        Ok(paths) => tracing::info!("frame {when} the goal: {paths}"),
        Err(e) => tracing::warn!("no frame {when} the goal: {e:#}"),
    }
}

/// The goal this client sends, ready to publish.
enum Goal {
    Task(Publisher<String>, String),
    Pick(Publisher<PoseStamped>, PoseStamped),
}

impl Goal {
    /// The `goal` value of the executor's statuses about it.
    fn word(&self) -> &'static str {
        match self {
            Goal::Task(..) => "task",
            Goal::Pick(..) => "pick",
        }
    }
}

async fn run(args: RosArgs) -> anyhow::Result<()> {
    let (cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn("pick_client"))?;
    let mut node = CellNode::start("pick_client", &args, sim_time)?;
    let status = node.subscription::<DiagnosticStatus>("/affgrasp/status", qos::reliable(50))?;
    let joints = node.subscription::<JointState>("/joint_states", qos::reliable(10))?;
    let goal = match cfg.position {
        _ if !cfg.task.is_empty() => Goal::Task(
            // transient local: matches both of the executor's task readers (it takes the task once)
            node.publisher::<String>(&cfg.task_topic, qos::transient_local(1))?,
            cfg.task.clone(),
        ),
        Some([x, y, z]) => {
            let [r, p, yaw] = cfg.rpy;
            let pose = Isometry3::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_euler_angles(r, p, yaw),
            );
            let msg = PoseStamped {
                header: Header {
                    stamp: Default::default(),
                    frame_id: cfg.frame_id.clone(),
                },
                pose: Pose::from_isometry(&pose),
            };
            Goal::Pick(
                node.publisher::<PoseStamped>(&cfg.goal_topic, qos::reliable(10))?,
                msg,
            )
        }
        None => unreachable!("validated: a task or a position"),
    };
    let word = goal.word();

    tracing::info!("waiting for /joint_states and for the executor to subscribe");
    tokio::time::timeout(Duration::from_secs(60), async {
        let js = joints.async_stream();
        tokio::pin!(js);
        js.next().await;
        match &goal {
            Goal::Task(p, _) => p.wait_for_subscription(&node.node).await,
            Goal::Pick(p, _) => p.wait_for_subscription(&node.node).await,
        }
    })
    .await
    .context("the sim or the executor did not come up within 60 s")?;

    save_frame(&mut node, &cfg.frame_service, "before").await;
    let statuses = status.async_stream();
    tokio::pin!(statuses);
    match &goal {
        Goal::Task(p, text) => {
            p.publish(text.clone())
                .map_err(|e| anyhow::anyhow!("cannot publish the task: {e:?}"))?;
            tracing::info!("sent task {text:?}");
        }
        Goal::Pick(p, msg) => {
            p.publish(msg.clone())
                .map_err(|e| anyhow::anyhow!("cannot publish the goal: {e:?}"))?;
            tracing::info!("sent pick at {:?} in {}", cfg.position, cfg.frame_id);
        }
    }

    let outcome = tokio::time::timeout(Duration::from_secs_f64(cfg.timeout_s), async {
        while let Some(Ok((s, _))) = statuses.next().await {
            if s.value("goal") != Some(word) {
                continue;
            }
            match (s.value("stage"), s.value("state")) {
                (Some("all stages"), Some("done")) => return Ok(()),
                (_, Some("failed" | "refused" | "stopped")) => return Err(s.message),
                _ => {}
            }
        }
        Err("the status topic closed".to_string())
    })
    .await;
    save_frame(&mut node, &cfg.frame_service, "after").await;
    match outcome {
        Ok(Ok(())) => {
            tracing::info!("{word} done");
            Ok(())
        }
        Ok(Err(why)) => bail!("{word} failed: {why}"),
        Err(_) => bail!("no result within {} s", cfg.timeout_s),
    }
}

fn main() -> std::process::ExitCode {
    run_main("pick_client", run)
}

#[cfg(test)]
mod tests {
    /// The README's parameter table names exactly the fields of `Config` (plus `use_sim_time`).
    #[test]
    fn readme_parameter_table_matches_config() {
        affgrasp_fixtures::readme::assert_readme_documents::<super::Config>(
            concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"),
            |_| {},
        );
    }
}
