//! Helpers of the deployment tests (security.rs, two_hosts.rs): the workspace's binaries, the
//! deploy/ files, temporary directories, processes with deadlines. Real processes only.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;

// Not all of them are used by every includer (benches/routed_rtt.rs uses a few).
#[allow(unused_imports)]
pub use procs::{
    free_port, host_took_ticks, json, poll, repeat_unstalled, retry_if_host_stole,
    summaries_stall_ms, wait_exit, wait_listening, SITE_STALL_LIMIT_MS,
};

#[path = "../../../testkit/procs.rs"]
mod procs;

/// The workspace root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// `deploy/NAME`.
pub fn deploy(name: &str) -> PathBuf {
    repo().join("deploy").join(name)
}

/// A binary of the workspace (`master-site`, `slave-site`, `teleop-router`, `linkem`), in the
/// target directory beside this package's `linkem` (`cargo test --workspace` builds them all).
pub fn bin(name: &str) -> PathBuf {
    procs::sibling(
        Path::new(env!("CARGO_BIN_EXE_linkem")),
        name,
        "build the workspace first (cargo build --release --workspace, or run the tests with \
         cargo test --workspace --release)",
    )
}

/// A fresh directory for one test's files.
pub fn test_dir(name: &str) -> PathBuf {
    procs::fresh_dir(Path::new(env!("CARGO_TARGET_TMPDIR")), name)
}

/// Runs `deploy/gen-certs.sh DIR` and returns DIR.
pub fn gen_certs(dir: &Path) -> PathBuf {
    let out = Command::new(deploy("gen-certs.sh"))
        .arg(dir)
        .stdout(Stdio::null())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "gen-certs.sh failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "ca.pem",
        "teleop-master.pem",
        "teleop-slave.key",
        "teleop-intruder.pem",
    ] {
        assert!(dir.join(f).is_file(), "gen-certs.sh made no {f}");
    }
    dir.to_path_buf()
}

/// A child process killed when dropped, so a failing test leaves no process behind.
pub struct Reaped(pub Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// SIGINT to `child` (a clean stop), then waits at most `limit`.
pub fn interrupt(child: &mut Child, limit: Duration, what: &str) -> ExitStatus {
    let pid = Pid::from_raw(i32::try_from(child.id()).unwrap());
    let _ = kill(pid, Signal::SIGINT);
    wait_exit(child, limit, what)
}

/// Wall-clock ns since the Unix epoch (the sites' recording clock reads as Unix time).
pub fn unix_ns() -> u64 {
    let d = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap();
    u64::try_from(d.as_nanos()).unwrap()
}
