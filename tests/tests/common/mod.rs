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

pub mod pair;
pub mod sim;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, Command, ExitStatus, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

pub use master_site::report::{read_recording, MasterData, SlaveData};

/// The linkem binary cargo built for this package.
pub fn linkem_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_linkem"))
}

/// The flood tool cargo built for this package.
pub fn flood_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_teleop-flood"))
}

fn sibling(name: &str, package: &str) -> PathBuf {
    let p = linkem_bin().with_file_name(name);
    assert!(
        p.is_file(),
        "{} is missing: build it first (cargo build --release -p {package}, or run the tests \
         with cargo test --workspace --release)",
        p.display()
    );
    p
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
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("scenarios")
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Controller designs shared by the tests of the workspace (keyed by content, never stale;
/// master-site's tests use the same directory).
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

/// A free loopback UDP port.
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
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

/// Wall-clock time in ns: the clock the sites' recordings are stamped with (each site's
/// clock is the wall time read at its start plus monotonic time since, see
/// `teleop_site::clock`), so on one host the test and the sites share a time line.
pub fn wall_ns() -> u64 {
    teleop_site::clock::unix_ns()
}

/// Waits for `child` to exit, at most `limit`; kills it and fails after that.
pub fn wait_exit(child: &mut Child, limit: Duration, what: &str) -> ExitStatus {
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
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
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
    c.args(["--scenario", dir.join("scenario.toml").to_str().unwrap()])
        .args([
            "--record",
            dir.join(format!("{stem}.mcap")).to_str().unwrap(),
        ])
        .args([
            "--summary",
            dir.join(format!("{stem}.json")).to_str().unwrap(),
        ])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap()
}

/// Starts `master-site run` connecting to `connect`, recording to `dir/master.mcap` and
/// summarizing to `dir/master.json`.
pub fn spawn_master(session: &str, connect: &[&str], dir: &Path, extra: &[&str]) -> Child {
    let mut c = Command::new(master_bin());
    c.args(["run", "--quiet", "--session", session]);
    for e in connect {
        c.args(["--connect", e]);
    }
    c.args(["--scenario", dir.join("scenario.toml").to_str().unwrap()])
        .args(["--record", dir.join("master.mcap").to_str().unwrap()])
        .args(["--summary", dir.join("master.json").to_str().unwrap()])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap()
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

/// RMS of a sequence.
pub fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0.0);
    for x in v {
        s += x * x;
        n += 1.0;
    }
    (s / n).sqrt()
}
