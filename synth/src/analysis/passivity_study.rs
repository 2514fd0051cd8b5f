//! Issue 13 §3, the paper's passivity extension (Yan & Salcudean 1996, Section II's last
//! paragraphs) as a study: the designs, their γ with the wave output, and the independent
//! passivity check of [`super::passivity`] with the delay tolerance of [`super::delay_sweep()`].
//!
//! * **Reading (a)**, "γ < 1 ⇒ passive": κ₁'s plant with `[passivity] wave_output` at the
//!   scalings `n_p = n_f = 1`, the forceps `n_p = 10, n_f = 0.1` (`n_p n_f = 1`: power
//!   preserving) and the paper's `n_p = 10, n_f = 40` (`n_p n_f = 400`: power amplifying),
//!   each γ-optimal ([`crate::design::wave`]).
//! * **Reading (b)**, "minimize γ … increases the stability margin": the γ-optimal wave design
//!   at the paper's scaling against κ₁, by the largest one-way delay (exact `e^{−sT}`, Nyquist)
//!   for which the free-motion loop stays stable, on the stiff κ devices, soft1's and the
//!   identified ones — at each design impedance of [`DESIGN_IMPEDANCES_N_S_PER_M`], since the
//!   wave plant (terminated by b) and so its controller depend on b.
//! * The oracle's own checks: the position–position PD coupling, passive by construction at
//!   `n_f = 1/n_p` and not at `n_f = 40`; and the ideal scaled teleoperator's `‖S_b‖`.

use serde::Serialize;

use super::delay_sweep::{delay_sweep, DelaySweepOptions};
use super::passivity::{
    admittance, check_passivity, ideal_scattering_norm, scattering_at, PassivityCheck,
};
use super::progress::Progress;
use super::stiffness_sweep::{stiffness_sweep, StiffnessSweepOptions};
use super::sweep::Boundary;
use super::teleop_loop::TeleopSystem;
use crate::control::position_pd_ss;
use crate::design::{design, wave_design, DesignOptions};
use crate::error::Result;
use crate::hinf::BetaOptions;
use crate::norms::freqresp::{largest_singular_value, ResponseEvaluator};
use crate::plant::{Device, Passivity, PlantConfig};
use crate::sim::layout::SignalLayout;
use crate::Ss;

/// The characteristic impedance of the study's wave plants and checks, N·s/m: of the order of
/// the devices' own damping (33.6 and 8.4 N·s/m).
pub const STUDY_IMPEDANCE_N_S_PER_M: f64 = 10.0;
/// The impedances at which every verdict is repeated (it must not depend on b).
pub const IMPEDANCES_N_S_PER_M: [f64; 5] = [0.1, 1.0, 10.0, 100.0, 1000.0];
/// The scaling pairs `(n_p, n_f)` of the wave designs and of the ideal teleoperator's table.
pub const SCALINGS: [(f64, f64); 3] = [(1.0, 1.0), (10.0, 0.1), (10.0, 40.0)];
/// The PD coupling of the oracle's checks: `k_p` (N/m), `k_d` (N·s/m), filter cutoff (rad/s).
pub const COUPLING: (f64, f64, f64) = (200.0, 5.0, 200.0);

/// What synthesis said of a wave design.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Synthesis {
    /// γ_opt = 1/β_opt of the wave plant.
    pub gamma_opt: f64,
    /// ‖T_zw‖∞ of the delivered controller (2 % back-off).
    pub gamma_delivered: f64,
    /// The binding output group at the peak, and its share of the worst-case output direction.
    pub binding: String,
    /// That share.
    pub binding_share: f64,
    /// ‖T_{a→r}‖∞ in the synthesis loop.
    pub scattering_hinf: f64,
}

