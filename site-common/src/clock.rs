//! The site clock.
//!
//! [`now_ns`] is monotonic: the wall clock read once, at the first call, plus the monotonic time
//! elapsed since (`Instant`). So it never jumps while a site runs, yet its values read as Unix
//! time in recordings (Foxglove shows dates). Two hosts' values are *not* comparable to better
//! than their wall clocks' offset, and the sites never compare them: the master measures the
//! round trip on its own clock, the slave measures a command's age from its own receipt time.

use std::sync::OnceLock;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// A time on this site's clock ([`now_ns`]), ns.
///
/// The sites compare only times of one clock: the master's round trip and the slave's command
/// age are local differences. A message's send stamp is the peer's clock ([`PeerNs`]); the
/// one place the two domains meet is a playout buffer's delay floor, a [`PeerOffset`]
/// ([`crate::playout`]). The types keep a peer stamp from being subtracted from a local time
/// by accident.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct LocalNs(pub u64);

/// A time on the peer site's clock (a message's send stamp), ns. Comparable only with other
/// peer times, or through a [`PeerOffset`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct PeerNs(pub u64);

/// Local minus peer time of one event seen on both clocks — a sample's *transit*: the one-way
/// delay plus the clocks' unknown offset — or a floor of such transits, ns. The only
/// conversion between [`PeerNs`] and [`LocalNs`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct PeerOffset(pub i64);

impl PeerOffset {
    /// The transit of a sample sent at `sent` (peer clock) that arrived at `arrival` (ours),
    /// saturated to the range of `i64`.
    pub fn transit(sent: PeerNs, arrival: LocalNs) -> Self {
        let d = i128::from(arrival.0) - i128::from(sent.0);
        Self(d.clamp(i128::from(i64::MIN), i128::from(i64::MAX)) as i64)
    }

    /// `t` on the local clock, plus `extra_ns`: an instant that may lie before the local
    /// clock's zero or past its range, so wide.
    pub fn to_local(self, t: PeerNs, extra_ns: i64) -> i128 {
        i128::from(t.0) + i128::from(self.0) + i128::from(extra_ns)
    }
}

/// The anchor: the monotonic instant and the wall time read together at the first call.
fn anchor() -> &'static (Instant, u64) {
    static ANCHOR: OnceLock<(Instant, u64)> = OnceLock::new();
    ANCHOR.get_or_init(|| (Instant::now(), unix_ns()))
}

/// Starts the clock (call once at start-up so the first reading in the loop is not the one that
/// initializes it; it is cheap either way and allocates nothing).
pub fn init() {
    let _ = anchor(); // only the side effect: the anchor is taken now
}

/// Monotonic site time in ns (Unix time at the first call plus monotonic time since).
pub fn now_ns() -> u64 {
    instant_ns(Instant::now())
}

/// The site time of `t` in ns (0 for instants before the anchor).
pub fn instant_ns(t: Instant) -> u64 {
    let (start, unix0) = *anchor();
    let since = t.saturating_duration_since(start).as_nanos();
    unix0.saturating_add(u64::try_from(since).unwrap_or(u64::MAX))
}

/// Wall-clock time in ns since the Unix epoch (0 if the clock is before 1970).
pub fn unix_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

/// The calling thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`: time it ran, not time it was
/// kept waiting or its vCPU was stolen). One non-blocking system call; allocates nothing.
pub fn thread_cpu_time() -> std::time::Duration {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime);
    std::time::Duration::new(
        u64::try_from(t.tv_sec).unwrap_or(0),
        u32::try_from(t.tv_nsec).unwrap_or(0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn site_time_is_monotonic_and_near_wall_time() {
        init();
        let a = now_ns();
        let b = now_ns();
        assert!(b >= a);
        let wall = unix_ns();
        // Same anchor: within a second of the wall clock while the test runs.
        assert!(wall.abs_diff(b) < 1_000_000_000, "{wall} vs {b}");
    }

    #[test]
    fn a_peer_time_reaches_the_local_clock_only_through_its_offset() {
        // Sent at 5 000 s on the peer's clock, arrived at 20 ms on ours: transit −4999.98 s.
        let (sent, arrival) = (PeerNs(5_000_000_000_000), LocalNs(20_000_000));
        let transit = PeerOffset::transit(sent, arrival);
        assert_eq!(transit, PeerOffset(20_000_000 - 5_000_000_000_000));
        assert_eq!(transit.to_local(sent, 0), 20_000_000);
        assert_eq!(transit.to_local(PeerNs(5_000_001_000_000), 3), 21_000_003);
        // Saturates instead of wrapping.
        let far = PeerOffset::transit(PeerNs(0), LocalNs(u64::MAX));
        assert_eq!(far, PeerOffset(i64::MAX));
    }
}
