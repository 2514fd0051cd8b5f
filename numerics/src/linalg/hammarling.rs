//! Cholesky factor of the solution of a stable Lyapunov equation, computed directly.
//!
//! Hammarling, "Numerical solution of the stable, non-negative definite Lyapunov equation",
//! IMA J. Numer. Anal. 2 (1982) 303–323, in the form of SLICOT `SB03OD`/`SB03OT` with
//! TRANS = 'T': for stable `A` and `B` (n×m) it returns upper triangular `U` with
//!
//! ```text
//!     A P + P Aᵀ + B Bᵀ = 0,      P = U Uᵀ .
//! ```
//!
//! Steps: `A = Z S Zᵀ` (real Schur, canonical 2×2 blocks); an upper triangular `R` with
//! `R Rᵀ = (Zᵀ B)(Zᵀ B)ᵀ` (Householder RQ); then Hammarling's recursion from the
//! bottom-right diagonal block upward. With `S = [S₁ s; 0 Λ]`, `R = [R₁ r; 0 ρ]` and the unknown
//! factor `Ũ = [Ũ₁ u; 0 T]`:
//!
//! - `Λ T Tᵀ + T Tᵀ Λᵀ + ρ ρᵀ = 0` gives `T`. For a 1×1 block, `T = |ρ| / √(−2λ)`. For a 2×2
//!   block (trace t < 0, determinant δ > 0) the solution is `X₂₂ = F Fᵀ` with
//!   `F = [√δ ρ, (Λ − tI) ρ] / √(−2tδ)` (Cayley–Hamilton), and `T` is the triangular factor of
//!   the 2×4 matrix `F` by orthogonal transformations — no cancellation in a determinant;
//! - with `M = T⁻¹ Λ T` and `A = T⁻¹ ρ` (so `M + Mᵀ = −A Aᵀ`), the column `u` solves the
//!   quasi-triangular Sylvester equation `S₁ u + u Mᵀ = −(s T + r Aᵀ)`;
//! - the remaining problem is `S₁ P₁ + P₁ S₁ᵀ + R₁ R₁ᵀ + y yᵀ = 0` with `y = r − u A`; `[R₁ y]`
//!   is brought back to triangular form by Givens rotations, O(n²) per step.
//!
//! Finally `P = (Z Ũ)(Z Ũ)ᵀ` and `U` is the triangular factor of `Z Ũ` (RQ again). The
//! controllability gramian factor is `lyap_chol(A, B)`; the observability one (`Aᵀ Q + Q A +
//! Cᵀ C = 0`, `Q = U Uᵀ`) is `lyap_chol(Aᵀ, Cᵀ)`.

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::linalg::eig::real_schur;
use crate::linalg::sylvester::{check_square, diagonal_blocks, solve_quasi_triangular};
use crate::types::state_space::{check_finite, check_shape};

/// An upper triangular `p × p` matrix `T` with `T Tᵀ = F Fᵀ` and non-negative diagonal, for any
/// `p × k` matrix `F` (zero columns are appended when `k < p`). Householder reflections from
/// the right, one row at a time from the bottom (an RQ factorization).
pub(crate) fn rq_factor(f: &DMatrix<f64>) -> DMatrix<f64> {
    let p = f.nrows();
    let k = f.ncols().max(p);
    let mut w = DMatrix::<f64>::zeros(p, k);
    w.view_mut((0, 0), (p, f.ncols())).copy_from(f);
    let mut v = vec![0.0; k];
    for i in (0..p).rev() {
        let c = k - p + i;
        let alpha = w[(i, c)];
        let xnorm = (0..c).map(|j| w[(i, j)].powi(2)).sum::<f64>().sqrt();
        if xnorm == 0.0 {
            continue;
        }
        let beta = -alpha.hypot(xnorm).copysign(alpha);
        let tau = (beta - alpha) / beta;
        for j in 0..c {
            v[j] = w[(i, j)] / (alpha - beta);
        }
        v[c] = 1.0;
        for row in 0..i {
            let dot: f64 = (0..=c).map(|j| w[(row, j)] * v[j]).sum();
            for j in 0..=c {
                w[(row, j)] -= tau * dot * v[j];
            }
        }
        for j in 0..c {
            w[(i, j)] = 0.0;
        }
        w[(i, c)] = beta;
    }
    let mut t = w.columns(k - p, p).into_owned();
    for j in 0..p {
        for i in j + 1..p {
            t[(i, j)] = 0.0;
        }
        if t[(j, j)] < 0.0 {
            t.column_mut(j).neg_mut();
        }
    }
    t
}

