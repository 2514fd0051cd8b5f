//! The slave process killed (SIGKILL) and restarted on the same endpoint: the master notices
//! through liveliness, fades out, and resumes only after the new slave engages.
//!
//! master-site's `tests/slave_loss.rs` already covers the master's side of a lost slave with
//! the PD baseline and a second slave on another endpoint: the fade's length, zero f_ma in
//! Safe, Disengage with zero force while not engaged, the counts. This adds what a real
//! restart brings: the same endpoint (the master's Zenoh reconnects by itself), the H∞
//! controller, liveliness as the cause (the fault is `PeerLost`, seen sooner than any state
//! could go stale), and the new slave's own recording — it starts idle, is engaged by the
//! master's fresh Engage, and only then does the master's controller run again.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::*;
use teleop_protocol::{CommandMode, EventKind, FaultCode, MasterMode, SlaveMode};

const STALE_MS: f64 = 50.0;
const REARM_MS: f64 = 20.0;

fn engaged_after(m: &MasterData, t_ns: u64) -> usize {
    m.ticks
        .iter()
        .filter(|t| t.log_ns > t_ns && t.msg.mode == MasterMode::Engaged)
        .count()
}

fn ms(a: u64, b: u64) -> f64 {
    (a as f64 - b as f64) * 1e-6
}

/// Runs the master with a first slave, SIGKILLs it, restarts it on the same endpoint once the
/// master has faded out, runs 1 s engaged with it. Returns the directory and the kill time.
fn run_with_restart() -> (std::path::PathBuf, u64) {
    let dir = test_dir("slave-restart");
    let name = session("restart");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    scenario_file(&dir, 60.0);
    let mut first = spawn_slave(&name, &[ep.as_str()], &dir, "slave1", &[]);
    let mut master = spawn_endless_master(&name, &[ep.as_str()], &dir);
    poll(Duration::from_secs(60), "the master to engage", || {
        (engaged_after(&master_data(&dir)?, 0) >= 1000).then_some(())
    });
    let t_kill = sigkill(&mut first);
    poll(Duration::from_secs(10), "the master to fade out", || {
        let m = master_data(&dir)?;
        m.ticks
            .iter()
            .any(|t| t.log_ns > t_kill && t.msg.mode == MasterMode::Safe)
            .then_some(())
    });
    let mut second = spawn_slave(&name, &[ep.as_str()], &dir, "slave2", &[]);
    poll(
        Duration::from_secs(20),
        "1 s engaged with the new slave",
        || (engaged_after(&master_data(&dir)?, t_kill) >= 1000).then_some(()),
    );
    assert!(interrupt(&mut master, Duration::from_secs(5), "master-site").success());
    assert!(interrupt(&mut second, Duration::from_secs(5), "slave-site").success());
    (dir, t_kill)
}

#[test]
fn killed_slave_restarted_on_the_same_endpoint_is_reengaged_through_liveliness() {
    retry_if_host_stole(
        "killed_slave_restarted_on_the_same_endpoint_is_reengaged_through_liveliness",
        |_| killed_slave_restarted_on_the_same_endpoint_is_reengaged_through_liveliness_once(),
    );
}

fn killed_slave_restarted_on_the_same_endpoint_is_reengaged_through_liveliness_once() {
    let _guard = serial();
    let (dir, t_kill) = run_with_restart();
    let m = master_data(&dir).unwrap();
    let summary = json(&dir.join("master.json"));
    // Liveliness told the master: PeerLost, sooner than a state goes stale.
    let fault = m
        .events
        .iter()
        .find(|e| e.log_ns >= t_kill && e.msg.reason.as_str().starts_with("Engaged -> Fading"))
        .expect("a fault transition after the kill");
    assert_eq!(fault.msg.kind, EventKind::Transition);
    assert_eq!(fault.msg.fault, FaultCode::PeerLost, "{:?}", fault.msg);
    let noticed_ms = ms(fault.log_ns, t_kill);
    assert!(
        noticed_ms < STALE_MS,
        "liveliness took {noticed_ms:.1} ms (a stale state would have taken {STALE_MS} ms)"
    );
    assert!(
        summary["peer_disappearances"].as_u64().unwrap() >= 1,
        "{summary}"
    );
    assert_eq!(summary["engagements"], 2, "{summary}");
    assert_eq!(summary["faults"], 1, "{summary}");
    check_resumed_only_after_the_new_slave(&dir, &m, fault.log_ns, t_kill, noticed_ms);
}

