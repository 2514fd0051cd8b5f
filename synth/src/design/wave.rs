//! γ-optimal design of the wave-variable plant: Yan & Salcudean (1996), Section II's last
//! paragraphs — "by adding an exogenous disturbance to (f + v) and including (f − v) as an
//! unweighted output, system passivity would be insured if the resulting γ is subunity … Another
//! solution … is to minimize γ instead of requiring it to be strictly less than one; this
//! minimizes the scattering matrix norm which, in turn, increases the stability margin."
//!
//! The plant is the configuration's with `[passivity] wave_output`
//! ([`crate::plant::Passivity`]). γ is minimized by the project's β iteration
//! ([`crate::hinf::beta_opt`], eq. 11) with φ = every output, wave rows included, so that
//! `γ_opt = 1/β_opt`, and the controller is delivered, as κ₁…κ₅ are, at the 2 % back-off
//! `β_del = 0.98 β_opt` (`γ_del = γ_opt/0.98`): the edge controller at γ_opt itself is nearly
//! singular (see [`crate::hinf::beta`]). The result reports γ_opt, the delivered closed loop's
//! norm, the norm of each output row and which output binds (the share of each row in the
//! worst-case output direction at the peak), and the scattering block `‖T_{a→r}‖∞ = ‖S_b‖∞`.
//!
//! What γ says. `T_{a→r}` is a block of the closed loop, so `‖S_b‖∞ ≤ γ`: γ < 1 would prove
//! passivity (the paper's reading), but γ ≥ 1 proves nothing either way, since the tracking and
//! effort rows (and the noise and disturbance columns) share the same γ. And γ < 1 is never
//! reached here: the plant's feedthrough from `a` to `r` is `I` (the devices have mass, so
//! `v(∞) = 0` and `r = a`), and every stabilizing controller gives `S_b(0) = I` (a held position
//! has no velocity), so `γ ≥ ‖S_b‖∞ ≥ 1` for every design. The passive designs sit on the
//! boundary `‖S_b‖∞ = 1`; whether one is passive is decided by
//! [`crate::analysis::passivity`], not by γ.

use std::time::Instant;

use num_complex::Complex64;
use serde::Serialize;

use crate::error::{Result, SynthError};
use crate::hinf::{beta_opt, BetaOptions};
use crate::lti::lft::lft_lower;
use crate::norms::freqresp::ResponseEvaluator;
use crate::norms::hinf::hinf_norm;
use crate::plant::build::{WAVE_INPUTS, WAVE_OUTPUTS};
use crate::plant::{build, PlantConfig, TeleopPlant};
use crate::Ss;

/// One output group of z and a number of it: the H∞ norm of its rows of the closed loop (from
/// every w), or its share at the peak.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelNorm {
    /// The output's name (`z_names`; the wave rows together as `wave_out`).
    pub output: String,
    /// ‖T_{w→output}‖∞, or the share (see where it is used).
    pub hinf: f64,
}

/// A γ-optimal design of the wave-variable plant.
#[derive(Clone, Debug)]
pub struct WaveDesign {
    /// The configuration (with `[passivity] wave_output`).
    pub config: PlantConfig,
    /// Its generalized plant.
    pub plant: TeleopPlant,
    /// The delivered controller (designed at `γ_del = 1/β_del`).
    pub controller: Ss,
    /// γ_opt = 1/β_opt: the smallest achievable ‖T_zw‖∞ (to the β iteration's tolerance).
    pub gamma: f64,
    /// ‖F_l(P, K)‖∞ of the delivered controller, recomputed (≤ γ_opt/0.98).
    pub closed_loop_hinf: f64,
    /// Where it peaks, rad/s.
    pub peak_rad_s: f64,
    /// The norm of each output row (from every w), the configured errors first, then the two
    /// wave rows together as `wave_out`.
    pub channels: Vec<ChannelNorm>,
    /// The share of each output group (as `channels`) in `|u|²` of the worst-case output
    /// direction `u` at the peak (top left singular vector of `F_l(P,K)(j ω_peak)`); sums to 1.
    pub peak_shares: Vec<ChannelNorm>,
    /// The binding output: the group with the largest share at the peak.
    pub binding: String,
    /// ‖T_{a→r}‖∞: the scattering matrix in the synthesis loop.
    pub scattering_hinf: f64,
    /// Wall time of the plant build and the synthesis, s.
    pub seconds: f64,
}

/// Relative tolerance of the norms computed here.
const NORM_TOL: f64 = 1e-8;

