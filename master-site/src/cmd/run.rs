//! `master-site run`: the master site of a session.
//!
//! Loads the scenario (operator, master device; default the built-in free-then-wall) and the
//! controller (a file, or a design from a preset), opens the Zenoh session, starts recording,
//! runs [`MasterLoop`] until the scenario's end or Ctrl-C, finishes the recording and prints a
//! JSON summary on stdout.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;
use std::sync::Arc;
use teleop_protocol::controller_file::ControllerFile;
use teleop_protocol::recorder::{
    Recorder, RecorderConfig, RecorderHandle, RecorderStats, RecordingMetadata,
};

use teleop_protocol::{SiteName, Topic};
use teleop_site::cpu_latency::CpuLatency;
use teleop_site::device_args::{DeviceArgs, DeviceSetup};
use teleop_site::device_udp::DeviceChoice;
use teleop_site::events::{EventLogger, EventSink};
use teleop_site::live::{LiveArgs, LiveCounts, LiveServer};
use teleop_site::live_plot::LivePlot;
use teleop_site::qos::TopicPublisher;
use teleop_site::ros2_mirror::{Ros2Counts, Ros2Mirror};
use teleop_site::{session, CommonArgs, RtGuard, Scheduling, Shutdown, SiteError};
use teleop_synth::sim::Scenario;

use crate::controller::{self, ControllerBank, ControllerInfo, ControllerKind, PdGains};
use crate::design_source::{self, DesignRequest};
use crate::device::{MasterDevice, SimMaster};
use crate::device_udp::UdpMaster;
use crate::divergence::{Diverged, DivergenceConfig};
use crate::io::MasterIo;
use crate::master_loop::{LoopConfig, LoopSummary, MasterLoop};
use crate::replay_setup::{self as replay, ReplaySetup};
use crate::safety::SafetyConfig;
use crate::status::{Status, StatusPrinter};
use crate::tick::CoreConfig;

/// Flags of `master-site run`.
#[derive(Args, Clone, Debug)]
pub struct RunArgs {
    /// Session, endpoints, axes, period and recording.
    #[command(flatten)]
    pub common: CommonArgs,

    /// Controller file (TOML, as written by teleop-synth).
    #[arg(long, value_name = "FILE", conflicts_with = "preset")]
    pub controller: Option<PathBuf>,

    /// Design the controller at start-up from this plant preset (kappa1 … kappa5, soft1,
    /// paper1 … paper5).
    #[arg(long, value_name = "NAME")]
    pub preset: Option<String>,

    /// One-way network delay the preset design accounts for, ms (0: none).
    #[arg(long, value_name = "D", default_value_t = 0.0, requires = "preset")]
    pub delay_ms: f64,

    /// Padé order of that delay in the design.
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub pade_order: usize,

    /// Design the preset for a delay that moves within ±R ms of `--delay-ms` (any rate, jumps
    /// included; 0: a fixed delay): the variation is an uncertainty of the plant and the
    /// design's small-gain test is printed. Costs β (README, "A design margin for delay
    /// variation").
    #[arg(long, value_name = "R", default_value_t = 0.0, requires = "preset")]
    pub design_variation_ms: f64,

    /// Fraction of the optimal β the preset's design gives up, 0 ≤ F < 1 (default: the
    /// pipeline's 0.02). A controller further from the feasibility edge holds the exact delay
    /// where the edge's does not: soft1 designed for 30 ms needs 0.5 (README, "Soft devices").
    #[arg(long, value_name = "F", requires = "preset")]
    pub design_back_off: Option<f64>,

    /// Keep preset designs in this directory, keyed by content (default: design every time).
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,

    /// Control law: the H∞ controller, or a baseline on the same runtime (the ideal law of
    /// eq. 5, position-position PD, or that PD with time-domain passivity).
    #[arg(long, value_enum, default_value_t = ControllerKind::Hinf)]
    pub controller_kind: ControllerKind,

    /// Scenario TOML (operator and master device; see teleop_synth::sim::scenario). Default:
    /// the demo's free motion then stiff wall (the master uses only the operator and device).
    /// With `--device udp` the operator is the real hand: the scenario then only feeds the
    /// baselines' device model and its force_limit_n.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,

    /// The master device and its link (a haptic device's driver as a separate process; its
    /// `enable` bit is the operator's deadman: the loop engages only while it is pressed).
    #[command(flatten)]
    pub device: DeviceArgs,

