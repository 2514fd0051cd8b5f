//! Killing the master (SIGKILL: no clean stop, no Disengage) puts the slave in safe mode
//! within its watchdog (50 ms) plus two periods, measured on the slave's own clock from its
//! recording: the receipt time of the last command to the first state reporting Safe.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::*;
use teleop_protocol::{EventKind, FaultCode, SlaveMode};

const WATCHDOG_MS: f64 = 50.0;
const TS_MS: f64 = 1.0;

fn slave_engaged_for(dir: &std::path::Path, min_states: usize) -> Option<()> {
    let rec = read_recording(&dir.join("slave.mcap")).ok()?;
    let s = SlaveData::from_recording(&rec);
    let engaged = s
        .states
        .iter()
        .filter(|x| x.msg.mode == SlaveMode::Engaged)
        .count();
    (engaged >= min_states).then_some(())
}

#[test]
fn killed_master_puts_the_slave_in_safe_mode_within_watchdog_plus_two_periods() {
    retry_if_host_stole(
        "killed_master_puts_the_slave_in_safe_mode_within_watchdog_plus_two_periods",
        |_| killed_master_puts_the_slave_in_safe_mode_within_watchdog_plus_two_periods_once(),
    );
}

fn killed_master_puts_the_slave_in_safe_mode_within_watchdog_plus_two_periods_once() {
    // A run in which the host held a site beyond SITE_STALL_LIMIT_MS says nothing about the
    // watchdog (the slave's own tick was late): repeated, up to `STALL_ATTEMPTS` runs.
    let ((), dir) = run_unstalled("kill-master", |dir| {
        let (name, port) = (session("kill"), free_port());
        scenario_file(dir, 30.0);
        let mut slave = spawn_slave(&name, port, dir, &["--watchdog-ms", "50"]);
        let mut master = spawn_master(
            &name,
            port,
            dir,
            &["--controller-kind", "pd", "--duration-s", "inf"],
        );
        // The slave's recording is flushed every 500 ms: wait until it shows 300 engaged ticks.
        poll(Duration::from_secs(10), "the slave to engage", || {
            slave_engaged_for(dir, 300)
        });
        master.kill().unwrap();
        master.wait().unwrap();
        poll(
            Duration::from_secs(5),
            "a safe state in the slave's recording",
            || {
                let s = SlaveData::from_recording(&read_recording(&dir.join("slave.mcap")).ok()?);
                s.states
                    .iter()
                    .any(|x| x.msg.mode == SlaveMode::Safe)
                    .then_some(())
            },
        );
        assert!(interrupt(&mut slave, Duration::from_secs(5), "slave-site").success());
    });

    let s = SlaveData::from_recording(&read_recording(&dir.join("slave.mcap")).unwrap());
    let last_cmd_ns = s.commands.last().unwrap().log_ns;
    let safe = s
        .states
        .iter()
        .find(|x| x.log_ns >= last_cmd_ns && x.msg.mode == SlaveMode::Safe)
        .expect("a safe state after the last command");
    let after_ms = (safe.log_ns - last_cmd_ns) as f64 * 1e-6;
    // Liveliness may win the race (the TCP link of a killed process closes at once): either
    // cause is a correct fall to safe mode.
    assert!(
        matches!(
            safe.msg.fault,
            FaultCode::CommandTimeout | FaultCode::PeerLost
        ),
        "fault {:?}",
        safe.msg.fault
    );
    assert!(
        after_ms <= WATCHDOG_MS + 2.0 * TS_MS,
        "safe {after_ms:.2} ms after the last command (limit {} ms)",
        WATCHDOG_MS + 2.0 * TS_MS
    );
    // Until then it stayed engaged, and the transition is recorded as a fault event.
    let before: Vec<_> = s
        .states
        .iter()
        .filter(|x| x.log_ns < safe.log_ns && x.log_ns >= last_cmd_ns)
        .collect();
    assert!(before.iter().all(|x| x.msg.mode == SlaveMode::Engaged));
    assert!(s
        .events
        .iter()
        .any(|e| e.msg.kind == EventKind::Fault && e.msg.fault == safe.msg.fault));
    eprintln!(
        "slave safe {after_ms:.2} ms after the last command ({:?})",
        safe.msg.fault
    );
}
