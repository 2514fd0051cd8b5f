//! `teleop-flood`: a hostile publisher on a session's command key, for the fault scenarios.
//! Exit status: 0 done, 1 failure (no subscriber matched, Zenoh error), 2 bad flag.
//!
//! It connects to a site's Zenoh endpoint as a third peer, waits until its publisher on
//! `teleop/<session>/cmd` matches a subscriber (the slave's), then publishes for
//! `--duration-s` at `--rate-hz`, cycling through the [`payloads::Category`]s (random bytes,
//! truncated CDR, oversized payloads, non-finite forces, another session, wrong axis count,
//! forces beyond any limit, replayed old sequence numbers), and prints a JSON [`Report`] of what
//! it sent per category with the rejection each must produce. It declares no liveliness token:
//! the slave must not mistake it for a master.
//!
//! **Counting.** The publisher uses `CongestionControl::Block` by default — a deliberate
//! departure from the control streams' `Drop` (`teleop_protocol::qos`): a flood that Zenoh
//! itself thinned out could not be reconciled with the slave's counts. With `--congestion drop`
//! the difference between what was sent and what the slave's subscriber received is what Zenoh
//! dropped. After the last put the session stays open `LINGER` so queued samples leave.
//!
//! **Replays without a master.** slave-site forgets the last sequence number after a watchdog
//! time of silence (a restarted master may start again from 1), so an old sequence number is
//! only *old* while valid commands keep coming. With a master running, its commands do that.
//! Alone, `--baseline` sends a valid Disengage with zero force (sequence numbers from 2^50, far
//! above the replays' 1–100) at most [`BASELINE_EVERY`] before each payload: accepted by the
//! slave, and harmless (it disengages an idle slave). Never use it beside a real master: its
//! numbers would make the master's own commands stale.

pub mod payloads;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Parser;
use rand::rngs::StdRng;
use rand::SeedableRng;
use serde::Serialize;
use teleop_protocol::qos::{CongestionControl, Priority, QosProfile};
use teleop_protocol::{Axes, CdrMessage, CommandMode, SessionName, SlaveCommand, Topic};
use teleop_site::zenoh::Wait;
use teleop_site::{session, CommonArgs, SiteError};

use payloads::{Category, Generator, Target};

/// Longest gap between a baseline command and the payload after it (see the module docs).
pub const BASELINE_EVERY: Duration = Duration::from_millis(2);
/// How long the session stays open after the last put.
const LINGER: Duration = Duration::from_millis(300);
/// First sequence number of the baseline commands.
const BASELINE_SEQ: u64 = 1 << 50;

/// Flags of `teleop-flood`.
#[derive(Parser, Debug, Clone)]
#[command(
    name = "teleop-flood",
    version,
    about = "Floods a teleop session's command key with hostile payloads (a test tool)."
)]
pub struct Args {
    /// Endpoint of the site to connect to, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT", required = true)]
    pub connect: Vec<String>,
    /// Zenoh configuration file (json5; default: the sites' embedded one).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// The target session: the key published on, and the session valid-looking payloads name.
    #[arg(long, value_name = "NAME")]
    pub session: SessionName,
    /// The slave's number of axes.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub axes: usize,
    /// The session wrong-session payloads name.
    #[arg(long, value_name = "NAME", default_value = "intruder")]
    pub other_session: SessionName,
    /// Payloads per second.
    #[arg(long, value_name = "HZ", default_value_t = 10_000.0)]
    pub rate_hz: f64,
    /// How long to flood, s.
    #[arg(long, value_name = "S", default_value_t = 2.0)]
    pub duration_s: f64,
    /// Categories, comma-separated (default: all).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub categories: Vec<String>,
    /// Send valid zero-force Disengage commands between the payloads (see the module docs;
    /// only without a master).
    #[arg(long)]
    pub baseline: bool,
    /// Publisher congestion control: block (every sample leaves) or drop.
    #[arg(long, value_name = "block|drop", default_value = "block")]
    pub congestion: String,
    /// Length of oversized payloads, bytes.
    #[arg(long, value_name = "BYTES", default_value_t = 4096)]
    pub oversized_bytes: usize,
    /// Seed of the random payloads.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Give up if no subscriber matches within this long, s.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    pub wait_s: f64,
    /// Also write the report to this file.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
}

/// What the flood sent.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Report {
    /// Payloads put, per category.
    pub sent: BTreeMap<&'static str, u64>,
    /// The sum of `sent`.
    pub sent_total: u64,
    /// The rejections the payloads must produce at the slave, per slave-site reason.
    pub expected_rejections: BTreeMap<&'static str, u64>,
    /// Valid baseline commands put (`--baseline`).
    pub baseline_sent: u64,
    /// Puts Zenoh refused (counted in neither `sent` nor `baseline_sent`).
    pub put_errors: u64,
    /// Flood time, s.
    pub duration_s: f64,
    /// Payloads per second achieved (baseline included).
    pub rate_hz: f64,
    /// `block` or `drop`.
    pub congestion: String,
}

/// A usage error naming the flag (exit status 2).
fn usage(flag: &str, message: String) -> anyhow::Error {
    SiteError::config(flag, message).into()
}

