//! The β iteration of Yan & Salcudean (1996), eq. (11): the largest β for which some
//! controller achieves
//!
//! ```text
//!   ‖ [ β T_zw(φ) ; T_zw(φ̄) ] ‖∞ ≤ 1,
//! ```
//!
//! where φ is a set of error outputs (the paper iterates on force tracking and kinematic
//! correspondence) and φ̄ the rest. Scaling the rows φ of C1, D11 and D12 by β gives a plant
//! P_β whose optimal γ, γ_opt(β), is nondecreasing in β (scaling outputs up never makes the
//! problem easier), so β_opt = sup{β : γ_opt(β) < 1} is found by bracketing and bisection on
//! β, each step one feasibility test of Zhou, Doyle & Glover (1996), Thm 17.1 at γ = 1 — two
//! Riccati solves, not a full γ optimisation. (When φ holds every output, β_opt = 1/γ_opt, as
//! the paper remarks.)
//!
//! **Back-off.** The controller is then designed at β_del = (1 − back_off)·β_opt, γ = 1, not at
//! β_opt itself. At the feasibility edge the central controller is nearly singular: one of
//! Y∞, X∞ or I − γ⁻²X∞Y∞ is about to lose definiteness, so Z∞ = (I − γ⁻²Y∞X∞)⁻¹ and the
//! controller gains blow up and its poles approach the imaginary axis or infinity — a
//! controller that is useless to discretize and run. A back-off of 2% (the default) costs 2% of
//! β but puts the design well inside the feasible set, where the controller is well
//! conditioned; it is reported as [`BetaSolution::backed_off_beta`].

use super::hinfsyn::{design_and_verify, prepare, Check, HinfOptions};
use super::riccati_pair::GammaTest;
use crate::error::{NumericsError, Result};
use crate::Ss;

/// Options of [`beta_opt`].
#[derive(Clone, Debug)]
pub struct BetaOptions {
    /// Relative tolerance of the β bisection (default 1e-4).
    pub rel_tol: f64,
    /// Fraction of β_opt given up for a well-conditioned controller (default 0.02; see the
    /// module documentation).
    pub back_off: f64,
    /// First β of the bracket search (default 1).
    pub beta_init: f64,
    /// Smallest β tried before declaring the problem infeasible (default 1e-9).
    pub beta_min: f64,
    /// Largest β tried (default 1e9): feasible there means φ barely matters, an error.
    pub beta_max: f64,
    /// Cap on the number of β tests (default 200).
    pub max_iterations: usize,
    /// Tolerances of each feasibility test and of the final verification (its `rel_tol`,
    /// `gamma_*` and `max_iterations` are not used).
    pub hinf: HinfOptions,
}

impl Default for BetaOptions {
    fn default() -> Self {
        Self {
            rel_tol: 1e-4,
            back_off: 0.02,
            beta_init: 1.0,
            beta_min: 1e-9,
            beta_max: 1e9,
            max_iterations: 200,
            hinf: HinfOptions::default(),
        }
    }
}

/// One β tried.
#[derive(Clone, Debug, PartialEq)]
pub struct BetaTrial {
    /// The β.
    pub beta: f64,
    /// `None` when feasible at γ = 1, else the condition that failed.
    pub infeasible: Option<String>,
}

/// The result of [`beta_opt`].
#[derive(Clone, Debug)]
pub struct BetaSolution {
    /// β_opt: the largest β found feasible (the lower end of the final bracket).
    pub beta: f64,
    /// The smallest β found infeasible (β_opt ≤ it, within `rel_tol`).
    pub beta_upper: f64,
    /// β_del = (1 − back_off)·β_opt, at which the controller was designed.
    pub backed_off_beta: f64,
    /// ‖[β_del T_zw(φ); T_zw(φ̄)]‖∞ achieved by the delivered controller (≤ 1).
    pub gamma_at_delivered: f64,
    /// The delivered controller, `u = K y`, for the unscaled plant's inputs and outputs.
    pub controller: Ss,
    /// ρ(X∞Y∞) at β_del, γ = 1.
    pub rho_ratio: f64,
    /// max Re λ of the delivered closed loop (< 0).
    pub closed_loop_spectral_abscissa: f64,
    /// Every β tried, in order.
    pub trials: Vec<BetaTrial>,
}

