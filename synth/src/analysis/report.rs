//! The analysis report: closed-loop Bode data (Figs. 8, 10, 11 of Yan & Salcudean 1996), the
//! stability sweeps over the environment stiffness and the one-way delay, written to a
//! directory as data (CSV, JSON) and plots (PNG and SVG), with a summary of the limits found.
//!
//! Files written into `dir`:
//!
//! | file | content |
//! |---|---|
//! | `bode.csv`, `bode.json` | magnitude (dB) and phase (deg) of every output of [`OUTPUTS`] for `f_ha` and `f_ea`, free (the system's environment) and in contact (spring `contact_stiffness_n_per_m`) |
//! | `bode_force.{png,svg}` | `|f_ma/f_ha|` free and in contact, `|n_f f_e/f_ha|` in contact (Fig. 8, top) |
//! | `bode_position.{png,svg}` | `|x_m/f_ha|` and `|n_p x_s/f_ha|`, free and in contact (Fig. 8, bottom) |
//! | `stiffness_sweep.json`, `stiffness_sweep.{png,svg}` | growth rate against E, continuous and discrete |
//! | `delay_sweep.json`, `delay_sweep.{png,svg}` | growth rate against T, continuous and discrete |
//! | `summary.json`, `summary.txt` | [`AnalysisSummary`] |
//!
//! The growth rate is `max Re λ` for the continuous loop (of a converged Padé loop when delayed;
//! the verdict itself is the exact-delay Nyquist test) and `ln(max |λ|)/Ts` for the sampled
//! loop: both in 1/s, stable below zero.

use std::fmt::{self, Write as _};
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::bode::{closed_loop_bode, force_scaling, BodeData};
use super::delay_sweep::{delay_sweep, DelaySweep, DelaySweepOptions};
use super::progress::Progress;
use super::round_trip::{round_trip_gain, RoundTrip};
use super::stability::ContinuousChecker;
use super::stiffness_sweep::{stiffness_sweep, StiffnessSweep, StiffnessSweepOptions};
use super::sweep::{Boundary, Sweep};
use super::teleop_loop::{layout_from_names, Delays, OpenLoop, TeleopSystem, EXOGENOUS, OUTPUTS};
use crate::discretize::tustin::tustin;
use crate::error::{Result, SynthError};
use crate::norms::freqresp::logspace;
use crate::plot::{line_plot, LinePlot, Series};
use crate::sim::layout::SignalLayout;
use crate::{DSs, Ss};

/// What to analyse: plain data, so that a caller can come from a controller file or a design.
#[derive(Clone, Debug)]
pub struct AnalysisInput<'a> {
    /// A name for titles (e.g. the preset).
    pub name: String,
    /// Devices, impedances, scalings (e.g. [`TeleopSystem::from_config`]).
    pub system: TeleopSystem,
    /// The continuous controller, `u = K y`.
    pub controller: &'a Ss,
    /// Its discretization at `ts_s`; the Tustin one is computed when absent.
    pub discrete: Option<&'a DSs>,
    /// Control period (s).
    pub ts_s: f64,
    /// The controller's input names (e.g. a TeleopPlant's `y_names`).
    pub y_names: &'a [String],
    /// The controller's output names (e.g. a TeleopPlant's `u_names`).
    pub u_names: &'a [String],
    /// The design delays: used for the Bode data and held during the stiffness sweep.
    pub design_delays: Delays,
}

/// How much to compute.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AnalysisOptions {
    /// Contact stiffness of the second set of Bode data (N/m, default 10: the κ₅ design value).
    pub contact_stiffness_n_per_m: f64,
    /// Bode grid, lowest frequency (rad/s, default 0.1).
    pub w_min_rad_s: f64,
    /// Bode grid, highest frequency (rad/s, default 1000).
    pub w_max_rad_s: f64,
    /// Bode grid points (default 300).
    pub w_points: usize,
    /// The stiffness sweep (its `delays` are replaced by the design delays).
    pub stiffness: StiffnessSweepOptions,
    /// The delay sweep.
    pub delay: DelaySweepOptions,
    /// Progress bars.
    #[serde(skip)]
    pub progress: Progress,
}

