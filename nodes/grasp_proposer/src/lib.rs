pub mod antipodal;
pub mod grasp;

use affgrasp_cell::cell_node::{shutdown_signal, CellNode};
use affgrasp_cell::msgs::affgrasp::{
    AffordanceSegmentation, GraspCandidateArray, ProposeGrasps, ProposeGraspsResponse,
};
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
    let (_cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn("grasp_proposer"))?;
    let mut node = CellNode::start("grasp_proposer", &args, sim_time)?;
    let _masks = node.subscription::<AffordanceSegmentation>(
        "/gat_segmenter/affordance_masks",
        qos::reliable(5),
    )?;
    let _depth = node.subscription::<Image>("/camera/depth/image_raw", qos::sensor_data())?;
    let _grasps = node.publisher::<GraspCandidateArray>("~/grasp_candidates", qos::reliable(5))?;
    let server = node.server::<ProposeGrasps>("~/propose_grasps")?;
    tracing::info!(
        "joined the graph as {}; grasp proposal is not implemented yet",
        node.fully_qualified_name()
    );
    let requests = server.receive_request_stream();
    tokio::pin!(requests);
    let stop = shutdown_signal();
    tokio::pin!(stop);
    loop {
        tokio::select! {
            _ = &mut stop => return Ok(()),
            r = requests.next() => match r {
                Some(Ok((id, req))) => {
                    let resp = ProposeGraspsResponse {
                        success: false,
                        message: format!("no grasps for `{}`: grasp proposal is not implemented yet", req.segmentation.object_id),
                        ..Default::default()
                    };
                    if let Err(e) = server.async_send_response(id, resp).await {
                        tracing::warn!("response not sent: {e:?}");
                    }
                }
                Some(Err(e)) => tracing::warn!("request dropped: {e:?}"),
                None => return Ok(()),
            }
        }
    }
}