    /// The live view (Foxglove WebSocket).
    #[command(flatten)]
    pub live: LiveArgs,

    /// A slave state older than this is stale: force feedback fades out, ms.
    #[arg(long, value_name = "MS", default_value_t = 50.0)]
    pub stale_ms: f64,

    /// Force feedback fades to zero over this long, ms.
    #[arg(long, value_name = "MS", default_value_t = 100.0)]
    pub fade_ms: f64,

    /// Fresh states needed before (re-)engaging, ms.
    #[arg(long, value_name = "MS", default_value_t = 20.0)]
    pub rearm_ms: f64,

    /// After engaging, the slave must report Engaged within this long, ms (the engage crosses
    /// the link and its state comes back: a round trip; 500 ms covers one-way delays up to
    /// about 200 ms).
    #[arg(long, value_name = "MS", default_value_t = 500.0)]
    pub engage_timeout_ms: f64,

    /// Divergence: |x_m| or |n_p·x_s| beyond this while engaged means the loop diverged:
    /// fade out, disengage, stop, exit status 3 (default: a desktop device's whole travel), m.
    #[arg(long, value_name = "M", default_value_t = DivergenceConfig::default().workspace_m)]
    pub divergence_workspace_m: f64,

    /// Divergence: a controller output beyond the force limit for more than half of a window
    /// of this length (exponential average) means the loop diverged, ms ("inf": never).
    #[arg(long, value_name = "MS",
          default_value_t = DivergenceConfig::default().saturation_window_s * 1e3)]
    pub divergence_saturation_ms: f64,

    /// Magnitude limit of both actuator forces, N (the scenario's force_limit_n if lower).
    #[arg(long, value_name = "N", default_value_t = 50.0)]
    pub force_limit_n: f64,

    /// Rate limit of both actuator forces, N/s.
    #[arg(long, value_name = "N_PER_S", default_value_t = 20_000.0)]
    pub rate_limit_n_per_s: f64,

    /// Scenario time to run after the first engage, s ("inf": until Ctrl-C). Default: the
    /// scenario's duration_s; with `--device udp`, until Ctrl-C (wall time counts then).
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,

    /// Give up if the slave has not become engageable within this long, s (waiting for the
    /// operator to press a device's enable, `--device udp`, never gives up).
    #[arg(long, value_name = "S", default_value_t = 15.0)]
    pub engage_wait_s: f64,

    /// PD baseline: stiffness on the slave-side position error, N/m.
    #[arg(long, value_name = "N_PER_M", default_value_t = PdGains::default().kp_n_per_m)]
    pub pd_kp: f64,

    /// PD baseline: damping, N·s/m.
    #[arg(long, value_name = "N_S_PER_M", default_value_t = PdGains::default().kd_n_s_per_m)]
    pub pd_kd: f64,

    /// No catch-up: after the host held the loop for k periods, step the controller once, not
    /// k + 1 times (its discrete time then falls behind wall time by k periods). For
    /// comparisons; catch-up is on by default (see `master_loop`, "Catch-up").
    #[arg(long)]
    pub no_catch_up: bool,

    /// Run an idle loop beside the loop at its period and real-time setup, the machine's floor
    /// (`teleop_site::floor`): its misses and period error go to the summary and the recording,
    /// and `report.json` states the loop's against them.
    #[arg(long)]
    pub floor_probe: bool,

    /// No status line once a second on stderr.
    #[arg(long)]
    pub quiet: bool,

    /// Extra KEY=VALUE for the recording's metadata (repeatable; the demo notes the link).
    #[arg(long, value_name = "KEY=VALUE", hide = true)]
    pub meta: Vec<String>,

    /// Also write the JSON summary to this file.
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
}

/// The JSON summary printed at exit.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// `master`.
    pub site: String,
    /// Session name.
    pub session: String,
    /// The controller.
    pub controller: ControllerInfo,
    /// The loop's counts.
    #[serde(flatten)]
    pub run: LoopSummary,
    /// Records written and dropped by the recorder (`None` without `--record`).
    pub recorder: Option<RecorderCounts>,
    /// How the loop thread was scheduled (`--rt-priority`).
    pub scheduling: Scheduling,
    /// The CPU latency request held while the loop ran (`--cpu-latency-us`).
    pub cpu_latency: CpuLatency,
    /// The live view's counts (`None` without `--live`).
    pub live: Option<LiveCounts>,
    /// The ROS 2 mirror's counts (`None` without `--ros2`).
    pub ros2: Option<Ros2Counts>,
}

