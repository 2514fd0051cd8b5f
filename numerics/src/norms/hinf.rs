//! The H∞ norm ‖G‖∞ = sup_ω σ̄(G(jω)) of a stable system, and the frequency where it peaks.
//!
//! The two-step iteration of Bruinsma, N. A. & Steinbuch, M. (1990), "A fast algorithm to
//! compute the H∞-norm of a transfer function matrix", Systems & Control Letters 14, 287–293,
//! built on the Hamiltonian test of Boyd, S. & Balakrishnan, V. (1990), "A regularity result for
//! the singular values of a transfer matrix and a quadratically convergent algorithm for
//! computing its L∞-norm", Systems & Control Letters 15, 1–7 (and Boyd, Balakrishnan & Kabamba
//! 1989, Math. Control Signals Systems 2, 207–219):
//!
//! γ > σ̄(D) is a singular value of `G(jω)` iff `jω` is an eigenvalue of
//!
//! ```text
//!        ⎡ A + B R⁻¹DᵀC        γ B R⁻¹ Bᵀ       ⎤     R = γ²I − DᵀD,
//!  M_γ = ⎣ −γ Cᵀ S⁻¹ C      −(A + B R⁻¹DᵀC)ᵀ  ⎦     S = γ²I − DDᵀ,
//! ```
//!
//! (the Hamiltonian of B–S and Boyd–Balakrishnan, written with R and S positive definite and
//! the off-diagonal blocks scaled by γ, a similarity `diag(I, γI)` that balances them). The
//! algorithm, following B–S:
//!
//! 1. a lower bound γ_lb = max σ̄ over ω = 0, pole-based candidates (B–S evaluate σ̄ at |λ| of
//!    the most lightly damped pole; here at |λ| of every complex pole pair, a superset), a
//!    coarse sweep (4 points a decade over the poles' range widened tenfold, at most 48) and
//!    ω = ∞ (σ̄(D));
//! 2. γ = (1 + tol)·γ_lb; the imaginary-axis eigenvalues jω₁ ≤ … ≤ jω_k of M_γ bound the
//!    intervals where σ̄ > γ; γ_lb ← max σ̄ at their midpoints (taken over every consecutive
//!    pair rather than B–S's pairing, which tolerates spurious or missing candidates). Each new
//!    lower bound is then climbed to its local peak by a golden-section search over its
//!    interval (the initial bound over [ω/2, 2ω]), an addition to B–S: σ̄ costs O(n²) against
//!    the O((2n)³) of an eigenvalue problem, and a bound at a local peak usually lets the next
//!    Hamiltonian test certify the norm at once;
//! 3. stop when M_γ has no imaginary-axis eigenvalue or no midpoint exceeds γ; the norm then
//!    lies in [γ_lb, (1 + tol)·γ_lb] and γ_lb is returned: a value σ̄ actually takes (at the
//!    returned peak frequency), within `tol` of the norm. (B–S test at (1 + 2·tol)·γ_lb and
//!    return the midpoint (1 + tol)·γ_lb, which has the same guarantee but, once the refinement
//!    has put γ_lb on the peak, is itself off by `tol`.)
//!
//! Near σ̄(D) the test loses its footing: R = γ²I − DᵀD is nearly singular, ‖M_γ‖ grows like
//! 1/(γ − σ̄(D)), and eigenvalues of ordinary size carry errors of order ε‖M_γ‖ times their
//! condition, enough to push a crossing jω off the axis (or to hide it among spurious ones).
//! Two defences:
//!
//! * the test is run on whichever of `G(s)` and `G(1/s)` (same norm, ω ↔ 1/ω, feedthrough
//!   `G(0)` instead of `D`) has its feedthrough farther below γ. The norm is approached at
//!   ω = ∞ and at ω = 0 at once only when σ̄(D) = σ̄(G(0)), so one of the two is well posed;
//! * when γ < (1 + 10⁻³)·σ̄(feedthrough) all the same, the test is first made once at
//!   (1 + 10⁻³)·σ̄(feedthrough), where M_γ is well conditioned: either a crossing lifts γ_lb
//!   clear of it, or ‖G‖∞ ≤ (1 + 10⁻³)·σ̄(feedthrough) is certified before the final,
//!   ill-conditioned test.
//!
//! "On the imaginary axis" is decided loosely, |Re λ| ≤ 10⁻⁶·‖M_γ‖_F: a missed crossing could
//! stop the iteration early, whereas a spurious one costs only a σ̄ evaluation at a midpoint
//! that the σ̄ value then rejects. σ̄ is evaluated through the Hessenberg form of
//! [`crate::norms::freqresp`] (Laub 1981), reduced once.
//!
//! Discrete time: the bilinear map `z = (1 + s)/(1 − s)` (unit-free, the unit circle onto the
//! imaginary axis, `e^{jθ}` ↔ `jν` with `ν = tan(θ/2)`) preserves the norm; the continuous peak
//! ν maps back to `ω = (2/Ts)·atan(ν)` rad/s.

