//! slave-site as a real process on loopback, driven by a real Zenoh session in the test: states
//! flow and echo the applied sequence; invalid commands are rejected, counted and recorded; the
//! watchdog ramps the force to zero in time; re-engaging works; bad input exits 2.

// Helpers outside #[test] functions may unwrap too: a failure there is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::*;
use teleop_protocol::{
    CdrMessage, CommandMode, EventKind, FaultCode, McapReader, Message, SessionName, SlaveMode,
    Topic,
};

const S: Duration = Duration::from_secs(1);

// Each timing-dependent test runs through `retry_if_host_stole`: its bounds (engaged states
// in half a second, the watchdog's reaction on the slave's clock) stay as strict, and a run
// that failed while the hypervisor stole the CPU is run again rather than failing a landing.

#[test]
fn states_flow_echo_the_applied_sequence_and_sigint_finishes_the_recording() {
    retry_if_host_stole(
        "states_flow_echo_the_applied_sequence_and_sigint_finishes_the_recording",
        |_| states_flow_echo_the_applied_sequence_and_sigint_finishes_the_recording_once(),
    );
}

fn states_flow_echo_the_applied_sequence_and_sigint_finishes_the_recording_once() {
    let dir = test_dir("flow");
    let master = Master::start("flow", 2);
    // The watchdog and age limit are not the subject here: long ones keep a starved thread (on
    // a loaded machine) from tripping them.
    let slave = Slave::start(
        &master,
        &dir,
        FREE_SCENARIO,
        &["--watchdog-ms", "2000", "--max-command-age-ms", "2000"],
    );
    let first = master.last_state().unwrap().state;
    assert_eq!((first.mode, first.applied_cmd_seq), (SlaveMode::Idle, 0));

    master.set(Some(CommandMode::Engage), 1.8);
    let engaged = master
        .wait_state(2 * S, |s| s.mode == SlaveMode::Engaged)
        .expect("never engaged");
    // Half a second of engaged states.
    assert!(eventually(2 * S, || master.last_state().unwrap().at
        >= engaged.at + Duration::from_millis(500)));
    let sent = master.seq.load(std::sync::atomic::Ordering::Acquire);
    let states = master.states();
    let engaged_states: Vec<_> = states
        .iter()
        .filter(|g| g.state.mode == SlaveMode::Engaged)
        .collect();
    assert!(
        engaged_states.len() > 300,
        "{} engaged states",
        engaged_states.len()
    );
    // In order; a state may be dropped (latest-value streams drop rather than wait) but the
    // summary's count below bounds how many.
    for w in engaged_states.windows(2) {
        let (a, b) = (&w[0].state, &w[1].state);
        assert!(b.seq > a.seq, "states reordered on loopback");
        assert!(b.applied_cmd_seq >= a.applied_cmd_seq, "echo went back");
    }
    let last = engaged_states.last().unwrap().state;
    assert!(last.applied_cmd_seq >= 1 && last.applied_cmd_seq <= sent);
    assert_eq!(last.f_sa_applied.as_slice(), &[1.8, 1.8]);
    assert_eq!(last.fault, FaultCode::None);
    // Free slave under 1.8 N settles toward 1.8/180 = 10 mm (its local P loop).
    assert!(
        (last.x_s.as_slice()[0] - 0.01).abs() < 1e-3,
        "x_s = {:?}",
        last.x_s
    );

    let ended = slave.interrupt();
    assert!(ended.status.success(), "{}", ended.stderr);
    let summary = ended.summary();
    assert_eq!(summary["ended_by"], "stopped");
    assert_eq!(summary["rejected_total"], 0);
    assert_eq!(summary["watchdog_trips"], 0);
    let states_sent = summary["states_sent"].as_u64().unwrap();
    let applied = summary["commands_applied"].as_u64().unwrap();
    // The test's publisher keeps going while the slave runs: compare with everything it had
    // sent by the time the slave stopped, not with the count taken before the checks above.
    let sent_by_stop = master.seq.load(std::sync::atomic::Ordering::Acquire);
    // Over 300 applied, counting the ticks the host took (a late tick applies the newest).
    let host_took = missed_not_running(&summary).unwrap();
    assert!(
        applied + host_took > 300 && applied <= sent_by_stop,
        "applied {applied} (the host took {host_took} ticks), sent by the stop {sent_by_stop}"
    );
    // Every state published was received (loopback, TCP).
    let received = master.states().len() as u64;
    assert!(
        received * 100 >= states_sent * 95,
        "{received} of {states_sent}"
    );

    // The recording is finished (summary written) and holds what was sent and received.
    let rec = McapReader::open(dir.join("slave.mcap"))
        .unwrap()
        .read_recovering();
    assert!(rec.truncated.is_none(), "{:?}", rec.truncated);
    let key = |t: Topic| t.key(&master.name);
    let rec_states = rec.on_topic(&key(Topic::State)).count() as u64;
    let rec_cmds = rec.on_topic(&key(Topic::Cmd)).count() as u64;
    assert_eq!(rec_states, states_sent);
    let received_cmds = summary["commands_received"].as_u64().unwrap();
    assert_eq!(rec_cmds, received_cmds);
    assert!(
        received_cmds * 100 >= sent * 95,
        "{received_cmds} of {sent} commands"
    );
    let stats = rec.metadata_named("teleop.stats").expect("no stats record");
    assert_eq!(
        stats.get("dropped").map(String::as_str),
        Some("0"),
        "{stats:?}"
    );
}