fn categories(names: &[String]) -> Result<Vec<Category>> {
    if names.is_empty() {
        return Ok(Category::ALL.to_vec());
    }
    names
        .iter()
        .map(|n| {
            Category::parse(n).ok_or_else(|| {
                let all: Vec<_> = Category::ALL.iter().map(|c| c.name()).collect();
                usage(
                    "--categories",
                    format!("unknown `{n}` (known: {})", all.join(", ")),
                )
            })
        })
        .collect()
}

fn profile(congestion: &str) -> Result<QosProfile> {
    let congestion_control = match congestion {
        "block" => CongestionControl::Block,
        "drop" => CongestionControl::Drop,
        other => {
            return Err(usage(
                "--congestion",
                format!("`{other}`: expected block or drop"),
            ))
        }
    };
    Ok(QosProfile {
        priority: Priority::RealTime,
        congestion_control,
        express: true,
    })
}

fn check(args: &Args) -> Result<()> {
    for (flag, v) in [
        ("--rate-hz", args.rate_hz),
        ("--duration-s", args.duration_s),
        ("--wait-s", args.wait_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(usage(flag, format!("must be finite and > 0, got {v}")));
        }
    }
    if !(1..=teleop_protocol::MAX_AXES).contains(&args.axes) {
        return Err(usage("--axes", format!("{} is not 1 to 6", args.axes)));
    }
    Ok(())
}

fn baseline_command(session: SessionName, axes: usize, k: u64) -> Result<Vec<u8>> {
    Ok(SlaveCommand {
        passivity: teleop_protocol::Passivity::Observe,
        energy: teleop_protocol::PortEnergy::default(),
        session,
        seq: BASELINE_SEQ + k,
        send_time_ns: teleop_site::clock::now_ns(),
        mode: CommandMode::Disengage,
        f_sa: Axes::zeros(axes)?,
    }
    .encode())
}

/// Runs the flood; returns its report.
pub fn run(args: &Args) -> Result<Report> {
    check(args)?;
    let cats = categories(&args.categories)?;
    let profile = profile(&args.congestion)?;
    let mut common = CommonArgs::new(args.session);
    common.connect.clone_from(&args.connect);
    common.config.clone_from(&args.config);
    common.axes = args.axes;
    let zsession = session::open(&common)?;
    let key = Topic::Cmd.key(&args.session);
    let publisher = teleop_site::qos::apply(zsession.declare_publisher(key.clone()), profile)
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the publisher of {key}: {e}"))?;
    let deadline = Instant::now() + Duration::from_secs_f64(args.wait_s);
    while !publisher
        .matching_status()
        .wait()
        .map_err(|e| anyhow::anyhow!("matching status of {key}: {e}"))?
        .matching()
    {
        if Instant::now() > deadline {
            bail!("no subscriber of {key} within {} s", args.wait_s);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut gen = Generator::new(
        Target {
            session: args.session,
            axes: args.axes,
            other_session: args.other_session,
            oversized_bytes: args.oversized_bytes,
        },
        StdRng::seed_from_u64(args.seed),
    );
    let mut report = Report {
        congestion: args.congestion.clone(),
        ..Report::default()
    };
    let interval = Duration::from_secs_f64(1.0 / args.rate_hz);
    let length = Duration::from_secs_f64(args.duration_s);
    let start = Instant::now();
    let mut next = start;
    let mut last_baseline: Option<Instant> = None;
    let mut i = 0usize;
    while start.elapsed() < length {
        if args.baseline && last_baseline.is_none_or(|t| t.elapsed() >= BASELINE_EVERY) {
            let b = baseline_command(args.session, args.axes, report.baseline_sent)?;
            match publisher.put(b).wait() {
                Ok(()) => report.baseline_sent += 1,
                Err(_) => report.put_errors += 1,
            }
            last_baseline = Some(Instant::now());
        }
        let cat = cats[i % cats.len()];
        i += 1;
        let payload = gen.make(cat)?;
        match publisher.put(payload).wait() {
            Ok(()) => *report.sent.entry(cat.name()).or_default() += 1,
            Err(_) => report.put_errors += 1,
        }
        next += interval;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
    }
    report.duration_s = start.elapsed().as_secs_f64();
    std::thread::sleep(LINGER);
    drop(publisher);
    let _ = zsession.close().wait(); // the report is complete; a failed close changes nothing
    report.sent_total = report.sent.values().sum();
    for c in &cats {
        let n = report.sent.get(c.name()).copied().unwrap_or(0);
        *report.expected_rejections.entry(c.rejection()).or_default() += n;
    }
    report.rate_hz = (report.sent_total + report.baseline_sent) as f64 / report.duration_s;
    Ok(report)
}

/// `teleop-flood`: runs and prints the report as JSON on stdout.
pub fn main(args: &Args) -> Result<()> {
    let report = run(args)?;
    let json = serde_json::to_string_pretty(&report)?;
    if let Some(path) = &args.report {
        std::fs::write(path, &json).with_context(|| format!("writing {}", path.display()))?;
    }
    println!("{json}");
    Ok(())
}