/// The plant with rows `phi` of C and D (error outputs) multiplied by `beta`.
pub fn scale_outputs(plant: &Ss, phi: &[usize], beta: f64) -> Result<Ss> {
    let (mut c, mut d) = (plant.c().clone(), plant.d().clone());
    for &i in phi {
        c.row_mut(i).scale_mut(beta);
        d.row_mut(i).scale_mut(beta);
    }
    Ss::new(plant.a().clone(), plant.b().clone(), c, d)
}

/// The β problem: plant, partition, φ and options.
struct Problem<'a> {
    plant: &'a Ss,
    nmeas: usize,
    ncon: usize,
    phi: &'a [usize],
    opts: &'a BetaOptions,
    trials: Vec<BetaTrial>,
}

impl Problem<'_> {
    /// Feasibility at γ = 1 of the plant scaled by `beta`.
    fn feasible(&mut self, beta: f64) -> Result<bool> {
        if self.trials.len() >= self.opts.max_iterations {
            return Err(NumericsError::NoConvergence {
                algorithm: "β bisection",
                iterations: self.opts.max_iterations,
                context: "beta_opt's search for the largest feasible β".into(),
            });
        }
        let scaled = scale_outputs(self.plant, self.phi, beta)?;
        let prep = prepare(&scaled, self.nmeas, self.ncon, &self.opts.hinf, false)?;
        let verdict = prep.data.test(1.0, self.opts.hinf.pair_tolerances())?;
        let infeasible = match verdict {
            GammaTest::Feasible(_) => None,
            GammaTest::Infeasible(why) => Some(why.to_string()),
        };
        let ok = infeasible.is_none();
        self.trials.push(BetaTrial { beta, infeasible });
        Ok(ok)
    }

    /// `lo` feasible, `hi` infeasible, `hi/lo ≤ 2`, by doubling or halving from `beta_init`.
    fn bracket(&mut self) -> Result<(f64, f64)> {
        let o = self.opts;
        let b0 = o.beta_init;
        if self.feasible(b0)? {
            let mut lo = b0;
            loop {
                let cand = 2.0 * lo;
                if cand > o.beta_max {
                    return Err(NumericsError::InvalidArgument(format!(
                        "β iteration: still feasible at β = {cand:e} > beta_max = {:e}; the \
                         outputs φ do not constrain the design",
                        o.beta_max
                    )));
                }
                if !self.feasible(cand)? {
                    return Ok((lo, cand));
                }
                lo = cand;
            }
        }
        let mut hi = b0;
        loop {
            let cand = 0.5 * hi;
            if cand < o.beta_min {
                let last = self
                    .trials
                    .last()
                    .and_then(|t| t.infeasible.clone())
                    .unwrap_or_default();
                return Err(NumericsError::Infeasible {
                    gamma: 1.0,
                    reason: format!(
                        "no β ≥ beta_min = {:e} admits ‖[β T_zw(φ); T_zw(φ̄)]‖∞ < 1 (at β = {hi:e}: {last})",
                        o.beta_min
                    ),
                });
            }
            if self.feasible(cand)? {
                return Ok((cand, hi));
            }
            hi = cand;
        }
    }
}

