//! `master-site demo --compare` (issue 14): the paper's story on one emulated link. The same
//! scenario — free motion, then a stiff wall, on the floating devices of `soft1` (the paper's
//! flotors: no spring but the local loop's) — over the same linkem link (30 ms each way by
//! default), one run after another, each a whole demo with its own recordings and report in
//! `DIR/<run>/`:
//!
//! 1. H∞ designed without delay — at 30 ms it loses stability (README, "Soft devices": it
//!    holds to 23 ms sampled) and the master's divergence detector stops it;
//! 2. H∞ designed for the delay with a second-order Padé approximant and the β back-off that
//!    holds the exact delay (50 %: at the pipeline's 2 % the central controller sits on the
//!    feasibility edge and holds only the Padé loop);
//! 3. the position–position PD baseline and 4. the ideal law of eq. (5), on the same runtime;
//! 5. that PD with time-domain passivity (TDPA, `teleop_site::tdpa`): a passivity observer and
//!    controller at each device port, the energies exchanged in the command and the state.
//!
//! A run that diverges is a result, not a failure: the comparison goes on and the table says
//! what stopped it. The comparison exits 1 only if a run could not be made at all.
//!
//! Every run's network energy is recomputed from its two recordings
//! ([`report::network_energy`]): its lowest value says whether the network between the devices
//! stayed passive (≥ 0), and the energy TDPA's controllers dissipated is its price.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use master_site::controller::ControllerKind;
use serde::Serialize;
use teleop_site::Shutdown;
use teleop_synth::plot::{line_plot, LinePlot, Series};

use crate::cmd::demo::{pair_config, DemoArgs};
use crate::demo::pair::{run_pair, PairConfig};
use crate::report::{self, MasterData, NetworkEnergy, SlaveData};

/// The one-way delay of a comparison asked for without one, ms.
pub const DEFAULT_DELAY_MS: f64 = 30.0;
/// The β back-off of the delay design (README, "Soft devices").
pub const PADE_BACK_OFF: f64 = 0.5;

/// One law of the comparison.
struct Law {
    name: &'static str,
    title: &'static str,
    kind: ControllerKind,
    /// Designed for the link's delay (Padé 2), else without delay.
    for_delay: bool,
    back_off: Option<f64>,
}

const LAWS: [Law; 5] = [
    Law {
        name: "hinf-delay-free",
        title: "H∞ designed without delay",
        kind: ControllerKind::Hinf,
        for_delay: false,
        back_off: None,
    },
    Law {
        name: "hinf-pade",
        title: "H∞ designed for the delay (Padé 2, back-off 50 %)",
        kind: ControllerKind::Hinf,
        for_delay: true,
        back_off: Some(PADE_BACK_OFF),
    },
    Law {
        name: "pd",
        title: "position–position PD",
        kind: ControllerKind::Pd,
        for_delay: false,
        back_off: None,
    },
    Law {
        name: "ideal",
        title: "ideal law (eq. 5)",
        kind: ControllerKind::Ideal,
        for_delay: false,
        back_off: None,
    },
    Law {
        name: "tdpa",
        title: "PD with time-domain passivity",
        kind: ControllerKind::Tdpa,
        for_delay: false,
        back_off: None,
    },
];

/// One run's line of the comparison.
#[derive(Debug, Serialize)]
struct Row {
    name: &'static str,
    title: &'static str,
    /// `stable`, `diverged` or `failed`.
    verdict: &'static str,
    /// What stopped a diverged run (the detector's trip), or why a run failed.
    stopped_by: Option<String>,
    /// The status `demo` alone would have exited with: 0, or 3 for a divergence.
    exit_status: i32,
    /// The slave's mode at its end (`idle` after a divergence's disengage).
    slave_final_mode: Option<String>,
    /// Engaged time, s (a diverged run's is when it was stopped).
    engaged_s: f64,
    tracking_rms_m: Option<f64>,
    force_scale_achieved: Option<f64>,
    n_p: f64,
    n_f: f64,
    peak_f_ma_n: f64,
    peak_f_e_n: f64,
    rtt_p50_ms: f64,
    rtt_p99_ms: f64,
    deadline_misses: u64,
    /// The network's energy from the recordings (`None` when it could not be recomputed:
    /// `energy_note` says why).
    energy: Option<NetworkEnergy>,
    energy_note: Option<String>,
    dir: PathBuf,
}

