use affgrasp_cell::cell_node::{shutdown_signal, CellNode};
use affgrasp_cell::msgs::affgrasp::{AffordanceSegmentation, ObjectDetectionArray};
use affgrasp_cell::msgs::standard::Image;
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
    let (_cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn("gat_segmenter"))?;
    let mut node = CellNode::start("gat_segmenter", &args, sim_time)?;
    let detections =
        node.subscription::<ObjectDetectionArray>("/detector/detections", qos::reliable(5))?;
    let _color = node.subscription::<Image>("/camera/color/image_raw", qos::sensor_data())?;
    let _depth = node.subscription::<Image>("/camera/depth/image_raw", qos::sensor_data())?;
    let _masks =
        node.publisher::<AffordanceSegmentation>("~/affordance_masks", qos::reliable(5))?;
    tracing::info!(
        "joined the graph as {}; segmentation is not implemented yet",
        node.fully_qualified_name()
    );
    let stream = detections.async_stream();
    tokio::pin!(stream);
    let stop = shutdown_signal();
    tokio::pin!(stop);
    loop {
        tokio::select! {
            _ = &mut stop => return Ok(()),
            d = stream.next() => match d {
                Some(Ok((msg, _))) => tracing::debug!(objects = msg.detections.len(), "detections"),
                Some(Err(e)) => tracing::warn!("detections dropped: {e:?}"),
                None => return Ok(()),
            }
        }
    }
}
