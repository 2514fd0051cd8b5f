//! Structural tests: poles, stability, stabilizability, detectability and invariant zeros on the
//! imaginary axis.
//!
//! Stabilizability and detectability follow the Kalman decomposition from the controllability
//! staircase ([`crate::lti::minreal::controllability_staircase`], SLICOT `AB01ND`): `(A, B)` is
//! stabilizable iff every eigenvalue of the uncontrollable block lies in the open left half-plane
//! (Zhou, Doyle & Glover, *Robust and Optimal Control*, 1996, Theorem 3.2 and §3.2).
//!
//! Imaginary-axis zeros test the H∞ rank assumptions (Zhou, Doyle & Glover 1996, §14.1 and
//! §17.1, assumptions (A3)/(A4): `[A − jωI, B₂; C₁, D₁₂]` has full column rank and
//! `[A − jωI, B₁; C₂, D₂₁]` full row rank for all ω). With `D` of full column rank the invariant
//! zeros of `[A − sI, B; C, D]` are the unobservable modes of `(A − BD⁺C, (I − DD⁺)C)` (Zhou, Doyle
//! & Glover 1996, §3.11); those near the axis are found among the eigenvalues of `A − BD⁺C` and
//! confirmed by the rank of the PBH matrix, so no QZ algorithm is needed.

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::error::{NumericsError, Result};
use crate::linalg::eig::eigenvalues;
use crate::linalg::svd;
use crate::lti::minreal::controllability_staircase;
use crate::types::state_space::{check_finite, check_shape};
use crate::types::{StateSpace, TimeDomain};

/// An eigenvalue counts as strictly stable in the structural tests when
/// `Re λ < −STABILITY_MARGIN·max(1, |λ|)`: a mode on the axis computes to `Re λ ≈ ±ε‖A‖` (or
/// `±√ε` when defective), which must not pass as stable.
pub const STABILITY_MARGIN: f64 = 1.5e-8;

/// Default relative tolerance of [`imaginary_axis_zeros`].
pub const DEFAULT_ZERO_TOL: f64 = 1e-8;

/// The poles of `sys` (eigenvalues of A).
pub fn poles<T: TimeDomain>(sys: &StateSpace<T>) -> Result<Vec<Complex64>> {
    eigenvalues(sys.a())
}

/// Whether `sys` is asymptotically stable: continuous time all `Re λ < 0`, discrete time all
/// `|λ| < 1`, on the computed eigenvalues (strict, no margin). A system without states is stable.
pub fn is_stable<T: TimeDomain>(sys: &StateSpace<T>) -> Result<bool> {
    let poles = poles(sys)?;
    Ok(match sys.domain().sample_time_s() {
        None => poles.iter().all(|p| p.re < 0.0),
        Some(_) => poles.iter().all(|p| p.norm() < 1.0),
    })
}

/// Whether `λ` lies in the open left half-plane by the margin [`STABILITY_MARGIN`].
fn strictly_stable(lambda: &Complex64) -> bool {
    lambda.re < -STABILITY_MARGIN * lambda.norm().max(1.0)
}

/// Whether the continuous-time pair `(A, B)` is stabilizable: every uncontrollable mode (the
/// trailing block of the controllability staircase) satisfies `Re λ < −STABILITY_MARGIN·max(1,|λ|)`.
/// `tol` is the staircase's relative rank tolerance (default `n²·ε`, see
/// [`crate::lti::minreal::controllability_staircase`]).
pub fn is_stabilizable(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: Option<f64>) -> Result<bool> {
    let st = controllability_staircase(a, b, tol)?;
    let (n, r) = (st.a.nrows(), st.ncont);
    if r == n {
        return Ok(true);
    }
    let au = st.a.view((r, r), (n - r, n - r)).into_owned();
    Ok(eigenvalues(&au)?.iter().all(strictly_stable))
}

/// Whether the continuous-time pair `(A, C)` is detectable (the dual of [`is_stabilizable`]).
pub fn is_detectable(a: &DMatrix<f64>, c: &DMatrix<f64>, tol: Option<f64>) -> Result<bool> {
    if c.ncols() != a.nrows() {
        return Err(NumericsError::Dimension(format!(
            "detectability: C must have {} columns (A is {}×{}), got {}×{}",
            a.nrows(),
            a.nrows(),
            a.ncols(),
            c.nrows(),
            c.ncols()
        )));
    }
    is_stabilizable(&a.transpose(), &c.transpose(), tol)
}

/// Whether `d` (p×m) has full column rank: `m` singular values above tol·σ_max (the crate's one
/// rank rule, [`svd::numerical_rank`]). An empty set of columns counts.
fn full_column_rank(d: &DMatrix<f64>, tol: f64) -> Result<bool> {
    let s = svd::singular_values(d, "D")?;
    Ok(svd::numerical_rank(s.as_slice(), tol)? == d.ncols())
}

