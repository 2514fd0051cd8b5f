//! One networked run of both sites, as the demo does it but with the test in charge: slave-site
//! listens, linkem (for a delay) sits between the two sites' Zenoh endpoints, `master-site run`
//! connects and runs the scenario to its end. A hook runs while the master is running (to open
//! an outage, switch loss on, …). Returns both summaries, both recordings and the report.

use std::path::PathBuf;
use std::process::ExitStatus;
use std::time::Duration;

use super::*;

/// How the sites are linked.
#[derive(Clone, Debug)]
pub enum Link {
    /// The master connects to the slave's TCP endpoint.
    Direct,
    /// Through linkem over TCP, `delay_ms` each way, with these extra linkem flags.
    Tcp {
        /// One-way delay, ms.
        delay_ms: f64,
        /// More linkem flags (`--outage-mode reset`, …).
        flags: Vec<String>,
    },
    /// The sites' Zenoh over UDP (`udp/` endpoints) through linkem's UDP proxy, `delay_ms`
    /// each way; loss and jitter can be switched on through the control port later.
    Udp {
        /// One-way delay, ms.
        delay_ms: f64,
    },
}

impl Link {
    /// The one-way delay emulated, ms.
    pub fn delay_ms(&self) -> f64 {
        match self {
            Link::Direct => 0.0,
            Link::Tcp { delay_ms, .. } | Link::Udp { delay_ms } => *delay_ms,
        }
    }
}

/// The control law the master runs.
#[derive(Clone, Debug)]
pub enum Law {
    /// H∞ designed from a plant preset for a one-way delay (0: none) with a Padé order.
    Hinf {
        /// Preset name (`kappa1`, …).
        preset: String,
        /// One-way delay designed for, ms.
        design_delay_ms: f64,
        /// Padé order of that delay.
        pade_order: usize,
    },
    /// The position–position PD baseline.
    Pd {
        /// Stiffness, N/m.
        kp_n_per_m: f64,
        /// Damping, N·s/m.
        kd_n_s_per_m: f64,
    },
}

impl Law {
    /// The H∞ design the demo makes for a link of `delay_ms` (`master_site::scenarios`).
    pub fn demo_design(delay_ms: f64) -> Self {
        let (preset, pade_order) = master_site::scenarios::preset_for_delay(delay_ms);
        Law::Hinf {
            preset: preset.into(),
            design_delay_ms: delay_ms,
            pade_order,
        }
    }

    fn flags(&self) -> Vec<String> {
        let s = |v: &str| v.to_owned();
        match self {
            Law::Hinf {
                preset,
                design_delay_ms,
                pade_order,
            } => {
                // The Padé order always: it is part of the design cache's key.
                let mut v = vec![
                    s("--preset"),
                    preset.clone(),
                    s("--cache-dir"),
                    cache_dir().display().to_string(),
                    s("--pade-order"),
                    pade_order.to_string(),
                ];
                if *design_delay_ms > 0.0 {
                    v.extend([s("--delay-ms"), design_delay_ms.to_string()]);
                }
                v
            }
            Law::Pd {
                kp_n_per_m,
                kd_n_s_per_m,
            } => vec![
                s("--controller-kind"),
                s("pd"),
                s("--pd-kp"),
                kp_n_per_m.to_string(),
                s("--pd-kd"),
                kd_n_s_per_m.to_string(),
            ],
        }
    }

