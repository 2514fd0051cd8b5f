//! `master-site twin`: the offline twin of a session ([`crate::twin`]) — the flags of
//! `master-site run` (controller, preset, limits, scenario), both sites' tick cores and
//! simulated devices, a link of `--link-delay-ms` each way — run in simulated time in a
//! fraction of a second: will this controller hold at that delay, what does the safety layer
//! do when it does not, before anything runs on a network. Prints the verdict and the figures;
//! with `--out DIR` writes `twin.json` and the position and force plots. Exit status 3 when the
//! loop diverged (the sites' detector stopped it), as `demo`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use master_site::cmd::run::RunArgs;
use master_site::divergence::Diverged;
use serde::Serialize;
use teleop_protocol::MasterMode;
use teleop_site::SiteError;
use teleop_synth::plot::{line_plot, LinePlot, Series};

use crate::twin::{self, TwinLink, TwinRun, TwinTick};

/// Flags of `master-site twin`.
#[derive(Args, Debug)]
pub struct TwinArgs {
    /// One-way delay of the twin's link, ms (rounded to whole periods; default: the design's
    /// --delay-ms). The loop delay is twice it plus one period (the sites' phase).
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub link_delay_ms: Option<f64>,

    /// Write twin.json and the plots (positions, forces) here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,

    /// The master's flags, as `master-site run` takes them (its network flags are unused).
    #[command(flatten)]
    pub run: RunArgs,
}

/// What `twin.json` holds.
#[derive(Debug, Serialize)]
struct TwinSummary {
    link_delay_ms: f64,
    loop_delay_periods: u64,
    stopped_by: &'static str,
    diverged: bool,
    engaged_s: f64,
    tracking_rms_m: f64,
    max_abs_x_m: f64,
    max_abs_f_ma_n: f64,
    max_abs_f_sa_n: f64,
    force_limit_hits: u64,
    slave_watchdog_trips: u64,
}

/// `master-site twin`.
pub fn main(args: &TwinArgs) -> Result<()> {
    let ts_s = args.run.common.ts_s;
    let link_ms = args.link_delay_ms.unwrap_or(args.run.delay_ms);
    if !(link_ms.is_finite() && link_ms >= 0.0) {
        let why = format!("must be finite and ≥ 0, got {link_ms}");
        return Err(SiteError::config("--link-delay-ms", why).into());
    }
    let one_way = (link_ms * 1e-3 / ts_s).round() as u64;
    let link = TwinLink {
        cmd_delay_ticks: one_way,
        state_delay_ticks: one_way,
    };
    let scratch = args.out.clone().unwrap_or_else(std::env::temp_dir);
    std::fs::create_dir_all(&scratch).with_context(|| format!("creating {}", scratch.display()))?;
    let slave = slave_config(&args.run, &scratch, args.out.is_none())?;
    let run = twin::run(&args.run, &slave, link)?;
    let summary = summarize(&run, link_ms, 2 * one_way + 1, ts_s);
    master_site::cli::print_stdout(&human(&summary))?;
    if let Some(out) = &args.out {
        write(out, &summary, &run, ts_s)?;
    }
    match run.master.divergence {
        Some(d) if summary.diverged => Err(Diverged(d).into()),
        _ => Ok(()),
    }
}