use nalgebra::{Cholesky, DMatrix};
use num_complex::Complex64;

use crate::error::{NumericsError, Result};
use crate::linalg::eig::eigenvalues;
use crate::norms::freqresp::{largest_singular_value, ResponseEvaluator};
use crate::{DSs, Ss};

/// The norm and where it is attained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HinfNorm {
    /// ‖G‖∞.
    pub norm: f64,
    /// A frequency (rad/s) where σ̄(G) reaches the norm to within the tolerance;
    /// `f64::INFINITY` when the supremum is approached only as ω → ∞ (σ̄(D) dominates), and
    /// for discrete systems at most the Nyquist frequency π/Ts.
    pub peak_frequency_rad_s: f64,
}

/// Relative tolerance callers use by default.
pub const DEFAULT_REL_TOL: f64 = 1e-8;

/// Cap on Hamiltonian iterations (convergence is quadratic; B–S report 2–5).
const MAX_ITERATIONS: usize = 60;

/// Relative distance from σ̄(D) within which γ is first screened at (1 + this)·σ̄(D).
const SCREEN_GAP: f64 = 1e-3;

/// Grid points per decade, and at most this many, of the coarse sweep in the initial bound.
const GRID_PER_DECADE: f64 = 4.0;
const GRID_MAX_POINTS: usize = 48;

/// |Re λ| ≤ this · ‖M_γ‖_F counts as an imaginary-axis eigenvalue.
const IMAGINARY_AXIS_TOL: f64 = 1e-6;

/// Smallest relative tolerance honoured (tighter requests use it): below it γ²I − DᵀD, at
/// γ = (1 + tol)·σ̄(D), would be lost to rounding.
pub const MIN_REL_TOL: f64 = 1e-12;

