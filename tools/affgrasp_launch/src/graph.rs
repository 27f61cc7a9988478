//! Watching the ROS graph for the launched nodes. Every ROS 2 participant (ros2-client and rclpy
//! alike) announces its nodes on the DDS topic `ros_discovery_info`, transient-local, keep last 1.
//! The launcher reads that topic with a reader of its own (transient local, a deep history), so
//! an announcement made before the launcher matched its writer is still delivered, and a burst of
//! announcements from many participants is not overwritten. (ros2-client's own discovery
//! events come through a small channel that drops when full, and its discovery reader is
//! volatile with depth 1: under load the launcher missed nodes that way.)
//!
//! Once in ~80 launches on a loaded 2-core CI machine the reader still never delivered one node's
//! last announcement (the node ran and served the whole time). So while the watch lives, that is
//! while some node is still missing, a reader that has heard nothing for [`QUIET`] is replaced by
//! a new one: every writer matches it afresh and sends its participant's latest announcement.

use affgrasp_cell::cell_node::new_context;
use affgrasp_cell::ros2_client::builtin_topics::ros_discovery;
use affgrasp_cell::ros2_client::entities_info::ParticipantEntitiesInfo;
use affgrasp_cell::ros2_client::Context;
use futures::StreamExt;
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{
    CDRDeserializerAdapter, QosPolicies, QosPolicyBuilder, Subscriber, Topic, TopicKind,
};
use std::time::Duration;

/// How long a reader may hear no announcement before it is replaced.
pub const QUIET: Duration = Duration::from_secs(5);

/// Keeps the watcher's participant alive; dropping it leaves the graph (the reader's task is
/// stopped first, so that nothing holds the participant).
pub struct GraphWatch {
    reader_task: tokio::task::JoinHandle<()>,
    _context: Context,
}

impl Drop for GraphWatch {
    fn drop(&mut self) {
        self.reader_task.abort();
    }
}

/// Starts watching on the current tokio runtime; `send` gets each announced node's fully
/// qualified name (repeatedly: each announcement lists every node of its participant).
pub fn watch<F>(send: F) -> Result<GraphWatch, String>
where
    F: Fn(String) -> bool + Send + Sync + 'static,
{
    let context = new_context().map_err(|e| format!("cannot watch the ROS graph: {e}"))?;
    let dp = context.domain_participant();
    let qos = QosPolicyBuilder::new()
        .durability(Durability::TransientLocal)
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::ZERO,
        })
        .history(History::KeepLast { depth: 256 })
        .build();
    let topic = dp
        .create_topic(
            ros_discovery::TOPIC_NAME.to_string(),
            ros_discovery::TYPE_NAME.to_string(),
            &qos,
            TopicKind::NoKey,
        )
        .map_err(|e| format!("cannot create the discovery topic: {e:?}"))?;
    let subscriber = dp
        .create_subscriber(&qos)
        .map_err(|e| format!("cannot create the discovery subscriber: {e:?}"))?;
    let mut reader = make_reader(&subscriber, &topic, &qos)?;
    let reader_task = tokio::spawn(async move {
        while read_until_quiet(&reader, &send).await {
            tracing::debug!(
                "no node announcement for {} s: reading {} with a new reader",
                QUIET.as_secs(),
                ros_discovery::TOPIC_NAME
            );
            reader = match make_reader(&subscriber, &topic, &qos) {
                Ok(r) => r,
                Err(e) => {
                    tracing::error!("{e}");
                    return;
                }
            };
        }
    });
    Ok(GraphWatch {
        reader_task,
        _context: context,
    })
}

type DiscoveryReader = rustdds::no_key::SimpleDataReader<
    ParticipantEntitiesInfo,
    CDRDeserializerAdapter<ParticipantEntitiesInfo>,
>;

fn make_reader(
    subscriber: &Subscriber,
    topic: &Topic,
    qos: &QosPolicies,
) -> Result<DiscoveryReader, String> {
    subscriber
        .create_simple_datareader_no_key::<ParticipantEntitiesInfo, CDRDeserializerAdapter<ParticipantEntitiesInfo>>(
            topic,
            Some(qos.clone()),
        )
        .map_err(|e| format!("cannot read {}: {e:?}", ros_discovery::TOPIC_NAME))
}

/// Reads announcements until the reader hears nothing for [`QUIET`] (true) or `send` says that
/// no one listens any more (false).
async fn read_until_quiet<F>(reader: &DiscoveryReader, send: &F) -> bool
where
    F: Fn(String) -> bool,
{
    let stream = reader.as_async_stream();
    tokio::pin!(stream);
    loop {
        match tokio::time::timeout(QUIET, stream.next()).await {
            Err(_) => return true,
            Ok(None) => return false,
            Ok(Some(Ok(c))) => {
                for n in c.into_value().nodes() {
                    if !send(n.fully_qualified_name()) {
                        return false;
                    }
                }
            }
            Ok(Some(Err(e))) => tracing::debug!("discovery sample dropped: {e:?}"),
        }
    }
}
