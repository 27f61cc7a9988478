//! The Rust types that go on the wire: the standard ROS 2 messages the cell uses ([`standard`])
//! and the project's own `affgrasp_msgs` ([`affgrasp`]).
//!
//! Field names, order and types follow the `.msg`/`.srv` definitions exactly (CDR has no field
//! names, so order and width are the contract). `tests/msg_definitions.rs` parses the definitions
//! (ours in `msgs/affgrasp_msgs`, the standard ones from the ROS 2 packages in the project venv)
//! and compares them with these types, field for field.
//!
//! The types are plain serde structs. With the `dds` feature (on by default) they are also
//! ros2-client messages; `affgrasp_core`, which has no DDS in its tree, turns it off.

pub mod affgrasp;
pub mod standard;

use serde::{de::DeserializeOwned, Serialize};

/// What a message or service payload is: serde both ways, and with `dds` a ros2-client message.
#[cfg(feature = "dds")]
pub trait Wire: ros2_client::Message {}
#[cfg(feature = "dds")]
impl<T: ros2_client::Message> Wire for T {}
/// What a message or service payload is: serde both ways, and with `dds` a ros2-client message.
#[cfg(not(feature = "dds"))]
pub trait Wire: Serialize + DeserializeOwned {}
#[cfg(not(feature = "dds"))]
impl<T: Serialize + DeserializeOwned> Wire for T {}

/// A ROS 2 message type: its package and name as ROS tools show them (`sensor_msgs/msg/Image`).
pub trait RosMessage: Serialize + DeserializeOwned {
    const PACKAGE: &'static str;
    const NAME: &'static str;
}

/// A ROS 2 service type.
pub trait RosService {
    const PACKAGE: &'static str;
    const NAME: &'static str;
    type Request: Wire + Clone + 'static;
    type Response: Wire + 'static;
}

/// Marks a type as a message of a package: [`RosMessage`], and with `dds` ros2-client's marker.
macro_rules! ros_message {
    ($t:ty, $pkg:literal, $name:literal) => {
        impl $crate::RosMessage for $t {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
        }
        $crate::dds_message!($t);
    };
}
pub(crate) use ros_message;

/// ros2-client's marker trait for a wire type, where the `dds` feature is on.
#[cfg(feature = "dds")]
macro_rules! dds_message {
    ($t:ty) => {
        impl ros2_client::Message for $t {}
    };
}
#[cfg(not(feature = "dds"))]
macro_rules! dds_message {
    ($t:ty) => {};
}
pub(crate) use dds_message;

// std_msgs/String is a plain Rust String on the wire (ros2-client already implements Message).
impl RosMessage for String {
    const PACKAGE: &'static str = "std_msgs";
    const NAME: &'static str = "String";
}