/// The H∞ norm of a stable continuous system, to relative accuracy `rel_tol`
/// (e.g. [`DEFAULT_REL_TOL`]; values below [`MIN_REL_TOL`] are raised to it). Errors: [`NumericsError::Unstable`] if a pole has Re λ ≥ 0 (to
/// rounding), [`NumericsError::InvalidArgument`] if `rel_tol` is not in (0, 1).
pub fn hinf_norm(sys: &Ss, rel_tol: f64) -> Result<HinfNorm> {
    let tol = check_tolerance(rel_tol)?;
    let poles = eigenvalues(sys.a())?;
    check_continuous_stable(sys.a(), &poles)?;
    let mut eval = ResponseEvaluator::new(sys)?;
    let sigma_d = largest_singular_value(&sys.d().map(|v| Complex64::new(v, 0.0)))?;
    let (mut gamma_lb, mut w_peak) = initial_lower_bound(sigma_d, &poles, &mut eval)?;
    if gamma_lb == 0.0 {
        // σ̄ vanished at n + 2 distinct frequencies: every entry of G, a rational function of
        // degree ≤ n, is identically zero.
        return Ok(HinfNorm {
            norm: 0.0,
            peak_frequency_rad_s: 0.0,
        });
    }
    if w_peak.is_finite() && w_peak > 0.0 {
        (gamma_lb, w_peak) =
            refine_peak(&mut eval, 0.5 * w_peak, 2.0 * w_peak, (gamma_lb, w_peak))?;
    }
    let test = CrossingTest::new(sys, sigma_d, eval.sigma_max(0.0)?)?;
    let mut certified = false;
    let mut screened = false;
    for _ in 0..MAX_ITERATIONS {
        let mut gamma = (1.0 + tol) * gamma_lb;
        // Close to σ̄(D) of the tested realization M_γ is too ill-conditioned to trust on its
        // own; screen at a safer γ first.
        let screening = !screened && gamma < (1.0 + SCREEN_GAP) * test.sigma_feedthrough;
        if screening {
            gamma = (1.0 + SCREEN_GAP) * test.sigma_feedthrough;
        }
        let best = best_midpoint(&test.crossings(gamma)?, &mut eval)?;
        match best {
            Some((sigma, w, lo, hi)) if sigma > gamma => {
                // σ̄ > γ on [lo, hi]: climb to the local peak so the next test is decisive.
                (gamma_lb, w_peak) = refine_peak(&mut eval, lo, hi, (sigma, w))?;
            }
            _ => {
                // No midpoint confirms σ̄ > γ: the candidates were not crossings, ‖G‖∞ ≤ γ.
                if let Some((sigma, w, ..)) = best.filter(|b| b.0 > gamma_lb) {
                    (gamma_lb, w_peak) = (sigma, w);
                }
                if screening {
                    screened = true;
                } else {
                    certified = true;
                    break;
                }
            }
        }
    }
    if !certified {
        return Err(NumericsError::NoConvergence {
            algorithm: "H∞ norm (Bruinsma–Steinbuch)",
            iterations: MAX_ITERATIONS,
            context: format!(
                "no certified peak; best lower bound {gamma_lb:e} at {w_peak:e} rad/s"
            ),
        });
    }
    Ok(HinfNorm {
        norm: gamma_lb,
        peak_frequency_rad_s: w_peak,
    })
}

/// The H∞ norm of a stable discrete system, through the bilinear map to continuous time
/// described in the module notes. Errors: [`NumericsError::Unstable`] if a pole has |λ| ≥ 1 (to
/// rounding).
pub fn hinf_norm_discrete(sys: &DSs, rel_tol: f64) -> Result<HinfNorm> {
    check_tolerance(rel_tol)?;
    let poles = eigenvalues(sys.a())?;
    check_discrete_stable(sys.a(), &poles)?;
    let continuous = bilinear_to_continuous(sys)?;
    let result = hinf_norm(&continuous, rel_tol)?;
    // ν = tan(θ/2), θ = ω Ts; ν = ∞ maps to the Nyquist frequency.
    let theta = 2.0 * result.peak_frequency_rad_s.atan();
    Ok(HinfNorm {
        norm: result.norm,
        peak_frequency_rad_s: theta / sys.ts_s(),
    })
}

/// The tolerance actually used, after validation.
fn check_tolerance(rel_tol: f64) -> Result<f64> {
    if !(rel_tol.is_finite() && rel_tol > 0.0 && rel_tol < 1.0) {
        return Err(NumericsError::InvalidArgument(format!(
            "H∞ norm: relative tolerance must be in (0, 1), got {rel_tol}"
        )));
    }
    Ok(rel_tol.max(MIN_REL_TOL))
}

/// Rounding-level margin for stability tests: eigenvalues within it of the boundary count as
/// on it.
fn stability_margin(a: &DMatrix<f64>) -> f64 {
    16.0 * f64::EPSILON * a.norm().max(f64::MIN_POSITIVE)
}

/// Every pole must satisfy Re λ < 0 by more than rounding.
fn check_continuous_stable(a: &DMatrix<f64>, poles: &[Complex64]) -> Result<()> {
    let margin = stability_margin(a);
    if let Some(p) = poles.iter().find(|p| p.re >= -margin) {
        return Err(NumericsError::Unstable(format!(
            "H∞ norm needs a stable system; pole {p} has Re λ ≥ 0 (to rounding)"
        )));
    }
    Ok(())
}

