//! Cross-process test helpers shared by the workspace's test crates: binaries beside the
//! test's own, free loopback ports, unique session names, fresh directories, child processes
//! waited on with deadlines, polling, JSON summaries.
//!
//! Nothing here names `env!` values: those expand in the including crate, so callers pass
//! their own paths (`CARGO_BIN_EXE_…`, `CARGO_TARGET_TMPDIR`) in. Sending signals stays with
//! each crate too (they use different signal crates).

use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

use crate::host_steal;
pub use crate::host_steal::{repeat_pause, retry_if_host_stole, StealMeter, NO_REPEATS_VAR};

/// The binary `name` in the directory of `beside` (another package's binary next to one cargo
/// built for this test: `cargo test --workspace` builds them all before any test runs); fails
/// with `hint` (how to build it) when it is missing.
pub fn sibling(beside: &Path, name: &str, hint: &str) -> PathBuf {
    let p = beside.with_file_name(name);
    assert!(p.is_file(), "{} is missing: {hint}", p.display());
    p
}

/// `root/<name>-<pid>`, emptied and created: a fresh directory for one test's files.
pub fn fresh_dir(root: &Path, name: &str) -> PathBuf {
    let d = root.join(format!("{name}-{}", std::process::id()));
    // Absent on a first run: nothing to remove.
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A free loopback TCP port.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A free loopback UDP port.
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A session name unique to this call and process (a repeated run never meets the sites of
/// the run before it, should one linger).
pub fn session(name: &str) -> String {
    static CALLS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    format!("{name}-{}-{n}", std::process::id())
}

/// Waits for `child` to exit, at most `limit`; kills and reaps it and fails after that.
pub fn wait_exit(child: &mut Child, limit: Duration, what: &str) -> ExitStatus {
    let deadline = Instant::now() + limit;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if Instant::now() > deadline {
            let threads = thread_states(child.id());
            // Already exited (the race with the deadline): kill and wait then just reap.
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} did not exit within {limit:?}; its threads then: {threads}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Each thread of process `pid` as `name state wchan` (from `/proc`), `; `-separated: what a
/// process that did not exit in time was doing (state `T` is stopped by a signal, `S` asleep
/// in the kernel function `wchan`, `R` running).
pub fn thread_states(pid: u32) -> String {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return "(gone)".into();
    };
    let mut out = Vec::new();
    for task in tasks.flatten() {
        let dir = task.path();
        let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap_or_default();
        let stat = read("stat");
        // The state letter follows the `(comm)` field, whose name may hold spaces.
        let state = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().next())
            .unwrap_or("?")
            .to_owned();
        out.push(format!(
            "{} {state} {}",
            read("comm").trim(),
            read("wchan").trim()
        ));
    }
    out.join("; ")
}

/// Polls `f` every 10 ms until it gives `Some`, at most `limit`.
pub fn poll<T>(limit: Duration, what: &str, mut f: impl FnMut() -> Option<T>) -> T {
    let deadline = Instant::now() + limit;
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(
            Instant::now() < deadline,
            "timed out after {limit:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Polls `cond` every `step` until it holds or `timeout` passes; its last answer.
pub fn eventually(timeout: Duration, step: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if cond() {
            return true;
        }
        std::thread::sleep(step);
    }
    cond()
}

/// Runs of a cross-process test, in all, when host stalls spoil them ([`repeat_unstalled`]).
/// Five: a host that throttles this VM does so for minutes at a time, in spells (measured
/// 2026-12-20: quiet at one moment, 20–56 % stolen a quarter of an hour later); more attempts,
/// each after a longer [`repeat_pause`], give a spell more chance to end. A quiet host never
/// repeats, so this costs time only where the host already does.
pub const STALL_ATTEMPTS: usize = 5;

/// A stall of a site longer than this (ms) makes a run of the two sites say nothing about the
/// link or the controller: the loops run at 1 kHz, their longest periods are 2–9 ms on the
/// shared 2-core machine, and the sites' safety timeouts are 50 ms.
pub const SITE_STALL_LIMIT_MS: f64 = 20.0;

/// Share of a site's ticks whose deadline was missed while its loop was kept from running,
/// beyond which a run is repeated like a stalled one, however short each stall was: a quiet
/// host takes under 0.5 % (17 of 4116 ticks in a 4 s pair run, measured), a host that steals
/// 5–10 % of the CPUs in bursts of a few ms 3–8 %. Bounds that are stated relative to what the
/// host took hold either way; this is for those that cannot be, so that a noisy host costs a
/// repeat, not a landing.
pub const NOT_RUNNING_SHARE_LIMIT: f64 = 0.02;

/// Deadlines a site's loop missed while it was kept from running, from its JSON summary
/// (`loop_timing.deadline_misses_not_running`, the same key at the master and the slave).
pub fn missed_not_running(summary: &serde_json::Value) -> Option<u64> {
    summary["loop_timing"]["deadline_misses_not_running"].as_u64()
}

/// The loop-timing facts both sites' JSON summaries hold under `loop_timing`
/// (`teleop_site::LoopTiming`); `period_us` and `period_error_us` are quantiles
/// ([`QUANTILE_KEYS`]).
pub const LOOP_TIMING_KEYS: [&str; 8] = [
    "nominal_period_us",
    "ticks",
    "period_us",
    "period_error_us",
    "deadline_misses",
    "deadline_misses_not_running",
    "deadlines_skipped",
    "deadlines_skipped_not_running",
];

/// The keys of a quantiles object in a summary (`teleop_site::histogram::Quantiles`).
pub const QUANTILE_KEYS: [&str; 6] = ["count", "p50", "p99", "max", "min", "mean"];

/// Asserts that the master's and the slave's JSON summaries state their loops' timing in one
/// schema (issue 15 §3): the same key paths under `loop_timing`, each a number, holding at
/// least [`LOOP_TIMING_KEYS`] with [`QUANTILE_KEYS`] under the quantiles — and neither summary
/// states one of those facts under a top-level key of its own, or under the keys the sites
/// used before (`loop_period_us`, `loop_period_error_us`).
pub fn assert_loop_timing_keys_agree(master: &serde_json::Value, slave: &serde_json::Value) {
    let (m, s) = (loop_timing_keys(master), loop_timing_keys(slave));
    assert_eq!(
        m, s,
        "the sites' loop_timing keys differ: master {m:?}, slave {s:?}"
    );
    let mut expected: Vec<String> = LOOP_TIMING_KEYS.iter().map(|k| (*k).to_owned()).collect();
    for q in ["period_us", "period_error_us"] {
        expected.extend(QUANTILE_KEYS.iter().map(|k| format!("{q}.{k}")));
    }
    for k in &expected {
        assert!(m.contains(k), "loop_timing lacks {k}: {m:?}");
    }
    for (site, v) in [("master", master), ("slave", slave)] {
        for k in &m {
            let leaf = k
                .split('.')
                .fold(&v["loop_timing"], |node, part| &node[part]);
            let quantiles = k == "period_us" || k == "period_error_us";
            assert!(
                if quantiles {
                    leaf.is_object()
                } else {
                    leaf.is_number()
                },
                "{site}: loop_timing.{k} is {leaf}"
            );
        }
        for k in LOOP_TIMING_KEYS
            .iter()
            .chain(&["loop_period_us", "loop_period_error_us"])
        {
            assert!(
                v.get(k).is_none(),
                "{site}'s summary has {k} beside loop_timing: {v}"
            );
        }
    }
}

/// The key paths of a site's loop timing in its JSON summary (`loop_timing`), dotted
/// (`period_us.p99`), sorted: the schema both sites share.
pub fn loop_timing_keys(summary: &serde_json::Value) -> Vec<String> {
    fn walk(v: &serde_json::Value, prefix: &str, out: &mut Vec<String>) {
        if let Some(map) = v.as_object() {
            for (k, v) in map {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                walk(v, &path, out);
                out.push(path);
            }
        }
    }
    let mut keys = Vec::new();
    walk(&summary["loop_timing"], "", &mut keys);
    keys.sort();
    keys
}

/// The ticks the host took from both sites: the deadlines each loop missed while kept from
/// running, summed (a paused site finds the commands of the pause waiting, or sends its own
/// late in a bunch; either way the newest wins). Fails if a summary lacks its count.
pub fn host_took_ticks(master: &serde_json::Value, slave: &serde_json::Value) -> u64 {
    let m =
        missed_not_running(master).expect("the master's loop_timing.deadline_misses_not_running");
    let s = missed_not_running(slave).expect("the slave's loop_timing.deadline_misses_not_running");
    m + s
}

/// How long the host held either site beyond one 1 ms period, ms, from the sites' JSON
/// summaries: the longer of the two loops' longest periods (`loop_timing.period_us.max`) less
/// the period; and when either site missed more than [`NOT_RUNNING_SHARE_LIMIT`] of its
/// deadlines while not running (said on stderr), at least that share on the stall scale:
/// [`SITE_STALL_LIMIT_MS`] times the share over the limit, so such a run is over the stall
/// limit and, of runs that all are, the one the host took least from ranks first. A summary
/// that is missing counts as no stall (the test then fails on it, or on what it lacks).
pub fn summaries_stall_ms(
    master: Option<&serde_json::Value>,
    slave: Option<&serde_json::Value>,
) -> f64 {
    let share = |missed: Option<u64>, ticks: Option<u64>| match (missed, ticks) {
        (Some(m), Some(t)) if t > 0 => m as f64 / t as f64,
        _ => 0.0,
    };
    let sites = [master, slave];
    let share = sites
        .iter()
        .flatten()
        .map(|v| share(missed_not_running(v), v["loop_timing"]["ticks"].as_u64()))
        .fold(0.0, f64::max);
    let longest = sites
        .iter()
        .flatten()
        .filter_map(|v| v["loop_timing"]["period_us"]["max"].as_f64())
        .fold(0.0, f64::max)
        * 1e-3
        - 1.0;
    if share > NOT_RUNNING_SHARE_LIMIT {
        eprintln!(
            "the host kept a site's loop from running at {:.1} % of its deadlines (limit {:.1} %)",
            100.0 * share,
            100.0 * NOT_RUNNING_SHARE_LIMIT
        );
        // Strictly above the limit (by a µs), however close the share is to its own.
        let on_stall_scale = SITE_STALL_LIMIT_MS * share / NOT_RUNNING_SHARE_LIMIT;
        return longest.max(on_stall_scale.max(SITE_STALL_LIMIT_MS + 1e-3));
    }
    longest
}

/// Runs `run(attempt)` (attempt 1, 2, …) until a run's `stall` (how long the host held the
/// processes, in the caller's unit) is at most `limit`, or [`STALL_ATTEMPTS`] runs, idle for
/// [`repeat_pause`] before each repeat; says so on stderr for each run it repeats and when
/// every run stalled. Returns the first unstalled run, or when every run stalled the one the
/// host stalled least (the earliest of equals), for the test to judge as it is: a stall on this
/// shared VM says nothing about the system under test, so a spoiled run is repeated rather than
/// any bound loosened. The choice looks only at what the host did, never at the outcome the
/// test will judge.
pub fn repeat_unstalled<T>(
    what: &str,
    limit: f64,
    run: impl FnMut(usize) -> T,
    stall: impl Fn(&T) -> f64,
) -> T {
    repeat_unstalled_pausing(what, limit, repeat_pause, run, stall)
}

/// [`repeat_unstalled`] with `pause(n)` before the n-th repeat.
fn repeat_unstalled_pausing<T>(
    what: &str,
    limit: f64,
    pause: impl Fn(usize) -> Duration,
    mut run: impl FnMut(usize) -> T,
    stall: impl Fn(&T) -> f64,
) -> T {
    let mut attempt = 1;
    let mut least: Option<(f64, usize, T)> = None;
    let attempts = host_steal::attempts();
    loop {
        let r = run(attempt);
        let s = stall(&r);
        if s <= limit {
            return r;
        }

        // A NaN stall never wins over a number: `<` is false for it.
        if least.as_ref().is_none_or(|(l, _, _)| s < *l || l.is_nan()) {
            least = Some((s, attempt, r));
        }
        if attempt == attempts {
            let (s, n, r) = least.expect("at least one attempt ran");
            eprintln!(
                "{what}: the host stalled in every attempt; judging attempt {n}, the least \
                 stalled ({s:.1} against a limit of {limit})"
            );
            return r;
        }
        let pause = pause(attempt);
        eprintln!(
            "{what}: the host stalled ({s:.1} against a limit of {limit}), not the system under \
             test; running it again in {pause:?} (attempt {} of {STALL_ATTEMPTS})",
            attempt + 1
        );
        std::thread::sleep(pause);
        attempt += 1;
    }
}

/// Waits until something accepts TCP connections on 127.0.0.1:`port`, at most 10 s.
pub fn wait_listening(port: u16, what: &str) {
    poll(Duration::from_secs(10), what, || {
        std::net::TcpStream::connect(("127.0.0.1", port)).ok()
    });
}

/// Reads a JSON summary file.
pub fn json(path: &Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}

#[cfg(test)]
mod repeat_tests {
    // A bench that includes this file (harness = false) drops the tests, not the import.
    #[allow(unused_imports)]
    use super::*;

    #[test]
    fn the_first_unstalled_run_is_returned_else_the_least_stalled() {
        let repeat = |stalls: [f64; STALL_ATTEMPTS]| {
            repeat_unstalled_pausing(
                "t",
                20.0,
                |_| Duration::ZERO,
                |a| (a, stalls[a - 1]),
                |r| r.1,
            )
        };
        assert_eq!(
            repeat([30.0, 5.0, 1.0, 1.0, 1.0]),
            (2, 5.0),
            "attempt 2 was under the limit"
        );
        assert_eq!(repeat([40.0, 25.0, 31.0, 26.0, 33.0]), (2, 25.0));
        assert_eq!(repeat([f64::NAN, 50.0, 60.0, 70.0, 80.0]).0, 2);
    }

    #[test]
    fn a_share_of_deadlines_missed_while_not_running_ranks_by_its_size() {
        let summaries = |share: f64| {
            let ticks = 10_000u64;
            let missed = (share * ticks as f64) as u64;
            let site = |missed: u64, max_us: f64| {
                serde_json::json!({"loop_timing": {"ticks": ticks,
                    "deadline_misses_not_running": missed, "period_us": {"max": max_us}}})
            };
            (site(missed, 3000.0), site(0, 2000.0))
        };
        let stall = |share| {
            let (m, s) = summaries(share);
            summaries_stall_ms(Some(&m), Some(&s))
        };
        assert!(
            (stall(0.01) - 2.0).abs() < 1e-9,
            "under the share: the longest period"
        );
        let (a, b) = (stall(0.021), stall(0.06));
        assert!(a > SITE_STALL_LIMIT_MS && b > a, "{a} {b}");
        assert!((b - SITE_STALL_LIMIT_MS * 3.0).abs() < 1e-9);
    }

    #[test]
    fn the_loop_timing_check_takes_the_sites_schema_and_refuses_a_site_apart() {
        // A summary as a site writes it: its own keys, and `teleop_site::LoopTiming`.
        let site = |own: &str| {
            let mut v = serde_json::json!({ "loop_timing": teleop_site::LoopTiming::default() });
            v[own] = serde_json::json!(1);
            v
        };
        assert_loop_timing_keys_agree(&site("rtt_ms"), &site("state_put_us"));
        let mut renamed = site("x");
        renamed["loop_timing"]["missed"] = renamed["loop_timing"]["deadline_misses"].take();
        let mut lacking = site("x");
        lacking["loop_timing"]["period_us"]
            .as_object_mut()
            .unwrap()
            .remove("mean");
        let mut not_a_number = site("x");
        not_a_number["loop_timing"]["ticks"] = serde_json::json!("5");
        for bad in [
            site("deadline_misses"),
            site("loop_period_us"),
            renamed,
            lacking,
            not_a_number,
            serde_json::json!({ "ticks": 1 }),
        ] {
            let master = site("rtt_ms");
            let refused = std::panic::catch_unwind(|| assert_loop_timing_keys_agree(&master, &bad));
            assert!(refused.is_err(), "passed: {bad}");
        }
    }
}