/// Build the wave plant of `config` and synthesize its γ-optimal controller (delivered at the
/// back-off of `opts`).
pub fn wave_design(config: &PlantConfig, opts: &BetaOptions) -> Result<WaveDesign> {
    if config.wave_impedance_n_s_per_m().is_none() {
        return Err(SynthError::InvalidArgument(format!(
            "wave design of \"{}\": the configuration has no [passivity] wave_output",
            config.name
        )));
    }
    let t0 = Instant::now();
    let plant = build(config)?;
    let phi: Vec<usize> = (0..plant.z_names.len()).collect();
    let sol = beta_opt(&plant.plant, plant.nmeas, plant.ncon, &phi, opts)?;
    let cl = lft_lower(&plant.plant, &sol.controller, plant.nmeas, plant.ncon)?;
    let norm = hinf_norm(&cl, NORM_TOL)?;
    let channels = channel_norms(&plant, &cl)?;
    let peak_shares = peak_shares(&plant, &cl, norm.peak_frequency_rad_s)?;
    let binding = peak_shares
        .iter()
        .fold(None::<&ChannelNorm>, |best, c| match best {
            Some(b) if b.hinf >= c.hinf => Some(b),
            _ => Some(c),
        })
        .map(|c| c.output.clone())
        .unwrap_or_default();
    let rows = indices(&plant.z_names, &WAVE_OUTPUTS)?;
    let cols = indices(&plant.w_names, &WAVE_INPUTS)?;
    let scattering_hinf = hinf_norm(&cl.select(&rows, &cols)?, NORM_TOL)?.norm;
    Ok(WaveDesign {
        config: config.clone(),
        controller: sol.controller,
        gamma: 1.0 / sol.beta,
        closed_loop_hinf: norm.norm,
        peak_rad_s: norm.peak_frequency_rad_s,
        channels,
        peak_shares,
        binding,
        scattering_hinf,
        seconds: t0.elapsed().as_secs_f64(),
        plant,
    })
}

/// The output groups: each configured error alone, the wave rows together.
fn groups(plant: &TeleopPlant) -> Result<Vec<(String, Vec<usize>)>> {
    let waves = indices(&plant.z_names, &WAVE_OUTPUTS)?;
    let mut out: Vec<(String, Vec<usize>)> = plant
        .z_names
        .iter()
        .enumerate()
        .filter(|(i, _)| !waves.contains(i))
        .map(|(i, n)| (n.clone(), vec![i]))
        .collect();
    out.push(("wave_out".into(), waves));
    Ok(out)
}

/// The share of each group in the worst-case output direction at `w_rad_s` (∞: the D matrix).
fn peak_shares(plant: &TeleopPlant, cl: &Ss, w_rad_s: f64) -> Result<Vec<ChannelNorm>> {
    let t = if w_rad_s.is_finite() {
        ResponseEvaluator::new(cl)?.eval(w_rad_s)?
    } else {
        cl.d().map(|v| Complex64::new(v, 0.0))
    };
    let svd = t.svd(true, false);
    let u = svd
        .u
        .ok_or_else(|| SynthError::Singular("SVD of the closed loop at its peak".into()))?;
    let top = svd
        .singular_values
        .iter()
        .enumerate()
        .fold(
            (0, f64::NEG_INFINITY),
            |b, (i, &s)| if s > b.1 { (i, s) } else { b },
        )
        .0;
    Ok(groups(plant)?
        .into_iter()
        .map(|(output, rows)| ChannelNorm {
            output,
            hinf: rows.iter().map(|&i| u[(i, top)].norm_sqr()).sum(),
        })
        .collect())
}

/// The norm of every configured error's row, and of the two wave rows together.
fn channel_norms(plant: &TeleopPlant, cl: &Ss) -> Result<Vec<ChannelNorm>> {
    let all_w: Vec<usize> = (0..plant.w_names.len()).collect();
    groups(plant)?
        .into_iter()
        .map(|(output, rows)| {
            let hinf = hinf_norm(&cl.select(&rows, &all_w)?, NORM_TOL)?.norm;
            Ok(ChannelNorm { output, hinf })
        })
        .collect()
}

/// Positions of `wanted` in `names`; an error names a missing one.
fn indices(names: &[String], wanted: &[&str]) -> Result<Vec<usize>> {
    wanted
        .iter()
        .map(|w| {
            names
                .iter()
                .position(|n| n == w)
                .ok_or_else(|| SynthError::InvalidArgument(format!("the plant has no signal {w}")))
        })
        .collect()
}
