//! The design pipeline (see the module above).

use std::time::Instant;

use crate::discretize::tustin::tustin;
use crate::error::{Result, SynthError};
use crate::hinf::beta::scale_outputs;
use crate::hinf::{beta_opt, BetaOptions, BetaSolution};
use crate::lti::lft::lft_lower;
use crate::lti::structure::poles;
use crate::norms::hinf::hinf_norm;
use crate::plant::{build, Delay, DelayVariation, PlantConfig, TeleopPlant};
use crate::reduce::balred::balanced_truncation;
use crate::{DSs, Ss};

/// Choices of a design run.
#[derive(Clone, Debug)]
pub struct DesignOptions {
    /// Control period for the Tustin discretization, in s (default 1 ms, the sites' period).
    pub ts_s: f64,
    /// Override the plant's one-way delay (both directions), with this Padé order.
    pub delay_override: Option<(f64, usize)>,
    /// Override the plant's delay variation (`plant.delay.variation`).
    pub delay_variation: Option<DelayVariation>,
    /// Reduce the controller to this order by balanced truncation.
    pub reduce_order: Option<usize>,
    /// β iteration options (tolerance, back-off).
    pub beta: BetaOptions,
}

impl Default for DesignOptions {
    fn default() -> Self {
        Self {
            ts_s: 1e-3,
            delay_override: None,
            delay_variation: None,
            reduce_order: None,
            beta: BetaOptions::default(),
        }
    }
}

/// What a design produced.
#[derive(Clone, Debug)]
pub struct Design {
    /// The configuration actually used (after any delay override).
    pub config: PlantConfig,
    /// The generalized plant.
    pub plant: TeleopPlant,
    /// The β iteration's result (its controller is the full-order one).
    pub beta: BetaSolution,
    /// The delivered continuous controller (reduced when asked).
    pub controller: Ss,
    /// Its Tustin discretization at `ts_s`.
    pub discrete: DSs,
    /// ‖[β_del T_zw(φ); T_zw(φ̄)]‖∞ with the delivered continuous controller.
    pub gamma: f64,
    /// With a delay variation: ‖T_ẑŵ‖∞ from the variation inputs to the variation outputs
    /// with the delivered controller; below 1 the loop is stable for every delay sequence of
    /// the range (the small-gain test of [`crate::plant::delay_variation`]).
    pub variation_gain: Option<f64>,
    /// Hankel singular values of the full controller's stable part, when reduced.
    pub hankel_singular_values: Option<Vec<f64>>,
    /// Balanced-truncation error bound on the controller, when reduced.
    pub reduction_error_bound: Option<f64>,
    /// Wall time of the plant build, β iteration and the rest, in s.
    pub seconds: DesignTimings,
}

/// Where the time went.
#[derive(Clone, Copy, Debug, Default)]
pub struct DesignTimings {
    /// Building the plant.
    pub plant_s: f64,
    /// The β iteration with its controller.
    pub beta_s: f64,
    /// Reduction, verification and discretization.
    pub finish_s: f64,
}

fn apply_delay_override(config: &mut PlantConfig, delay: Option<(f64, usize)>) -> Result<()> {
    if let Some((delay_s, pade_order)) = delay {
        if !(delay_s.is_finite() && delay_s >= 0.0) {
            return Err(SynthError::InvalidArgument(format!(
                "delay must be ≥ 0 s, got {delay_s}"
            )));
        }
        if delay_s > 0.0 && pade_order == 0 {
            return Err(SynthError::InvalidArgument(
                "a non-zero delay needs a Padé order ≥ 1".into(),
            ));
        }
        let d = Delay {
            delay_s,
            pade_order: if delay_s > 0.0 { pade_order } else { 0 },
        };
        config.delay.master_to_slave = d;
        config.delay.slave_to_master = d;
    }
    Ok(())
}

/// ‖T_ẑŵ‖∞ of the delay-variation channels in `cl`, the loop [`verify`] closed (`None`
/// without a variation). Those channels are outside φ, so β's scaling left them as they are.
fn variation_gain(plant: &TeleopPlant, cl: &Ss) -> Result<Option<f64>> {
    let pick = |names: &[String], prefix: &str| -> Vec<usize> {
        names
            .iter()
            .enumerate()
            .filter(|(_, n)| n.starts_with(prefix))
            .map(|(i, _)| i)
            .collect()
    };
    let (zs, ws) = (
        pick(&plant.z_names, "delay_variation_"),
        pick(&plant.w_names, "dv_"),
    );
    if zs.is_empty() {
        return Ok(None);
    }
    Ok(Some(hinf_norm(&cl.select(&zs, &ws)?, 1e-8)?.norm))
}

/// Stability margin and scaled norm of the loop closed with `k`; returns the norm and the
/// scaled closed loop.
fn verify(plant: &TeleopPlant, beta: f64, k: &Ss) -> Result<(f64, Ss)> {
    let scaled = scale_outputs(&plant.plant, &plant.phi, beta)?;
    let cl = lft_lower(&scaled, k, plant.nmeas, plant.ncon)?;
    let abscissa = poles(&cl)?
        .iter()
        .map(|p| p.re)
        .fold(f64::NEG_INFINITY, f64::max);
    if abscissa >= 0.0 {
        return Err(SynthError::Unstable(format!(
            "the controller of order {} does not stabilize the plant (closed-loop pole at Re = {abscissa:e}); \
             choose a higher --reduce-order or none",
            k.nstates()
        )));
    }
    Ok((hinf_norm(&cl, 1e-8)?.norm, cl))
}

/// Run the pipeline.
pub fn design(config: &PlantConfig, opts: &DesignOptions) -> Result<Design> {
    if config.wave_impedance_n_s_per_m().is_some() {
        return Err(SynthError::InvalidArgument(format!(
            "\"{}\" has [passivity] wave_output: its unweighted wave rows make every β's norm \
             ≥ 1 (S(0) = I), so the β iteration cannot run; design it with \
             design::wave::wave_design (teleop-synth passivity)",
            config.name
        )));
    }
    let mut config = config.clone();
    apply_delay_override(&mut config, opts.delay_override)?;
    if let Some(v) = opts.delay_variation {
        v.validate("delay variation")?;
        config.delay.variation = Some(v);
    }
    let t0 = Instant::now();
    let plant = build(&config)?;
    let t1 = Instant::now();
    let beta = beta_opt(
        &plant.plant,
        plant.nmeas,
        plant.ncon,
        &plant.phi,
        &opts.beta,
    )?;
    let t2 = Instant::now();
    let (controller, hsv, bound) = match opts.reduce_order {
        Some(r) if r < beta.controller.nstates() => {
            let red = balanced_truncation(&beta.controller, r)?;
            (
                red.system,
                Some(red.hankel_singular_values),
                Some(red.error_bound),
            )
        }
        _ => (beta.controller.clone(), None, None),
    };
    let (gamma, closed_loop) = verify(&plant, beta.backed_off_beta, &controller)?;
    let variation_gain = variation_gain(&plant, &closed_loop)?;
    let discrete = tustin(&controller, opts.ts_s, None)?;
    let seconds = DesignTimings {
        plant_s: (t1 - t0).as_secs_f64(),
        beta_s: (t2 - t1).as_secs_f64(),
        finish_s: t2.elapsed().as_secs_f64(),
    };
    Ok(Design {
        config,
        plant,
        beta,
        controller,
        discrete,
        gamma,
        variation_gain,
        hankel_singular_values: hsv,
        reduction_error_bound: bound,
        seconds,
    })
}
