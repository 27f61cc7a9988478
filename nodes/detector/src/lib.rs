pub mod crops;
pub mod proposals;

use affgrasp_cell::cell_node::{shutdown_signal, CellNode};
use affgrasp_cell::msgs::affgrasp::ObjectDetectionArray;
use affgrasp_cell::msgs::standard::{CameraInfo, Image};
use affgrasp_cell::params::{load_config, Validate};
use affgrasp_cell::qos;
use affgrasp_cell::ros_args::RosArgs;
use futures::StreamExt;
use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {}

impl Validate for Config {
    fn validate(&self) -> Result<(), String> {
        Ok(())
    }
}

pub async fn run(args: RosArgs) -> anyhow::Result<()> {
    let (_cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn("detector"))?;
    let mut node = CellNode::start("detector", &args, sim_time)?;
    let color = node.subscription::<Image>("/camera/color/image_raw", qos::sensor_data())?;
    let _depth = node.subscription::<Image>("/camera/depth/image_raw", qos::sensor_data())?;
    let _info = node.subscription::<CameraInfo>("/camera/color/camera_info", qos::sensor_data())?;
    let _task = node.subscription::<String>("/affgrasp/task", qos::latched())?;
    let _detections = node.publisher::<ObjectDetectionArray>("~/detections", qos::reliable(5))?;
    tracing::info!(
        "joined the graph as {}; detection is not implemented yet",
        node.fully_qualified_name()
    );
    let frames = color.async_stream();
    tokio::pin!(frames);
    let stop = shutdown_signal();
    tokio::pin!(stop);
    let mut count = 0u64;
    loop {
        tokio::select! {
            _ = &mut stop => return Ok(()),
            f = frames.next() => match f {
                Some(Ok((img, _))) => {
                    count += 1;
                    if count % 30 == 1 {
                        tracing::debug!(width = img.width, height = img.height, count, "colour frame");
                    }
                }
                Some(Err(e)) => tracing::warn!("colour frame dropped: {e:?}"),
                None => return Ok(()),
            }
        }
    }
}
