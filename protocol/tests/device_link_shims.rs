//! The reference device shims of `deploy/devices/` — the C one compiled here by `cc -Wall
//! -Wextra -Werror`, and the Python one — run as real processes against this crate's codec over
//! loopback UDP: two implementations of the device link written apart from ours, from its
//! specification. Each must stream valid readings with rising sequence numbers, apply the
//! commands it is sent (its position settles at force/stiffness, and its readings echo the
//! command's sequence number), hold zero force after 20 ms without a command (it springs back),
//! and reject hostile datagrams — a second sender's, and a non-finite command from the site's
//! own address — without applying them (its exit line counts them).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use testkit::c_device;

use teleop_protocol::device_link::*;

const STIFFNESS: f64 = 180.0;
const FORCE: [f64; 2] = [1.0, -0.5];

fn devices_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/devices")
}

fn build_c_shim() -> PathBuf {
    c_device::example_device(Path::new(env!("CARGO_TARGET_TMPDIR")))
}

fn spawn(program: &Path, python: bool, site: SocketAddr) -> Child {
    let mut c = if python {
        let mut c = Command::new("python3");
        c.arg(program);
        c
    } else {
        Command::new(program)
    };
    c.args([
        "--site",
        &site.to_string(),
        "--axes",
        "2",
        "--rate-hz",
        "500",
    ])
    .args(["--duration-s", "2.5", "--stiffness", &STIFFNESS.to_string()])
    .stdout(Stdio::piped())
    .stderr(Stdio::inherit())
    .spawn()
    .expect("the shim starts")
}

fn now_ns(t0: Instant) -> u64 {
    t0.elapsed().as_nanos() as u64
}

/// Our end: the socket the shim streams to, the gate its readings pass, the newest reading,
/// the device's address and the last command's seq.
struct Site {
    sock: UdpSocket,
    gate: ReadingGate,
    t0: Instant,
    seq: u32,
    device: Option<SocketAddr>,
    last: Option<DeviceReading>,
}

impl Site {
    /// Receives readings for `secs`; with `force`, answers each with a command.
    fn run_for(&mut self, secs: f64, force: Option<[f64; 2]>) {
        let end = Instant::now() + Duration::from_secs_f64(secs);
        let mut buf = [0u8; 512];
        while Instant::now() < end {
            let Ok((n, from)) = self.sock.recv_from(&mut buf) else {
                continue; // read timeout
            };
            let r = self
                .gate
                .admit(&buf[..n], from, now_ns(self.t0))
                .unwrap_or_else(|why| panic!("the shim sent a reading we reject: {why}"));
            self.device = Some(from);
            self.last = Some(r);
            if let Some(f) = force {
                self.seq += 1;
                let c = DeviceCommand {
                    seq: self.seq,
                    site_time_ns: now_ns(self.t0),
                    axes: 2,
                    mode: DeviceMode::Apply,
                    force_n: [f[0], f[1], 0.0, 0.0, 0.0, 0.0],
                    reading_seq: u64::from(r.seq),
                };
                self.sock.send_to(&c.encode(), from).unwrap();
            }
        }
    }
}

fn exercise(program: &Path, python: bool) {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let child = spawn(program, python, sock.local_addr().unwrap());
    let mut site = Site {
        sock,
        gate: ReadingGate::new(2, 20_000_000),
        t0: Instant::now(),
        seq: 0,
        device: None,
        last: None,
    };
    // The first reading: a Python interpreter on a loaded machine takes a while to start.
    let started = Instant::now();
    while site.device.is_none() && started.elapsed() < Duration::from_secs(20) {
        site.run_for(0.05, None);
    }
    site.run_for(0.2, None);
    let device = site.device.expect("readings arrive within 20 s");
    let first = site.last.unwrap();
    assert!(first.enable && !first.fault);
    assert_eq!(first.applied_command_seq, 0, "no command yet");

    site.run_for(0.8, Some(FORCE));
    let pushed = site.last.unwrap();
    for (i, (f, got)) in FORCE.iter().zip(pushed.position_m).enumerate() {
        let want = f / STIFFNESS;
        assert!(
            (got - want).abs() < 0.05 * want.abs(),
            "axis {i}: {got} m, want {want}"
        );
    }
    assert!(
        pushed.applied_command_seq + 5 >= u64::from(site.seq),
        "readings echo the newest command: {} against {}",
        pushed.applied_command_seq,
        site.seq
    );

    let hostile = send_hostile(&site, device);

    // No command now: after 20 ms the device holds zero force and springs back.
    site.run_for(0.6, None);
    let released = site.last.unwrap();
    for (i, (f, x)) in FORCE.iter().zip(released.position_m).enumerate() {
        assert!(
            x.abs() < 0.1 * (f / STIFFNESS).abs(),
            "axis {i} still at {x} m after the command timeout"
        );
    }
    // SIGTERM: the shim stops and prints its counts.
    let term = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    assert!(term.unwrap().success());
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let line = String::from_utf8_lossy(&out.stdout);
    println!("{line}");
    let field = |name: &str| -> u64 {
        line.split_whitespace()
            .find_map(|w| w.strip_prefix(&format!("{name}=")))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no {name}= in {line:?}"))
    };
    assert_eq!(
        field("commands"),
        u64::from(site.seq),
        "none of the hostile ones applied"
    );
    assert!(field("rejected") >= hostile, "{line}");
    assert_eq!(site.gate.rejected_total(), 0);
    assert!(
        site.gate.accepted() > 400,
        "{} readings",
        site.gate.accepted()
    );
}

/// Hostile datagrams to the device: four from a second sender (one a valid command), and a
/// NaN command from the site's own socket. Returns how many were sent.
fn send_hostile(site: &Site, device: SocketAddr) -> u64 {
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut sent = 0;
    let good = DeviceCommand {
        seq: site.seq + 1000,
        axes: 2,
        mode: DeviceMode::Apply,
        force_n: [5.0, 5.0, 0.0, 0.0, 0.0, 0.0],
        ..Default::default()
    }
    .encode();
    for junk in [&good[..], &[0u8; 80][..], &good[..40], b"TDC2"] {
        stranger.send_to(junk, device).unwrap();
        sent += 1;
    }
    let mut nan = good;
    nan[24..32].copy_from_slice(&f64::NAN.to_le_bytes());
    site.sock.send_to(&nan, device).unwrap();

    sent + 1
}

#[test]
fn the_c_shim_speaks_the_device_link() {
    exercise(&build_c_shim(), false);
}

#[test]
fn the_python_shim_speaks_the_device_link() {
    exercise(&devices_dir().join("emulated_device.py"), true);
}
