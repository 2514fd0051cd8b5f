//! The master's side of safety: when the slave dies (SIGKILL), the master leaves Engaged
//! (liveliness gone or state stale), fades force feedback to zero within `--fade-ms`, sends
//! Disengage, and engages again — controller reset — once a new slave's states arrive.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::*;
use teleop_protocol::{EventKind, FaultCode, MasterMode};

fn engaged_ticks(dir: &std::path::Path) -> Option<MasterData> {
    let rec = read_recording(&dir.join("master.mcap")).ok()?;
    Some(MasterData::from_recording(&rec))
}

/// Runs the master with a first slave, kills it, starts a second; returns the master's
/// recording and summary once the master has engaged with the second. A run in which the host
/// held a site beyond `SITE_STALL_LIMIT_MS` (a stale state, one fault more) is repeated.
fn run_with_slave_swap() -> (MasterData, serde_json::Value) {
    let ((), dir) = run_unstalled("slave-loss", swap_slaves);
    let m = MasterData::from_recording(&read_recording(&dir.join("master.mcap")).unwrap());
    (m, json(&dir.join("master.json")))
}

fn swap_slaves(dir: &std::path::Path) {
    let name = session("loss");
    let (p1, p2) = (free_port(), free_port());
    scenario_file(dir, 30.0);
    let mut first = spawn_slave(&name, p1, dir, &[]);
    let e2 = format!("tcp/127.0.0.1:{p2}");
    let mut master = spawn_master(
        &name,
        p1,
        dir,
        &[
            "--controller-kind",
            "pd",
            "--duration-s",
            "inf",
            "--connect",
            &e2,
            "--fade-ms",
            "100",
        ],
    );
    poll(Duration::from_secs(10), "the master to engage", || {
        let m = engaged_ticks(dir)?;
        let n = m
            .ticks
            .iter()
            .filter(|t| t.msg.mode == MasterMode::Engaged)
            .count();
        (n >= 300).then_some(())
    });
    first.kill().unwrap();
    first.wait().unwrap();
    // A second slave on the master's other endpoint.
    let dir2 = dir.join("second");
    std::fs::create_dir_all(&dir2).unwrap();
    scenario_file(&dir2, 30.0);
    let mut second = spawn_slave(&name, p2, &dir2, &[]);
    poll(Duration::from_secs(10), "a second engagement", || {
        let m = engaged_ticks(dir)?;
        let n = m
            .events
            .iter()
            .filter(|e| e.msg.reason.as_str().starts_with("Safe -> Engaged"))
            .count();
        (n >= 1).then_some(())
    });
    assert!(interrupt(&mut master, Duration::from_secs(5), "master-site").success());
    assert!(interrupt(&mut second, Duration::from_secs(5), "slave-site").success());
}

#[test]
fn master_fades_out_on_slave_loss_and_reengages_with_a_new_slave() {
    retry_if_host_stole(
        "master_fades_out_on_slave_loss_and_reengages_with_a_new_slave",
        |_| master_fades_out_on_slave_loss_and_reengages_with_a_new_slave_once(),
    );
}

fn master_fades_out_on_slave_loss_and_reengages_with_a_new_slave_once() {
    let (m, summary) = run_with_slave_swap();
    let fault = m
        .events
        .iter()
        .find(|e| {
            e.msg.reason.as_str().starts_with("Engaged -> Fading") && e.msg.fault != FaultCode::None
        })
        .expect("a fault transition");
    assert!(
        matches!(
            fault.msg.fault,
            FaultCode::PeerLost | FaultCode::StateTimeout
        ),
        "{:?}",
        fault.msg
    );
    assert_eq!(fault.msg.kind, EventKind::Transition);
    // From the fault on: fading ticks, then f_ma exactly zero in Safe until the re-engage.
    let after: Vec<_> = m
        .ticks
        .iter()
        .filter(|t| t.log_ns >= fault.log_ns)
        .collect();
    let first_safe = after
        .iter()
        .position(|t| t.msg.mode == MasterMode::Safe)
        .expect("safe");
    let fade_ms = (after[first_safe].log_ns - fault.log_ns) as f64 * 1e-6;
    assert!(fade_ms <= 100.0 + 5.0, "fade took {fade_ms} ms");
    assert!(after[..first_safe]
        .iter()
        .all(|t| t.msg.mode == MasterMode::Fading));
    let re = after
        .iter()
        .position(|t| t.msg.mode == MasterMode::Engaged)
        .expect("re-engaged");
    assert!(re > first_safe);
    for t in &after[first_safe..re] {
        assert_eq!(t.msg.f_ma.as_slice()[0], 0.0, "f_ma in safe mode");
    }
    // The commands while not engaged were Disengage with zero force.
    let (from, to) = (after[0].msg.seq, after[re].msg.seq);
    for c in m
        .commands
        .iter()
        .filter(|c| c.msg.seq > from && c.msg.seq < to)
    {
        assert_eq!(c.msg.mode, teleop_protocol::CommandMode::Disengage);
        assert_eq!(c.msg.f_sa.as_slice()[0], 0.0);
    }
    assert_eq!(summary["engagements"].as_u64(), Some(2), "{summary}");
    assert_eq!(summary["faults"].as_u64(), Some(1), "{summary}");
    eprintln!(
        "fault {:?}, faded out in {fade_ms:.1} ms, re-engaged",
        fault.msg.fault
    );
}
