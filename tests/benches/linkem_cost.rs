//! linkem's cost (issue 16 §1, issue 18 §5): the CPU its threads take forwarding 2 × 1 kHz over
//! TCP at 20 ms each way — a client's 16-byte message every millisecond to an echo server and
//! each echo back, the traffic of `master-site demo --delay-ms 20` — and the round trip's error
//! over the same run, for each spin margin (`spin_us`) side by side: 200 µs (the margin before
//! 2026-12-20), 50 µs (the default since) and 0 (sleep only). Runs alternate between margins
//! so that a change of the host's mood hits all alike; medians of `ROUNDS` rounds.
//!
//! CPU is utime + stime of linkem's threads (named `tcp a_to_b …`, `tcp b_to_a …`, `tcp accept`,
//! `tcp conn …`) from `/proc/self/task`, over the window after a warm-up, in % of one core; the
//! round trip error is RTT − 40 ms as the client's thread sees it (it includes the echo and the
//! client's own wake-ups, so it bounds linkem's error from above). Beside it, per margin, the
//! added delay's |error| one way over UDP as `tests/linkem_timing.rs` measures it (kernel
//! receive stamps at the echo, minus the direct path's median; 1500 datagrams 2 ms apart at
//! 20 ms): linkem's own accuracy, without the client's wake-ups.
//!
//! Run: `cargo bench -p teleop-tests --bench linkem_cost`.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

use testkit::procs;

use teleop_tests::linkem::clock::sleep_until;
use teleop_tests::linkem::probe::{probe_udp, quantile, ProbeSpec, TcpEcho, UdpEcho};
use teleop_tests::linkem::realtime::{promote_current_thread, DEFAULT_PRIORITY};
use teleop_tests::linkem::{Linkem, RawConfig};

const ROUNDS: usize = 3;
const MARGINS_US: [u64; 3] = [200, 50, 0];
const WARMUP: Duration = Duration::from_millis(500);
const WINDOW: Duration = Duration::from_secs(3);
const DELAY_MS: f64 = 20.0;

/// CPU ticks (utime + stime) of this process's threads, by linkem direction.
#[derive(Default, Clone, Copy)]
struct Ticks {
    a_to_b: u64,
    b_to_a: u64,
    other: u64,
}

fn linkem_ticks() -> Ticks {
    let mut t = Ticks::default();
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return t;
    };
    for task in tasks.flatten() {
        let Ok(stat) = std::fs::read_to_string(task.path().join("stat")) else {
            continue;
        };
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let name = &stat[open + 1..close];
        let fields: Vec<&str> = stat[close + 2..].split_whitespace().collect();
        let ticks: u64 =
            fields[11].parse::<u64>().unwrap_or(0) + fields[12].parse::<u64>().unwrap_or(0);
        if name.starts_with("tcp a_to_b") {
            t.a_to_b += ticks;
        } else if name.starts_with("tcp b_to_a") {
            t.b_to_a += ticks;
        } else if name.starts_with("tcp accept") || name.starts_with("tcp conn") {
            t.other += ticks;
        }
    }
    t
}

/// One run's figures: CPU in % of a core (a_to_b, b_to_a, total) and RTT error p50/p99, ms.
struct Run {
    cpu_a: f64,
    cpu_b: f64,
    cpu_total: f64,
    err_p50_ms: f64,
    err_p99_ms: f64,
    udp_p50_ms: f64,
    udp_p99_ms: f64,
}

fn udp_spec(count: usize, interval: Duration) -> ProbeSpec {
    ProbeSpec {
        count,
        interval,
        payload_bytes: 64,
        linger: Duration::from_millis(200),
        rt_priority: DEFAULT_PRIORITY,
    }
}

/// |added delay − 20 ms| one way over UDP through linkem at `spin_us`: (p50, p99), ms.
fn udp_accuracy(spin_us: u64) -> anyhow::Result<(f64, f64)> {
    let echo = UdpEcho::start(DEFAULT_PRIORITY)?;
    let direct = probe_udp(echo.addr(), udp_spec(300, Duration::from_millis(1)))?;
    let base_ms = quantile(&direct.one_way_ms(&echo.take_arrivals()), 0.5);
    let text = format!(
        "listen = \"udp/127.0.0.1:0\"\ntarget = \"udp/{}\"\nspin_us = {spin_us}\n\
         [a_to_b]\ndelay_ms = {DELAY_MS}\n",
        echo.addr()
    );
    let link = Linkem::start(&RawConfig::from_toml("accuracy", &text)?.validate()?)?;
    let run = probe_udp(link.listen().addr, udp_spec(1500, Duration::from_millis(2)))?;
    let errors: Vec<f64> = run
        .one_way_ms(&echo.take_arrivals())
        .iter()
        .map(|t| (t - base_ms - DELAY_MS).abs())
        .collect();
    let _ = link.shutdown(); // its counters are not what this measures
    Ok((quantile(&errors, 0.5), quantile(&errors, 0.99)))
}