/// One design of the study.
#[derive(Clone, Debug, Serialize)]
pub struct StudyRow {
    /// Short name.
    pub name: String,
    /// Motion and force scaling.
    pub n_p: f64,
    /// Force scaling.
    pub n_f: f64,
    /// The synthesis, for wave designs.
    pub synthesis: Option<Synthesis>,
    /// The independent check at [`STUDY_IMPEDANCE_N_S_PER_M`] on the dense default grid.
    pub check: PassivityCheck,
    /// `(b, positive real, bounded real)` at each of [`IMPEDANCES_N_S_PER_M`].
    pub verdict_by_impedance: Vec<(f64, bool, bool)>,
    /// Stability of the free-motion loop against the one-way delay (exact), 0…200 ms.
    pub delay: Boundary,
    /// Stability against an environment spring E, 0…10⁴ N/m (no delay): the coupled
    /// stability that passivity guarantees for every passive environment.
    pub stiffness: Boundary,
    /// Wall time of the row, s.
    pub seconds: f64,
    /// The teleoperator's admittance `Y: [f_h, f_e] → [v_m, v_s]` (for plots).
    #[serde(skip_serializing)]
    pub admittance: Ss,
}

/// κ₁ on devices `devs` (its own with `None`) at scaling `(n_p, n_f)`, with the wave output at
/// [`STUDY_IMPEDANCE_N_S_PER_M`].
pub fn wave_config(devs: Option<(Device, Device)>, n_p: f64, n_f: f64) -> Result<PlantConfig> {
    wave_config_at(devs, n_p, n_f, STUDY_IMPEDANCE_N_S_PER_M)
}

/// [`wave_config`] with the wave output at impedance `b_n_s_per_m`.
pub fn wave_config_at(
    devs: Option<(Device, Device)>,
    n_p: f64,
    n_f: f64,
    b_n_s_per_m: f64,
) -> Result<PlantConfig> {
    let mut c = super::paper_claims::preset_with("kappa1", devs)?;
    c.name = format!("kappa1-wave-np{n_p}-nf{n_f}-b{b_n_s_per_m}");
    c.n_p = n_p;
    c.n_f = n_f;
    c.passivity = Some(Passivity {
        wave_output: true,
        impedance_n_s_per_m: b_n_s_per_m,
    });
    Ok(c)
}

/// The largest stable one-way delay of `k` on `cfg`'s free-motion loop (continuous, exact).
pub fn delay_boundary(cfg: &PlantConfig, k: &Ss, layout: &SignalLayout) -> Result<Boundary> {
    let sys = TeleopSystem::from_config(cfg)?;
    let opts = DelaySweepOptions {
        growth_curve: false,
        ..DelaySweepOptions::default()
    };
    Ok(
        delay_sweep(&sys, k, None, layout, &opts, Progress::quiet())?
            .continuous
            .boundary,
    )
}

/// The first unstable environment spring of `k` on `cfg`'s loop (continuous, no delay).
pub fn stiffness_boundary(cfg: &PlantConfig, k: &Ss, layout: &SignalLayout) -> Result<Boundary> {
    let sys = TeleopSystem::from_config(cfg)?;
    let opts = StiffnessSweepOptions::default();
    Ok(
        stiffness_sweep(&sys, k, None, layout, &opts, Progress::quiet())?
            .continuous
            .boundary,
    )
}