    /// The controller file the master uses (from the shared cache, designed into it first if
    /// no run has yet), for H∞.
    pub fn controller_file(&self) -> Option<teleop_protocol::ControllerFile> {
        let Law::Hinf {
            preset,
            design_delay_ms,
            pade_order,
        } = self
        else {
            return None;
        };
        let req = master_site::design_source::DesignRequest {
            preset: preset.clone(),
            ts_s: 1e-3,
            delay_s: design_delay_ms * 1e-3,
            pade_order: *pade_order,
            delay_variation_s: 0.0,
            back_off: None,
        };
        Some(master_site::design_source::cached_design(&req, Some(&cache_dir())).unwrap())
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct PairSpec {
    /// Names the directory and the session.
    pub name: String,
    /// The master's control law.
    pub law: Law,
    /// The link.
    pub link: Link,
    /// Scenario time, s.
    pub duration_s: f64,
    /// More flags for `master-site run`.
    pub master_flags: Vec<String>,
    /// More flags for `slave-site`.
    pub slave_flags: Vec<String>,
    /// The scenario: the slave site simulates its slave device and environment, the master
    /// site its master device and operator (default: the demo's free-then-wall).
    pub scenario: teleop_synth::sim::Scenario,
}

impl PairSpec {
    /// The free-then-wall scenario for `duration_s` with `law` over `link`.
    pub fn new(name: &str, law: Law, link: Link, duration_s: f64) -> Self {
        Self {
            name: name.to_owned(),
            law,
            link,
            duration_s,
            master_flags: Vec::new(),
            slave_flags: Vec::new(),
            scenario: master_site::scenarios::scenario("free-then-wall").unwrap(),
        }
    }
}

/// What the hook sees while the master runs.
#[derive(Debug)]
pub struct Live<'a> {
    /// The run's directory (recordings flushed every 500 ms).
    pub dir: &'a Path,
    /// The session name.
    pub session: &'a str,
    /// The slave's own endpoint.
    pub slave_endpoint: &'a str,
    /// The link emulator, if any.
    pub linkem: Option<&'a Linkem>,
}

impl Live<'_> {
    /// Waits until the master's recording shows `ticks` engaged ticks.
    pub fn wait_engaged(&self, ticks: usize) {
        poll(Duration::from_secs(60), "the master to engage", || {
            let m = master_data(self.dir)?;
            let n = m
                .ticks
                .iter()
                .filter(|t| t.msg.mode == teleop_protocol::MasterMode::Engaged)
                .count();
            (n >= ticks).then_some(())
        });
    }
}

/// What a run gave.
#[derive(Debug)]
pub struct PairRun {
    /// The run's directory.
    pub dir: PathBuf,
    /// The master's exit status.
    pub master_status: ExitStatus,
    /// The master's JSON summary.
    pub master: serde_json::Value,
    /// The slave's JSON summary.
    pub slave: serde_json::Value,
    /// The master's recording.
    pub m: MasterData,
    /// The slave's recording.
    pub s: SlaveData,
    /// The report of both recordings (as `master-site report` computes it).
    pub report: teleop_tools::report::Report,
    /// linkem's counters, if it ran.
    pub link_stats: Option<serde_json::Value>,
}

/// The longest stall of the sites, ms: the longer of the loops' longest periods and the
/// slave's longest gap between two states it sent, less a period; over the limit when a site
/// missed more than `NOT_RUNNING_SHARE_LIMIT` of its deadlines while not running
/// ([`procs::summaries_stall_ms`]). (linkem's own lateness is not counted: it runs SCHED_FIFO,
/// and during an outage it holds data on purpose.)
pub fn host_stall_ms(run: &PairRun) -> f64 {
    let loops = super::procs::summaries_stall_ms(Some(&run.master), Some(&run.slave));
    let slave = run
        .s
        .states
        .windows(2)
        .map(|w| (w[1].log_ns - w[0].log_ns) as f64 * 1e-6)
        .fold(0.0, f64::max);
    loops.max(slave - 1.0)
}

/// The run ended without a fault on either side: the master exited 0 with no fault, watchdog
/// trip or divergence trip in its report, and the slave never entered safe mode. `what` names
/// the run in the messages.
pub fn assert_no_faults(run: &PairRun, what: &str) {
    assert!(
        run.master_status.success(),
        "{what}: master exit {:?}",
        run.master_status
    );
    assert_eq!(run.report.master_faults, 0, "{what}: {}", run.master);
    assert_eq!(run.report.watchdog_trips, 0, "{what}");
    assert_eq!(run.report.divergence_trips, 0, "{what}");
    assert_eq!(run.slave["safe_entries"], 0, "{what}: {}", run.slave);
}

