//! detector: class-agnostic object proposals from depth (`proposals`), target
//! recognition by name (`recognition`), one request answered from one RGB-D frame with no DDS
//! (`detect`), and the ROS wiring (`node`).

pub mod config;
pub mod detect;
pub mod node;
pub mod proposals;
pub mod recognition;
pub mod recognizer;

pub use node::run;
