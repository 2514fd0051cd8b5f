//! Quality-of-service profiles of each stream, as named constants.
//!
//! The crate does not depend on Zenoh; [`Priority`] and [`CongestionControl`] mirror the names of
//! `zenoh::qos::{Priority, CongestionControl}` one to one, and the sites map them to Zenoh's
//! types where they declare their publishers.
//!
//! Control streams (commands and slave states) are latest-value: a late sample is worth nothing,
//! so they go at `RealTime` priority, are dropped rather than queued under congestion, and are
//! sent express (not batched). Observer and event streams go at `Data` priority and also drop
//! under congestion: a blocking put could stall the control loop, and every site records its own
//! events to MCAP, which is where nothing is lost.

use crate::keys::Topic;

/// Zenoh message priority, highest first (Zenoh's numbering: `RealTime` = 1 … `Background` = 7).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Priority {
    /// Highest priority: the control streams.
    RealTime = 1,
    /// Interactive, high.
    InteractiveHigh = 2,
    /// Interactive, low.
    InteractiveLow = 3,
    /// Data, high.
    DataHigh = 4,
    /// Data (Zenoh's default).
    Data = 5,
    /// Data, low.
    DataLow = 6,
    /// Lowest priority.
    Background = 7,
}

/// What a publisher does when its transmission queue is full.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum CongestionControl {
    /// Drop the sample: the publisher never waits.
    Drop,
    /// Wait for room in the queue.
    Block,
}

/// Publisher settings for one stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct QosProfile {
    /// Message priority.
    pub priority: Priority,
    /// Behaviour under congestion.
    pub congestion_control: CongestionControl,
    /// Send at once, without batching.
    pub express: bool,
}

/// Commands and slave states: `RealTime`, `Drop`, express.
pub const CONTROL: QosProfile = QosProfile {
    priority: Priority::RealTime,
    congestion_control: CongestionControl::Drop,
    express: true,
};

/// Master states published for observers: `Data`, `Drop`, batched.
pub const OBSERVER: QosProfile = QosProfile {
    priority: Priority::Data,
    congestion_control: CongestionControl::Drop,
    express: false,
};

/// Site events: `Data`, `Drop`, batched.
pub const EVENTS: QosProfile = QosProfile {
    priority: Priority::Data,
    congestion_control: CongestionControl::Drop,
    express: false,
};

/// The ROS 2 mirror of a session's topics (`--ros2`): `Data`, `Drop`, batched — a copy for
/// ROS 2 tools, never ahead of the control traffic and never waiting for room.
pub const ROS2_MIRROR: QosProfile = QosProfile {
    priority: Priority::Data,
    congestion_control: CongestionControl::Drop,
    express: false,
};

/// A ROS 2 robot's effort commands and joint states (`slave-site --device ros2`): control
/// traffic like the session's own, so `RealTime`, `Drop`, express.
pub const ROS2_ROBOT: QosProfile = QosProfile {
    priority: Priority::RealTime,
    congestion_control: CongestionControl::Drop,
    express: true,
};

/// The profile of `topic`.
pub const fn profile(topic: Topic) -> QosProfile {
    match topic {
        Topic::Cmd | Topic::State => CONTROL,
        Topic::Master => OBSERVER,
        Topic::Events => EVENTS,
    }
}
