//! γ-optimal H∞ output-feedback synthesis, [`hinfsyn`]: the public entry point, built from the
//! steps in the sibling files and ending with a check that recomputes ‖F_l(P, K)‖∞.
//!
//! 1. split the plant ([`super::plant`]) and check the assumptions ([`super::assumptions`]);
//! 2. normalize D12 and D21 once ([`super::normalize`]; Glover & Doyle 1988; SLICOT SB10PD);
//! 3. bisect on γ ([`super::gamma_search`]), each step two Riccati solves and the explicit tests
//!    of Zhou, Doyle & Glover (1996), Thm 17.1 ([`super::riccati_pair`]; SLICOT SB10QD);
//! 4. form the central controller once, at the bisection's upper end ([`super::controller`];
//!    SLICOT SB10RD), undo the scalings and shift the loop for D22 (Safonov, Limebeer & Chiang
//!    1989);
//! 5. verify: the closed loop `F_l(P, K)` must be internally stable and have
//!    ‖F_l(P, K)‖∞ ≤ γ(1 + rel_tol), computed with `norms::hinf::hinf_norm`.
//!
//! If the controller at the very edge of feasibility fails step 5 (it is close to singular
//! there: Z∞ = (I − γ⁻²Y∞X∞)⁻¹ blows up as ρ(X∞Y∞) → γ², giving huge gains and a closed-loop
//! pole racing to −∞, which rounding can push across the axis or inflate the norm with), γ is
//! backed off by factors 1 + 10^(k/2)·rel_tol, k = 1, 2, …, and the design repeated; each
//! back-off and its reason are recorded in [`HinfDiagnostics`]. Before each design the Riccati
//! pair is polished by Newton steps ([`RiccatiData::refine`]).
//!
//! Convention: `u = K y` (positive feedback, as SLICOT and MATLAB); the last `ncon` inputs of
//! the plant are `u` and the last `nmeas` outputs are `y`.

use super::assumptions;
use super::controller::{central_controller, denormalize, shift_d22};
use super::gamma_search::{search, GammaTrial, SearchOptions};
use super::normalize::{normalize, Normalized};
use super::plant::PartitionedPlant;
use super::riccati_pair::{GammaTest, PairTolerances, RiccatiData, RiccatiPair};
use crate::error::{NumericsError, Result};
use crate::linalg::eig::eigenvalues;
use crate::lti::lft::lft_lower;
use crate::norms::hinf::hinf_norm;
use crate::Ss;

/// Options of [`hinfsyn`].
#[derive(Clone, Debug)]
pub struct HinfOptions {
    /// Relative tolerance of the γ bisection (default 1e-6).
    pub rel_tol: f64,
    /// The largest γ to try; `None` for no limit. Infeasible up to it → `NumericsError::Infeasible`.
    pub gamma_max: Option<f64>,
    /// Cap on the number of γ tests (default 200).
    pub max_iterations: usize,
    /// First γ of the bracket search; `None` picks `max(1, 2 × D11 bound)`.
    pub gamma_init: Option<f64>,
    /// Reciprocal condition number below which D12/D21 count as rank deficient (default √ε,
    /// as SLICOT SB10PD).
    pub rank_tol: f64,
    /// X, Y ≥ 0 is accepted when λ_min ≥ −psd_tol·‖·‖ (default 1e-8).
    pub psd_tol: f64,
    /// The coupling test is ρ(XY) < γ²(1 − coupling_margin) (default 1e-10).
    pub coupling_margin: f64,
    /// Tolerance of the stabilizability, detectability and imaginary-axis-zero tests (`None`,
    /// the default: those of `lti::structure`).
    pub structure_tol: Option<f64>,
    /// Relative tolerance of the final H∞-norm computation (default 1e-8).
    pub norm_rel_tol: f64,
    /// How many times to back γ off when the edge controller fails verification (default 8,
    /// i.e. up to 1e4·rel_tol).
    pub max_backoffs: usize,
}

impl Default for HinfOptions {
    fn default() -> Self {
        Self {
            rel_tol: 1e-6,
            gamma_max: None,
            max_iterations: 200,
            gamma_init: None,
            rank_tol: f64::EPSILON.sqrt(),
            psd_tol: 1e-8,
            coupling_margin: 1e-10,
            structure_tol: None,
            norm_rel_tol: 1e-8,
            max_backoffs: 8,
        }
    }
}