/// Every pole must satisfy |λ| < 1 by more than rounding.
fn check_discrete_stable(a: &DMatrix<f64>, poles: &[Complex64]) -> Result<()> {
    let margin = 16.0 * f64::EPSILON * (1.0 + a.norm());
    if let Some(p) = poles.iter().find(|p| p.norm() >= 1.0 - margin) {
        return Err(NumericsError::Unstable(format!(
            "discrete H∞ norm needs a stable system; pole {p} has |λ| ≥ 1 (to rounding)"
        )));
    }
    Ok(())
}

/// Step 1: the largest σ̄ among ω = 0, the pole magnitudes of complex pole pairs, a coarse
/// logarithmic sweep over the poles' range, and ω = ∞ (`sigma_d` = σ̄(D)). If that is zero, σ̄
/// is also sampled at n + 1 further frequencies, so that a zero bound proves G ≡ 0.
fn initial_lower_bound(
    sigma_d: f64,
    poles: &[Complex64],
    eval: &mut ResponseEvaluator,
) -> Result<(f64, f64)> {
    let (lo, hi) = pole_magnitude_range(poles);
    let mut frequencies = vec![0.0];
    frequencies.extend(poles.iter().filter(|p| p.im > 0.0).map(|p| p.norm()));
    if !poles.is_empty() {
        let decades = (hi / lo).log10();
        let count = ((decades * GRID_PER_DECADE).ceil() as usize).clamp(2, GRID_MAX_POINTS);
        frequencies.extend(geometric_points(lo, hi, count));
    }
    let mut best = largest_over(&frequencies, eval)?;
    if sigma_d > best.0 {
        best = (sigma_d, f64::INFINITY);
    }
    if best.0 == 0.0 {
        best = largest_over(&geometric_points(lo, hi, poles.len() + 1), eval)?;
    }
    Ok(best)
}

/// `count` points spaced geometrically from `lo` to `hi`, both included.
fn geometric_points(lo: f64, hi: f64, count: usize) -> Vec<f64> {
    let ratio = (hi / lo).ln() / (count.max(2) - 1) as f64;
    (0..count).map(|k| lo * (ratio * k as f64).exp()).collect()
}

/// The largest σ̄ over `frequencies` (the first wins ties), with its frequency.
fn largest_over(frequencies: &[f64], eval: &mut ResponseEvaluator) -> Result<(f64, f64)> {
    let mut best = (0.0, frequencies.first().copied().unwrap_or(0.0));
    for &w in frequencies {
        let s = eval.sigma_max(w)?;
        if s > best.0 {
            best = (s, w);
        }
    }
    Ok(best)
}

/// A frequency range (rad/s) covering the poles, for sampling.
fn pole_magnitude_range(poles: &[Complex64]) -> (f64, f64) {
    let mags = poles.iter().map(|p| p.norm()).filter(|m| *m > 0.0);
    let lo = mags.clone().fold(f64::INFINITY, f64::min);
    let hi = mags.fold(0.0, f64::max);
    if lo.is_finite() && hi > 0.0 {
        (lo / 10.0, hi * 10.0)
    } else {
        (1e-2, 1e2)
    }
}

/// The Hamiltonian crossing test on whichever of `G(s)` and `G(1/s)` has its feedthrough
/// (`D`, respectively `G(0)`) farther below γ, since ‖M_γ‖ grows like 1/(γ − σ̄(feedthrough)).
/// Both have the same σ̄ curve, with ω ↔ 1/ω.
struct CrossingTest<'a> {
    sys: &'a Ss,
    /// `G(1/s)`, when that is the better conditioned one to test.
    inverted: Option<Ss>,
    /// σ̄ of the feedthrough of the tested realization.
    sigma_feedthrough: f64,
}

