//! Shared helpers of the cross-process scenarios: the real binaries (`master-site`,
//! `slave-site`, `linkem`, `teleop-flood`) on loopback, unique ports and session names per
//! test, polling with deadlines rather than fixed sleeps, and the recordings read back with
//! master-site's report readers.
//!
//! The binaries of the other packages are found next to `linkem` in the target directory:
//! `cargo test --workspace --release` builds every binary of the workspace before running any
//! test. The scenarios run one at a time ([`serial`]): each runs two 1 kHz loops and the
//! emulator's real-time threads, which is all a 2-core machine has.

#![allow(
    dead_code,
    unused_imports,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic
)]

pub mod devices;
pub mod pair;
pub mod sim;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, Command, ExitStatus, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

pub use procs::{
    free_port, free_udp_port, host_took_ticks, json, poll, retry_if_host_stole, session, wait_exit,
};
pub use sites::{scenario_file, tick_pattern, x_s_as_seen};
pub use teleop_tools::report::{read_recording, MasterData, SlaveData};

pub use testkit::c_device;
use testkit::procs;
use testkit::sites;

/// The linkem binary cargo built for this package.
pub fn linkem_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_linkem"))
}

/// The flood tool cargo built for this package.
pub fn flood_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_teleop-flood"))
}

fn sibling(name: &str, package: &str) -> PathBuf {
    procs::sibling(
        &linkem_bin(),
        name,
        &format!(
            "build it first (cargo build --release -p {package}, or run the tests with cargo \
             test --workspace --release)"
        ),
    )
}

/// master-site, next to linkem in the target directory.
pub fn master_bin() -> PathBuf {
    sibling("master-site", "master-site")
}

/// slave-site, next to linkem in the target directory.
pub fn slave_bin() -> PathBuf {
    sibling("slave-site", "slave-site")
}

/// Runs the scenarios of one test binary one at a time (a failed one does not block the rest).
pub fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A fresh directory for one test's files.
pub fn test_dir(name: &str) -> PathBuf {
    procs::fresh_dir(
        &Path::new(env!("CARGO_TARGET_TMPDIR")).join("scenarios"),
        name,
    )
}

/// Controller designs shared by the tests of the workspace (keyed by content, never stale;
/// master-site's tests use the same directory).
pub fn cache_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("controller-cache")
}

/// Wall-clock time in ns: the clock the sites' recordings are stamped with (each site's
/// clock is the wall time read at its start plus monotonic time since, see
/// `teleop_site::clock`), so on one host the test and the sites share a time line.
pub fn wall_ns() -> u64 {
    teleop_site::clock::unix_ns()
}

/// SIGINT to `child` (a clean stop), then waits at most `limit`.
pub fn interrupt(child: &mut Child, limit: Duration, what: &str) -> ExitStatus {
    let pid = nix::unistd::Pid::from_raw(i32::try_from(child.id()).unwrap());
    let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT);
    wait_exit(child, limit, what)
}

/// SIGKILL to `child`, reaped; returns the wall time just before the signal.
pub fn sigkill(child: &mut Child) -> u64 {
    let t = wall_ns();
    child.kill().unwrap();
    child.wait().unwrap();
    t
}

/// The master's recording in `dir`, if it can be read yet.
pub fn master_data(dir: &Path) -> Option<MasterData> {
    Some(MasterData::from_recording(
        &read_recording(&dir.join("master.mcap")).ok()?,
    ))
}

/// The slave's recording `name` in `dir`, if it can be read yet.
pub fn slave_data(dir: &Path, name: &str) -> Option<SlaveData> {
    Some(SlaveData::from_recording(
        &read_recording(&dir.join(name)).ok()?,
    ))
}

/// Starts slave-site on `listen` endpoints with `dir/scenario.toml`, recording to
/// `dir/<stem>.mcap` and summarizing to `dir/<stem>.json`.
pub fn spawn_slave(
    session: &str,
    listen: &[&str],
    dir: &Path,
    stem: &str,
    extra: &[&str],
) -> Child {
    let mut c = Command::new(slave_bin());
    c.args(["--session", session]);
    for l in listen {
        c.args(["--listen", l]);
    }
    sites::spawn_site(c, dir, stem, extra)
}

