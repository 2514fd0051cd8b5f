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
    // ... and it applied the master's Engage commands from then on: every one reached it, and
    // every tick applied the newest command that had been waiting a full period or more. (Not
    // "one command per tick": two 1 kHz loops on their own schedules alias — when a command's
    // arrival falls at the slave's tick, jitter puts two in one period and none in the next,
    // and the newest wins.) A tick the host held may find an older one: at most the ticks the
    // host took from either site.
    check_every_command_reached(m, &s2, re_tick.msg.seq);
    let s2_summary = json(&dir.join("slave2.json"));
    let host_took = host_took_ticks(&json(&dir.join("master.json")), &s2_summary);
    let (checked, stale) = stale_ticks(&s2, engaged.msg.seq);
    assert!(checked >= 1000, "{checked} engaged ticks of the new slave");
    assert!(
        stale.len() as u64 <= host_took,
        "{} of {checked} ticks applied a command older than one waiting a period, the host took \
         {host_took} of the sites' ticks; first: {:?}",
        stale.len(),
        &stale[..stale.len().min(5)]
    );
    eprintln!(
        "killed at t0; PeerLost after {noticed_ms:.1} ms; new slave's first state at +{:.0} ms; \
         re-engaged at +{:.0} ms; new slave engaged at +{:.0} ms; {} of {checked} ticks stale",
        ms(first_state.log_ns, t_kill),
        ms(re_tick.log_ns, t_kill),
        ms(engaged.log_ns, t_kill),
        stale.len()
    );
}

/// Every Engage command the master sent from its re-engage tick `from_seq` on reached the new
/// slave (reliable Zenoh over loopback; a silent drop in Zenoh's queues shows here).
fn check_every_command_reached(m: &MasterData, s2: &SlaveData, from_seq: u64) {
    let sent: Vec<u64> = m
        .commands
        .iter()
        .filter(|c| c.msg.seq >= from_seq && c.msg.mode == CommandMode::Engage)
        .map(|c| c.msg.seq)
        .collect();
    assert!(
        sent.len() >= 1000,
        "{} Engage commands after the re-engage",
        sent.len()
    );
    let received: std::collections::BTreeSet<u64> = s2.commands.iter().map(|c| c.msg.seq).collect();
    let lost: Vec<u64> = sent
        .iter()
        .copied()
        .filter(|s| !received.contains(s))
        .collect();
    assert!(
        lost.is_empty(),
        "the new slave never received commands {lost:?} of {}..={}",
        sent[0],
        sent[sent.len() - 1]
    );
}

/// The slave's engaged ticks from state `from_seq` on, and those (state seq, applied seq,
/// newest waiting seq) whose applied command was older than the newest one it had received a
/// full period before the tick's deadline (arrival and deadline are both on the slave's clock).
fn stale_ticks(s: &SlaveData, from_seq: u64) -> (usize, Vec<(u64, u64, u64)>) {
    const PERIOD_NS: u64 = 1_000_000;
    let mut arrivals: Vec<(u64, u64)> = s
        .commands
        .iter()
        .filter(|c| c.msg.mode == CommandMode::Engage)
        .map(|c| (c.log_ns, c.msg.seq))
        .collect();
    arrivals.sort_unstable();
    let (mut next, mut newest, mut checked, mut stale) = (0, 0, 0, Vec::new());
    for st in s.states.iter().filter(|x| x.msg.seq >= from_seq) {
        if st.msg.mode != SlaveMode::Engaged {
            continue;
        }
        let waited_since = st.msg.slave_time_ns.saturating_sub(PERIOD_NS);
        while next < arrivals.len() && arrivals[next].0 <= waited_since {
            newest = newest.max(arrivals[next].1);
            next += 1;
        }
        checked += 1;
        if st.msg.applied_cmd_seq < newest {
            stale.push((st.msg.seq, st.msg.applied_cmd_seq, newest));
        }
    }
    (checked, stale)
}