/// Runs `spec`; `during` runs once the master has started, and what it returns comes back
/// with the run it belongs to. A run in which a site stalled beyond
/// [`procs::SITE_STALL_LIMIT_MS`] (a loaded host, not the system under test) is repeated
/// ([`procs::repeat_unstalled`]: it returns the first unstalled run, else the least stalled),
/// each attempt in its own directory; the run it returns is judged as it is.
pub fn run_pair<D>(spec: &PairSpec, during: impl Fn(&Live<'_>) -> D) -> (PairRun, D) {
    super::procs::repeat_unstalled(
        &format!("{} (a site's stall, ms)", spec.name),
        super::procs::SITE_STALL_LIMIT_MS,
        |attempt| run_once(spec, attempt, &during),
        |(run, _)| host_stall_ms(run),
    )
}

fn run_once<D>(spec: &PairSpec, attempt: usize, during: &dyn Fn(&Live<'_>) -> D) -> (PairRun, D) {
    let dir = test_dir(&format!("{}-{attempt}", spec.name));
    let name = session(&spec.name);
    // The master runs `--duration-s`; the slave reads only the environment and device.
    let mut scenario = spec.scenario.clone();
    scenario.duration_s = spec.duration_s + 30.0;
    std::fs::write(
        dir.join("scenario.toml"),
        toml::to_string(&scenario).unwrap(),
    )
    .unwrap();
    let udp = matches!(spec.link, Link::Udp { .. });
    let proto = if udp { "udp" } else { "tcp" };
    let slave_port = if udp { free_udp_port() } else { free_port() };
    let slave_ep = format!("{proto}/127.0.0.1:{slave_port}");
    let slave_flags: Vec<&str> = spec.slave_flags.iter().map(String::as_str).collect();
    let mut slave = spawn_slave(&name, &[slave_ep.as_str()], &dir, "slave", &slave_flags);
    let delay = spec.link.delay_ms().to_string();
    let linkem = match &spec.link {
        Link::Direct => None,
        Link::Tcp { flags, .. } => {
            let mut f: Vec<&str> = vec!["--delay-ms", &delay];
            f.extend(flags.iter().map(String::as_str));
            let listen = format!("tcp/127.0.0.1:{}", free_port());
            Some(Linkem::start(&listen, &slave_ep, &f))
        }
        Link::Udp { .. } => {
            let listen = format!("udp/127.0.0.1:{}", free_udp_port());
            Some(Linkem::start(&listen, &slave_ep, &["--delay-ms", &delay]))
        }
    };
    let connect = linkem
        .as_ref()
        .map_or_else(|| slave_ep.clone(), |l| l.listen.clone());
    let mut flags = spec.law.flags();
    flags.extend(["--duration-s".into(), spec.duration_s.to_string()]);
    flags.extend(spec.master_flags.iter().cloned());
    let flags: Vec<&str> = flags.iter().map(String::as_str).collect();
    let mut master = spawn_master(&name, &[connect.as_str()], &dir, &flags);
    let during = during(&Live {
        dir: &dir,
        session: &name,
        slave_endpoint: &slave_ep,
        linkem: linkem.as_ref(),
    });
    let master_status = wait_exit(
        &mut master,
        Duration::from_secs_f64(spec.duration_s + 90.0),
        "master-site run",
    );
    assert!(
        interrupt(&mut slave, Duration::from_secs(5), "slave-site").success(),
        "slave-site did not stop cleanly"
    );
    let link_stats = linkem.map(Linkem::stop);
    let m = master_data(&dir).expect("the master's recording");
    let s = slave_data(&dir, "slave.mcap").expect("the slave's recording");
    let report = teleop_tools::report::compute(&m, Some(&s)).unwrap();
    let run = PairRun {
        master: json(&dir.join("master.json")),
        slave: json(&dir.join("slave.json")),
        dir,
        master_status,
        m,
        s,
        report,
        link_stats,
    };
    (run, during)
}
