//! `master-site demo` end to end: both sites, the design (under a second in release),
//! recordings, report and plots; the report holds every required key.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::process::Command;
use std::time::Instant;

use common::*;

const KEYS: [&str; 10] = [
    "rtt_ms",
    "loop_period_us",
    "deadline_misses",
    "commands_sent",
    "states_received",
    "rejected_messages",
    "watchdog_trips",
    "position_tracking_rms_m",
    "force_scale_achieved",
    "transport_rtt_ms",
];

/// The demos of this file run one at a time: two at once on two cores would measure each
/// other (the jittery one counts samples the machine delayed).
static ONE_DEMO: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_demo() -> std::sync::MutexGuard<'static, ()> {
    ONE_DEMO
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[test]
fn demo_runs_end_to_end_and_writes_every_file() {
    retry_if_host_stole("demo_runs_end_to_end_and_writes_every_file", |_| {
        demo_runs_end_to_end_and_writes_every_file_once()
    });
}

fn demo_runs_end_to_end_and_writes_every_file_once() {
    let _one = one_demo();
    let _ = slave_bin();
    let out = test_dir("demo");
    let t0 = Instant::now();
    let o = Command::new(master_bin())
        .args([
            "demo",
            "--duration-s",
            "3",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let elapsed = t0.elapsed();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "demo failed: {}\n{stdout}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(elapsed.as_secs_f64() < 15.0, "demo took {elapsed:?}");
    for f in [
        "master.mcap",
        "slave.mcap",
        "report.json",
        "run-summaries.json",
        "positions.png",
        "positions.svg",
        "forces.png",
        "forces.svg",
        "rtt_histogram.png",
        "rtt_histogram.svg",
        "loop_period_histogram.png",
        "loop_period_histogram.svg",
    ] {
        let p = out.join(f);
        assert!(
            p.is_file() && std::fs::metadata(&p).unwrap().len() > 0,
            "{f} missing or empty"
        );
    }
    let r = json(&out.join("report.json"));
    for k in KEYS {
        assert!(r.get(k).is_some(), "report.json lacks {k}: {r}");
    }
    for k in ["p50", "p99", "max"] {
        assert!(r["rtt_ms"][k].as_f64().unwrap() > 0.0);
        assert!(r["loop_period_us"][k].as_f64().unwrap() > 0.0);
    }
    a_command_per_tick_and_a_tick_per_deadline(&r, &json(&out.join("run-summaries.json")));
    assert!(r["position_tracking_rms_m"].as_f64().unwrap().is_finite());
    assert!(
        stdout.contains("round trip") && stdout.contains("report.json"),
        "{stdout}"
    );
    // `report` recomputes the same numbers from the recordings.
    let again = out.join("again");
    let o = Command::new(master_bin())
        .args(["report", out.join("master.mcap").to_str().unwrap()])
        .args([
            "--slave",
            out.join("slave.mcap").to_str().unwrap(),
            "--out",
            again.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(json(&again.join("report.json")), r);
}

/// 10 ± 3 ms each way through linkem: the demo turns the playout buffer on (2·3 + 5 ms) on
/// both sites and designs for the delay it makes; the loop then sees a constant delay, where
/// the link's would spread over the 12 ms its jitter spans both ways.
#[test]
fn demo_over_a_jittery_link_buffers_to_a_constant_delay() {
    retry_if_host_stole(
        "demo_over_a_jittery_link_buffers_to_a_constant_delay",
        |_| demo_over_a_jittery_link_buffers_to_a_constant_delay_once(),
    );
}

fn demo_over_a_jittery_link_buffers_to_a_constant_delay_once() {
    let _one = one_demo();
    let _ = slave_bin();
    let out = test_dir("demo-jitter");
    let o = Command::new(master_bin())
        .args(["demo", "--duration-s", "2", "--quiet", "--out"])
        .arg(&out)
        .args(["--delay-ms", "10", "--jitter-ms", "3"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "demo failed: {stderr}");
    assert!(
        stderr.contains("10 ± 3 ms each way") && stderr.contains("designed for 18 ms"),
        "{stderr}"
    );
    let sums = json(&out.join("run-summaries.json"));
    let mut delayed_by_host = 0;
    for (site, p, direction) in [
        ("master", &sums["master"]["playout"], "b_to_a"),
        ("slave", &sums["slave"]["playout"], "a_to_b"),
    ] {
        assert_eq!(p["margin_ms"].as_f64(), Some(11.0), "{site}: {p}");
        let (released, late) = (p["released"].as_u64().unwrap(), p["late"].as_u64().unwrap());
        let host = machine_delayed(&sums, direction);
        delayed_by_host += host;
        eprintln!("{site}: {late} late of {released} released; the host delayed {host}");
        // Released: one per tick of the 2 s, less the ticks the host took from the receiver.
        assert!(released + host >= 1900, "{site}: {p}");
        // Late: the link's jitter never exceeds the margin, so late samples are the host's
        // (a stall beyond the margin), 5 % of them and those the host measurably delayed.
        assert!(late * 20 <= released + 20 * host, "{site}: {p}");
    }
    assert_eq!(
        sums["master"]["faults"].as_u64(),
        Some(0),
        "{}",
        sums["master"]
    );
    let m = MasterData::from_recording(&read_recording(&out.join("master.mcap")).unwrap());
    let k0 = m
        .ticks
        .iter()
        .find(|t| t.msg.mode == teleop_protocol::MasterMode::Engaged)
        .unwrap()
        .msg
        .seq;
    // From 0.5 s after engaging (the floor has seen the bottom of the jitter by then).
    let delays = loop_delay_histogram(&m, k0 + 500);
    eprintln!("loop delay histogram (samples: ticks): {delays:?}");
    let total: usize = delays.values().sum();
    let best_two = delays
        .iter()
        .map(|(d, n)| n + delays.get(&(d + 1)).copied().unwrap_or(0))
        .max()
        .unwrap();
    // Each sample or tick the host delayed can put one tick's delay off the constant.
    assert!(
        best_two as f64 + delayed_by_host as f64 >= 0.95 * total as f64,
        "the loop delay is not constant to a sample ({delayed_by_host} samples and ticks \
         delayed by the host): {delays:?}"
    );
}

/// One command per tick, and a tick for every deadline of the 3 s scenario but those the host
/// took: deadlines skipped while the loop's thread was kept from running (a quiet host takes
/// none, and the bound is then the 3000 it always was). The two sites' summaries state their
/// loops' timing under the same keys.
fn a_command_per_tick_and_a_tick_per_deadline(r: &serde_json::Value, sums: &serde_json::Value) {
    let m = &sums["master"];
    assert_loop_timing_keys_agree(m, &sums["slave"]);
    let t = &m["loop_timing"];
    assert_eq!(
        m["commands_sent"], t["ticks"],
        "a tick sent no command: {m}"
    );
    let taken = t["deadlines_skipped_not_running"].as_u64().unwrap();
    assert!(
        r["commands_sent"].as_u64().unwrap() + taken >= 3000,
        "{} commands, the host took {taken} deadlines: {m}",
        r["commands_sent"]
    );
}

/// Samples of one direction (`a_to_b`: master → slave, `b_to_a`: slave → master) that the host
/// measurably delayed, from the run's own counts: deadlines either site's loop skipped while
/// kept from running (a paused sender stamps nothing; a paused receiver stamps arrivals late)
/// and packets linkem released more than 0.5 ms late (linkem itself held). On a quiet host
/// all are 0.
fn machine_delayed(sums: &serde_json::Value, direction: &str) -> u64 {
    let skipped = |site: &str| {
        sums[site]["loop_timing"]["deadlines_skipped_not_running"]
            .as_u64()
            .unwrap()
    };
    let (master, slave) = (skipped("master"), skipped("slave"));
    let link = sums["link"][direction]["release_late_over_500us"]
        .as_u64()
        .unwrap();
    master + slave + link
}

#[test]
fn bad_jitter_or_playout_names_the_flag_and_exits_2() {
    for (flags, named) in [
        (["--jitter-ms", "-1"], "--jitter-ms"),
        (["--jitter-ms", "nan"], "--jitter-ms"),
        (["--playout-ms", "soon"], "--playout-ms"),
        // Beyond the master's --stale-ms (50 ms) less a period.
        (["--playout-ms", "60"], "--playout-ms"),
    ] {
        let out = test_dir("demo-bad-jitter");
        let o = Command::new(master_bin())
            .args(["demo", "--duration-s", "1", "--quiet", "--out"])
            .arg(&out)
            .args(flags)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {stderr}");
        assert!(stderr.contains(named), "{flags:?}: {stderr}");
    }
}

#[test]
fn bad_scenario_names_the_field_and_exits_2() {
    let dir = test_dir("bad-scenario");
    let p = dir.join("bad.toml");
    std::fs::write(&p, "duration_s = -1.0\n[operator]\nmode = \"force\"\nforce = [[0.0, 1.0]]\n[environment]\nkind = \"free\"\n").unwrap();
    let o = Command::new(master_bin())
        .args([
            "run",
            "--controller-kind",
            "pd",
            "--scenario",
            p.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("duration_s"), "{err}");
    let o = Command::new(master_bin())
        .args(["demo", "--scenario", "nowhere"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--scenario"));
}
