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
//! (B–S eq. (3), with R and S of the opposite sign so that both are positive definite, and the
//! off-diagonal blocks scaled by γ as B–S do). The algorithm:
//!
//! 1. a lower bound γ_lb = max σ̄ over ω = 0, the pole-based candidates of B–S §3 (here σ̄ at
//!    |λ| for every complex pole pair, which contains B–S's single choice) and ω = ∞ (σ̄(D));
//! 2. γ = (1 + 2·tol)·γ_lb; the imaginary-axis eigenvalues jω₁ ≤ … ≤ jω_k of M_γ bound the
//!    intervals where σ̄ > γ; γ_lb ← max σ̄ at their midpoints (B–S step 3, taken over every
//!    consecutive pair, which tolerates spurious candidates). Each new lower bound is then climbed to its local peak by a golden-section search over
//!    the interval (and the initial bound over [ω/2, 2ω]): σ̄ costs O(n²) against the
//!    O((2n)³) of an eigenvalue problem, and a bound at a local peak usually lets the next
//!    Hamiltonian test certify the norm at once;
//! 3. stop when M_γ has no imaginary-axis eigenvalue or no midpoint exceeds γ; the norm lies in
//!    [γ_lb, γ] and the midpoint (1 + tol)·γ_lb is returned (B–S step 4), so the relative error
//!    is at most `tol`. The peak frequency is where σ̄ = γ_lb was seen.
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

use crate::error::{Result, SynthError};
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

/// |Re λ| ≤ this · ‖M_γ‖_F counts as an imaginary-axis eigenvalue.
const IMAGINARY_AXIS_TOL: f64 = 1e-6;

/// Smallest relative tolerance honoured; below it γ(1 + 2·tol) would not differ from γ.
const MIN_REL_TOL: f64 = 16.0 * f64::EPSILON;

/// The H∞ norm of a stable continuous system, to relative accuracy `rel_tol`
/// (e.g. [`DEFAULT_REL_TOL`]). Errors: [`SynthError::Unstable`] if a pole has Re λ ≥ 0 (to
/// rounding), [`SynthError::InvalidArgument`] if `rel_tol` is not in (0, 1).
pub fn hinf_norm(sys: &Ss, rel_tol: f64) -> Result<HinfNorm> {
    let tol = check_tolerance(rel_tol)?;
    let poles = eigenvalues(sys.a())?;
    check_continuous_stable(sys.a(), &poles)?;
    let mut eval = ResponseEvaluator::new(sys)?;
    let (mut gamma_lb, mut w_peak) = initial_lower_bound(sys, &poles, &mut eval)?;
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
    let mut certified = false;
    for _ in 0..MAX_ITERATIONS {
        let gamma = (1.0 + 2.0 * tol) * gamma_lb;
        let crossings = imaginary_axis_frequencies(&hamiltonian(sys, gamma)?)?;
        let Some((sigma, w, lo, hi)) = best_midpoint(&crossings, &mut eval)? else {
            certified = true;
            break;
        };
        if sigma <= gamma {
            // No midpoint confirms σ̄ > γ: the candidates were not crossings, ‖G‖∞ ≤ γ.
            if sigma > gamma_lb {
                (gamma_lb, w_peak) = (sigma, w);
            }
            certified = true;
            break;
        }
        // σ̄ > γ on [lo, hi]: climb to the local peak so that the next γ test is decisive.
        (gamma_lb, w_peak) = refine_peak(&mut eval, lo, hi, (sigma, w))?;
    }
    if !certified {
        return Err(SynthError::NoConvergence {
            algorithm: "H∞ norm (Bruinsma–Steinbuch)",
            iterations: MAX_ITERATIONS,
        });
    }
    Ok(HinfNorm {
        norm: (1.0 + tol) * gamma_lb,
        peak_frequency_rad_s: w_peak,
    })
}