/// Recorder counts, for the summary.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct RecorderCounts {
    /// Records written.
    pub written: u64,
    /// Records dropped (queue full).
    pub dropped: u64,
}

impl From<RecorderStats> for RecorderCounts {
    fn from(s: RecorderStats) -> Self {
        Self {
            written: s.written,
            dropped: s.dropped,
        }
    }
}

fn config_err(field: &str, message: impl Into<String>) -> anyhow::Error {
    SiteError::config(field, message).into()
}

/// A threshold that may be switched off with "inf".
fn positive_or_inf(field: &str, v: f64) -> Result<f64> {
    if v == f64::INFINITY {
        Ok(v)
    } else {
        positive(field, v)
    }
}

fn positive(field: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(config_err(
            field,
            format!("must be finite and > 0, got {v}"),
        ))
    }
}

/// Reads and validates the scenario; errors are usage errors naming the field.
pub fn load_scenario(path: Option<&PathBuf>) -> Result<Scenario> {
    let Some(path) = path else {
        return crate::scenarios::scenario("free-then-wall");
    };
    let flag = format!("--scenario {}", path.display());
    let text = std::fs::read_to_string(path).map_err(|e| config_err(&flag, e.to_string()))?;
    Scenario::from_toml_str(&text).map_err(|e| config_err(&flag, e.to_string()))
}

fn controller_file(args: &RunArgs) -> Result<Option<ControllerFile>> {
    if let Some(path) = &args.controller {
        return design_source::load(path).map(Some);
    }
    let Some(preset) = &args.preset else {
        return Ok(None);
    };
    if !(args.delay_ms.is_finite() && args.delay_ms >= 0.0) {
        return Err(config_err(
            "--delay-ms",
            format!("must be ≥ 0, got {}", args.delay_ms),
        ));
    }
    if args.delay_ms > 0.0 && args.pade_order == 0 {
        return Err(config_err("--pade-order", "a delay needs a Padé order ≥ 1"));
    }
    if !(args.design_variation_ms.is_finite() && args.design_variation_ms >= 0.0) {
        return Err(config_err(
            "--design-variation-ms",
            format!("must be ≥ 0, got {}", args.design_variation_ms),
        ));
    }
    if let Some(b) = args.design_back_off {
        if !(b.is_finite() && (0.0..1.0).contains(&b)) {
            return Err(config_err(
                "--design-back-off",
                format!("must be a fraction 0 ≤ F < 1, got {b}"),
            ));
        }
    }
    let req = DesignRequest {
        preset: preset.clone(),
        ts_s: args.common.ts_s,
        delay_s: args.delay_ms * 1e-3,
        pade_order: args.pade_order,
        delay_variation_s: args.design_variation_ms * 1e-3,
        back_off: args.design_back_off,
    };
    design_source::cached_design(&req, args.cache_dir.as_deref()).map(Some)
}

fn host_name() -> String {
    std::fs::read_to_string("/etc/hostname")
        .map(|s| s.trim().to_owned())
        .ok()
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown".into())
}

fn metadata(args: &RunArgs, info: &ControllerInfo, scenario: &Scenario) -> RecordingMetadata {
    let mut extra = BTreeMap::new();
    extra.insert("site".into(), MasterIo::SITE.into());
    extra.insert("n_p".into(), info.n_p.to_string());
    extra.insert("n_f".into(), info.n_f.to_string());
    extra.insert("controller".into(), info.name.clone());
    extra.insert(
        "controller_kind".into(),
        format!("{:?}", info.kind).to_lowercase(),
    );
    extra.insert("ts_s".into(), args.common.ts_s.to_string());
    extra.insert("axes".into(), args.common.axes.to_string());
    extra.insert("device".into(), args.device.device.to_string());
    extra.insert(
        "scenario".into(),
        toml::to_string(scenario).unwrap_or_default(),
    );
    for kv in &args.meta {
        let (k, v) = kv.split_once('=').unwrap_or((kv.as_str(), ""));
        extra.insert(k.to_owned(), v.to_owned());
    }
    RecordingMetadata {
        controller_hash: info.content_hash.clone(),
        configuration: std::env::args().collect::<Vec<_>>().join(" "),
        host: host_name(),
        versions: concat!("master-site ", env!("CARGO_PKG_VERSION")).into(),
        extra,
    }
}

