//! Shared helpers of master-site's cross-process tests: real binaries, loopback TCP, real
//! Zenoh; unique ports and session names per test; polling with deadlines, no fixed sleeps.

#![allow(
    dead_code,
    unused_imports,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic
)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub use procs::{
    assert_loop_timing_keys_agree, free_port, json, poll, retry_if_host_stole, session, wait_exit,
    SITE_STALL_LIMIT_MS,
};
pub use sites::{scenario_file, tick_pattern, x_s_as_seen};
pub use teleop_tools::report::{read_recording, MasterData, SlaveData};

use testkit::procs;
use testkit::sites;

/// The master-site binary cargo built for this test.
pub fn master_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_master-site"))
}

/// slave-site, next to master-site in the target directory (another package: cargo gives
/// no CARGO_BIN_EXE_ for it; `cargo test --workspace` builds it before the tests run).
pub fn slave_bin() -> PathBuf {
    procs::sibling(
        &master_bin(),
        "slave-site",
        "build it first (cargo build --release -p slave-site, or run the tests with cargo \
         test --workspace --release)",
    )
}

/// A fresh directory for one test's files.
pub fn test_dir(name: &str) -> PathBuf {
    procs::fresh_dir(Path::new(env!("CARGO_TARGET_TMPDIR")), name)
}

/// Controller designs shared by the tests (keyed by content, so never stale).
pub fn cache_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("controller-cache")
}

/// Starts slave-site listening on `port`, recording to `dir/slave.mcap`.
pub fn spawn_slave(session: &str, port: u16, dir: &Path, extra: &[&str]) -> Child {
    let mut c = Command::new(slave_bin());
    c.args([
        "--session",
        session,
        "--listen",
        &format!("tcp/127.0.0.1:{port}"),
    ]);
    sites::spawn_site(c, dir, "slave", extra)
}

/// Starts `master-site run` connecting to `port`, recording to `dir/master.mcap`.
pub fn spawn_master(session: &str, port: u16, dir: &Path, extra: &[&str]) -> Child {
    let mut c = Command::new(master_bin());
    c.args(["run", "--quiet", "--session", session])
        .args(["--connect", &format!("tcp/127.0.0.1:{port}")]);
    sites::spawn_site(c, dir, "master", extra)
}

/// SIGINT to `child` (a clean stop), then waits at most `limit`.
pub fn interrupt(child: &mut Child, limit: Duration, what: &str) -> std::process::ExitStatus {
    let _ = rustix::process::kill_process(
        rustix::process::Pid::from_child(child),
        rustix::process::Signal::INT,
    );
    wait_exit(child, limit, what)
}

/// How long the host held either site beyond one period in the run whose summaries are in
/// `dir` (`master.json`, `slave.json`), ms ([`procs::summaries_stall_ms`]).
pub fn site_stall_ms(dir: &Path) -> f64 {
    let read = |name: &str| {
        std::fs::read_to_string(dir.join(name))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
    };
    procs::summaries_stall_ms(read("master.json").as_ref(), read("slave.json").as_ref())
}

/// Runs a pair of sites with `run(dir)` in a fresh directory per attempt, repeating a run in
/// which the host held a site longer than [`SITE_STALL_LIMIT_MS`] (the shared VM, not the
/// system under test; see `testkit/src/procs.rs`), up to `procs::STALL_ATTEMPTS` runs. Returns the value and
/// directory of the run `procs::repeat_unstalled` picks (the first unstalled, else the least
/// stalled), for the test to judge as it is.
pub fn run_unstalled<T>(name: &str, mut run: impl FnMut(&Path) -> T) -> (T, PathBuf) {
    procs::repeat_unstalled(
        &format!("{name} (a site's stall, ms)"),
        SITE_STALL_LIMIT_MS,
        |attempt| {
            let dir = test_dir(&format!("{name}-{attempt}"));
            (run(&dir), dir)
        },
        |(_, dir)| site_stall_ms(dir),
    )
}

/// How many engaged ticks of the master saw each total loop delay, in samples: at tick k the
/// controller used a slave state integrated under command s' (the command the slave applied in
/// its previous tick, from the previous state's echo), D = k − 1 − s'. Only commands from
/// `k0` on count.
pub fn loop_delay_histogram(m: &MasterData, k0: u64) -> std::collections::BTreeMap<i64, usize> {
    let echo: std::collections::HashMap<u64, u64> = m
        .states
        .iter()
        .map(|s| (s.msg.seq, s.msg.applied_cmd_seq))
        .collect();
    let mut delays = std::collections::BTreeMap::new();
    for t in &m.ticks {
        if t.msg.mode != teleop_protocol::MasterMode::Engaged {
            continue;
        }
        let Some(state) = t.msg.slave_state else {
            continue;
        };
        let Some(&prev) = echo.get(&(state.seq - 1)) else {
            continue;
        };
        if prev >= k0 {
            *delays
                .entry(t.msg.seq as i64 - 1 - prev as i64)
                .or_default() += 1;
        }
    }
    delays
}
