//! What a ROS 2 robot as the slave device costs the loop (issue 11, "Performance"), side by
//! side with the same loop on a simulated device, rounds alternating: a slave's tick (sample
//! the newest joint state, a PD force, publish the effort command) on a [`Ros2RobotLink`]
//! whose robot is `tests/python/ros2_robot.py` — a separate process on Eclipse's Zenoh client,
//! publishing joint states at its own 1 kHz — against the tick stepping an in-process
//! mass–spring–damper instead.
//!
//! Per case: the loop's period p99 error and deadline misses (the ticker's); the tick's work,
//! wake to command put; for each new joint state its **transit** (the robot's put, the
//! attachment's source timestamp on CLOCK_REALTIME, to the link's callback storing it, on the
//! same clock) and its **wait** (stored to the tick that used it).
//!
//! The **added latency from joint state received to command published** is transit + (tick
//! work on the robot − tick work simulated): what a joint state spends getting into the loop
//! and the command getting out, beyond what a simulated device costs. The wait is the sampling
//! any free-running device has against a site's tick (uniform over a period), reported beside.
//!
//! `TELEOP_PYTHON=… cargo bench -p teleop-site --bench ros2_robot [-- SECONDS]` (default 5 s
//! per case, three rounds); without `TELEOP_PYTHON` it says so and measures nothing. Run as
//! root for the sites' SCHED_FIFO 10 loop.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use teleop_site::clock;
use teleop_site::histogram::Histogram;
use teleop_site::ros2_robot::Ros2RobotLink;
use teleop_site::ros2_robot_config::Ros2RobotConfig;
use teleop_site::zenoh::{self, Wait};
use teleop_site::Ticker;

use testkit::proc_stat;
mod support;

use support::{median, Sim};

const PRIORITY: u8 = 10;

#[derive(Clone, Copy, Debug, Default)]
struct Case {
    p99_error_us: f64,
    misses: u64,
    work_p50_us: f64,
    transit_p50_us: f64,
    transit_p99_us: f64,
    wait_p50_us: f64,
    loop_cpu_pct: f64,
    joint_states: u64,
}

