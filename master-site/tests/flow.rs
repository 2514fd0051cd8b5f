//! Commands and states flow between the real binaries over loopback Zenoh, and each site's
//! recording holds at least 95 % of the messages it sent and received; their JSON summaries
//! state the loops' timing under the same keys.

// Helpers outside #[test] functions may unwrap too: a failure there is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::*;

#[test]
fn commands_and_states_flow_and_recordings_hold_95_percent() {
    retry_if_host_stole(
        "commands_and_states_flow_and_recordings_hold_95_percent",
        |_| commands_and_states_flow_and_recordings_hold_95_percent_once(),
    );
}

fn commands_and_states_flow_and_recordings_hold_95_percent_once() {
    // A run the host stalled (a fault on a 50 ms timeout) is repeated, not excused.
    let ((), dir) = run_unstalled("flow", |dir| {
        let (name, port) = (session("flow"), free_port());
        scenario_file(dir, 2.0);
        let mut slave = spawn_slave(&name, port, dir, &[]);
        let mut master = spawn_master(
            &name,
            port,
            dir,
            &["--controller-kind", "pd", "--duration-s", "2"],
        );
        let status = wait_exit(&mut master, Duration::from_secs(20), "master-site run");
        assert!(status.success(), "master-site run failed: {status}");
        assert!(interrupt(&mut slave, Duration::from_secs(5), "slave-site").success());
    });

    let m_sum = json(&dir.join("master.json"));
    let s_sum = json(&dir.join("slave.json"));
    // Both sites state their loops' timing in one schema, key for key (issue 15 §3).
    assert_loop_timing_keys_agree(&m_sum, &s_sum);
    let ticks = m_sum["loop_timing"]["ticks"].as_u64().unwrap();
    let sent = m_sum["commands_sent"].as_u64().unwrap();
    // 2 s of scenario after engaging at 1 kHz, plus the wait to engage and the fade-out: a tick
    // for every deadline but those the host made the loop skip while it was kept from running
    // (the ticker tells them from overruns of the loop's own work by its thread CPU clock).
    let master_skipped = m_sum["loop_timing"]["deadlines_skipped_not_running"]
        .as_u64()
        .unwrap();
    assert!(
        ticks + master_skipped >= 2000,
        "ticks {ticks}, deadlines skipped while not running {master_skipped}"
    );
    assert_eq!(sent, ticks, "one command per tick");
    let states_sent = s_sum["states_sent"].as_u64().unwrap();
    let received_by_slave = s_sum["commands_received"].as_u64().unwrap();
    assert!(
        received_by_slave as f64 >= 0.95 * sent as f64,
        "slave got {received_by_slave} of {sent}"
    );
    assert_eq!(s_sum["rejected_total"].as_u64(), Some(0));
    assert_eq!(m_sum["faults"].as_u64(), Some(0), "{m_sum}");

    let m = MasterData::from_recording(&read_recording(&dir.join("master.mcap")).unwrap());
    let s = SlaveData::from_recording(&read_recording(&dir.join("slave.mcap")).unwrap());
    let pct = |have: usize, of: u64| have as f64 / of.max(1) as f64;
    // Master recording: its commands, its per-tick states, the slave states it accepted.
    assert!(
        pct(m.commands.len(), sent) >= 0.95,
        "master.mcap commands {} of {sent}",
        m.commands.len()
    );
    assert!(
        pct(m.ticks.len(), ticks) >= 0.95,
        "master.mcap ticks {} of {ticks}",
        m.ticks.len()
    );
    let accepted = m_sum["states_received"].as_u64().unwrap();
    // The slave publishes every tick of its own: about one state per master tick arrives, but
    // for the ticks the host made the slave skip.
    let slave_skipped = s_sum["loop_timing"]["deadlines_skipped_not_running"]
        .as_u64()
        .unwrap();
    assert!(
        (accepted + slave_skipped) as f64 >= 0.95 * ticks as f64,
        "{accepted} states in {ticks} ticks; the host made the slave skip {slave_skipped}"
    );
    assert!(
        pct(m.states.len(), accepted) >= 0.95,
        "master.mcap states {} of {accepted}",
        m.states.len()
    );
    // Slave recording: the commands it received and the states it sent.
    assert!(pct(s.commands.len(), received_by_slave) >= 0.95);
    assert!(
        pct(s.states.len(), states_sent) >= 0.95,
        "slave.mcap states {} of {states_sent}",
        s.states.len()
    );
    // The states echo the commands: the slave applied what the master sent.
    let last_echo = m
        .states
        .iter()
        .map(|x| x.msg.applied_cmd_seq)
        .max()
        .unwrap();
    assert!(
        last_echo + 100 >= sent,
        "last echoed command {last_echo} of {sent}"
    );
}
