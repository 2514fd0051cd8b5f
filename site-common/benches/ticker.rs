//! Ticker accuracy at 1 kHz and 4 kHz: period p50/p99/max, p99 period error and deadline
//! misses over a few seconds each, with an empty tick body (the timer alone) and with a body
//! that spins a fifth of the period (a loop doing work), and at 1 kHz with spin margins of
//! 200, 100, 50 and 0 µs, three rounds alternating. Run it under `chrt -f 10` to see the sites'
//! real-time case. A plain binary (`harness = false`): criterion measures throughput, not a
//! timer's jitter.
//!
//! `cargo bench -p teleop-site --bench ticker [-- SECONDS]`

use std::time::{Duration, Instant};

use teleop_site::Ticker;

fn run(rate_hz: u32, seconds: f64, work_fraction: f64, spin: Option<Duration>) {
    let period = Duration::from_secs(1) / rate_hz;
    let ticks = (seconds * f64::from(rate_hz)) as u64;
    let work = period.mul_f64(work_fraction);
    let mut t = match spin {
        None => Ticker::new(period),
        Some(s) => Ticker::with_spin(period, s),
    };
    for _ in 0..ticks {
        t.wait();
        let end = Instant::now() + work;
        while Instant::now() < end {
            std::hint::spin_loop();
        }
    }
    let s = t.timing();
    let spin_text = spin.map_or("default".to_owned(), |s| format!("{} µs", s.as_micros()));
    println!(
        "{rate_hz:>5} Hz  spin {spin_text:>7}  work {:>3.0}%  ticks {:>6}  period p50 {:>7.1} µs  p99 {:>7.1} µs  max {:>8.1} µs  p99|err| {:>6.1} µs  misses {} ({:.3} %)  skipped {}",
        work_fraction * 100.0,
        s.ticks,
        s.period_us.p50,
        s.period_us.p99,
        s.period_us.max,
        s.period_error_us.p99,
        s.deadline_misses,
        100.0 * s.deadline_misses as f64 / (s.ticks + s.deadlines_skipped).max(1) as f64,
        s.deadlines_skipped,
    );
}

fn main() {
    // `cargo bench` passes `--bench`; a number among the arguments is the seconds per case.
    let seconds = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<f64>().ok())
        .unwrap_or(5.0);
    for rate in [1000, 4000] {
        for work in [0.0, 0.2] {
            run(rate, seconds, work, None);
        }
    }
    // The spin margin's effect at 1 kHz, side by side, alternating so that the host's mood
    // hits each alike (200 µs: the default before 2026-12-20).
    for _ in 0..3 {
        for spin_us in [200, 100, 50, 0] {
            run(1000, seconds, 0.0, Some(Duration::from_micros(spin_us)));
        }
    }
}
