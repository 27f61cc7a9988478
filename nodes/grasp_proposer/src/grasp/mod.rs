//! Helpers of the grasp proposer.

pub mod gripper;
