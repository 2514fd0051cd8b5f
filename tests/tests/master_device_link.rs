//! The master site driving a device in another process over the teleop device link (issue 10;
//! `docs/device-link.md`): `deploy/devices/emulated_device.py` — Python, standard library
//! only, sharing no code with the sites — is the master device with a scripted hand, and
//! `master-site demo --master-device udp:…` runs the session through it.
//!
//! - The loop closes through the device process as through the simulated master: the same
//!   hand force script (the scenario's `operator.force` against the device's `--hand-force`,
//!   both starting at the first engage) tracks within ±25 % of the simulated run (the device
//!   integrates semi-implicit Euler at its own 1 kHz, not RK4 on the site's tick; a reading is
//!   up to a period old; its script starts at the first force it receives, a period or two
//!   after the engage. A link that applied no force, or read no motion, leaves tracking at the
//!   size of the master's whole motion).
//! - The operator's enable released while engaged: the master fades (a release, not a fault),
//!   disengages the slave, and re-engages once it is pressed again.
//! - The device process SIGKILLed: the master fades with a device fault within the device
//!   timeout (20 ms) plus two periods of the last reading, and disengages the slave.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::devices::{assert_succeeded, tracking_m};
use common::*;
use teleop_protocol::{CommandMode, EventKind, FaultCode, MasterMode, SlaveMode};

/// The hand's force, N against s from the first engage: push into the wall, hold, pull back.
const HAND: [[f64; 2]; 6] = [
    [0.0, 0.0],
    [0.5, 2.0],
    [1.5, 2.0],
    [2.0, -2.0],
    [2.5, -2.0],
    [3.0, 0.0],
];

/// The demo's wall and devices with `HAND` as the operator (format: teleop_synth's Scenario).
fn scenario(dir: &Path) -> PathBuf {
    let points: Vec<String> = HAND.iter().map(|[t, f]| format!("[{t}, {f}]")).collect();
    let text = format!(
        "duration_s = 3.0\nforce_limit_n = 50.0\n\n[operator]\nmode = \"force\"\nforce = [{}]\n\n\
         [environment]\nkind = \"wall\"\nposition_m = 0.0002\nstiffness_n_per_m = 3000.0\n\
         damping_n_s_per_m = 2.0\n\n[master]\nmass_kg = 0.8\ndamping_n_s_per_m = 33.6\n\
         stiffness_n_per_m = 720.0\n\n[slave]\nmass_kg = 0.2\ndamping_n_s_per_m = 8.4\n\
         stiffness_n_per_m = 180.0\n",
        points.join(", ")
    );
    let path = dir.join("hand.toml");
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(&path, text).unwrap();
    path
}

/// The Python device as the scenario's master, its hand scripted as `HAND`.
fn spawn_device(port: u16, extra: &[&str]) -> Child {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/devices/emulated_device.py");
    let hand: Vec<String> = HAND.iter().map(|[t, f]| format!("{t}:{f}")).collect();
    Command::new("python3")
        .arg(script)
        .args(["--site", &format!("127.0.0.1:{port}"), "--rate-hz", "1000"])
        .args([
            "--mass-kg",
            "0.8",
            "--damping",
            "33.6",
            "--stiffness",
            "720",
        ])
        .args(["--report", "hand", "--hand-force", &hand.join(",")])
        .args(["--duration-s", "40"])
        .args(extra)
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3 runs deploy/devices/emulated_device.py")
}

/// The demo on `HAND`'s scenario (written into `out`).
fn demo(out: &Path, secs: &str, extra: &[&str]) -> std::process::Output {
    let scenario = scenario(out);
    let mut args = vec!["--scenario", scenario.to_str().unwrap()];
    args.extend_from_slice(extra);
    common::devices::demo(out, secs, &args)
}

fn master_summary(out: &Path) -> serde_json::Value {
    json(&out.join("run-summaries.json"))["master"].clone()
}

