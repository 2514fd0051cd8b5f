//! A ROS 2 robot as the slave device (issue 11 §2, §5): `tests/python/ros2_robot.py`, a
//! ros2_control robot emulated on Eclipse's Zenoh client and Foxglove's CDR codec from
//! rmw_zenoh's conventions (no teleop code), publishes joint states and a wrench at 1 kHz and
//! applies the effort commands; `master-site demo --slave-device ros2` runs the session
//! through it.
//!
//! - The loop closes through the robot as through the simulated device: the demo's tracking
//!   RMS within ±25 % of the simulated run's (the robot integrates semi-implicit Euler on its
//!   own Python clock; a broken map — a sign or a lever applied one way only, the wrong joint
//!   picked — leaves the slave still or unstable, and tracking the size of the master's 40 mm).
//! - What crossed matches rmw_zenoh's format as the robot reads it: every command with a
//!   33-byte attachment whose sequence numbers rise by one, three efforts (the controller's
//!   joints) with zero on the two unmapped, and teleop's node, subscription and publisher
//!   tokens in `ros2 node list`'s format with rosidl's hashes.
//! - The robot SIGKILLed while engaged: the slave goes to safe mode with a device fault within
//!   the device timeout (20 ms) plus two periods of the last joint state it used.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use testkit::python;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::devices::{
    assert_safe_after_the_device_died, assert_succeeded, assert_tracks_as_simulated, demo,
};
use common::*;

const SIGN: &str = "-1";
const LEVER_M: f64 = 0.5;

fn robot_toml(dir: &Path, port: u16) -> String {
    let path = dir.join("robot.toml");
    std::fs::write(
        &path,
        format!(
            r#"domain_id = 7
joint_states = "/arm/joint_states"
effort_command = "/arm/effort_controller/commands"
command_joints = ["shoulder", "elbow", "wrist"]
wrench = "/arm/ft"
connect = ["tcp/127.0.0.1:{port}"]
[[axis]]
joint = "elbow"
sign = {SIGN}
position_scale = {LEVER_M}
force_scale = {}
wrench_force = "z"
"#,
            1.0 / LEVER_M
        ),
    )
    .unwrap();
    path.to_str().unwrap().to_owned()
}

fn spawn_robot(python: &std::ffi::OsStr, port: u16, secs: f64) -> Child {
    Command::new(python)
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/python/ros2_robot.py"))
        .args([
            "--listen",
            &format!("tcp/127.0.0.1:{port}"),
            "--domain",
            "7",
        ])
        .args(["--seconds", &secs.to_string()])
        .args(["--joint-states", "/arm/joint_states", "--wrench", "/arm/ft"])
        .args(["--effort", "/arm/effort_controller/commands"])
        .args(["--joints", "wrist,elbow,shoulder", "--joint", "elbow"])
        .args(["--command-joints", "shoulder,elbow,wrist"])
        .args(["--sign", SIGN, "--lever", &LEVER_M.to_string()])
        .stdout(Stdio::piped())
        .spawn()
        .expect("the robot starts")
}

fn robot_report(mut robot: Child) -> serde_json::Value {
    let _ = interrupt(&mut robot, Duration::from_secs(10), "ros2_robot.py");
    let mut out = String::new();
    std::io::Read::read_to_string(robot.stdout.as_mut().unwrap(), &mut out).unwrap();
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("robot's report {out:?}: {e}"))
}

#[test]
fn a_ros2_robot_closes_the_loop_as_the_simulated_device_does() {
    let Some(python) = python::mcap_python() else {
        return;
    };
    retry_if_host_stole("a_ros2_robot_closes_the_loop", |_| closes_once(&python));
}

