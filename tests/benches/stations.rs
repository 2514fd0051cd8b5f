//! Many stations through one router (issue 16 §3): 1, 2, 4 and 8 concurrent sessions — each a
//! `slave-site` and a `master-site run` (position–position PD, recording both) — through one
//! `teleop-router` on loopback TCP, at 200 Hz (the paper's rate: sixteen site processes on two
//! cores) and at 1 kHz for 1, 2 and 4.
//!
//! Per configuration: each session's round trip p50/p99 and the round trip less the slave's
//! dwell (from `master-site report`), each master's deadline misses as a share of its ticks,
//! beside the machine's floor in the same run (the first master runs `--floor-probe`: an idle
//! loop at the loops' priority and period), the router's CPU (utime + stime from
//! `/proc/PID/stat` over the run) per session, and the host's steal over the run.
//!
//! ```sh
//! cargo build --release --workspace && cargo bench -p teleop-tests --bench stations [-- SECONDS]
//! ```
//! (default 8 s of scenario per configuration). Prints a Markdown table and the JSON.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use serde_json::{json, Value};

#[path = "../tests/deploy_support/mod.rs"]
mod deploy_support;
use deploy_support::{bin, free_port, repo, report_of_run, wait_listening, StealMeter};

fn spawn(cmd: &mut Command, log: &Path) -> Child {
    cmd.stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .unwrap()
}

