//! The launcher of the Aff-Grasp cell.
//!
//! `affgrasp_launch [--check] [--print] FILE.yaml [NAME:=VALUE ...]` runs the nodes of a launch
//! file ([`launch_file`]), prefixes their output with `[<name>] `, waits until each
//! has joined the ROS graph, and stops them all together.
//!
//! The decisions are plain functions ([`cli`], [`commands`], [`supervise`]); the processes
//! ([`launch`]) and DDS ([`graph`]) are thin wiring around them.
//!
//! Exit codes: 0 clean stop (Ctrl-C/SIGTERM, a `shutdown_on_exit` node exiting with 0, or every
//! node gone); 1 bad command line, launch file or program; 2 a node did not join the graph within
//! `startup_timeout_s`; 3 a required node exited (or a `shutdown_on_exit` node failed).

pub mod cli;
pub mod commands;
pub mod graph;
pub mod launch;
pub mod launch_file;
pub mod logging;
pub mod supervise;

/// Exit codes of the launcher.
pub mod exit_code {
    pub const OK: u8 = 0;
    pub const CONFIG: u8 = 1;
    pub const STARTUP_TIMEOUT: u8 = 2;
    pub const NODE_FAILED: u8 = 3;
}
