//! Watching the ROS graph for the launched nodes: a ros2-client node of the launcher's own
//! reports the name of every node that another participant announces on `ros_discovery_info`
//! (ros2-client and rclpy nodes both publish it).

use affgrasp_cell::cell_node::new_context;
use ros2_client::{Context, Node, NodeEvent, NodeName, NodeOptions};

/// The launcher's node name in the graph.
pub const NODE_NAME: &str = "affgrasp_launch";

/// Keeps the watcher's participant alive; dropping it leaves the graph.
pub struct GraphWatch {
    _node: Node,
    _context: Context,
}

/// Starts watching on the current tokio runtime; `send` gets each announced node's fully
/// qualified name (repeatedly: each announcement lists every node of its participant).
pub fn watch<F>(send: F) -> Result<GraphWatch, String>
where
    F: Fn(String) -> bool + Send + 'static,
{
    let context = new_context().map_err(|e| format!("cannot watch the ROS graph: {e}"))?;
    let name = NodeName::new("/", NODE_NAME).map_err(|e| format!("node name: {e}"))?;
    let mut node = context
        .new_node(name, NodeOptions::new().enable_rosout(false))
        .map_err(|e| format!("cannot create the launcher's graph node: {e:?}"))?;
    let spinner = node
        .spinner()
        .map_err(|e| format!("cannot start the graph node's spinner: {e:?}"))?;
    tokio::spawn(async move {
        if let Err(e) = spinner.spin().await {
            tracing::warn!("graph watcher stopped: {e:?}");
        }
    });
    let events = node
        .status_receiver()
        .ok_or("the graph node has no spinner, so no discovery events")?;
    tokio::spawn(async move {
        // The channel behind `events` is small and drops when full: forward at once.
        while let Ok(event) = events.recv().await {
            if let NodeEvent::ParticipantEntities(info) = event {
                for n in info.nodes() {
                    if !send(n.fully_qualified_name()) {
                        return;
                    }
                }
            }
        }
    });
    Ok(GraphWatch {
        _node: node,
        _context: context,
    })
}
