//! Passivity of the teleoperator 2-port, checked independently of the synthesis: Yan & Salcudean
//! (1996), Section II's last paragraphs — "a system with scattering matrix S(s), where
//! f − v = S(s)(f + v), is passive iff ‖S‖∞ ≤ 1" (their ref. \[10\], Anderson & Spong 1989).
//!
//! The port variables are `f = [f_h, f_e]` (the forces the hand and the environment apply to
//! the master and the slave) and `v = [v_m, v_s]`; the power into the teleoperator is `fᵀv`.
//! The teleoperator is the devices with the controller closed around them, `H = E = 0`, and its
//! **admittance** `Y(s): f → v` ([`admittance`]). `f + v` adds newtons to metres per second, so
//! the waves carry a characteristic impedance `b` (N·s/m), stated wherever a scattering matrix is:
//! `a = f + b v`, `r = f − b v`, and with `v = Y f`
//!
//! ```text
//!   r = (I − bY) f,  a = (I + bY) f   ⇒   S_b = (I − bY)(I + bY)⁻¹
//!   fᵀv = (‖a‖² − ‖r‖²)/(4b)          ⇒   passive ⇔ ‖S_b‖∞ ≤ 1, for every b > 0 alike
//! ```
//!
//! (the factors commute: both are functions of `bY`). Two tests, which must agree:
//!
//! * **positive real** ([`PassivityCheck::pr_min_eigenvalue`]): `Y` stable and
//!   `λ_min(Y(jω) + Y(jω)ᴴ) ≥ 0` on a dense grid — no `b` in it at all;
//! * **bounded real**: `‖S_b‖∞ ≤ 1` by the H∞ norm ([`crate::norms::hinf::hinf_norm`]) of the
//!   state-space `S_b` ([`scattering`]: the ports terminated by `b` behind the incident waves,
//!   `f = a − b v`) and by its maximum over the grid of the formula above.
//!
//! `Y(0) = 0` for every stable loop (a held position has no velocity), and `Y(∞) = 0` (the
//! devices have mass), so `S_b(0) = S_b(∞) = I`: a passive design has `‖S_b‖∞ = 1` exactly, and
//! the tests use the tolerances [`SCATTERING_TOL`] and [`PR_TOL`].
//!
//! **Static reciprocity.** Near DC `Y(jω) ≈ jω X(0)` (`X: f → x`, the static compliance), so
//! `Y + Yᴴ ≈ jω (X(0) − X(0)ᵀ)` with eigenvalues `±ω |X₁₂(0) − X₂₁(0)|`: passivity needs
//! `X(0) = X(0)ᵀ`. A teleoperator in kinematic correspondence (`x_m = n_p x_s`, rows of `X(0)` in
//! the ratio `n_p`) is then reciprocal only if `X₁₂ = X₂₁ = X₁₁/n_p`, and holding the master still
//! gives `f_h = −f_e/n_p`: the force scaling of a lever, `n_f = 1/n_p`. Since `‖S_b‖ − 1 ≈ bω|ΔX|`
//! there, an H∞ bound γ > 1 on `S_b` cannot enforce it (`synth/tests/passivity.rs` measures
//! `λ_min ≈ −ω|ΔX(0)|` on the γ-optimal designs).
//!
//! [`ideal_scattering`] is `S_b` of the ideal scaled teleoperator (eq. 5, massless devices,
//! perfect tracking): `v_m = n_p v_s`, `f_h = −n_f f_e`, so `fᵀv = (1 − n_p n_f) f_e v_s` — lossless
//! when `n_p n_f = 1`, and otherwise not passive: `‖S_b‖ > 1` for every b. The power ratio of
//! the scaling is the product `n_p n_f` (master power over slave power), not the quotient:
//! `n_p = n_f = 10` amplifies power 100 times (`‖S_b‖ = 10`).

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::Serialize;

use super::stability::spectral_abscissa;
use super::teleop_loop::{closed_loop, Delays, TeleopSystem, OUT_NP_XS, OUT_X_M};
use crate::error::{Result, SynthError};
use crate::norms::freqresp::{largest_singular_value, logspace, ResponseEvaluator};
use crate::norms::hinf::hinf_norm;
use crate::sim::layout::SignalLayout;
use crate::Ss;

