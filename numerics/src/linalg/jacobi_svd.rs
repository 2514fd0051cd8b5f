//! One-sided Jacobi SVD (Hestenes, "Inversion of matrices by biorthogonalization", J. SIAM 6,
//! 1958; Demmel & Veselić, "Jacobi's method is more accurate than QR", SIAM J. Matrix Anal.
//! Appl. 13(4), 1992, §4; Golub & Van Loan, *Matrix Computations*, 4th ed., 2013, §8.6.4):
//! the fallback of [`super::svd`] when nalgebra's Golub–Kahan SVD returns a wrong factorization
//! on `A`, `Aᴴ` and `A` with its columns reversed alike (seen on a 17×26 matrix with repeating
//! entries). It converges on every finite matrix, slower than Golub–Kahan (`O(m n²)` a sweep,
//! a handful of sweeps), and its answer is checked like the others.
//!
//! For `m ≥ n`, columns `p < q` of the working copy `W` (initially `A`) are made orthogonal by a
//! unitary `J` on the right, accumulated into `V` (initially `I`): with `α = ‖w_p‖²`,
//! `β = ‖w_q‖²`, `γ = w_pᴴ w_q`, the phase `e^{−iφ} = γ̄/|γ|` makes `[w_p, e^{−iφ} w_q]`'s Gram
//! matrix real, `[[α, |γ|], [|γ|, β]]`, and the symmetric Jacobi rotation `[[c, s], [−s, c]]` of
//! Golub & Van Loan's Algorithm 8.5.1 (`τ = (β − α)/(2|γ|)`, `t = sign(τ)/(|τ| + √(1 + τ²))`,
//! `c = 1/√(1 + t²)`, `s = t c`) diagonalizes it. Sweeps repeat until every pair has
//! `|γ| ≤ n ε √(αβ)` or a column of squared norm under `(ε‖A‖_F)²` (zero to working precision). Then `σ_j = ‖w_j‖`, `u_j = w_j/σ_j`, sorted descending; columns of `U` for
//! zero `σ` are completed to an orthonormal set by Gram–Schmidt against the unit vectors. For
//! `m < n` it factors `Aᴴ` and swaps the factors.

use nalgebra::{ComplexField, DMatrix, DVector};

use super::svd::Svd;
use crate::error::{NumericsError, Result};

/// Sweeps before giving up (convergence is quadratic; a few sweeps suffice in practice).
const MAX_SWEEPS: usize = 60;

/// The thin SVD of a nonempty finite `a` by one-sided Jacobi; `NoConvergence` naming `context`
/// if the sweeps run out.
pub fn jacobi_svd<T>(a: &DMatrix<T>, context: &str) -> Result<Svd<T>>
where
    T: ComplexField<RealField = f64>,
{
    if a.nrows() < a.ncols() {
        let t = tall(a.adjoint(), context)?;
        return Ok(Svd {
            u: t.v_t.adjoint(),
            singular_values: t.singular_values,
            v_t: t.u.adjoint(),
        });
    }
    tall(a.clone(), context)
}

/// The factorization of a matrix with at least as many rows as columns.
fn tall<T>(mut w: DMatrix<T>, context: &str) -> Result<Svd<T>>
where
    T: ComplexField<RealField = f64>,
{
    let n = w.ncols();
    let mut v = DMatrix::<T>::identity(n, n);
    let tol = n as f64 * f64::EPSILON;
    // Columns whose squared norm is below (ε‖A‖_F)² are zero to working precision: their
    // angle to the others is rounding noise, which no rotation brings under `tol`.
    let floor = (f64::EPSILON * w.norm()).powi(2);
    let mut converged = n < 2;
    for _ in 0..MAX_SWEEPS {
        if converged {
            break;
        }
        converged = true;
        for p in 0..n {
            for q in p + 1..n {
                converged &= !rotate(&mut w, &mut v, (p, q), tol, floor);
            }
        }
    }
    if !converged {
        return Err(NumericsError::NoConvergence {
            algorithm: "SVD (one-sided Jacobi)",
            iterations: MAX_SWEEPS,
            context: context.to_owned(),
        });
    }
    Ok(assemble(&w, &v, floor.sqrt()))
}

