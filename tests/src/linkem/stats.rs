//! Counters per direction, updated lock-free by the forwarding threads and read as a JSON
//! snapshot by the control port and at exit.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Duration;

/// Live counters of one direction. "Packets" are datagrams on UDP and read chunks on TCP.
#[derive(Debug, Default)]
pub struct DirectionStats {
    packets_in: AtomicU64,
    bytes_in: AtomicU64,
    packets_forwarded: AtomicU64,
    bytes_forwarded: AtomicU64,
    dropped_loss: AtomicU64,
    dropped_outage: AtomicU64,
    dropped_queue: AtomicU64,
    dropped_error: AtomicU64,
    duplicated: AtomicU64,
    queue_depth: AtomicU64,
    queue_depth_max: AtomicU64,
    late_max_ns: AtomicU64,
    late_over_500us: AtomicU64,
    backup_releases: AtomicU64,
}

/// Lateness past which a release counts in `release_late_over_500us`.
const LATE_MARK: Duration = Duration::from_micros(500);

/// Why a packet was not forwarded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropReason {
    /// The loss model chose it.
    Loss,
    /// The link was down when it arrived or was due.
    Outage,
    /// The queue was full.
    Queue,
    /// Sending it failed (e.g. the peer's port is closed).
    Error,
}

impl DirectionStats {
    /// A packet of `bytes` arrived.
    pub fn arrived(&self, bytes: usize) {
        self.packets_in.fetch_add(1, Relaxed);
        self.bytes_in.fetch_add(bytes as u64, Relaxed);
    }

    /// A packet was queued (each copy of a duplicated one counts).
    pub fn queued(&self) {
        let depth = self.queue_depth.fetch_add(1, Relaxed) + 1;
        self.queue_depth_max.fetch_max(depth, Relaxed);
    }

    /// A queued packet left the queue (forwarded or dropped).
    pub fn dequeued(&self) {
        // Saturating: a queue discarded on shutdown may be counted out in bulk.
        let _ = self
            .queue_depth
            .fetch_update(Relaxed, Relaxed, |d| Some(d.saturating_sub(1)));
    }

    /// A packet of `bytes` was sent, `late` after its deadline.
    pub fn forwarded(&self, bytes: usize, late: Duration) {
        self.packets_forwarded.fetch_add(1, Relaxed);
        self.bytes_forwarded.fetch_add(bytes as u64, Relaxed);
        let late_ns = u64::try_from(late.as_nanos()).unwrap_or(u64::MAX);
        self.late_max_ns.fetch_max(late_ns, Relaxed);
        if late > LATE_MARK {
            self.late_over_500us.fetch_add(1, Relaxed);
        }
    }

    /// The backup releaser released `count` packets (their primary was held up).
    pub fn backup_released(&self, count: usize) {
        self.backup_releases.fetch_add(count as u64, Relaxed);
    }

    /// A packet was dropped.
    pub fn dropped(&self, why: DropReason) {
        let counter = match why {
            DropReason::Loss => &self.dropped_loss,
            DropReason::Outage => &self.dropped_outage,
            DropReason::Queue => &self.dropped_queue,
            DropReason::Error => &self.dropped_error,
        };
        counter.fetch_add(1, Relaxed);
    }

    /// A duplicate was made.
    pub fn duplicated(&self) {
        self.duplicated.fetch_add(1, Relaxed);
    }

    /// The counters now.
    pub fn snapshot(&self) -> DirectionSnapshot {
        DirectionSnapshot {
            packets_in: self.packets_in.load(Relaxed),
            bytes_in: self.bytes_in.load(Relaxed),
            packets_forwarded: self.packets_forwarded.load(Relaxed),
            bytes_forwarded: self.bytes_forwarded.load(Relaxed),
            dropped_loss: self.dropped_loss.load(Relaxed),
            dropped_outage: self.dropped_outage.load(Relaxed),
            dropped_queue: self.dropped_queue.load(Relaxed),
            dropped_error: self.dropped_error.load(Relaxed),
            duplicated: self.duplicated.load(Relaxed),
            queue_depth: self.queue_depth.load(Relaxed),
            queue_depth_max: self.queue_depth_max.load(Relaxed),
            release_late_max_us: self.late_max_ns.load(Relaxed) as f64 / 1e3,
            release_late_over_500us: self.late_over_500us.load(Relaxed),
            backup_releases: self.backup_releases.load(Relaxed),
        }
    }
}

/// One direction's counters at one moment.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DirectionSnapshot {
    /// Packets (UDP datagrams, TCP read chunks) received from the sender.
    pub packets_in: u64,
    /// Bytes received from the sender.
    pub bytes_in: u64,
    /// Packets sent on (duplicates included).
    pub packets_forwarded: u64,
    /// Bytes sent on.
    pub bytes_forwarded: u64,
    /// Dropped by the loss model.
    pub dropped_loss: u64,
    /// Dropped because the link was down.
    pub dropped_outage: u64,
    /// Dropped because the queue was full (UDP).
    pub dropped_queue: u64,
    /// Dropped because sending failed.
    pub dropped_error: u64,
    /// Duplicates made.
    pub duplicated: u64,
    /// Packets waiting in the queue now.
    pub queue_depth: u64,
    /// Largest queue depth seen.
    pub queue_depth_max: u64,
    /// Largest lateness of a release after its deadline, in µs (scheduling error of the
    /// emulator itself).
    pub release_late_max_us: f64,
    /// Releases sent more than 0.5 ms after their deadline.
    pub release_late_over_500us: u64,
    /// Packets released by the backup releaser because the primary was held up.
    pub backup_releases: u64,
}

/// The whole emulator's counters, the JSON printed at exit and answered to `stats`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LinkSnapshot {
    /// Seconds since the emulator started.
    pub uptime_s: f64,
    /// Whether the link is down now.
    pub outage: bool,
    /// Whether the timing-critical threads run at real-time priority.
    pub realtime: bool,
    /// UDP client sessions or TCP connections accepted so far.
    pub sessions: u64,
    /// Client → target.
    pub a_to_b: DirectionSnapshot,
    /// Target → client.
    pub b_to_a: DirectionSnapshot,
}