/// ‖S_b‖∞ ≤ 1 + this counts as bounded real (S_b(0) = I makes 1 the norm of a passive design;
/// the norm is computed to 10⁻⁹ relative). Near the boundary the excess scales with b — for
/// small b, `‖S_b‖ ≈ 1 − b λ_min(Y + Yᴴ)` — so a violation `λ_min < 0` is seen at every
/// `b ≥ SCATTERING_TOL/|λ_min|`: the verdict is b-independent only down to there.
pub const SCATTERING_TOL: f64 = 1e-8;
/// `λ_min(Y + Yᴴ) ≥ −PR_TOL · max_ω ‖Y(jω) + Y(jω)ᴴ‖` counts as positive real.
pub const PR_TOL: f64 = 1e-9;

/// The default grid: 2000 points from 10⁻³ to 10⁵ rad/s.
pub fn default_grid() -> Vec<f64> {
    logspace(-3.0, 5.0, 2000)
}

/// The closed-loop admittance `Y: [f_h, f_e] → [v_m, v_s]` (m/(N·s)) of `sys` (which must have
/// `H = E = 0`, so that `f_h = f_ha`, `f_e = f_ea`) with controller `k`, no delay.
///
/// From the loop's positions `X = [x_m, x_s]`, strictly proper (`D_X = 0`: a force moves a
/// mass only through its acceleration): `V = s X = C A (sI − A)⁻¹ B + C B`. Near DC that
/// realization evaluates a cancellation (`Y(0) = −C B + C B`): its absolute rounding is about
/// `ε cond(A) ‖C‖ ‖B‖` (≈ 10⁻⁸ m/(N·s) for the H∞ designs here, against `‖X(0)‖ ≈ 10⁻²` m/N),
/// far below the violations the tests measure.
pub fn admittance(sys: &TeleopSystem, k: &Ss, layout: &SignalLayout) -> Result<Ss> {
    if !sys.hand.is_zero() || !sys.environment.is_zero() {
        return Err(SynthError::InvalidArgument(
            "the teleoperator's admittance needs H = E = 0 (the ports are its own)".into(),
        ));
    }
    let cl = closed_loop(sys, k, layout, &Delays::none(), 1)?;
    let x = cl.select(&[OUT_X_M, OUT_NP_XS], &[0, 1])?;
    let (a, b, mut c, d) = x.into_parts();
    c.row_mut(1).scale_mut(1.0 / sys.n_p);
    let d_max = d.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if d_max > 0.0 {
        return Err(SynthError::InvalidArgument(format!(
            "admittance: the positions have a feedthrough from the forces ({d_max:e}); \
             their derivative is not proper"
        )));
    }
    let (cv, dv) = (&c * &a, &c * &b);
    Ok(Ss::new(a, b, cv, dv)?)
}

/// The state-space scattering matrix `S_b` of an admittance `y` (2×2), `b` in N·s/m: the ports
/// terminated by `b` behind the incident waves. With `y = (A, B, C, D)` and
/// `E = (I + bD)⁻¹`: `v = Y(a − b v)` gives `ẋ = (A − bBEC) x + BE a`, `v = EC x + DE a`, and
/// `r = a − 2b v`, so `S_b = (A − bBEC, BE, −2bEC, I − 2bDE)`.
pub fn scattering(y: &Ss, b_n_s_per_m: f64) -> Result<Ss> {
    check_impedance(b_n_s_per_m)?;
    check_square(y)?;
    let n = y.ninputs();
    let (a, bm, c, d) = (y.a(), y.b(), y.c(), y.d());
    let id = DMatrix::<f64>::identity(n, n);
    let e = (&id + d * b_n_s_per_m)
        .try_inverse()
        .ok_or_else(|| SynthError::Singular("I + bD of the admittance".into()))?;
    let ec = &e * c;
    let a_s = a - (bm * &ec) * b_n_s_per_m;
    let b_s = bm * &e;
    let c_s = &ec * (-2.0 * b_n_s_per_m);
    let d_s = &id - (d * &e) * (2.0 * b_n_s_per_m);
    Ok(Ss::new(a_s, b_s, c_s, d_s)?)
}