impl Default for AnalysisOptions {
    fn default() -> Self {
        Self {
            contact_stiffness_n_per_m: 10.0,
            w_min_rad_s: 0.1,
            w_max_rad_s: 1000.0,
            w_points: 300,
            stiffness: StiffnessSweepOptions::default(),
            delay: DelaySweepOptions::default(),
            progress: Progress::default(),
        }
    }
}

/// What the analysis found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AnalysisSummary {
    /// The name analysed.
    pub name: String,
    /// Control period (s).
    pub ts_s: f64,
    /// Design delays (Bode data, stiffness sweep).
    pub design_delays: Delays,
    /// The system's own environment stiffness (N/m).
    pub environment_n_per_m: f64,
    /// Contact stiffness of the second Bode data (N/m).
    pub contact_stiffness_n_per_m: f64,
    /// Continuous loop stable with the system's environment at the design delay.
    pub stable: bool,
    /// Continuous loop stable in contact at the design delay.
    pub stable_in_contact: bool,
    /// Stiffness limit of the continuous loop.
    pub stiffness_continuous: Boundary,
    /// Stiffness limit of the sampled loop.
    pub stiffness_discrete: Option<Boundary>,
    /// Largest stable E of the continuous loop (N/m); `None`: see `stiffness_continuous`.
    pub largest_stable_e_continuous_n_per_m: Option<f64>,
    /// Largest stable E of the sampled loop (N/m); `None`: see `stiffness_discrete`.
    pub largest_stable_e_discrete_n_per_m: Option<f64>,
    /// Delay limit of the continuous loop (exact delay).
    pub delay_continuous: Boundary,
    /// Delay limit of the sampled loop.
    pub delay_discrete: Option<Boundary>,
    /// Largest stable one-way delay of the continuous loop (s); `None`: see `delay_continuous`.
    pub largest_stable_delay_continuous_s: Option<f64>,
    /// Largest stable one-way delay of the sampled loop (s); `None`: see `delay_discrete`.
    pub largest_stable_delay_discrete_s: Option<f64>,
    /// Peak round-trip loop gain through the link (`None` when not computable); below 1 with a
    /// stable undelayed loop means stable for every delay (see [`super::round_trip`]).
    pub round_trip: Option<RoundTrip>,
    /// `|f_ma|/|f_e|` at ω = 0 in contact (the design asks for `n_f`); `None` if not computable.
    pub static_force_scaling: Option<f64>,
    /// `|f_ma|/|f_e|` at the lowest Bode frequency in contact.
    pub low_frequency_force_scaling: Option<f64>,
    /// The force scaling asked for.
    pub n_f: f64,
    /// Files written.
    pub files: Vec<PathBuf>,
}

fn limit(b: &Boundary, unit: &str, scale: f64) -> String {
    b.describe(unit, scale)
}

impl fmt::Display for AnalysisSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ms = 1e3;
        writeln!(
            f,
            "analysis of {}: Ts = {} ms, design delay {} ms / {} ms",
            self.name,
            self.ts_s * ms,
            self.design_delays.master_to_slave_s * ms,
            self.design_delays.slave_to_master_s * ms
        )?;
        writeln!(
            f,
            "  loop stable at E = {} N/m: {}; in contact (E = {} N/m): {}",
            self.environment_n_per_m,
            self.stable,
            self.contact_stiffness_n_per_m,
            self.stable_in_contact
        )?;
        writeln!(
            f,
            "  environment stiffness, continuous: {}",
            limit(&self.stiffness_continuous, "N/m", 1.0)
        )?;
        if let Some(b) = &self.stiffness_discrete {
            writeln!(
                f,
                "  environment stiffness, discrete:   {}",
                limit(b, "N/m", 1.0)
            )?;
        }
        writeln!(
            f,
            "  one-way delay, continuous (exact): {}",
            limit(&self.delay_continuous, "ms", ms)
        )?;
        if let Some(b) = &self.delay_discrete {
            writeln!(
                f,
                "  one-way delay, discrete:           {}",
                limit(b, "ms", ms)
            )?;
        }
        if let Some(r) = &self.round_trip {
            writeln!(
                f,
                "  round-trip loop gain through the link: max |ℓ(jω)| = {:.4} at {:.3} rad/s{}",
                r.peak_gain,
                r.peak_w_rad_s,
                if r.below_one && self.stable {
                    " < 1: stable for every delay"
                } else {
                    ""
                }
            )?;
        }
        match (self.static_force_scaling, self.low_frequency_force_scaling) {
            (Some(s), Some(l)) => writeln!(
                f,
                "  force scaling |f_ma|/|f_e| in contact: {s:.3} at DC, {l:.3} at the lowest \
                 Bode frequency (asked: n_f = {})",
                self.n_f
            ),
            _ => writeln!(
                f,
                "  force scaling: not computable (loop unstable in contact?)"
            ),
        }
    }
}

