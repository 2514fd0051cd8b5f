//! Added-delay accuracy of the UDP path, through real loopback sockets: a probe sends to an
//! echo server behind linkem with a_to_b delayed 20 ms. The echo server stamps each arrival,
//! so the one-way time probe → linkem → echo is read on one clock; added delay = that time −
//! the median one-way time straight to the echo server (the emulator's own forwarding cost
//! counts as error). Alone in its file so that no other test of this crate runs beside it.

// Test helpers fail the test on error, with a location.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::time::Duration;

use teleop_tests::linkem::probe::{probe_udp, quantile, ProbeSpec, UdpEcho};
use teleop_tests::linkem::realtime::DEFAULT_PRIORITY;
use teleop_tests::linkem::{Linkem, RawConfig};

use testkit::procs;

const DELAY_MS: f64 = 20.0;
/// Bound on the median's offset and on the 99th percentile of the absolute error.
const BOUND_MS: f64 = 0.5;

fn spec(count: usize, interval_ms: u64) -> ProbeSpec {
    ProbeSpec {
        count,
        interval: Duration::from_millis(interval_ms),
        payload_bytes: 64,
        linger: Duration::from_secs(1),
        rt_priority: DEFAULT_PRIORITY,
    }
}

/// A run in which linkem's own releaser (SCHED_FIFO) woke this late measured the host, not the
/// emulator: the whole VM stops now and then for milliseconds (BENCHMARKS.md, the machine's
/// floor). Such a run is repeated (`procs::repeat_unstalled`, which says which run it judges).
const HOST_STALL_US: f64 = 5_000.0;

/// The measured added delay: its median and the 99th percentile of |error|, ms — of every
/// packet, and of those the host did not hold back — and how late the releaser was at worst, µs.
struct Measured {
    median_ms: f64,
    p99_error_ms: f64,
    p99_error_unheld_ms: f64,
    release_late_max_us: f64,
}

/// The 99th percentile of |error| over the packets the host did not hold back: without the
/// `held` largest errors, `held` being the releases linkem made over 0.5 ms late. Both its
/// releasers (SCHED_FIFO, pinned to different CPUs, the backup 150 µs behind the primary) were
/// then kept from running — the host's stall, not the emulator's work — and such a packet's
/// error is over the 0.5 ms bound by construction. Dropping the largest errors instead of
/// those very packets (the stats count them, they do not name them) excuses no more packets
/// than the host delayed; a fault of the emulator that adds error without a late release is
/// excused not at all. What it cannot tell apart is a releaser that overslept from one the
/// host stopped: on a quiet host `held` is 0 and this is the plain p99, so an oversleeping
/// releaser fails there (and the run on a host that held more than the stall limit is repeated
/// first, `HOST_STALL_US`).
fn p99_without_held(errors: &[f64], held: u64) -> f64 {
    let mut sorted = errors.to_vec();
    sorted.sort_by(f64::total_cmp);
    let keep = sorted
        .len()
        .saturating_sub(usize::try_from(held).unwrap_or(usize::MAX));
    quantile(&sorted[..keep.max(1)], 0.99)
}

fn measure_once() -> Measured {
    let echo = UdpEcho::start(DEFAULT_PRIORITY).unwrap();
    let direct = probe_udp(echo.addr(), spec(400, 1)).unwrap();
    let direct_ms = direct.one_way_ms(&echo.take_arrivals());
    assert_eq!(direct_ms.len(), 400, "direct echo lost datagrams");
    let base_ms = quantile(&direct_ms, 0.5);

    let text = format!(
        "listen = \"udp/127.0.0.1:0\"\ntarget = \"udp/{}\"\n[a_to_b]\ndelay_ms = {DELAY_MS}\n",
        echo.addr()
    );
    let link = Linkem::start(
        &RawConfig::from_toml("test", &text)
            .unwrap()
            .validate()
            .unwrap(),
    )
    .unwrap();
    // 8 s of traffic: the machine's own short stalls then weigh less than 1 % of the samples.
    let count = 4000;
    let run = probe_udp(link.listen().addr, spec(count, 2)).unwrap();
    let one_way_ms = run.one_way_ms(&echo.take_arrivals());
    let stats = link.shutdown();
    assert_eq!(one_way_ms.len(), count, "datagrams lost on a lossless link");
    assert_eq!(run.received(), count, "replies lost on a lossless link");

    let added: Vec<f64> = one_way_ms.iter().map(|t| t - base_ms).collect();
    let errors: Vec<f64> = added.iter().map(|a| (a - DELAY_MS).abs()).collect();
    let median = quantile(&added, 0.5);
    let p99 = quantile(&errors, 0.99);
    let held = stats.a_to_b.release_late_over_500us;
    let p99_unheld = p99_without_held(&errors, held);
    eprintln!(
        "realtime {}; direct one-way {base_ms:.3} ms; added delay median {median:.3} ms; \
         |error| p50 {:.3} p99 {p99:.3} (without the {held} the host held: {p99_unheld:.3}) \
         max {:.3} ms; RTT p50 {:.3} ms; releaser late max {:.1} us, > 0.5 ms: {}",
        stats.realtime,
        quantile(&errors, 0.5),
        quantile(&errors, 1.0),
        quantile(&run.rtts_ms(), 0.5),
        stats.a_to_b.release_late_max_us,
        stats.a_to_b.release_late_over_500us
    );
    Measured {
        median_ms: median,
        p99_error_ms: p99,
        p99_error_unheld_ms: p99_unheld,
        release_late_max_us: stats.a_to_b.release_late_max_us,
    }
}

#[test]
fn udp_added_delay_is_accurate_at_20_ms() {
    procs::retry_if_host_stole("udp_added_delay_is_accurate_at_20_ms", |_| {
        udp_added_delay_is_accurate_at_20_ms_once()
    });
}

fn udp_added_delay_is_accurate_at_20_ms_once() {
    let m = procs::repeat_unstalled(
        "linkem timing (the releaser's lateness, µs)",
        HOST_STALL_US,
        |_| measure_once(),
        |m| m.release_late_max_us,
    );
    assert!(
        (m.median_ms - DELAY_MS).abs() < BOUND_MS,
        "median added delay {} ms",
        m.median_ms
    );
    assert!(
        m.p99_error_unheld_ms < BOUND_MS,
        "p99 |error| {} ms over the packets the host did not hold back ({} ms over all)",
        m.p99_error_unheld_ms,
        m.p99_error_ms
    );
}
