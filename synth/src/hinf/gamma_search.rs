//! The γ iteration: bracket γ_opt, then bisect to a relative tolerance (Doyle, Glover,
//! Khargonekar & Francis 1989, §V; Zhou, Doyle & Glover 1996, §16.9; SLICOT SB10AD, JOB = 1).
//!
//! Feasibility is monotone in γ (every γ above γ_opt is feasible), so a bracket
//! `lo < γ_opt ≤ hi` with `lo` infeasible and `hi` feasible is narrowed by testing its geometric
//! mean. The bracket starts at the Glover–Doyle D11 bound (below which nothing is feasible) and
//! an upper end found by doubling (or halving down from a feasible first guess). SB10AD bisects
//! on an absolute scale from the caller's γ to 0; here the tolerance is relative, so the count
//! of Riccati solves does not depend on the plant's scaling: about
//! `log2(ln(hi/lo) / rel_tol)` tests after bracketing (20 for a factor-2 bracket at 1e-6).

use super::riccati_pair::{GammaTest, Infeasibility, PairTolerances, RiccatiData, RiccatiPair};
use crate::error::{Result, SynthError};

/// The largest γ ever tried: far beyond any meaningful design, and safe to square.
const GAMMA_CEILING: f64 = 1e150;

/// Settings of the search.
#[derive(Clone, Copy, Debug)]
pub struct SearchOptions {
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
pub struct SearchResult {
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
            return Err(SynthError::NoConvergence {
                algorithm: "γ bisection",
                iterations: self.opts.max_iterations,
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
/// Returns `SynthError::Infeasible` naming the failed condition when even `gamma_max` is
/// infeasible.
pub fn search(data: &RiccatiData, opts: &SearchOptions) -> Result<SearchResult> {
    let bound = data.gamma_lower_bound;
    let cap = opts.gamma_max.unwrap_or(GAMMA_CEILING).min(GAMMA_CEILING);
    if cap.is_nan() || cap <= bound {
        return Err(SynthError::Infeasible {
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
    let (mut lo, mut hi, mut pair) = bracket(&mut s, first, bound, cap)?;
    while hi - lo > opts.rel_tol * hi {
        let mid = if lo > 0.0 { (lo * hi).sqrt() } else { 0.5 * hi };
        match s.test(mid)? {
            GammaTest::Feasible(p) => {
                hi = mid;
                pair = p;
            }
            GammaTest::Infeasible(_) => lo = mid,
        }
    }
    Ok(SearchResult {
        lower: lo,
        upper: hi,
        pair: *pair,
        trials: s.trials,
    })
}

/// Bracket γ_opt from a first guess: halve down from a feasible guess until a γ fails (or the
/// D11 bound is reached), or double up from an infeasible one until a γ passes (or `cap`).
fn bracket(
    s: &mut Search<'_>,
    first: f64,
    bound: f64,
    cap: f64,
) -> Result<(f64, f64, Box<RiccatiPair>)> {
    match s.test(first)? {
        GammaTest::Feasible(pair) => {
            let (mut hi, mut pair) = (first, pair);
            loop {
                let cand = 0.5 * hi;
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
                    return Err(SynthError::Infeasible {
                        gamma: cap,
                        reason: why.to_string(),
                    });
                }
                let cand = (2.0 * lo).min(cap);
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
