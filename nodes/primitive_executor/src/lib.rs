//! primitive_executor: turns grasp poses into motions of the URDF arm and runs them in stages.
//! The algorithm (IK, trajectories, limit checks, stage planning) has no DDS in it; `node`
//! holds the ROS wiring.

pub mod config;
pub mod kinematics;
pub mod node;
pub mod primitives;
pub mod stages;
pub mod trajectory;