/// The slave `slave-site --scenario FILE` would run with the master's scenario: written to
/// `dir` for it to read, as a demo does.
fn slave_config(run: &RunArgs, dir: &Path, scratch: bool) -> Result<slave_site::cli::SlaveConfig> {
    use clap::Parser;
    let scenario = master_site::cmd::run::load_scenario(run.scenario.as_ref())?;
    let path = dir.join(format!("twin-scenario-{}.toml", std::process::id()));
    std::fs::write(&path, toml::to_string(&scenario)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let (ts, axes) = (run.common.ts_s.to_string(), run.common.axes.to_string());
    let cli = slave_site::Cli::try_parse_from([
        "slave-site",
        "--scenario",
        path.to_str().context("a scratch path that is not UTF-8")?,
        "--ts",
        &ts,
        "--axes",
        &axes,
    ])?;
    let config = slave_site::cli::SlaveConfig::from_cli(cli)?;
    if scratch {
        let _ = std::fs::remove_file(&path); // read already; a leftover scratch file is harmless
    }
    Ok(config)
}

fn summarize(run: &TwinRun, link_ms: f64, loop_delay: u64, ts_s: f64) -> TwinSummary {
    let n_p = run.n_p;
    let engaged: Vec<&TwinTick> = run
        .engaged_at
        .map(|k0| {
            run.ticks[k0..]
                .iter()
                .take_while(|t| t.master_mode == MasterMode::Engaged)
                .collect()
        })
        .unwrap_or_default();
    let rms = if engaged.is_empty() {
        f64::NAN
    } else {
        let s: f64 = engaged.iter().map(|t| (t.x_m - n_p * t.x_s).powi(2)).sum();
        (s / engaged.len() as f64).sqrt()
    };
    let max = |f: fn(&TwinTick) -> f64| run.ticks.iter().map(|t| f(t).abs()).fold(0.0, f64::max);
    let hits = run.master.limit_hits;
    TwinSummary {
        link_delay_ms: link_ms,
        loop_delay_periods: loop_delay,
        stopped_by: run.stopped_by,
        diverged: run.master.divergence_trips > 0,
        engaged_s: engaged.len() as f64 * ts_s,
        tracking_rms_m: rms,
        max_abs_x_m: max(|t| t.x_m.abs().max(t.x_s.abs())),
        max_abs_f_ma_n: max(|t| t.f_ma),
        max_abs_f_sa_n: max(|t| t.f_sa),
        force_limit_hits: hits.f_ma_force + hits.f_sa_force,
        slave_watchdog_trips: run.slave_watchdog_trips,
    }
}

fn human(s: &TwinSummary) -> String {
    let verdict = if s.diverged {
        "DIVERGED — the master's detector stopped it (fade, disengage, slave to zero force)"
    } else {
        "stable"
    };
    format!(
        "teleop twin (both sites' cores, simulated devices, {} ms each way = {} periods of loop \
         delay): {verdict}\n  engaged {:.2} s, stopped by {}\n  tracking rms(x_m − n_p·x_s) = \
         {:.3} mm; |x| ≤ {:.1} mm\n  |f_ma| ≤ {:.1} N, |f_sa| ≤ {:.1} N, force-limit hits {}\n  \
         slave watchdog trips {}",
        s.link_delay_ms,
        s.loop_delay_periods,
        s.engaged_s,
        s.stopped_by,
        s.tracking_rms_m * 1e3,
        s.max_abs_x_m * 1e3,
        s.max_abs_f_ma_n,
        s.max_abs_f_sa_n,
        s.force_limit_hits,
        s.slave_watchdog_trips
    )
}

fn write(out: &Path, summary: &TwinSummary, run: &TwinRun, ts_s: f64) -> Result<()> {
    let path = out.join("twin.json");
    std::fs::write(&path, serde_json::to_string_pretty(summary)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let t = |i: usize| i as f64 * ts_s;
    let series = |name: &str, f: fn(&TwinTick) -> f64| Series {
        name: name.into(),
        points: run
            .ticks
            .iter()
            .enumerate()
            .map(|(i, k)| (t(i), f(k)))
            .collect(),
    };
    line_plot(
        &out.join("twin_positions"),
        &LinePlot {
            title: "Twin: positions (axis 0)",
            x_label: "time (s)",
            y_label: "position (m)",
            log_x: false,
            series: &[series("x_m", |k| k.x_m), series("x_s", |k| k.x_s)],
        },
    )?;
    line_plot(
        &out.join("twin_forces"),
        &LinePlot {
            title: "Twin: forces (axis 0)",
            x_label: "time (s)",
            y_label: "force (N)",
            log_x: false,
            series: &[
                series("f_h", |k| k.f_h),
                series("f_ma", |k| k.f_ma),
                series("f_sa applied", |k| k.f_sa_applied),
                series("f_e", |k| k.f_e),
            ],
        },
    )?;
    Ok(())
}