fn write_file(path: &Path, text: &str) -> Result<PathBuf> {
    std::fs::write(path, text).map_err(|e| {
        SynthError::InvalidArgument(format!("cannot write {}: {e}", path.display()))
    })?;
    Ok(path.to_path_buf())
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<PathBuf> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| SynthError::InvalidArgument(format!("{}: {e}", path.display())))?;
    write_file(path, &text)
}

/// The Bode data of both environments as CSV: `w_rad_s`, then magnitude (dB) and phase (deg)
/// columns named `<case>:<output>/<input>:db` and `…:deg`.
fn bode_csv(cases: &[(&str, &BodeData)]) -> String {
    // Into a String: cannot fail.
    // Every `let _ = write!` here writes into a String, whose `fmt::Write` cannot fail.
    let mut s = String::from("w_rad_s");
    for (case, data) in cases {
        for c in &data.curves {
            let _ = write!(
                s,
                ",{case}:{o}/{i}:db,{case}:{o}/{i}:deg",
                o = c.output,
                i = c.input
            );
        }
    }
    s.push('\n');
    let n = cases.first().map_or(0, |(_, d)| d.w_rad_s.len());
    for k in 0..n {
        // Into a String: cannot fail.
        let _ = write!(s, "{}", cases[0].1.w_rad_s[k]);
        for (_, data) in cases {
            for c in &data.curves {
                let _ = write!(s, ",{},{}", c.magnitude_db[k], c.phase_deg[k]);
            }
        }
        s.push('\n');
    }
    s
}

/// `(ω, dB)` points of one curve.
fn db_points(data: &BodeData, output: &str) -> Vec<(f64, f64)> {
    data.curve(output, EXOGENOUS[0]).map_or_else(Vec::new, |c| {
        data.w_rad_s
            .iter()
            .copied()
            .zip(c.magnitude_db.iter().copied())
            .collect()
    })
}

fn bode_plots(dir: &Path, name: &str, free: &BodeData, contact: &BodeData) -> Result<Vec<PathBuf>> {
    let (ef, ec) = (free.environment_n_per_m, contact.environment_n_per_m);
    let force = [
        Series {
            name: format!("|f_ma/f_ha|, E = {ef} N/m"),
            points: db_points(free, OUTPUTS[0]),
        },
        Series {
            name: format!("|f_ma/f_ha|, E = {ec} N/m"),
            points: db_points(contact, OUTPUTS[0]),
        },
        Series {
            name: format!("|n_f f_e/f_ha|, E = {ec} N/m"),
            points: db_points(contact, OUTPUTS[1]),
        },
    ];
    let title_f = format!("{name}: force tracking (closed loop, unweighted)");
    let mut files = line_plot(
        &dir.join("bode_force"),
        &LinePlot {
            title: &title_f,
            x_label: "ω (rad/s)",
            y_label: "magnitude (dB, N/N)",
            log_x: true,
            series: &force,
        },
    )?;
    let position = [
        Series {
            name: format!("|x_m/f_ha|, E = {ef} N/m"),
            points: db_points(free, OUTPUTS[2]),
        },
        Series {
            name: format!("|n_p x_s/f_ha|, E = {ef} N/m"),
            points: db_points(free, OUTPUTS[3]),
        },
        Series {
            name: format!("|x_m/f_ha|, E = {ec} N/m"),
            points: db_points(contact, OUTPUTS[2]),
        },
        Series {
            name: format!("|n_p x_s/f_ha|, E = {ec} N/m"),
            points: db_points(contact, OUTPUTS[3]),
        },
    ];
    let title_p = format!("{name}: position tracking (closed loop, unweighted)");
    files.extend(line_plot(
        &dir.join("bode_position"),
        &LinePlot {
            title: &title_p,
            x_label: "ω (rad/s)",
            y_label: "magnitude (dB, m/N)",
            log_x: true,
            series: &position,
        },
    )?);
    Ok(files)
}

