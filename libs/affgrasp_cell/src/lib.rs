//! What every node of the Aff-Grasp cell needs to be a ROS 2 node; the wire types are in
//! `affgrasp_wire`, what needs no DDS (task, vocabulary, camera, image, crops, robot) in
//! `affgrasp_core`.
//!
//! - [`ros_args`] and [`params`]: `--ros-args` (remaps, `--params-file`, `-p`) as ROS 2 tools pass them,
//!   and typed node configuration loaded from ROS parameter files.
//! - [`cell_node`]: node start-up (domain id, sim time, spinner, Ctrl-C) and topic/service creation with
//!   remapping and [`qos`] presets.
//! - [`camera_frames`] and [`camera_service`]: the one skeleton of the camera-fed services (frames
//!   with one stamp-matching policy, the first-frame gate, the reply); a node supplies a handler.
//! - [`camera_pose`]: the camera's pose, the URDF's or the calibrated one `camera_calibrator` publishes.
//! - [`startup`]: a camera-fed node's start-up (model warm-up, requests held until the first frames).
//! - [`perception`]: the client side of the perception services, as the task runner calls them.

pub mod camera_frames;
pub mod camera_pose;
pub mod camera_service;
pub mod cell_node;
pub mod params;
pub mod perception;
pub mod qos;
pub mod ros_args;
pub mod startup;

/// The ROS 2 client library the cell is built on, re-exported so nodes use the same version.
pub use ros2_client;