/// What the synthesis did, for a user who wants to know how close to the edge the answer is.
#[derive(Clone, Debug, Default)]
pub struct HinfDiagnostics {
    /// Number of γ tests in the search (each two Riccati solves).
    pub iterations: usize,
    /// Every γ tried by the search and its verdict, in order.
    pub trials: Vec<GammaTrial>,
    /// The Glover–Doyle D11 bound max(σ̄[D1111 D1112], σ̄[D1111; D1121]).
    pub gamma_d11_bound: f64,
    /// Final bracket: largest γ found infeasible (or the D11 bound)…
    pub gamma_lower: f64,
    /// …and smallest γ found feasible.
    pub gamma_upper: f64,
    /// Relative residual of the X∞ equation at the delivered γ.
    pub x_residual: f64,
    /// Relative residual of the Y∞ equation at the delivered γ.
    pub y_residual: f64,
    /// ρ(X∞Y∞)/γ² at the delivered γ (< 1).
    pub rho_ratio: f64,
    /// `cond₁(I − γ⁻²Y∞X∞)` at the delivered γ.
    pub z_condition: f64,
    /// max Re λ of the closed-loop A (< 0).
    pub closed_loop_spectral_abscissa: f64,
    /// σ_min/σ_max of D12 and of D21.
    pub d12_rcond: f64,
    /// See `d12_rcond`.
    pub d21_rcond: f64,
    /// Why γ was backed off from the bisection's upper end, one entry per back-off.
    pub backoffs: Vec<String>,
}

/// A γ-optimal controller and its certificate.
#[derive(Clone, Debug)]
pub struct HinfSolution {
    /// The γ the controller was designed at (the bisection's upper end, or backed off).
    pub gamma: f64,
    /// The central controller, `u = K y`.
    pub controller: Ss,
    /// ‖F_l(P, K)‖∞, recomputed (≤ γ(1 + rel_tol)).
    pub closed_loop_hinf: f64,
    /// How it was found.
    pub diagnostics: HinfDiagnostics,
}

/// A controller designed at one γ and checked on the true plant.
#[derive(Clone, Debug)]
pub(crate) struct Verified {
    pub controller: Ss,
    pub closed_loop_hinf: f64,
    pub spectral_abscissa: f64,
    pub z_condition: f64,
}

/// The prepared problem: split, checked and normalized once, reused for every γ (and by the
/// β iteration for every γ = 1 test).
#[derive(Clone, Debug)]
pub(crate) struct Prepared {
    pub partitioned: PartitionedPlant,
    pub normalized: Normalized,
    pub data: RiccatiData,
}

impl HinfOptions {
    fn validate(&self) -> Result<()> {
        let positive = [
            ("rel_tol", self.rel_tol),
            ("rank_tol", self.rank_tol),
            ("norm_rel_tol", self.norm_rel_tol),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(NumericsError::InvalidArgument(format!(
                    "HinfOptions::{name} must be finite and > 0, got {v}"
                )));
            }
        }
        for (name, v) in [
            ("psd_tol", self.psd_tol),
            ("coupling_margin", self.coupling_margin),
            ("structure_tol", self.structure_tol.unwrap_or(0.0)),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(NumericsError::InvalidArgument(format!(
                    "HinfOptions::{name} must be finite and ≥ 0, got {v}"
                )));
            }
        }
        for (name, v) in [
            ("gamma_max", self.gamma_max),
            ("gamma_init", self.gamma_init),
        ] {
            if let Some(g) = v {
                if !(g.is_finite() && g > 0.0) {
                    return Err(NumericsError::InvalidArgument(format!(
                        "HinfOptions::{name} must be finite and > 0, got {g}"
                    )));
                }
            }
        }
        Ok(())
    }

    pub(crate) fn pair_tolerances(&self) -> PairTolerances {
        PairTolerances {
            psd_tol: self.psd_tol,
            coupling_margin: self.coupling_margin,
        }
    }
}

/// Split, check the assumptions, normalize and form the γ-independent Riccati data.
pub(crate) fn prepare(
    plant: &Ss,
    nmeas: usize,
    ncon: usize,
    opts: &HinfOptions,
    check_structure: bool,
) -> Result<Prepared> {
    let partitioned = PartitionedPlant::new(plant, nmeas, ncon)?;
    let normalized = normalize(&partitioned, opts.rank_tol)?;
    if check_structure {
        assumptions::check(&partitioned, opts.structure_tol)?;
    }
    let data = RiccatiData::new(&normalized)?;
    Ok(Prepared {
        partitioned,
        normalized,
        data,
    })
}