fn stop(mut child: Child) {
    let _ = kill(Pid::from_raw(child.id() as i32), Signal::SIGINT); // gone already: fine
    let end = Instant::now() + Duration::from_secs(10);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > end {
            let _ = child.kill(); // it ignored SIGINT for 10 s
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// utime + stime of a process, s (`/proc/PID/stat` fields 14 and 15, at 100 ticks a second).
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // The command name may hold spaces: fields count from after its closing parenthesis.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest
        .split_whitespace()
        .skip(11)
        .take(2)
        .filter_map(|x| x.parse().ok())
        .collect();
    f.iter().sum::<f64>() / 100.0
}

/// `n` sessions at period `ts_s` through one router for `seconds`.
fn configuration(n: usize, ts_s: f64, seconds: f64, out: &Path) -> Value {
    let dir = out.join(format!("{n}x{}hz", (1.0 / ts_s).round()));
    std::fs::create_dir_all(&dir).unwrap();
    let port = free_port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let router = spawn(
        Command::new(bin("teleop-router")).args(["--quiet", "--listen", &ep]),
        &dir.join("router.log"),
    );
    wait_listening(port, "teleop-router");
    let client = repo().join("deploy/client.json5");
    let ts = ts_s.to_string();
    let mut slaves = Vec::new();
    for i in 0..n {
        let sd = dir.join(format!("s{i}"));
        std::fs::create_dir_all(&sd).unwrap();
        let mut c = Command::new(bin("slave-site"));
        c.args(["--session", &format!("station{i}-{}", std::process::id())])
            .args(["--connect", &ep, "--ts", &ts])
            .arg("--scenario")
            .arg(repo().join("deploy/scenario-wall.toml"))
            .arg("--record")
            .arg(sd.join("slave.mcap"));
        slaves.push(spawn(&mut c, &sd.join("slave.log")));
    }
    std::thread::sleep(Duration::from_millis(500));
    let steal = StealMeter::start();
    let router_cpu0 = cpu_s(router.id());
    let started = Instant::now();
    let masters: Vec<Child> = (0..n)
        .map(|i| {
            let sd = dir.join(format!("s{i}"));
            let mut c = Command::new(bin("master-site"));
            c.args(["run", "--quiet", "--controller-kind", "pd"])
                .args(["--session", &format!("station{i}-{}", std::process::id())])
                .args(["--connect", &ep, "--ts", &ts])
                .args(["--duration-s", &seconds.to_string()])
                .arg("--config")
                .arg(&client)
                .arg("--record")
                .arg(sd.join("master.mcap"));
            if i == 0 {
                c.arg("--floor-probe");
            }
            spawn(&mut c, &sd.join("master.log"))
        })
        .collect();
    for (i, mut m) in masters.into_iter().enumerate() {
        let status = m.wait().unwrap();
        assert!(
            status.success(),
            "master {i} of {n}: {status}, see {}",
            dir.display()
        );
    }
    let wall = started.elapsed().as_secs_f64();
    let router_cpu = cpu_s(router.id()) - router_cpu0;
    let stolen = steal.share();
    for s in slaves {
        stop(s);
    }
    stop(router);
    let sessions: Vec<Value> = (0..n)
        .map(|i| report_of_run(&dir.join(format!("s{i}"))))
        .collect();
    let steal = 100.0 * stolen;
    let mut c = summarize(&sessions);
    c["sessions"] = json!(n);
    c["rate_hz"] = json!((1.0 / ts_s).round());
    c["wall_s"] = json!(wall);
    c["router_cpu_pct_per_session"] = json!(router_cpu / wall * 100.0 / n as f64);
    c["host_steal_pct"] = json!(steal);
    c
}

/// The sessions' figures, and the floor the first master measured.
fn summarize(sessions: &[Value]) -> Value {
    let floor = sessions[0]["floor"].clone();
    let floor_share = floor["deadline_misses"].as_f64().unwrap_or(f64::NAN)
        / floor["ticks"].as_f64().unwrap_or(f64::NAN);
    let per: Vec<Value> = sessions
        .iter()
        .map(|r| {
            let ticks = r["loop_period_us"]["count"].as_f64().unwrap_or(0.0) + 1.0;
            let share = r["deadline_misses"].as_f64().unwrap_or(f64::NAN) / ticks;
            json!({
                "rtt_ms": r["rtt_ms"],
                "transport_rtt_ms": r["transport_rtt_ms"],
                "deadline_miss_share": share,
                "deadline_miss_share_over_floor": share / floor_share,
            })
        })
        .collect();
    json!({
        "floor": floor,
        "floor_deadline_miss_share": floor_share,
        "per_session": per,
    })
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn row(c: &Value) -> String {
    let per = c["per_session"].as_array().unwrap();
    let m = |f: &dyn Fn(&Value) -> f64| median(per.iter().map(f).collect());
    let worst = |f: &dyn Fn(&Value) -> f64| per.iter().map(f).fold(f64::MIN, f64::max);
    format!(
        "| {} | {} Hz | {:.2} / {:.2} ms | {:.2} ms | {:.3} % (worst {:.3} %) | {:.3} % | {:.2} | {:.2} % | {:.1} % |",
        c["sessions"],
        c["rate_hz"],
        m(&|s| s["rtt_ms"]["p50"].as_f64().unwrap_or(f64::NAN)),
        m(&|s| s["rtt_ms"]["p99"].as_f64().unwrap_or(f64::NAN)),
        m(&|s| s["transport_rtt_ms"]["p50"].as_f64().unwrap_or(f64::NAN)),
        100.0 * m(&|s| s["deadline_miss_share"].as_f64().unwrap_or(f64::NAN)),
        100.0 * worst(&|s| s["deadline_miss_share"].as_f64().unwrap_or(f64::NAN)),
        100.0 * c["floor_deadline_miss_share"].as_f64().unwrap_or(f64::NAN),
        m(&|s| s["deadline_miss_share_over_floor"].as_f64().unwrap_or(f64::NAN)),
        c["router_cpu_pct_per_session"].as_f64().unwrap_or(f64::NAN),
        c["host_steal_pct"].as_f64().unwrap_or(f64::NAN),
    )
}

fn main() {
    let seconds = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<f64>().ok())
        .unwrap_or(8.0);
    let out = repo().join("target/bench-out/stations");
    std::fs::create_dir_all(&out).unwrap();
    let mut all = Vec::new();
    let plan: [(usize, f64); 7] = [
        (1, 0.005),
        (2, 0.005),
        (4, 0.005),
        (8, 0.005),
        (1, 0.001),
        (2, 0.001),
        (4, 0.001),
    ];
    for (n, ts) in plan {
        eprintln!("stations: {n} session(s) at {} Hz…", (1.0 / ts).round());
        let c = configuration(n, ts, seconds, &out);
        println!("{}", row(&c));
        all.push(c);
    }
    println!(
        "\n| sessions | rate | rtt p50 / p99 (median session) | transport p50 | deadline misses (median, worst) | floor | misses / floor | router CPU per session | host steal |\n|---|---|---|---|---|---|---|---|---|"
    );
    for c in &all {
        println!("{}", row(c));
    }
    println!("{}", serde_json::to_string_pretty(&json!(all)).unwrap());
}
