//! linkem's UDP impairments, through real loopback sockets: a paced probe sends numbered
//! datagrams to an echo server behind the emulator, and the echo server's log of arrivals is
//! compared with what was configured. Statistical checks use bounds of 4.5 binomial standard
//! deviations (false alarm ≈ 7·10⁻⁶) with a fixed seed.

// Test helpers fail the test on error, with a location.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use teleop_tests::linkem::probe::{probe_udp, ProbeResult, ProbeSpec, UdpEcho};
use teleop_tests::linkem::{Linkem, RawConfig};

fn udp_link(echo: &UdpEcho, extra: &str) -> Linkem {
    let text = format!(
        "listen = \"udp/127.0.0.1:0\"\ntarget = \"udp/{}\"\nseed = 7\n{extra}\n",
        echo.addr()
    );
    let config = RawConfig::from_toml("test", &text)
        .unwrap()
        .validate()
        .unwrap();
    Linkem::start(&config).unwrap()
}

/// A paced probe at normal priority (these tests do not measure timing).
fn probe(link: &Linkem, count: usize, interval_us: u64) -> ProbeResult {
    let spec = ProbeSpec {
        count,
        interval: Duration::from_micros(interval_us),
        payload_bytes: 32,
        linger: Duration::from_millis(300),
        rt_priority: 0,
    };
    probe_udp(link.listen().addr, spec).unwrap()
}

/// Sequence numbers in the order they reached the echo server.
fn arrived_seqs(echo: &UdpEcho) -> Vec<u64> {
    echo.take_arrivals()
        .into_iter()
        .map(|(seq, _)| seq)
        .collect()
}

fn binomial_bound(n: usize, p: f64) -> f64 {
    4.5 * (n as f64 * p * (1.0 - p)).sqrt()
}

#[test]
fn independent_loss_rate_matches_the_configured_probability() {
    let echo = UdpEcho::start(0).unwrap();
    let link = udp_link(&echo, "[a_to_b]\nloss = 0.1");
    let n = 3000;
    probe(&link, n, 500);
    let mut seqs = arrived_seqs(&echo);
    seqs.sort_unstable();
    seqs.dedup();
    let lost = n - seqs.len();
    let stats = link.shutdown();
    let expected = 0.1 * n as f64;
    eprintln!("lost {lost} of {n} (expected {expected})");
    assert!(
        (lost as f64 - expected).abs() < binomial_bound(n, 0.1),
        "lost {lost} of {n}, expected {expected}"
    );
    assert_eq!(stats.a_to_b.dropped_loss, lost as u64, "counter disagrees");
    assert_eq!(
        stats.b_to_a.dropped_loss, 0,
        "b_to_a has no loss configured"
    );
}

/// Lengths of the runs of consecutive sequence numbers in `0..n` missing from `seqs`.
fn loss_bursts(seqs: &[u64], n: usize) -> Vec<usize> {
    let mut got = vec![false; n];
    for &s in seqs {
        got[s as usize] = true;
    }
    let mut bursts = Vec::new();
    let mut run = 0;
    for g in got {
        if g {
            if run > 0 {
                bursts.push(run);
            }
            run = 0;
        } else {
            run += 1;
        }
    }
    if run > 0 {
        bursts.push(run);
    }
    bursts
}

#[test]
fn gilbert_elliott_loses_in_bursts_of_mean_length_one_over_p_bad_to_good() {
    let echo = UdpEcho::start(0).unwrap();
    let link = udp_link(
        &echo,
        "[a_to_b]\ngilbert_elliott = { p_good_to_bad = 0.05, p_bad_to_good = 0.25 }",
    );
    let n = 4000;
    probe(&link, n, 500);
    let bursts = loss_bursts(&arrived_seqs(&echo), n);
    link.shutdown();
    // Burst length is geometric with p = 0.25: mean 4, standard deviation sqrt(1 − p)/p.
    let count = bursts.len();
    assert!(count > 100, "only {count} bursts");
    let mean = bursts.iter().sum::<usize>() as f64 / count as f64;
    let sd_of_mean = (0.75f64).sqrt() / 0.25 / (count as f64).sqrt();
    eprintln!("{count} bursts, mean length {mean:.2} (expected 4 ± {sd_of_mean:.2})");
    assert!(
        (mean - 4.0).abs() < 4.5 * sd_of_mean,
        "mean burst {mean} over {count} bursts (sd of mean {sd_of_mean})"
    );
    // Independent loss at the same rate (π_bad = 0.05/0.30) would give bursts of mean
    // 1/(1 − 1/6) = 1.2: the test tells the two apart.
    assert!(mean > 2.5);
}

#[test]
fn duplication_rate_matches_and_is_counted() {
    let echo = UdpEcho::start(0).unwrap();
    let link = udp_link(&echo, "[a_to_b]\nduplicate = 0.2");
    let n = 2000;
    probe(&link, n, 500);
    let seqs = arrived_seqs(&echo);
    let mut distinct = seqs.clone();
    distinct.sort_unstable();
    distinct.dedup();
    let stats = link.shutdown();
    assert_eq!(distinct.len(), n, "nothing may be lost");
    let dups = seqs.len() - n;
    assert!(
        (dups as f64 - 0.2 * n as f64).abs() < binomial_bound(n, 0.2),
        "{dups} duplicates of {n}"
    );
    assert_eq!(stats.a_to_b.duplicated, dups as u64);
    assert_eq!(stats.a_to_b.packets_forwarded, (n + dups) as u64);
}