/// The independent check of `k` on `cfg`'s teleoperator at every impedance, and its delay.
fn row(
    name: String,
    cfg: &PlantConfig,
    k: &Ss,
    layout: &SignalLayout,
    synthesis: Option<Synthesis>,
    started: std::time::Instant,
) -> Result<StudyRow> {
    let sys = TeleopSystem::from_config(cfg)?;
    let y = admittance(&sys, k, layout)?;
    let grid = super::passivity::default_grid();
    let check = check_passivity(&y, STUDY_IMPEDANCE_N_S_PER_M, &grid)?;
    let verdict_by_impedance = IMPEDANCES_N_S_PER_M
        .iter()
        .map(|&b| {
            let c = check_passivity(&y, b, &grid)?;
            Ok((b, c.positive_real, c.bounded_real))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(StudyRow {
        name,
        n_p: cfg.n_p,
        n_f: cfg.n_f,
        synthesis,
        check,
        verdict_by_impedance,
        delay: delay_boundary(cfg, k, layout)?,
        stiffness: stiffness_boundary(cfg, k, layout)?,
        seconds: started.elapsed().as_secs_f64(),
        admittance: y,
    })
}

/// The γ-optimal wave design at `(n_p, n_f)` on `devs`, checked.
pub fn wave_row(devs: Option<(Device, Device)>, n_p: f64, n_f: f64) -> Result<StudyRow> {
    let t0 = std::time::Instant::now();
    let cfg = wave_config(devs, n_p, n_f)?;
    let d = wave_design(&cfg, &BetaOptions::default())?;
    let share = d
        .peak_shares
        .iter()
        .find(|c| c.output == d.binding)
        .map_or(f64::NAN, |c| c.hinf);
    let synthesis = Synthesis {
        gamma_opt: d.gamma,
        gamma_delivered: d.closed_loop_hinf,
        binding: d.binding.clone(),
        binding_share: share,
        scattering_hinf: d.scattering_hinf,
    };
    let layout = SignalLayout::from_names(&d.plant.y_names, &d.plant.u_names)?;
    let name = format!("wave, n_p = {n_p}, n_f = {n_f}");
    row(name, &cfg, &d.controller, &layout, Some(synthesis), t0)
}

/// κ₁ (the β design of the paper's Section III) on `devs`, checked.
pub fn kappa1_row(devs: Option<(Device, Device)>) -> Result<StudyRow> {
    let t0 = std::time::Instant::now();
    let cfg = super::paper_claims::preset_with("kappa1", devs)?;
    let d = design(&cfg, &DesignOptions::default())?;
    let layout = SignalLayout::from_names(&d.plant.y_names, &d.plant.u_names)?;
    row(
        "κ₁ (β design)".into(),
        &cfg,
        &d.controller,
        &layout,
        None,
        t0,
    )
}

/// The PD coupling [`COUPLING`] on κ₁'s devices at `(n_p, n_f)`, checked.
pub fn coupling_row(n_p: f64, n_f: f64) -> Result<StudyRow> {
    let t0 = std::time::Instant::now();
    let mut cfg = PlantConfig::preset("kappa1")?;
    (cfg.n_p, cfg.n_f) = (n_p, n_f);
    let (kp, kd, wc) = COUPLING;
    let k = position_pd_ss(kp, kd, wc, n_p, n_f)?;
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let layout =
        SignalLayout::from_names(&names(&["x_m_meas", "x_s_meas"]), &names(&["f_ma", "f_sa"]))?;
    let name = format!("PD coupling, n_p = {n_p}, n_f = {n_f}");
    row(name, &cfg, &k, &layout, None, t0)
}

/// `‖S_b‖` of the ideal scaled teleoperator at one scaling.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IdealRow {
    /// Motion scaling.
    pub n_p: f64,
    /// Force scaling.
    pub n_f: f64,
    /// `(b, ‖S_b‖)` at each of [`IMPEDANCES_N_S_PER_M`].
    pub norm_by_impedance: Vec<(f64, f64)>,
}

/// `‖S_b‖` of the ideal scaled teleoperator at each scaling of `pairs`.
pub fn ideal_table(pairs: &[(f64, f64)]) -> Result<Vec<IdealRow>> {
    pairs
        .iter()
        .map(|&(n_p, n_f)| {
            let norm_by_impedance = IMPEDANCES_N_S_PER_M
                .iter()
                .map(|&b| Ok((b, ideal_scattering_norm(n_p, n_f, b)?)))
                .collect::<Result<Vec<_>>>()?;
            Ok(IdealRow {
                n_p,
                n_f,
                norm_by_impedance,
            })
        })
        .collect()
}

/// The design impedances of reading (b): the wave plant, hence its γ-optimal controller,
/// depends on the b it is built with (the ports are terminated by b), unlike the verdict.
pub const DESIGN_IMPEDANCES_N_S_PER_M: [f64; 4] = [0.1, 1.0, 10.0, 100.0];

/// One γ-optimal wave design of reading (b), at design impedance b.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WaveDelay {
    /// The design impedance b, N·s/m.
    pub impedance_n_s_per_m: f64,
    /// γ_opt of its wave plant.
    pub gamma_opt: f64,
    /// ‖S_b‖∞ of the delivered design (at its own b).
    pub scattering_hinf: f64,
    /// Its delay boundary (exact, free motion).
    pub delay: Boundary,
}