/// What `master-site replay` needs of this run beyond the scenario: its setup, its controller
/// file, its device TOML (see [`crate::replay_setup`]; the replay is `teleop-tools`').
struct Replay<'a> {
    setup: ReplaySetup,
    file: Option<&'a ControllerFile>,
}

impl Replay<'_> {
    fn add_to(&self, extra: &mut BTreeMap<String, String>, args: &RunArgs) -> Result<()> {
        extra.insert(replay::SETUP_KEY.into(), self.setup.to_toml()?);
        if let Some(file) = self.file {
            let text = file
                .to_toml_string()
                .context("the controller file's TOML")?;
            extra.insert(replay::CONTROLLER_FILE_KEY.into(), text);
        }
        if let Some(path) = &args.device.device_config {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("--device-config {}", path.display()))?;
            extra.insert(replay::DEVICE_CONFIG_KEY.into(), text);
        }
        Ok(())
    }
}

/// A validated loop configuration from the flags.
fn loop_config(args: &RunArgs, scenario: &Scenario, device: DeviceChoice) -> Result<LoopConfig> {
    let ms = |field: &str, v: f64| positive(field, v).map(|v| (v * 1e6) as u64);
    let ts_s = args.common.ts_s;
    let stale_ns = ms("--stale-ms", args.stale_ms)?;
    let fade_ns = ms("--fade-ms", args.fade_ms)?;
    let rearm_ns = ms("--rearm-ms", args.rearm_ms)?;
    let engage_timeout_ns = ms("--engage-timeout-ms", args.engage_timeout_ms)?;
    let divergence = DivergenceConfig {
        workspace_m: positive_or_inf("--divergence-workspace-m", args.divergence_workspace_m)?,
        saturation_window_s: positive_or_inf(
            "--divergence-saturation-ms",
            args.divergence_saturation_ms,
        )? * 1e-3,
    };
    let mut force_limit_n = positive("--force-limit-n", args.force_limit_n)?;
    if let Some(l) = scenario.force_limit_n {
        force_limit_n = force_limit_n.min(l);
    }
    let playout_margin_ns = args.common.playout_ms.margin_ns();
    if playout_margin_ns.is_some_and(|m| m + (ts_s * 1e9) as u64 >= stale_ns) {
        return Err(config_err(
            "--playout-ms",
            format!(
                "{} ms leaves no room below --stale-ms ({} ms) less a period: every slave \
                 state would be stale when released",
                args.common.playout_ms, args.stale_ms
            ),
        ));
    }
    let duration_s = match args.duration_s {
        None if device != DeviceChoice::Sim => None,
        None => Some(scenario.duration_s),
        Some(d) if d == f64::INFINITY => None,
        Some(d) => Some(positive("--duration-s", d)?),
    };
    Ok(LoopConfig {
        session: args.common.session,
        core: CoreConfig {
            ts_s,
            safety: SafetyConfig {
                stale_ns,
                fade_ns,
                rearm_ticks: (rearm_ns as f64 / (ts_s * 1e9)).ceil() as u32,
                engage_timeout_ns,
            },
            force_limit_n,
            rate_limit_n_per_s: positive("--rate-limit-n-per-s", args.rate_limit_n_per_s)?,
            divergence,
            catch_up: !args.no_catch_up,
        },
        duration_s,
        engage_wait: Duration::from_secs_f64(positive("--engage-wait-s", args.engage_wait_s)?),
        stop_ticks: 20,
        playout_margin_ns,
        floor_probe: args.floor_probe.then(|| args.common.realtime()),
    })
}

fn pd_gains(args: &RunArgs) -> Result<PdGains> {
    Ok(PdGains {
        kp_n_per_m: positive("--pd-kp", args.pd_kp)?,
        kd_n_s_per_m: args.pd_kd.max(0.0),
        ..PdGains::default()
    })
}

