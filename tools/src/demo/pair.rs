//! One networked run of both sites on loopback: `slave-site` as a child process (with the link
//! emulator in between for a delay), the master loop in this process. Used by the demo and by
//! the benchmarks.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result};
use teleop_site::args::{CpuLatencyBound, PlayoutMargin};
use teleop_site::device_args::DeviceArgs;
use teleop_site::live::LiveArgs;
use teleop_site::{RtConfig, Shutdown};

use super::children::{free_port, sibling_binary, Running};
use master_site::cmd::run::{execute, RunSummary};
use master_site::controller::ControllerKind;

/// What to run.
#[derive(Clone, Debug)]
pub struct PairConfig {
    /// Directory for the scenario file, recordings and the controller cache.
    pub out: PathBuf,
    /// File name stem of this run's files (`<stem>master.mcap`, …; empty for the demo).
    pub stem: String,
    /// Session name.
    pub session: String,
    /// Control period of both sites, s.
    pub ts_s: f64,
    /// Scenario time to run, s.
    pub duration_s: f64,
    /// One-way delay to emulate, ms.
    pub delay_ms: f64,
    /// Jitter to emulate on top, ms: uniform on ±J each way, order preserved (linkem's TCP).
    pub jitter_ms: f64,
    /// `--playout-ms` of both sites (None: off).
    pub playout_ms: Option<f64>,
    /// One-way delay the H∞ controller is designed for, ms.
    pub design_delay_ms: f64,
    /// The scenario (the slave reads its environment, the master its operator).
    pub scenario: teleop_synth::sim::Scenario,
    /// Control law.
    pub controller_kind: ControllerKind,
    /// Plant preset and Padé order of the H∞ design.
    pub preset: (String, usize),
    /// ± delay variation the H∞ design accounts for, ms (0: none).
    pub design_variation_ms: f64,
    /// The H∞ design's β back-off (None: the pipeline's default).
    pub design_back_off: Option<f64>,
    /// The slave's device flags (`--device …` of slave-site).
    pub slave_device: DeviceArgs,
    /// The master's device flags (`--device …` of `run`).
    pub master_device: DeviceArgs,
    /// Record both sites.
    pub record: bool,
    /// No status lines.
    pub quiet: bool,
    /// What both loops ask of the operating system (`--rt-priority`, `--cpu-latency-us`).
    pub realtime: RtConfig,
    /// The master catches up on skipped deadlines (`run --no-catch-up` when false).
    pub catch_up: bool,
    /// The master runs the machine's floor beside its loop (`run --floor-probe`).
    pub floor_probe: bool,
    /// The master's live view (`run --live`).
    pub master_live: LiveArgs,
    /// The slave's live view (`slave-site --live`).
    pub slave_live: LiveArgs,
    /// Both sites mirror the session to ROS 2 in this domain (`--ros2`).
    pub ros2: Option<u32>,
}

/// What a run gave.
#[derive(Debug)]
pub struct PairOutcome {
    /// The master's summary.
    pub master: RunSummary,
    /// The slave's JSON summary (its stdout), if it parsed.
    pub slave: Option<serde_json::Value>,
    /// The slave's exit status.
    pub slave_status: Option<i32>,
    /// Whether the slave had to be killed.
    pub slave_killed: bool,
    /// The master's recording, if recorded.
    pub master_mcap: Option<PathBuf>,
    /// The slave's recording, if recorded.
    pub slave_mcap: Option<PathBuf>,
    /// How the sites were linked.
    pub link: String,
    /// The link emulator's counters (its stdout JSON at exit), when it ran.
    pub link_stats: Option<serde_json::Value>,
}

impl PairOutcome {
    /// Writes `out/run-summaries.json`: both sites' summaries, the slave's exit, the link's
    /// counters (what the demo and each run of a comparison keep beside the recordings).
    pub fn write_summaries(&self, out: &Path) -> Result<()> {
        let summaries = serde_json::json!({
            "master": self.master,
            "slave": self.slave,
            "slave_exit_status": self.slave_status,
            "slave_killed": self.slave_killed,
            "link": self.link_stats,
        });
        let path = out.join("run-summaries.json");
        std::fs::write(&path, serde_json::to_string_pretty(&summaries)?)
            .with_context(|| format!("writing {}", path.display()))
    }
}

fn s(v: impl ToString) -> String {
    v.to_string()
}

/// Starts the link emulator, or says clearly why the link is direct.
fn start_link(
    delay_ms: f64,
    jitter_ms: f64,
    slave_port: u16,
) -> Result<(Option<Running>, u16, String)> {
    if delay_ms <= 0.0 && jitter_ms <= 0.0 {
        return Ok((None, slave_port, "direct".into()));
    }
    let what = if jitter_ms > 0.0 {
        format!("{delay_ms} ± {jitter_ms} ms each way")
    } else {
        format!("{delay_ms} ms each way")
    };
    match sibling_binary(
        "linkem",
        "cargo build --release -p teleop-tests --bin linkem",
    ) {
        Ok(bin) => {
            let port = free_port()?;
            let mut a = vec![
                s("--listen"),
                format!("tcp/127.0.0.1:{port}"),
                s("--target"),
                format!("tcp/127.0.0.1:{slave_port}"),
                s("--delay-ms"),
                s(delay_ms),
            ];
            if jitter_ms > 0.0 {
                a.extend([s("--jitter-ms"), s(jitter_ms)]);
            }
            eprintln!("demo: link emulator on port {port} → slave port {slave_port}, {what}");
            let link = format!("linkem, {what}");
            Ok((Some(Running::spawn("linkem", &bin, &a)?), port, link))
        }
        Err(e) => {
            eprintln!(
                "demo: WARNING: the delay ({what}) is NOT emulated: {e:#}. Running a direct \
                 link; the controller is still designed for it."
            );
            Ok((
                None,
                slave_port,
                "direct (delay NOT emulated: linkem missing)".into(),
            ))
        }
    }
}