/// The frequencies `ω ≥ 0` (rad/s) at which `[A − jωI, B; C, D]` loses rank, for `D` of full
/// column rank (as `D₁₂` in the H∞ problem) or of full row rank (as `D₂₁`, handled on the dual
/// `(Aᵀ, Cᵀ, Bᵀ, Dᵀ)`, whose system matrix is the transpose).
///
/// `tol` (default [`DEFAULT_ZERO_TOL`]) is relative and used three ways: `D` has full rank when
/// σ_min(D) > tol·σ_max(D); an eigenvalue λ of `A − BD⁺C` is a candidate when
/// `|Re λ| ≤ tol·max(1, |λ|)`; it is a zero when σ_min([A − BD⁺C − jωI; (I − DD⁺)C]) ≤
/// tol·max(1, ‖[A − BD⁺C; (I − DD⁺)C]‖_F, ω). A zero merely *near* the axis within that tolerance is
/// reported too, which is what the H∞ assumption needs. The frequencies are sorted; values closer
/// than `√tol·max(1, ω)` (conjugate pairs, and the spread of a multiple zero) are merged into
/// their mean.
///
/// Errors: [`NumericsError::Assumption`] when `D` has neither full column nor full row rank (the
/// zeros are then not the unobservable modes of a state-space pair, and the method does not
/// apply); dimension and finiteness errors name the matrix.
pub fn imaginary_axis_zeros(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
    tol: Option<f64>,
) -> Result<Vec<f64>> {
    let n = a.nrows();
    let (p, m) = d.shape();
    check_shape("A", a, n, n)?;
    check_shape("B", b, n, m)?;
    check_shape("C", c, p, n)?;
    for (name, mat) in [("A", a), ("B", b), ("C", c), ("D", d)] {
        check_finite(name, mat)?;
    }
    let tol = tol.unwrap_or(DEFAULT_ZERO_TOL);
    if !(tol.is_finite() && tol > 0.0 && tol < 1.0) {
        return Err(NumericsError::InvalidArgument(format!(
            "zero tolerance must be in (0, 1), got {tol}"
        )));
    }
    if full_column_rank(d, tol)? {
        axis_zeros_full_column(a, b, c, d, tol)
    } else if full_column_rank(&d.transpose(), tol)? {
        axis_zeros_full_column(
            &a.transpose(),
            &c.transpose(),
            &b.transpose(),
            &d.transpose(),
            tol,
        )
    } else {
        Err(NumericsError::Assumption(format!(
            "D ({p}×{m}) has neither full column nor full row rank (relative tolerance {tol:e}); \
             the imaginary-axis zero test needs one of them"
        )))
    }
}

/// `(A − BD⁺C, (I − DD⁺)C)` for `D` of full column rank, from the thin QR `D = QR`:
/// `D⁺ = R⁻¹Qᵀ` and `I − DD⁺ = I − QQᵀ` (the projector onto the complement of range D).
fn zero_pair(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    if d.ncols() == 0 {
        return Ok((a.clone(), c.clone()));
    }
    let qr = d.clone().qr();
    let (q, r) = (qr.q(), qr.r());
    let qt_c = q.transpose() * c;
    let d_pinv_c = r.solve_upper_triangular(&qt_c).ok_or_else(|| {
        NumericsError::Singular("R factor of D (D lacks full column rank)".into())
    })?;
    let a_z = a - b * d_pinv_c;
    let c_z = c - &q * qt_c;
    Ok((a_z, c_z))
}

/// The axis zeros for `D` of full column rank.
fn axis_zeros_full_column(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
    tol: f64,
) -> Result<Vec<f64>> {
    let n = a.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    let (a_z, c_z) = zero_pair(a, b, c, d)?;
    let scale = a_z.norm().hypot(c_z.norm()).max(1.0);
    let mut found: Vec<f64> = Vec::new();
    for lambda in eigenvalues(&a_z)? {
        if lambda.re.abs() > tol * lambda.norm().max(1.0) {
            continue;
        }
        let w_rad_s = lambda.im.abs();
        if pbh_sigma_min(&a_z, &c_z, w_rad_s)? <= tol * scale.max(w_rad_s) {
            found.push(w_rad_s);
        }
    }
    Ok(merge_clusters(found, tol.sqrt()))
}

/// Sort and merge frequencies closer than `rel·max(1, ω)` into their mean: a zero of multiplicity
/// k is computed as k eigenvalues spread by about ε^{1/k}, and conjugate pairs give the same ω.
fn merge_clusters(mut w: Vec<f64>, rel: f64) -> Vec<f64> {
    w.sort_by(f64::total_cmp);
    let mut out: Vec<f64> = Vec::with_capacity(w.len());
    let mut cluster: Vec<f64> = Vec::new();
    for x in w {
        if let Some(&last) = cluster.last() {
            if x - last > rel * last.max(1.0) {
                out.push(cluster.iter().sum::<f64>() / cluster.len() as f64);
                cluster.clear();
            }
        }
        cluster.push(x);
    }
    if !cluster.is_empty() {
        out.push(cluster.iter().sum::<f64>() / cluster.len() as f64);
    }
    out
}

/// σ_min of the complex PBH matrix `[A − jωI; C]` ((n+p)×n).
fn pbh_sigma_min(a: &DMatrix<f64>, c: &DMatrix<f64>, w_rad_s: f64) -> Result<f64> {
    let n = a.nrows();
    let p = c.nrows();
    let jw = Complex64::new(0.0, w_rad_s);
    let m = DMatrix::from_fn(n + p, n, |i, j| {
        if i < n {
            let diag = if i == j { jw } else { Complex64::new(0.0, 0.0) };
            Complex64::new(a[(i, j)], 0.0) - diag
        } else {
            Complex64::new(c[(i - n, j)], 0.0)
        }
    });
    let s = svd::singular_values(&m, "PBH matrix [A − jωI; C]")?;
    Ok(s.min())
}
