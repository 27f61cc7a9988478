//! rosbag2 bags for the Aff-Grasp cell: record topics from the ROS graph, play them back, and
//! tell what a bag holds. The format is rosbag2's (metadata.yaml, MCAP storage with `ros2msg`
//! schemas and CDR payloads), so ROS 2's own tools, rosbags and Foxglove open the bags.
//!
//! Without DDS: [`cdr`] (message length from its definition), [`metadata`] (metadata.yaml), [`schema`] (message definitions), [`writer`]
//! and [`mcap_read`] (MCAP files), [`bag`] (a bag as a whole, checked and streamed),
//! [`split`] (when to start a new file), [`timing`] (when to play each message), [`info`].
//! With DDS: [`dds`] (raw CDR endpoints, QoS), [`record`], [`play`].

pub mod bag;
pub mod cdr;
pub mod dds;
pub mod info;
pub mod mcap_read;
pub mod metadata;
pub mod play;
pub mod record;
pub mod schema;
pub mod split;
pub mod timing;
pub mod writer;
