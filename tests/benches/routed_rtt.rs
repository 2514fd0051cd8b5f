//! The round trip of a routed session (master → teleop-router → slave) beside a direct
//! peer-to-peer one, in the same run, on loopback TCP (issue 6, BENCHMARKS.md).
//!
//! ```sh
//! cargo build --release --workspace && cargo bench --workspace --bench routed_rtt [-- ROUNDS]
//! ```
//!
//! Each round (default 3) measures, one after the other:
//! 1. **the session**: slave-site and `master-site run` (position-position PD, 4 s at 1 kHz,
//!    both recording), direct (the slave listens, the master connects; peer-loopback config),
//!    routed (both connect to teleop-router; the master as a client, deploy/client.json5), and
//!    both again with mutual TLS and access control (deploy/*-tls.json5, certificates from
//!    gen-certs.sh). From `master-site report`: the round trip (command sent → first state
//!    echoing it, master clock) and the round trip less the slave's dwell (its wait for the
//!    next tick, slave clock), which is the transport;
//! 2. **a plain Zenoh ping/pong** (`master-site pong` as the far end, the control QoS, a
//!    one-axis `SlaveCommand` as payload, paced at 1 kHz), direct and routed, plain TCP (the
//!    TLS access control admits only the session's keys).
//!
//! Prints a JSON object (every round, then medians over rounds and the routed/direct ratios)
//! and a Markdown table. Work files go to target/bench-out/routed-rtt.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use serde_json::{json, Value};
use teleop_protocol::{keys, qos, Axes, CdrMessage, CommandMode, SessionName, SlaveCommand};
use teleop_site::zenoh::Wait;
use teleop_site::{session, CommonArgs};

// The deployment tests' helpers: binaries beside linkem, deploy/ files, free ports.
#[path = "../tests/deploy_support/mod.rs"]
mod deploy_support;
use deploy_support::{bin, free_port, repo, report_of_run, wait_listening};

/// Scenario seconds of each session run.
const SESSION_S: &str = "4";
/// Pings per ping/pong run (after 200 warm-up pings).
const PINGS: u64 = 3000;

fn stop(mut child: Child) {
    let _ = kill(Pid::from_raw(child.id() as i32), Signal::SIGINT);
    let end = Instant::now() + Duration::from_secs(10);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > end {
            let _ = child.kill();
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn spawn(cmd: &mut Command, log: &Path) -> Child {
    cmd.stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .unwrap()
}

/// How a run is wired.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    Direct,
    Routed,
    DirectTls,
    RoutedTls,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::Direct => "direct",
            Mode::Routed => "routed",
            Mode::DirectTls => "direct_tls",
            Mode::RoutedTls => "routed_tls",
        }
    }
    fn routed(self) -> bool {
        matches!(self, Mode::Routed | Mode::RoutedTls)
    }
    fn tls(self) -> bool {
        matches!(self, Mode::DirectTls | Mode::RoutedTls)
    }
}

/// The router, if `mode` has one, and the endpoints: (far end's flag and endpoint, master's).
struct Wiring {
    router: Option<Child>,
    far: [String; 2],
    near: String,
}

fn wire(mode: Mode, dir: &Path, etc: &Path) -> Wiring {
    let proto = if mode.tls() { "tls" } else { "tcp" };
    let port = free_port();
    let ep = format!("{proto}/127.0.0.1:{port}");
    if !mode.routed() {
        return Wiring {
            router: None,
            far: ["--listen".into(), ep.clone()],
            near: ep,
        };
    }
    let mut cmd = Command::new(bin("teleop-router"));
    cmd.args(["--quiet", "--listen", &ep]);
    if mode.tls() {
        cmd.arg("--config").arg(etc.join("router-tls.json5"));
    }
    let router = spawn(&mut cmd, &dir.join("router.log"));
    wait_listening(port, &format!("something listening on {port}"));
    Wiring {
        router: Some(router),
        far: ["--connect".into(), ep.clone()],
        near: ep,
    }
}