/// Replace the leading `j × j` upper triangular part `R₁` of `r` by the triangular factor of
/// `[R₁ y]` (`R₁ R₁ᵀ + y yᵀ`), zeroing `y` from the bottom up with Givens rotations on columns.
fn givens_update(r: &mut DMatrix<f64>, j: usize, y: &mut DMatrix<f64>) {
    for c in 0..y.ncols() {
        for i in (0..j).rev() {
            let (a, b) = (r[(i, i)], y[(i, c)]);
            if b == 0.0 {
                continue;
            }
            let h = a.hypot(b);
            let (cs, sn) = (a / h, b / h);
            for row in 0..=i {
                let (x, z) = (r[(row, i)], y[(row, c)]);
                r[(row, i)] = cs * x + sn * z;
                y[(row, c)] = cs * z - sn * x;
            }
            r[(i, i)] = h;
            y[(i, c)] = 0.0;
        }
    }
}

/// `2 × 2` upper triangular inverse, `None` if a diagonal entry is zero.
fn inv_upper2(t: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let (a, b, d) = (t[(0, 0)], t[(0, 1)], t[(1, 1)]);
    if a == 0.0 || d == 0.0 {
        return None;
    }
    Some(DMatrix::from_row_slice(
        2,
        2,
        &[1.0 / a, -b / (a * d), 0.0, 1.0 / d],
    ))
}

/// One step for the bottom diagonal block `[j, j+p)`: the factor block `T`, the column block
/// `u` of `Ũ` above it, and the update `y` of the right-hand-side factor. Returns `(T, u, y)`.
fn block_step(
    s: &DMatrix<f64>,
    r: &DMatrix<f64>,
    j: usize,
    p: usize,
) -> Result<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)> {
    let lam = s.view((j, j), (p, p)).into_owned();
    let rho = r.view((j, j), (p, p)).into_owned();
    let s12 = s.view((0, j), (j, p));
    let r12 = r.view((0, j), (j, p)).into_owned();
    if rho.iter().all(|v| *v == 0.0) {
        // Nothing drives this block: its factor and coupling vanish.
        return Ok((DMatrix::zeros(p, p), DMatrix::zeros(j, p), r12));
    }
    let (t, m, a) = if p == 1 {
        let l = lam[(0, 0)];
        let root = (-2.0 * l).sqrt();
        let tau = rho[(0, 0)].abs() / root;
        let alpha = root.copysign(rho[(0, 0)]);
        (
            DMatrix::from_element(1, 1, tau),
            lam.clone(),
            DMatrix::from_element(1, 1, alpha),
        )
    } else {
        let tr = lam[(0, 0)] + lam[(1, 1)];
        let det = lam[(0, 0)] * lam[(1, 1)] - lam[(0, 1)] * lam[(1, 0)];
        let lam_bar = &lam - DMatrix::<f64>::identity(2, 2) * tr;
        let scale = 1.0 / (-2.0 * tr * det).sqrt();
        let mut f = DMatrix::<f64>::zeros(2, 4);
        f.columns_mut(0, 2)
            .copy_from(&(&rho * (det.sqrt() * scale)));
        f.columns_mut(2, 2).copy_from(&(&lam_bar * &rho * scale));
        let t = rq_factor(&f);
        let ti = inv_upper2(&t).ok_or_else(|| {
            NumericsError::Singular(format!(
                "Hammarling: 2×2 factor at row {j} is singular although its right-hand side is not"
            ))
        })?;
        let m = &ti * &lam * &t;
        let a = &ti * &rho;
        (t, m, a)
    };
    if j == 0 {
        return Ok((t, DMatrix::zeros(0, p), DMatrix::zeros(0, p)));
    }
    // S₁ u + u Mᵀ = −(s T + r Aᵀ)
    let mut u = -(s12 * &t + &r12 * a.transpose());
    solve_quasi_triangular(s, j, &m.transpose(), &mut u)?;
    let y = r12 - &u * a;
    Ok((t, u, y))
}

