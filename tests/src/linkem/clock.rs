//! Hybrid sleeping to an absolute deadline: the OS sleeps until [`SPIN_MARGIN`] before it,
//! then the thread spins on the monotonic clock.
//!
//! `thread::sleep` (and a condvar's timed wait) overshoot by the timer slack (50 µs by
//! default) plus the scheduler's wake-up latency; spinning the last 200 µs absorbs the usual
//! overshoot without holding a core for the whole delay. Deadlines are absolute `Instant`s, so
//! errors do not accumulate from one packet to the next.

use std::thread;
use std::time::{Duration, Instant};

/// How long before a deadline the OS sleep hands over to spinning.
pub const SPIN_MARGIN: Duration = Duration::from_micros(200);

/// How long an OS sleep may last at most for a deadline `left` away: the time up to the spin
/// margin, or `None` if the thread should spin now.
pub fn os_sleep_part(left: Duration) -> Option<Duration> {
    left.checked_sub(SPIN_MARGIN).filter(|d| !d.is_zero())
}

/// Spins until `deadline` (call it when the deadline is less than [`SPIN_MARGIN`] away).
pub fn spin_until(deadline: Instant) {
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

/// Sleeps until `deadline`: OS sleep to within [`SPIN_MARGIN`], then spin.
pub fn sleep_until(deadline: Instant) {
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        match os_sleep_part(deadline - now) {
            Some(d) => thread::sleep(d),
            None => spin_until(deadline),
        }
    }
}
