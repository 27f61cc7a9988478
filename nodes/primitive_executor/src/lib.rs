//! primitive_executor: turns grasp poses and task strings into motions of the URDF arm and runs
//! them in named stages. The algorithm (IK, trajectories, limit checks, stage planning, the task
//! runner) has no DDS in it; `node` holds the ROS wiring.

pub mod body;
pub mod config;
pub mod detour;
pub mod kinematics;
pub mod node;
pub mod primitives;
pub mod runner;
pub mod scene;
pub mod stages;
pub mod status;
pub mod trajectory;
pub mod watchdog;