impl<'a> CrossingTest<'a> {
    fn new(sys: &'a Ss, sigma_d: f64, sigma_0: f64) -> Result<Self> {
        if sigma_0 < sigma_d {
            if let Some(inverted) = invert_frequency(sys)? {
                return Ok(Self {
                    sys,
                    inverted: Some(inverted),
                    sigma_feedthrough: sigma_0,
                });
            }
        }
        Ok(Self {
            sys,
            inverted: None,
            sigma_feedthrough: sigma_d,
        })
    }

    /// Candidate crossing frequencies ω ≥ 0 (rad/s, sorted) of σ̄(G(jω)) with γ.
    fn crossings(&self, gamma: f64) -> Result<Vec<f64>> {
        let Some(inverted) = &self.inverted else {
            return imaginary_axis_frequencies(&hamiltonian(self.sys, gamma)?);
        };
        // ν = 0 stands for ω = ∞, where σ̄ → σ̄(D) < γ: no interval ends there.
        let mut w: Vec<f64> = imaginary_axis_frequencies(&hamiltonian(inverted, gamma)?)?
            .into_iter()
            .filter(|&nu| nu > 0.0)
            .map(|nu| 1.0 / nu)
            .collect();
        w.sort_by(f64::total_cmp);
        Ok(w)
    }
}

/// `G(1/s) = G(0) − C A⁻¹ (sI − A⁻¹)⁻¹ A⁻¹ B`: the realization (A⁻¹, A⁻¹B, −CA⁻¹, D − CA⁻¹B),
/// or `None` if A is numerically singular (then the original is tested).
fn invert_frequency(sys: &Ss) -> Result<Option<Ss>> {
    let n = sys.nstates();
    let Some(k) = sys.a().clone().lu().try_inverse() else {
        return Ok(None);
    };
    if k.iter().any(|v| !v.is_finite()) || n == 0 {
        return Ok(None);
    }
    let kb = &k * sys.b();
    let ck = sys.c() * &k;
    let d = sys.d() - sys.c() * &kb;
    Ok(Some(Ss::new(k, kb, -ck, d)?))
}

/// The Hamiltonian M_γ of the module notes; γ must exceed σ̄(D).
fn hamiltonian(sys: &Ss, gamma: f64) -> Result<DMatrix<f64>> {
    let (a, b, c, d) = (sys.a(), sys.b(), sys.c(), sys.d());
    let (n, m, p) = (sys.nstates(), sys.ninputs(), sys.noutputs());
    let g2 = gamma * gamma;
    let r = DMatrix::identity(m, m) * g2 - d.transpose() * d;
    let s = DMatrix::identity(p, p) * g2 - d * d.transpose();
    let singular = || NumericsError::Singular(format!("γ²I − DᵀD at γ = {gamma} (γ ≤ σ̄(D))"));
    let r_chol = Cholesky::new(r).ok_or_else(singular)?;
    let s_chol = Cholesky::new(s).ok_or_else(singular)?;
    // R⁻¹[DᵀC, Bᵀ] in one solve.
    let mut rhs = DMatrix::zeros(m, 2 * n);
    rhs.columns_mut(0, n).copy_from(&(d.transpose() * c));
    rhs.columns_mut(n, n).copy_from(&b.transpose());
    let r_inv = r_chol.solve(&rhs);
    let a_h = a + b * r_inv.columns(0, n);
    let top_right = b * r_inv.columns(n, n) * gamma;
    let bottom_left = c.transpose() * s_chol.solve(c) * (-gamma);
    let mut hm = DMatrix::zeros(2 * n, 2 * n);
    hm.view_mut((0, 0), (n, n)).copy_from(&a_h);
    hm.view_mut((0, n), (n, n)).copy_from(&top_right);
    hm.view_mut((n, 0), (n, n)).copy_from(&bottom_left);
    hm.view_mut((n, n), (n, n)).copy_from(&(-a_h.transpose()));
    if hm.iter().any(|v| !v.is_finite()) {
        return Err(NumericsError::NonFinite(format!(
            "Hamiltonian at γ = {gamma}"
        )));
    }
    Ok(hm)
}

