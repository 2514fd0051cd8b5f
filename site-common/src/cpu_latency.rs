//! A PM QoS CPU latency request held while a loop runs (`/dev/cpu_dma_latency`), as
//! `cyclictest` makes one: idle CPUs stay in states that wake within the bound.
//!
//! Why a control loop needs it: between ticks the loop sleeps and its CPU goes idle. In a
//! virtual machine an idle vCPU halts, and a halted vCPU is resumed by the *host's* scheduler
//! when its timer fires, which on a shared host can take milliseconds. `perf sched` on this
//! project's 2-vCPU VM caught exactly that: the master's loop thread was woken on an idle CPU
//! and began running 1.9 ms later, the CPU staying in its `haltpoll` idle state all that time —
//! no other thread ran — a missed 1 kHz deadline no priority can prevent. On bare metal the
//! same happens, shorter, with deep C-states. With a request of 0 µs the kernel's cpuidle
//! governor may only choose states of zero exit latency: the idle CPUs poll (`POLL`) instead of
//! halting, so a timer wakes the loop at once. The price is that idle CPUs burn power (a VM's
//! vCPUs show busy to the host); the request ends when the site stops.
//!
//! **Off by default**, from measurement: on this project's VM the polling vCPUs ran into the
//! host's CPU quota — steal time rose from 10–40 ms to 40–150 ms per 13 s run and the longest
//! periods became a regular ~7.6 ms (throttling), so the loops missed *more* deadlines (median
//! of five 1 kHz recorded runs 0.26 % against 0.17 % without), although the period error p99
//! fell from 5–42 µs to 0.04–7.5 µs. On a dedicated host (bare metal, or a VM with pinned,
//! unthrottled vCPUs) polling is the usual real-time setting; BENCHMARKS.md has the runs.
//!
//! The request lives as long as the open file (the kernel drops it on close, also when the
//! process dies). Opening needs root (the device is mode 0600): elsewhere the site says so
//! once and runs on, as with a refused real-time priority. Linux only; the format is a native
//! `i32` of microseconds written in binary (Documentation/power/pm_qos_interface.rst).

use std::fs::{File, OpenOptions};
use std::io::Write;

/// The kernel's PM QoS CPU latency device.
pub const DEVICE: &str = "/dev/cpu_dma_latency";

/// What became of a site's latency request (for its summary).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum CpuLatency {
    /// Not asked for (`--cpu-latency-us off`).
    NotRequested,
    /// Held: idle CPUs wake within `max_us`.
    Held {
        /// The bound, µs.
        max_us: u32,
    },
    /// Asked for, refused by the operating system; idle states are the system's.
    Refused {
        /// The bound asked for, µs.
        max_us: u32,
        /// The operating system's reason.
        reason: String,
    },
}

/// An open latency request; dropping it ends the request.
#[derive(Debug)]
pub struct CpuLatencyRequest {
    _file: File,
}

impl CpuLatencyRequest {
    /// Asks that idle CPUs wake within `max_us` µs, for as long as the value lives. The error
    /// is the operating system's reason (usually: not root).
    pub fn new(max_us: u32) -> Result<Self, String> {
        let value = i32::try_from(max_us).map_err(|_| format!("{max_us} µs is out of range"))?;
        let mut file = OpenOptions::new()
            .write(true)
            .open(DEVICE)
            .map_err(|e| format!("opening {DEVICE}: {e}"))?;
        file.write_all(&value.to_ne_bytes())
            .map_err(|e| format!("writing {DEVICE}: {e}"))?;
        Ok(Self { _file: file })
    }
}

/// Makes the request `max_us` (`None`: none) and reports it; a refusal is one warning on
/// stderr naming `site`, not an error.
pub fn request(site: &str, max_us: Option<u32>) -> (CpuLatency, Option<CpuLatencyRequest>) {
    let Some(max_us) = max_us else {
        return (CpuLatency::NotRequested, None);
    };
    match CpuLatencyRequest::new(max_us) {
        Ok(held) => (CpuLatency::Held { max_us }, Some(held)),
        Err(reason) => {
            eprintln!(
                "{site}: warning: could not hold idle CPUs to a {max_us} µs wake-up ({reason}); \
                 a loop on an idle CPU may then wake late (milliseconds in a VM). Run as root, \
                 or pass --cpu-latency-us off not to try."
            );
            (CpuLatency::Refused { max_us, reason }, None)
        }
    }
}
