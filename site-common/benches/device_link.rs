//! What the teleop device link costs a site at 1 kHz (issue 10), side by side with the same
//! loop on a simulated device, rounds alternating: a site's tick (sample the device, a PD
//! force, command it) on a [`DevicePort`] whose device is `deploy/devices/example_device.c` —
//! compiled here with `cc`, a separate process streaming at its own 1 kHz — against the tick
//! stepping an in-process mass–spring–damper instead.
//!
//! Per case: the loop's period p99 error and deadline misses (the ticker's); the tick's work,
//! wake to command sent; for each new reading its **transit** (the device's send,
//! `device_time_ns` on CLOCK_MONOTONIC, to its arrival in the site's socket queue, the kernel's
//! stamp, on the same clock) and its **wait** (arrival to the tick that read it); the CPU of the
//! link's log thread (`/proc/self/task/*/schedstat`) and of the loop thread, per second of run.
//! (Until the loop read the socket itself, a receive thread took each reading into a slot and
//! the transit ended there; that thread's CPU was measured where the log thread's is now.)
//!
//! The link's **added latency** is transit + (tick work on the link − tick work simulated): what
//! a reading spends getting into the loop beyond what a simulated device costs. The wait is not
//! in it: it is the sampling any free-running device has against a site's tick (uniform over a
//! period), reported beside it. The link's **CPU** is the log thread's plus the loop thread's
//! excess over the simulated case (the loop's now includes the reads).
//!
//! A fourth case per round runs the link with the sites' `--cpu-latency-us 0` held (idle CPUs
//! poll instead of halting: the loop's own wake-up is then cheaper).
//!
//! `cargo bench -p teleop-site --bench device_link [-- SECONDS]` (default 5 s per case, three
//! rounds). Run as root (or with CAP_SYS_NICE) for the sites' SCHED_FIFO 10 loop; it says which
//! it got.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use teleop_protocol::device_link::DeviceMode;
use teleop_site::clock;
use teleop_site::device_map::DeviceMap;
use teleop_site::device_port::DevicePort;
use teleop_site::histogram::Histogram;
use teleop_site::Ticker;

use testkit::c_device;
use testkit::proc_stat;
mod support;

use support::{median, Sim};

/// The sites' loop priority.
const PRIORITY: u8 = 10;

#[derive(Clone, Copy, Debug, Default)]
struct Case {
    p99_error_us: f64,
    misses: u64,
    work_p50_us: f64,
    work_p99_us: f64,
    transit_p50_us: f64,
    transit_p99_us: f64,
    wait_p50_us: f64,
    log_cpu_pct: f64,
    loop_cpu_pct: f64,
    readings: u64,
}

fn device_binary() -> PathBuf {
    c_device::example_device(Path::new(env!("CARGO_TARGET_TMPDIR")))
}

fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// CLOCK_MONOTONIC in ns (the C device's clock).
fn monotonic_ns() -> u64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

/// On-CPU time of this process's thread named `name`, ns (schedstat's first field).
fn thread_cpu_ns(name: &str) -> u64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0;
    };
    for t in tasks.flatten() {
        let comm = std::fs::read_to_string(t.path().join("comm")).unwrap_or_default();
        if comm.trim() == name {
            let stat = std::fs::read_to_string(t.path().join("schedstat")).unwrap_or_default();
            return stat
                .split_whitespace()
                .next()
                .and_then(|v| v.parse().ok())
                .unwrap_or(0);
        }
    }
    0
}

/// One case on its own loop thread (promoted after every other thread exists, as the sites
/// are); `port` is the link, or `None` for the simulated device.
fn run_case(mut port: Option<DevicePort>, seconds: f64) -> (Case, bool) {
    let period = Duration::from_millis(1);
    let ticks = (seconds * 1000.0) as u64;
    let rx0 = thread_cpu_ns("device-log");
    let wall0 = Instant::now();
    let handle = std::thread::spawn(move || {
        let rt = teleop_site::realtime::promote_current_thread(PRIORITY).is_ok();
        // site clock − CLOCK_MONOTONIC, read back to back
        let offset = clock::now_ns() as i128 - monotonic_ns() as i128;
        let (mut work, mut transit, mut wait) =
            (Histogram::new(), Histogram::new(), Histogram::new());
        let mut sim = Sim::default();
        let mut last_seq = 0;
        let cpu0 = clock::thread_cpu_time();
        let mut t = Ticker::new(period);
        for _ in 0..ticks {
            let tick = t.wait();
            let wake = clock::instant_ns(tick.woke_at);
            match &mut port {
                Some(p) => {
                    p.sample(wake);
                    let x = p.axis(0).x_m;
                    p.command(DeviceMode::Apply, &[-50.0 * x], clock::now_ns());
                    if let Some(n) = p.last().filter(|n| n.reading.seq != last_seq) {
                        last_seq = n.reading.seq;
                        let sent = n.reading.device_time_ns as i128 + offset;
                        transit.record_ns((n.received_ns as i128 - sent).max(0) as u64);
                        wait.record_ns(wake.saturating_sub(n.received_ns));
                    }
                }
                None => {
                    let x = sim.x;
                    sim.step(-50.0 * x, 1e-3);
                }
            }
            work.record_ns(clock::now_ns().saturating_sub(wake));
        }
        let loop_cpu = clock::thread_cpu_time() - cpu0;
        let s = t.timing();
        let case = Case {
            p99_error_us: s.period_error_us.p99,
            misses: s.deadline_misses,
            work_p50_us: work.quantile_ns(0.5) / 1e3,
            work_p99_us: work.quantile_ns(0.99) / 1e3,
            transit_p50_us: transit.quantile_ns(0.5) / 1e3,
            transit_p99_us: transit.quantile_ns(0.99) / 1e3,
            wait_p50_us: wait.quantile_ns(0.5) / 1e3,
            loop_cpu_pct: loop_cpu.as_secs_f64() / seconds * 100.0,
            readings: transit.count(),
            ..Case::default()
        };
        (case, rt, port)
    });
    let (mut case, rt, port) = handle.join().unwrap();
    case.log_cpu_pct = if port.is_some() {
        (thread_cpu_ns("device-log").saturating_sub(rx0)) as f64 * 1e-9
            / wall0.elapsed().as_secs_f64()
            * 100.0
    } else {
        0.0
    };
    drop(port);
    (case, rt)
}