/// The frequencies ω ≥ 0 of the (numerically) imaginary-axis eigenvalues of M, sorted.
fn imaginary_axis_frequencies(m: &DMatrix<f64>) -> Result<Vec<f64>> {
    let tol = IMAGINARY_AXIS_TOL * m.norm();
    let mut w: Vec<f64> = eigenvalues(m)?
        .iter()
        .filter(|l| l.re.abs() <= tol && l.im >= 0.0)
        .map(|l| l.im)
        .collect();
    w.sort_by(f64::total_cmp);
    w.dedup();
    Ok(w)
}

/// The largest σ̄ at midpoints of consecutive candidate frequencies: (σ̄, ω, interval).
fn best_midpoint(
    crossings: &[f64],
    eval: &mut ResponseEvaluator,
) -> Result<Option<(f64, f64, f64, f64)>> {
    let mut best: Option<(f64, f64, f64, f64)> = None;
    for pair in crossings.windows(2) {
        let w = 0.5 * (pair[0] + pair[1]);
        let s = eval.sigma_max(w)?;
        if best.is_none_or(|(b, ..)| s > b) {
            best = Some((s, w, pair[0], pair[1]));
        }
    }
    Ok(best)
}

/// Iteration cap of [`refine_peak`] (Brent's method needs about ten on a smooth peak).
const REFINE_STEPS: usize = 60;

/// Resolution in ln ω (a relative width) at which refinement stops: σ̄ is then within
/// ~10⁻¹⁴·(curvature) of the local peak.
const REFINE_TOL: f64 = 1e-7;

