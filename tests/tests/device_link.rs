//! The slave site driving a device in another process over the teleop device link (issue 10;
//! `docs/device-link.md`): `deploy/devices/example_device.c`, compiled here by `cc -Wall
//! -Wextra -Werror`, simulates the demo's slave device and wall, and `master-site demo
//! --slave-device udp:…` runs the session through it.
//!
//! - The loop closes through the device process as through the simulated device: the demo's
//!   tracking RMS agrees with the simulated run's within ±25 % (the device process integrates
//!   with semi-implicit Euler at its own 1 kHz, not RK4 on the site's tick, and the reading a
//!   tick uses is up to one period older: measured 3.72 against 3.88 mm, 4 %; a broken link —
//!   forces not applied, or readings ignored — leaves the slave still and the tracking error
//!   the size of the master's own motion, which reaches 40 mm).
//! - Hostile datagrams from a second sender during the run (garbage, truncated, NaN, wrong axes,
//!   replayed and far-ahead sequence numbers) are all rejected and counted, none applied: the
//!   run tracks as before and the device stays the device.
//! - The device process SIGKILLed while engaged: the slave goes to safe mode with a device
//!   fault within the device timeout (20 ms) plus two periods of the last reading it used, and
//!   ramps its force to zero.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::devices::{
    assert_safe_after_the_device_died, assert_succeeded, assert_tracks_as_simulated, demo,
};
use common::*;

/// The demo's wall (`Scenario::free_then_wall`), for the device process.
const WALL: [&str; 6] = [
    "--wall-m",
    "0.0002",
    "--wall-stiffness",
    "3000",
    "--wall-damping",
    "2",
];

fn c_device() -> PathBuf {
    common::c_device::example_device(Path::new(env!("CARGO_TARGET_TMPDIR")))
}

fn spawn_device(port: u16, secs: f64) -> Child {
    Command::new(c_device())
        .args(["--site", &format!("127.0.0.1:{port}"), "--rate-hz", "1000"])
        .args(["--duration-s", &secs.to_string()])
        .args(WALL)
        .stdout(Stdio::piped())
        .spawn()
        .expect("the device process starts")
}

#[test]
fn a_slave_on_the_udp_link_closes_the_loop_as_the_simulated_one_does() {
    retry_if_host_stole("a_slave_on_the_udp_link_closes_the_loop", |_| {
        closes_the_loop_once();
    });
}

fn closes_the_loop_once() {
    let _one = serial();
    let port = free_udp_port();
    let mut device = spawn_device(port, 30.0);
    let udp = test_dir("device-link-udp");
    let hostile = std::thread::spawn(move || send_hostile(port));
    let o = demo(
        &udp,
        "4",
        &["--slave-device", &format!("udp:127.0.0.1:{port}")],
    );
    assert_succeeded(&o);
    let sent = hostile.join().unwrap();
    let _ = interrupt(&mut device, Duration::from_secs(5), "example_device");
    assert_tracks_as_simulated(
        &udp,
        &test_dir("device-link-sim"),
        "4",
        &[],
        "the device process",
    );
    let summaries = json(&udp.join("run-summaries.json"));
    let link = &summaries["slave"]["device_link"];
    assert!(link["readings"].as_u64().unwrap() > 3000, "{link}");
    // Every hostile datagram came from another address than the live device's.
    assert_eq!(
        link["rejected"],
        serde_json::json!({ "other_source": sent }),
        "{link}"
    );
    let safe = summaries["slave"]["safe_entries"].as_u64().unwrap();
    assert!(
        safe <= 1,
        "{safe} safe entries (one is the start before the first reading)"
    );
    assert_eq!(link["commands_failed"], 0, "{link}");
    assert!(link["commands_sent"].as_u64().unwrap() > 3000, "{link}");
}