fn start_device(bin: &Path, port: u16, seconds: f64) -> Child {
    Command::new(bin)
        .args(["--site", &format!("127.0.0.1:{port}"), "--rate-hz", "1000"])
        .args(["--duration-s", &(seconds + 3.0).to_string()])
        .stdout(Stdio::null())
        .spawn()
        .expect("the device process starts")
}

fn udp_case(bin: &Path, seconds: f64) -> (Case, bool) {
    let port_no = free_udp_port();
    let port = DevicePort::start(
        format!("127.0.0.1:{port_no}").parse().unwrap(),
        DeviceMap::identity(1),
        20_000_000,
    )
    .unwrap();
    let mut device = start_device(bin, port_no, seconds);
    let mut probe = port;
    let waited = Instant::now();
    while probe.last().is_none() {
        probe.sample(clock::now_ns());
        assert!(
            waited.elapsed() < Duration::from_secs(5),
            "no reading from the device"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let out = run_case(Some(probe), seconds);
    let _ = device.kill();
    let _ = device.wait();
    out
}

fn print_case(what: &str, c: &Case) {
    println!(
        "{what:>4}  p99|err| {:>6.1} µs  misses {:>4}  work p50 {:>5.1} p99 {:>5.1} µs  transit p50 {:>5.1} p99 {:>6.1} µs  wait p50 {:>6.1} µs  log cpu {:>4.2} %  loop cpu {:>5.2} %  readings {}",
        c.p99_error_us, c.misses, c.work_p50_us, c.work_p99_us, c.transit_p50_us,
        c.transit_p99_us, c.wait_p50_us, c.log_cpu_pct, c.loop_cpu_pct, c.readings
    );
}

fn main() {
    clock::init();
    let stat0 = proc_stat::read_cpu_line();
    let seconds = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<f64>().ok())
        .unwrap_or(5.0);
    let bin = device_binary();
    let (mut sims, mut udps, mut polled) = (Vec::new(), Vec::new(), Vec::new());
    let mut realtime = true;
    for round in 1..=3 {
        println!("round {round}");
        let (s, rt_s) = run_case(None, seconds);
        print_case("sim", &s);
        let (u, rt_u) = udp_case(&bin, seconds);
        print_case("udp", &u);
        let (state, held) = teleop_site::cpu_latency::request("bench", Some(0));
        let (p, _) = udp_case(&bin, seconds);
        drop(held);
        print_case("udp0", &p);
        println!("      (udp0: --cpu-latency-us 0: {state:?})");
        realtime &= rt_s && rt_u;
        sims.push(s);
        udps.push(u);
        polled.push(p);
    }
    let m = |v: &[Case], f: fn(&Case) -> f64| median(v.iter().map(f).collect());
    let added_p50 =
        m(&udps, |c| c.transit_p50_us) + m(&udps, |c| c.work_p50_us) - m(&sims, |c| c.work_p50_us);
    let err_ratio = m(&udps, |c| c.p99_error_us) / m(&sims, |c| c.p99_error_us).max(1e-9);
    let cpu =
        m(&udps, |c| c.log_cpu_pct) + m(&udps, |c| c.loop_cpu_pct) - m(&sims, |c| c.loop_cpu_pct);
    println!(
        "medians of 3 ({}): added latency p50 {added_p50:.1} µs (transit {:.1} + work {:.1} − {:.1}); \
         loop period p99 error udp/sim {err_ratio:.2} ({:.1} / {:.1} µs); link CPU {cpu:.2} % of a core \
         (log thread {:.2} % + loop {:.2} − {:.2} %); reading wait p50 {:.1} µs (sampling, not added)",
        if realtime { "SCHED_FIFO 10" } else { "normal scheduling: not root?" },
        m(&udps, |c| c.transit_p50_us),
        m(&udps, |c| c.work_p50_us),
        m(&sims, |c| c.work_p50_us),
        m(&udps, |c| c.p99_error_us),
        m(&sims, |c| c.p99_error_us),
        m(&udps, |c| c.log_cpu_pct),
        m(&udps, |c| c.loop_cpu_pct),
        m(&sims, |c| c.loop_cpu_pct),
        m(&udps, |c| c.wait_p50_us),
    );
    let stat1 = proc_stat::read_cpu_line();
    println!(
        "the host stole {:.1} % of the CPU over the bench (/proc/stat)",
        100.0 * proc_stat::share_between(stat0, stat1)
    );
    println!(
        "with --cpu-latency-us 0: added latency p50 {:.1} µs (transit {:.1} + work {:.1} − {:.1})",
        m(&polled, |c| c.transit_p50_us) + m(&polled, |c| c.work_p50_us)
            - m(&sims, |c| c.work_p50_us),
        m(&polled, |c| c.transit_p50_us),
        m(&polled, |c| c.work_p50_us),
        m(&sims, |c| c.work_p50_us),
    );
}
