//! `master-site demo` end to end: both sites, the design (under a second in release),
//! recordings, report and plots; the report holds every required key.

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

#[test]
fn demo_runs_end_to_end_and_writes_every_file() {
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
    assert!(r["commands_sent"].as_u64().unwrap() >= 3000);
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
