//! grasp_proposer: 6-DoF parallel-jaw grasps from the depth image inside an object's graspable
//! (or, for a handover, functional) part. `antipodal` and `grasp` hold the algorithm, `answer`
//! turns a request and a depth frame into a response without DDS, `node` is the ROS wiring.

pub mod answer;
pub mod antipodal;
pub mod config;
pub mod grasp;
pub mod node;

pub use node::run;