/// What the plots need of one run: its master recording and the network's energy in time.
struct Trace {
    data: MasterData,
    /// `E_net(t)`: (site clock ns, J).
    net: Vec<(u64, f64)>,
}

/// `DIR/compare.json`.
#[derive(Debug, Serialize)]
struct Comparison<'a> {
    delay_ms: f64,
    scenario: &'a str,
    runs: &'a [Row],
}

/// The demo's flags as the comparison runs them: its delay and scenario by default.
fn compare_args(args: &DemoArgs) -> DemoArgs {
    let mut a = args.clone();
    if a.delay_ms <= 0.0 {
        a.delay_ms = DEFAULT_DELAY_MS;
    }
    if a.scenario == "free-then-wall" {
        a.scenario = "soft1-free-then-wall".into();
    }
    if a.preset.is_none() {
        a.preset = Some("soft1".into());
    }
    a.compare = false;
    a
}

/// `master-site demo --compare`.
pub fn main(args: &DemoArgs) -> Result<()> {
    let a = compare_args(args);
    let base = pair_config(&a)?;
    let shutdown = Shutdown::install()?;
    eprintln!(
        "compare: {} runs of {} s of {} over {} ms each way, output in {}",
        LAWS.len(),
        a.duration_s,
        a.scenario,
        a.delay_ms,
        a.out.display()
    );
    let mut rows = Vec::with_capacity(LAWS.len());
    let mut traces = Vec::with_capacity(LAWS.len());
    for law in &LAWS {
        if shutdown.requested() {
            break;
        }
        let cfg = config_for(&base, law);
        eprintln!("compare: {} ({})", law.title, cfg.out.display());
        match one_run(&cfg, law, &shutdown) {
            Ok((row, trace)) => {
                traces.push((law.name, trace));
                rows.push(row);
            }
            Err(e) => rows.push(failed(law, &cfg.out, &e)),
        }
    }
    let comparison = Comparison {
        delay_ms: a.delay_ms,
        scenario: &a.scenario,
        runs: &rows,
    };
    let path = a.out.join("compare.json");
    std::fs::write(&path, serde_json::to_string_pretty(&comparison)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let plots = overlay_plots(&a.out, &traces)?;
    master_site::cli::print_stdout(&table(&comparison, &path, &plots))?;
    if rows.iter().any(|r| r.verdict == "failed") {
        anyhow::bail!("a run of the comparison failed (see its line above)");
    }
    Ok(())
}

fn config_for(base: &PairConfig, law: &Law) -> PairConfig {
    let mut c = base.clone();
    c.out = base.out.join(law.name);
    c.session = format!("{}-{}", base.session, law.name);
    c.controller_kind = law.kind;
    c.design_back_off = law.back_off.or(base.design_back_off);
    if !law.for_delay {
        c.design_delay_ms = 0.0;
        c.preset.1 = 0;
    }
    c
}

fn failed(law: &Law, dir: &Path, e: &anyhow::Error) -> Row {
    Row {
        name: law.name,
        title: law.title,
        verdict: "failed",
        stopped_by: Some(format!("{e:#}")),
        exit_status: 1,
        slave_final_mode: None,
        engaged_s: 0.0,
        tracking_rms_m: None,
        force_scale_achieved: None,
        n_p: f64::NAN,
        n_f: f64::NAN,
        peak_f_ma_n: f64::NAN,
        peak_f_e_n: f64::NAN,
        rtt_p50_ms: f64::NAN,
        rtt_p99_ms: f64::NAN,
        deadline_misses: 0,
        energy: None,
        energy_note: None,
        dir: dir.to_path_buf(),
    }
}

/// Runs one law as a demo does and reads back what the table and the plots need.
fn one_run(cfg: &PairConfig, law: &Law, shutdown: &Shutdown) -> Result<(Row, Trace)> {
    let run = run_pair(cfg, shutdown)?;
    let (Some(master_mcap), Some(slave_mcap)) = (&run.master_mcap, &run.slave_mcap) else {
        anyhow::bail!("internal: the comparison records both sites");
    };
    let (rep, _) = report::write_report(master_mcap, Some(slave_mcap), &cfg.out)?;
    run.write_summaries(&cfg.out)?;
    let data = MasterData::from_recording(&report::read_recording(master_mcap)?);
    let slave = SlaveData::from_recording(&report::read_recording(slave_mcap)?);
    let (energy, energy_note, net_series) =
        match report::network_energy(&data, &slave, rep.n_p, rep.n_f) {
            Ok((e, series)) => (Some(e), None, series),
            Err(e) => (None, Some(format!("{e:#}")), Vec::new()),
        };
    let first = |a: &teleop_protocol::Axes| axis0(a).unwrap_or(0.0);
    let peak = |f: &dyn Fn(&teleop_protocol::MasterState) -> f64| {
        data.ticks
            .iter()
            .map(|t| f(&t.msg).abs())
            .fold(0.0, f64::max)
    };
    let divergence = run.master.run.divergence;
    let row = Row {
        name: law.name,
        title: law.title,
        verdict: if divergence.is_some() {
            "diverged"
        } else {
            "stable"
        },
        stopped_by: divergence.map(|d| format!("the divergence detector: {d}")),
        exit_status: if divergence.is_some() {
            i32::from(master_site::divergence::EXIT_DIVERGED)
        } else {
            0
        },
        slave_final_mode: run
            .slave
            .as_ref()
            .and_then(|s| s["final_mode"].as_str())
            .map(str::to_owned),
        engaged_s: rep.engaged_s,
        tracking_rms_m: rep.position_tracking_rms_m,
        force_scale_achieved: rep.force_scale_achieved,
        n_p: rep.n_p,
        n_f: rep.n_f,
        peak_f_ma_n: peak(&|m| first(&m.f_ma)),
        peak_f_e_n: peak(&|m| m.slave_state.map_or(0.0, |s| first(&s.f_e))),
        rtt_p50_ms: rep.rtt_ms.p50,
        rtt_p99_ms: rep.rtt_ms.p99,
        deadline_misses: rep.deadline_misses,
        energy,
        energy_note,
        dir: cfg.out.clone(),
    };
    Ok((
        row,
        Trace {
            data,
            net: net_series,
        },
    ))
}

fn opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or_else(|| "—".into(), |x| format!("{:.*}", digits, x * scale))
}