/// Three of each kind of bad command: stale, another session's, NaN, over the 10 N limit, two
/// axes for a one-axis slave, and bytes that are not a command.
fn bad_payloads(name: SessionName) -> Vec<Vec<u8>> {
    let other = "someone-else".parse().unwrap();
    let mut bad = Vec::new();
    for i in 0..3u64 {
        // Sent while the regular stream goes on: stale within the watchdog window.
        bad.push(command(name, 1 + i, CommandMode::Engage, &[0.0]).encode());
        bad.push(command(other, 1_000_000 + i, CommandMode::Engage, &[0.0]).encode());
        bad.push(command(name, 2_000_000 + i, CommandMode::Engage, &[f64::NAN]).encode());
        bad.push(command(name, 3_000_000 + i, CommandMode::Engage, &[10.5]).encode());
        bad.push(command(name, 4_000_000 + i, CommandMode::Engage, &[0.0, 0.0]).encode());
        bad.push(b"\x00\x01\x00\x00garbage".to_vec());
    }
    bad
}

/// The master engages again: Disengage until the slave is idle, then Engage with `force_n`
/// until it applies it. Returns the idle and the engaged state.
fn reengage(master: &Master, force_n: f64) -> (Got, Got) {
    master.set(Some(CommandMode::Disengage), 0.0);
    let idle = master
        .wait_state(2 * S, |s| s.mode == SlaveMode::Idle)
        .expect("disengage did not clear safe mode");
    assert_eq!(idle.state.fault, FaultCode::None);
    master.set(Some(CommandMode::Engage), force_n);
    let again = master
        .wait_state(2 * S, |s| {
            s.mode == SlaveMode::Engaged && s.f_sa_applied.as_slice() == [force_n]
        })
        .expect("did not re-engage");
    assert!(again.state.applied_cmd_seq > idle.state.applied_cmd_seq);
    (idle, again)
}

