//! The γ iteration: bracket γ_opt, then narrow the bracket to a relative tolerance by
//! safeguarded interpolation on the coupling condition and bisection (Doyle, Glover,
//! Khargonekar & Francis 1989, §V; Zhou, Doyle & Glover 1996, §16.9; SLICOT SB10AD, JOB = 1
//! bisects).
//!
//! Feasibility is monotone in γ (every γ above γ_opt is feasible), so a bracket
//! `lo < γ_opt ≤ hi` with `lo` infeasible and `hi` feasible is narrowed by testing its geometric
//! mean or at an interpolated point (see `narrow`). The bracket starts at the Glover–Doyle D11
//! bound (below which nothing is feasible) and an upper end found by doubling (or halving down
//! from a feasible first guess). SB10AD bisects on an absolute scale from the caller's γ to 0;
//! here the tolerance is relative, so the count of Riccati solves does not depend on the
//! plant's scaling. Bisection alone needs `log2(ln(hi/lo) / rel_tol)` tests after bracketing
//! (20 for a factor-2 bracket at 1e-6); the interpolation steps need far fewer where the
//! coupling condition sets the edge (10–14 tests in all on the reference plants, against 22
//! for bisection on κ₁), and the safeguard caps the worst case at about three times the
//! bisection count.

use super::riccati_pair::{GammaTest, Infeasibility, PairTolerances, RiccatiData, RiccatiPair};
use crate::error::{NumericsError, Result};

/// The largest γ ever tried: far beyond any meaningful design, and safe to square.
const GAMMA_CEILING: f64 = 1e150;

/// Settings of the search.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SearchOptions {
    /// Stop when `hi − lo ≤ rel_tol · hi`.
    pub rel_tol: f64,
    /// The first γ to try; `None` picks `max(1, 2·bound)`.
    pub gamma_init: Option<f64>,
    /// The largest γ to try; `None` for no limit (other than a ceiling of 1e150).
    pub gamma_max: Option<f64>,
    /// Cap on the number of γ tests.
    pub max_iterations: usize,
    /// Tolerances of each test.
    pub tol: PairTolerances,
}

/// The verdict at one γ.
#[derive(Clone, Debug, PartialEq)]
pub enum TrialOutcome {
    /// All conditions hold; ρ(XY)/γ² as computed.
    Feasible {
        /// ρ(X∞Y∞)/γ².
        rho_ratio: f64,
    },
    /// The first condition that failed.
    Infeasible(Infeasibility),
}

/// One γ tried by the search.
#[derive(Clone, Debug, PartialEq)]
pub struct GammaTrial {
    /// The γ.
    pub gamma: f64,
    /// What the tests said.
    pub outcome: TrialOutcome,
}

/// The narrowed bracket and the Riccati pair at its upper end.
#[derive(Clone, Debug)]
pub(crate) struct SearchResult {
    /// Largest γ known infeasible (or the D11 bound).
    pub lower: f64,
    /// Smallest γ known feasible.
    pub upper: f64,
    /// The pair at `upper`.
    pub pair: RiccatiPair,
    /// Every γ tried, in order.
    pub trials: Vec<GammaTrial>,
}

/// The search state: trials so far and the running bracket.
struct Search<'a> {
    data: &'a RiccatiData,
    opts: &'a SearchOptions,
    trials: Vec<GammaTrial>,
}

impl Search<'_> {
    /// Test one γ, recording it; `Err` when the iteration cap is exhausted.
    fn test(&mut self, gamma: f64) -> Result<GammaTest> {
        if self.trials.len() >= self.opts.max_iterations {
            return Err(NumericsError::NoConvergence {
                algorithm: "γ bisection",
                iterations: self.opts.max_iterations,
                context: "hinfsyn's search for the least feasible γ".into(),
            });
        }
        let verdict = self.data.test(gamma, self.opts.tol)?;
        let outcome = match &verdict {
            GammaTest::Feasible(pair) => TrialOutcome::Feasible {
                rho_ratio: pair.rho_ratio,
            },
            GammaTest::Infeasible(why) => TrialOutcome::Infeasible(why.clone()),
        };
        self.trials.push(GammaTrial { gamma, outcome });
        Ok(verdict)
    }
}

