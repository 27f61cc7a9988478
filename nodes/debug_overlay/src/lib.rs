//! debug_overlay: detections, affordance masks and grasps drawn over the RGB frame with OpenCV.
//! `draw` has no DDS in it; `node` is the ROS wiring and the `--once PATH` command line.

pub mod draw;
pub mod markers;
pub mod node;

pub use node::run;