fn one_run(spin_us: u64) -> anyhow::Result<Run> {
    let echo = TcpEcho::start()?;
    let text = format!(
        "listen = \"tcp/127.0.0.1:0\"\ntarget = \"tcp/{}\"\nspin_us = {spin_us}\n\
         [a_to_b]\ndelay_ms = {DELAY_MS}\n[b_to_a]\ndelay_ms = {DELAY_MS}\n",
        echo.addr()
    );
    let link = Linkem::start(&RawConfig::from_toml("cost", &text)?.validate()?)?;
    let stream = TcpStream::connect(link.listen().addr)?;
    stream.set_nodelay(true)?;
    let mut reader = stream.try_clone()?;
    let stop = Arc::new(AtomicBool::new(false));
    let start = Instant::now();
    let sent_at: Arc<Vec<std::sync::atomic::AtomicU64>> = Arc::new(
        (0..20_000)
            .map(|_| std::sync::atomic::AtomicU64::new(0))
            .collect(),
    );
    let sender = {
        let (stop, sent_at) = (Arc::clone(&stop), Arc::clone(&sent_at));
        let mut writer = stream;
        thread::Builder::new()
            .name("bench sender".into())
            .spawn(move || {
                let _ = promote_current_thread(DEFAULT_PRIORITY);
                let mut seq: u32 = 0;
                while !stop.load(Ordering::Relaxed) && (seq as usize) < sent_at.len() {
                    sleep_until(start + Duration::from_millis(u64::from(seq)));
                    let mut msg = [0u8; 16];
                    msg[..4].copy_from_slice(&seq.to_le_bytes());
                    sent_at[seq as usize]
                        .store(start.elapsed().as_nanos() as u64, Ordering::Relaxed);
                    if writer.write_all(&msg).is_err() {
                        break;
                    }
                    seq += 1;
                }
            })?
    };
    let _ = promote_current_thread(DEFAULT_PRIORITY);
    let mut errors = Vec::new();
    let (mut t0, mut opened) = (linkem_ticks(), None);
    let mut buf = [0u8; 16];
    reader.set_read_timeout(Some(Duration::from_secs(2)))?;
    while start.elapsed() < WARMUP + WINDOW + Duration::from_millis(100) {
        reader.read_exact(&mut buf)?;
        let now = start.elapsed().as_nanos() as u64;
        let seq = u32::from_le_bytes(buf[..4].try_into()?) as usize;
        let rtt_ms = (now - sent_at[seq].load(Ordering::Relaxed)) as f64 / 1e6;
        if start.elapsed() >= WARMUP {
            if opened.is_none() {
                (t0, opened) = (linkem_ticks(), Some(Instant::now()));
            }
            errors.push((rtt_ms - 2.0 * DELAY_MS).abs());
        }
    }
    let t1 = linkem_ticks();
    let wall = opened.map_or(1.0, |o| o.elapsed().as_secs_f64());
    stop.store(true, Ordering::Relaxed);
    let _ = sender.join();
    let hz = 100.0; // USER_HZ on Linux
    let pct = |ticks: u64| 100.0 * ticks as f64 / hz / wall;
    let (a, b, o) = (
        t1.a_to_b - t0.a_to_b,
        t1.b_to_a - t0.b_to_a,
        t1.other - t0.other,
    );
    let (udp_p50_ms, udp_p99_ms) = udp_accuracy(spin_us)?;
    Ok(Run {
        udp_p50_ms,
        udp_p99_ms,
        cpu_a: pct(a),
        cpu_b: pct(b),
        cpu_total: pct(a + b + o),
        err_p50_ms: quantile(&errors, 0.5),
        err_p99_ms: quantile(&errors, 0.99),
    })
}

fn main() -> anyhow::Result<()> {
    println!(
        "linkem cost: TCP, 2 × 1 kHz, {DELAY_MS} ms each way, {ROUNDS} rounds of {WINDOW:?}, medians"
    );
    let host = procs::StealMeter::start();
    let mut runs: Vec<Vec<Run>> = MARGINS_US.iter().map(|_| Vec::new()).collect();
    for round in 0..ROUNDS {
        for (i, &spin) in MARGINS_US.iter().enumerate() {
            let r = one_run(spin)?;
            eprintln!(
                "round {} spin {spin:>3} µs: CPU {:.1} % ({:.1} + {:.1}), |RTT error| p50 {:.3} ms p99 {:.3} ms, UDP one way p50 {:.3} p99 {:.3} ms",
                round + 1,
                r.cpu_total,
                r.cpu_a,
                r.cpu_b,
                r.err_p50_ms,
                r.err_p99_ms,
                r.udp_p50_ms,
                r.udp_p99_ms
            );
            runs[i].push(r);
        }
    }
    println!(
        "| spin_us | CPU total, % of a core | a_to_b | b_to_a | round-trip error p50 | p99 \
         | UDP one-way error p50 | p99 |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (i, spin) in MARGINS_US.iter().enumerate() {
        let med = |f: fn(&Run) -> f64| quantile(&runs[i].iter().map(f).collect::<Vec<_>>(), 0.5);
        println!(
            "| {spin} | {:.1} | {:.1} | {:.1} | {:.3} ms | {:.3} ms | {:.3} ms | {:.3} ms |",
            med(|r| r.cpu_total),
            med(|r| r.cpu_a),
            med(|r| r.cpu_b),
            med(|r| r.err_p50_ms),
            med(|r| r.err_p99_ms),
            med(|r| r.udp_p50_ms),
            med(|r| r.udp_p99_ms)
        );
    }
    println!("host steal over the bench: {:.1} %", 100.0 * host.share());
    Ok(())
}