/// Find `lo < γ_opt ≤ hi` with `hi − lo ≤ rel_tol · hi` and the pair at `hi`.
///
/// Returns `NumericsError::Infeasible` naming the failed condition when even `gamma_max` is
/// infeasible.
pub(crate) fn search(data: &RiccatiData, opts: &SearchOptions) -> Result<SearchResult> {
    let bound = data.gamma_lower_bound;
    let cap = opts.gamma_max.unwrap_or(GAMMA_CEILING).min(GAMMA_CEILING);
    if cap.is_nan() || cap <= bound {
        return Err(NumericsError::Infeasible {
            gamma: cap,
            reason: Infeasibility::BelowD11Bound { bound }.to_string(),
        });
    }
    let first = opts
        .gamma_init
        .unwrap_or_else(|| (2.0 * bound).max(1.0))
        .min(cap);
    // A first guess at or below the bound is useless: start halfway to the cap instead.
    let first = if first > bound {
        first
    } else {
        0.5 * (bound + cap.min(2.0 * bound + 1.0))
    };
    let mut s = Search {
        data,
        opts,
        trials: Vec::new(),
    };
    let (lo, hi, pair) = bracket(&mut s, first, bound, cap)?;
    let (lo, hi, pair) = narrow(&mut s, lo, hi, pair)?;
    Ok(SearchResult {
        lower: lo,
        upper: hi,
        pair: *pair,
        trials: s.trials,
    })
}

/// The coupling excess `f(γ) = γ²/ρ(X∞Y∞) − 1` recorded for the trial at `gamma`, when that
/// trial got as far as the coupling test (feasible, or infeasible by coupling only).
fn coupling_excess(trials: &[GammaTrial], gamma: f64) -> Option<f64> {
    trials
        .iter()
        .rev()
        .find(|t| t.gamma == gamma)
        .and_then(|t| match t.outcome {
            TrialOutcome::Feasible { rho_ratio }
            | TrialOutcome::Infeasible(Infeasibility::Coupling { rho_ratio }) => {
                Some(excess(rho_ratio))
            }
            TrialOutcome::Infeasible(_) => None,
        })
}

/// `γ²/ρ − 1` from ρ/γ².
fn excess(rho_ratio: f64) -> f64 {
    1.0 / rho_ratio - 1.0
}

/// Narrow `lo < γ_opt ≤ hi` to `hi − lo ≤ rel_tol·hi`.
///
/// Where the edge is set by the coupling condition (both ends got as far as ρ(XY)/γ², the
/// usual case near γ_opt), the excess `f(γ) = γ²/ρ(X∞Y∞) − 1` is smooth, increasing and zero
/// at γ_opt. It is this reciprocal form that is nearly linear: near the γ where X∞ ceases to
/// exist, ρ grows like 1/(γ − γ_X), so γ²/ρ stays tame where ρ/γ² does not. The next γ is then
/// the inverse-quadratic interpolation of f through the two ends and the end replaced last
/// (as in Brent's method), or the secant point of the two ends, kept at least rel_tol·hi/2
/// inside the bracket so that the last steps straddle the root and close it. When lo has no
/// excess (it failed another test: X or Y missing or indefinite), the next γ is `√ρ(hi)`,
/// which lies just below the coupling edge (see `bracket`), if that beats the geometric mean.
/// After two steps that each kept more than half the bracket, one step bisects. Every verdict
/// still comes from the full feasibility test; f only proposes where to test.
fn narrow(
    s: &mut Search<'_>,
    mut lo: f64,
    mut hi: f64,
    mut pair: Box<RiccatiPair>,
) -> Result<(f64, f64, Box<RiccatiPair>)> {
    let tol = s.opts.rel_tol;
    let mut f_lo = coupling_excess(&s.trials, lo);
    let mut f_hi = excess(pair.rho_ratio);
    let mut third: Option<(f64, f64)> = None; // the end replaced last, with its excess
    let mut slow_steps = 0;
    while hi - lo > tol * hi {
        let width = hi - lo;
        let mid = if lo > 0.0 { (lo * hi).sqrt() } else { 0.5 * hi };
        let edge = 0.5 * tol * hi;
        let cand = match f_lo {
            Some(fl) if slow_steps < 2 => {
                let secant = lo + width * fl / (fl - f_hi);
                third
                    .and_then(|t| inverse_quadratic((lo, fl), (hi, f_hi), t))
                    .filter(|&x| x > lo && x < hi)
                    .unwrap_or(secant)
                    .clamp(lo + edge, hi - edge)
            }
            _ => {
                // √ρ(hi) ≤ γ_c: a point just below the coupling edge (see `bracket`).
                let jump = hi * pair.rho_ratio.sqrt() * (1.0 - edge / hi);
                if jump > mid && jump < hi - edge {
                    jump
                } else {
                    mid
                }
            }
        };
        let cand = if cand > lo && cand < hi { cand } else { mid };
        match s.test(cand)? {
            GammaTest::Feasible(p) => {
                third = Some((hi, f_hi));
                f_hi = excess(p.rho_ratio);
                hi = cand;
                pair = p;
            }
            GammaTest::Infeasible(Infeasibility::Coupling { rho_ratio }) => {
                third = f_lo.map(|f| (lo, f));
                f_lo = Some(excess(rho_ratio));
                lo = cand;
            }
            GammaTest::Infeasible(_) => {
                third = None;
                f_lo = None;
                lo = cand;
            }
        }
        // Two steps in a row that kept more than half the bracket: bisect once.
        slow_steps = if hi - lo > 0.5 * width {
            slow_steps + 1
        } else {
            0
        };
        if slow_steps > 2 {
            slow_steps = 0;
        }
    }
    Ok((lo, hi, pair))
}