fn controller_bank(
    args: &RunArgs,
    file: Option<&ControllerFile>,
    scenario: &Scenario,
    pd: PdGains,
) -> Result<ControllerBank> {
    let (bank, note) = controller::build(
        args.controller_kind,
        file,
        scenario,
        args.common.axes,
        args.common.ts_s,
        pd,
    )
    .map_err(|e| config_err("--controller", format!("{e:#}")))?;
    if let Some(n) = note {
        eprintln!("master: {n}");
    }
    Ok(bank)
}

fn open_recorder(
    args: &RunArgs,
    info: &ControllerInfo,
    scenario: &Scenario,
    replay: &Replay<'_>,
) -> Result<Option<Recorder>> {
    let Some(path) = &args.common.record else {
        return Ok(None);
    };
    let mut meta = metadata(args, info, scenario);
    replay.add_to(&mut meta.extra, args)?;
    // The plot channel the live view serves, recorded too (the layout opens the file).
    let plots = LivePlot::master(args.live.plot_rate_hz()?, info.n_p, info.n_f);
    let config = RecorderConfig::default();
    Recorder::create_with_plots(path, &args.common.session, &meta, config, Box::new(plots))
        .map(Some)
        .with_context(|| format!("--record {}", path.display()))
}

/// The master device `setup` names: the scenario's simulated device and operator, or a device
/// process on the UDP link.
fn master_device(
    setup: &DeviceSetup,
    scenario: &Scenario,
    ts_s: f64,
) -> Result<Box<dyn MasterDevice>> {
    Ok(match setup.choice {
        DeviceChoice::Sim => Box::new(SimMaster::new(scenario, setup.map.axes(), ts_s)?),
        DeviceChoice::Udp(bind) => {
            let device = UdpMaster::start(bind, setup.map.clone(), setup.timeout_ns)?;
            eprintln!(
                "master: waiting for the device's readings on udp:{bind} (docs/device-link.md); \
                 the loop engages while its enable is pressed"
            );
            Box::new(device)
        }
        // Refused with the flags (`execute`); here for the match to be whole.
        DeviceChoice::Ros2 => {
            return Err(teleop_site::SiteError::config("--device", "ros2 is a slave device").into())
        }
    })
}

/// The checked device flags; `--device ros2` is the slave's.
fn master_device_setup(args: &RunArgs) -> Result<DeviceSetup> {
    if args.device.device == DeviceChoice::Ros2 {
        return Err(teleop_site::SiteError::config(
            "--device",
            "ros2 is a slave device (a ros2_control robot); the master's device is sim or \
             udp:IP:PORT",
        )
        .into());
    }
    Ok(args.device.checked(args.common.axes, args.common.ts_s)?)
}

/// What the loop runs, built from the flags exactly as `run` builds it — the offline twin
/// (`teleop_tools::twin`) takes the same, so that it runs what a run would.
#[derive(Debug)]
pub struct LoopParts {
    /// The scenario.
    pub scenario: Scenario,
    /// The device's flags, checked.
    pub device_setup: DeviceSetup,
    /// The loop's and the core's settings.
    pub config: LoopConfig,
    /// The controller file (H∞), if any.
    pub file: Option<ControllerFile>,
    /// The PD baseline's gains.
    pub pd: PdGains,
    /// The controllers, one per axis.
    pub bank: ControllerBank,
}

/// Checks the flags and builds what the loop runs (designing the controller if asked for).
pub fn loop_parts(args: &RunArgs) -> Result<LoopParts> {
    args.common.validate()?;
    let scenario = load_scenario(args.scenario.as_ref())?;
    let device_setup = master_device_setup(args)?;
    let config = loop_config(args, &scenario, device_setup.choice)?;
    let file = controller_file(args)?;
    let pd = pd_gains(args)?;
    let bank = controller_bank(args, file.as_ref(), &scenario, pd)?;
    Ok(LoopParts {
        scenario,
        device_setup,
        config,
        file,
        pd,
        bank,
    })
}

