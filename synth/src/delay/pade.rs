//! Padé approximants of the delay `e^{-sT}`, as a transfer function and as a well-conditioned
//! state-space realization.
//!
//! **Coefficients.** The [n/n] Padé approximant of `e^{-x}` is `Q(−x)/Q(x)` with
//! `Q(x) = Σₖ cₖ xᵏ`, `cₖ = (2n−k)! n! / ((2n)! k! (n−k)!)` (Golub & Van Loan, *Matrix
//! Computations*, §11.3.1, the `D_pq`/`N_pq` of the Padé approximant of the exponential, with
//! p = q = n; Baker & Graves-Morris, *Padé Approximants*). With `x = sT` and the denominator made
//! monic, the coefficient of `sᵏ` in the denominator is `dₖ = (2n−k)! / (k! (n−k)!) · T^{k−n}`
//! and in the numerator `(−1)ᵏ dₖ`. They are computed by the ratio
//! `d_{k−1} = dₖ · k (2n−k+1) / ((n−k+1) T)` from `dₙ = 1`, so no factorial overflows. This is
//! python-control's `pade(T, n)` convention (descending powers, monic denominator, `T = 0`
//! giving the gain 1).
//!
//! **Realization.** The companion form of `Q` is hopelessly ill-conditioned for high orders
//! (its coefficients span ~(2n)!/n! · T⁻ⁿ). Instead the realization is built from the
//! continued fraction of `tanh` (Lambert), because `e^{-s} = (1 − tanh(s/2))/(1 + tanh(s/2))`
//! and the n-th convergent `Zₙ(w) = 1/(w + 1/(3w + 1/(5w + … + 1/((2n−1)w))))`, `w = 2/s`,
//! gives exactly the [n/n] approximant `(1 − Zₙ)/(1 + Zₙ)` (the Möbius map keeps the order
//! of contact and the degrees). In the variable `w`:
//!
//! * `Zₙ(w) = e₁ᵀ (wI − S)⁻¹ e₁` with `S` skew-symmetric tridiagonal,
//!   `S_{k,k+1} = −S_{k+1,k} = 1/√((2k−1)(2k+1))` (the J-fraction of the convergent);
//! * `(1 − Z)/(1 + Z) = 1 + C (wI − A_w)⁻¹ B` with `A_w = S − e₁e₁ᵀ`, `B = √2 e₁`,
//!   `C = −√2 e₁ᵀ` (Sherman–Morrison), a lossless realization: `A_w + A_wᵀ + BBᵀ = 0`,
//!   `C = −D Bᵀ`, so both Gramians are `I`.
//!
//! Inverting the variable (`w = 2/s`, with `K = A_w⁻¹`: `A = 2K`, `B = 2K e₁`, `C = 2 e₁ᵀK`,
//! `D = 1 + 2K₁₁`) keeps both Gramians equal to `I`; an orthogonal similarity that maps `B` to a
//! multiple of `e₁` followed by a Hessenberg reduction (which fixes `e₁`) then makes `A` upper
//! Hessenberg with `A + Aᵀ = −BBᵀ`, that is tridiagonal: `A₁₁ = −β²/2`,
//! `A_{k+1,k} = −A_{k,k+1} = hₖ`, `B = β e₁`, `C = −D Bᵀ`, `D = (−1)ⁿ` (the Schwarz form of an
//! all-pass). The delay `T` scales it: `A/T`, `B/√T`, `C/√T`. The result is balanced (both
//! Gramians `I`, all Hankel singular values 1), all-pass by its structure for any entries, and
//! its condition does not grow with the order or with `T`.

use nalgebra::{DMatrix, Hessenberg};

use crate::error::{Result, SynthError};
use crate::types::TransferFunction;
use crate::{Continuous, Ss};

/// Orders above this are rejected (the approximant is exact to rounding long before).
pub const MAX_ORDER: usize = 1000;

/// Check the delay and the order; `Ok(true)` when the delay is zero.
fn check_arguments(delay_s: f64, order: usize) -> Result<bool> {
    if !delay_s.is_finite() {
        return Err(SynthError::NonFinite(format!("Padé delay {delay_s} s")));
    }
    if delay_s < 0.0 {
        return Err(SynthError::InvalidArgument(format!(
            "Padé delay must be ≥ 0 s, got {delay_s}"
        )));
    }
    if order == 0 || order > MAX_ORDER {
        return Err(SynthError::InvalidArgument(format!(
            "Padé order must be in 1..={MAX_ORDER}, got {order}"
        )));
    }
    Ok(delay_s == 0.0)
}

