//! The running emulator: shared state of both directions, the thread registry, and the
//! public handle [`Linkem`] that starts the proxy and control port and stops them.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use super::config::{LinkConfig, OutageMode};
use super::control::{self, Command};
use super::endpoint::{Endpoint, Proto};
use super::error::{LinkemError, Result};
use super::impairment::Impairment;
use super::outage::Outage;
use super::realtime::{allowed_cpus, pin_current_thread, promote_current_thread};
use super::stats::{DirectionStats, LinkSnapshot};
use super::{tcp, udp};

/// Which way traffic flows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dir {
    /// Client → target.
    AToB,
    /// Target → client.
    BToA,
}

impl Dir {
    /// The config key of the direction.
    pub fn name(self) -> &'static str {
        match self {
            Self::AToB => "a_to_b",
            Self::BToA => "b_to_a",
        }
    }

    /// The other way.
    pub fn other(self) -> Self {
        match self {
            Self::AToB => Self::BToA,
            Self::BToA => Self::AToB,
        }
    }
}

/// One direction's live parameters and counters.
#[derive(Debug)]
pub(crate) struct Direction {
    pub impairment: Mutex<Impairment>,
    pub stats: DirectionStats,
}

impl Direction {
    pub fn impairment(&self) -> Result<MutexGuard<'_, Impairment>> {
        self.impairment
            .lock()
            .map_err(|_| LinkemError::Poisoned("direction parameters"))
    }
}

/// State shared by every thread of one emulator.
#[derive(Debug)]
pub(crate) struct Shared {
    pub proto: Proto,
    pub outage_mode: OutageMode,
    pub queue_bytes: usize,
    /// The primary releasers' spin margin before each deadline.
    pub spin: Duration,
    rt_priority: u8,
    realtime: AtomicBool,
    cpus: Vec<usize>,
    pub a_to_b: Direction,
    pub b_to_a: Direction,
    pub outage: Outage,
    pub sessions: AtomicU64,
    stop: AtomicBool,
    threads: Mutex<Vec<JoinHandle<()>>>,
}

impl Shared {
    fn new(config: &LinkConfig, started: Instant) -> Self {
        let seed = config.seed.unwrap_or_else(clock_seed);
        let realtime = realtime_granted(config.rt_priority);
        if config.rt_priority > 0 && !realtime {
            eprintln!(
                "linkem: SCHED_FIFO priority {} not granted (needs CAP_SYS_NICE); timing \
                 threads run at normal priority",
                config.rt_priority
            );
        }
        Self {
            proto: config.listen.proto,
            outage_mode: config.outage_mode,
            queue_bytes: config.queue_bytes,
            spin: config.spin,
            rt_priority: config.rt_priority,
            realtime: AtomicBool::new(realtime),
            cpus: allowed_cpus(),
            a_to_b: Direction {
                impairment: Mutex::new(Impairment::new(config.a_to_b.clone(), seed)),
                stats: DirectionStats::default(),
            },
            b_to_a: Direction {
                // A different stream for the other direction, still fixed by the one seed.
                impairment: Mutex::new(Impairment::new(
                    config.b_to_a.clone(),
                    seed ^ 0x9E37_79B9_7F4A_7C15,
                )),
                stats: DirectionStats::default(),
            },
            outage: Outage::new(started, &config.outages),
            sessions: AtomicU64::new(0),
            stop: AtomicBool::new(false),
            threads: Mutex::new(Vec::new()),
        }
    }

    /// The direction's state.
    pub fn direction(&self, dir: Dir) -> &Direction {
        match dir {
            Dir::AToB => &self.a_to_b,
            Dir::BToA => &self.b_to_a,
        }
    }