/// The H∞ norm of a stable discrete system, through the bilinear map to continuous time
/// described in the module notes. Errors: [`SynthError::Unstable`] if a pole has |λ| ≥ 1 (to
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
        return Err(SynthError::InvalidArgument(format!(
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
        return Err(SynthError::Unstable(format!(
            "H∞ norm needs a stable system; pole {p} has Re λ ≥ 0 (to rounding)"
        )));
    }
    Ok(())
}

/// Every pole must satisfy |λ| < 1 by more than rounding.
fn check_discrete_stable(a: &DMatrix<f64>, poles: &[Complex64]) -> Result<()> {
    let margin = 16.0 * f64::EPSILON * (1.0 + a.norm());
    if let Some(p) = poles.iter().find(|p| p.norm() >= 1.0 - margin) {
        return Err(SynthError::Unstable(format!(
            "discrete H∞ norm needs a stable system; pole {p} has |λ| ≥ 1 (to rounding)"
        )));
    }
    Ok(())
}

/// Step 1: the largest σ̄ among ω = 0, the pole magnitudes of complex pole pairs, and ω = ∞.
/// If that is zero, σ̄ is also sampled at n + 1 further frequencies spread over the poles'
/// range, so that a zero bound proves G ≡ 0.
fn initial_lower_bound(
    sys: &Ss,
    poles: &[Complex64],
    eval: &mut ResponseEvaluator,
) -> Result<(f64, f64)> {
    let mut frequencies = vec![0.0];
    frequencies.extend(poles.iter().filter(|p| p.im > 0.0).map(|p| p.norm()));
    let mut best = largest_over(&frequencies, eval)?;
    let at_infinity = largest_singular_value(&sys.d().map(|v| Complex64::new(v, 0.0)))?;
    if at_infinity > best.0 {
        best = (at_infinity, f64::INFINITY);
    }
    if best.0 == 0.0 {
        let (lo, hi) = pole_magnitude_range(poles);
        let n = poles.len();
        let extra: Vec<f64> = (0..=n)
            .map(|k| {
                let t = (k + 1) as f64 / (n + 2) as f64;
                lo.powf(1.0 - t) * hi.powf(t)
            })
            .collect();
        best = largest_over(&extra, eval)?;
    }
    Ok(best)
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

/// The Hamiltonian M_γ of the module notes; γ must exceed σ̄(D).
fn hamiltonian(sys: &Ss, gamma: f64) -> Result<DMatrix<f64>> {
    let (a, b, c, d) = (sys.a(), sys.b(), sys.c(), sys.d());
    let (n, m, p) = (sys.nstates(), sys.ninputs(), sys.noutputs());
    let g2 = gamma * gamma;
    let r = DMatrix::identity(m, m) * g2 - d.transpose() * d;
    let s = DMatrix::identity(p, p) * g2 - d * d.transpose();
    let singular = || SynthError::Singular(format!("γ²I − DᵀD at γ = {gamma} (γ ≤ σ̄(D))"));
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
        return Err(SynthError::NonFinite(format!("Hamiltonian at γ = {gamma}")));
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

/// Golden-section steps of [`refine_peak`]; the bracket shrinks to 0.618^k of its width.
const REFINE_STEPS: usize = 40;

/// Bracket width, relative to its upper end, below which refinement stops.
const REFINE_REL_WIDTH: f64 = 1e-7;

/// Climb σ̄ on `[lo, hi]` by golden-section search and return the best (σ̄, ω) seen, `start`
/// included. Every value seen is σ̄ at some frequency, hence a valid lower bound: if σ̄ is not
/// unimodal on the bracket the refinement helps less, it is never wrong. It only saves
/// Hamiltonian iterations (each an O((2n)³) eigenvalue problem, against O(n²) per σ̄).
fn refine_peak(
    eval: &mut ResponseEvaluator,
    lo: f64,
    hi: f64,
    start: (f64, f64),
) -> Result<(f64, f64)> {
    const G: f64 = 0.618_033_988_749_894_9;
    let mut best = start;
    let (mut a, mut b) = (lo, hi);
    let (mut x1, mut x2) = (b - G * (b - a), a + G * (b - a));
    let (mut f1, mut f2) = (eval.sigma_max(x1)?, eval.sigma_max(x2)?);
    for _ in 0..REFINE_STEPS {
        for (f, x) in [(f1, x1), (f2, x2)] {
            if f > best.0 {
                best = (f, x);
            }
        }
        if b - a <= REFINE_REL_WIDTH * b {
            break;
        }
        if f1 >= f2 {
            (b, x2, f2) = (x2, x1, f1);
            x1 = b - G * (b - a);
            f1 = eval.sigma_max(x1)?;
        } else {
            (a, x1, f1) = (x1, x2, f2);
            x2 = a + G * (b - a);
            f2 = eval.sigma_max(x2)?;
        }
    }
    for (f, x) in [(f1, x1), (f2, x2)] {
        if f > best.0 {
            best = (f, x);
        }
    }
    Ok(best)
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
    let x = (a + &eye)
        .lu()
        .solve(&rhs)
        .ok_or_else(|| SynthError::Singular("A + I in the bilinear map (pole at z = −1)".into()))?;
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
