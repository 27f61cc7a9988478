//! One logging set-up for every node: `tracing` to stderr, filtered by `RUST_LOG`
//! (default [`DEFAULT_FILTER`]). Each line carries the node name, so a
//! node's output reads the same alone and under the launcher.

use tracing_subscriber::EnvFilter;

/// Used when `RUST_LOG` is unset. RustDDS warns about every UDP datagram over 2 kB
/// (`udp_sender`) and logs an error for each reader and writer it removes while the node shuts
/// down (`dds::pubsub`, "Cannot remove ... Disconnected"): both are harmless noise here.
/// ros2-client's spinner reads `/clock` as builtin_interfaces/Time, which no simulator publishes;
/// the nodes read it as rosgraph_msgs/Clock ([`crate::cell_node::CellNode::clock_now`]), and
/// RustDDS's discovery logs an error ("Inconsistent topic update") for every other node that
/// announces both: `discovery::discovery_db` is off.
pub const DEFAULT_FILTER: &str =
    "info,rustdds=warn,ros2_client=warn,rustdds::network::udp_sender=error,\
     rustdds::dds::pubsub=off,rustdds::discovery::discovery_db=off";

/// Call once, first thing in `main`.
pub fn init(node_name: &str) {
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_FILTER));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_ansi(false)
        .try_init();
    tracing::info!(node = node_name, pid = std::process::id(), "starting");
}