/// Every rejection is in the recording as a warning event; decodable ones also as commands.
fn check_recorded_rejections(recording: &std::path::Path, name: &SessionName) {
    let rec = McapReader::open(recording).unwrap().read_recovering();
    let events: Vec<_> = rec
        .on_topic(&Topic::Events.key(name))
        .filter_map(|m| match m.message {
            Message::Event(e) if e.kind == EventKind::Warning => Some(e),
            _ => None,
        })
        .collect();
    assert_eq!(events.len(), 18, "{events:?}");
    for (fault, n) in [
        (FaultCode::StaleSequence, 3),
        (FaultCode::WrongSession, 3),
        (FaultCode::NonFinite, 3),
        (FaultCode::ForceLimit, 3),
        (FaultCode::InvalidCommand, 6),
    ] {
        let got = events.iter().filter(|e| e.fault == fault).count();
        assert_eq!(got, n, "{fault:?}");
    }
    let nan_recorded = rec
        .on_topic(&Topic::Cmd.key(name))
        .filter(|m| matches!(m.message, Message::SlaveCommand(c) if c.f_sa.as_slice()[0].is_nan()))
        .count();
    assert_eq!(nan_recorded, 3);
}

#[test]
fn invalid_commands_are_rejected_counted_recorded_and_reengaging_works() {
    retry_if_host_stole(
        "invalid_commands_are_rejected_counted_recorded_and_reengaging_works",
        |_| invalid_commands_are_rejected_counted_recorded_and_reengaging_works_once(),
    );
}

fn invalid_commands_are_rejected_counted_recorded_and_reengaging_works_once() {
    let dir = test_dir("invalid");
    let master = Master::start("invalid", 1);
    // A long watchdog (not the subject here) keeps a starved test thread from tripping it.
    let slave = Slave::start(
        &master,
        &dir,
        FREE_SCENARIO,
        &[
            "--force-limit-n",
            "10",
            "--watchdog-ms",
            "2000",
            "--max-command-age-ms",
            "2000",
        ],
    );
    master.set(Some(CommandMode::Engage), 2.0);
    master
        .wait_state(2 * S, |s| s.mode == SlaveMode::Engaged)
        .expect("never engaged");
    master.inject(bad_payloads(master.name));
    let safe = master
        .wait_state(2 * S, |s| s.mode == SlaveMode::Safe)
        .expect("invalid input did not put the slave in safe mode");
    assert_ne!(safe.state.fault, FaultCode::None);
    // Engage keeps coming, but Safe is left only through Disengage then Engage: the next 100
    // states are all safe, at zero force.
    assert!(eventually(2 * S, || master.last_state().unwrap().state.seq
        >= safe.state.seq + 100));
    let after: Vec<_> = master
        .states()
        .into_iter()
        .filter(|g| g.state.seq > safe.state.seq)
        .collect();
    assert!(after.iter().all(|g| g.state.mode == SlaveMode::Safe));
    assert!(after
        .iter()
        .rev()
        .take(50)
        .all(|g| g.state.f_sa_applied.as_slice() == [0.0]));
    reengage(&master, 3.0);

    let ended = slave.stop();
    assert!(ended.status.success(), "{}", ended.stderr);
    let summary = ended.summary();
    let rejected = &summary["rejected"];
    for reason in [
        "stale_sequence",
        "wrong_session",
        "non_finite",
        "force_limit",
        "axis_count",
        "decode",
    ] {
        assert_eq!(rejected[reason], 3, "{reason}: {rejected}");
    }
    assert_eq!(rejected["too_old"], 0);
    assert_eq!(summary["rejected_total"], 18);
    assert_eq!(summary["final_mode"], "engaged");
    assert!(summary["safe_entries"].as_u64().unwrap() >= 1);
    // The log is rate-limited: at most one warning line per reason in this short run.
    let warnings = ended
        .stderr
        .lines()
        .filter(|l| l.contains("rejected command"))
        .count();
    assert!(warnings <= 6, "{warnings} warning lines:\n{}", ended.stderr);
    check_recorded_rejections(&dir.join("slave.mcap"), &master.name);
}

