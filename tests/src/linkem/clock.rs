//! Hybrid sleeping to an absolute deadline: the OS sleeps until a spin margin before it, then
//! the thread spins on the monotonic clock.
//!
//! `thread::sleep` (and a condvar's timed wait) overshoot by the timer slack (50 µs for an
//! ordinary thread, none for a SCHED_FIFO one) plus the scheduler's wake-up latency; spinning
//! the last few tens of µs absorbs the usual overshoot without holding a core for the whole
//! delay. Deadlines are absolute `Instant`s, so errors do not accumulate from one packet to the
//! next.
//!
//! The margin is the emulator's main cost: each released packet spins it in full, so at
//! 2 × 1 kHz a 200 µs margin holds 40 % of a core. [`DEFAULT_SPIN`] is 50 µs, chosen by
//! measurement (BENCHMARKS.md, "linkem's cost"): the releasers are SCHED_FIFO, so their timed
//! waits have no slack, and the accuracy target (p99 error < 0.5 ms) is ten times the margin.

use std::thread;
use std::time::{Duration, Instant};

/// How long before a deadline the OS sleep hands over to spinning, by default (`spin_us`).
pub const DEFAULT_SPIN: Duration = Duration::from_micros(50);

/// How long an OS sleep may last at most for a deadline `left` away: the time up to the spin
/// margin `spin`, or `None` if the thread should spin now.
pub fn os_sleep_part(left: Duration, spin: Duration) -> Option<Duration> {
    left.checked_sub(spin).filter(|d| !d.is_zero())
}

/// Spins until `deadline` (call it when the deadline is less than the spin margin away).
pub fn spin_until(deadline: Instant) {
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

/// Sleeps until `deadline`: OS sleep to within [`DEFAULT_SPIN`], then spin.
pub fn sleep_until(deadline: Instant) {
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        match os_sleep_part(deadline - now, DEFAULT_SPIN) {
            Some(d) => thread::sleep(d),
            None => spin_until(deadline),
        }
    }
}
