//! The hidden `bench` and `pong` subcommands: the runtime benchmarks of issue 5, side by side
//! in one run (`cargo build --release -p master-site -p teleop-tools -p slave-site` first, then
//! `target/release/master-site bench`).
//!
//! 1. The networked loop (H∞ kappa1, free-then-wall, both sites on loopback) at 1 kHz with
//!    recording on, at 1 kHz with recording off (both sites), and at 4 kHz with recording on,
//!    all with the sites' default real-time setup (SCHED_FIFO `--rt-priority 10`, no CPU
//!    latency request); then 1 kHz recorded with idle CPUs polling (`--cpu-latency-us 0`), and
//!    at normal scheduling (`--rt-priority 0`), to show what each does:
//!    loop period p50/p99/max, |period − Ts| p99, deadline misses, round-trip time.
//! 2. A plain Zenoh ping/pong over the same configuration and transport (TCP loopback, the
//!    control QoS profile, a payload the size of a one-axis `SlaveCommand`), paced at 1 kHz,
//!    against the loop's round trip less the slave's dwell (command receipt to the state
//!    echoing it, from the slave's recording) — the dwell waits for the slave's tick and is
//!    no transport cost. The pinger spins while it waits (the named baseline); a second
//!    ping/pong blocks on a channel instead, as Zenoh's `z_ping` does, so that its CPU may
//!    idle between the legs like the sites' — on a VM whose idle vCPUs halt, that wake-up is
//!    most of the difference.
//! 3. The machine's floor: beside every loop run, an idle loop on the sites' ticker at the
//!    master's priority (`run --floor-probe`), and each run's misses and p99 period error as
//!    ratios to its (`against_floor`, issue 16 §5: target ≤ 1.2); then (`bench_floor`) the
//!    hypervisor's steal time during every run, and two idle loops on their own for as long as
//!    a loop run.
//!
//! Prints a JSON object of the numbers on stdout.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;
use teleop_protocol::{keys, qos, Axes, CdrMessage, CommandMode, SessionName, SlaveCommand};
use teleop_site::zenoh::Wait;
use teleop_site::{session, CommonArgs, RtConfig, Shutdown};

use super::bench_floor;
use crate::demo::children::{free_port, Running};
use crate::demo::pair::{run_pair, PairConfig};
use crate::report;
use master_site::controller::ControllerKind;
use teleop_site::histogram::exact_quantiles;

/// Flags of `master-site bench`.
#[derive(Args, Clone, Debug)]
pub struct BenchArgs {
    /// Scenario seconds per loop run.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    pub seconds: f64,
    /// Pings of the plain Zenoh ping/pong.
    #[arg(long, value_name = "N", default_value_t = 5000)]
    pub pings: usize,
    /// Working directory (recordings, controller cache).
    #[arg(long, value_name = "DIR", default_value = "target/bench-out")]
    pub out: PathBuf,
}

/// Flags of `master-site pong`.
#[derive(Args, Clone, Debug)]
pub struct PongArgs {
    /// Session, endpoints.
    #[command(flatten)]
    pub common: CommonArgs,
}

