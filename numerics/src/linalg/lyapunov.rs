//! Lyapunov equations by Bartels–Stewart: continuous `A X + X Aᵀ + Q = 0` and discrete (Stein)
//! `A X Aᵀ − X + Q = 0`.
//!
//! Bartels & Stewart, "Solution of the matrix equation AX + XB = C", Comm. ACM 15(9), 1972,
//! 820–826 (the case B = Aᵀ). With `A = U S Uᵀ` (real Schur) the equation becomes
//! `S Y + Y Sᵀ = −Uᵀ Q U`. `Sᵀ` is lower quasi-triangular; with the reversal permutation `P`,
//! `P Sᵀ P` is upper quasi-triangular and `W = Y P` solves `S W + W (P Sᵀ P) = −Uᵀ Q U P`, so the
//! quasi-triangular Sylvester solver of [`crate::linalg::sylvester`] serves both cases. The
//! discrete equation is handled the same way with the quasi-triangular Stein solver (the
//! discrete Bartels–Stewart recursion, Barraud 1977 / SLICOT SB03MX).
//!
//! The conventions are those of the fixtures in `reference/lyap` (scipy
//! `solve_continuous_lyapunov(A, −Q)`) and of MATLAB `lyap`/`dlyap`.

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::linalg::eig::real_schur;
use crate::linalg::eig::{quasi_triangular_eigenvalues, RealSchur};
use crate::linalg::sylvester::{
    check_square, solve_quasi_triangular, solve_stein_quasi_triangular, SEPARATION_RTOL,
};
use crate::types::state_space::{check_finite, check_shape};

/// `Q` counts as symmetric (and `X` is then symmetrized) when `‖Q − Qᵀ‖_F ≤ SYMMETRY_RTOL ‖Q‖_F`.
pub const SYMMETRY_RTOL: f64 = 1e-12;

/// `P Mᵀ P` with `P` the reversal permutation: maps upper quasi-triangular to upper
/// quasi-triangular (a 2×2 diagonal block keeps its standardized shape).
pub(crate) fn flip_transpose(m: &DMatrix<f64>) -> DMatrix<f64> {
    let n = m.nrows();
    DMatrix::from_fn(n, n, |i, j| m[(n - 1 - j, n - 1 - i)])
}

/// `M P`: the columns of `m` in reverse order.
pub(crate) fn reverse_columns(m: &DMatrix<f64>) -> DMatrix<f64> {
    let c = m.ncols();
    DMatrix::from_fn(m.nrows(), c, |i, j| m[(i, c - 1 - j)])
}

/// Is `q` symmetric to [`SYMMETRY_RTOL`]?
pub(crate) fn is_symmetric(q: &DMatrix<f64>) -> bool {
    (q - q.transpose()).norm() <= SYMMETRY_RTOL * q.norm()
}

/// `(X + Xᵀ) / 2` in place.
pub(crate) fn symmetrize(x: &mut DMatrix<f64>) {
    let n = x.nrows();
    for j in 0..n {
        for i in j + 1..n {
            let v = 0.5 * (x[(i, j)] + x[(j, i)]);
            x[(i, j)] = v;
            x[(j, i)] = v;
        }
    }
}

/// Validate `A` (n×n) and `Q` (n×n), returning n.
fn check_pair(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<usize> {
    let n = check_square("Lyapunov A", a)?;
    check_shape("Lyapunov Q", q, n, n)?;
    check_finite("Lyapunov Q", q)?;
    Ok(n)
}

/// `−Uᵀ Q U P`, the right-hand side of the flipped quasi-triangular equation.
fn flipped_rhs(rs: &RealSchur, q: &DMatrix<f64>) -> DMatrix<f64> {
    reverse_columns(&(-(rs.z.transpose() * q * &rs.z)))
}

/// `X = U (W P) Uᵀ`, symmetrized when `Q` is symmetric.
fn back_transform(rs: &RealSchur, w: &DMatrix<f64>, q: &DMatrix<f64>) -> DMatrix<f64> {
    let mut x = &rs.z * reverse_columns(w) * rs.z.transpose();
    if is_symmetric(q) {
        symmetrize(&mut x);
    }
    x
}

/// Solve the continuous Lyapunov equation `A X + X Aᵀ + Q = 0`.
///
/// Needs `λᵢ(A) + λⱼ(A) ≠ 0` for all i, j (true for stable `A`); otherwise
/// [`NumericsError::Singular`] (tolerance `SEPARATION_RTOL · ‖A‖_F` on `min |λᵢ + λⱼ|`). The
/// result is symmetrized when `Q` is symmetric. Errors also: [`NumericsError::Dimension`],
/// [`NumericsError::NonFinite`], [`NumericsError::NoConvergence`].
pub fn lyap(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = check_pair(a, q)?;
    if n == 0 {
        return Ok(DMatrix::zeros(0, 0));
    }
    let rs = real_schur(a)?;
    let ev = quasi_triangular_eigenvalues(&rs.t);
    let sep = ev
        .iter()
        .flat_map(|x| ev.iter().map(move |y| (x + y).norm()))
        .fold(f64::INFINITY, f64::min);
    let tol = SEPARATION_RTOL * a.norm();
    if sep <= tol {
        return Err(NumericsError::Singular(format!(
            "Lyapunov equation: A has eigenvalues λᵢ + λⱼ ≈ 0 (min |λᵢ + λⱼ| = {sep:e}, \
             tolerance {tol:e})"
        )));
    }
    let r = flip_transpose(&rs.t);
    let mut w = flipped_rhs(&rs, q);
    solve_quasi_triangular(&rs.t, n, &r, &mut w)?;
    Ok(back_transform(&rs, &w, q))
}

/// Solve the discrete Lyapunov (Stein) equation `A X Aᵀ − X + Q = 0`.
///
/// Needs `λᵢ(A) λⱼ(A) ≠ 1` for all i, j (true for Schur-stable `A`); otherwise
/// [`NumericsError::Singular`] (tolerance `SEPARATION_RTOL · max(1, ‖A‖_F²)` on
/// `min |λᵢ λⱼ − 1|`). The result is symmetrized when `Q` is symmetric.
pub fn dlyap(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = check_pair(a, q)?;
    if n == 0 {
        return Ok(DMatrix::zeros(0, 0));
    }
    let rs = real_schur(a)?;
    let ev = quasi_triangular_eigenvalues(&rs.t);
    let sep = ev
        .iter()
        .flat_map(|x| ev.iter().map(move |y| (x * y - 1.0).norm()))
        .fold(f64::INFINITY, f64::min);
    let tol = SEPARATION_RTOL * a.norm_squared().max(1.0);
    if sep <= tol {
        return Err(NumericsError::Singular(format!(
            "discrete Lyapunov equation: A has eigenvalues with λᵢ λⱼ ≈ 1 (min |λᵢ λⱼ − 1| = \
             {sep:e}, tolerance {tol:e})"
        )));
    }
    // S Y Sᵀ − Y = −Q̃  ⇔  S W (P Sᵀ P) − W = −Q̃ P with W = Y P.
    let r = flip_transpose(&rs.t);
    let mut w = flipped_rhs(&rs, q);
    solve_stein_quasi_triangular(&rs.t, &r, &mut w)?;
    Ok(back_transform(&rs, &w, q))
}