/// The root of the quadratic in f through three (γ, f) points (inverse quadratic
/// interpolation, as in Brent's method); `None` when two f coincide.
fn inverse_quadratic(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> Option<f64> {
    let ((xa, fa), (xb, fb), (xc, fc)) = (a, b, c);
    let (dab, dac, dbc) = (fa - fb, fa - fc, fb - fc);
    if dab == 0.0 || dac == 0.0 || dbc == 0.0 {
        return None;
    }
    let x = xa * fb * fc / (dab * dac) - xb * fa * fc / (dab * dbc) + xc * fa * fb / (dac * dbc);
    x.is_finite().then_some(x)
}

/// Bracket γ_opt from a first guess: halve down from a feasible guess until a γ fails (or the
/// D11 bound is reached), or double up from an infeasible one until a γ passes (or `cap`).
///
/// The coupling test gives better steps for free. X∞(γ) and Y∞(γ) are nonincreasing in γ
/// where they exist (Zhou, Doyle & Glover 1996, §16.9), so ρ(γ) = ρ(X∞Y∞) is too, and the
/// coupling edge γ_c (where ρ(γ_c) = γ_c²) satisfies `√ρ(γ) ≥ γ_c` for γ < γ_c and
/// `√ρ(γ) ≤ γ_c` for γ > γ_c. So from a γ that failed only the coupling test, `√ρ(γ)` (times
/// 1 + 1e-3) is feasible, and from a feasible γ, `√ρ(γ)` (times 1 − 1e-3) is not. Each such
/// jump is still tested like any other γ.
fn bracket(
    s: &mut Search<'_>,
    first: f64,
    bound: f64,
    cap: f64,
) -> Result<(f64, f64, Box<RiccatiPair>)> {
    const JUMP_MARGIN: f64 = 1e-3;
    match s.test(first)? {
        GammaTest::Feasible(pair) => {
            let (mut hi, mut pair) = (first, pair);
            loop {
                let below_root = hi * pair.rho_ratio.sqrt() * (1.0 - JUMP_MARGIN);
                let cand = (0.5 * hi).max(below_root);
                if cand <= bound {
                    return Ok((bound, hi, pair));
                }
                match s.test(cand)? {
                    GammaTest::Feasible(p) => {
                        hi = cand;
                        pair = p;
                    }
                    GammaTest::Infeasible(_) => return Ok((cand, hi, pair)),
                }
            }
        }
        GammaTest::Infeasible(mut why) => {
            let mut lo = first;
            loop {
                if lo >= cap {
                    return Err(NumericsError::Infeasible {
                        gamma: cap,
                        reason: why.to_string(),
                    });
                }
                let step = match why {
                    Infeasibility::Coupling { rho_ratio } => rho_ratio.sqrt() * (1.0 + JUMP_MARGIN),
                    _ => 2.0,
                };
                let cand = (step.max(1.0 + JUMP_MARGIN) * lo).min(cap);
                match s.test(cand)? {
                    GammaTest::Feasible(p) => return Ok((lo, cand, p)),
                    GammaTest::Infeasible(w) => {
                        why = w;
                        lo = cand;
                    }
                }
            }
        }
    }
}
