//! `master-site replay`: a master recording's inputs through the tick core again (see
//! [`crate::replay`]). With the recorded controller it must reproduce every recorded command
//! and actuator force bit for bit, and fails (exit 1) naming the first difference otherwise;
//! with `--controller FILE` it is a what-if run on the same inputs. Either way it writes
//! `replay.json` (the comparison), `replay.mcap` (the replayed run as a master recording, for
//! `master-site report` or Foxglove) and plots of the replayed forces against the recorded
//! ones into `--out`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Serialize;
use teleop_protocol::controller_file::ControllerFile;
use teleop_protocol::recorder::{McapRecordWriter, Record, RecorderConfig, RecordingMetadata};
use teleop_protocol::{Axes, Message, SessionName, SlaveCommand};
use teleop_site::device_map::DeviceMap;
use teleop_synth::plot::{line_plot, LinePlot, Series};
use teleop_synth::sim::Scenario;

use crate::replay::{self, Comparison, ReplaySetup, Replayed};
use crate::report::{read_recording, MasterData};
use master_site::controller;
use master_site::tick::MasterCore;

/// Flags of `master-site replay`.
#[derive(Args, Clone, Debug)]
#[command(after_help = "Examples:\n  \
    master-site replay demo-out/master.mcap\n      \
    reproduce the demo's commands bit for bit (exit 1 if any differs)\n  \
    master-site replay demo-out/master.mcap --controller other.toml --out what-if\n      \
    what other.toml would have commanded at each tick of the same run")]
pub struct ReplayArgs {
    /// The master's recording (MCAP) of `master-site run` or `demo`.
    #[arg(value_name = "FILE.mcap")]
    pub recording: PathBuf,

    /// Replay with this controller file instead of the recorded one: a what-if run on the
    /// recorded inputs (differences are then its result, not an error).
    #[arg(long, value_name = "FILE")]
    pub controller: Option<PathBuf>,

    /// Where to write replay.json, replay.mcap and the plots (default: `replay/` beside the
    /// recording).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// What `replay.json` holds.
#[derive(Debug, Serialize)]
struct ReplayReport {
    recording: String,
    /// `recorded`, or the `--controller` file.
    controller: String,
    controller_hash: String,
    what_if: bool,
    comparison: Comparison,
    truncated: Option<String>,
}

fn meta<'a>(m: &'a MasterData, key: &str) -> Result<&'a str> {
    m.metadata.get(key).map(String::as_str).with_context(|| {
        format!(
            "the recording has no `{key}` metadata: it is not a master recording, or was made \
             before `master-site replay` existed"
        )
    })
}

/// The controller file: `--controller`, else the recorded one (checked against the
/// recorded hash); none for a baseline law that ran without one.
fn controller_file(args: &ReplayArgs, m: &MasterData) -> Result<Option<ControllerFile>> {
    if let Some(path) = &args.controller {
        return master_site::design_source::load(path).map(Some);
    }
    let Some(text) = m.metadata.get(replay::CONTROLLER_FILE_KEY) else {
        return Ok(None);
    };
    let file = ControllerFile::from_toml_str(text).context("the recorded controller file")?;
    let recorded = m
        .metadata
        .get("controller_hash")
        .cloned()
        .unwrap_or_default();
    if file.content_hash != recorded {
        bail!(
            "the recorded controller file's hash {} is not the recording's controller_hash {}",
            file.content_hash,
            recorded
        );
    }
    Ok(Some(file))
}

/// The core the recording ran, with `file` as its controller; the device's own limits.
fn core(
    m: &MasterData,
    setup: &ReplaySetup,
    file: Option<&ControllerFile>,
) -> Result<(MasterCore, DeviceMap)> {
    let scenario = Scenario::from_toml_str(meta(m, "scenario")?)
        .context("the recording's scenario metadata")?;
    let (bank, note) = controller::build(
        setup.controller_kind,
        file,
        &scenario,
        setup.axes,
        setup.core.ts_s,
        setup.pd,
    )?;
    if let Some(n) = note {
        eprintln!("replay: {n}");
    }
    let device = match m.metadata.get(replay::DEVICE_CONFIG_KEY) {
        Some(text) => DeviceMap::from_toml_str(text, setup.axes)
            .map_err(|e| anyhow::anyhow!("the recorded device TOML: {e}"))?,
        None => DeviceMap::identity(setup.axes),
    };
    Ok((MasterCore::new(setup.core, bank)?, device))
}