/// From a second socket, 2 s into the run: random bytes, a truncated reading, a NaN reading, a
/// wrong axis count, a replayed and a far-ahead sequence number (a hijack attempt). Returns
/// how many were sent.
fn send_hostile(port: u16) -> u64 {
    use teleop_protocol::device_link::DeviceReading;
    std::thread::sleep(Duration::from_secs(2));
    let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let good = |seq: u32| {
        DeviceReading {
            seq,
            axes: 1,
            enable: true,
            position_m: [0.05, 0.0, 0.0, 0.0, 0.0, 0.0],
            ..Default::default()
        }
        .encode()
    };
    let mut nan = good(u32::MAX - 1);
    nan[24..32].copy_from_slice(&f64::NAN.to_le_bytes());
    let mut two_axes = good(u32::MAX - 2);
    two_axes[16] = 2;
    let junk: Vec<Vec<u8>> = vec![
        (0..176).map(|i| (i * 37 % 251) as u8).collect(),
        good(5)[..100].to_vec(),
        nan.to_vec(),
        two_axes.to_vec(),
        good(1).to_vec(),
        good(u32::MAX).to_vec(),
    ];
    for j in &junk {
        s.send_to(j, ("127.0.0.1", port)).unwrap();
    }
    junk.len() as u64
}

#[test]
fn the_slave_goes_safe_when_its_device_process_dies() {
    retry_if_host_stole("the_slave_goes_safe_when_its_device_process_dies", |_| {
        goes_safe_once();
    });
}

fn goes_safe_once() {
    let _one = serial();
    let port = free_udp_port();
    let mut device = spawn_device(port, 30.0);
    let out = test_dir("device-link-kill");
    let run = std::thread::spawn({
        let out = out.clone();
        move || {
            demo(
                &out,
                "5",
                &["--slave-device", &format!("udp:127.0.0.1:{port}")],
            )
        }
    });
    // Kill it while engaged: the scenario is moving the master then (2 s into 5).
    std::thread::sleep(Duration::from_secs(3));
    sigkill(&mut device);
    let t_kill = Instant::now();
    run.join().unwrap();
    assert!(t_kill.elapsed() < Duration::from_secs(30));
    let gap_ms = assert_safe_after_the_device_died(&out);
    println!("safe {gap_ms:.2} ms after the last fresh reading");
}

/// The device TOML at the slave: teleop's axis is the device's second of two, reversed. The
/// loop closes only if the map is applied the same way to readings and to commands (a sign
/// applied one way only is positive feedback; a wrong index reads an axis nobody drives).
#[test]
fn a_device_toml_maps_the_axis_and_its_sign_both_ways() {
    retry_if_host_stole("a_device_toml_maps_the_axis_and_its_sign", |_| {
        maps_both_ways_once();
    });
}

fn maps_both_ways_once() {
    let _one = serial();
    let port = free_udp_port();
    let mut device = Command::new(c_device())
        .args(["--site", &format!("127.0.0.1:{port}"), "--rate-hz", "1000"])
        .args(["--axes", "2", "--duration-s", "30"])
        .stdout(Stdio::piped())
        .spawn()
        .expect("the device process starts");
    let udp = test_dir("device-link-toml");
    let toml = udp.join("device.toml");
    std::fs::write(&toml, "device_axes = 2\n[[axis]]\nindex = 1\nsign = -1\n").unwrap();
    let o = demo(
        &udp,
        "4",
        &[
            "--scenario",
            "free",
            "--slave-device",
            &format!("udp:127.0.0.1:{port}"),
            "--slave-device-config",
            toml.to_str().unwrap(),
        ],
    );
    let _ = interrupt(&mut device, Duration::from_secs(5), "example_device");
    assert_succeeded(&o);
    let sim = test_dir("device-link-toml-sim");
    let free = ["--scenario", "free"];
    assert_tracks_as_simulated(&udp, &sim, "4", &free, "the mapped device, free motion");
    // The slave moved as far as the simulated one (n_p scales the master's 40 mm to ~4 mm): the
    // mapped axis is the one driven and read, not an idle one.
    let travel = |out: &Path| {
        let s = slave_data(out, "slave.mcap").unwrap();
        max_abs(s.states.iter().map(|l| l.msg.x_s.as_slice()[0]))
    };
    let (m_udp, m_sim) = (travel(&udp), travel(&sim));
    assert!(
        (0.8..=1.25).contains(&(m_udp / m_sim)),
        "the mapped slave travelled {m_udp} m, the simulated one {m_sim} m"
    );
}
