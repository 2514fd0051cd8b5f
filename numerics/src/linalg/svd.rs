//! The one boundary to nalgebra's singular value decomposition (issue 15 §5): every SVD of the
//! crate, real or complex, with or without vectors, goes through this file, and nowhere else
//! calls `nalgebra::SVD::try_new`. It fixes, once, the four choices each call site used to make
//! on its own.
//!
//! **The algorithm** is nalgebra's: Householder bidiagonalization, then implicit-shift QR on the
//! bidiagonal with a Wilkinson shift (Golub & Kahan 1965; Golub & Reinsch 1970; Golub & Van Loan,
//! *Matrix Computations*, 4th ed., 2013, §8.6), values sorted descending.
//!
//! **The iteration cap** ([`max_sweeps`]). nalgebra's `max_niter` counts *sweeps*: one pass of
//! the bulge chase over the current unreduced block, or one closed-form 2×2 step, summed over the
//! whole bidiagonal (its `svd.rs`: `niter += 1` once per pass of the outer loop); only the order
//! `k = min(m, n)` of the bidiagonal matters, not `max(m, n)`. LAPACK's `dbdsqr`/`zbdsqr` stop
//! after `MAXITR·k² = 6k²` *rotations*; a sweep costs at least two, so 6k² sweeps allow at least
//! twice LAPACK's budget in every case. Convergence takes a couple of sweeps per singular value
//! (the test `cap_is_far_above_the_sweeps_convergence_needs` measures it), so the cap matters
//! only when something is wrong; the floor of 1000 (the largest fixed cap the call sites used
//! before) keeps small matrices from getting fewer sweeps than they had. A stall is
//! [`NumericsError::NoConvergence`] naming the caller's context.
//!
//! **The convergence threshold** is nalgebra's own default, 5ε: with a smaller one nalgebra 0.35
//! can stop on a wrong decomposition (seen in balanced truncation: backward error 1.6e-6).
//!
//! **The check that the answer is right.** The Golub–Kahan SVD is backward stable: the computed
//! factors are those of `A + E` with orthogonal (unitary) factors perturbed by O(ε), and
//! `‖E‖ ≤ p(m, n)·ε·‖A‖` with `p` a modest polynomial (Golub & Van Loan 2013, §8.6; Higham,
//! *Accuracy and Stability of Numerical Algorithms*, 2nd ed., 2002, ch. 19 for the Householder
//! bidiagonalization, whose constant grows with the dimension). Here that is tested as
//! `‖A − UΣVᴴ‖_F ≤ c·ε·max(m, n)·‖A‖_F` with [`BACKWARD_ERROR_FACTOR`] `c`; without vectors, by
//! the invariant `Σσᵢ² = ‖A‖_F²`, which the same `E` moves by at most `(2δ + δ²)‖A‖_F²` (`δ` the
//! relative bound). nalgebra 0.35 is known to return wrong vectors on some inputs
//! (dimforge/nalgebra #1072, #1172); a failed check is retried on `Aᴴ` and on `A` with its
//! columns reversed (each a different bidiagonalization), then by one-sided Jacobi
//! ([`super::jacobi_svd`], which converges on every matrix: a 17×26 matrix of repeating entries
//! defeated all three Golub–Kahan attempts), and a last failure is an error, so a wrong SVD
//! never passes silently.
//!
//! **The rank threshold** ([`numerical_rank`]): `σᵢ > rtol·σ_max`, relative. The default
//! [`default_rank_rtol`] is `max(m, n)·ε`, the rule of Matlab's `rank` and numpy's
//! `matrix_rank` (`σ_max·max(m, n)·ε`): the size of the perturbation the SVD itself commits.
//! Callers whose users set a tolerance pass it as `rtol`, with its meaning unchanged: hinfsyn's
//! `rank_tol` (√ε by default, as SLICOT SB10PD's reciprocal condition test), the imaginary-axis
//! zero test's `tol`. Balanced truncation's `k·ε·σ₁` (SLICOT AB09AD) is the default rule.

use nalgebra::{ComplexField, DMatrix, DVector, SVD};

use crate::error::{NumericsError, Result};

/// nalgebra's default convergence threshold (see the module documentation).
const CONVERGENCE_EPS: f64 = 5.0 * f64::EPSILON;

/// LAPACK `dbdsqr`'s `MAXITR`: its cap is `MAXITR·k²`.
const SWEEPS_PER_ORDER_SQUARED: usize = 6;

/// The least cap: the largest fixed cap the call sites used before this boundary.
const MIN_SWEEPS: usize = 1000;