/// `master-site replay`.
pub fn main(args: &ReplayArgs) -> Result<()> {
    let rec = read_recording(&args.recording)?;
    let m = MasterData::from_recording(&rec);
    let setup = ReplaySetup::from_toml(meta(&m, replay::SETUP_KEY)?)?;
    let file = controller_file(args, &m)?;
    let (core, device) = core(&m, &setup, file.as_ref())?;
    let replayed = replay::replay(&m, core, &device)?;
    let comparison = replay::compare(&replayed);
    let out = args.out.clone().unwrap_or_else(|| {
        args.recording
            .parent()
            .unwrap_or_else(|| Path::new("."))
            .join("replay")
    });
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let report = ReplayReport {
        recording: args.recording.display().to_string(),
        controller: args
            .controller
            .as_ref()
            .map_or_else(|| "recorded".into(), |p| p.display().to_string()),
        controller_hash: file
            .as_ref()
            .map(|f| f.content_hash.clone())
            .unwrap_or_default(),
        what_if: args.controller.is_some(),
        comparison,
        truncated: m.truncated.clone(),
    };
    let json_path = out.join("replay.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    write_mcap(&out.join("replay.mcap"), &m, &replayed, &report)?;
    let plots = write_plots(&out, &replayed)?;
    master_site::cli::print_stdout(&human(&report, &out, &plots))?;
    let c = &report.comparison;
    if !report.what_if && !c.exact() {
        bail!(
            "the replay does not reproduce the recording: {} of {} ticks and {} of {} commands \
             differ; first: {}",
            c.ticks_differing,
            c.ticks,
            c.commands_differing,
            c.commands,
            c.first_difference.as_deref().unwrap_or("?")
        );
    }
    Ok(())
}

fn human(r: &ReplayReport, out: &Path, plots: &[PathBuf]) -> String {
    let c = &r.comparison;
    let verdict = if c.exact() {
        "every tick and command reproduced bit for bit".to_owned()
    } else {
        format!(
            "{} of {} ticks and {} of {} commands differ (largest |Δf_ma| {:.3e} N, |Δf_sa| \
             {:.3e} N); first: {}",
            c.ticks_differing,
            c.ticks,
            c.commands_differing,
            c.commands,
            c.max_f_ma_diff_n,
            c.max_f_sa_diff_n,
            c.first_difference.as_deref().unwrap_or("?")
        )
    };
    let mut text = format!(
        "replay of {} with the {} controller: {} ticks, {} commands compared ({} missing from \
         the recording)\n{verdict}\nwritten: {}",
        r.recording,
        if r.what_if { "what-if" } else { "recorded" },
        c.ticks,
        c.commands,
        c.commands_missing,
        out.join("replay.json").display()
    );
    for p in std::iter::once(out.join("replay.mcap")).chain(plots.iter().cloned()) {
        text.push_str(&format!(", {}", p.display()));
    }
    if let Some(t) = &r.truncated {
        text.push_str(&format!(
            "\nthe recording ends early ({t}): replayed what it holds"
        ));
    }
    text
}

/// The replayed run as a master recording: the recorded ticks with the replayed mode and
/// `f_ma`, and the replayed commands, at the recorded log times.
fn write_mcap(path: &Path, m: &MasterData, replayed: &[Replayed], r: &ReplayReport) -> Result<()> {
    let mut meta = RecordingMetadata::from_map(&m.metadata);
    meta.extra.insert("replay_of".into(), r.recording.clone());
    meta.controller_hash.clone_from(&r.controller_hash);
    meta.configuration = std::env::args().collect::<Vec<_>>().join(" ");
    meta.versions = concat!("master-site ", env!("CARGO_PKG_VERSION")).into();
    let session = match replayed.first() {
        Some(t) => t.state.msg.session,
        None => SessionName::new(m.metadata.get("session").map_or("replay", String::as_str))?,
    };
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let config = RecorderConfig::default();
    let mut w = McapRecordWriter::new(std::io::BufWriter::new(file), &session, &meta, &config)?;
    for rp in replayed {
        let t = &rp.state;
        let n = t.msg.x_m.len();
        let (cmd_log_ns, send_ns) = rp
            .recorded_command
            .map_or((t.log_ns, t.log_ns), |c| (c.log_ns, c.msg.send_time_ns));
        let cmd = SlaveCommand {
            passivity: rp.passivity,
            energy: rp.energy,
            session,
            seq: t.msg.seq,
            send_time_ns: send_ns,
            mode: rp.command,
            f_sa: Axes::from_slice(&rp.f_sa[..n])?,
        };
        w.write(&Record {
            log_time_ns: cmd_log_ns,
            message: Message::SlaveCommand(cmd),
        })?;
        let mut state = t.msg;
        state.mode = rp.mode;
        state.f_ma = Axes::from_slice(&rp.f_ma[..n])?;
        w.write(&Record {
            log_time_ns: t.log_ns,
            message: Message::MasterState(state),
        })?;
    }
    w.finish(0)?;
    Ok(())
}

/// `replay_forces.{png,svg}`: axis 0's f_ma and f_sa, recorded and replayed, over time.
fn write_plots(out: &Path, replayed: &[Replayed]) -> Result<Vec<PathBuf>> {
    let t0 = replayed.first().map_or(0, |r| r.state.msg.master_time_ns);
    let time = |ns: u64| ns.saturating_sub(t0) as f64 * 1e-9;
    let first = |a: &Axes| a.as_slice().first().copied().unwrap_or(f64::NAN);
    let mut series: [Vec<(f64, f64)>; 4] = Default::default();
    for r in replayed {
        let t = time(r.state.msg.master_time_ns);
        series[0].push((t, first(&r.state.msg.f_ma)));
        series[1].push((t, r.f_ma[0]));
        if let Some(c) = &r.recorded_command {
            series[2].push((t, first(&c.msg.f_sa)));
        }
        series[3].push((t, r.f_sa[0]));
    }
    let names = [
        "f_ma recorded",
        "f_ma replayed",
        "f_sa recorded",
        "f_sa replayed",
    ];
    let series: Vec<Series> = names
        .iter()
        .zip(series)
        .map(|(name, points)| Series {
            name: (*name).to_owned(),
            points,
        })
        .collect();
    Ok(line_plot(
        &out.join("replay_forces"),
        &LinePlot {
            title: "Actuator forces (axis 0): recorded against replayed",
            x_label: "time (s)",
            y_label: "force (N)",
            log_x: false,
            series: &series,
        },
    )?)
}