/// The states of the last watchdog trip before `seen`: from the first safe state after the
/// last engaged one, to the first at zero force. The ramp is linear and on the tick grid: each
/// carries `f0 · (1 − m/steps)` for a whole number m of periods since the trip, m at least the
/// states since then (more if the loop skipped a tick), rising to `steps`. Returns the zero
/// state.
fn check_ramp(states: &[Got], seen: &Got, f0: f64, steps: f64) -> Got {
    let upto: Vec<_> = states
        .iter()
        .filter(|g| g.state.seq <= seen.state.seq)
        .collect();
    let last_engaged = upto
        .iter()
        .rposition(|g| g.state.mode == SlaveMode::Engaged)
        .expect("never engaged");
    let after = &upto[last_engaged + 1..];
    let zero_at = after
        .iter()
        .position(|g| g.state.f_sa_applied.as_slice() == [0.0])
        .expect("no zero-force state");
    let ramp = &after[..=zero_at];
    assert!(ramp
        .iter()
        .all(|g| g.state.mode == SlaveMode::Safe && g.state.fault == FaultCode::CommandTimeout));
    // The trip tick still applies the full force (m = 0); skipped ticks under load may thin
    // out the states in between, but not their values.
    assert!(
        ramp.len() >= 2 && ramp.len() as f64 <= steps + 1.0,
        "{} ramp states",
        ramp.len()
    );
    assert_eq!(ramp[0].state.f_sa_applied.as_slice(), [f0]);
    let seq_trip = ramp[0].state.seq;
    let mut last_m = -1.0;
    for g in ramp {
        let f = g.state.f_sa_applied.as_slice()[0];
        let m = steps * (1.0 - f / f0);
        assert!(
            (m - m.round()).abs() < 1e-9,
            "f {f} is not on the ramp's grid"
        );
        let since = (g.state.seq - seq_trip) as f64;
        assert!(
            m.round() >= since && m > last_m,
            "f {f} at seq {}",
            g.state.seq
        );
        last_m = m;
    }
    assert_eq!(last_m.round(), steps);
    *ramp[zero_at]
}

/// From the slave's own recording, on its clock: with r the receipt of the last command before
/// the trip that ended in state `zero_seq`, returns (that state's stamp − r, the time it was
/// sent − r), ms. The stamp is the tick's deadline; it was sent after the force was applied.
/// Also the time the host held the slave's loop over that span, ms: the recorded states'
/// gaps beyond one period `ts_ms` (the loop sends a state every tick it runs), summed. On a
/// quiet host it is 0; under `teleop-steal`'s SCHED_FIFO spinners — CPU the hypervisor's steal
/// counter never sees — it is the bursts that landed on the loop.
fn slave_clock_ms(
    recording: &std::path::Path,
    name: &SessionName,
    zero_seq: u64,
    ts_ms: f64,
) -> (f64, f64, f64) {
    let rec = McapReader::open(recording).unwrap().read_recovering();
    let states: Vec<_> = rec
        .on_topic(&Topic::State.key(name))
        .filter_map(|m| match m.message {
            Message::SlaveState(s) if s.seq <= zero_seq => Some((s, m.log_time_ns)),
            _ => None,
        })
        .collect();
    let (zero, zero_sent) = *states.last().expect("zero-force state not recorded");
    assert_eq!(zero.seq, zero_seq);
    let last_engaged = states
        .iter()
        .rposition(|(s, _)| s.mode == SlaveMode::Engaged)
        .expect("never engaged in the recording");
    let trip_stamp = states[last_engaged + 1].0.slave_time_ns;
    let r = rec
        .on_topic(&Topic::Cmd.key(name))
        .map(|m| m.log_time_ns)
        .filter(|&t| t <= trip_stamp)
        .max()
        .expect("no command before the trip");
    let ms = |t: u64| (t - r) as f64 / 1e6;
    let sent: Vec<u64> = states.iter().map(|&(_, t)| t).filter(|&t| t >= r).collect();
    let held_ms = sent
        .windows(2)
        .map(|w| ((w[1] - w[0]) as f64 / 1e6 - ts_ms).max(0.0))
        .sum();
    (ms(zero.slave_time_ns), ms(zero_sent), held_ms)
}

