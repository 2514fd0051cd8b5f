//! `/proc/stat`'s `cpu` line: the steal and total CPU time of every vCPU since boot — what
//! `host_steal.rs`'s repeat rule and the benches that print the host's share read.

/// Steal and total ticks (USER_HZ) of every vCPU since boot, from `/proc/stat`'s text.
pub fn parse_cpu_line(stat: &str) -> Option<(u64, u64)> {
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    let values: Vec<u64> = line
        .split_whitespace()
        .skip(1)
        .map(str::parse)
        .collect::<Result<_, _>>()
        .ok()?;
    // user nice system idle iowait irq softirq steal [guest guest_nice]: guest time is already
    // inside user, so the total is the first eight.
    let steal = *values.get(7)?;
    Some((steal, values.iter().take(8).sum()))
}

/// [`parse_cpu_line`] of this machine's `/proc/stat` now (`None` without one).
pub fn read_cpu_line() -> Option<(u64, u64)> {
    parse_cpu_line(&std::fs::read_to_string("/proc/stat").ok()?)
}

/// Steal over total between two readings of `/proc/stat`'s `cpu` line (0 when either is
/// missing or no time passed).
pub fn share_between(from: Option<(u64, u64)>, to: Option<(u64, u64)>) -> f64 {
    match (from, to) {
        (Some((s0, t0)), Some((s1, t1))) if t1 > t0 => {
            s1.saturating_sub(s0) as f64 / (t1 - t0) as f64
        }
        _ => 0.0,
    }
}
