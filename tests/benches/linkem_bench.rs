//! linkem bench: added-delay accuracy (p50/p99 of |error|) at 5, 20 and 100 ms, and sustained
//! throughput with no delay (UDP packets/s, TCP MB/s). Each figure is the median of
//! `REPEATS` runs. Run: `cargo bench -p teleop-tests --bench linkem_bench`.
//!
//! Accuracy is measured as in tests/linkem_timing.rs: one-way time probe → linkem → echo on
//! the echo's kernel receive stamps, minus the median one-way time without linkem.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

use teleop_tests::linkem::probe::{probe_udp, quantile, ProbeSpec, UdpEcho};
use teleop_tests::linkem::realtime::DEFAULT_PRIORITY;
use teleop_tests::linkem::{Linkem, RawConfig};

const REPEATS: usize = 3;

fn main() -> anyhow::Result<()> {
    // `cargo bench` passes `--bench`; nothing to parse.
    println!("linkem bench, {REPEATS} runs each, medians shown");
    for delay_ms in [5.0, 20.0, 100.0] {
        let runs: Vec<(f64, f64, f64)> = (0..REPEATS)
            .map(|_| accuracy(delay_ms))
            .collect::<anyhow::Result<_>>()?;
        let med =
            |f: fn(&(f64, f64, f64)) -> f64| quantile(&runs.iter().map(f).collect::<Vec<_>>(), 0.5);
        println!(
            "delay {delay_ms:>5} ms: added median {:.3} ms, |error| p50 {:.3} ms, p99 {:.3} ms",
            med(|r| r.0),
            med(|r| r.1),
            med(|r| r.2)
        );
    }
    for payload in [64usize, 1200] {
        let rates: Vec<f64> = (0..REPEATS)
            .map(|_| udp_throughput(payload))
            .collect::<anyhow::Result<_>>()?;
        println!(
            "UDP {payload:>4} B datagrams, 0 ms: {:.0} packets/s ({:.1} MB/s)",
            quantile(&rates, 0.5),
            quantile(&rates, 0.5) * payload as f64 / 1e6
        );
    }
    let rates: Vec<f64> = (0..REPEATS)
        .map(|_| tcp_throughput())
        .collect::<anyhow::Result<_>>()?;
    println!("TCP stream, 0 ms: {:.0} MB/s", quantile(&rates, 0.5));
    Ok(())
}

fn link(listen: &str, target: std::net::SocketAddr, extra: &str) -> anyhow::Result<Linkem> {
    let text = format!(
        "listen = \"{listen}\"\ntarget = \"{}/{target}\"\n{extra}\n",
        &listen[..3]
    );
    Ok(Linkem::start(
        &RawConfig::from_toml("bench", &text)?.validate()?,
    )?)
}

/// (median added delay, p50 |error|, p99 |error|) in ms for one run at `delay_ms`.
fn accuracy(delay_ms: f64) -> anyhow::Result<(f64, f64, f64)> {
    let echo = UdpEcho::start(DEFAULT_PRIORITY)?;
    let spec = |count| ProbeSpec {
        count,
        interval: Duration::from_millis(2),
        payload_bytes: 64,
        linger: Duration::from_millis(500),
        rt_priority: DEFAULT_PRIORITY,
    };
    let direct = probe_udp(echo.addr(), spec(300))?;
    let base = quantile(&direct.one_way_ms(&echo.take_arrivals()), 0.5);
    let l = link(
        "udp/127.0.0.1:0",
        echo.addr(),
        &format!("[a_to_b]\ndelay_ms = {delay_ms}"),
    )?;
    let run = probe_udp(l.listen().addr, spec(1500))?;
    let added: Vec<f64> = run
        .one_way_ms(&echo.take_arrivals())
        .iter()
        .map(|t| t - base)
        .collect();
    anyhow::ensure!(added.len() == 1500, "lost {} datagrams", 1500 - added.len());
    let errors: Vec<f64> = added.iter().map(|a| (a - delay_ms).abs()).collect();
    Ok((
        quantile(&added, 0.5),
        quantile(&errors, 0.5),
        quantile(&errors, 0.99),
    ))
}

/// Datagrams per second through linkem with no impairment, closed loop: at most `WINDOW`
/// datagrams in flight so that socket buffers, not the emulator, never drop.
fn udp_throughput(payload: usize) -> anyhow::Result<f64> {
    const WINDOW: u64 = 64;
    let run_for = Duration::from_secs(2);
    let sink = UdpSocket::bind("127.0.0.1:0")?;
    sink.set_read_timeout(Some(Duration::from_millis(50)))?;
    let l = link("udp/127.0.0.1:0", sink.local_addr()?, "")?;
    let received = Arc::new(AtomicU64::new(0));
    let stop = Arc::new(AtomicBool::new(false));
    let counter = {
        let (received, stop) = (Arc::clone(&received), Arc::clone(&stop));
        thread::spawn(move || {
            let mut buf = vec![0u8; 65_536];
            while !stop.load(Ordering::Relaxed) {
                if sink.recv(&mut buf).is_ok() {
                    received.fetch_add(1, Ordering::Relaxed);
                }
            }
        })
    };
    let tx = UdpSocket::bind("127.0.0.1:0")?;
    tx.connect(l.listen().addr)?;
    let data = vec![0u8; payload];
    let (mut sent, start) = (0u64, Instant::now());
    while start.elapsed() < run_for {
        if sent - received.load(Ordering::Relaxed) < WINDOW {
            tx.send(&data)?;
            sent += 1;
        } else {
            std::hint::spin_loop();
        }
    }
    let got = received.load(Ordering::Relaxed);
    let elapsed = start.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    let _ = counter.join();
    let stats = l.shutdown();
    anyhow::ensure!(stats.a_to_b.dropped_queue == 0, "queue drops");
    Ok(got as f64 / elapsed)
}

/// MB/s of one TCP stream through linkem with no impairment.
fn tcp_throughput() -> anyhow::Result<f64> {
    const TOTAL: usize = 512 << 20;
    let listener = TcpListener::bind("127.0.0.1:0")?;
    let l = link("tcp/127.0.0.1:0", listener.local_addr()?, "")?;
    let sink = thread::spawn(move || -> std::io::Result<usize> {
        let (mut s, _) = listener.accept()?;
        let mut buf = vec![0u8; 1 << 20];
        let mut n = 0;
        loop {
            match s.read(&mut buf)? {
                0 => return Ok(n),
                k => n += k,
            }
        }
    });
    let mut tx = TcpStream::connect(l.listen().addr)?;
    let chunk = vec![0x5Au8; 1 << 20];
    let start = Instant::now();
    for _ in 0..TOTAL / chunk.len() {
        tx.write_all(&chunk)?;
    }
    tx.shutdown(std::net::Shutdown::Write)?;
    let got = sink
        .join()
        .map_err(|_| anyhow::anyhow!("sink panicked"))??;
    let elapsed = start.elapsed().as_secs_f64();
    anyhow::ensure!(got == TOTAL, "received {got} of {TOTAL} bytes");
    Ok(TOTAL as f64 / elapsed / 1e6)
}
