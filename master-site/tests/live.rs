//! `--live`: the demo's two sites serve Foxglove WebSocket views, checked with a client that is
//! not the Foxglove SDK — Python's `websockets` speaking the protocol, and the `mcap` and
//! `mcap_ros2` readers: every advertised raw channel carries the recording's schema; its
//! payloads equal the recording's messages of the same topic and log time byte for byte and
//! decode with the advertised schema; raw and plot channels run at the chosen rate, the plot
//! channels with their fields; and a viewer that stops reading holds back
//! neither the loop nor another viewer.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::*;
use teleop_protocol::recorder::SCHEMAS;

use testkit::python;

const CLIENT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/python/foxglove_client.py"
);

/// Two free consecutive loopback ports (the demo serves the slave on the master's + 1).
fn two_ports() -> u16 {
    for _ in 0..50 {
        let p = free_port();
        if std::net::TcpListener::bind(("127.0.0.1", p + 1)).is_ok() {
            return p;
        }
    }
    panic!("no two free consecutive ports");
}

fn verify(python: &std::ffi::OsStr, got: &Path, mcap: &Path) -> serde_json::Value {
    let o = Command::new(python)
        .args([CLIENT, "verify"])
        .arg(got)
        .arg(mcap)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "verify: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

/// The raw channels of `report`: every one carries its topic's schema; those the site sends
/// or receives every tick run at the chosen 100 Hz, and all their payloads are the
/// recording's bytes and decode.
fn check_raw(report: &serde_json::Value, per_tick: &[&str], site: &str) {
    for (name, text) in SCHEMAS {
        let (topic, r) = report
            .as_object()
            .unwrap()
            .iter()
            .find(|(_, r)| r["schemaName"] == name)
            .unwrap_or_else(|| panic!("{site}: no channel of {name}: {report}"));
        assert_eq!(r["encoding"], "cdr", "{topic}");
        assert_eq!(r["schemaEncoding"], "ros2msg", "{topic}");
        assert_eq!(
            r["schema"], text,
            "{topic}: the advertised schema is the recording's"
        );
        assert_eq!(r["differ"], 0, "{site} {topic}: {r}");
        assert_eq!(
            r["unmatched"], 0,
            "{site} {topic}: a payload the recording lacks: {r}"
        );
        assert_eq!(r["undecodable"], 0, "{site} {topic}: {r}");
        if per_tick.iter().any(|s| topic.ends_with(s)) {
            // Downsampled to the 100 Hz asked (each the first record due by log time).
            let n = r["received"].as_u64().unwrap();
            let rate = r["rate_hz"].as_f64().unwrap();
            assert!(n >= 150, "{site} {topic}: {n} messages in 2 s: {r}");
            assert!((80.0..=101.0).contains(&rate), "{site} {topic}: {rate} Hz");
            assert_eq!(r["equal"].as_u64().unwrap(), n, "{site} {topic}");
        }
    }
}

/// A plot channel: served at the 100 Hz asked, with `fields`; and the recording holds it too —
/// CDR with its ros2msg schema, decoded by mcap_ros2 — every live message at the same log time
/// with the same values (both are folds of the same records: the live thread's of its tap, the
/// recorder's of what it writes), at the same rate over the whole run.
fn check_plot(r: &serde_json::Value, fields: &[&str], schema: &str) {
    let rate = r["rate_hz"].as_f64().unwrap();
    assert!(
        (90.0..=110.0).contains(&rate),
        "plot at {rate} Hz, asked 100: {r}"
    );
    assert_eq!(r["recorded_schema"], schema, "{r}");
    assert_eq!(r["recorded_encoding"], "cdr", "{r}");
    let n = r["received"].as_u64().unwrap();
    assert_eq!(r["recorded_same"].as_u64().unwrap(), n, "{r}");
    assert_eq!(r["recorded_differ"], 0, "{r}");
    assert_eq!(r["recorded_missing"], 0, "{r}");
    let recorded_rate = r["recorded_rate_hz"].as_f64().unwrap();
    assert!(
        (90.0..=101.0).contains(&recorded_rate),
        "recorded plot at {recorded_rate} Hz: {r}"
    );
    for f in fields {
        assert!(
            r["fields"].as_array().unwrap().iter().any(|x| x == f),
            "no field {f}: {r}"
        );
    }
}

/// Runs a 5 s demo with live views, a stalled viewer and a reading one on each site; returns
/// the demo's directory (with `live-master.json` and `live-slave.json`).
fn demo_with_viewers(python: &std::ffi::OsStr) -> std::path::PathBuf {
    let _ = slave_bin();
    let dir = test_dir("live");
    let port = two_ports();
    let live = format!("127.0.0.1:{port}");
    let mut demo = Command::new(master_bin())
        .args([
            "demo",
            "--duration-s",
            "5",
            "--quiet",
            "--live",
            &live,
            "--out",
        ])
        .arg(&dir)
        .stderr(std::fs::File::create(dir.join("demo.err")).unwrap())
        .spawn()
        .unwrap();
    for p in [port, port + 1] {
        poll(Duration::from_secs(30), "the live views", || {
            std::net::TcpStream::connect(("127.0.0.1", p)).ok()
        });
    }
    // A viewer that stops reading, beside the master's reading one.
    let mut stalled = Command::new(python)
        .args([CLIENT, "stall", &format!("ws://{live}"), "4"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let listen = |p: u16, out: &Path| {
        Command::new(python)
            .args([CLIENT, "listen", &format!("ws://127.0.0.1:{p}"), "2"])
            .arg(out)
            .spawn()
            .unwrap()
    };
    let (m_out, s_out) = (dir.join("live-master.json"), dir.join("live-slave.json"));
    let mut clients = [listen(port, &m_out), listen(port + 1, &s_out)];
    for c in &mut clients {
        assert!(wait_exit(c, Duration::from_secs(30), "the live client").success());
    }
    let status = wait_exit(&mut demo, Duration::from_secs(120), "master-site demo");
    let _ = stalled.kill();
    let _ = stalled.wait();
    assert!(
        status.success(),
        "the demo failed: {}",
        std::fs::read_to_string(dir.join("demo.err")).unwrap_or_default()
    );
    dir
}

#[test]
fn the_demo_serves_both_sites_to_a_foxglove_client_as_the_recordings_hold_them() {
    let Some(python) = python::mcap_python() else {
        return;
    };
    // The rates, the live thread keeping up and the loop's own overruns are bounds a host that
    // steals the CPU spoils (CI, 2026-12-21: 8 % stolen over the tests, this test failed once;
    // here at 35 % stolen it failed 3 runs in 4 on the loop's overruns and a 79 Hz channel):
    // the run repeats, the bounds stay.
    retry_if_host_stole(
        "the_demo_serves_both_sites_to_a_foxglove_client_as_the_recordings_hold_them",
        |_| demo_and_check(&python),
    );
}

fn demo_and_check(python: &std::ffi::OsStr) {
    let dir = demo_with_viewers(python);
    let (m_out, s_out) = (dir.join("live-master.json"), dir.join("live-slave.json"));
    let m = verify(python, &m_out, &dir.join("master.mcap"));
    check_raw(&m, &["/cmd", "/state", "/master"], "master");
    check_plot(
        &m["/live/master"],
        &[
            "x_m",
            "np_x_s",
            "f_ma",
            "nf_f_e",
            "rtt_ms",
            "period_max_us",
            "mode",
        ],
        teleop_protocol::plot::MASTER_SCHEMA_NAME,
    );
    let s = verify(python, &s_out, &dir.join("slave.mcap"));
    check_raw(&s, &["/cmd", "/state"], "slave");
    check_plot(
        &s["/live/slave"],
        &["x_s", "f_e", "f_sa_applied", "command_age_ms", "mode"],
        teleop_protocol::plot::SLAVE_SCHEMA_NAME,
    );

    let sums = json(&dir.join("run-summaries.json"));
    for site in ["master", "slave"] {
        let l = &sums[site]["live"];
        // Two topics every tick, each served at 100 Hz over the 5 s run.
        assert!(l["records"].as_u64().unwrap() >= 800, "{site}: {l}");
        assert_eq!(
            l["dropped"], 0,
            "{site}: the live thread kept up with the loop: {l}"
        );
        assert!(l["clients_max"].as_u64().unwrap() >= 1, "{site}: {l}");
    }
    assert!(
        sums["master"]["live"]["clients_max"].as_u64().unwrap() >= 2,
        "both viewers"
    );
    // The stalled viewer did not reach the loop: no deadline the loop missed while it ran
    // (its own overruns, 0–1 per 10 000 ticks in the benches; misses while the host kept it
    // from running are the host's, and their share is judged by the host-stall rule).
    let m = &sums["master"];
    let missed = |k: &str| m["loop_timing"][k].as_u64().unwrap();
    let own = missed("deadline_misses") - missed("deadline_misses_not_running");
    assert!(own <= 1, "the loop overran {own} deadlines itself: {m}");
}

#[test]
fn a_live_address_that_cannot_be_served_is_an_error_naming_it() {
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = busy.local_addr().unwrap().to_string();
    let o = Command::new(master_bin())
        .args([
            "run",
            "--session",
            "live-busy",
            "--controller-kind",
            "pd",
            "--live",
            &addr,
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--live") && e.contains(&addr), "{e}");
    let o = Command::new(master_bin())
        .args(["run", "--session", "live-bad", "--live", "localhost"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--live"));
    let o = Command::new(master_bin())
        .args([
            "run",
            "--session",
            "live-rate",
            "--controller-kind",
            "pd",
            "--live",
            "127.0.0.1:0",
        ])
        .args(["--live-rate-hz", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--live-rate-hz"));
}
