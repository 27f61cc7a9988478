//! The Rust types that go on the wire.
//!
//! Field names, order and types follow the `.msg`/`.srv` definitions exactly (CDR has no field
//! names, so order and width are the contract). `tests/msg_definitions.rs` parses the definitions
//! (ours in `msgs/affgrasp_msgs`, the standard ones from the ROS 2 packages in the project venv)
//! and compares them with these types, field for field.

pub mod affgrasp;
pub mod standard;

use ros2_client::MessageTypeName;

/// A ROS 2 message type: its package and name as ROS tools show them (`sensor_msgs/msg/Image`).
pub trait RosMessage {
    const PACKAGE: &'static str;
    const NAME: &'static str;
    fn type_name() -> MessageTypeName {
        MessageTypeName::new(Self::PACKAGE, Self::NAME)
    }
}

/// A ROS 2 service type.
pub trait RosService {
    const PACKAGE: &'static str;
    const NAME: &'static str;
    type Request: ros2_client::Message + Clone + 'static;
    type Response: ros2_client::Message + 'static;
}

macro_rules! ros_message {
    ($t:ty, $pkg:literal, $name:literal) => {
        impl $crate::msgs::RosMessage for $t {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
        }
        impl ros2_client::Message for $t {}
    };
}
pub(crate) use ros_message;

// std_msgs/String is a plain Rust String on the wire (ros2-client already implements Message).
impl RosMessage for String {
    const PACKAGE: &'static str = "std_msgs";
    const NAME: &'static str = "String";
}