#[test]
fn the_watchdog_ramps_the_force_to_zero_in_time_and_reengaging_works() {
    retry_if_host_stole(
        "the_watchdog_ramps_the_force_to_zero_in_time_and_reengaging_works",
        |_| the_watchdog_ramps_the_force_to_zero_in_time_and_reengaging_works_once(),
    );
}

fn the_watchdog_ramps_the_force_to_zero_in_time_and_reengaging_works_once() {
    let dir = test_dir("watchdog");
    let master = Master::start("watchdog", 1);
    // The default watchdog (50 ms) and ramp (20 ms); a long age limit (not the subject) keeps
    // a stalled loop on a loaded machine from rejecting a command as too old.
    let slave = Slave::start(
        &master,
        &dir,
        FREE_SCENARIO,
        &["--max-command-age-ms", "2000"],
    );
    let (watchdog_ms, ramp_ms, ts_ms) = (50.0, 20.0, 1.0);
    master.set(Some(CommandMode::Engage), 5.0);
    let engaged = master
        .wait_state(2 * S, |s| {
            s.mode == SlaveMode::Engaged && s.f_sa_applied.as_slice() == [5.0]
        })
        .expect("never engaged");
    assert!(eventually(2 * S, || master.last_state().unwrap().state.seq
        >= engaged.state.seq + 100));
    master.set(None, 0.0);
    let last_sent_ns = master
        .last_sent_ns
        .load(std::sync::atomic::Ordering::Acquire);
    let seen = master
        .wait_state(2 * S, |s| {
            s.mode == SlaveMode::Safe && s.f_sa_applied.as_slice() == [0.0]
        })
        .expect("the force never reached zero");
    let zero = check_ramp(&master.states(), &seen, 5.0, ramp_ms / ts_ms);
    reengage(&master, -4.0);
    let ended = slave.stop();
    assert!(ended.status.success(), "{}", ended.stderr);
    let summary = ended.summary();
    assert!(summary["watchdog_trips"].as_u64().unwrap() >= 1);
    assert_eq!(summary["rejected_total"], 0);
    // The bound, on the slave's clock: from the last command received to the state that
    // carries zero force, sent after the force was applied.
    let (stamp_ms, sent_ms, held_ms) =
        slave_clock_ms(&dir.join("slave.mcap"), &master.name, zero.state.seq, ts_ms);
    // Plus the time the host held the loop in between, as in the outage scenario (issue 17):
    // a held loop can neither trip nor ramp.
    let bound_ms = watchdog_ms + ramp_ms + 2.0 * ts_ms + held_ms;
    assert!(
        sent_ms <= bound_ms,
        "zero force sent {sent_ms:.3} ms after the last command (bound {bound_ms:.3}, of which \
         the host held the loop {held_ms:.3})"
    );
    // Not early either: the trip's deadline is past the watchdog, the ramp lasts 20 periods.
    assert!(
        stamp_ms > watchdog_ms + ramp_ms,
        "zero force stamped at {stamp_ms:.3} ms"
    );
    let test_ms = ((zero.at - master.t0).as_nanos() as f64 - last_sent_ns as f64) / 1e6;
    eprintln!(
        "watchdog + ramp: zero force stamped {stamp_ms:.2} ms and sent {sent_ms:.2} ms after the \
         last command received (slave clock; the host held the loop {held_ms:.2} ms of it); \
         received {test_ms:.2} ms after the last sent (test clock)"
    );
}

#[test]
fn the_master_vanishing_puts_the_slave_in_safe_mode_before_the_watchdog() {
    retry_if_host_stole(
        "the_master_vanishing_puts_the_slave_in_safe_mode_before_the_watchdog",
        |_| the_master_vanishing_puts_the_slave_in_safe_mode_before_the_watchdog_once(),
    );
}