/// `S_b = (I − bY)(I + bY)⁻¹` of one frequency response `y` of the admittance.
pub fn scattering_at(y: &DMatrix<Complex64>, b_n_s_per_m: f64) -> Result<DMatrix<Complex64>> {
    let n = y.nrows();
    let id = DMatrix::<Complex64>::identity(n, n);
    let by = y * Complex64::new(b_n_s_per_m, 0.0);
    let inv = (&id + &by)
        .try_inverse()
        .ok_or_else(|| SynthError::Singular("I + bY(jω)".into()))?;
    Ok((&id - &by) * inv)
}

/// `λ_min(M + Mᴴ)` of a 2×2 complex matrix (closed form of the Hermitian 2×2).
pub fn hermitian_part_min_eigenvalue(m: &DMatrix<Complex64>) -> Result<f64> {
    if m.nrows() != 2 || m.ncols() != 2 {
        return Err(SynthError::Dimension(format!(
            "positive-real test: 2×2 admittance expected, got {}×{}",
            m.nrows(),
            m.ncols()
        )));
    }
    let (p, r) = (2.0 * m[(0, 0)].re, 2.0 * m[(1, 1)].re);
    let q = m[(0, 1)] + m[(1, 0)].conj();
    Ok(0.5 * (p + r) - (0.25 * (p - r).powi(2) + q.norm_sqr()).sqrt())
}

/// The verdicts of one admittance at one characteristic impedance.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PassivityCheck {
    /// The characteristic impedance b of the scattering matrix, N·s/m.
    pub impedance_n_s_per_m: f64,
    /// `max Re λ` of the admittance's realization (the loop with H = E = 0), 1/s.
    pub admittance_spectral_abscissa_per_s: f64,
    /// `min_ω λ_min(Y(jω) + Y(jω)ᴴ)` over the grid, m/(N·s).
    pub pr_min_eigenvalue: f64,
    /// Where that minimum is, rad/s.
    pub pr_min_frequency_rad_s: f64,
    /// `max_ω ‖Y(jω) + Y(jω)ᴴ‖₂` over the grid (the scale of [`PR_TOL`]), m/(N·s).
    pub pr_scale: f64,
    /// ‖S_b‖∞ by the H∞ norm of the state-space `S_b` (`None` when `S_b` is unstable).
    pub scattering_hinf: Option<f64>,
    /// Where it peaks, rad/s (∞: approached as ω → ∞).
    pub scattering_peak_rad_s: Option<f64>,
    /// `max_ω σ̄((I − bY)(I + bY)⁻¹)` over the grid.
    pub scattering_grid_max: f64,
    /// Where that maximum is, rad/s.
    pub scattering_grid_peak_rad_s: f64,
    /// Number of grid frequencies.
    pub grid_points: usize,
    /// Positive real: Y stable and the grid minimum within [`PR_TOL`].
    pub positive_real: bool,
    /// Bounded real: `S_b` stable, both its norm and its grid maximum ≤ 1 + [`SCATTERING_TOL`].
    pub bounded_real: bool,
}

impl PassivityCheck {
    /// Passive by both tests (they should agree; [`PassivityCheck::agree`] says whether they do).
    pub fn passive(&self) -> bool {
        self.positive_real && self.bounded_real
    }

    /// The positive-real and the bounded-real verdicts agree.
    pub fn agree(&self) -> bool {
        self.positive_real == self.bounded_real
    }
}