/// γ-optimal H∞ synthesis: the smallest γ (to `opts.rel_tol`) for which a stabilizing
/// controller with ‖F_l(P, K)‖∞ < γ exists, and the central controller at it.
///
/// `plant` has inputs `[w; u]` and outputs `[z; y]` with `ncon` controls and `nmeas`
/// measurements last; `u = K y`. Errors: `Assumption` naming the failed assumption
/// (D12/D21 rank, stabilizability, detectability, imaginary-axis zeros), `Infeasible` when no γ
/// up to `opts.gamma_max` works, or numerical failures; never an empty controller.
pub fn hinfsyn(plant: &Ss, nmeas: usize, ncon: usize, opts: &HinfOptions) -> Result<HinfSolution> {
    opts.validate()?;
    let prep = prepare(plant, nmeas, ncon, opts, true)?;
    let sopts = SearchOptions {
        rel_tol: opts.rel_tol,
        gamma_init: opts.gamma_init,
        gamma_max: opts.gamma_max,
        max_iterations: opts.max_iterations,
        tol: opts.pair_tolerances(),
    };
    let found = search(&prep.data, &sopts)?;
    let mut diagnostics = HinfDiagnostics {
        iterations: found.trials.len(),
        trials: found.trials,
        gamma_d11_bound: prep.data.gamma_lower_bound,
        gamma_lower: found.lower,
        gamma_upper: found.upper,
        d12_rcond: prep.normalized.d12_rcond,
        d21_rcond: prep.normalized.d21_rcond,
        ..HinfDiagnostics::default()
    };
    let (pair, verified) = design_with_backoff(plant, &prep, found.pair, opts, &mut diagnostics)?;
    diagnostics.x_residual = pair.x_residual;
    diagnostics.y_residual = pair.y_residual;
    diagnostics.rho_ratio = pair.rho_ratio;
    diagnostics.z_condition = verified.z_condition;
    diagnostics.closed_loop_spectral_abscissa = verified.spectral_abscissa;
    Ok(HinfSolution {
        gamma: pair.gamma,
        controller: verified.controller,
        closed_loop_hinf: verified.closed_loop_hinf,
        diagnostics,
    })
}

/// Design at the pair's γ and verify; on failure back γ off by 1 + 10^(k/2)·rel_tol and retry;
/// once a back-off passes, [`refine_backoff`] narrows the step it took.
pub(crate) fn design_with_backoff(
    plant: &Ss,
    prep: &Prepared,
    pair: RiccatiPair,
    opts: &HinfOptions,
    diagnostics: &mut HinfDiagnostics,
) -> Result<(RiccatiPair, Verified)> {
    let gamma_edge = pair.gamma;
    let mut pair = prep.data.refine(&pair)?;
    let mut k = 0;
    // The γ of the last controller that failed verification.
    let mut failed = gamma_edge;
    loop {
        let failure = match verify_at(plant, prep, &pair, opts)? {
            Ok(v) if k == 0 => return Ok((pair, v)),
            Ok(v) => return refine_backoff(plant, prep, opts, failed, (pair, v), diagnostics),
            Err(failure) => failure,
        };
        diagnostics.backoffs.push(failure.clone());
        failed = pair.gamma;
        k += 1;
        if k > opts.max_backoffs {
            return Err(NumericsError::Infeasible {
                gamma: pair.gamma,
                reason: format!(
                    "the central controller failed verification at every γ tried from {gamma_edge} \
                     ({} back-offs); last: {failure}",
                    opts.max_backoffs
                ),
            });
        }
        let gamma = gamma_edge * (1.0 + backoff_factor(k) * opts.rel_tol);
        if let Some(cap) = opts.gamma_max.filter(|&cap| gamma > cap) {
            return Err(NumericsError::Infeasible {
                gamma: cap,
                reason: format!(
                    "γ = {gamma_edge} passes the Riccati tests but its controller failed \
                     verification ({failure}), and backing off would exceed gamma_max"
                ),
            });
        }
        pair = match prep.data.test(gamma, opts.pair_tolerances())? {
            GammaTest::Feasible(p) => prep.data.refine(&p)?,
            GammaTest::Infeasible(why) => {
                return Err(NumericsError::Infeasible {
                    gamma,
                    reason: format!(
                        "backing off from {gamma_edge} after a failed verification ({failure}), \
                         γ = {gamma} tested infeasible: {why}"
                    ),
                })
            }
        };
    }
}

/// The controller at the pair's γ, if it verifies: a stable closed loop with
/// ‖F_l(P,K)‖∞ ≤ γ(1 + rel_tol); else why not.
fn verify_at(
    plant: &Ss,
    prep: &Prepared,
    pair: &RiccatiPair,
    opts: &HinfOptions,
) -> Result<std::result::Result<Verified, String>> {
    Ok(
        match design_and_verify(plant, prep, pair, opts.norm_rel_tol)? {
            Check::Passed(v) if v.closed_loop_hinf <= pair.gamma * (1.0 + opts.rel_tol) => Ok(v),
            Check::Passed(v) => Err(format!(
                "‖F_l(P,K)‖∞ = {} > γ(1 + {:e}) at γ = {}",
                v.closed_loop_hinf, opts.rel_tol, pair.gamma
            )),
            Check::Failed(why) => Err(format!("{why} at γ = {}", pair.gamma)),
        },
    )
}

