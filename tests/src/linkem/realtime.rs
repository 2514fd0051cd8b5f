//! Real-time scheduling (SCHED_FIFO) for the timing-critical threads: socket readers, which
//! stamp arrival instants, and releasers, which send at deadlines.
//!
//! On a shared machine an ordinary (SCHED_OTHER) thread waking from a timed sleep waits
//! milliseconds behind compilers at its 99th percentile; a SCHED_FIFO thread is run before any
//! of them. Measured here with `cyclictest -i 2000 -D 10` at load ≈ 13 on 2 cores: wake-up
//! latency p99 ≈ 3.5–4 ms at normal priority, ≈ 80 µs at FIFO priority 20. Promotion needs
//! CAP_SYS_NICE (root has it); without it the thread stays at normal priority and the
//! emulator reports `"realtime": false`.
//!
//! Every promoted thread blocks on a socket or a condvar with a timeout, and spins at most the
//! spin margin (`spin_us`, at most 1 ms) per deadline, so it cannot hold a core for long.

use nix::sched::{sched_getaffinity, sched_setaffinity, CpuSet};
use nix::unistd::Pid;

/// Default SCHED_FIFO priority of the emulator's threads: the sites' (see
/// `teleop_site::realtime`), above every ordinary thread.
pub const DEFAULT_PRIORITY: u8 = teleop_site::realtime::DEFAULT_PRIORITY;

/// Moves the calling thread to SCHED_FIFO at `priority` (1..=98); 0 leaves it as it is.
pub use teleop_site::realtime::promote_current_thread;

/// The CPUs this process may run on, in increasing order (empty if they cannot be read).
pub fn allowed_cpus() -> Vec<usize> {
    let Ok(set) = sched_getaffinity(Pid::from_raw(0)) else {
        return Vec::new();
    };
    (0..CpuSet::count())
        .filter(|&cpu| set.is_set(cpu).unwrap_or(false))
        .collect()
}

/// Pins the calling thread to `cpu`.
pub fn pin_current_thread(cpu: usize) -> Result<(), String> {
    let mut set = CpuSet::new();
    set.set(cpu).map_err(|e| e.to_string())?;
    // Pid 0 is the calling thread.
    sched_setaffinity(Pid::from_raw(0), &set).map_err(|e| e.to_string())
}