    /// Whether the emulator is stopping.
    pub fn stopped(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// The counters now.
    pub fn snapshot(&self) -> LinkSnapshot {
        LinkSnapshot {
            uptime_s: self.outage.started().elapsed().as_secs_f64(),
            outage: self.outage.is_down(Instant::now()),
            realtime: self.realtime.load(Ordering::Relaxed),
            sessions: self.sessions.load(Ordering::Relaxed),
            a_to_b: self.a_to_b.stats.snapshot(),
            b_to_a: self.b_to_a.stats.snapshot(),
        }
    }

    /// The CPUs the emulator may run on.
    pub fn cpus(&self) -> &[usize] {
        &self.cpus
    }

    /// Pins the calling thread to `cpu`; a refusal only costs the releaser pair its spread
    /// over CPUs, so it is ignored.
    pub fn pin(&self, cpu: usize) {
        let _ = pin_current_thread(cpu); // see the doc above
    }

    /// Moves the calling (timing-critical) thread to real-time priority if configured and
    /// granted; a refusal is reported on stderr once and the emulator goes on at normal
    /// priority. Either way its timer slack becomes 1 ns: a SCHED_FIFO thread has none, an
    /// ordinary one 50 µs by default — the whole default spin margin (`spin_us`), which a
    /// release would otherwise oversleep into when the emulator runs without the privilege.
    pub fn promote(&self) {
        // Only lost precision if refused (an unknown kernel): nothing to report.
        let _ = nix::sys::prctl::set_timerslack(1);
        if !self.realtime.load(Ordering::Relaxed) {
            return;
        }
        if let Err(e) = promote_current_thread(self.rt_priority) {
            if self.realtime.swap(false, Ordering::Relaxed) {
                eprintln!(
                    "linkem: real-time priority not granted ({e}); timing at normal priority"
                );
            }
        }
    }

    /// Spawns a named worker; its error, if any, is reported on stderr (a worker has no caller
    /// to return to) and ends only that worker.
    pub fn spawn<F>(self: &Arc<Self>, name: String, work: F) -> Result<()>
    where
        F: FnOnce() -> Result<()> + Send + 'static,
    {
        let label = name.clone();
        let handle = thread::Builder::new()
            .name(name)
            .spawn(move || {
                if let Err(e) = work() {
                    eprintln!("linkem: {label}: {e}");
                }
            })
            .map_err(|e| LinkemError::io("spawn thread", e))?;
        let mut threads = self
            .threads
            .lock()
            .map_err(|_| LinkemError::Poisoned("thread registry"))?;
        threads.retain(|h| !h.is_finished());
        threads.push(handle);
        Ok(())
    }

    /// Stops every worker and waits for them (workers spawned while stopping included).
    fn stop_and_join(&self) {
        self.stop.store(true, Ordering::SeqCst);
        loop {
            let batch = match self.threads.lock() {
                Ok(mut threads) => std::mem::take(&mut *threads),
                Err(_) => return,
            };
            if batch.is_empty() {
                return;
            }
            for handle in batch {
                // A worker that panicked has already printed its message.
                let _ = handle.join();
            }
        }
    }
}

/// Whether a thread of this process can be given SCHED_FIFO `priority` (tried on a throw-away
/// thread, so that the answer is known before any timing thread starts).
fn realtime_granted(priority: u8) -> bool {
    priority > 0
        && thread::Builder::new()
            .name("linkem rt check".into())
            .spawn(move || promote_current_thread(priority).is_ok())
            .ok()
            .and_then(|h| h.join().ok())
            .unwrap_or(false)
}

fn clock_seed() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0x5EED)
}

/// A running link emulator. Dropping it stops it.
#[derive(Debug)]
pub struct Linkem {
    shared: Arc<Shared>,
    listen: Endpoint,
    control: Option<SocketAddr>,
}

impl Linkem {
    /// Binds the listen socket (and control port), starts forwarding, and returns at once.
    /// Port 0 in `listen` or `control` picks a free port: see [`Linkem::listen`].
    pub fn start(config: &LinkConfig) -> Result<Self> {
        let started = Instant::now();
        let shared = Arc::new(Shared::new(config, started));
        let listen_addr = match config.listen.proto {
            Proto::Udp => udp::start(&shared, config.listen.addr, config.target.addr),
            Proto::Tcp => tcp::start(&shared, config.listen.addr, config.target.addr),
        };
        let mut link = Self {
            shared,
            listen: config.listen,
            control: None,
        };
        // From here on `link` is dropped on error, which stops what was started.
        link.listen.addr = listen_addr?;
        if let Some(addr) = config.control {
            link.control = Some(control::start(&link.shared, addr)?);
        }
        Ok(link)
    }

    /// The bound listen endpoint (with the real port when 0 was asked).
    pub fn listen(&self) -> Endpoint {
        self.listen
    }

    /// The bound control address, if a control port was configured.
    pub fn control_addr(&self) -> Option<SocketAddr> {
        self.control
    }

    /// When the emulator started: the origin of the scheduled outage windows.
    pub fn started(&self) -> Instant {
        self.shared.outage.started()
    }

    /// The counters now.
    pub fn stats(&self) -> LinkSnapshot {
        self.shared.snapshot()
    }

    /// Runs one control command, as the control port would, and returns its JSON answer.
    pub fn command(&self, command: &Command) -> Result<serde_json::Value> {
        control::apply(&self.shared, command)
    }

    /// Stops forwarding, waits for every thread, and returns the final counters.
    pub fn shutdown(self) -> LinkSnapshot {
        self.shared.stop_and_join();
        self.shared.snapshot()
    }
}

impl Drop for Linkem {
    fn drop(&mut self) {
        self.shared.stop_and_join();
    }
}
