//! The common flags of both sites, flattened into each binary's clap command line
//! (STYLE.md "One place for the wire": one set of session arguments for every program).
//!
//! Values are checked as they are parsed, so a bad value is a clap error that names the flag
//! (exit status 2); [`CommonArgs::validate`] repeats the checks for arguments built in code
//! (the demo builds the slave's).

use std::path::PathBuf;

use clap::Args;
use teleop_protocol::{SessionName, MAX_AXES};

use crate::error::{Result, SiteError};

/// Longest control period accepted, in seconds.
pub const MAX_TS_S: f64 = 1.0;
/// Shortest control period accepted, in seconds (10 kHz).
pub const MIN_TS_S: f64 = 1e-4;

/// Flags shared by `master-site` and `slave-site`.
#[derive(Args, Clone, Debug, PartialEq)]
pub struct CommonArgs {
    /// Zenoh configuration file (json5). Default: the embedded deploy/peer-loopback.json5
    /// (peer mode, multicast scouting off, no endpoint beyond --listen/--connect).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// Endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable; replaces the config's list).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,

    /// Endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable; replaces the config's list).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,

    /// Turn multicast scouting off even if the config file enables it (the embedded default
    /// already has it off).
    #[arg(long)]
    pub no_multicast_scouting: bool,

    /// Session name: the second chunk of every key expression (1-64 of [A-Za-z0-9_-]).
    #[arg(long, value_name = "NAME", default_value = "default")]
    pub session: SessionName,

    /// Number of axes, 1 to 6.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = parse_axes)]
    pub axes: usize,

    /// Control period in seconds (1e-4 to 1).
    #[arg(long = "ts", value_name = "SECS", default_value_t = 0.001, value_parser = parse_ts,
          allow_negative_numbers = true)]
    pub ts_s: f64,

    /// Record every message sent and received, and events, to this MCAP file.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,

    /// SCHED_FIFO priority of the control loop's thread (1-98; 0: normal scheduling). Needs
    /// root, CAP_SYS_NICE or an RLIMIT_RTPRIO at least this; without it the site warns and
    /// runs at normal priority (timing then suffers under load).
    #[arg(long, value_name = "P", default_value_t = crate::realtime::DEFAULT_PRIORITY,
          value_parser = parse_rt_priority, allow_negative_numbers = true)]
    pub rt_priority: u8,

    /// While the loop runs, idle CPUs must wake within this many µs: a PM QoS request on
    /// /dev/cpu_dma_latency, as cyclictest makes. 0 keeps idle CPUs polling instead of halting,
    /// which saves a loop woken on an idle CPU the time a halted CPU takes to resume
    /// (milliseconds for a VM's vCPU), at the cost of CPUs that never rest: use it on a
    /// dedicated host. Default `off` (ask nothing): on a VM with a CPU quota polling gets the
    /// vCPUs throttled, which costs more than it saves. Needs root; without it the site warns
    /// and runs on.
    #[arg(
        long,
        value_name = "US|off",
        default_value = "off",
        allow_negative_numbers = true
    )]
    pub cpu_latency_us: CpuLatencyBound,

    /// Playout (de-jitter) buffer for the samples this site receives: each is handed to the
    /// loop MS after the least delay seen (send times on the peer's clock, arrivals on ours;
    /// the clocks need not agree), so a jittery link looks like a fixed delay, which is what
    /// the controller is designed for. Set it to the link's peak-to-peak jitter plus a period,
    /// on both sites, and design for the least delay plus MS; it adds up to MS each way.
    /// `off` (default): the newest sample each tick, the least delay, for links without
    /// jitter. See the README, "Jittery links".
    #[arg(
        long,
        value_name = "MS|off",
        default_value = "off",
        allow_negative_numbers = true
    )]
    pub playout_ms: PlayoutMargin,

    /// Also publish this site's topics to ROS 2, in DOMAIN (`--ros2` alone: domain 0), the way
    /// rmw_zenoh does: /teleop/<session>/{cmd,state,master,events} with the teleop_msgs types
    /// (deploy/ros2/teleop_msgs), sample attachments and liveliness tokens, so that ROS 2 tools
    /// on rmw_zenoh connected to this site's Zenoh network see them. Off the loop's thread;
    /// needs a --session of letters, digits and '_' (ROS names allow no '-'). README, "ROS 2".
    #[arg(long, value_name = "DOMAIN", num_args = 0..=1, default_missing_value = "0")]
    pub ros2: Option<u32>,
}

/// `--playout-ms`: a margin in ms, or no playout buffer (`off`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlayoutMargin(pub Option<f64>);