/// Climb σ̄ on `[lo, hi]` by Brent's method (golden section with parabolic steps; Brent 1973,
/// *Algorithms for Minimization without Derivatives*, ch. 5) in ln ω, since brackets may span
/// decades (a zero lower end is replaced by `hi·10⁻⁹`), starting from `start` = (σ̄, ω).
/// Returns the best (σ̄, ω) seen. Every value seen is σ̄ at some frequency, hence a valid lower
/// bound: if σ̄ is not unimodal on the bracket the refinement helps less, it is never wrong.
/// It only saves Hamiltonian iterations (each an O((2n)³) eigenvalue problem, against O(n²)
/// per σ̄).
fn refine_peak(
    eval: &mut ResponseEvaluator,
    lo: f64,
    hi: f64,
    start: (f64, f64),
) -> Result<(f64, f64)> {
    const CGOLD: f64 = 0.381_966_011_250_105_1;
    if !(hi > 0.0 && hi.is_finite()) {
        return Ok(start);
    }
    let (mut a, mut b) = (lo.max(hi * 1e-9).ln(), hi.ln());
    // Minimize f = −σ̄ in x = ln ω; x is the best point, w the second best, v the previous w.
    let inside = start.1 > 0.0 && start.1.ln() > a && start.1.ln() < b;
    let mut x = if inside {
        start.1.ln()
    } else {
        a + CGOLD * (b - a)
    };
    let mut fx = if inside {
        -start.0
    } else {
        -eval.sigma_max(x.exp())?
    };
    let (mut w, mut v, mut fw, mut fv) = (x, x, fx, fx);
    let (mut d, mut e) = (0.0_f64, 0.0_f64);
    for _ in 0..REFINE_STEPS {
        let xm = 0.5 * (a + b);
        let tol1 = REFINE_TOL;
        if (x - xm).abs() <= 2.0 * tol1 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            // Parabola through (v, fv), (w, fw), (x, fx); accept its vertex if it lies inside
            // and the step is less than half the one before last.
            let r = (x - w) * (fx - fv);
            let q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            let mut q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            if p.abs() < (0.5 * q * e).abs() && p > q * (a - x) && p < q * (b - x) {
                e = d;
                d = p / q;
                let u = x + d;
                if u - a < 2.0 * tol1 || b - u < 2.0 * tol1 {
                    d = tol1.copysign(xm - x);
                }
                golden = false;
            }
        }
        if golden {
            e = if x >= xm { a - x } else { b - x };
            d = CGOLD * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else {
            x + tol1.copysign(d)
        };
        let fu = -eval.sigma_max(u.exp())?;
        if fu <= fx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    Ok(if -fx > start.0 { (-fx, x.exp()) } else { start })
}

/// The continuous system `G_c(s) = G_d((1 + s)/(1 − s))`:
/// `A_c = (A + I)⁻¹(A − I)`, `B_c = √2 (A + I)⁻¹B`, `C_c = √2 C (A + I)⁻¹`,
/// `D_c = D − C (A + I)⁻¹ B`. One LU of `A + I` serves all four, since
/// `(A + I)⁻¹ = (I − A_c)/2`.
fn bilinear_to_continuous(sys: &DSs) -> Result<Ss> {
    let (a, b, c, d) = (sys.a(), sys.b(), sys.c(), sys.d());
    let (n, m) = (sys.nstates(), sys.ninputs());
    if n == 0 {
        return Ss::gain(d.clone(), crate::Continuous);
    }
    let eye = DMatrix::<f64>::identity(n, n);
    let mut rhs = DMatrix::zeros(n, n + m);
    rhs.columns_mut(0, n).copy_from(&(a - &eye));
    rhs.columns_mut(n, m).copy_from(b);
    let x = (a + &eye).lu().solve(&rhs).ok_or_else(|| {
        NumericsError::Singular("A + I in the bilinear map (pole at z = −1)".into())
    })?;
    let a_c = x.columns(0, n).into_owned();
    let f_inv_b = x.columns(n, m).into_owned();
    let sqrt2 = std::f64::consts::SQRT_2;
    let c_c = c * (&eye - &a_c) * (0.5 * sqrt2);
    let d_c = d - c * &f_inv_b;
    Ss::new(a_c, f_inv_b * sqrt2, c_c, d_c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::norms::freqresp::freqresp;

    /// Inverting the frequency: Ĝ(jν) = G(1/(jν)) = G(−j/ν), the conjugate of G(j/ν).
    #[test]
    fn frequency_inversion_maps_the_response() {
        let a = DMatrix::from_row_slice(2, 2, &[-1.0, 2.0, -3.0, -0.5]);
        let b = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, -0.2, 1.0]);
        let c = DMatrix::from_row_slice(1, 2, &[0.3, -1.0]);
        let d = DMatrix::from_row_slice(1, 2, &[0.2, 0.7]);
        let sys = Ss::new(a, b, c, d).unwrap();
        let inv = invert_frequency(&sys).unwrap().unwrap();
        for nu in [0.01, 0.5, 1.0, 3.0, 100.0] {
            let g_inv = freqresp(&inv, nu).unwrap();
            let g = freqresp(&sys, 1.0 / nu).unwrap().map(|z| z.conj());
            assert!((g_inv - g).norm() < 1e-12);
        }
    }

    /// The bilinear map preserves the response: G_c(jν) = G_d(e^{jθ}), ν = tan(θ/2).
    #[test]
    fn bilinear_map_preserves_response() {
        let a = DMatrix::from_row_slice(2, 2, &[0.5, 0.2, -0.3, 0.1]);
        let b = DMatrix::from_row_slice(2, 1, &[1.0, 0.5]);
        let c = DMatrix::from_row_slice(1, 2, &[0.3, -1.0]);
        let d = DMatrix::from_row_slice(1, 1, &[0.2]);
        let ts = 0.01;
        let sysd = DSs::new_discrete(a, b, c, d, ts).unwrap();
        let sysc = bilinear_to_continuous(&sysd).unwrap();
        for theta in [0.0, 0.3, 1.0, 2.5, 3.1] {
            let gd = freqresp(&sysd, theta / ts).unwrap();
            let gc = freqresp(&sysc, (theta / 2.0_f64).tan()).unwrap();
            assert!((gd - gc).norm() < 1e-12);
        }
    }
}