fn master_argv(
    c: &PairConfig,
    port: u16,
    scenario: &std::path::Path,
    mcap: Option<&PathBuf>,
    link: &str,
) -> Vec<String> {
    let mut v = vec![
        s("master-site"),
        s("run"),
        s("--session"),
        c.session.clone(),
        s("--connect"),
        format!("tcp/127.0.0.1:{port}"),
        s("--ts"),
        s(c.ts_s),
        s("--rt-priority"),
        s(c.realtime.priority),
        s("--cpu-latency-us"),
        s(CpuLatencyBound(c.realtime.cpu_latency_us)),
        s("--scenario"),
        s(scenario.display()),
        s("--duration-s"),
        s(c.duration_s),
        s("--controller-kind"),
        s(format!("{:?}", c.controller_kind).to_lowercase()),
        s("--meta"),
        format!("link={link}"),
        s("--playout-ms"),
        s(PlayoutMargin(c.playout_ms)),
    ];
    if !c.catch_up {
        v.push(s("--no-catch-up"));
    }
    if c.floor_probe {
        v.push(s("--floor-probe"));
    }
    v.extend(c.master_device.to_argv());
    v.extend(c.master_live.to_argv());
    if let Some(d) = c.ros2 {
        v.extend([s("--ros2"), s(d)]);
    }
    if c.controller_kind == ControllerKind::Hinf {
        v.extend([
            s("--preset"),
            c.preset.0.clone(),
            s("--cache-dir"),
            s(c.out.join("cache").display()),
        ]);
        if c.design_delay_ms > 0.0 {
            v.extend([
                s("--delay-ms"),
                s(c.design_delay_ms),
                s("--pade-order"),
                s(c.preset.1),
            ]);
        }
        if c.design_variation_ms > 0.0 {
            v.extend([s("--design-variation-ms"), s(c.design_variation_ms)]);
        }
        if let Some(b) = c.design_back_off {
            v.extend([s("--design-back-off"), s(b)]);
        }
    }
    if let Some(m) = mcap {
        v.extend([s("--record"), s(m.display())]);
    }
    if c.quiet {
        v.push(s("--quiet"));
    }
    v
}

/// Runs both sites once; stops every child whatever happens.
pub fn run_pair(c: &PairConfig, shutdown: &Shutdown) -> Result<PairOutcome> {
    std::fs::create_dir_all(&c.out).with_context(|| format!("creating {}", c.out.display()))?;
    let mut slave_scenario = c.scenario.clone();
    slave_scenario.duration_s = c.duration_s.max(c.scenario.duration_s);
    let scenario_path = c.out.join(format!("{}scenario.toml", c.stem));
    std::fs::write(&scenario_path, toml::to_string(&slave_scenario)?)
        .with_context(|| format!("writing {}", scenario_path.display()))?;
    let slave_bin = sibling_binary("slave-site", "cargo build --release -p slave-site")?;
    let master_mcap = c
        .record
        .then(|| c.out.join(format!("{}master.mcap", c.stem)));
    let slave_mcap = c
        .record
        .then(|| c.out.join(format!("{}slave.mcap", c.stem)));

    let slave_port = free_port()?;
    let mut slave_args = vec![
        s("--session"),
        c.session.clone(),
        s("--listen"),
        format!("tcp/127.0.0.1:{slave_port}"),
        s("--ts"),
        s(c.ts_s),
        s("--rt-priority"),
        s(c.realtime.priority),
        s("--cpu-latency-us"),
        s(CpuLatencyBound(c.realtime.cpu_latency_us)),
        s("--playout-ms"),
        s(PlayoutMargin(c.playout_ms)),
        s("--scenario"),
        s(scenario_path.display()),
    ];
    if let Some(m) = &slave_mcap {
        slave_args.extend([s("--record"), s(m.display())]);
    }
    slave_args.extend(c.slave_device.to_argv());
    slave_args.extend(c.slave_live.to_argv());
    if let Some(d) = c.ros2 {
        slave_args.extend(["--ros2".to_owned(), d.to_string()]);
    }
    let slave = Running::spawn("slave-site", &slave_bin, &slave_args)?;
    let (link, master_port, link_note) = start_link(c.delay_ms, c.jitter_ms, slave_port)?;
    let argv = master_argv(
        c,
        master_port,
        &scenario_path,
        master_mcap.as_ref(),
        &link_note,
    );
    let outcome = <master_site::cli::Cli as clap::Parser>::try_parse_from(&argv)
        .map_err(anyhow::Error::from)
        .and_then(|cli| match cli.command {
            master_site::cli::Command::Run(a) => execute(&a, shutdown),
            _ => anyhow::bail!("internal: the master's command line did not parse as `run`"),
        });
    // Stop the children whatever the master's outcome; the link last (the slave's final
    // states still cross it).
    let slave_end = slave.stop(Duration::from_secs(5));
    let link_stats = link
        .and_then(|l| l.stop(Duration::from_secs(2)).ok())
        .and_then(|end| serde_json::from_str(end.stdout.trim()).ok());
    let master = outcome?;
    let slave_end = slave_end?;
    if slave_end.killed {
        eprintln!("demo: slave-site did not stop within 5 s of SIGINT and was killed");
    }
    Ok(PairOutcome {
        master,
        slave: serde_json::from_str(slave_end.stdout.trim()).ok(),
        slave_status: slave_end.status.code(),
        slave_killed: slave_end.killed,
        master_mcap,
        slave_mcap,
        link: link_note,
        link_stats,
    })
}