impl std::str::FromStr for PlayoutMargin {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        crate::playout::parse_margin_ms(s).map(PlayoutMargin)
    }
}

impl std::fmt::Display for PlayoutMargin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        value_or_off(f, self.0)
    }
}

/// How an optional flag value is written back (and parsed again): the value, or `off`.
fn value_or_off(
    f: &mut std::fmt::Formatter<'_>,
    v: Option<impl std::fmt::Display>,
) -> std::fmt::Result {
    match v {
        Some(v) => write!(f, "{v}"),
        None => f.write_str("off"),
    }
}

impl PlayoutMargin {
    /// The margin in ns, when the buffer is on.
    pub fn margin_ns(self) -> Option<u64> {
        self.0.map(|ms| (ms * 1e6).round() as u64)
    }
}

/// `--cpu-latency-us`: a bound in µs, or none (`off`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CpuLatencyBound(pub Option<u32>);

impl std::str::FromStr for CpuLatencyBound {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        parse_cpu_latency(s)
    }
}

impl std::fmt::Display for CpuLatencyBound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        value_or_off(f, self.0)
    }
}

impl CommonArgs {
    /// Defaults for `session`, as the command line would give them with no flag.
    pub fn new(session: SessionName) -> Self {
        Self {
            config: None,
            connect: Vec::new(),
            listen: Vec::new(),
            no_multicast_scouting: false,
            session,
            axes: 1,
            ts_s: 0.001,
            record: None,
            rt_priority: crate::realtime::DEFAULT_PRIORITY,
            cpu_latency_us: CpuLatencyBound(None),
            playout_ms: PlayoutMargin(None),
            ros2: None,
        }
    }

    /// What the loop asks of the operating system (`--rt-priority`, `--cpu-latency-us`).
    pub fn realtime(&self) -> crate::realtime::RtConfig {
        crate::realtime::RtConfig {
            priority: self.rt_priority,
            cpu_latency_us: self.cpu_latency_us.0,
        }
    }

    /// Checks the values (for arguments built in code); errors name the flag.
    pub fn validate(&self) -> Result<()> {
        parse_axes(&self.axes.to_string()).map_err(|m| SiteError::config("--axes", m))?;
        check_ts(self.ts_s).map_err(|m| SiteError::config("--ts", m))?;
        parse_rt_priority(&self.rt_priority.to_string())
            .map_err(|m| SiteError::config("--rt-priority", m))?;
        parse_cpu_latency(&self.cpu_latency_us.to_string())
            .map_err(|m| SiteError::config("--cpu-latency-us", m))?;
        crate::playout::parse_margin_ms(&self.playout_ms.to_string())
            .map_err(|m| SiteError::config("--playout-ms", m))?;
        Ok(())
    }

    /// The control period.
    pub fn period(&self) -> std::time::Duration {
        std::time::Duration::from_secs_f64(self.ts_s)
    }
}

fn parse_axes(s: &str) -> std::result::Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number"))?;
    if (1..=MAX_AXES).contains(&n) {
        Ok(n)
    } else {
        Err(format!("{n} axes: must be 1 to {MAX_AXES}"))
    }
}

fn check_ts(ts: f64) -> std::result::Result<f64, String> {
    if ts.is_finite() && (MIN_TS_S..=MAX_TS_S).contains(&ts) {
        Ok(ts)
    } else {
        Err(format!(
            "{ts} s: the period must be finite, > 0 and within {MIN_TS_S} to {MAX_TS_S} s"
        ))
    }
}

fn parse_ts(s: &str) -> std::result::Result<f64, String> {
    let ts: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number of seconds"))?;
    check_ts(ts)
}

fn parse_cpu_latency(s: &str) -> std::result::Result<CpuLatencyBound, String> {
    let s = s.trim();
    if s.eq_ignore_ascii_case("off") {
        return Ok(CpuLatencyBound(None));
    }
    match s.parse::<u32>() {
        Ok(us) if i32::try_from(us).is_ok() => Ok(CpuLatencyBound(Some(us))),
        _ => Err(format!(
            "{s:?}: give a whole number of microseconds (0: idle CPUs poll) or `off`"
        )),
    }
}

fn parse_rt_priority(s: &str) -> std::result::Result<u8, String> {
    let max = crate::realtime::MAX_PRIORITY;
    match s.trim().parse::<u8>() {
        Ok(p) if p <= max => Ok(p),
        _ => Err(format!(
            "{s:?}: the priority must be a whole number from 0 (normal scheduling) to {max}"
        )),
    }
}