/// `(value·scale, growth rate)` of a sweep.
fn growth_points(sweep: &Sweep, scale: f64) -> Vec<(f64, f64)> {
    sweep
        .points
        .iter()
        .filter_map(|p| p.verdict.growth_rate_per_s.map(|g| (p.value * scale, g)))
        .collect()
}

fn sweep_plot(
    stem: &Path,
    title: &str,
    x_label: &str,
    log_x: bool,
    scale: f64,
    sweeps: &[(&str, &Sweep)],
) -> Result<Vec<PathBuf>> {
    let mut series: Vec<Series> = sweeps
        .iter()
        .map(|(label, s)| Series {
            name: (*label).to_string(),
            points: growth_points(s, scale),
        })
        .collect();
    let xs: Vec<f64> = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .filter(|x| !log_x || *x > 0.0)
        .collect();
    let (lo, hi) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    if lo.is_finite() {
        series.push(Series {
            name: "stability limit".into(),
            points: vec![(lo, 0.0), (hi, 0.0)],
        });
    }
    line_plot(
        stem,
        &LinePlot {
            title,
            x_label,
            y_label: "growth rate of the slowest mode (1/s)",
            log_x,
            series: &series,
        },
    )
}

/// What the Bode part found.
struct BodePart {
    stable: bool,
    stable_in_contact: bool,
    static_force_scaling: Option<f64>,
    low_frequency_force_scaling: Option<f64>,
}

/// Bode data free and in contact, their files and plots, stability and force scaling.
fn bode_part(
    dir: &Path,
    input: &AnalysisInput,
    layout: &SignalLayout,
    opts: &AnalysisOptions,
    files: &mut Vec<PathBuf>,
) -> Result<BodePart> {
    let (sys, k, delays) = (&input.system, input.controller, &input.design_delays);
    if !(opts.w_min_rad_s > 0.0 && opts.w_max_rad_s > opts.w_min_rad_s) {
        return Err(SynthError::InvalidArgument(format!(
            "Bode grid: need 0 < w_min < w_max, got {} and {}",
            opts.w_min_rad_s, opts.w_max_rad_s
        )));
    }
    let n = opts.w_points.max(2);
    let w = logspace(opts.w_min_rad_s.log10(), opts.w_max_rad_s.log10(), n);
    let contact_sys = sys.with_environment_spring(opts.contact_stiffness_n_per_m)?;
    let free = closed_loop_bode(sys, k, layout, delays, &w)?;
    let contact = closed_loop_bode(&contact_sys, k, layout, delays, &w)?;
    files.push(write_file(
        &dir.join("bode.csv"),
        &bode_csv(&[("free", &free), ("contact", &contact)]),
    )?);
    files.push(write_json(
        &dir.join("bode.json"),
        &serde_json::json!({ "free": free, "contact": contact }),
    )?);
    files.extend(bode_plots(dir, &input.name, &free, &contact)?);
    let pade = opts.stiffness.pade.clone();
    let stable = ContinuousChecker::new(sys, k, layout, pade.clone(), false)?
        .check(delays)?
        .stable;
    let stable_in_contact = ContinuousChecker::new(&contact_sys, k, layout, pade, false)?
        .check(delays)?
        .stable;
    let scaling = |w: f64| {
        stable_in_contact
            .then(|| force_scaling(&contact_sys, k, layout, delays, w).ok())
            .flatten()
    };
    Ok(BodePart {
        stable,
        stable_in_contact,
        static_force_scaling: scaling(0.0),
        low_frequency_force_scaling: scaling(w[0]),
    })
}

