//! camera_calibrator: the camera's pose in the base frame found from what it sees of the table
//! and the robot, published for the perception nodes, the executor, the overlay and the state
//! publisher to use instead of the URDF's. [`registration`] and [`signed_distance`] are the
//! algorithm, [`stillness`] decides when the arm is at rest, [`node`] is the ROS wiring.

pub mod node;
pub mod registration;
pub mod signed_distance;
pub mod stillness;

pub use node::run;