/// `c` of the backward-error bound `‖A − UΣVᴴ‖_F ≤ c·ε·max(m, n)·‖A‖_F`. Golub & Van Loan
/// leave the polynomial `p(m, n)` unspecified ("modest"); measured on nalgebra 0.35 (the test
/// suites of numerics and synth, and 60,000 random balanced truncations of order 2–31, see
/// `BENCHMARKS.md`, "One SVD boundary"), the first factorization has `c` at median 0.24 and
/// 99th percentile 2.3, then a tail up to 2e11 (wrong answers): about one in a thousand above
/// 1e4, every one of which a retry in [`svd`] brought below it. With c = 1e4 the relative bound
/// is 2.2e-12·max(m, n), under the fixed 1e-10 balanced truncation accepted before for every
/// order below 45; what it accepts moves no singular value by more than that times ‖A‖_F
/// (Weyl), and the wrong answers (relative errors of 1e-8 and more) are refused by orders of
/// magnitude.
pub const BACKWARD_ERROR_FACTOR: f64 = 1e4;

/// A thin SVD `A = U Σ Vᴴ`: `U` m×k, `Σ` descending, `Vᴴ` k×n, `k = min(m, n)`.
#[derive(Clone, Debug)]
pub struct Svd<T: ComplexField<RealField = f64>> {
    /// Left singular vectors, m×k.
    pub u: DMatrix<T>,
    /// Singular values, descending, length k.
    pub singular_values: DVector<f64>,
    /// Right singular vectors (conjugate-transposed), k×n.
    pub v_t: DMatrix<T>,
}

/// The sweep cap of an m×n SVD: `max(1000, 6·min(m, n)²)` (see the module documentation).
pub fn max_sweeps(nrows: usize, ncols: usize) -> usize {
    let k = nrows.min(ncols);
    MIN_SWEEPS.max(SWEEPS_PER_ORDER_SQUARED * k * k)
}

/// The relative backward-error bound `c·ε·max(m, n)` of an m×n SVD.
pub fn backward_error_bound(nrows: usize, ncols: usize) -> f64 {
    BACKWARD_ERROR_FACTOR * f64::EPSILON * nrows.max(ncols).max(1) as f64
}

/// The default relative rank tolerance of an m×n matrix, `max(m, n)·ε` (LAPACK/Matlab `rank`).
pub fn default_rank_rtol(nrows: usize, ncols: usize) -> f64 {
    nrows.max(ncols).max(1) as f64 * f64::EPSILON
}

/// The singular values of `a`, descending (empty for an empty matrix), checked by
/// `Σσᵢ² = ‖A‖_F²`. Errors: [`NumericsError::NonFinite`] for a NaN or infinite entry (nalgebra
/// would panic), [`NumericsError::NoConvergence`] naming `context` when the invariant fails on
/// `A`, `Aᴴ` and by one-sided Jacobi.
pub fn singular_values<T>(a: &DMatrix<T>, context: &str) -> Result<DVector<f64>>
where
    T: ComplexField<RealField = f64>,
{
    if a.is_empty() {
        return Ok(DVector::zeros(0));
    }
    check_finite(a, context)?;
    // As in `svd`: `A`, then a different bidiagonalization, that of `Aᴴ` (the same singular
    // values), then the other algorithm; a stall or a failed invariant moves to the next.
    for m in [a.clone(), a.adjoint()] {
        if let Ok(s) = values_of(m, context) {
            if check_singular_values(a, &s, context).is_ok() {
                return Ok(s);
            }
        }
    }
    let s = super::jacobi_svd::jacobi_svd(a, context)?.singular_values;
    check_singular_values(a, &s, context)?;
    Ok(s)
}

/// The thin SVD of `a` (see [`Svd`]), checked by its backward error and retried on `Aᴴ` and on
/// `A` with its columns reversed.
/// Errors as [`singular_values`]; an empty matrix has empty factors.
pub fn svd<T>(a: &DMatrix<T>, context: &str) -> Result<Svd<T>>
where
    T: ComplexField<RealField = f64>,
{
    let (m, n) = a.shape();
    if a.is_empty() {
        return Ok(Svd {
            u: DMatrix::zeros(m, 0),
            singular_values: DVector::zeros(0),
            v_t: DMatrix::zeros(0, n),
        });
    }
    check_finite(a, context)?;
    let mut last = None;
    for attempt in ATTEMPTS {
        // A stall is a failed attempt like a wrong answer: the next one may succeed.
        match attempt
            .factor(a, context)
            .and_then(|f| check_backward_error(a, &f, context).map(|()| f))
        {
            Ok(f) => return Ok(f),
            Err(e) => last = Some(e),
        }
    }
    Err(last.unwrap_or_else(|| stalled(context, max_sweeps(m, n))))
}