/// The sweeps over E and T, their files and plots.
fn sweep_part(
    dir: &Path,
    input: &AnalysisInput,
    kd: &DSs,
    layout: &SignalLayout,
    opts: &AnalysisOptions,
    files: &mut Vec<PathBuf>,
) -> Result<(StiffnessSweep, DelaySweep)> {
    let (sys, k) = (&input.system, input.controller);
    let discrete_label = format!("discrete, Ts = {} ms", kd.ts_s() * 1e3);
    let mut s_opts = opts.stiffness.clone();
    s_opts.delays = input.design_delays;
    let stiff = stiffness_sweep(sys, k, Some(kd), layout, &s_opts, opts.progress)?;
    files.push(write_json(&dir.join("stiffness_sweep.json"), &stiff)?);
    let mut e_sweeps = vec![("continuous", &stiff.continuous)];
    e_sweeps.extend(stiff.discrete.iter().map(|d| (discrete_label.as_str(), d)));
    let title_e = format!("{}: stability against environment stiffness", input.name);
    files.extend(sweep_plot(
        &dir.join("stiffness_sweep"),
        &title_e,
        "E (N/m)",
        true,
        1.0,
        &e_sweeps,
    )?);
    let del = delay_sweep(sys, k, Some(kd), layout, &opts.delay, opts.progress)?;
    files.push(write_json(&dir.join("delay_sweep.json"), &del)?);
    let mut t_sweeps = vec![(
        "continuous (exact delay; Padé growth rate)",
        &del.continuous,
    )];
    t_sweeps.extend(del.discrete.iter().map(|d| (discrete_label.as_str(), d)));
    let title_t = format!("{}: stability against one-way delay", input.name);
    files.extend(sweep_plot(
        &dir.join("delay_sweep"),
        &title_t,
        "T (ms)",
        false,
        1e3,
        &t_sweeps,
    )?);
    Ok((stiff, del))
}

/// Run the whole analysis of `input` and write it into `dir` (created if missing).
pub fn write_analysis(
    dir: &Path,
    input: &AnalysisInput,
    opts: &AnalysisOptions,
) -> Result<AnalysisSummary> {
    std::fs::create_dir_all(dir).map_err(|e| {
        SynthError::InvalidArgument(format!("cannot create {}: {e}", dir.display()))
    })?;
    let layout = layout_from_names(input.y_names, input.u_names)?;
    let sys = &input.system;
    sys.validate()?;
    let k = input.controller;
    let owned;
    let kd = match input.discrete {
        Some(kd) => kd,
        None => {
            owned = tustin(k, input.ts_s, None)?;
            &owned
        }
    };
    let mut files = Vec::new();
    let bode = bode_part(dir, input, &layout, opts, &mut files)?;
    let (stiff, del) = sweep_part(dir, input, kd, &layout, opts, &mut files)?;
    let round_trip = round_trip_gain(&OpenLoop::new(sys, &layout)?, k).ok();
    let boundary = |s: &Option<Sweep>| s.as_ref().map(|s| s.boundary);
    let largest = |s: &Option<Sweep>| s.as_ref().and_then(|s| s.boundary.largest_stable());
    files.push(dir.join("summary.json"));
    files.push(dir.join("summary.txt"));
    let summary = AnalysisSummary {
        name: input.name.clone(),
        ts_s: kd.ts_s(),
        design_delays: input.design_delays,
        environment_n_per_m: sys.environment.stiffness_n_per_m,
        contact_stiffness_n_per_m: opts.contact_stiffness_n_per_m,
        stable: bode.stable,
        stable_in_contact: bode.stable_in_contact,
        stiffness_continuous: stiff.continuous.boundary,
        stiffness_discrete: boundary(&stiff.discrete),
        largest_stable_e_continuous_n_per_m: stiff.continuous.boundary.largest_stable(),
        largest_stable_e_discrete_n_per_m: largest(&stiff.discrete),
        delay_continuous: del.continuous.boundary,
        delay_discrete: boundary(&del.discrete),
        largest_stable_delay_continuous_s: del.continuous.boundary.largest_stable(),
        largest_stable_delay_discrete_s: largest(&del.discrete),
        round_trip,
        static_force_scaling: bode.static_force_scaling,
        low_frequency_force_scaling: bode.low_frequency_force_scaling,
        n_f: sys.n_f,
        files,
    };
    write_json(&dir.join("summary.json"), &summary)?;
    write_file(&dir.join("summary.txt"), &summary.to_string())?;
    Ok(summary)
}
