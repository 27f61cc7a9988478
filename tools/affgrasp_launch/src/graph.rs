//! Watching the ROS graph for the launched nodes. Every ROS 2 participant (ros2-client and rclpy
//! alike) announces its nodes on the DDS topic `ros_discovery_info`, transient-local, keep last 1.
//! The launcher reads that topic with a reader of its own (transient local, a deep history), so
//! an announcement made before the launcher matched its writer is still delivered, and a burst of
//! announcements from many participants is not overwritten. (ros2-client's own discovery
//! events come through a small channel that drops when full, and its discovery reader is
//! volatile with depth 1: under load the launcher missed nodes that way.)

use affgrasp_cell::cell_node::new_context;
use affgrasp_cell::ros2_client::builtin_topics::ros_discovery;
use affgrasp_cell::ros2_client::entities_info::ParticipantEntitiesInfo;
use affgrasp_cell::ros2_client::Context;
use futures::StreamExt;
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{CDRDeserializerAdapter, QosPolicyBuilder, TopicKind};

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
    F: Fn(String) -> bool + Send + 'static,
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
    let reader = subscriber
        .create_simple_datareader_no_key::<ParticipantEntitiesInfo, CDRDeserializerAdapter<ParticipantEntitiesInfo>>(
            &topic,
            Some(qos),
        )
        .map_err(|e| format!("cannot read {}: {e:?}", ros_discovery::TOPIC_NAME))?;
    let reader_task = tokio::spawn(async move {
        let stream = reader.as_async_stream();
        tokio::pin!(stream);
        while let Some(change) = stream.next().await {
            match change {
                Ok(c) => {
                    for n in c.into_value().nodes() {
                        if !send(n.fully_qualified_name()) {
                            return;
                        }
                    }
                }
                Err(e) => tracing::debug!("discovery sample dropped: {e:?}"),
            }
        }
    });
    Ok(GraphWatch {
        reader_task,
        _context: context,
    })
}
