//! RIHS01 type hashes against the ones rosidl itself generated: each vector below is the
//! `*_EXPECTED_HASH` / `*__get_type_hash` constant of rosidl_generator_c's output for that
//! type (`detail/*__description.c` of built ROS 2 packages, e.g. control_msgs'
//! `admittance_controller_state__description.c`, which lists every hash it references), so the
//! oracle is rosidl's own implementation, not this one.
#![allow(clippy::unwrap_used)]

use teleop_protocol::ros2::{msg_def, Registry};

const VECTORS: &[(&str, &str)] = &[
    (
        "builtin_interfaces/msg/Time",
        "b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
    ),
    (
        "std_msgs/msg/Header",
        "f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
    ),
    (
        "std_msgs/msg/String",
        "df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    ),
    (
        "std_msgs/msg/MultiArrayDimension",
        "5e773a60a4c7fc8a54985f307c7837aa2994252a126c301957a24e31282c9cbe",
    ),
    (
        "std_msgs/msg/MultiArrayLayout",
        "4c66e6f78e740ac103a94cf63259f968e48c617e7699e829b63c21a5cb50dac6",
    ),
    (
        "std_msgs/msg/Float64MultiArray",
        "1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
    ),
    (
        "sensor_msgs/msg/JointState",
        "a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
    ),
    (
        "geometry_msgs/msg/Vector3",
        "cc12fe83e4c02719f1ce8070bfd14aecd40f75a96696a67a2a1f37f7dbb0765d",
    ),
    (
        "geometry_msgs/msg/Wrench",
        "018e8519d57c16adbe97c9fe1460ef21fec7e31bc541de3d653a35895677ce52",
    ),
    (
        "geometry_msgs/msg/WrenchStamped",
        "8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77",
    ),
];

#[test]
fn the_standard_interfaces_hash_as_rosidl_hashes_them() {
    let r = Registry::standard().unwrap();
    for (name, hex) in VECTORS {
        assert_eq!(
            r.type_hash(name).unwrap(),
            format!("RIHS01_{hex}"),
            "{name}"
        );
    }
}

/// Two more types rosidl published, defined here from their `.msg` (a default value, `w 1.0`,
/// is not part of the hash).
#[test]
fn definitions_added_at_run_time_hash_too() {
    let mut r = Registry::default();
    r.add(msg_def::parse("geometry_msgs/msg/Point", "float64 x\nfloat64 y\nfloat64 z").unwrap());
    r.add(
        msg_def::parse(
            "geometry_msgs/msg/Quaternion",
            "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
        )
        .unwrap(),
    );
    assert_eq!(
        r.type_hash("geometry_msgs/msg/Point").unwrap(),
        "RIHS01_6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881"
    );
    assert_eq!(
        r.type_hash("geometry_msgs/msg/Quaternion").unwrap(),
        "RIHS01_8a765f66778c8ff7c8ab94afcc590a2ed5325a1d9a076ffff38fbce36f458684"
    );
}

#[test]
fn an_unknown_reference_is_an_error_naming_both() {
    let mut r = Registry::default();
    r.add(msg_def::parse("pkg/msg/A", "pkg/B b").unwrap());
    let e = r.type_hash("pkg/msg/A").unwrap_err().to_string();
    assert!(e.contains("pkg/msg/A") && e.contains("pkg/msg/B"), "{e}");
}
