//! What the Aff-Grasp cell's nodes and its offline tools share, with no DDS in the dependency
//! tree (offline tools such as `training/egovideo_labels` depend on this crate alone).
//!
//! - [`task`]: task strings ("cut the cake", "hand me the scissors") parsed into a use of a tool.
//! - [`vocabulary`]: the object library's types by the words a task uses for them.
//! - [`camera`]: the pinhole camera model from sensor_msgs/CameraInfo.
//! - [`image`]: sensor_msgs/Image to and from plain buffers (depth, colour, masks).
//! - [`depth_filter`]: edge-preserving smoothing of a real camera's noisy depth (a median).
//! - [`rgbd_crop`]: pixel boxes and square RGB-D crops around them (the detector's and the
//!   segmenter's model inputs), mapped back to full-image pixels.
//! - [`height_map`]: the scene's height map in the base frame from one depth image, the collision
//!   model motions are checked against.
//! - [`robot`]: the URDF as the one description of the robot, with forward kinematics.
//! - [`onnx_runtime`]: where the ONNX Runtime shared library is, and the process's one ONNX
//!   Runtime environment.
//! - [`logging`]: one `tracing` set-up for every node and tool.

pub mod camera;
pub mod depth_filter;
pub mod height_map;
pub mod image;
pub mod logging;
pub mod onnx_runtime;
pub mod rgbd_crop;
pub mod robot;
pub mod task;
pub mod vocabulary;