/// Hammarling's recursion on an upper quasi-triangular `S` in Schur canonical form (stable) with
/// right-hand side `B Bᵀ`: the upper triangular `Ũ` with `S Ũ Ũᵀ + Ũ Ũᵀ Sᵀ + B Bᵀ = 0`.
pub(crate) fn hammarling_quasi_triangular(
    s: &DMatrix<f64>,
    b: &DMatrix<f64>,
) -> Result<DMatrix<f64>> {
    let n = s.nrows();
    check_stable_quasi_triangular(s)?;
    let mut r = rq_factor(b);
    let mut u = DMatrix::<f64>::zeros(n, n);
    for &(j, p) in diagonal_blocks(s, n).iter().rev() {
        let (t, uc, mut y) = block_step(s, &r, j, p)?;
        u.view_mut((j, j), (p, p)).copy_from(&t);
        if j > 0 {
            u.view_mut((0, j), (j, p)).copy_from(&uc);
            givens_update(&mut r, j, &mut y);
        }
    }
    Ok(u)
}

/// [`NumericsError::Unstable`] unless every diagonal block of `S` has eigenvalues with Re λ < 0.
fn check_stable_quasi_triangular(s: &DMatrix<f64>) -> Result<()> {
    let n = s.nrows();
    let worst = diagonal_blocks(s, n)
        .iter()
        .map(|&(j, p)| {
            if p == 1 {
                s[(j, j)]
            } else {
                0.5 * (s[(j, j)] + s[(j + 1, j + 1)])
            }
        })
        .fold(f64::NEG_INFINITY, f64::max);
    if worst >= 0.0 {
        return Err(NumericsError::Unstable(format!(
            "Lyapunov factor (Hammarling) needs a stable A; max Re λ(A) = {worst:e}"
        )));
    }
    Ok(())
}

/// The Cholesky factor of the solution of `A P + P Aᵀ + B Bᵀ = 0` for stable `A` (n×n) and
/// `B` (n×m): an **upper triangular** `U` with non-negative diagonal and `P = U Uᵀ` (SLICOT
/// `SB03OD`, TRANS = 'T'), computed without forming `P`.
///
/// Controllability gramian: `lyap_chol(A, B)`; observability gramian (`Aᵀ Q + Q A + Cᵀ C = 0`):
/// `lyap_chol(Aᵀ, Cᵀ)`.
///
/// Errors: [`NumericsError::Unstable`] if some eigenvalue of `A` has Re λ ≥ 0;
/// [`NumericsError::Dimension`] / [`NumericsError::NonFinite`] on bad input;
/// [`NumericsError::NoConvergence`] from the Schur form.
pub fn lyap_chol(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = check_square("lyap_chol A", a)?;
    check_shape("lyap_chol B", b, n, b.ncols())?;
    check_finite("lyap_chol B", b)?;
    if n == 0 {
        return Ok(DMatrix::zeros(0, 0));
    }
    let rs = real_schur(a)?;
    let bt = rs.z.transpose() * b;
    let ut = hammarling_quasi_triangular(&rs.t, &bt)?;
    Ok(rq_factor(&(&rs.z * ut)))
}
