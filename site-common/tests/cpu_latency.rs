//! The CPU latency request reaches the kernel while held and ends when dropped; without the
//! permission it is reported, not fatal. The kernel's view is read back from the device
//! itself: reading /dev/cpu_dma_latency gives the effective bound (the least of all requests),
//! µs, as a native i32.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::Read;

use teleop_site::cpu_latency::{self, CpuLatency, CpuLatencyRequest, DEVICE};
use teleop_site::realtime::{RtConfig, RtGuard};

fn effective_us() -> Option<i32> {
    let mut f = std::fs::File::open(DEVICE).ok()?;
    let mut b = [0u8; 4];
    f.read_exact(&mut b).ok()?;
    Some(i32::from_ne_bytes(b))
}

fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .unwrap()
        .lines()
        .any(|l| l.starts_with("Uid:") && l.split_whitespace().nth(2) == Some("0"))
}

/// 7 µs: above 0, so that a 0 held by another process (a running site) does not pass for ours
/// unless the kernel's bound is lower anyway, and below the kernel's default (2000 s).
const BOUND_US: u32 = 7;

/// One test, not two: the kernel's bound is one value per machine, and two tests of one binary
/// run at once.
#[test]
fn requests_reach_the_kernel_and_end_on_drop() {
    request_bounds_the_kernel_and_ends_on_drop();
    guard_reports_what_became_of_the_request();
}

fn request_bounds_the_kernel_and_ends_on_drop() {
    let before = effective_us();
    match CpuLatencyRequest::new(BOUND_US) {
        Ok(held) => {
            let during = effective_us().expect("root can read the device");
            assert!(
                during <= BOUND_US as i32,
                "effective bound {during} µs while holding {BOUND_US}"
            );
            drop(held);
            // Other processes may hold requests too; ours is gone if the bound is back.
            if let (Some(b), Some(after)) = (before, effective_us()) {
                if b > BOUND_US as i32 {
                    assert_eq!(after, b, "the bound did not return after the drop");
                }
            }
        }
        Err(reason) => {
            assert!(!is_root(), "refused as root: {reason}");
            assert!(reason.contains(DEVICE), "{reason}");
        }
    }
}

fn guard_reports_what_became_of_the_request() {
    let g = RtGuard::enter(
        "test",
        RtConfig {
            priority: 0,
            cpu_latency_us: Some(BOUND_US),
        },
    );
    match g.cpu_latency() {
        CpuLatency::Held { max_us } => {
            assert_eq!(*max_us, BOUND_US);
            assert!(effective_us().unwrap() <= BOUND_US as i32);
        }
        CpuLatency::Refused { reason, .. } => assert!(!is_root(), "refused as root: {reason}"),
        CpuLatency::NotRequested => panic!("asked for a bound, got none"),
    }
    let none = RtGuard::enter("test", RtConfig::NONE);
    assert_eq!(none.cpu_latency(), &CpuLatency::NotRequested);
    assert_eq!(
        cpu_latency::request("test", None).0,
        CpuLatency::NotRequested
    );
}
