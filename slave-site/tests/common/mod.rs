//! Harness for the slave-site tests: the built binary as a child process, and a real Zenoh
//! session in the test process playing the master on loopback (it listens on a free port, the
//! slave connects). Every wait polls a condition against a deadline.

#![allow(dead_code)]

use std::collections::VecDeque;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use teleop_protocol::qos::profile;
use teleop_protocol::{
    Axes, CdrMessage, CommandMode, SessionName, SiteName, SlaveCommand, SlaveState, Topic,
};
use teleop_site::qos::{apply, subscribe};
use teleop_site::zenoh::pubsub::Subscriber;
use teleop_site::zenoh::qos::CongestionControl;
use teleop_site::zenoh::{Session, Wait};
use teleop_site::{clock, session, CommonArgs, PeerWatch};

pub use procs::{free_port, missed_not_running, retry_if_host_stole};

use testkit::procs;

pub const FREE_SCENARIO: &str = r#"
duration_s = 10.0
[operator]
mode = "force"
force = [[0.0, 0.0]]
[environment]
kind = "free"
"#;

/// A fresh directory for one test's files.
pub fn test_dir(name: &str) -> PathBuf {
    procs::fresh_dir(&std::env::temp_dir(), &format!("slave-site-{name}"))
}

/// Polls `cond` every half millisecond until it holds or `timeout` passes.
pub fn eventually(timeout: Duration, cond: impl FnMut() -> bool) -> bool {
    procs::eventually(timeout, Duration::from_micros(500), cond)
}

/// A state as the test received it, with the test's clock.
#[derive(Clone, Copy, Debug)]
pub struct Got {
    pub at: Instant,
    pub state: SlaveState,
}

/// What the fake master sends each millisecond.
#[derive(Debug)]
pub struct Plan {
    /// Regular command mode (None: send nothing).
    pub mode: Option<CommandMode>,
    /// Regular command force, one value for every axis.
    pub force_n: f64,
    /// Payloads sent one per tick, before the regular command.
    pub inject: VecDeque<Vec<u8>>,
}

/// The test process's Zenoh side: a master session (liveliness token `master`, the fake
/// master's commands) and an observer session (the slave's states), each listening on its own
/// port; the slave connects to both, so the observer keeps seeing states after the master is
/// gone. Peers do not route for each other: each talks to the slave directly.
pub struct Master {
    pub name: SessionName,
    pub port: u16,
    pub observer_port: u16,
    pub axes: usize,
    pub session: Arc<Session>,
    pub observer: Session,
    pub states: Arc<Mutex<Vec<Got>>>,
    pub plan: Arc<Mutex<Plan>>,
    /// Last regular sequence number sent.
    pub seq: Arc<AtomicU64>,
    /// Test-clock instant (ns since `t0`) of the last regular command.
    pub last_sent_ns: Arc<AtomicU64>,
    pub t0: Instant,
    pub peer: Option<PeerWatch>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    _sub: Subscriber<()>,
}

fn listening_session(name: SessionName) -> (Session, u16) {
    let port = free_port();
    let mut args = CommonArgs::new(name);
    args.listen = vec![format!("tcp/127.0.0.1:{port}")];
    (session::open(&args).unwrap(), port)
}

impl Master {
    pub fn start(tag: &str, axes: usize) -> Master {
        clock::init();
        let name: SessionName = format!("{tag}-{}-{}", std::process::id(), free_port())
            .parse()
            .unwrap();
        let (session, port) = listening_session(name);
        let session = Arc::new(session);
        let (observer, observer_port) = listening_session(name);
        let states = Arc::new(Mutex::new(Vec::new()));
        let sink = Arc::clone(&states);
        let sub = subscribe(&observer, &name, Topic::State, move |bytes| {
            let at = Instant::now();
            if let Ok(state) = SlaveState::decode(bytes) {
                sink.lock().unwrap().push(Got { at, state });
            }
        })
        .unwrap();
        let me: SiteName = "master".parse().unwrap();
        let slave: SiteName = "slave".parse().unwrap();
        let peer = PeerWatch::start(&session, &name, &me, &slave).unwrap();
        let mut m = Master {
            name,
            port,
            observer_port,
            axes,
            session,
            observer,
            states,
            plan: Arc::new(Mutex::new(Plan {
                mode: None,
                force_n: 0.0,
                inject: VecDeque::new(),
            })),
            seq: Arc::new(AtomicU64::new(0)),
            last_sent_ns: Arc::new(AtomicU64::new(0)),
            t0: Instant::now(),
            peer: Some(peer),
            stop: Arc::new(AtomicBool::new(false)),
            thread: None,
            _sub: sub,
        };
        m.thread = Some(m.spawn_sender());
        m
    }

    /// The master dies: its sender stops and its session closes (its token goes with it).
    pub fn kill(&mut self) {
        self.stop_sender();
        self.peer = None;
        self.session.close().wait().unwrap();
    }

    fn stop_sender(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }

    fn spawn_sender(&self) -> JoinHandle<()> {
        // Commands and injected payloads keep the command topic's profile (priority, express)
        // but block instead of dropping when Zenoh's queue is full: the tests count what the
        // slave received against what was sent, and a `Drop` publisher in this test process,
        // starved of CPU, lost 5–17 % of the commands before they left it (CI under
        // `teleop-steal` 10 % with the host stealing 24 %, 2026-12-20) — a loss of the harness,
        // not of the slave. Dropping under congestion is the master's choice, tested with the
        // real master (`master-site --test flow`).
        let publisher = apply(
            self.session.declare_publisher(Topic::Cmd.key(&self.name)),
            profile(Topic::Cmd),
        )
        .congestion_control(CongestionControl::Block)
        .wait()
        .unwrap();
        let mut buf = Vec::new();
        let (plan, seq, last, stop) = (
            Arc::clone(&self.plan),
            Arc::clone(&self.seq),
            Arc::clone(&self.last_sent_ns),
            Arc::clone(&self.stop),
        );
        let (name, axes, t0) = (self.name, self.axes, self.t0);
        std::thread::spawn(move || {
            let mut next = Instant::now();
            while !stop.load(Ordering::Acquire) {
                {
                    let mut p = plan.lock().unwrap();
                    // One injected payload per tick, as a faulty master would send them.
                    if let Some(bytes) = p.inject.pop_front() {
                        publisher.put(bytes).wait().unwrap();
                    }
                    if let Some(mode) = p.mode {
                        let s = seq.fetch_add(1, Ordering::AcqRel) + 1;
                        let cmd = command(name, s, mode, &vec![p.force_n; axes]);
                        cmd.encode_into(&mut buf);
                        publisher.put(buf.as_slice()).wait().unwrap();
                        last.store(t0.elapsed().as_nanos() as u64, Ordering::Release);
                    }
                }
                next += Duration::from_millis(1);
                if let Some(d) = next.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
            }
        })
    }

    pub fn set(&self, mode: Option<CommandMode>, force_n: f64) {
        let mut p = self.plan.lock().unwrap();
        p.mode = mode;
        p.force_n = force_n;
    }

    pub fn inject(&self, payloads: impl IntoIterator<Item = Vec<u8>>) {
        self.plan.lock().unwrap().inject.extend(payloads);
    }

    pub fn states(&self) -> Vec<Got> {
        self.states.lock().unwrap().clone()
    }

    pub fn last_state(&self) -> Option<Got> {
        self.states.lock().unwrap().last().copied()
    }

    /// Waits for a state received after this call that satisfies `cond`, and returns the first.
    pub fn wait_state(&self, timeout: Duration, cond: impl Fn(&SlaveState) -> bool) -> Option<Got> {
        let from = self.states.lock().unwrap().len();
        let mut found = None;
        eventually(timeout, || {
            found = self.states.lock().unwrap()[from..]
                .iter()
                .find(|g| cond(&g.state))
                .copied();
            found.is_some()
        });
        found
    }
}

impl Drop for Master {
    fn drop(&mut self) {
        self.stop_sender();
    }
}

pub fn command(name: SessionName, seq: u64, mode: CommandMode, f: &[f64]) -> SlaveCommand {
    SlaveCommand {
        passivity: teleop_protocol::Passivity::Observe,
        energy: teleop_protocol::PortEnergy::default(),
        session: name,
        seq,
        send_time_ns: clock::now_ns(),
        mode,
        f_sa: Axes::from_slice(f).unwrap(),
    }
}

/// The slave-site child process.
pub struct Slave {
    pub child: Child,
    pub dir: PathBuf,
}

/// The outcome of a stopped slave.
pub struct Ended {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

impl Ended {
    pub fn summary(&self) -> serde_json::Value {
        serde_json::from_str(&self.stdout).unwrap_or_else(|e| {
            panic!(
                "summary is not JSON ({e}): {}\n{}",
                self.stdout, self.stderr
            )
        })
    }
}

pub fn write_scenario(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("scenario.toml");
    std::fs::write(&p, text).unwrap();
    p
}

pub fn slave_command() -> Command {
    Command::new(env!("CARGO_BIN_EXE_slave-site"))
}

impl Slave {
    /// Starts slave-site connected to `master`, recording into `dir/slave.mcap`.
    pub fn start(master: &Master, dir: &Path, scenario: &str, extra: &[&str]) -> Slave {
        let scenario = write_scenario(dir, scenario);
        let child = slave_command()
            .args(["--connect", &format!("tcp/127.0.0.1:{}", master.port)])
            .args([
                "--connect",
                &format!("tcp/127.0.0.1:{}", master.observer_port),
            ])
            .args(["--session", master.name.as_str()])
            .args(["--axes", &master.axes.to_string()])
            .arg("--scenario")
            .arg(&scenario)
            .arg("--record")
            .arg(dir.join("slave.mcap"))
            .arg("--stop-on-stdin-eof")
            .args(extra)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let slave = Slave {
            child,
            dir: dir.to_owned(),
        };
        // Up when its first state arrives (its command subscriber is declared before).
        assert!(
            eventually(Duration::from_secs(5), || master.last_state().is_some()),
            "no state from the slave"
        );
        slave
    }

    /// Closes its stdin (a clean stop) and waits for it to exit.
    pub fn stop(mut self) -> Ended {
        drop(self.child.stdin.take());
        self.wait()
    }

    /// Sends SIGINT and waits for it to exit.
    pub fn interrupt(mut self) -> Ended {
        let ok = Command::new("kill")
            .args(["-INT", &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(ok.success());
        self.wait()
    }

    fn wait(&mut self) -> Ended {
        let mut status = None;
        eventually(Duration::from_secs(5), || {
            status = self.child.try_wait().unwrap();
            status.is_some()
        });
        let Some(status) = status else {
            let _ = self.child.kill();
            panic!("slave-site did not stop within 5 s");
        };
        let mut stdout = String::new();
        let mut stderr = String::new();
        self.child
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut stdout)
            .unwrap();
        self.child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut stderr)
            .unwrap();
        Ended {
            status,
            stdout,
            stderr,
        }
    }
}

impl Drop for Slave {
    fn drop(&mut self) {
        // A failed test must not leave the child running.
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