fn table(c: &Comparison<'_>, json: &Path, plots: &[PathBuf]) -> String {
    let mut t = format!(
        "teleop comparison: {} over {} ms each way\n\n| run | verdict | engaged s | tracking \
         rms mm | force scale | peak f_ma N | peak f_e N | RTT p50 / p99 ms | misses | network \
         energy min J | dissipated J |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
        c.scenario, c.delay_ms
    );
    for r in c.runs {
        t.push_str(&format!(
            "| {} | {} | {:.2} | {} | {} (n_f {}) | {:.1} | {:.1} | {:.1} / {:.1} | {} | {} | {} |\n",
            r.title,
            r.verdict,
            r.engaged_s,
            opt(r.tracking_rms_m, 1e3, 2),
            opt(r.force_scale_achieved, 1.0, 1),
            r.n_f,
            r.peak_f_ma_n,
            r.peak_f_e_n,
            r.rtt_p50_ms,
            r.rtt_p99_ms,
            r.deadline_misses,
            opt(r.energy.map(|e| e.min_net_j), 1.0, 4),
            opt(r.energy.map(|e| e.dissipated_j), 1.0, 4),
        ));
    }
    for r in c
        .runs
        .iter()
        .filter_map(|r| r.stopped_by.as_ref().map(|s| (r.title, s)))
    {
        t.push_str(&format!("\n{}: stopped by {}", r.0, r.1));
    }
    for r in c.runs.iter().filter(|r| r.verdict != "failed") {
        if let Some(note) = &r.energy_note {
            t.push_str(&format!("\n{}: no network energy: {note}", r.title));
        }
    }
    let names: Vec<String> = plots
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    t.push_str(&format!(
        "\n\n{} and {} in {}",
        json.display(),
        names.join(", "),
        json.parent()
            .map_or(String::new(), |p| p.display().to_string())
    ));
    t
}

