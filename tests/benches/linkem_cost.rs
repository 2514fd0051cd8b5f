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
//! client's own wake-ups, so it bounds linkem's error from above). The same run's one-way
//! errors each way are linkem's own accuracy over TCP: |one-way time − direct path's median −
//! 20 ms| where a → b is the client's send to the echo's kernel receive stamp and b → a the
//! echo's stamp to the client's kernel receive stamp (`rxstamp::recv_stream`; the direct path
//! is 300 frames straight to the echo before each run). Beside it, per margin, the added
//! delay's |error| one way over UDP as `tests/linkem_timing.rs` measures it (kernel receive
//! stamps at the echo, minus the direct path's median; 1500 datagrams 2 ms apart at 20 ms).
//!
//! Each round says the host's steal over its window and the direct path's own spread (p99 of
//! |one-way − median| over its 300 frames), so a round the host spoiled is seen as such.
//!
//! Run: `cargo bench -p teleop-tests --bench linkem_cost`.

use std::io::Write;
use std::net::{SocketAddr, TcpStream};
use std::thread;
use std::time::{Duration, Instant};

use testkit::procs;

use teleop_tests::linkem::clock::sleep_until;
use teleop_tests::linkem::probe::{probe_udp, quantile, Framer, ProbeSpec, TcpEcho, UdpEcho};
use teleop_tests::linkem::realtime::{promote_current_thread, DEFAULT_PRIORITY};
use teleop_tests::linkem::rxstamp;
use teleop_tests::linkem::{Linkem, RawConfig};

const ROUNDS: usize = 3;
const MARGINS_US: [u64; 3] = [200, 50, 0];
const WARMUP: Duration = Duration::from_millis(500);
const WINDOW: Duration = Duration::from_secs(3);
const DELAY_MS: f64 = 20.0;
/// A frame of the bench's traffic: the master's command is about this size.
const FRAME: usize = 16;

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
    /// |one-way error| a → b over TCP (send to the echo's kernel stamp), p50 and p99, ms.
    there_p50_ms: f64,
    there_p99_ms: f64,
    /// |one-way error| b → a (the echo's stamp to the client's kernel stamp), ms.
    back_p50_ms: f64,
    back_p99_ms: f64,
    /// The host's steal over the TCP window, %: a round it spoiled is told apart by this.
    steal_pct: f64,
    /// The direct path's own |one-way − its median| p99 (both ways pooled), ms: the floor the
    /// kernel, the threads and the host set without linkem, in the same run.
    floor_p99_ms: f64,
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

/// What one TCP session through an echo saw: per sequence number the send instant, the
/// echo's kernel-stamped arrival, and the echo's back at the client (kernel stamp, and when
/// the client's thread read it).
struct Trace {
    sent: Vec<Instant>,
    there: Vec<Option<Instant>>,
    back: Vec<Option<Instant>>,
    back_read: Vec<Option<Instant>>,
}

fn by_seq(n: usize, log: &[(u64, Instant)]) -> Vec<Option<Instant>> {
    let mut v = vec![None; n];
    for &(seq, at) in log {
        if let Some(slot @ None) = usize::try_from(seq).ok().and_then(|i| v.get_mut(i)) {
            *slot = Some(at);
        }
    }
    v
}