fn closes_once(python: &std::ffi::OsStr) {
    let _one = serial();
    let port = free_port();
    let robot = spawn_robot(python, port, 40.0);
    let dir = test_dir("ros2-robot");
    let toml = robot_toml(&dir, port);
    let o = demo(
        &dir,
        "4",
        &["--slave-device", "ros2", "--slave-device-config", &toml],
    );
    let seen = robot_report(robot);
    assert_succeeded(&o);
    println!("the robot saw: {seen}");
    assert_tracks_as_simulated(
        &dir,
        &test_dir("ros2-robot-sim"),
        "4",
        &[],
        "the ROS 2 robot",
    );
    check_what_the_robot_saw(&seen);
    let summaries = json(&dir.join("run-summaries.json"));
    let link = &summaries["slave"]["robot"];
    // One number per publish: the last the robot saw is at most the slave's puts and the zero
    // command its link sends when dropped.
    let last = seen["seq_last"].as_u64().unwrap();
    let puts = link["commands"].as_u64().unwrap();
    assert!(
        last <= puts + 1,
        "sequence {last} after {puts} puts\n{seen}"
    );
    assert!(link["joint_states"].as_u64().unwrap() > 3000, "{link}");
    assert!(link["wrenches"].as_u64().unwrap() > 3000, "{link}");
    assert_eq!(link["joint_states_rejected"], 0, "{link}");
    assert_eq!(link["commands_failed"], 0, "{link}");
}

/// rmw_zenoh's sequence numbers as the robot received them: never a step back, and the samples
/// its `Drop` QoS lost (the gaps) well under a tenth of those received — a numbering that
/// counted twice per publish would show as many gaps as samples. The loss itself is said.
fn check_sequence_numbers(seen: &serde_json::Value) {
    assert_eq!(seen["seq_backwards"], 0, "{seen}");
    let (gaps, got) = (
        seen["seq_gaps"].as_u64().unwrap(),
        seen["commands"].as_u64().unwrap(),
    );
    println!("effort commands lost in transit: {gaps} of {}", gaps + got);
    assert!(gaps * 10 < got, "{gaps} lost of {got}\n{seen}");
}

fn check_what_the_robot_saw(seen: &serde_json::Value) {
    assert!(seen["commands"].as_u64().unwrap() > 3000, "{seen}");
    assert_eq!(seen["decode_errors"], 0, "{seen}");
    assert_eq!(seen["attachments_ok"], true, "{seen}");
    check_sequence_numbers(seen);
    assert_eq!(seen["publishers"], 1, "{seen}");
    assert_eq!(seen["data_lengths"], serde_json::json!([3]), "{seen}");
    assert_eq!(seen["other_joints_nonzero"], 0, "{seen}");
    assert!(seen["max_abs_effort"].as_f64().unwrap() > 0.0, "{seen}");
    for entity in [
        "node",
        "joint_states_subscription",
        "wrench_subscription",
        "effort_publisher",
    ] {
        assert_eq!(
            seen["teleop_tokens"][entity], true,
            "teleop's {entity} token in rmw_zenoh's format: {}",
            seen["tokens"]
        );
    }
}

#[test]
fn the_slave_goes_safe_when_the_robot_node_dies() {
    let Some(python) = python::mcap_python() else {
        return;
    };
    retry_if_host_stole("the_slave_goes_safe_when_the_robot_node_dies", |_| {
        goes_safe_once(&python);
    });
}

fn goes_safe_once(python: &std::ffi::OsStr) {
    let _one = serial();
    let port = free_port();
    let mut robot = spawn_robot(python, port, 40.0);
    let out = test_dir("ros2-robot-kill");
    let toml = robot_toml(&out, port);
    let run = std::thread::spawn({
        let out = out.clone();
        move || {
            demo(
                &out,
                "5",
                &["--slave-device", "ros2", "--slave-device-config", &toml],
            )
        }
    });
    // Killed while engaged: the scenario moves the master 2 s into 5.
    std::thread::sleep(Duration::from_secs(3));
    sigkill(&mut robot);
    run.join().unwrap();
    let gap_ms = assert_safe_after_the_device_died(&out);
    println!("safe {gap_ms:.2} ms after the last fresh joint state");
}