/// One session run: the round trip and the transport (round trip less the slave's dwell).
fn session_run(mode: Mode, round: usize, out: &Path, etc: &Path) -> Value {
    let dir = out.join(format!("session-{}-{round}", mode.name()));
    std::fs::create_dir_all(&dir).unwrap();
    let name = format!("rtt-{}-{round}-{}", mode.name(), std::process::id()).replace('_', "-");
    let w = wire(mode, &dir, etc);
    let mut slave = Command::new(bin("slave-site"));
    slave.args(["--session", &name]).args(&w.far);
    slave
        .arg("--scenario")
        .arg(repo().join("deploy/scenario-wall.toml"));
    slave.arg("--record").arg(dir.join("slave.mcap"));
    if mode.tls() {
        slave.arg("--config").arg(etc.join("slave-tls.json5"));
    }
    let slave = spawn(&mut slave, &dir.join("slave.log"));
    if !mode.routed() {
        // The far end listens: wait for it (a client master would not retry forever).
        let port: u16 = w.near.rsplit(':').next().unwrap().parse().unwrap();
        wait_listening(port, &format!("something listening on {port}"));
    }
    let mut master = Command::new(bin("master-site"));
    master.args([
        "run",
        "--quiet",
        "--controller-kind",
        "pd",
        "--session",
        &name,
    ]);
    master.args(["--connect", &w.near, "--duration-s", SESSION_S]);
    master.arg("--record").arg(dir.join("master.mcap"));
    if mode.tls() {
        master.arg("--config").arg(etc.join("master-tls.json5"));
    } else if mode.routed() {
        master
            .arg("--config")
            .arg(repo().join("deploy/client.json5"));
    }
    let status = spawn(&mut master, &dir.join("master.log")).wait().unwrap();
    stop(slave);
    if let Some(r) = w.router {
        stop(r);
    }
    assert!(
        status.success(),
        "{}: master-site run failed ({status}), see {}",
        mode.name(),
        dir.display()
    );
    let r = report_of_run(&dir);
    json!({
        "rtt_ms": r["rtt_ms"],
        "transport_rtt_ms": r["transport_rtt_ms"],
        "slave_dwell_us": r["slave"]["dwell_us"],
    })
}

/// Median and 99th percentile of `v` (sorted in place).
fn quantiles(v: &mut [f64]) -> Value {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    json!({ "p50": q(0.5), "p99": q(0.99), "count": v.len() })
}

