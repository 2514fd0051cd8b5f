//! `deploy/ros2/teleop_msgs/msg/*.msg` are the protocol crate's ros2msg schemas (each
//! schema's own definition, before any nested one): this test fails when they drift, and with
//! `TELEOP_WRITE_MSGS=1` writes them instead. Every definition parses as a ROS 2 interface and
//! gets a RIHS01 hash (the one rmw_zenoh's keys will carry for teleop's topics).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

use teleop_protocol::ros2::{teleop_definitions, teleop_registry};
use teleop_protocol::schema;

fn msg_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../deploy/ros2/teleop_msgs/msg")
}

#[test]
fn the_package_holds_the_protocols_definitions() {
    let write = std::env::var_os("TELEOP_WRITE_MSGS").is_some();
    for (name, want) in teleop_definitions() {
        let file = msg_dir().join(format!("{}.msg", name.rsplit('/').next().unwrap()));
        if write {
            std::fs::write(&file, &want).unwrap();
            continue;
        }
        let have = std::fs::read_to_string(&file).unwrap_or_else(|e| {
            panic!("{}: {e} (TELEOP_WRITE_MSGS=1 cargo test -p teleop-protocol --test ros2_package writes it)", file.display())
        });
        assert_eq!(
            have,
            want,
            "{} drifted from the protocol crate's schema (TELEOP_WRITE_MSGS=1 cargo test -p \
             teleop-protocol --test ros2_package rewrites it)",
            file.display()
        );
    }
}

#[test]
fn every_definition_is_a_ros_interface_with_a_hash() {
    let r = teleop_registry().unwrap();
    for (name, _) in teleop_definitions() {
        let h = r.type_hash(name).unwrap();
        assert!(h.starts_with("RIHS01_") && h.len() == 71, "{name}: {h}");
    }
    // MasterState nests SlaveState (a bounded sequence of at most one).
    let json = r.description_json(schema::MASTER_STATE_NAME).unwrap();
    assert!(
        json.contains(
            "\"referenced_type_descriptions\": [{\"type_name\": \"teleop_msgs/msg/SlaveState\""
        ),
        "{json}"
    );
}
