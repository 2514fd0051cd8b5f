//! Helpers of the deployment tests (security.rs, two_hosts.rs): the workspace's binaries, the
//! deploy/ files, temporary directories, processes with deadlines. Real processes only.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use teleop_protocol::reader::McapReader;
use teleop_protocol::{
    Axes, CdrMessage, CommandMode, Message, SessionName, SlaveCommand, SlaveMode,
};
use teleop_site::zenoh::{self, Wait};

// Not all of them are used by every includer (benches/routed_rtt.rs uses a few).
#[allow(unused_imports)]
pub use procs::{
    free_port, host_took_ticks, json, poll, repeat_unstalled, retry_if_host_stole,
    summaries_stall_ms, wait_exit, wait_listening, StealMeter, SITE_STALL_LIMIT_MS,
};

use testkit::procs;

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
    gen_certs_with(dir, &[])
}

/// Runs `deploy/gen-certs.sh ARGS… DIR` and returns DIR.
pub fn gen_certs_with(dir: &Path, args: &[&str]) -> PathBuf {
    let out = Command::new(deploy("gen-certs.sh"))
        .args(args)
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

/// A Zenoh client of `endpoint` from the json5 config `text` (connect list and a short connect
/// timeout set here): `Err` if it gets no session within the timeout.
pub fn client(text: &str, endpoint: &str) -> Result<zenoh::Session, String> {
    let mut c = zenoh::Config::from_json5(text).unwrap();
    c.insert_json5("mode", r#""client""#).unwrap();
    c.insert_json5("connect/endpoints", &format!(r#"["{endpoint}"]"#))
        .unwrap();
    c.insert_json5("connect/timeout_ms", "1500").unwrap();
    zenoh::open(c).wait().map_err(|e| e.to_string())
}

/// Counts the slave's states a session receives in `window`.
pub fn states_seen(z: &zenoh::Session, session: &SessionName, window: Duration) -> u64 {
    let n = Arc::new(AtomicU64::new(0));
    let seen = Arc::clone(&n);
    let sub = z
        .declare_subscriber(teleop_protocol::keys::state(session))
        .callback(move |_| {
            seen.fetch_add(1, Ordering::Relaxed);
        })
        .wait()
        .unwrap();
    std::thread::sleep(window);
    drop(sub);
    n.load(Ordering::Relaxed)
}

/// Puts `n` valid Engage commands for `session` at 1 kHz.
pub fn put_engage_commands(z: &zenoh::Session, session: &SessionName, n: u64) {
    let publisher = z
        .declare_publisher(teleop_protocol::keys::cmd(session))
        .wait()
        .unwrap();
    let mut buf = Vec::new();
    for seq in 1..=n {
        let cmd = SlaveCommand {
            passivity: teleop_protocol::Passivity::Observe,
            energy: teleop_protocol::PortEnergy::default(),
            session: *session,
            seq,
            send_time_ns: unix_ns(),
            mode: CommandMode::Engage,
            f_sa: Axes::zeros(1).unwrap(),
        };
        cmd.encode_into(&mut buf);
        publisher.put(buf.as_slice()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// From the slave's recording: every command it received, and every state in which it was
/// engaged or had applied a command, is later than `master_start_ns`; and it recorded idle
/// states all through the attacks before.
pub fn assert_nothing_reached_the_slave_before(
    mcap: &Path,
    session: &SessionName,
    master_start_ns: u64,
) {
    let rec = McapReader::open(mcap).unwrap().read_recovering();
    assert!(rec.truncated.is_none(), "{:?}", rec.truncated);
    let cmd_key = teleop_protocol::keys::cmd(session);
    let commands: Vec<_> = rec.on_topic(&cmd_key).collect();
    assert!(!commands.is_empty());
    let first_cmd = commands.iter().map(|m| m.log_time_ns).min().unwrap();
    assert!(
        first_cmd >= master_start_ns,
        "the slave received a command {} ms before the real master started",
        (master_start_ns - first_cmd) as f64 / 1e6
    );
    let state_key = teleop_protocol::keys::state(session);
    let (mut idle_before, mut active_before) = (0, 0);
    for m in rec.on_topic(&state_key) {
        let Message::SlaveState(st) = &m.message else {
            panic!("not a state on {state_key}")
        };
        if m.log_time_ns < master_start_ns {
            if st.mode == SlaveMode::Idle && st.applied_cmd_seq == 0 {
                idle_before += 1;
            } else {
                active_before += 1;
            }
        }
    }
    // The recording covers the attacks (seconds of idle states), and none was active.
    assert!(
        idle_before > 2000,
        "{idle_before} idle states before the master"
    );
    assert_eq!(
        active_before, 0,
        "engaged or applying before the real master"
    );
}

/// A Zenoh node's configuration (`mode` "peer" or "client") that trusts the CA and presents
/// `certs/NAME.pem` — and has no access control of its own: an attacker holding that
/// certificate.
pub fn certificate_holder_config(certs: &Path, name: &str, mode: &str) -> String {
    let c = |f: &str| certs.join(f).display().to_string();
    format!(
        r#"{{ mode: "{mode}",
  connect: {{ endpoints: [], retry: {{ period_init_ms: 100, period_max_ms: 500 }} }},
  scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
  transport: {{ link: {{ tls: {{ root_ca_certificate: "{}",
    connect_certificate: "{}", connect_private_key: "{}", enable_mtls: true }} }} }} }}"#,
        c("ca.pem"),
        c(&format!("{name}.pem")),
        c(&format!("{name}.key"))
    )
}

/// `master-site report` of the run in `dir` (its `master.mcap` and `slave.mcap`) into
/// `dir/report`, and the `report.json` it wrote.
pub fn report_of_run(dir: &Path) -> serde_json::Value {
    let ok = Command::new(bin("master-site"))
        .arg("report")
        .arg(dir.join("master.mcap"))
        .arg(dir.join("slave.mcap"))
        .arg("--out")
        .arg(dir.join("report"))
        .stdout(Stdio::null())
        .status()
        .unwrap()
        .success();
    assert!(ok, "master-site report failed in {}", dir.display());
    serde_json::from_str(&std::fs::read_to_string(dir.join("report/report.json")).unwrap()).unwrap()
}
