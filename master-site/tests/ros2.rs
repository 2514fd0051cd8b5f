//! `--ros2` (issue 11 §3) seen by a ROS 2 observer that is not ours: `tests/python/
//! ros2_listener.py`, on Eclipse's Zenoh client and Foxglove's CDR decoder, built from
//! rmw_zenoh's conventions. Both sites run with `--ros2`; the observer connects to both,
//! subscribes to the four data keys (rmw_zenoh's form, with the RIHS01 hashes of the
//! teleop_msgs package), reads every attachment as rmw_zenoh's subscriber does, decodes the
//! payloads from deploy/ros2/teleop_msgs/msg, and lists the liveliness tokens.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::process::Command;
use std::time::Duration;

use common::*;
use teleop_protocol::recorder::SCHEMAS;
use teleop_protocol::ros2::{rmw_zenoh, teleop_registry};
use teleop_protocol::Topic;

use testkit::python;

/// The `teleop_msgs` type of a topic (the recorder's schema table).
fn type_of(topic: Topic) -> &'static str {
    SCHEMAS[topic.index()].0
}

#[test]
fn a_ros2_observer_sees_and_decodes_both_sites() {
    let Some(python) = python::mcap_python() else {
        return;
    };
    retry_if_host_stole("a_ros2_observer_sees_and_decodes_both_sites", |_| {
        observe(&python)
    });
}

/// rmw_zenoh's data key of each topic of session `name`, domain 0.
fn data_keys(name: &str) -> Vec<(Topic, String)> {
    let registry = teleop_registry().unwrap();
    Topic::ALL
        .into_iter()
        .map(|t| {
            let ty = type_of(t);
            let hash = registry.type_hash(ty).unwrap();
            let topic = format!("/teleop/{name}/{}", t.suffix());
            (t, rmw_zenoh::topic_key(0, &topic, ty, &hash).unwrap())
        })
        .collect()
}

/// The observer's report, connected to `endpoints` for 2.5 s.
fn listen(
    python: &std::ffi::OsStr,
    endpoints: &[String],
    keys: &[(Topic, String)],
) -> serde_json::Value {
    let mut cmd = Command::new(python);
    cmd.arg(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/python/ros2_listener.py"
    ))
    .args(["--seconds", "2.5", "--domain", "0"])
    .arg("--msg-dir")
    .arg(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../deploy/ros2/teleop_msgs/msg"
    ));
    for ep in endpoints {
        cmd.args(["--connect", ep]);
    }
    for (t, key) in keys {
        cmd.args(["--key", &format!("{key}={}", type_of(*t))]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn observe(python: &std::ffi::OsStr) {
    let dir = test_dir("ros2");
    // A ROS name: no '-'.
    let name = session("ros2").replace('-', "_");
    let (slave_port, master_port) = (free_port(), free_port());
    scenario_file(&dir, 3.0);
    let mut slave = spawn_slave(&name, slave_port, &dir, &["--ros2"]);
    let master_ep = format!("tcp/127.0.0.1:{master_port}");
    let mut master = spawn_master(
        &name,
        slave_port,
        &dir,
        &[
            "--controller-kind",
            "pd",
            "--duration-s",
            "3",
            "--ros2",
            "--listen",
            &master_ep,
        ],
    );
    let keys = data_keys(&name);
    std::thread::sleep(Duration::from_millis(800));
    let seen = listen(
        python,
        &[format!("tcp/127.0.0.1:{slave_port}"), master_ep],
        &keys,
    );
    let status = wait_exit(&mut master, Duration::from_secs(30), "master-site run");
    assert!(status.success(), "master-site run failed: {status}");
    assert!(interrupt(&mut slave, Duration::from_secs(5), "slave-site").success());
    check_samples(&seen, &keys, &name);
    check_tokens(&seen, &keys, &name);
    let m_sum = json(&dir.join("master.json"));
    assert!(
        m_sum["ros2"]["published"].as_u64().unwrap() > 1000,
        "{}",
        m_sum["ros2"]
    );
    assert_eq!(m_sum["ros2"]["dropped"], 0, "{}", m_sum["ros2"]);
}

/// Every key: enough samples, every attachment as rmw_zenoh's, sequence numbers rising per
/// publisher with few lost, one publisher (both sites for events), decoded, of this session.
fn check_samples(seen: &serde_json::Value, keys: &[(Topic, String)], name: &str) {
    for (t, key) in keys {
        let k = &seen["keys"][key];
        eprintln!(
            "ros2 observer: {} samples on {key} from {} publisher(s), first {}",
            k["count"], k["publishers"], k["first"]
        );
        let count = k["count"].as_u64().unwrap();
        // 2.5 s of a 1 kHz loop on the three per-tick topics; events are a handful.
        let least = if *t == Topic::Events { 1 } else { 500 };
        assert!(count >= least, "{key}: {count} samples\n{seen}");
        assert_eq!(k["attachments_ok"], true, "{key}: {k}");
        // Never a step back; the gaps (samples the mirror's `Drop` QoS lost when the reader
        // stalled) well under a tenth: numbering twice per publish would gap every sample.
        assert_eq!(k["seq_backwards"], 0, "{key}: {k}");
        let gaps = k["seq_gaps"].as_u64().unwrap();
        eprintln!("ros2 observer: {gaps} lost on {key}");
        assert!(
            gaps * 10 < count.max(10),
            "{key}: {gaps} lost of {count}\n{k}"
        );
        // Each message once, by the site that sent it: both sites' events, one site's others.
        let publishers = if *t == Topic::Events { 2 } else { 1 };
        assert_eq!(k["publishers"], publishers, "{key}: {k}");
        assert_eq!(k["decode_errors"], 0, "{key}: {k}");
        assert_eq!(
            k["first"]["session"].as_str(),
            Some(format!("'{name}'").as_str()),
            "{key}: {k}"
        );
    }
}

/// A node token per site and a publisher token per topic, with rmw_zenoh's mangled names.
fn check_tokens(seen: &serde_json::Value, keys: &[(Topic, String)], name: &str) {
    let tokens: Vec<&str> = seen["tokens"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    for site in ["master", "slave"] {
        assert!(
            tokens
                .iter()
                .any(|t| t.contains("/NN/%/%/") && t.ends_with(&format!("/teleop_{site}"))),
            "no node token of teleop_{site}: {tokens:?}"
        );
    }
    for (t, _) in keys.iter().filter(|(t, _)| *t != Topic::Events) {
        let dds = rmw_zenoh::dds_type_name(type_of(*t)).unwrap();
        let topic = format!("/%teleop%{name}%{}/{dds}/", t.suffix());
        assert!(
            tokens
                .iter()
                .filter(|k| k.contains("/MP/") && k.contains(&topic))
                .count()
                >= 1,
            "no publisher token with {topic}: {tokens:?}"
        );
    }
}

#[test]
fn a_session_name_ros_refuses_is_an_error_naming_the_flag() {
    let dir = test_dir("ros2-bad-name");
    scenario_file(&dir, 1.0);
    let out = Command::new(slave_bin())
        .args(["--session", "not-a-ros-name", "--ros2", "--listen"])
        .arg(format!("tcp/127.0.0.1:{}", free_port()))
        .arg("--scenario")
        .arg(dir.join("scenario.toml"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--ros2") && err.contains("not-a-ros-name") && err.contains("not a ROS name"),
        "{err}"
    );
}
