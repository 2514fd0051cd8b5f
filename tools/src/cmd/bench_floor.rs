//! What the machine itself allows, measured beside the loop runs of `master-site bench`.
//!
//! - **Steal time**: the time the hypervisor ran something else on this VM's CPUs, from the
//!   `steal` column of `/proc/stat` (summed over CPUs, read before and after each run). A
//!   stolen vCPU runs no thread of any priority, so every millisecond of it in one piece is a
//!   missed 1 kHz deadline that no change to the program can remove.
//! - **The floor run**: two threads, as the two sites' loops, each with the sites' real-time
//!   setup (SCHED_FIFO priority, CPU latency request) on the sites' own ticker at the same
//!   period and spin margin, doing nothing else — no Zenoh, no controller, no recording — for
//!   the same time. Their deadline misses
//!   are what the scheduler and the hypervisor cost a loop that has no work at all: the loop
//!   runs' misses above this floor are the program's.

use std::time::Duration;

use anyhow::Result;
use serde_json::json;
use teleop_site::floor::FloorProbe;
use teleop_site::RtConfig;

/// `/proc/stat` reports in USER_HZ ticks, which Linux fixes at 100 per second for user space
/// on every architecture (`sysconf(_SC_CLK_TCK)`), so 10 ms a tick.
const MS_PER_USER_HZ_TICK: f64 = 10.0;

/// Total steal time of all CPUs since boot, ms (`None` where `/proc/stat` has no steal column).
pub fn steal_ms() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let cpu = stat.lines().find(|l| l.starts_with("cpu "))?;
    // cpu user nice system idle iowait irq softirq steal …
    let steal: u64 = cpu.split_whitespace().nth(8)?.parse().ok()?;
    Some(steal as f64 * MS_PER_USER_HZ_TICK)
}

/// Steal time accumulated while `f` runs, ms, beside `f`'s result.
pub fn with_steal<T>(f: impl FnOnce() -> Result<T>) -> Result<(T, Option<f64>)> {
    let before = steal_ms();
    let out = f()?;
    let stolen = match (before, steal_ms()) {
        (Some(b), Some(a)) => Some(a - b),
        _ => None,
    };
    Ok((out, stolen))
}

/// The floor run: two idle loops on the sites' ticker at `ts_s`, SCHED_FIFO `priority`, for
/// `seconds` (two `teleop_site::floor` probes, as beside the loops). Returns each loop's
/// ticks, misses and period error, and their mean miss fraction.
pub fn floor_run(seconds: f64, ts_s: f64, realtime: RtConfig) -> Result<serde_json::Value> {
    eprintln!("bench: floor (two idle loops at the sites' priority, {seconds} s)…");
    let period = Duration::from_secs_f64(ts_s);
    let probes = [
        FloorProbe::start(period, realtime)?,
        FloorProbe::start(period, realtime)?,
    ];
    std::thread::sleep(Duration::from_secs_f64(seconds));
    let mut runs = Vec::new();
    for p in probes {
        let s = p
            .stop()
            .ok_or_else(|| anyhow::anyhow!("a floor thread panicked"))?;
        runs.push(json!({
            "loop_timing": s,
            "deadline_miss_fraction": s.deadline_misses as f64 / s.ticks.max(1) as f64,
        }));
    }
    let mean = runs
        .iter()
        .map(|r| r["deadline_miss_fraction"].as_f64().unwrap_or(f64::NAN))
        .sum::<f64>()
        / runs.len() as f64;
    Ok(json!({ "loops": runs, "deadline_miss_fraction_mean": mean }))
}