/// Orthogonalizes columns `p` and `q` of `w` (and applies the same rotation to `v`); whether
/// they were not yet orthogonal to `tol` (a column of squared norm under `floor` is zero).
fn rotate<T>(
    w: &mut DMatrix<T>,
    v: &mut DMatrix<T>,
    (p, q): (usize, usize),
    tol: f64,
    floor: f64,
) -> bool
where
    T: ComplexField<RealField = f64>,
{
    let alpha = w.column(p).norm_squared();
    let beta = w.column(q).norm_squared();
    if alpha <= floor || beta <= floor {
        return false;
    }
    let gamma = w.column(p).dotc(&w.column(q));
    let g = gamma.clone().modulus();
    if g == 0.0 || g <= tol * (alpha * beta).sqrt() {
        return false;
    }
    let phase = gamma.conjugate().unscale(g); // e^{−iφ}
    let tau = (beta - alpha) / (2.0 * g);
    let t = tau.signum() / (tau.abs() + (1.0 + tau * tau).sqrt());
    let c = 1.0 / (1.0 + t * t).sqrt();
    let s = t * c;
    for m in [w, v] {
        for i in 0..m.nrows() {
            let (x, y) = (m[(i, p)].clone(), m[(i, q)].clone() * phase.clone());
            m[(i, p)] = x.clone().scale(c) - y.clone().scale(s);
            m[(i, q)] = x.scale(s) + y.scale(c);
        }
    }
    true
}

/// `σ_j = ‖w_j‖`, `U`, `Vᴴ`, sorted by descending `σ`; the columns of `U` of the `w_j` that are
/// zero to working precision (norm at most `zero`, the rotations' floor) completed.
fn assemble<T>(w: &DMatrix<T>, v: &DMatrix<T>, zero: f64) -> Svd<T>
where
    T: ComplexField<RealField = f64>,
{
    let (m, n) = w.shape();
    let norms: Vec<f64> = (0..n).map(|j| w.column(j).norm()).collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| norms[j].total_cmp(&norms[i]));
    let mut u = DMatrix::<T>::zeros(m, n);
    let mut vv = DMatrix::<T>::zeros(n, n);
    let mut sigma = DVector::<f64>::zeros(n);
    for (k, &j) in order.iter().enumerate() {
        sigma[k] = norms[j];
        vv.set_column(k, &v.column(j));
        if norms[j] > zero && norms[j] > 0.0 {
            u.set_column(k, &w.column(j).unscale(norms[j]));
        }
    }
    complete(&mut u, &sigma, zero);
    Svd {
        u,
        singular_values: sigma,
        v_t: vv.adjoint(),
    }
}

/// Fills the columns of `u` left zero (`σ` at most `zero`) with unit vectors orthogonal to the
/// others (Gram–Schmidt, twice, against `e_1, e_2, …`).
fn complete<T>(u: &mut DMatrix<T>, sigma: &DVector<f64>, zero: f64)
where
    T: ComplexField<RealField = f64>,
{
    let (m, n) = u.shape();
    let mut candidate = 0;
    for k in 0..n {
        if sigma[k] > zero && sigma[k] > 0.0 {
            continue;
        }
        while candidate < m {
            let mut x = DVector::<T>::zeros(m);
            x[candidate] = T::one();
            candidate += 1;
            for _ in 0..2 {
                for j in (0..n).filter(|&j| j != k) {
                    let proj = u.column(j).dotc(&x);
                    x -= u.column(j) * proj;
                }
            }
            let norm = x.norm();
            if norm > 0.5 {
                u.set_column(k, &x.unscale(norm));
                break;
            }
        }
    }
}
