//! QoS presets, each matched to the data it carries (and to what rclpy uses for the same data).

use std::time::Duration;

use ros2_client::qos::{Durability, History, QosProfile, Reliability, WhenFull};

/// Camera images and camera info: REP-2003 sensor data. A late frame is worth less than the next
/// one, so best effort, keep the newest only.
pub fn sensor_data() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::BestEffort)
        .history(History::KeepLast { depth: 1 })
}

/// Commands, statuses, joint states, detections: every message matters, ordered, a short queue.
pub fn reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(Duration::from_millis(100)),
        })
        .history(History::KeepLast { depth })
}

/// One-shot messages (a task string, a camera pose, the robot description): a reader that joins
/// late still gets the last one.
pub fn latched() -> QosProfile {
    transient_local(1)
}

/// Reliable and transient local with a history of `depth`: a late reader gets the last `depth`
/// messages (on the reader side: it asks for them).
pub fn transient_local(depth: usize) -> QosProfile {
    reliable(depth).durability(Durability::TransientLocal)
}

/// What ROS 2 services use (rmw default for services: reliable, volatile, keep last 10).
pub fn services() -> QosProfile {
    reliable(10)
}
