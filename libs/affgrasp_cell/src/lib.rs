//! What every node of the Aff-Grasp cell needs once.
//!
//! - [`msgs`]: the Rust types that go on the wire, standard ROS 2 messages and the project's own
//!   `affgrasp_msgs` (checked field for field against the `.msg`/`.srv` files by a test).
//! - [`ros_args`] and [`params`]: `--ros-args` (remaps, `--params-file`, `-p`) as ROS 2 tools pass them,
//!   and typed node configuration loaded from ROS parameter files.
//! - [`cell_node`]: node start-up (domain id, sim time, spinner, Ctrl-C) and topic/service creation with
//!   remapping and [`qos`] presets.
//! - [`robot`]: the URDF as the one description of the robot, with forward kinematics.
//! - [`camera`]: the pinhole camera model from sensor_msgs/CameraInfo.
//! - [`camera_frames`] and [`camera_service`]: the one skeleton of the camera-fed services (frames
//!   with one stamp-matching policy, the first-frame gate, the reply); a node supplies a handler.
//! - [`rgbd_crop`]: pixel boxes and square RGB-D crops around them (the detector's and the
//!   segmenter's model inputs), mapped back to full-image pixels.
//! - [`logging`]: one `tracing` set-up for every node.
//! - [`onnx_runtime`]: where the ONNX Runtime shared library is.
//! - [`perception`]: the client side of the perception services, as the task runner calls them.
//! - [`vocabulary`]: the object library's types by the words a task uses for them.
//! - [`startup`]: a camera-fed node's start-up (model warm-up, requests held until the first frames).

pub mod camera;
pub mod camera_frames;
pub mod camera_service;
pub mod cell_node;
pub mod height_map;
pub mod image;
pub mod msgs;
pub mod params;
pub mod perception;
pub mod qos;
pub mod rgbd_crop;
pub mod robot;
pub mod ros_args;
pub mod startup;

/// The modules that need no DDS live in `affgrasp_core` (offline tools depend on it alone);
/// they are re-exported here, so `affgrasp_cell::task::...` and the like keep working.
pub use affgrasp_core::{logging, onnx_runtime, task, vocabulary};

/// The ROS 2 client library the cell is built on, re-exported so nodes use the same version.
pub use ros2_client;