/// `master-site pong`: republishes every ping payload on the pong key until stopped.
pub fn pong(args: &PongArgs) -> Result<()> {
    let shutdown = Shutdown::install()?;
    let z = session::open(&args.common)?;
    let publisher = teleop_site::qos::apply(
        z.declare_publisher(keys::bench_pong(&args.common.session)),
        qos::CONTROL,
    )
    .wait()
    .map_err(|e| anyhow::anyhow!("declaring the pong publisher: {e}"))?;
    let _sub = z
        .declare_subscriber(keys::bench_ping(&args.common.session))
        .callback(move |sample| {
            let _ = publisher.put(sample.payload().clone()).wait(); // a lost pong is a lost sample, counted by the pinger
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the ping subscriber: {e}"))?;
    while !shutdown.requested() {
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

/// How the pinger waits for its pong.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum PingWait {
    /// Spinning on the CPU: the named baseline (its CPU never idles while it waits).
    Spin,
    /// Blocked on a channel the subscriber's callback sends to, as Zenoh's own `z_ping` does:
    /// its CPU may idle while it waits, as the sites' do between ticks.
    Block,
}

/// Plain ping/pong: `n` pings paced at 1 kHz, each waiting for its pong as `wait` says; RTT µs.
/// The ping: a one-axis zero command (the size of a real one).
fn ping_command(session: SessionName, seq: u64) -> Result<SlaveCommand> {
    Ok(SlaveCommand {
        passivity: teleop_protocol::Passivity::Observe,
        energy: teleop_protocol::PortEnergy::default(),
        session,
        seq,
        send_time_ns: 0,
        mode: CommandMode::Engage,
        f_sa: Axes::zeros(1)?,
    })
}

fn ping_pong(n: usize, wait: PingWait) -> Result<Vec<f64>> {
    let session = SessionName::new(&format!("bench-pp-{}", std::process::id()))?;
    let port = free_port()?;
    let exe = std::env::current_exe()?;
    let pong_args = vec![
        "pong".to_owned(),
        "--session".to_owned(),
        session.to_string(),
        "--listen".to_owned(),
        format!("tcp/127.0.0.1:{port}"),
    ];
    let pong = Running::spawn("pong", &exe, &pong_args)?;
    let mut common = CommonArgs::new(session);
    common.connect = vec![format!("tcp/127.0.0.1:{port}")];
    let z = session::open(&common)?;
    let last = Arc::new(AtomicU64::new(0));
    let seen = Arc::clone(&last);
    let (pong_tx, pong_rx) = std::sync::mpsc::sync_channel::<u64>(64);
    let _sub = z
        .declare_subscriber(keys::bench_pong(&session))
        .callback(move |sample| {
            let b = sample.payload().to_bytes();
            if let Ok(cmd) = SlaveCommand::decode(&b) {
                seen.store(cmd.seq, Ordering::Release);
                let _ = pong_tx.try_send(cmd.seq); // full: the waiter already has a newer seq to see
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the pong subscriber: {e}"))?;
    let publisher = teleop_site::qos::apply(
        z.declare_publisher(keys::bench_ping(&session)),
        qos::CONTROL,
    )
    .wait()
    .map_err(|e| anyhow::anyhow!("declaring the ping publisher: {e}"))?;
    let mut buf = Vec::with_capacity(teleop_protocol::MAX_ENCODED_LEN);
    let mut rtts = Vec::with_capacity(n);
    let warmup = 200;
    let start = Instant::now();
    for k in 0..(n + warmup) as u64 {
        let seq = k + 1;
        ping_command(session, seq)?.encode_into(&mut buf);
        let t0 = Instant::now();
        publisher
            .put(buf.as_slice())
            .wait()
            .map_err(|e| anyhow::anyhow!("ping: {e}"))?;
        let deadline = t0 + Duration::from_millis(100);
        match wait {
            PingWait::Spin => {
                while last.load(Ordering::Acquire) < seq && Instant::now() < deadline {
                    std::hint::spin_loop();
                }
            }
            PingWait::Block => {
                while let Some(left) = deadline.checked_duration_since(Instant::now()) {
                    match pong_rx.recv_timeout(left) {
                        Ok(s) if s >= seq => break,
                        Ok(_) => {}
                        Err(_) => break,
                    }
                }
            }
        }
        if last.load(Ordering::Acquire) >= seq && k >= warmup as u64 {
            rtts.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        // Pace at 1 kHz like the loop (the first pongs wait for the link to come up).
        let next = start + Duration::from_millis(k + 1);
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    drop(pong.stop(Duration::from_secs(2))?);
    Ok(rtts)
}

fn loop_run(
    args: &BenchArgs,
    name: &str,
    ts_s: f64,
    record: bool,
    realtime: RtConfig,
    shutdown: &Shutdown,
) -> Result<serde_json::Value> {
    eprintln!("bench: loop {name} ({} s)…", args.seconds);
    let c = PairConfig {
        design_back_off: None,
        out: args.out.clone(),
        stem: format!("{name}-"),
        session: format!("bench-{name}-{}", std::process::id()),
        ts_s,
        duration_s: args.seconds,
        delay_ms: 0.0,
        jitter_ms: 0.0,
        playout_ms: None,
        design_delay_ms: 0.0,
        scenario: teleop_synth::sim::Scenario::free_then_wall(),
        controller_kind: ControllerKind::Hinf,
        preset: ("kappa1".into(), 0),
        design_variation_ms: 0.0,
        slave_device: teleop_site::device_args::DeviceArgs::default(),
        master_device: teleop_site::device_args::DeviceArgs::default(),
        record,
        quiet: true,
        realtime,
        catch_up: true,
        // The machine's floor beside each run (and once more on its own, after them).
        floor_probe: true,
        ros2: None,
        master_live: teleop_site::live::LiveArgs::default(),
        slave_live: teleop_site::live::LiveArgs::default(),
    };
    let (r, steal_ms) = bench_floor::with_steal(|| run_pair(&c, shutdown))?;
    let m = &r.master.run;
    let t = &m.loop_timing;
    let mut v = json!({
        "ts_us": ts_s * 1e6,
        "recording": record,
        "rt_priority": realtime.priority,
        "cpu_latency_us": realtime.cpu_latency_us,
        "loop_timing": t,
        "deadline_miss_fraction": t.deadline_misses as f64 / t.ticks.max(1) as f64,
        "rtt_ms": m.rtt_ms,
        "steal_ms": steal_ms,
    });
    if let Some(f) = m.floor {
        let floor = report::FloorFigures {
            ticks: f.ticks,
            deadline_misses: f.deadline_misses,
            period_error_p99_us: f.period_error_us.p99,
        };
        v["floor_beside"] = json!(floor);
        v["against_floor"] = json!(report::AgainstFloor::of(
            t.deadline_misses,
            Some(t.ticks),
            Some(t.period_error_us.p99),
            &floor,
        ));
    }
    if let (Some(mm), Some(sm)) = (&r.master_mcap, &r.slave_mcap) {
        let (rep, _) =
            report::write_report(mm, Some(sm), &args.out.join(format!("{name}-report")))?;
        v["transport_rtt_ms"] = json!(rep.transport_rtt_ms);
        v["slave_dwell_us"] = json!(rep.slave.map(|s| s.dwell_us));
    }
    Ok(v)
}

/// `master-site bench`.
pub fn main(args: &BenchArgs) -> Result<()> {
    let shutdown = Shutdown::install()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    // The sites' defaults: SCHED_FIFO 10, no CPU latency request.
    let rt = CommonArgs::new(SessionName::new("bench")?).realtime();
    let on_1k = loop_run(args, "1khz-rec", 1e-3, true, rt, &shutdown)?;
    let off_1k = loop_run(args, "1khz-norec", 1e-3, false, rt, &shutdown)?;
    let on_4k = loop_run(args, "4khz-rec", 2.5e-4, true, rt, &shutdown)?;
    // The same 1 kHz recorded run with idle CPUs polling (`--cpu-latency-us 0`), then with
    // nothing asked (normal scheduling): what each does, side by side.
    let polling = RtConfig {
        cpu_latency_us: Some(0),
        ..rt
    };
    let poll_1k = loop_run(args, "1khz-rec-poll", 1e-3, true, polling, &shutdown)?;
    let nort_1k = loop_run(args, "1khz-rec-nort", 1e-3, true, RtConfig::NONE, &shutdown)?;
    // What the machine allows a loop with no work at all, at the same priority.
    let (mut floor, floor_steal) =
        bench_floor::with_steal(|| bench_floor::floor_run(args.seconds, 1e-3, rt))?;
    floor["steal_ms"] = json!(floor_steal);
    eprintln!("bench: plain Zenoh ping/pong ({} pings)…", args.pings);
    let pp = exact_quantiles(&ping_pong(args.pings, PingWait::Spin)?);
    eprintln!(
        "bench: plain Zenoh ping/pong, blocking wait ({} pings)…",
        args.pings
    );
    let pp_block = exact_quantiles(&ping_pong(args.pings, PingWait::Block)?);
    let p = |v: &serde_json::Value, k: &str, q: &str| v[k][q].as_f64().unwrap_or(f64::NAN);
    let timing = |v: &serde_json::Value, k: &str, q: &str| p(&v["loop_timing"], k, q);
    let transport_p50_us = p(&on_1k, "transport_rtt_ms", "p50") * 1e3;
    let loop_p50_us = p(&on_1k, "rtt_ms", "p50") * 1e3;
    let result = json!({
        "loop_1khz_recording": on_1k,
        "loop_1khz_no_recording": off_1k,
        "loop_4khz_recording": on_4k,
        "loop_1khz_recording_idle_polling": poll_1k,
        "loop_1khz_recording_normal_priority": nort_1k,
        "floor_1khz_idle_loops": floor,
        "ping_pong_us": pp,
        "ping_pong_blocking_us": pp_block,
        "ratios": {
            "transport_rtt_p50_over_ping_pong_p50": transport_p50_us / pp.p50,
            "transport_rtt_p50_over_ping_pong_blocking_p50": transport_p50_us / pp_block.p50,
            "loop_rtt_p50_over_ping_pong_p50": loop_p50_us / pp.p50,
            "period_p99_recording_on_over_off": timing(&on_1k, "period_us", "p99") / timing(&off_1k, "period_us", "p99"),
            "jitter_p99_recording_on_over_off": timing(&on_1k, "period_error_us", "p99") / timing(&off_1k, "period_error_us", "p99"),
            "jitter_mean_recording_on_over_off": timing(&on_1k, "period_error_us", "mean") / timing(&off_1k, "period_error_us", "mean"),
        },
    });
    master_site::cli::print_stdout(&serde_json::to_string_pretty(&result)?)?;
    Ok(())
}