fn inversions(seqs: &[u64]) -> usize {
    seqs.windows(2).filter(|w| w[1] < w[0]).count()
}

#[test]
fn order_is_preserved_under_jitter_unless_reordering_is_allowed() {
    // Packets 0.5 ms apart with ±4 ms of jitter: without the order floor many would overtake.
    let jitter = "delay_ms = 5\njitter_ms = 4";
    for (reorder, expect_inversions) in [(false, false), (true, true)] {
        let echo = UdpEcho::start(0).unwrap();
        let link = udp_link(&echo, &format!("[a_to_b]\n{jitter}\nreorder = {reorder}"));
        let n = 1000;
        let run = probe(&link, n, 500);
        let seqs = arrived_seqs(&echo);
        link.shutdown();
        assert_eq!(run.received(), n, "lossless link lost datagrams");
        let inv = inversions(&seqs);
        if expect_inversions {
            assert!(inv > 50, "reorder = true gave only {inv} inversions");
        } else {
            assert_eq!(inv, 0, "order not preserved: {inv} inversions");
        }
    }
}

#[test]
fn outage_window_drops_everything_in_it_and_traffic_resumes() {
    let echo = UdpEcho::start(0).unwrap();
    let t0 = Instant::now();
    let link = udp_link(&echo, "outages = [{ start_s = 0.4, duration_s = 0.4 }]");
    let started_by = Instant::now();
    let run = probe(&link, 1200, 1000);
    let seqs = arrived_seqs(&echo);
    let stats = link.shutdown();
    let mut got = vec![false; run.sent.len()];
    for s in seqs {
        got[s as usize] = true;
    }
    // The window is [start + 0.4 s, start + 0.8 s) for a start in [t0, started_by]; allow
    // 2 ms either side for the send-to-arrival time.
    let margin = Duration::from_millis(2);
    let (down_from, down_to) = (
        started_by + Duration::from_millis(400) + margin,
        t0 + Duration::from_millis(800) - margin,
    );
    let (up_before, up_after) = (
        t0 + Duration::from_millis(400) - margin,
        started_by + Duration::from_millis(800) + margin,
    );
    let mut dropped = 0;
    for (i, &sent) in run.sent.iter().enumerate() {
        if sent >= down_from && sent < down_to {
            assert!(!got[i], "datagram {i} crossed during the outage");
        } else if sent < up_before || sent >= up_after {
            assert!(got[i], "datagram {i} lost outside the outage");
        }
        dropped += usize::from(!got[i]);
    }
    assert!(
        dropped > 350,
        "only {dropped} dropped by a 0.4 s outage at 1 kHz"
    );
    assert_eq!(stats.a_to_b.dropped_outage, dropped as u64);
    assert!(got[run.sent.len() - 1], "traffic did not resume");
}

fn ask(control: &mut TcpStream, reader: &mut impl BufRead, line: &str) -> serde_json::Value {
    writeln!(control, "{line}").unwrap();
    let mut answer = String::new();
    reader.read_line(&mut answer).unwrap();
    serde_json::from_str(&answer).unwrap()
}

#[test]
fn control_port_switches_an_outage_and_parameters_at_run_time() {
    let echo = UdpEcho::start(0).unwrap();
    let link = udp_link(&echo, "control = \"tcp/127.0.0.1:0\"");
    let mut control = TcpStream::connect(link.control_addr().unwrap()).unwrap();
    let mut reader = BufReader::new(control.try_clone().unwrap());

    let on = ask(&mut control, &mut reader, "outage on");
    assert_eq!(on["ok"], true);
    assert_eq!(on["outage"], true);
    let run = probe(&link, 50, 1000);
    assert_eq!(run.received(), 0, "datagrams crossed a link switched down");
    assert_eq!(arrived_seqs(&echo).len(), 0);

    let off = ask(&mut control, &mut reader, "outage off");
    assert_eq!(off["outage"], false);
    let set = ask(&mut control, &mut reader, "delay a_to_b 15");
    assert_eq!(set["a_to_b"]["delay_ms"], 15.0);
    assert_eq!(set["b_to_a"]["delay_ms"], 0.0);
    let run = probe(&link, 50, 1000);
    assert_eq!(
        run.received(),
        50,
        "traffic did not resume after outage off"
    );
    let min_rtt = run.rtts.iter().flatten().min().unwrap();
    assert!(
        *min_rtt >= Duration::from_millis(15),
        "delay 15 not applied: {min_rtt:?}"
    );

    // A reply can overtake the counter increment after its request's send: poll briefly.
    let deadline = Instant::now() + Duration::from_secs(1);
    let stats = loop {
        let stats = ask(&mut control, &mut reader, "stats");
        if stats["stats"]["a_to_b"]["packets_forwarded"] == 50 || Instant::now() > deadline {
            break stats;
        }
    };
    assert_eq!(stats["ok"], true);
    assert_eq!(stats["stats"]["a_to_b"]["dropped_outage"], 50);
    assert_eq!(stats["stats"]["a_to_b"]["packets_forwarded"], 50);

    for bad in ["loss 1.5", "delay -1", "delay sideways 3", "jump"] {
        let answer = ask(&mut control, &mut reader, bad);
        assert_eq!(answer["ok"], false, "`{bad}` accepted: {answer}");
        assert!(answer["error"].as_str().unwrap().len() > 5);
    }
    let loss = ask(&mut control, &mut reader, "loss 1.5");
    assert!(loss["error"].as_str().unwrap().contains("loss"), "{loss}");
}
