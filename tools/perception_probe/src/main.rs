//! perception_probe: the task runner's perception chain without the arm. Parses a task string,
//! calls `/detector/detect_objects`, `/gat_segmenter/segment_affordances` and
//! `/grasp_proposer/propose_grasps` as the executor does, `repeat` times, and writes one JSON
//! document: per run the camera frame it worked on (its stamp), the detections and the target, the
//! chosen segmentation's object and score, the grasps, and the round trip of each stage. The replay determinism test and the latency benchmark read it.
//! Exits 0 when every run got grasps, 1 otherwise (the reason is logged and in the JSON).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use affgrasp_cell::cell_node::{run_main, CellNode};
use affgrasp_cell::params::{load_config, Validate};
use affgrasp_cell::perception::{ObjectChoice, PerceptionClients, PerceptionQuery};
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_core::task::{parse_task, Affordance, Task};
use affgrasp_core::vocabulary::library_class;
use anyhow::{bail, Context as _};
use serde::Deserialize;
use serde_json::json;

pub const NODE_NAME: &str = "perception_probe";

fn d_repeat() -> usize {
    1
}
fn d_wait() -> f64 {
    60.0
}
fn d_timeout() -> f64 {
    30.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Config {
    /// The task string, as on `/affgrasp/task` ("cut cake", "hand me the knife").
    task: String,
    /// Runs of the whole chain.
    #[serde(default = "d_repeat")]
    repeat: usize,
    /// Where the JSON goes; "" for standard output.
    #[serde(default)]
    output: String,
    /// The longest wait for the three services to appear and for the detector's first frame, s.
    #[serde(default = "d_wait")]
    wait_s: f64,
    /// The longest wait for one service's answer, s.
    #[serde(default = "d_timeout")]
    timeout_s: f64,
}

impl Validate for Config {
    fn validate(&self) -> Result<(), String> {
        if self.repeat == 0 {
            return Err("`repeat` must be at least 1".into());
        }
        if !(self.wait_s > 0.0 && self.timeout_s > 0.0) {
            return Err("`wait_s` and `timeout_s` must be positive".into());
        }
        Ok(())
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

async fn run(args: RosArgs) -> anyhow::Result<()> {
    let (cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn(NODE_NAME))?;
    let task = parse_task(&cfg.task).with_context(|| format!("task {:?}", cfg.task))?;
    // As the task runner asks: a handover's target is the person's hand, its object the tool.
    let (affordance, target, tool, handover) = match &task {
        Task::Use {
            affordance,
            target,
            tool,
            ..
        } => (*affordance, target.clone(), tool.clone(), false),
        Task::Handover { object } => {
            let affordance = library_class(object)
                .and_then(Affordance::of_tool)
                .with_context(|| format!("{task}: `{object}` is not a tool the cell knows"))?;
            (affordance, "hand".to_string(), Some(object.clone()), true)
        }
    };
    let mut node = CellNode::start(NODE_NAME, &args, sim_time)?;
    let clients = PerceptionClients::new(&mut node, Duration::from_secs_f64(cfg.timeout_s))?;
    // Poll the detector until it answers with a frame: the services can be up before discovery
    // has matched them, or before the camera's first frame has reached the detector.
    let deadline = Instant::now() + Duration::from_secs_f64(cfg.wait_s);
    loop {
        match clients
            .detector_ready(&target, Duration::from_secs(2))
            .await
        {
            Ok(()) => break,
            Err(e) if Instant::now() < deadline => {
                tracing::info!("the detector is not ready ({e}); asking again");
                tokio::time::sleep(Duration::from_millis(500)).await;
            }
            Err(e) => bail!("the detector was not ready within {} s: {e}", cfg.wait_s),
        }
    }
    tracing::info!("{task}: {} runs", cfg.repeat);

    let mut runs = Vec::with_capacity(cfg.repeat);
    let mut failures = 0;
    for i in 0..cfg.repeat {
        let t = Instant::now();
        let query = PerceptionQuery {
            target: &target,
            affordance,
            tool: tool.as_deref(),
            handover,
            choice: ObjectChoice::Gat,
        };
        let r = clients.perceive(query, |_| {}).await;
        let total = t.elapsed();
        runs.push(match r {
            Ok(p) => {
                tracing::info!(
                    "run {i}: {} chosen (score {:.3}), {} grasps, {:.1} ms",
                    p.chosen.object_id,
                    p.chosen.score,
                    p.grasps.grasps.len(),
                    ms(total)
                );
                json!({
                    "ok": true,
                    "frame": {"stamp": p.detections.header.stamp, "frame_id": p.detections.header.frame_id},
                    "target": p.target.id,
                    "detections": p.detections.detections.iter()
                        .map(|d| json!({"id": d.id, "label": d.label, "score": d.score, "box": d.r#box}))
                        .collect::<Vec<_>>(),
                    "chosen": {"object_id": p.chosen.object_id, "score": p.chosen.score},
                    "crops": p.crops,
                    "grasps": p.grasps.grasps,
                    "ms": {"detect": ms(p.times.detect), "segment": ms(p.times.segment),
                           "grasps": ms(p.times.grasps), "total": ms(total)},
                })
            }
            Err(e) => {
                tracing::error!("run {i}: {e}");
                failures += 1;
                json!({"ok": false, "stage": e.stage, "reason": e.reason})
            }
        });
    }
    let doc = json!({"task": cfg.task, "affordance": affordance.name(), "target": target,
                     "runs": runs});
    let text = serde_json::to_string_pretty(&doc)?;
    if cfg.output.is_empty() {
        println!("{text}");
    } else {
        let path = PathBuf::from(&cfg.output);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    if failures > 0 {
        bail!("{failures} of {} runs failed", cfg.repeat);
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    run_main(NODE_NAME, run)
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
