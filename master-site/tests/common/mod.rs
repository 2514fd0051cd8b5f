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

pub use master_site::report::{read_recording, MasterData, SlaveData};
pub use procs::{free_port, json, poll, session, wait_exit};
pub use sites::scenario_file;

#[path = "../../../testkit/procs.rs"]
mod procs;
#[path = "../../../testkit/sites.rs"]
mod sites;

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