/// Reading (b) on one device set: κ₁'s delay boundary and those of the γ-optimal wave designs at
/// the paper's `n_p = 10, n_f = 40`, one per design impedance.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DelayComparison {
    /// The device set.
    pub devices: String,
    /// κ₁ (β design).
    pub kappa1: Boundary,
    /// The wave designs at [`DESIGN_IMPEDANCES_N_S_PER_M`].
    pub wave: Vec<WaveDelay>,
}

impl DelayComparison {
    /// The wave design at design impedance `b`, if it was made.
    pub fn at(&self, b_n_s_per_m: f64) -> Option<&WaveDelay> {
        self.wave
            .iter()
            .find(|w| w.impedance_n_s_per_m == b_n_s_per_m)
    }
}

/// Reading (b) on `devs` (named `devices`).
pub fn delay_comparison(devices: &str, devs: Option<(Device, Device)>) -> Result<DelayComparison> {
    let k1 = kappa1_row(devs.clone())?;
    let wave = DESIGN_IMPEDANCES_N_S_PER_M
        .iter()
        .map(|&b| {
            let cfg = wave_config_at(devs.clone(), 10.0, 40.0, b)?;
            let d = wave_design(&cfg, &BetaOptions::default())?;
            let layout = SignalLayout::from_names(&d.plant.y_names, &d.plant.u_names)?;
            Ok(WaveDelay {
                impedance_n_s_per_m: b,
                gamma_opt: d.gamma,
                scattering_hinf: d.scattering_hinf,
                delay: delay_boundary(&cfg, &d.controller, &layout)?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(DelayComparison {
        devices: devices.into(),
        kappa1: k1.delay,
        wave,
    })
}

/// The study's rows on κ₁'s devices: κ₁, the wave designs of [`SCALINGS`], the PD coupling at
/// `n_f = 1/n_p` and at the paper's `n_f = 40`.
pub fn study_rows() -> Result<Vec<StudyRow>> {
    let mut rows = vec![kappa1_row(None)?];
    for (n_p, n_f) in SCALINGS {
        rows.push(wave_row(None, n_p, n_f)?);
    }
    rows.push(coupling_row(10.0, 0.1)?);
    rows.push(coupling_row(10.0, 40.0)?);
    Ok(rows)
}

/// `σ̄(S_b(jω))` of a row's teleoperator on `grid_rad_s`.
pub fn scattering_curve(row: &StudyRow, b_n_s_per_m: f64, grid_rad_s: &[f64]) -> Result<Vec<f64>> {
    let mut eval = ResponseEvaluator::new(&row.admittance)?;
    grid_rad_s
        .iter()
        .map(|&w| {
            let s = scattering_at(&eval.eval(w)?, b_n_s_per_m)?;
            Ok(largest_singular_value(&s)?)
        })
        .collect()
}

/// The study as Markdown: the designs, the ideal teleoperator, reading (b) per device set.
pub fn markdown(rows: &[StudyRow], ideal: &[IdealRow], delays: &[DelayComparison]) -> String {
    let b = STUDY_IMPEDANCE_N_S_PER_M;
    let mut t = String::from(
        "| design | γ_opt (wave plant) | γ delivered | binding at peak (share) | ‖S_b‖∞ synthesis \
         loop | ‖S_b‖∞ norm | ‖S_b‖ grid max | min λ(Y+Yᴴ) m/(N·s) (at ω) | passive (PR / \
         BR) | same for b = 0.1…1000 | largest stable T (exact) | first unstable spring E |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let c = &r.check;
        let syn = r.synthesis.as_ref().map_or_else(
            || "— | — | — | —".to_owned(),
            |s| {
                format!(
                    "{:.5} | {:.5} | {} ({:.2}) | {:.8}",
                    s.gamma_opt, s.gamma_delivered, s.binding, s.binding_share, s.scattering_hinf
                )
            },
        );
        let same = r
            .verdict_by_impedance
            .iter()
            .all(|&(_, pr, br)| pr == c.positive_real && br == c.bounded_real);
        t.push_str(&format!(
            "| {} | {syn} | {} | {:.8} | {:.3e} ({:.3} rad/s) | {} / {} | {} | {} | {} |\n",
            r.name,
            c.scattering_hinf
                .map_or("unstable".to_owned(), |n| format!("{n:.8}")),
            c.scattering_grid_max,
            c.pr_min_eigenvalue,
            c.pr_min_frequency_rad_s,
            yes(c.positive_real),
            yes(c.bounded_real),
            if same { "yes" } else { "NO" },
            boundary_text(&r.delay),
            spring_text(&r.stiffness),
        ));
    }
    t.push_str(&format!(
        "\nb = {b} N·s/m (waves a = f + b v, r = f − b v); grid {} points, 10⁻³…10⁵ rad/s.\n\n\
         | ideal teleoperator (eq. 5, massless) | n_p n_f | ‖S_b‖ for b = 0.1, 1, 10, 100, 1000 N·s/m |\n|---|---|---|\n",
        rows.first().map_or(0, |r| r.check.grid_points)
    ));
    for r in ideal {
        let v: Vec<String> = r
            .norm_by_impedance
            .iter()
            .map(|(_, n)| format!("{n:.4}"))
            .collect();
        t.push_str(&format!(
            "| n_p = {}, n_f = {} | {} | {} |\n",
            r.n_p,
            r.n_f,
            r.n_p * r.n_f,
            v.join(", ")
        ));
    }
    t.push_str(&delay_markdown(delays));
    t
}

/// Reading (b) as Markdown: per device set, κ₁'s largest stable delay, then γ_opt and the
/// largest stable delay of the wave design at each design impedance.
fn delay_markdown(delays: &[DelayComparison]) -> String {
    let heads: Vec<String> = DESIGN_IMPEDANCES_N_S_PER_M
        .iter()
        .map(|b| format!("wave, b = {b}: γ_opt → largest stable T"))
        .collect();
    let mut t = format!(
        "\nReading (b), n_p = 10, n_f = 40, largest stable one-way delay (exact e^(−sT)):\n\n\
         | devices | κ₁ | {} |\n|---|---|{}\n",
        heads.join(" | "),
        "---|".repeat(heads.len())
    );
    for d in delays {
        let cells: Vec<String> = d
            .wave
            .iter()
            .map(|w| format!("{:.3} → {}", w.gamma_opt, boundary_text(&w.delay)))
            .collect();
        t.push_str(&format!(
            "| {} | {} | {} |\n",
            d.devices,
            boundary_text(&d.kappa1),
            cells.join(" | ")
        ));
    }
    t
}

fn yes(v: bool) -> &'static str {
    if v {
        "yes"
    } else {
        "no"
    }
}

/// A stiffness boundary in words, N/m.
pub fn spring_text(b: &Boundary) -> String {
    match b {
        Boundary::StableThroughout { up_to } => format!("stable to {up_to:.0} N/m"),
        Boundary::UnstableAtStart { .. } => "unstable at E = 0".into(),
        Boundary::Lost { first_unstable, .. } => format!("{first_unstable:.1} N/m"),
    }
}

/// A delay boundary in words, ms.
pub fn boundary_text(b: &Boundary) -> String {
    match b {
        Boundary::StableThroughout { up_to } => format!("≥ {:.0} ms (whole range)", up_to * 1e3),
        Boundary::UnstableAtStart { .. } => "unstable at T = 0".into(),
        Boundary::Lost { stable_up_to, .. } => format!("{:.2} ms", stable_up_to * 1e3),
    }
}
