//! Both sites killed (SIGKILL) mid-recording: each MCAP file is readable up to about a second
//! before the kill — by the protocol crate's reader, and by the third-party Python `mcap`
//! streaming reader with `mcap-ros2-support`'s decoder when `TELEOP_PYTHON` names a Python that
//! has them (required under CI, as in protocol's `tests/python_interop.rs`).
//!
//! "About a second": the recorder flushes a zstd chunk every 500 ms, so a kill loses at most
//! the chunk being filled (≤ 500 ms) plus the one being written out; 1 s is the bound. A killed
//! writer leaves no summary or footer: what must hold is that every complete chunk reads.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use testkit::python;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use common::*;
use teleop_protocol::{MasterMode, McapReader, Message};

/// What the protocol crate's reader makes of `path`: messages per topic, the last log time
/// per topic, and why reading stopped (if before a clean end).
fn rust_read(path: &Path) -> (BTreeMap<String, u64>, BTreeMap<String, u64>, Option<String>) {
    let rec = McapReader::open(path).unwrap().read_recovering();
    assert!(rec.undecodable.is_empty(), "{:?}", rec.undecodable);
    let (mut counts, mut last) = (BTreeMap::new(), BTreeMap::new());
    for m in &rec.messages {
        *counts.entry(m.topic.clone()).or_insert(0) += 1;
        let t = last.entry(m.topic.clone()).or_insert(0);
        *t = (*t).max(m.log_time_ns);
    }
    (counts, last, rec.truncated)
}

/// The same through the Python reader, when there is one.
fn python_read(path: &Path) -> Option<serde_json::Value> {
    let python = python::mcap_python()?;
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_truncated.py");
    let out = Command::new(python).arg(script).arg(path).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "read_truncated.py failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(serde_json::from_str(stdout.trim()).unwrap())
}

fn check_file(path: &Path, killed_ns: u64, site: &str) {
    let (counts, last, truncated) = rust_read(path);
    let newest = last.values().copied().max().unwrap();
    let lost_ms = (killed_ns as f64 - newest as f64) * 1e-6;
    eprintln!(
        "{site}: {} messages readable, newest {lost_ms:.0} ms before the kill; reading ended: {truncated:?}",
        counts.values().sum::<u64>()
    );
    assert!(
        lost_ms <= 1000.0,
        "{site}: the newest readable message is {lost_ms:.0} ms before the kill"
    );
    assert!(counts.values().sum::<u64>() > 1000, "{site}: {counts:?}");
    if let Some(py) = python_read(path) {
        eprintln!("{site}: python: {py}");
        assert_eq!(
            py["undecodable"], 0,
            "{site}: python could not decode some: {py}"
        );
        for (topic, n) in &counts {
            assert_eq!(
                py["counts"][topic].as_u64(),
                Some(*n),
                "{site} {topic}: {py}"
            );
            assert_eq!(
                py["last_log_time"][topic].as_u64(),
                Some(last[topic]),
                "{site} {topic}"
            );
        }
        // Python reads one channel more, the plot channel (decoded like the others), which
        // teleop's reader passes over: it is there up to the kill too.
        let plot = if site == "master" {
            teleop_protocol::plot::MASTER_TOPIC
        } else {
            teleop_protocol::plot::SLAVE_TOPIC
        };
        let py_topics = py["counts"].as_object().unwrap();
        assert_eq!(py_topics.len(), counts.len() + 1, "{py}");
        // 100 a second against two or three records a tick at 1 kHz: one plot per 20 to 30
        // records (at least one per 40 checked).
        let plots = py["counts"][plot].as_u64().unwrap_or(0);
        assert!(
            plots * 40 >= counts.values().sum::<u64>(),
            "{site}: {plots} plots: {py}"
        );
    }
}

#[test]
fn sites_killed_mid_recording_leave_files_readable_to_a_second_before_the_kill() {
    retry_if_host_stole(
        "sites_killed_mid_recording_leave_files_readable_to_a_second_before_the_kill",
        |_| sites_killed_mid_recording_leave_files_readable_to_a_second_before_the_kill_once(),
    );
}

fn sites_killed_mid_recording_leave_files_readable_to_a_second_before_the_kill_once() {
    let _guard = serial();
    let dir = test_dir("kill-recording");
    let name = session("killrec");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    scenario_file(&dir, 60.0);
    let mut slave = spawn_slave(&name, &[ep.as_str()], &dir, "slave", &[]);
    let mut master = spawn_endless_master(&name, &[ep.as_str()], &dir);
    poll(
        Duration::from_secs(60),
        "3 s engaged in the recording",
        || {
            let m = master_data(&dir)?;
            let n = m
                .ticks
                .iter()
                .filter(|t| t.msg.mode == MasterMode::Engaged)
                .count();
            (n >= 3000).then_some(())
        },
    );
    let master_killed = sigkill(&mut master);
    let slave_killed = sigkill(&mut slave);
    check_file(&dir.join("master.mcap"), master_killed, "master");
    check_file(&dir.join("slave.mcap"), slave_killed, "slave");
    // The master's ticks read back in order, without holes beyond its missed deadlines.
    let m = master_data(&dir).unwrap();
    assert!(m.ticks.windows(2).all(|w| w[1].msg.seq > w[0].msg.seq));
    // A hole is either a deadline the loop skipped (the host held it past; no command went
    // out) or a record the recorder lost. The slave's recording tells them apart: a command it
    // received for a tick the master's recording lacks was a tick that ran.
    let holes: u64 = m
        .ticks
        .windows(2)
        .map(|w| w[1].msg.seq - w[0].msg.seq - 1)
        .sum();
    let recorded: std::collections::HashSet<u64> = m.ticks.iter().map(|t| t.msg.seq).collect();
    let span = m.ticks.first().unwrap().msg.seq..=m.ticks.last().unwrap().msg.seq;
    let s = slave_data(&dir, "slave.mcap").unwrap();
    let lost = s
        .commands
        .iter()
        .filter(|c| span.contains(&c.msg.seq) && !recorded.contains(&c.msg.seq))
        .count() as u64;
    eprintln!(
        "{holes} ticks missing of {}, {lost} of them ticks that ran",
        m.ticks.len()
    );
    assert!(
        lost * 100 < m.ticks.len() as u64,
        "{lost} ticks that ran (the slave received their commands) missing from the master's \
         recording of {} ({holes} holes in all)",
        m.ticks.len()
    );
    let rec = read_recording(&dir.join("slave.mcap")).unwrap();
    assert!(rec
        .messages
        .iter()
        .any(|r| matches!(r.message, Message::SlaveState(_))));
}