/// One figure per signal (master and slave position, the forces on the master and on the
/// slave), every run on it, against time since the run's first engaged tick.
fn overlay_plots(out: &Path, traces: &[(&str, Trace)]) -> Result<Vec<PathBuf>> {
    type Signal = fn(&teleop_protocol::MasterState) -> Option<f64>;
    let figures: [(&str, &str, &str, Signal); 4] = [
        ("compare_x_m", "Master position x_m", "position (m)", |m| {
            axis0(&m.x_m)
        }),
        (
            "compare_x_s",
            "Slave position x_s (as the master received it)",
            "position (m)",
            |m| m.slave_state.and_then(|s| axis0(&s.x_s)),
        ),
        (
            "compare_f_ma",
            "Force on the master f_ma",
            "force (N)",
            |m| axis0(&m.f_ma),
        ),
        (
            "compare_f_e",
            "Environment force on the slave f_e",
            "force (N)",
            |m| m.slave_state.and_then(|s| axis0(&s.f_e)),
        ),
    ];
    let mut files = Vec::new();
    for (stem, title, y_label, signal) in figures {
        let series: Vec<Series> = traces
            .iter()
            .map(|(name, t)| Series {
                name: (*name).into(),
                points: engaged_points(&t.data, signal),
            })
            .collect();
        files.extend(line_plot(
            &out.join(stem),
            &LinePlot {
                title,
                x_label: "time since engaging (s)",
                y_label,
                log_x: false,
                series: &series,
            },
        )?);
    }
    files.extend(energy_plot(out, traces)?);
    Ok(files)
}

/// The network's energy against time, every run on it: a passive network stays at or above
/// zero; below it, the network has put out energy nobody put in.
fn energy_plot(out: &Path, traces: &[(&str, Trace)]) -> Result<Vec<PathBuf>> {
    let series: Vec<Series> = traces
        .iter()
        .map(|(name, t)| {
            let t0 = engaged_t0(&t.data).unwrap_or(0);
            Series {
                name: (*name).into(),
                points: t
                    .net
                    .iter()
                    .filter(|(ns, _)| *ns >= t0)
                    .map(|(ns, e)| ((ns - t0) as f64 * 1e-9, *e))
                    .collect(),
            }
        })
        .collect();
    Ok(line_plot(
        &out.join("compare_energy"),
        &LinePlot {
            title: "Energy stored in the network between the devices (from the recordings)",
            x_label: "time since engaging (s)",
            y_label: "E_in − E_out, both ports (J, slave-equivalent)",
            log_x: false,
            series: &series,
        },
    )?)
}

/// The run's first engaged tick.
fn first_engaged(d: &MasterData) -> Option<&report::Logged<teleop_protocol::MasterState>> {
    d.ticks
        .iter()
        .find(|t| t.msg.mode == teleop_protocol::MasterMode::Engaged)
}

/// The site time of the run's first engaged tick (the energy series' clock).
fn engaged_t0(d: &MasterData) -> Option<u64> {
    first_engaged(d).map(|t| t.msg.master_time_ns)
}

fn axis0(a: &teleop_protocol::Axes) -> Option<f64> {
    a.as_slice().first().copied()
}

fn engaged_points(
    d: &MasterData,
    signal: fn(&teleop_protocol::MasterState) -> Option<f64>,
) -> Vec<(f64, f64)> {
    let Some(t0) = first_engaged(d).map(|t| t.log_ns) else {
        return Vec::new();
    };
    d.ticks
        .iter()
        .filter(|t| t.log_ns >= t0)
        .filter_map(|t| signal(&t.msg).map(|v| ((t.log_ns - t0) as f64 * 1e-9, v)))
        .collect()
}