/// The [n/n] Padé approximant of `e^{-s·delay_s}`, `n = order ≥ 1`: numerator and denominator
/// in descending powers of `s`, denominator monic (python-control's `pade`). A zero delay gives
/// the gain 1 (`[1]/[1]`), as python-control does; a negative or non-finite delay is an error,
/// and so is a delay so short that the coefficients overflow.
pub fn pade(delay_s: f64, order: usize) -> Result<TransferFunction> {
    if check_arguments(delay_s, order)? {
        return Ok(TransferFunction::gain(1.0)?);
    }
    let n = order;
    // den[j] is the coefficient of s^(n−j); k = n − j.
    let mut den = vec![0.0; n + 1];
    den[0] = 1.0;
    for k in (1..=n).rev() {
        let (kf, nf) = (k as f64, n as f64);
        let ratio = kf * (2.0 * nf - kf + 1.0) / ((nf - kf + 1.0) * delay_s);
        den[n - k + 1] = den[n - k] * ratio;
    }
    if den.iter().any(|v| !v.is_finite()) {
        return Err(SynthError::NonFinite(format!(
            "Padé coefficients for delay {delay_s} s, order {order} overflow"
        )));
    }
    let num: Vec<f64> = den
        .iter()
        .enumerate()
        .map(|(j, &v)| if (n - j) % 2 == 1 { -v } else { v })
        .collect();
    Ok(TransferFunction::new(&num, &den)?)
}

/// A balanced, tridiagonal state-space realization of [`pade`]`(delay_s, order)` (see the
/// module notes): all-pass by construction, well conditioned for any order and delay. A zero
/// delay gives the static gain 1 (no states).
pub fn pade_ss(delay_s: f64, order: usize) -> Result<Ss> {
    if check_arguments(delay_s, order)? {
        return Ok(Ss::gain(DMatrix::from_element(1, 1, 1.0), Continuous)?);
    }
    let n = order;
    let (beta, h) = unit_delay_schwarz_parameters(n)?;
    let d = if n.is_multiple_of(2) { 1.0 } else { -1.0 };
    let scale = delay_s.sqrt();
    let mut a = DMatrix::zeros(n, n);
    a[(0, 0)] = -0.5 * beta * beta / delay_s;
    for (k, hk) in h.iter().enumerate() {
        a[(k + 1, k)] = hk / delay_s;
        a[(k, k + 1)] = -hk / delay_s;
    }
    let mut b = DMatrix::zeros(n, 1);
    b[(0, 0)] = beta / scale;
    let mut c = DMatrix::zeros(1, n);
    c[(0, 0)] = -d * beta / scale;
    Ok(Ss::new(a, b, c, DMatrix::from_element(1, 1, d))?)
}

/// β and the subdiagonal h₁…h_{n−1} of the Schwarz form for a unit delay.
fn unit_delay_schwarz_parameters(n: usize) -> Result<(f64, Vec<f64>)> {
    // A_w = S − e₁e₁ᵀ in the variable w = 2/s.
    let mut a_w = DMatrix::zeros(n, n);
    a_w[(0, 0)] = -1.0;
    for k in 1..n {
        let kf = k as f64;
        let alpha = 1.0 / ((2.0 * kf - 1.0) * (2.0 * kf + 1.0)).sqrt();
        a_w[(k - 1, k)] = alpha;
        a_w[(k, k - 1)] = -alpha;
    }
    let k_inv = a_w
        .lu()
        .try_inverse()
        .ok_or_else(|| SynthError::Singular("Padé realization: A_w".into()))?;
    let a = &k_inv * 2.0;
    let b = k_inv.column(0) * 2.0;
    let beta = b.norm();
    if n == 1 {
        return Ok((beta, Vec::new()));
    }
    // Householder reflector P = I − 2vvᵀ/(vᵀv) with P b = ∓β e₁.
    let mut v = b.clone_owned();
    v[0] += b[0].signum() * beta;
    let vv = v.norm_squared();
    let p = DMatrix::identity(n, n) - (&v * v.transpose()) * (2.0 / vv);
    let reflected = &p * &a * &p;
    let hess = Hessenberg::new(reflected).unpack_h();
    // Only h² enters the transfer function; nalgebra's subdiagonal is already ≥ 0.
    let h = (0..n - 1).map(|k| hess[(k + 1, k)].abs()).collect();
    Ok((beta, h))
}