fn the_master_vanishing_puts_the_slave_in_safe_mode_before_the_watchdog_once() {
    let dir = test_dir("lost");
    let mut master = Master::start("lost", 1);
    // A long watchdog: what trips here must be the liveliness token going, not silence.
    let slave = Slave::start(
        &master,
        &dir,
        FREE_SCENARIO,
        &["--watchdog-ms", "5000", "--max-command-age-ms", "5000"],
    );
    master.set(Some(CommandMode::Engage), 2.0);
    master
        .wait_state(2 * S, |s| s.mode == SlaveMode::Engaged)
        .expect("never engaged");
    let killed = std::time::Instant::now();
    master.kill();
    let safe = master
        .wait_state(2 * S, |s| s.mode == SlaveMode::Safe)
        .expect("the slave did not notice the master leaving");
    assert_eq!(safe.state.fault, FaultCode::PeerLost);
    let ms = safe.at.saturating_duration_since(killed).as_secs_f64() * 1e3;
    eprintln!("master gone: safe state received {ms:.2} ms after its session closed");
    master
        .wait_state(2 * S, |s| s.f_sa_applied.as_slice() == [0.0])
        .expect("the force did not ramp to zero");
    let ended = slave.stop();
    assert!(ended.status.success(), "{}", ended.stderr);
    let summary = ended.summary();
    assert_eq!(summary["watchdog_trips"], 0);
    assert_eq!(summary["peer_disappearances"], 1);
    assert_eq!(summary["final_mode"], "safe");
}

#[test]
fn a_bad_playout_margin_exits_2_naming_the_flag() {
    let dir = test_dir("bad-playout");
    let good = write_scenario(&dir, FREE_SCENARIO);
    // The last: not below the watchdog (50 ms) less a period, so every command would be
    // released too late.
    for value in ["-1", "soon", "nan", "49.5"] {
        let out = slave_command()
            .arg("--scenario")
            .arg(&good)
            .args(["--playout-ms", value])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{value}: {err}");
        assert!(err.contains("--playout-ms"), "{value}: {err}");
    }
}

#[test]
fn bad_input_exits_2_naming_the_field_and_a_busy_endpoint_is_named() {
    let dir = test_dir("bad");
    let bad = FREE_SCENARIO.replace(
        "kind = \"free\"",
        "kind = \"wall\"\nposition_m = 0.0\nstiffness_n_per_m = -5.0",
    );
    let scenario = write_scenario(&dir, &bad);
    let out = slave_command()
        .arg("--scenario")
        .arg(&scenario)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("environment.stiffness_n_per_m") && err.contains("--scenario"),
        "{err}"
    );

    let unknown = write_scenario(&dir, &FREE_SCENARIO.replace("duration_s", "durations_s"));
    let out = slave_command()
        .arg("--scenario")
        .arg(&unknown)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("durations_s"));

    let good = write_scenario(&dir, FREE_SCENARIO);
    for (flag, value) in [
        ("--axes", "7"),
        ("--watchdog-ms", "0"),
        ("--ts", "nan"),
        ("--session", "a/b"),
    ] {
        let out = slave_command()
            .arg("--scenario")
            .arg(&good)
            .args([flag, value])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag}: {err}");
        assert!(err.contains(flag), "{flag}: {err}");
    }
    let out = slave_command()
        .arg("--scenario")
        .arg(&good)
        .args(["--watchdog-ms", "1.5"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--watchdog-ms"));

    let bad_config = dir.join("zenoh.json5");
    std::fs::write(&bad_config, "{ mode: \"peer\", listen: { endpoints: 7 } }").unwrap();
    let out = slave_command()
        .arg("--scenario")
        .arg(&good)
        .arg("--config")
        .arg(&bad_config)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--config") && err.contains("zenoh.json5"),
        "{err}"
    );

    let held = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", held.local_addr().unwrap().port());
    let out = slave_command()
        .arg("--scenario")
        .arg(&good)
        .args(["--listen", &endpoint, "--duration-s", "1"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&endpoint) && err.to_lowercase().contains("in use"),
        "{err}"
    );
}