/// Sends a `FRAME`-byte frame every millisecond for `length` to `addr` (linkem or the echo
/// itself) and reads the echoes, all three threads at linkem's priority.
fn drive(addr: SocketAddr, echo: &TcpEcho, length: Duration) -> anyhow::Result<Trace> {
    let count = length.as_millis() as usize;
    let stream = TcpStream::connect(addr)?;
    stream.set_nodelay(true)?;
    rxstamp::enable(&stream)?;
    let reader = stream.try_clone()?;
    let start = Instant::now();
    let sender = {
        let mut writer = stream;
        thread::Builder::new().name("bench sender".into()).spawn(
            move || -> std::io::Result<Vec<Instant>> {
                let _ = promote_current_thread(DEFAULT_PRIORITY);
                let mut sent = Vec::with_capacity(count);
                for seq in 0..count as u64 {
                    sleep_until(start + Duration::from_millis(seq));
                    let mut msg = [0u8; FRAME];
                    msg[..8].copy_from_slice(&seq.to_le_bytes());
                    sent.push(Instant::now());
                    writer.write_all(&msg)?;
                }
                Ok(sent)
            },
        )?
    };
    let _ = promote_current_thread(DEFAULT_PRIORITY);
    reader.set_read_timeout(Some(Duration::from_secs(2)))?;
    let (mut framer, mut back, mut back_read) = (Framer::new(FRAME), Vec::new(), Vec::new());
    let mut buf = [0u8; 4096];
    while back.len() < count {
        let (n, at) = rxstamp::recv_stream(&reader, &mut buf)?;
        anyhow::ensure!(n > 0, "the echo closed the connection");
        let read_at = Instant::now();
        let before = back.len();
        framer.push(&buf[..n], at, &mut back);
        back_read.extend(back[before..].iter().map(|&(seq, _)| (seq, read_at)));
    }
    let sent = sender
        .join()
        .map_err(|_| anyhow::anyhow!("sender panicked"))??;
    Ok(Trace {
        there: by_seq(count, &echo.take_arrivals()),
        back: by_seq(count, &back),
        back_read: by_seq(count, &back_read),
        sent,
    })
}

/// One way's times in ms (there: send → echo; back: echo → client), from `skip` on.
fn one_way_ms(trace: &Trace, skip: usize) -> (Vec<f64>, Vec<f64>) {
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let (mut there, mut back) = (Vec::new(), Vec::new());
    for i in skip..trace.sent.len() {
        if let (Some(t), Some(b)) = (trace.there[i], trace.back[i]) {
            there.push(ms(t.saturating_duration_since(trace.sent[i])));
            back.push(ms(b.saturating_duration_since(t)));
        }
    }
    (there, back)
}

/// CPU of linkem's threads over [`WINDOW`] after [`WARMUP`], sampled beside the session.
fn sample_cpu() -> thread::JoinHandle<(Ticks, Ticks, f64)> {
    thread::spawn(|| {
        thread::sleep(WARMUP);
        let (t0, opened) = (linkem_ticks(), Instant::now());
        thread::sleep(WINDOW);
        (t0, linkem_ticks(), opened.elapsed().as_secs_f64())
    })
}

