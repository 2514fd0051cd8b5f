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

/// The master-site binary cargo built for this test.
pub fn master_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_master-site"))
}

/// slave-site, next to master-site in the target directory (another package: cargo gives
/// no CARGO_BIN_EXE_ for it; `cargo test --workspace` builds it before the tests run).
pub fn slave_bin() -> PathBuf {
    let p = master_bin().with_file_name("slave-site");
    assert!(
        p.is_file(),
        "{} is missing: build it first (cargo build --release -p slave-site, or run the \
         tests with cargo test --workspace --release)",
        p.display()
    );
    p
}

/// A fresh directory for one test's files.
pub fn test_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Controller designs shared by the tests (keyed by content, so never stale).
pub fn cache_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("controller-cache")
}

/// A free loopback TCP port.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A session name unique to this test and process.
pub fn session(name: &str) -> String {
    format!("{name}-{}", std::process::id())
}

/// Writes the demo's free-then-wall scenario with `duration_s` to `dir/scenario.toml`.
pub fn scenario_file(dir: &Path, duration_s: f64) -> PathBuf {
    let mut s = master_site::demo::scenario("free-then-wall").unwrap();
    s.duration_s = duration_s;
    let p = dir.join("scenario.toml");
    std::fs::write(&p, toml::to_string(&s).unwrap()).unwrap();
    p
}

/// Starts slave-site listening on `port`, recording to `dir/slave.mcap`.
pub fn spawn_slave(session: &str, port: u16, dir: &Path, extra: &[&str]) -> Child {
    Command::new(slave_bin())
        .args([
            "--session",
            session,
            "--listen",
            &format!("tcp/127.0.0.1:{port}"),
        ])
        .args(["--scenario", dir.join("scenario.toml").to_str().unwrap()])
        .args(["--record", dir.join("slave.mcap").to_str().unwrap()])
        .args(["--summary", dir.join("slave.json").to_str().unwrap()])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap()
}

/// Starts `master-site run` connecting to `port`, recording to `dir/master.mcap`.
pub fn spawn_master(session: &str, port: u16, dir: &Path, extra: &[&str]) -> Child {
    Command::new(master_bin())
        .args(["run", "--quiet", "--session", session])
        .args(["--connect", &format!("tcp/127.0.0.1:{port}")])
        .args(["--scenario", dir.join("scenario.toml").to_str().unwrap()])
        .args(["--record", dir.join("master.mcap").to_str().unwrap()])
        .args(["--summary", dir.join("master.json").to_str().unwrap()])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap()
}

/// Waits for `child` to exit, at most `limit`; kills it and fails after that.
pub fn wait_exit(child: &mut Child, limit: Duration, what: &str) -> std::process::ExitStatus {
    let deadline = Instant::now() + limit;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("{what} did not exit within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// SIGINT to `child` (a clean stop), then waits at most `limit`.
pub fn interrupt(child: &mut Child, limit: Duration, what: &str) -> std::process::ExitStatus {
    let _ = rustix::process::kill_process(
        rustix::process::Pid::from_child(child),
        rustix::process::Signal::INT,
    );
    wait_exit(child, limit, what)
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

/// Reads a JSON summary file.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}
