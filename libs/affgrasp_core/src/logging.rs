//! One logging set-up for every node: `tracing` to stderr, filtered by `RUST_LOG`
//! (default [`DEFAULT_FILTER`]). Each line carries the node name, so a
//! node's output reads the same alone and under the launcher.

use tracing_subscriber::EnvFilter;

/// Used when `RUST_LOG` is unset. RustDDS warns about every UDP datagram over 2 kB
/// (`udp_sender`) and logs an error for each reader and writer it removes while the node shuts
/// down (`dds::pubsub`, "Cannot remove ... Disconnected"): both are harmless noise here.
pub const DEFAULT_FILTER: &str =
    "info,rustdds=warn,ros2_client=warn,rustdds::network::udp_sender=error,rustdds::dds::pubsub=off";

/// Lines RustDDS logs at error level for its own harmless conditions, dropped (each entry: words
/// the line has, all of them):
/// - ros2-client's spinner reads `/clock` as builtin_interfaces/Time, which no simulator
///   publishes; the nodes read it as rosgraph_msgs/Clock
///   (`affgrasp_cell::cell_node::CellNode::clock_now`), and RustDDS's discovery reports an
///   "inconsistent topic" for every other node that announces both;
/// - a participant's update that RustDDS's event loop handles after that participant left its
///   discovery database (a race while nodes join the graph).
const KNOWN_NOISE: &[&[&str]] = &[
    &[
        "Inconsistent topic update",
        "rosgraph_msgs::msg::dds_::Clock_",
        "builtin_interfaces::msg::dds_::Time_",
    ],
    &["Participant was updated, but DB does not have it"],
];

/// Whether a formatted log line is one of [`KNOWN_NOISE`].
pub fn is_known_noise(line: &str) -> bool {
    KNOWN_NOISE
        .iter()
        .any(|words| words.iter().all(|w| line.contains(w)))
}

/// Standard error without the [`KNOWN_NOISE`] lines (tracing formats each event whole, then
/// writes it in one call).
struct QuietStderr;

impl std::io::Write for QuietStderr {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if is_known_noise(&String::from_utf8_lossy(buf)) {
            return Ok(buf.len());
        }
        std::io::stderr().write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

/// Call once, first thing in `main`.
pub fn init(node_name: &str) {
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_FILTER));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(|| QuietStderr)
        .with_target(false)
        .with_ansi(false)
        .try_init();
    tracing::info!(node = node_name, pid = std::process::id(), "starting");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_known_noise_is_dropped() {
        assert!(is_known_noise(
            "ERROR Inconsistent topic update from GUID {01}: type was: \"rosgraph_msgs::msg::dds_::Clock_\" new type: \"builtin_interfaces::msg::dds_::Time_\""
        ));
        assert!(is_known_noise(
            "ERROR Participant was updated, but DB does not have it. Strange."
        ));
        // the same report for another topic's types is kept
        assert!(!is_known_noise(
            "ERROR Inconsistent topic update from GUID {01}: type was: \"std_msgs::msg::dds_::String_\" new type: \"builtin_interfaces::msg::dds_::Time_\""
        ));
        assert!(!is_known_noise("ERROR task: detect: failed: no answer"));
    }
}