fn validate(plant: &Ss, nmeas: usize, phi: &[usize], opts: &BetaOptions) -> Result<()> {
    let p1 = plant.noutputs().saturating_sub(nmeas);
    if phi.is_empty() {
        return Err(NumericsError::InvalidArgument(
            "β iteration needs at least one output index in φ".into(),
        ));
    }
    for (k, &i) in phi.iter().enumerate() {
        if i >= p1 {
            return Err(NumericsError::InvalidArgument(format!(
                "φ[{k}] = {i} is not an error output (there are {p1}: indices 0..{p1})"
            )));
        }
        if phi[..k].contains(&i) {
            return Err(NumericsError::InvalidArgument(format!(
                "φ lists output {i} twice"
            )));
        }
    }
    let fine = |v: f64| v.is_finite() && v > 0.0;
    let ok = fine(opts.rel_tol)
        && fine(opts.beta_init)
        && fine(opts.beta_min)
        && opts.beta_max.is_finite()
        && opts.beta_max > opts.beta_min
        && (0.0..1.0).contains(&opts.back_off);
    if !ok {
        return Err(NumericsError::InvalidArgument(format!(
            "BetaOptions: need rel_tol, beta_init, beta_min > 0, beta_max > beta_min and \
             0 ≤ back_off < 1, got {opts:?}"
        )));
    }
    Ok(())
}

/// The largest β (to `opts.rel_tol`) such that a stabilizing controller achieves
/// ‖[β T_zw(φ); T_zw(φ̄)]‖∞ < 1 for `plant` (inputs `[w; u]`, outputs `[z; y]`, `u = K y`),
/// and the controller designed at β_del = (1 − back_off)·β, γ = 1, verified on the scaled
/// plant. `phi` holds indices of error outputs z.
pub fn beta_opt(
    plant: &Ss,
    nmeas: usize,
    ncon: usize,
    phi: &[usize],
    opts: &BetaOptions,
) -> Result<BetaSolution> {
    validate(plant, nmeas, phi, opts)?;
    // The assumptions do not depend on β > 0 (row scaling of [C1 D12] keeps every rank).
    prepare(plant, nmeas, ncon, &opts.hinf, true)?;
    let mut pb = Problem {
        plant,
        nmeas,
        ncon,
        phi,
        opts,
        trials: Vec::new(),
    };
    let (mut lo, mut hi) = pb.bracket()?;
    while hi - lo > opts.rel_tol * lo {
        let mid = (lo * hi).sqrt();
        if pb.feasible(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    deliver(&mut pb, lo, hi)
}

/// Design and verify the controller at β_del = (1 − back_off)·β_opt; if the check fails, back
/// off by the same factor again (at most three times).
fn deliver(pb: &mut Problem<'_>, beta: f64, beta_upper: f64) -> Result<BetaSolution> {
    const MAX_EXTRA_BACKOFFS: i32 = 3;
    let o = pb.opts;
    let mut last = String::new();
    for k in 1..=(1 + MAX_EXTRA_BACKOFFS) {
        let beta_del = beta * (1.0 - o.back_off).powi(k);
        let scaled = scale_outputs(pb.plant, pb.phi, beta_del)?;
        let prep = prepare(&scaled, pb.nmeas, pb.ncon, &o.hinf, false)?;
        let pair = match prep.data.test(1.0, o.hinf.pair_tolerances())? {
            GammaTest::Feasible(p) => prep.data.refine(&p)?,
            GammaTest::Infeasible(why) => {
                last = format!("β_del = {beta_del}: {why}");
                continue;
            }
        };
        match design_and_verify(&scaled, &prep, &pair, o.hinf.norm_rel_tol)? {
            Check::Passed(v) if v.closed_loop_hinf <= 1.0 + o.hinf.rel_tol => {
                return Ok(BetaSolution {
                    beta,
                    beta_upper,
                    backed_off_beta: beta_del,
                    gamma_at_delivered: v.closed_loop_hinf,
                    controller: v.controller,
                    rho_ratio: pair.rho_ratio,
                    closed_loop_spectral_abscissa: v.spectral_abscissa,
                    trials: std::mem::take(&mut pb.trials),
                });
            }
            Check::Passed(v) => {
                last = format!(
                    "β_del = {beta_del}: closed-loop norm {}",
                    v.closed_loop_hinf
                );
            }
            Check::Failed(why) => last = format!("β_del = {beta_del}: {why}"),
        }
    }
    Err(NumericsError::Infeasible {
        gamma: 1.0,
        reason: format!(
            "β_opt = {beta}, but no backed-off design passed verification; last: {last}"
        ),
    })
}
