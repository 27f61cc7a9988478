//! state_publisher: the robot's TF tree and description, from the URDF and `/joint_states`, as
//! ROS 2's robot_state_publisher serves them. [`tf_tree`] is the algorithm (no DDS), [`node`]
//! the ROS wiring.

pub mod node;
pub mod tf_tree;

pub use node::run;