/// The new slave idles until the master's fresh Engage reaches it; the master runs its
/// controller again only from a re-engage on the new slave's states.
fn check_resumed_only_after_the_new_slave(
    dir: &std::path::Path,
    m: &MasterData,
    fault_ns: u64,
    t_kill: u64,
    noticed_ms: f64,
) {
    // The new slave: idle from its first state until the master's Engage reaches it.
    let s2 = slave_data(dir, "slave2.mcap").unwrap();
    let first_state = s2.states.first().unwrap();
    assert_eq!(first_state.msg.mode, SlaveMode::Idle);
    assert_eq!(first_state.msg.applied_cmd_seq, 0);
    let engaged = s2
        .states
        .iter()
        .find(|x| x.msg.mode == SlaveMode::Engaged)
        .expect("the new slave engaged");
    assert!(s2.states.iter().all(|x| x.msg.mode != SlaveMode::Safe));
    // The master: no controller between the fault and the re-engage, which came only after
    // the new slave's idle states had been fresh for the re-arm time ...
    let after: Vec<_> = m.ticks.iter().filter(|t| t.log_ns >= fault_ns).collect();
    let re = after
        .iter()
        .position(|t| t.msg.mode == MasterMode::Engaged)
        .expect("re-engaged");
    assert!(after[..re]
        .iter()
        .all(|t| t.msg.mode != MasterMode::Engaged));
    let re_tick = after[re];
    assert!(
        ms(re_tick.log_ns, first_state.log_ns) >= REARM_MS,
        "re-engaged {:.1} ms after the new slave's first state",
        ms(re_tick.log_ns, first_state.log_ns)
    );
    let used = re_tick
        .msg
        .slave_state
        .expect("the state the re-engage used");
    assert_eq!(used.mode, SlaveMode::Idle);
    assert!(
        s2.states.iter().any(|x| x.msg == used),
        "the re-engage used {used:?}, not a state of the new slave"
    );
    // ... and the first command the new slave applied as Engage is the master's from its
    // re-engage tick on (never an Engage from before the kill).
    assert!(engaged.msg.applied_cmd_seq >= re_tick.msg.seq);
    let cmd = m
        .commands
        .iter()
        .find(|c| c.msg.seq == engaged.msg.applied_cmd_seq)
        .unwrap();
    assert_eq!(cmd.msg.mode, CommandMode::Engage);
    // ... and it applied the master's Engage commands from then on, one per tick: at least
    // 90 % of them, less the ticks the host took from either site (deadlines missed while the
    // loop was kept from running: a late slave tick finds the commands of the pause waiting
    // and applies the newest; a late master's commands bunch, and the newest wins too).
    let sent = m
        .commands
        .iter()
        .filter(|c| c.msg.seq >= re_tick.msg.seq && c.msg.mode == CommandMode::Engage)
        .count() as u64;
    let s2_summary = json(&dir.join("slave2.json"));
    let applied = s2_summary["commands_applied"].as_u64().unwrap();
    let host_took = host_took_ticks(&json(&dir.join("master.json")), &s2_summary);
    assert!(sent >= 1000, "{sent} Engage commands after the re-engage");
    assert!(
        (applied + host_took) as f64 >= 0.9 * sent as f64,
        "the new slave applied {applied} of {sent} Engage commands, the host took {host_took} \
         of the sites' ticks: {s2_summary}"
    );
    eprintln!(
        "killed at t0; PeerLost after {noticed_ms:.1} ms; new slave's first state at +{:.0} ms; \
         re-engaged at +{:.0} ms; new slave engaged at +{:.0} ms",
        ms(first_state.log_ns, t_kill),
        ms(re_tick.log_ns, t_kill),
        ms(engaged.log_ns, t_kill)
    );
}