fn run_case(mut link: Option<Ros2RobotLink>, seconds: f64) -> (Case, bool) {
    let ticks = (seconds * 1000.0) as u64;
    let handle = std::thread::spawn(move || {
        let rt = teleop_site::realtime::promote_current_thread(PRIORITY).is_ok();
        let (mut work, mut transit, mut wait) =
            (Histogram::new(), Histogram::new(), Histogram::new());
        let mut sim = Sim::default();
        let mut last_ns = 0;
        let cpu0 = clock::thread_cpu_time();
        let mut t = Ticker::new(Duration::from_millis(1));
        for _ in 0..ticks {
            let tick = t.wait();
            let wake = clock::instant_ns(tick.woke_at);
            match &mut link {
                Some(l) => {
                    let newest = l.newest();
                    let x = newest.map_or(0.0, |a| a.sample.position[0]);
                    l.command(std::iter::once((1, -50.0 * x)));
                    if let Some(a) = newest.filter(|a| a.received_ns != last_ns) {
                        last_ns = a.received_ns;
                        if let Some(tr) = a.transit_ns {
                            transit.record_ns(tr);
                        }
                        wait.record_ns(wake.saturating_sub(a.received_ns));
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
            transit_p50_us: transit.quantile_ns(0.5) / 1e3,
            transit_p99_us: transit.quantile_ns(0.99) / 1e3,
            wait_p50_us: wait.quantile_ns(0.5) / 1e3,
            loop_cpu_pct: loop_cpu.as_secs_f64() / seconds * 100.0,
            joint_states: wait.count(),
        };
        (case, rt, link)
    });
    let (case, rt, link) = handle.join().unwrap();
    drop(link);
    (case, rt)
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn start_robot(python: &std::ffi::OsStr, port: u16, seconds: f64) -> Child {
    Command::new(python)
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../tests/python/ros2_robot.py"
        ))
        .args([
            "--listen",
            &format!("tcp/127.0.0.1:{port}"),
            "--domain",
            "7",
        ])
        .args(["--seconds", &(seconds + 10.0).to_string()])
        .args(["--joint-states", "/arm/joint_states", "--wrench", "/arm/ft"])
        .args(["--effort", "/arm/effort_controller/commands"])
        .args(["--joints", "wrist,elbow,shoulder", "--joint", "elbow"])
        .args(["--command-joints", "shoulder,elbow,wrist"])
        .stdout(Stdio::null())
        .spawn()
        .expect("the robot starts")
}

fn robot_case(python: &std::ffi::OsStr, session: &zenoh::Session, seconds: f64) -> (Case, bool) {
    let port = free_port();
    let mut robot = start_robot(python, port, seconds);
    let config = Ros2RobotConfig::from_toml_str(
        &format!(
            "domain_id = 7\njoint_states = \"/arm/joint_states\"\n\
             effort_command = \"/arm/effort_controller/commands\"\n\
             command_joints = [\"shoulder\", \"elbow\", \"wrist\"]\n\
             connect = [\"tcp/127.0.0.1:{port}\"]\n[[axis]]\njoint = \"elbow\"\n"
        ),
        1,
    )
    .unwrap();
    let link = Ros2RobotLink::start(&config, session).unwrap();
    let waited = Instant::now();
    while link.newest().is_none() {
        assert!(
            waited.elapsed() < Duration::from_secs(20),
            "no joint state from the robot"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = run_case(Some(link), seconds);
    let _ = robot.kill();
    let _ = robot.wait();
    out
}

fn print_case(what: &str, c: &Case) {
    println!(
        "{what:>5}  p99|err| {:>6.1} µs  misses {:>4}  work p50 {:>5.1} µs  transit p50 {:>6.1} p99 {:>7.1} µs  wait p50 {:>6.1} µs  loop cpu {:>5.2} %  joint states {}",
        c.p99_error_us, c.misses, c.work_p50_us, c.transit_p50_us, c.transit_p99_us,
        c.wait_p50_us, c.loop_cpu_pct, c.joint_states
    );
}

fn main() {
    clock::init();
    let Some(python) = std::env::var_os("TELEOP_PYTHON") else {
        println!("TELEOP_PYTHON is not set (a python with eclipse-zenoh and mcap-ros2-support, as .ci/run installs): nothing measured");
        return;
    };
    let stat0 = proc_stat::read_cpu_line();
    let seconds = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<f64>().ok())
        .unwrap_or(5.0);
    // The site's own session (unused by the robot, which gets one of its own via `connect`).
    let mut config = zenoh::Config::default();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let session = zenoh::open(config).wait().unwrap();
    let (mut sims, mut robots) = (Vec::new(), Vec::new());
    let mut realtime = true;
    for round in 1..=3 {
        println!("round {round}");
        let (s, rt_s) = run_case(None, seconds);
        print_case("sim", &s);
        let (r, rt_r) = robot_case(&python, &session, seconds);
        print_case("ros2", &r);
        realtime &= rt_s && rt_r;
        sims.push(s);
        robots.push(r);
    }
    let m = |v: &[Case], f: fn(&Case) -> f64| median(v.iter().map(f).collect());
    let added = m(&robots, |c| c.transit_p50_us) + m(&robots, |c| c.work_p50_us)
        - m(&sims, |c| c.work_p50_us);
    println!(
        "medians of 3 ({}): added latency p50, joint state received to command published, \
         {added:.1} µs (transit {:.1} + work {:.1} − {:.1}); loop period p99 error ros2/sim {:.2} \
         ({:.1} / {:.1} µs); loop CPU {:.2} / {:.2} %; joint-state wait p50 {:.1} µs (sampling, \
         not added)",
        if realtime {
            "SCHED_FIFO 10"
        } else {
            "normal scheduling: not root?"
        },
        m(&robots, |c| c.transit_p50_us),
        m(&robots, |c| c.work_p50_us),
        m(&sims, |c| c.work_p50_us),
        m(&robots, |c| c.p99_error_us) / m(&sims, |c| c.p99_error_us).max(1e-9),
        m(&robots, |c| c.p99_error_us),
        m(&sims, |c| c.p99_error_us),
        m(&robots, |c| c.loop_cpu_pct),
        m(&sims, |c| c.loop_cpu_pct),
        m(&robots, |c| c.wait_p50_us),
    );
    let stat1 = proc_stat::read_cpu_line();
    println!(
        "the host stole {:.1} % of the CPU over the bench (/proc/stat)",
        100.0 * proc_stat::share_between(stat0, stat1)
    );
}
