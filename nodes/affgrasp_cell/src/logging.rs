//! One logging set-up for every node: `tracing` to stderr, filtered by `RUST_LOG`
//! (default `info`, RustDDS and ros2-client at `warn`). Each line carries the node name, so a
//! node's output reads the same alone and under the launcher.

use tracing_subscriber::EnvFilter;

/// Call once, first thing in `main`.
pub fn init(node_name: &str) {
    let filter = EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| EnvFilter::new("info,rustdds=warn,ros2_client=warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_ansi(false)
        .try_init();
    tracing::info!(node = node_name, pid = std::process::id(), "starting");
}