/// Waits until the master's recording (read while it is written) shows an engaged tick.
fn wait_engaged(out: &Path, limit: Duration) {
    let start = std::time::Instant::now();
    while start.elapsed() < limit {
        let engaged = master_data(out)
            .is_some_and(|m| m.ticks.iter().any(|t| t.msg.mode == MasterMode::Engaged));
        if engaged {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("the master did not engage within {limit:?}");
}

fn udp_flag(port: u16) -> String {
    format!("udp:127.0.0.1:{port}")
}

#[test]
fn a_master_on_the_udp_link_closes_the_loop_as_the_simulated_one_does() {
    retry_if_host_stole("a_master_on_the_udp_link_closes_the_loop", |_| {
        closes_the_loop_once();
    });
}

fn closes_the_loop_once() {
    let _one = serial();
    let port = free_udp_port();
    let mut device = spawn_device(port, &[]);
    let udp = test_dir("master-device-udp");
    let o = demo(&udp, "3", &["--master-device", &udp_flag(port)]);
    let _ = interrupt(&mut device, Duration::from_secs(5), "emulated_device.py");
    assert_succeeded(&o);
    let sim = test_dir("master-device-sim");
    assert_succeeded(&demo(&sim, "3", &[]));
    let (t_udp, t_sim) = (tracking_m(&udp), tracking_m(&sim));
    let motion = max_abs(
        master_data(&sim)
            .unwrap()
            .ticks
            .iter()
            .map(|t| t.msg.x_m.as_slice()[0]),
    );
    println!(
        "tracking rms: device process {t_udp:.6} m, simulated {t_sim:.6} m; master travel {motion:.6} m"
    );
    assert!(
        (0.8..=1.25).contains(&(t_udp / t_sim)),
        "tracking {t_udp} m through the device process against {t_sim} m simulated"
    );
    let m = master_summary(&udp);
    let link = &m["device_link"];
    assert!(link["readings"].as_u64().unwrap() > 2000, "{link}");
    assert_eq!(link["rejected"], serde_json::json!({}), "{link}");
    assert_eq!(link["commands_failed"], 0, "{link}");
    assert_eq!(
        (&m["engagements"], &m["faults"], &m["enable_releases"]),
        (
            &serde_json::json!(1),
            &serde_json::json!(0),
            &serde_json::json!(0)
        ),
        "{m}"
    );
    // The hand the device sensed is the recorded f_h: the script's 2 N plateau is in it.
    let data = master_data(&udp).unwrap();
    let f_h_max = max_abs(data.ticks.iter().map(|t| t.msg.f_h.as_slice()[0]));
    assert!((f_h_max - 2.0).abs() < 1e-9, "f_h peaked at {f_h_max} N");
}

#[test]
fn releasing_the_enable_fades_disengages_and_pressing_it_reengages() {
    retry_if_host_stole("releasing_the_enable_fades_and_reengages", |_| {
        release_once();
    });
}

fn release_once() {
    let _one = serial();
    let port = free_udp_port();
    // Released 1 s after the first engage, for 0.4 s.
    let mut device = spawn_device(
        port,
        &["--release-at-ms", "1000", "--release-for-ms", "400"],
    );
    let out = test_dir("master-device-release");
    let o = demo(&out, "3", &["--master-device", &udp_flag(port)]);
    let _ = interrupt(&mut device, Duration::from_secs(5), "emulated_device.py");
    assert_succeeded(&o);
    let m = master_summary(&out);
    assert_eq!(
        (&m["engagements"], &m["enable_releases"], &m["faults"]),
        (
            &serde_json::json!(2),
            &serde_json::json!(1),
            &serde_json::json!(0)
        ),
        "{m}"
    );
    let report = json(&out.join("report.json"));
    assert_eq!(
        (&report["enable_releases"], &report["master_faults"]),
        (&serde_json::json!(1), &serde_json::json!(0)),
        "report.json tells the release from a fault"
    );
    let data = master_data(&out).unwrap();
    let released = data
        .events
        .iter()
        .find(|e| {
            e.msg.kind == EventKind::Transition
                && e.msg.reason.as_str().contains("released the enable")
        })
        .expect("a transition for the release");
    assert_eq!(
        released.msg.fault,
        FaultCode::None,
        "a release is not a fault"
    );
    // Disengage went out after the release, and the slave reported Idle before re-engaging.
    let t_rel = released.log_ns;
    assert!(data
        .commands
        .iter()
        .any(|c| c.log_ns > t_rel && c.msg.mode == CommandMode::Disengage));
    let idle_after = data
        .states
        .iter()
        .any(|s| s.log_ns > t_rel && s.msg.mode == SlaveMode::Idle);
    assert!(idle_after, "the slave never disengaged after the release");
    let modes: Vec<MasterMode> = data.ticks.iter().map(|t| t.msg.mode).collect();
    let engaged_runs = modes
        .windows(2)
        .filter(|w| w[0] != MasterMode::Engaged && w[1] == MasterMode::Engaged)
        .count();
    assert_eq!(engaged_runs, 2, "engaged, released, engaged again");
}

#[test]
fn the_master_fades_when_its_device_process_dies() {
    retry_if_host_stole("the_master_fades_when_its_device_process_dies", |_| {
        fades_once();
    });
}

fn fades_once() {
    let _one = serial();
    let port = free_udp_port();
    let mut device = spawn_device(port, &[]);
    let out = test_dir("master-device-kill");
    let run = std::thread::spawn({
        let out = out.clone();
        move || demo(&out, "4", &["--master-device", &udp_flag(port)])
    });
    // Kill it 1 s after the engage, while the hand script is moving the master.
    wait_engaged(&out, Duration::from_secs(20));
    std::thread::sleep(Duration::from_secs(1));
    sigkill(&mut device);
    let o = run.join().unwrap();
    assert_succeeded(&o);
    let m = master_summary(&out);
    assert_eq!(
        (&m["device_faults"], &m["faults"]),
        (&serde_json::json!(1), &serde_json::json!(1)),
        "{m}"
    );
    let report = json(&out.join("report.json"));
    assert_eq!(report["master_device_faults"], 1, "{report}");
    let data = master_data(&out).unwrap();
    let ticks = &data.ticks;
    let fade = ticks
        .windows(2)
        .position(|w| w[0].msg.mode == MasterMode::Engaged && w[1].msg.mode == MasterMode::Fading)
        .expect("the loop faded")
        + 1;
    // The last tick that saw a new reading: the device's position moved at every reading.
    let last_new = (1..fade)
        .rev()
        .find(|&i| ticks[i].msg.x_m.as_slice()[0] != ticks[i - 1].msg.x_m.as_slice()[0])
        .unwrap();
    let reaction_ms =
        (ticks[fade].msg.master_time_ns - ticks[last_new].msg.master_time_ns) as f64 * 1e-6;
    println!("faded {reaction_ms:.2} ms after the tick of the last reading");
    // That reading arrived within the period before its tick: fading ≤ 21 ms after the tick
    // means ≤ 22 ms (the timeout plus two periods) after the reading.
    assert!(
        reaction_ms <= 21.0,
        "faded {reaction_ms} ms after the last reading's tick"
    );
    let faded = data
        .events
        .iter()
        .find(|e| e.msg.kind == EventKind::Transition && e.msg.fault == FaultCode::Device)
        .expect("a Device fault transition");
    assert!(
        faded.msg.reason.as_str().contains("--device-timeout-ms"),
        "{}",
        faded.msg.reason.as_str()
    );
    // The slave was disengaged cleanly (Idle, not its own safe mode).
    let s = slave_data(&out, "slave.mcap").unwrap();
    let after: Vec<SlaveMode> = s
        .states
        .iter()
        .filter(|l| l.log_ns > faded.log_ns + 200_000_000)
        .map(|l| l.msg.mode)
        .collect();
    assert!(
        !after.is_empty() && after.iter().all(|m| *m == SlaveMode::Idle),
        "{after:?}"
    );
}

/// The device TOML at the master: its `force_limit_n` bounds every f_ma the device is sent, the
/// recording holds what was sent, and the cut commands are counted (the limit, 10 mN, is far
/// below the feedback of the hand's 2 N push into the wall: it is reached).
#[test]
fn a_master_device_toml_limits_the_force_the_device_is_sent() {
    retry_if_host_stole("a_master_device_toml_limits_the_force", |_| {
        limits_once();
    });
}

fn limits_once() {
    let _one = serial();
    let port = free_udp_port();
    let mut device = spawn_device(port, &[]);
    let out = test_dir("master-device-toml");
    let toml = out.join("master-device.toml");
    std::fs::write(&toml, "[[axis]]\nindex = 0\nforce_limit_n = 0.01\n").unwrap();
    let o = demo(
        &out,
        "3",
        &[
            "--master-device",
            &udp_flag(port),
            "--master-device-config",
            toml.to_str().unwrap(),
        ],
    );
    let _ = interrupt(&mut device, Duration::from_secs(5), "emulated_device.py");
    assert_succeeded(&o);
    let data = master_data(&out).unwrap();
    let peak = max_abs(data.ticks.iter().map(|t| t.msg.f_ma.as_slice()[0]));
    println!("|f_ma| peaked at {peak:.4} N under a 0.01 N device limit");
    assert!(peak <= 0.01, "f_ma reached {peak} N");
    assert!(
        peak > 0.008,
        "the limit was never reached ({peak} N): the test shows nothing"
    );
    let link = &master_summary(&out)["device_link"];
    assert!(
        link["commands_force_limited"].as_u64().unwrap() > 0,
        "{link}"
    );
}