/// Bisection steps between the last back-off that failed and the one that passed.
const REFINE_STEPS: usize = 4;

/// Narrows a back-off: between γ_f, whose controller failed verification, and the passed γ_p,
/// [`REFINE_STEPS`] bisections keep the smallest γ whose controller verifies, so the delivered γ
/// lies within (γ_p − γ_f)/16 of the failing one instead of a whole back-off step (×√10) above
/// it. Near an ill-posed optimum (γ in the thousands, an invariant zero close to the axis)
/// verification passes and fails irregularly above the Riccati edge; the answer is never worse
/// than γ_p. Each failing midpoint is recorded as a back-off.
fn refine_backoff(
    plant: &Ss,
    prep: &Prepared,
    opts: &HinfOptions,
    mut failed: f64,
    mut passed: (RiccatiPair, Verified),
    diagnostics: &mut HinfDiagnostics,
) -> Result<(RiccatiPair, Verified)> {
    for _ in 0..REFINE_STEPS {
        let gamma = 0.5 * (failed + passed.0.gamma);
        let GammaTest::Feasible(p) = prep.data.test(gamma, opts.pair_tolerances())? else {
            failed = gamma;
            continue;
        };
        let pair = prep.data.refine(&p)?;
        match verify_at(plant, prep, &pair, opts)? {
            Ok(v) => passed = (pair, v),
            Err(why) => {
                diagnostics.backoffs.push(why);
                failed = gamma;
            }
        }
    }
    Ok(passed)
}

/// The k-th back-off is γ_edge(1 + 10^(k/2)·rel_tol): 3.2, 10, 32, 100, … times the bisection
/// tolerance, gentle enough that a few back-offs keep γ within 1e-4 of the optimum.
fn backoff_factor(k: usize) -> f64 {
    10f64.powf(0.5 * k as f64)
}

/// The verdict of [`design_and_verify`].
pub(crate) enum Check {
    /// Stable closed loop; its norm still has to be compared with γ by the caller.
    Passed(Verified),
    /// Why the controller was rejected.
    Failed(String),
}

/// Form the controller for the true plant at the pair's γ and check the closed loop: internal
/// stability, then its H∞ norm (the answer verifies itself).
pub(crate) fn design_and_verify(
    plant: &Ss,
    prep: &Prepared,
    pair: &RiccatiPair,
    norm_rel_tol: f64,
) -> Result<Check> {
    let central = match central_controller(&prep.normalized, pair) {
        Ok(c) => c,
        Err(NumericsError::Singular(why)) => return Ok(Check::Failed(why)),
        Err(e) => return Err(e),
    };
    let k_hat = denormalize(&central.k, &prep.normalized)?;
    let controller = match shift_d22(&k_hat, &prep.partitioned.d22) {
        Ok(k) => k,
        Err(NumericsError::Singular(why)) => return Ok(Check::Failed(why)),
        Err(e) => return Err(e),
    };
    let (p2, m2) = (prep.partitioned.p2(), prep.partitioned.m2());
    let cl = match lft_lower(plant, &controller, p2, m2) {
        Ok(cl) => cl,
        Err(e @ NumericsError::Singular(_)) => return Ok(Check::Failed(e.to_string())),
        Err(e) => return Err(e),
    };
    // An edge controller can be so badly scaled that the eigensolver gives up on the closed
    // loop: that is a reason to back off, not to fail the synthesis.
    let spectral_abscissa = match eigenvalues(cl.a()) {
        Ok(l) => l.iter().fold(f64::NEG_INFINITY, |m, l| m.max(l.re)),
        Err(e @ NumericsError::NoConvergence { .. }) => return Ok(Check::Failed(e.to_string())),
        Err(e) => return Err(e),
    };
    if spectral_abscissa.is_nan() || spectral_abscissa >= 0.0 {
        return Ok(Check::Failed(format!(
            "closed loop not internally stable (max Re λ = {spectral_abscissa:e})"
        )));
    }
    // A closed loop so badly scaled that a pole is zero to rounding relative to ‖A‖ (an edge
    // controller's gains in the 1e6s) fails the frequency-response solve: back off too.
    let closed_loop_hinf = match hinf_norm(&cl, norm_rel_tol) {
        Ok(h) => h.norm,
        Err(
            e @ (NumericsError::NoConvergence { .. }
            | NumericsError::Unstable(_)
            | NumericsError::Singular(_)),
        ) => return Ok(Check::Failed(e.to_string())),
        Err(e) => return Err(e),
    };
    Ok(Check::Passed(Verified {
        controller,
        closed_loop_hinf,
        spectral_abscissa,
        z_condition: central.z_condition,
    }))
}