/// A plain ping/pong of `PINGS` at 1 kHz against `master-site pong`; round trips in µs.
fn ping_pong(mode: Mode, round: usize, out: &Path, etc: &Path) -> Value {
    let dir = out.join(format!("pingpong-{}-{round}", mode.name()));
    std::fs::create_dir_all(&dir).unwrap();
    let name = format!("pp-{}-{round}-{}", mode.name(), std::process::id()).replace('_', "-");
    let s = SessionName::new(&name).unwrap();
    let w = wire(mode, &dir, etc);
    let mut pong = Command::new(bin("master-site"));
    pong.args(["pong", "--session", &name]).args(&w.far);
    let pong = spawn(&mut pong, &dir.join("pong.log"));
    if !mode.routed() {
        let port: u16 = w.near.rsplit(':').next().unwrap().parse().unwrap();
        wait_listening(port, &format!("something listening on {port}"));
    }
    let mut args = CommonArgs::new(s);
    args.connect = vec![w.near.clone()];
    if mode.routed() {
        args.config = Some(repo().join("deploy/client.json5"));
    }
    let z = session::open(&args).unwrap();
    let last = Arc::new(AtomicU64::new(0));
    let seen = Arc::clone(&last);
    let _sub = z
        .declare_subscriber(keys::bench_pong(&s))
        .callback(move |sample| {
            if let Ok(cmd) = SlaveCommand::decode(&sample.payload().to_bytes()) {
                seen.store(cmd.seq, Ordering::Release);
            }
        })
        .wait()
        .unwrap();
    let publisher =
        teleop_site::qos::apply(z.declare_publisher(keys::bench_ping(&s)), qos::CONTROL)
            .wait()
            .unwrap();
    let mut buf = Vec::new();
    let mut rtts = Vec::new();
    let warmup = 200;
    let start = Instant::now();
    for k in 0..PINGS + warmup {
        let seq = k + 1;
        let cmd = SlaveCommand {
            passivity: teleop_protocol::Passivity::Observe,
            energy: teleop_protocol::PortEnergy::default(),
            session: s,
            seq,
            send_time_ns: 0,
            mode: CommandMode::Engage,
            f_sa: Axes::zeros(1).unwrap(),
        };
        cmd.encode_into(&mut buf);
        let t0 = Instant::now();
        publisher.put(buf.as_slice()).wait().unwrap();
        let deadline = t0 + Duration::from_millis(100);
        while last.load(Ordering::Acquire) < seq && Instant::now() < deadline {
            std::hint::spin_loop();
        }
        if last.load(Ordering::Acquire) >= seq && k >= warmup {
            rtts.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        if let Some(d) =
            (start + Duration::from_millis(k + 1)).checked_duration_since(Instant::now())
        {
            std::thread::sleep(d);
        }
    }
    drop(publisher);
    let _ = z.close().wait();
    stop(pong);
    if let Some(r) = w.router {
        stop(r);
    }
    assert!(
        rtts.len() as u64 > PINGS * 9 / 10,
        "{}: {} of {PINGS} pongs",
        mode.name(),
        rtts.len()
    );
    quantiles(&mut rtts)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The median over rounds of `rounds[i][mode][what][q]`.
fn over_rounds(rounds: &[Value], part: &str, mode: &str, what: &str, q: &str) -> f64 {
    let mut v: Vec<f64> = rounds
        .iter()
        .filter_map(|r| r[part][mode][what][q].as_f64())
        .collect();
    if v.is_empty() {
        return f64::NAN;
    }
    median(&mut v)
}

/// Makes the certificates and copies the TLS configs into `etc`.
fn prepare_etc(etc: &Path) {
    std::fs::create_dir_all(etc).unwrap();
    let gen = Command::new(repo().join("deploy/gen-certs.sh"))
        .arg(etc.join("certs"))
        .output()
        .unwrap();
    assert!(
        gen.status.success(),
        "gen-certs.sh: {}",
        String::from_utf8_lossy(&gen.stderr)
    );
    for f in ["master-tls.json5", "slave-tls.json5", "router-tls.json5"] {
        std::fs::copy(repo().join("deploy").join(f), etc.join(f)).unwrap();
    }
}

/// The rows of the table: label, part, direct mode, routed mode, quantity, quantile, unit.
const ROWS: [(&str, &str, &str, &str, &str, &str, &str); 7] = [
    (
        "session round trip p50, TCP",
        "session",
        "direct",
        "routed",
        "rtt_ms",
        "p50",
        "ms",
    ),
    (
        "session round trip p99, TCP",
        "session",
        "direct",
        "routed",
        "rtt_ms",
        "p99",
        "ms",
    ),
    (
        "session transport p50, TCP",
        "session",
        "direct",
        "routed",
        "transport_rtt_ms",
        "p50",
        "ms",
    ),
    (
        "session round trip p50, mTLS",
        "session",
        "direct_tls",
        "routed_tls",
        "rtt_ms",
        "p50",
        "ms",
    ),
    (
        "session transport p50, mTLS",
        "session",
        "direct_tls",
        "routed_tls",
        "transport_rtt_ms",
        "p50",
        "ms",
    ),
    (
        "ping/pong p50, TCP",
        "ping_pong",
        "direct",
        "routed",
        "rtt_us",
        "p50",
        "µs",
    ),
    (
        "ping/pong p99, TCP",
        "ping_pong",
        "direct",
        "routed",
        "rtt_us",
        "p99",
        "µs",
    ),
];

/// The medians over rounds and the routed/direct ratios, as JSON and as a Markdown table.
fn summarize(rounds: &[Value]) -> (serde_json::Map<String, Value>, String) {
    let mut summary = serde_json::Map::new();
    let mut table = String::from(
        "| | direct | routed | routed / direct (medians) | routed / direct (median of rounds) |\n\
         |---|---|---|---|---|\n",
    );
    for (label, part, d, r, what, q, unit) in ROWS {
        let (dv, rv) = (
            over_rounds(rounds, part, d, what, q),
            over_rounds(rounds, part, r, what, q),
        );
        // The load drifts between rounds; the ratio within each round is steadier.
        let mut per_round: Vec<f64> = rounds
            .iter()
            .filter_map(|x| Some(x[part][r][what][q].as_f64()? / x[part][d][what][q].as_f64()?))
            .collect();
        let ratio_rounds = if per_round.is_empty() {
            f64::NAN
        } else {
            median(&mut per_round)
        };
        summary.insert(format!("{part}.{what}.{q}.{d}"), json!(dv));
        summary.insert(format!("{part}.{what}.{q}.{r}"), json!(rv));
        summary.insert(format!("{part}.{what}.{q}.{r}_over_{d}"), json!(rv / dv));
        summary.insert(
            format!("{part}.{what}.{q}.{r}_over_{d}.median_of_rounds"),
            json!(ratio_rounds),
        );
        table.push_str(&format!(
            "| {label} ({unit}) | {dv:.3} | {rv:.3} | {:.2} | {ratio_rounds:.2} |\n",
            rv / dv
        ));
    }
    (summary, table)
}

fn main() {
    let rounds_n: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(3);
    let out = repo().join("target/bench-out/routed-rtt");
    let _ = std::fs::remove_dir_all(&out);
    let etc = out.join("etc");
    prepare_etc(&etc);
    let session_modes = [Mode::Direct, Mode::Routed, Mode::DirectTls, Mode::RoutedTls];
    let mut rounds = Vec::new();
    for round in 0..rounds_n {
        let mut sessions = serde_json::Map::new();
        for mode in session_modes {
            eprintln!("routed_rtt: round {round}: session {}…", mode.name());
            sessions.insert(mode.name().into(), session_run(mode, round, &out, &etc));
        }
        let mut pp = serde_json::Map::new();
        for mode in [Mode::Direct, Mode::Routed] {
            eprintln!("routed_rtt: round {round}: ping/pong {}…", mode.name());
            let rtt = ping_pong(mode, round, &out, &etc);
            pp.insert(mode.name().into(), json!({ "rtt_us": rtt }));
        }
        rounds.push(json!({ "session": sessions, "ping_pong": pp }));
    }
    let (summary, table) = summarize(&rounds);
    let result = json!({ "rounds": rounds, "medians_over_rounds": summary });
    println!("{}", serde_json::to_string_pretty(&result).unwrap());
    println!("\nMedians over {rounds_n} rounds:\n\n{table}");
}
