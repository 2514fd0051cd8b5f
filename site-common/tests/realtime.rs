//! RtGuard: SCHED_FIFO while held, normal scheduling after; a refusal is reported, not fatal.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use teleop_site::realtime::{RtConfig, RtGuard, Scheduling};

/// The calling thread's policy and priority, read back from the kernel (not from our own
/// bookkeeping): field 41 of /proc/thread-self/stat is the policy (1 = SCHED_FIFO), 40 the
/// real-time priority.
fn kernel_policy() -> (u32, u32) {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap();
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // `rest` starts at field 3.
    (f[41 - 3].parse().unwrap(), f[40 - 3].parse().unwrap())
}

fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .unwrap()
        .lines()
        .any(|l| l.starts_with("Uid:") && l.split_whitespace().nth(2) == Some("0"))
}

#[test]
fn priority_zero_leaves_the_thread_alone() {
    let g = RtGuard::enter("test", RtConfig::NONE);
    assert_eq!(g.scheduling(), &Scheduling::Normal);
    assert_eq!(kernel_policy().0, 0);
}

#[test]
fn fifo_while_held_and_normal_after() {
    std::thread::spawn(|| {
        let g = RtGuard::enter(
            "test",
            RtConfig {
                priority: 7,
                cpu_latency_us: None,
            },
        );
        match g.scheduling() {
            Scheduling::Fifo { priority } => {
                assert_eq!(*priority, 7);
                assert_eq!(kernel_policy(), (1, 7));
            }
            Scheduling::Refused { reason, .. } => {
                // Only an unprivileged run may be refused; CI runs as root.
                assert!(!is_root(), "refused as root: {reason}");
                assert_eq!(kernel_policy().0, 0);
            }
            Scheduling::Normal => panic!("asked for FIFO, got nothing"),
        }
        drop(g);
        assert_eq!(
            kernel_policy().0,
            0,
            "not back to SCHED_OTHER after the guard"
        );
    })
    .join()
    .unwrap();
}