/// The matrices factored, in turn, until one factorization passes the backward-error check:
/// `A`, then `Aᴴ = VΣUᴴ`, then `AJ = UΣ(JV)ᴴ` with `J` the column reversal. Each starts a
/// different Householder bidiagonalization, and nalgebra's rare wrong answers (about one in a
/// thousand gramian products of balanced truncation) almost never survive the change; the last
/// resort is another algorithm, one-sided Jacobi.
#[derive(Clone, Copy, Debug)]
enum Attempt {
    Direct,
    Adjoint,
    Reversed,
    Jacobi,
}

const ATTEMPTS: [Attempt; 4] = [
    Attempt::Direct,
    Attempt::Adjoint,
    Attempt::Reversed,
    Attempt::Jacobi,
];

impl Attempt {
    /// The SVD of `a` by way of this attempt's matrix, mapped back to factors of `a`.
    fn factor<T>(self, a: &DMatrix<T>, context: &str) -> Result<Svd<T>>
    where
        T: ComplexField<RealField = f64>,
    {
        match self {
            Self::Direct => factor_of(a.clone(), context),
            Self::Adjoint => {
                let t = factor_of(a.adjoint(), context)?;
                Ok(Svd {
                    u: t.v_t.adjoint(),
                    singular_values: t.singular_values,
                    v_t: t.u.adjoint(),
                })
            }
            Self::Reversed => {
                let n = a.ncols();
                let rev = |m: &DMatrix<T>| {
                    DMatrix::from_fn(m.nrows(), n, |i, j| m[(i, n - 1 - j)].clone())
                };
                let mut t = factor_of(rev(a), context)?;
                t.v_t = rev(&t.v_t);
                Ok(t)
            }
            Self::Jacobi => super::jacobi_svd::jacobi_svd(a, context),
        }
    }
}

/// `Ok` when `‖A − UΣVᴴ‖_F ≤ c·ε·max(m, n)·‖A‖_F` ([`backward_error_bound`]); otherwise
/// [`NumericsError::NoConvergence`] giving the error found. Shapes must match (else `Dimension`).
pub fn check_backward_error<T>(a: &DMatrix<T>, f: &Svd<T>, context: &str) -> Result<()>
where
    T: ComplexField<RealField = f64>,
{
    let (m, n) = a.shape();
    let k = f.singular_values.len();
    if f.u.shape() != (m, k) || f.v_t.shape() != (k, n) {
        return Err(NumericsError::Dimension(format!(
            "SVD of {context}: A is {m}×{n} but U is {}×{}, Σ {k}, Vᴴ {}×{}",
            f.u.nrows(),
            f.u.ncols(),
            f.v_t.nrows(),
            f.v_t.ncols()
        )));
    }
    let mut us = f.u.clone();
    for (j, s) in f.singular_values.iter().enumerate() {
        us.column_mut(j).scale_mut(*s);
    }
    let residual = (us * &f.v_t - a).norm();
    let bound = backward_error_bound(m, n) * a.norm();
    if residual <= bound {
        return Ok(());
    }
    Err(inaccurate(
        context,
        max_sweeps(m, n),
        format!("‖A − UΣVᴴ‖_F = {residual:e} > {bound:e}"),
    ))
}

/// `Ok` when the singular values `s` of `a` keep the invariant `Σσᵢ² = ‖A‖_F²` within
/// `(2δ + δ²)·‖A‖_F²`, `δ` = [`backward_error_bound`]; computed on `A/max|aᵢⱼ|` so that it
/// cannot overflow.
pub fn check_singular_values<T>(a: &DMatrix<T>, s: &DVector<f64>, context: &str) -> Result<()>
where
    T: ComplexField<RealField = f64>,
{
    let (m, n) = a.shape();
    let scale = a.camax();
    if scale == 0.0 {
        return if s.iter().all(|x| *x == 0.0) {
            Ok(())
        } else {
            Err(inaccurate(
                context,
                max_sweeps(m, n),
                "nonzero σ of a zero matrix".into(),
            ))
        };
    }
    let frob2 = (a.norm() / scale).powi(2);
    let sum2: f64 = s.iter().map(|x| (x / scale).powi(2)).sum();
    let delta = backward_error_bound(m, n);
    let bound = (2.0 * delta + delta * delta) * frob2;
    if (sum2 - frob2).abs() <= bound {
        return Ok(());
    }
    Err(inaccurate(
        context,
        max_sweeps(m, n),
        format!(
            "|Σσᵢ² − ‖A‖_F²| = {:e} > {bound:e} (scaled)",
            (sum2 - frob2).abs()
        ),
    ))
}

