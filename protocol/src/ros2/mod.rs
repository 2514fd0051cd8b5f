//! ROS 2's conventions, the parts that are pure data (issue 11 §1): interface definitions
//! (`.msg`, [`msg_def`]) and their RIHS01 type hashes ([`type_hash`]), which rmw_zenoh puts in
//! every topic's key expression — a subscriber of another hash never matches — and the key
//! expressions, attachments and liveliness tokens of rmw_zenoh ([`rmw_zenoh`]).
//!
//! [`STANDARD`] holds the standard interfaces teleop speaks with ROS 2 (joint states, wrenches,
//! effort commands) and what they reference; the test vectors are the hashes rosidl itself
//! generated for them (`tests/ros2_type_hash.rs`).

pub mod msg_def;
pub mod rmw_zenoh;
pub mod robot;
pub mod type_hash;

pub use msg_def::{BaseType, Container, Field, FieldType, MsgDef};
pub use type_hash::Registry;

/// The standard interfaces, by full name, with their definitions.
pub const STANDARD: &[(&str, &str)] = &[
    ("builtin_interfaces/msg/Time", include_str!("msg/Time.msg")),
    ("std_msgs/msg/Header", include_str!("msg/Header.msg")),
    ("std_msgs/msg/String", include_str!("msg/String.msg")),
    (
        "std_msgs/msg/MultiArrayDimension",
        include_str!("msg/MultiArrayDimension.msg"),
    ),
    (
        "std_msgs/msg/MultiArrayLayout",
        include_str!("msg/MultiArrayLayout.msg"),
    ),
    (
        "std_msgs/msg/Float64MultiArray",
        include_str!("msg/Float64MultiArray.msg"),
    ),
    (
        "sensor_msgs/msg/JointState",
        include_str!("msg/JointState.msg"),
    ),
    ("geometry_msgs/msg/Vector3", include_str!("msg/Vector3.msg")),
    ("geometry_msgs/msg/Wrench", include_str!("msg/Wrench.msg")),
    (
        "geometry_msgs/msg/WrenchStamped",
        include_str!("msg/WrenchStamped.msg"),
    ),
];

/// A ros2msg schema's own definition: its lines up to the first `====` separator of a nested
/// one (the `.msg` file of that type).
pub fn own_definition(schema: &str) -> String {
    let mut out = String::new();
    for line in schema.lines() {
        if line.starts_with("====") {
            break;
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// teleop's messages (`teleop_msgs/msg/*`: the protocol's schemas and the live view's plot
/// messages), by full name, with their `.msg` definitions.
pub fn teleop_definitions() -> [(&'static str, String); 6] {
    use crate::{plot, schema};
    [
        (
            schema::SLAVE_COMMAND_NAME,
            own_definition(schema::SLAVE_COMMAND),
        ),
        (
            schema::SLAVE_STATE_NAME,
            own_definition(schema::SLAVE_STATE),
        ),
        (
            schema::MASTER_STATE_NAME,
            own_definition(schema::MASTER_STATE),
        ),
        (schema::EVENT_NAME, own_definition(schema::EVENT)),
        (
            plot::MASTER_SCHEMA_NAME,
            own_definition(plot::MASTER_ROS2MSG),
        ),
        (plot::SLAVE_SCHEMA_NAME, own_definition(plot::SLAVE_ROS2MSG)),
    ]
}

/// The standard interfaces and teleop's, ready to hash.
pub fn teleop_registry() -> crate::error::Result<Registry> {
    let mut r = Registry::standard()?;
    for (name, text) in teleop_definitions() {
        r.add(msg_def::parse(name, &text)?);
    }
    Ok(r)
}
