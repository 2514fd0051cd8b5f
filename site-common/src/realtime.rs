//! Real-time setup of a site's loop, best effort: the loop thread at SCHED_FIFO, and a CPU
//! latency request ([`crate::cpu_latency`]) that keeps idle CPUs from halting while it runs.
//! The priority decides who runs when the loop wakes; the latency request, how soon an idle
//! CPU can run it at all.
//!
//! On this 2-core machine, shared with compilers, an ordinary (SCHED_OTHER) thread waking from
//! its timed sleep waits behind other runnable threads: the 1 kHz loop then misses deadlines and
//! its period error grows to milliseconds. A SCHED_FIFO thread runs before every ordinary one,
//! so its wake-up latency is the kernel's, not the load's (the link emulator measured wake-up
//! p99 ≈ 80 µs at FIFO against ≈ 3.5 ms at normal priority with `cyclictest` under load, see
//! `tests/src/linkem/realtime.rs`; BENCHMARKS.md has the loops' figures with and without).
//!
//! Promotion needs CAP_SYS_NICE (root has it) or an RLIMIT_RTPRIO at least the priority (the
//! systemd units set `LimitRTPRIO`). Without it the site says so once and runs at normal
//! priority: a fresh machine without privileges still works, only with worse timing.
//!
//! Why this is safe for a loop that spins: the [`crate::Ticker`] sleeps until its spin margin
//! (a quarter period, at most 200 µs) before each deadline, so the FIFO thread holds a core at
//! most that long per period, and Zenoh's threads (normal priority) always get the rest.
//! The promotion is made *after* every helper thread of the site has been spawned (a thread
//! inherits its creator's policy), and [`RtGuard`] returns the thread to normal scheduling when
//! the loop ends, so shutdown work (finishing the recording) runs at normal priority.

use crate::cpu_latency::{self, CpuLatency, CpuLatencyRequest};
use thread_priority::{
    set_thread_priority_and_policy, thread_native_id, NormalThreadSchedulePolicy,
    RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
};

/// Default SCHED_FIFO priority of a site's loop (1 lowest, 99 highest): above every ordinary
/// thread, below the kernel's own real-time threads (priority 50 and up).
pub const DEFAULT_PRIORITY: u8 = 10;

/// Highest priority `--rt-priority` accepts (99 is the kernel's watchdogs' level).
pub const MAX_PRIORITY: u8 = 98;

/// How the loop thread is scheduled.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(tag = "policy", rename_all = "snake_case")]
pub enum Scheduling {
    /// Not asked for (`--rt-priority 0`).
    Normal,
    /// SCHED_FIFO at this priority.
    Fifo {
        /// The priority, 1..=98.
        priority: u8,
    },
    /// Asked for but refused by the operating system; the loop runs at normal priority.
    Refused {
        /// The priority asked for.
        priority: u8,
        /// The operating system's reason.
        reason: String,
    },
}

impl Scheduling {
    /// True when the loop runs at a real-time priority.
    pub fn is_realtime(&self) -> bool {
        matches!(self, Self::Fifo { .. })
    }
}

/// What a site asks of the operating system for its loop (from `--rt-priority` and
/// `--cpu-latency-us`, [`crate::CommonArgs::realtime`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RtConfig {
    /// SCHED_FIFO priority of the loop thread; 0 leaves it at normal scheduling.
    pub priority: u8,
    /// PM QoS CPU latency bound held while the loop runs, µs ([`crate::cpu_latency`]);
    /// `None` asks for none.
    pub cpu_latency_us: Option<u32>,
}

impl RtConfig {
    /// Nothing asked: normal scheduling, the system's idle states.
    pub const NONE: Self = Self {
        priority: 0,
        cpu_latency_us: None,
    };
}

/// Holds the calling thread at SCHED_FIFO, and the CPU latency request, while alive (see the
/// module documentation).
#[derive(Debug)]
pub struct RtGuard {
    scheduling: Scheduling,
    cpu_latency: CpuLatency,
    _latency_request: Option<CpuLatencyRequest>,
}

impl RtGuard {
    /// Moves the calling thread to SCHED_FIFO at `config.priority` (0: leave it as it is) and
    /// makes the CPU latency request. A refusal of either is not an error: it is reported in
    /// [`RtGuard::scheduling`] / [`RtGuard::cpu_latency`] and once on stderr, naming `site`
    /// and what would grant the permission.
    pub fn enter(site: &str, config: RtConfig) -> Self {
        let priority = config.priority;
        let (cpu_latency, latency_request) = cpu_latency::request(site, config.cpu_latency_us);
        let scheduling = match promote_current_thread(priority) {
            Ok(()) if priority == 0 => Scheduling::Normal,
            Ok(()) => Scheduling::Fifo { priority },
            Err(reason) => {
                eprintln!(
                    "{site}: warning: could not run the loop at SCHED_FIFO priority {priority} \
                     ({reason}); running at normal priority, so timing will suffer under load. \
                     Run as root, grant CAP_SYS_NICE or an RLIMIT_RTPRIO ≥ {priority} \
                     (systemd: LimitRTPRIO), or pass --rt-priority 0 not to try."
                );
                Scheduling::Refused { priority, reason }
            }
        };
        Self {
            scheduling,
            cpu_latency,
            _latency_request: latency_request,
        }
    }

    /// How the thread is scheduled.
    pub fn scheduling(&self) -> &Scheduling {
        &self.scheduling
    }

    /// What became of the CPU latency request.
    pub fn cpu_latency(&self) -> &CpuLatency {
        &self.cpu_latency
    }
}

impl Drop for RtGuard {
    fn drop(&mut self) {
        if self.scheduling.is_realtime() {
            // Back to SCHED_OTHER; a failure leaves the thread at FIFO, which is harmless for
            // the little shutdown work left.
            let _ = set_thread_priority_and_policy(
                thread_native_id(),
                ThreadPriority::Crossplatform(ThreadPriorityValue::default()),
                ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other),
            );
        }
    }
}

/// SCHED_FIFO at `priority` for the calling thread; 0 does nothing. The error is the
/// operating system's reason (usually missing permission). [`RtGuard`] is the sites' way in;
/// the link emulator's timing threads call this directly (they keep the policy to the end).
pub fn promote_current_thread(priority: u8) -> Result<(), String> {
    if priority == 0 {
        return Ok(());
    }
    if priority > MAX_PRIORITY {
        return Err(format!("priority {priority} is above {MAX_PRIORITY}"));
    }
    let value = ThreadPriorityValue::try_from(priority)?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| format!("{e:?}"))
}