/// The number of singular values `σᵢ > rtol·σ_max` (0 for a zero or empty matrix). `s` is a
/// list of singular values (any order); `rtol` is relative, e.g. [`default_rank_rtol`].
/// Errors: [`NumericsError::InvalidArgument`] for a negative or non-finite `rtol`,
/// [`NumericsError::NonFinite`] for a NaN, infinite or negative singular value.
pub fn numerical_rank(s: &[f64], rtol: f64) -> Result<usize> {
    if !(rtol.is_finite() && rtol >= 0.0) {
        return Err(NumericsError::InvalidArgument(format!(
            "rank tolerance must be finite and ≥ 0, got {rtol}"
        )));
    }
    if let Some(bad) = s.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
        return Err(NumericsError::NonFinite(format!(
            "singular values for a rank decision (got {bad})"
        )));
    }
    let max = s.iter().copied().fold(0.0, f64::max);
    Ok(s.iter().filter(|x| **x > rtol * max && **x > 0.0).count())
}

/// Whether the singular values `s` of a matrix are all above `rtol·σ_max`, i.e. the matrix has
/// full rank `min(m, n) = s.len()` (vacuously true for an empty list). Errors as
/// [`numerical_rank`].
pub fn is_full_rank(s: &[f64], rtol: f64) -> Result<bool> {
    Ok(numerical_rank(s, rtol)? == s.len())
}

/// The reciprocal condition number `σ_min/σ_max` of a list of singular values: 1 for an empty
/// list (the identity of order 0), 0 when all vanish.
pub fn rcond(s: &[f64]) -> f64 {
    if s.is_empty() {
        return 1.0;
    }
    let max = s.iter().copied().fold(0.0, f64::max);
    let min = s.iter().copied().fold(f64::INFINITY, f64::min);
    if max > 0.0 {
        min / max
    } else {
        0.0
    }
}

/// nalgebra's SVD of a nonempty finite matrix, values only.
fn values_of<T>(a: DMatrix<T>, context: &str) -> Result<DVector<f64>>
where
    T: ComplexField<RealField = f64>,
{
    let (m, n) = a.shape();
    let cap = max_sweeps(m, n);
    SVD::try_new(a, false, false, CONVERGENCE_EPS, cap)
        .map(|f| f.singular_values)
        .ok_or_else(|| stalled(context, cap))
}

/// nalgebra's SVD of a nonempty finite matrix, with vectors, unchecked.
fn factor_of<T>(a: DMatrix<T>, context: &str) -> Result<Svd<T>>
where
    T: ComplexField<RealField = f64>,
{
    let (m, n) = a.shape();
    let cap = max_sweeps(m, n);
    let f =
        SVD::try_new(a, true, true, CONVERGENCE_EPS, cap).ok_or_else(|| stalled(context, cap))?;
    match (f.u, f.v_t) {
        (Some(u), Some(v_t)) => Ok(Svd {
            u,
            singular_values: f.singular_values,
            v_t,
        }),
        _ => Err(NumericsError::Singular(format!(
            "SVD of {context} returned no singular vectors"
        ))),
    }
}

/// Refuse NaN and infinite entries, naming the first.
fn check_finite<T>(a: &DMatrix<T>, context: &str) -> Result<()>
where
    T: ComplexField<RealField = f64>,
{
    if let Some((k, v)) = a.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        let (i, j) = (k % a.nrows(), k / a.nrows());
        return Err(NumericsError::NonFinite(format!(
            "{context}[{i}][{j}] = {v} (SVD input)"
        )));
    }
    Ok(())
}

/// The iteration stalled after `cap` sweeps.
fn stalled(context: &str, cap: usize) -> NumericsError {
    NumericsError::NoConvergence {
        algorithm: "SVD (Golub–Kahan–Reinsch, nalgebra)",
        iterations: cap,
        context: context.to_owned(),
    }
}

/// A decomposition that stopped on a wrong answer (within `cap` sweeps). The same variant as a
/// stall: to the caller both mean "no usable SVD", and callers that treat a stall as a failed
/// test (the Riccati pair, hinfsyn's checks) treat this one alike.
fn inaccurate(context: &str, cap: usize, found: String) -> NumericsError {
    NumericsError::NoConvergence {
        algorithm: "SVD (Golub–Kahan–Reinsch, nalgebra) to an accurate factorization",
        iterations: cap,
        context: format!("{context}: {found}"),
    }
}