fn one_run(spin_us: u64) -> anyhow::Result<Run> {
    let echo = TcpEcho::start_framed(FRAME, DEFAULT_PRIORITY)?;
    // The direct path's one-way times: what the kernel and the threads cost without linkem.
    let direct = drive(echo.addr(), &echo, Duration::from_millis(300))?;
    let (there, back) = one_way_ms(&direct, 0);
    let (base_there, base_back) = (quantile(&there, 0.5), quantile(&back, 0.5));
    let floor: Vec<f64> = there
        .iter()
        .map(|t| (t - base_there).abs())
        .chain(back.iter().map(|t| (t - base_back).abs()))
        .collect();
    let text = format!(
        "listen = \"tcp/127.0.0.1:0\"\ntarget = \"tcp/{}\"\nspin_us = {spin_us}\n\
         [a_to_b]\ndelay_ms = {DELAY_MS}\n[b_to_a]\ndelay_ms = {DELAY_MS}\n",
        echo.addr()
    );
    let link = Linkem::start(&RawConfig::from_toml("cost", &text)?.validate()?)?;
    let cpu = sample_cpu();
    let host = procs::StealMeter::start();
    let trace = drive(
        link.listen().addr,
        &echo,
        WARMUP + WINDOW + Duration::from_millis(100),
    )?;
    let (t0, t1, wall) = cpu
        .join()
        .map_err(|_| anyhow::anyhow!("sampler panicked"))?;
    let steal_pct = 100.0 * host.share();
    let skip = WARMUP.as_millis() as usize;
    let rtt_errors: Vec<f64> = (skip..trace.sent.len())
        .filter_map(|i| trace.back_read[i].map(|r| r.saturating_duration_since(trace.sent[i])))
        .map(|rtt| (rtt.as_secs_f64() * 1e3 - 2.0 * DELAY_MS).abs())
        .collect();
    let (there, back) = one_way_ms(&trace, skip);
    let err = |v: &[f64], base: f64| -> Vec<f64> {
        v.iter().map(|t| (t - base - DELAY_MS).abs()).collect()
    };
    let (there, back) = (err(&there, base_there), err(&back, base_back));
    let hz = 100.0; // USER_HZ on Linux
    let pct = |ticks: u64| 100.0 * ticks as f64 / hz / wall;
    let (a, b, o) = (
        t1.a_to_b - t0.a_to_b,
        t1.b_to_a - t0.b_to_a,
        t1.other - t0.other,
    );
    let _ = link.shutdown(); // its counters are not what this measures
    let (udp_p50_ms, udp_p99_ms) = udp_accuracy(spin_us)?;
    Ok(Run {
        udp_p50_ms,
        udp_p99_ms,
        cpu_a: pct(a),
        cpu_b: pct(b),
        cpu_total: pct(a + b + o),
        err_p50_ms: quantile(&rtt_errors, 0.5),
        err_p99_ms: quantile(&rtt_errors, 0.99),
        there_p50_ms: quantile(&there, 0.5),
        there_p99_ms: quantile(&there, 0.99),
        back_p50_ms: quantile(&back, 0.5),
        back_p99_ms: quantile(&back, 0.99),
        steal_pct,
        floor_p99_ms: quantile(&floor, 0.99),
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
                "round {} spin {spin:>3} µs: CPU {:.1} % ({:.1} + {:.1}), |RTT error| p50 {:.3} p99 {:.3} ms, TCP one way a→b p50 {:.3} p99 {:.3}, b→a p50 {:.3} p99 {:.3} ms, UDP one way p50 {:.3} p99 {:.3} ms; direct path p99 {:.3} ms, host steal {:.1} %",
                round + 1,
                r.cpu_total,
                r.cpu_a,
                r.cpu_b,
                r.err_p50_ms,
                r.err_p99_ms,
                r.there_p50_ms,
                r.there_p99_ms,
                r.back_p50_ms,
                r.back_p99_ms,
                r.udp_p50_ms,
                r.udp_p99_ms,
                r.floor_p99_ms,
                r.steal_pct
            );
            runs[i].push(r);
        }
    }
    println!(
        "| spin_us | CPU total, % of a core | a_to_b | b_to_a | round-trip error p50 | p99 \
         | TCP one-way a→b p50 | p99 | b→a p50 | p99 | UDP one-way p50 | p99 | direct p99 | steal % |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (i, spin) in MARGINS_US.iter().enumerate() {
        let med = |f: fn(&Run) -> f64| quantile(&runs[i].iter().map(f).collect::<Vec<_>>(), 0.5);
        println!(
            "| {spin} | {:.1} | {:.1} | {:.1} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} |",
            med(|r| r.cpu_total),
            med(|r| r.cpu_a),
            med(|r| r.cpu_b),
            med(|r| r.err_p50_ms),
            med(|r| r.err_p99_ms),
            med(|r| r.there_p50_ms),
            med(|r| r.there_p99_ms),
            med(|r| r.back_p50_ms),
            med(|r| r.back_p99_ms),
            med(|r| r.udp_p50_ms),
            med(|r| r.udp_p99_ms),
            med(|r| r.floor_p99_ms),
            med(|r| r.steal_pct)
        );
    }
    println!("host steal over the bench: {:.1} %", 100.0 * host.share());
    Ok(())
}