/// Runs the master site until the scenario ends or `shutdown` is requested.
pub fn execute(args: &RunArgs, shutdown: &Shutdown) -> Result<RunSummary> {
    let LoopParts {
        scenario,
        device_setup,
        config: cfg,
        file,
        pd,
        bank,
    } = loop_parts(args)?;
    let axes = args.common.axes;
    let replay = Replay {
        setup: ReplaySetup {
            core: cfg.core,
            controller_kind: args.controller_kind,
            pd,
            axes,
        },
        file: file.as_ref(),
    };
    let info = bank.info().clone();
    announce(args, &info);
    let zsession = session::open(&args.common)?;
    let recorder = open_recorder(args, &info, &scenario, &replay)?;
    let (live, mirror, handle) = start_views(args, &zsession, &info, recorder.as_ref())?;
    let events = EventSink::new(
        args.common.session,
        SiteName::new(MasterIo::SITE)?,
        handle.clone(),
    );
    let logger = EventLogger::start(
        &events,
        Some(TopicPublisher::declare(
            &zsession,
            &args.common.session,
            Topic::Events,
        )?),
    )?;
    let mut io = MasterIo::declare(
        &zsession,
        &args.common.session,
        axes,
        handle.clone(),
        events.clone(),
        cfg.core.safety.stale_ns,
    )?;
    let mut device = master_device(&device_setup, &scenario, args.common.ts_s)?;
    let status = Arc::new(Status::default());
    let printer =
        (!args.quiet).then(|| StatusPrinter::start(Arc::clone(&status), Duration::from_secs(1)));
    // Every helper thread exists by now (they must not inherit the real-time policy).
    let rt = RtGuard::enter("master-site", args.common.realtime());
    let result = MasterLoop::new(cfg, &mut io, device.as_mut(), bank, handle, events, status)
        .and_then(|l| l.run(shutdown));
    let scheduling = rt.scheduling().clone();
    let cpu_latency = rt.cpu_latency().clone();
    drop(rt);
    drop(printer);
    // Undeclare (the slave sees the token go) before finishing the file, whatever happened.
    drop(io);
    logger.finish();
    let live = live.map(LiveServer::finish);
    let ros2 = mirror.map(Ros2Mirror::finish);
    let rec_stats = recorder.map(Recorder::finish).transpose();
    // A failed close changes nothing the run produced: reported on stderr only.
    if let Err(e) = teleop_site::session::close_bounded(zsession, "master-site") {
        eprintln!("master-site: {e}");
    }
    let run = result?;
    let rec_stats = rec_stats.context("finishing the recording")?;
    Ok(RunSummary {
        site: MasterIo::SITE.into(),
        session: args.common.session.to_string(),
        controller: info,
        run,
        recorder: rec_stats.map(RecorderCounts::from),
        scheduling,
        cpu_latency,
        live,
        ros2,
    })
}

/// The live view and the ROS 2 mirror, when asked for, and the handle that feeds the
/// recorder (if any) and them.
fn start_views(
    args: &RunArgs,
    zsession: &teleop_site::zenoh::Session,
    info: &ControllerInfo,
    recorder: Option<&Recorder<std::io::BufWriter<std::fs::File>>>,
) -> Result<(
    Option<LiveServer>,
    Option<Ros2Mirror>,
    Option<RecorderHandle>,
)> {
    let live = args
        .live
        .config(args.common.session, true, info.n_p, info.n_f)?;
    let live = LiveServer::start_announced(live)?;
    let handle = LiveServer::feed_opt(live.as_ref(), recorder.map(Recorder::handle));
    let mirror = Ros2Mirror::start_opt(
        zsession,
        args.common.ros2,
        &args.common.session,
        MasterIo::SITE,
        &[Topic::Cmd, Topic::Master, Topic::Events],
    )?;
    let handle = Ros2Mirror::feed_opt(mirror.as_ref(), handle);
    Ok((live, mirror, handle))
}

fn announce(args: &RunArgs, info: &ControllerInfo) {
    eprintln!(
        "master: {} (order {}), session {}, {} axis(es), Ts = {} ms",
        info.name,
        info.order,
        args.common.session,
        args.common.axes,
        args.common.ts_s * 1e3
    );
}

/// `master-site run`. After a divergence the summary is printed as always, then the run
/// fails with [`Diverged`] (exit status 3).
pub fn main(args: &RunArgs) -> Result<()> {
    let shutdown = Shutdown::install()?;
    let summary = execute(args, &shutdown)?;
    let json = serde_json::to_string_pretty(&summary)?;
    if let Some(path) = &args.summary {
        std::fs::write(path, &json).with_context(|| format!("writing {}", path.display()))?;
    }
    crate::cli::print_stdout(&json)?;
    match summary.run.divergence {
        Some(d) => Err(Diverged(d).into()),
        None => Ok(()),
    }
}