/// Both tests of the admittance `y` at impedance `b` over the frequencies `grid_rad_s`.
pub fn check_passivity(y: &Ss, b_n_s_per_m: f64, grid_rad_s: &[f64]) -> Result<PassivityCheck> {
    check_impedance(b_n_s_per_m)?;
    check_square(y)?;
    if grid_rad_s.is_empty() {
        return Err(SynthError::InvalidArgument(
            "passivity: an empty frequency grid".into(),
        ));
    }
    let abscissa = spectral_abscissa(y.a())?;
    let mut eval = ResponseEvaluator::new(y)?;
    let (mut pr_min, mut pr_w, mut pr_scale) = (f64::INFINITY, 0.0, 0.0_f64);
    let (mut s_max, mut s_w) = (0.0_f64, 0.0);
    for &w in grid_rad_s {
        let yw = eval.eval(w)?;
        let lam = hermitian_part_min_eigenvalue(&yw)?;
        let herm = &yw + yw.adjoint();
        pr_scale = pr_scale.max(largest_singular_value(&herm)?);
        if lam < pr_min {
            (pr_min, pr_w) = (lam, w);
        }
        let sigma = largest_singular_value(&scattering_at(&yw, b_n_s_per_m)?)?;
        if sigma > s_max {
            (s_max, s_w) = (sigma, w);
        }
    }
    let s = scattering(y, b_n_s_per_m)?;
    let norm = match hinf_norm(&s, 1e-9) {
        Ok(n) => Some(n),
        Err(teleop_numerics::NumericsError::Unstable(_)) => None,
        Err(e) => return Err(e.into()),
    };
    let positive_real = abscissa < 0.0 && pr_min >= -PR_TOL * pr_scale.max(f64::MIN_POSITIVE);
    let bound = 1.0 + SCATTERING_TOL;
    let bounded_real = norm.is_some_and(|n| n.norm <= bound) && s_max <= bound;
    Ok(PassivityCheck {
        impedance_n_s_per_m: b_n_s_per_m,
        admittance_spectral_abscissa_per_s: abscissa,
        pr_min_eigenvalue: pr_min,
        pr_min_frequency_rad_s: pr_w,
        pr_scale,
        scattering_hinf: norm.map(|n| n.norm),
        scattering_peak_rad_s: norm.map(|n| n.peak_frequency_rad_s),
        scattering_grid_max: s_max,
        scattering_grid_peak_rad_s: s_w,
        grid_points: grid_rad_s.len(),
        positive_real,
        bounded_real,
    })
}

/// `S_b` of the ideal scaled teleoperator (eq. 5 with massless devices and perfect tracking:
/// `v_m = n_p v_s`, `f_h = −n_f f_e`), a constant 2×2 matrix. In the free variables `(f_e, v_s)`,
/// `a = M_a (f_e, v_s)`, `r = M_r (f_e, v_s)` with `M_a = [−n_f, b n_p; 1, b]`,
/// `M_r = [−n_f, −b n_p; 1, −b]`, so `S_b = M_r M_a⁻¹`.
pub fn ideal_scattering(n_p: f64, n_f: f64, b_n_s_per_m: f64) -> Result<DMatrix<f64>> {
    check_impedance(b_n_s_per_m)?;
    for (name, v) in [("n_p", n_p), ("n_f", n_f)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(SynthError::InvalidArgument(format!(
                "ideal scattering: {name} must be > 0, got {v}"
            )));
        }
    }
    let b = b_n_s_per_m;
    let m_a = DMatrix::from_row_slice(2, 2, &[-n_f, b * n_p, 1.0, b]);
    let m_r = DMatrix::from_row_slice(2, 2, &[-n_f, -b * n_p, 1.0, -b]);
    let inv = m_a
        .try_inverse()
        .ok_or_else(|| SynthError::Singular("the ideal teleoperator's M_a".into()))?;
    Ok(m_r * inv)
}

/// `‖S_b‖` (largest singular value) of [`ideal_scattering`].
pub fn ideal_scattering_norm(n_p: f64, n_f: f64, b_n_s_per_m: f64) -> Result<f64> {
    let s = ideal_scattering(n_p, n_f, b_n_s_per_m)?;
    largest_singular_value(&s.map(|v| Complex64::new(v, 0.0))).map_err(Into::into)
}

fn check_impedance(b: f64) -> Result<()> {
    if !(b.is_finite() && b > 0.0) {
        return Err(SynthError::InvalidArgument(format!(
            "characteristic impedance must be finite and > 0 N·s/m, got {b}"
        )));
    }
    Ok(())
}

fn check_square(y: &Ss) -> Result<()> {
    if y.ninputs() != 2 || y.noutputs() != 2 {
        return Err(SynthError::Dimension(format!(
            "admittance of the 2-port: 2×2 expected, got {}×{}",
            y.noutputs(),
            y.ninputs()
        )));
    }
    Ok(())
}