/// Starts `master-site run` connecting to `connect`, recording to `dir/master.mcap` and
/// summarizing to `dir/master.json`.
pub fn spawn_master(session: &str, connect: &[&str], dir: &Path, extra: &[&str]) -> Child {
    let mut c = Command::new(master_bin());
    c.args(["run", "--quiet", "--session", session]);
    for e in connect {
        c.args(["--connect", e]);
    }
    sites::spawn_site(c, dir, "master", extra)
}

/// [`spawn_master`] with the kappa1 design (cached in [`cache_dir`]) and no end
/// (`--duration-s inf`): it runs until the test stops it.
pub fn spawn_endless_master(session: &str, connect: &[&str], dir: &Path) -> Child {
    let cache = cache_dir().display().to_string();
    spawn_master(
        session,
        connect,
        dir,
        &[
            "--preset",
            "kappa1",
            "--cache-dir",
            &cache,
            "--duration-s",
            "inf",
        ],
    )
}

/// A running `linkem` process, with its control port.
#[derive(Debug)]
pub struct Linkem {
    child: Child,
    /// The endpoint clients connect to (`tcp/…` or `udp/…`).
    pub listen: String,
    control_addr: String,
    /// Its start on the wall clock, ns: the origin of its scheduled outages.
    pub started_unix_ns: u64,
    /// One control connection, kept open: linkem accepts connections on a 5 ms poll, so only
    /// the first command on it waits for that; later ones take effect within microseconds.
    control: Mutex<Option<(TcpStream, BufReader<TcpStream>)>>,
}

impl Linkem {
    /// Starts linkem from `listen` (port 0 is not used: the caller picks a free one) to
    /// `target` with `flags`, with a control port, and waits for its ready line.
    pub fn start(listen: &str, target: &str, flags: &[&str]) -> Self {
        let control = format!("127.0.0.1:{}", free_port());
        let mut child = Command::new(linkem_bin())
            .args([
                "--listen",
                listen,
                "--target",
                target,
                "--control",
                &control,
            ])
            .args(flags)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = child.stderr.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || forward_stderr(stderr, &tx));
        let ready = rx
            .recv_timeout(Duration::from_secs(10))
            .expect("linkem's ready line");
        let ready: serde_json::Value =
            serde_json::from_str(&ready).unwrap_or_else(|_| panic!("linkem: {ready}"));
        Self {
            child,
            listen: listen.to_owned(),
            started_unix_ns: ready["started_unix_ns"].as_u64().unwrap(),
            control_addr: control,
            control: Mutex::new(None),
        }
    }

    /// Sends one control command and returns linkem's JSON answer (which must say ok).
    pub fn control(&self, command: &str) -> serde_json::Value {
        let mut conn = self.control.lock().unwrap();
        let (out, reader) = conn.get_or_insert_with(|| {
            let s = TcpStream::connect(&self.control_addr).unwrap();
            s.set_nodelay(true).unwrap();
            let r = BufReader::new(s.try_clone().unwrap());
            (s, r)
        });
        writeln!(out, "{command}").unwrap();
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(v["ok"], true, "linkem `{command}`: {v}");
        v
    }

    /// Stops it (SIGINT) and returns the counters it prints.
    pub fn stop(mut self) -> serde_json::Value {
        assert!(interrupt(&mut self.child, Duration::from_secs(5), "linkem").success());
        let mut out = String::new();
        self.child
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut out)
            .unwrap();
        serde_json::from_str(out.trim()).unwrap()
    }
}

impl Drop for Linkem {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Hands linkem's first stderr line to the test and passes the rest through.
fn forward_stderr(stderr: ChildStderr, ready: &std::sync::mpsc::Sender<String>) {
    let mut first = true;
    for line in BufReader::new(stderr).lines() {
        let Ok(line) = line else { return };
        if first {
            first = false;
            let _ = ready.send(line);
        } else {
            eprintln!("[linkem] {line}");
        }
    }
}

/// Largest |value| of a sequence.
pub fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, |a, x| a.max(x.abs()))
}

/// RMS of a sequence (testkit's, shared with the other crates' tests).
pub use testkit::sites::rms;
