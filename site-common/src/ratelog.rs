//! Rate-limited logging: at most one line per interval for each reason, with the number of
//! lines suppressed since the last one. For warnings that an attacker or a broken peer could
//! otherwise turn into a flood (rejected commands).

use std::sync::atomic::{AtomicU64, Ordering};

use crate::clock;

/// One reason's rate limiter; `N` reasons share a [`RateLimitedLog`].
#[derive(Debug)]
pub struct RateLimitedLog<const N: usize> {
    interval_ns: u64,
    last_ns: [AtomicU64; N],
    suppressed: [AtomicU64; N],
}

impl<const N: usize> RateLimitedLog<N> {
    /// At most one line per `interval_ns` for each of `N` reasons.
    pub fn new(interval_ns: u64) -> Self {
        Self {
            interval_ns,
            last_ns: std::array::from_fn(|_| AtomicU64::new(0)),
            suppressed: std::array::from_fn(|_| AtomicU64::new(0)),
        }
    }

    /// Whether a line for `reason` may be printed now; if so, also the number suppressed since
    /// the last printed one. Lock-free (callable from several threads).
    pub fn allow(&self, reason: usize) -> Option<u64> {
        let (Some(last), Some(sup)) = (self.last_ns.get(reason), self.suppressed.get(reason))
        else {
            return None;
        };
        let now = clock::now_ns();
        let prev = last.load(Ordering::Relaxed);
        if (prev == 0 || now.saturating_sub(prev) >= self.interval_ns)
            && last
                .compare_exchange(prev, now, Ordering::Relaxed, Ordering::Relaxed)
                .is_ok()
        {
            return Some(sup.swap(0, Ordering::Relaxed));
        }
        sup.fetch_add(1, Ordering::Relaxed);
        None
    }

    /// Prints `line` to stderr if `reason` is allowed now, with the suppressed count.
    pub fn warn(&self, reason: usize, line: std::fmt::Arguments<'_>) {
        if let Some(suppressed) = self.allow(reason) {
            if suppressed > 0 {
                eprintln!("warning: {line} (+{suppressed} similar suppressed)");
            } else {
                eprintln!("warning: {line}");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_line_per_interval_and_reason() {
        let log = RateLimitedLog::<2>::new(60_000_000_000);
        assert_eq!(log.allow(0), Some(0));
        assert_eq!(log.allow(0), None);
        assert_eq!(log.allow(0), None);
        assert_eq!(log.allow(1), Some(0), "reasons are independent");
        assert_eq!(log.allow(7), None, "out of range reason is refused");
    }
}
