//! Continuous algebraic Riccati equations by the Schur method.
//!
//! Laub, "A Schur method for solving algebraic Riccati equations", IEEE Trans. Automat. Control
//! 24(6), 1979, 913–921. For `Aᵀ X + X A − X G X + Q = 0` (G, Q symmetric, G possibly
//! indefinite as in the H∞ equations) the Hamiltonian
//!
//! ```text
//!     H = [  A   −G ]
//!         [ −Q  −Aᵀ ]
//! ```
//!
//! is brought to ordered real Schur form with its n stable eigenvalues first
//! ([`crate::linalg::schur_reorder`], Bai & Demmel 1993 swaps); the leading n Schur vectors
//! `[U₁₁; U₂₁]` span the stable invariant subspace and the stabilizing solution is
//! `X = U₂₁ U₁₁⁻¹` (Laub 1979), computed by an LU solve of `U₁₁ᵀ Xᵀ = U₂₁ᵀ` and symmetrized.
//!
//! Before that, `H` is balanced by a symplectic diagonal similarity `diag(D, D⁻¹)` with `D` a
//! power-of-two diagonal (Benner, "Symplectic balancing of Hamiltonian matrices", SIAM J. Sci.
//! Comput. 22(5), 2001; the variant scipy's `solve_continuous_are` uses: LAPACK `dgebal`
//! scaling of `|H|` without its diagonal, then `D = 2^round((log₂ d₂ − log₂ d₁)/2)`). This is the
//! Riccati equation for `D⁻¹ X D⁻¹` with `(D A D⁻¹, D G D, D⁻¹ Q D⁻¹)`; it changes no eigenvalue
//! and introduces no rounding error.
//!
//! Failure modes, each an error rather than a poor answer:
//! - eigenvalues of `H` with `|Re λ| ≤ IMAGINARY_AXIS_RTOL · ‖H_bal‖_F`, or a stable count
//!   other than n → [`NumericsError::ImaginaryAxis`] (no stabilizing solution, or not decidable in
//!   floating point);
//! - `U₁₁` singular or with reciprocal condition `1/√(1 + ‖X_bal‖²)` (exact in the 2-norm for
//!   orthonormal `[U₁₁; U₂₁]`, here bounded with the Frobenius norm) below `U11_RCOND_TOL` →
//!   [`NumericsError::Singular`] (the stable subspace is not a graph: no stabilizing solution).
//!
//! Accuracy: the error of `U₂₁ U₁₁⁻¹` is about `ε · cond(U₁₁) = ε √(1 + ‖X_bal‖²)` relative, so
//! a solution with a huge dominant eigenvalue is only that accurate; no Newton refinement is
//! applied, because in double precision its residual evaluation is itself at that noise level
//! (tried on `reference/care/care_s3`: it lowered the residual but moved X 100× further from the
//! exact solution). A Hamiltonian eigenvalue on the axis that is defective (a Jordan block, as
//! at the collision of two eigenvalues) is perturbed by O(√ε ‖H‖) in floating point and can
//! escape the imaginary-axis test; callers deciding feasibility (the H∞ γ-iteration) should also
//! look at `residual_rel` and at the closed-loop margin.

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::linalg::balance::balance_scaling;
use crate::linalg::eig::quasi_triangular_eigenvalues;
use crate::linalg::lyapunov::{symmetrize, SYMMETRY_RTOL};
use crate::linalg::schur_reorder::stable_first;
use crate::linalg::sylvester::check_square;
use crate::types::state_space::{check_finite, check_shape};

/// Eigenvalues of the (balanced) Hamiltonian with `|Re λ| ≤ IMAGINARY_AXIS_RTOL · ‖H‖_F` count
/// as lying on the imaginary axis.
pub const IMAGINARY_AXIS_RTOL: f64 = 1e-10;

/// `U₁₁` counts as singular when its estimated reciprocal condition number is below this.
pub const U11_RCOND_TOL: f64 = 1e-12;

/// A solution of a continuous algebraic Riccati equation.
#[derive(Clone, Debug)]
pub struct CareSolution {
    /// The stabilizing solution X (symmetric).
    pub x: DMatrix<f64>,
    /// `‖Aᵀ X + X A − X G X + Q‖_F / (‖Aᵀ X‖_F + ‖X A‖_F + ‖X G X‖_F + ‖Q‖_F)`.
    pub residual_rel: f64,
}

/// Validate a square matrix of order n that must be symmetric.
fn check_symmetric(name: &str, m: &DMatrix<f64>, n: usize) -> Result<()> {
    check_shape(name, m, n, n)?;
    check_finite(name, m)?;
    let asym = (m - m.transpose()).norm();
    if asym > SYMMETRY_RTOL * m.norm() {
        return Err(NumericsError::InvalidArgument(format!(
            "{name} must be symmetric (‖{name} − {name}ᵀ‖_F = {asym:e})"
        )));
    }
    Ok(())
}

/// The symplectic scaling `D` (powers of two) for the Hamiltonian of `(A, G, Q)`.
fn symplectic_scaling(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut m = DMatrix::<f64>::zeros(2 * n, 2 * n);
    for j in 0..n {
        for i in 0..n {
            m[(i, j)] = a[(i, j)].abs();
            m[(i, n + j)] = g[(i, j)].abs();
            m[(n + i, j)] = q[(i, j)].abs();
            m[(n + i, n + j)] = a[(j, i)].abs();
        }
    }
    for i in 0..2 * n {
        m[(i, i)] = 0.0;
    }
    let d = balance_scaling(&m);
    (0..n)
        .map(|i| 2f64.powf(((d[n + i].log2() - d[i].log2()) / 2.0).round()))
        .collect()
}

/// The Hamiltonian `[DAD⁻¹, −DGD; −D⁻¹QD⁻¹, −(DAD⁻¹)ᵀ]`.
fn scaled_hamiltonian(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    d: &[f64],
) -> DMatrix<f64> {
    let n = a.nrows();
    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    for j in 0..n {
        for i in 0..n {
            let aij = a[(i, j)] * d[i] / d[j];
            h[(i, j)] = aij;
            h[(n + j, n + i)] = -aij;
            h[(i, n + j)] = -g[(i, j)] * d[i] * d[j];
            h[(n + i, j)] = -q[(i, j)] / (d[i] * d[j]);
        }
    }
    h
}

/// `‖Aᵀ X + X A − X G X + Q‖_F / (‖Aᵀ X‖_F + ‖X A‖_F + ‖X G X‖_F + ‖Q‖_F)`.
pub fn riccati_residual_rel(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let xa = x * a;
    let atx = xa.transpose();
    let xgx = x * g * x;
    let res = &atx + &xa - &xgx + q;
    let den = atx.norm() + xa.norm() + xgx.norm() + q.norm();
    if den == 0.0 {
        0.0
    } else {
        res.norm() / den
    }
}

/// The stabilizing solution of `Aᵀ X + X A − X G X + Q = 0` (G, Q symmetric; G may be
/// indefinite), with `A − G X` stable, by Laub's Schur method on the balanced Hamiltonian.
///
/// Errors: [`NumericsError::Dimension`] / [`NumericsError::NonFinite`] on bad shapes or values,
/// [`NumericsError::InvalidArgument`] if G or Q is not symmetric (to `SYMMETRY_RTOL`),
/// [`NumericsError::ImaginaryAxis`] if the Hamiltonian has eigenvalues with
/// `|Re λ| ≤ IMAGINARY_AXIS_RTOL · ‖H_bal‖_F` (or not exactly n stable ones),
/// [`NumericsError::Singular`] if `U₁₁` is singular or its reciprocal condition is below
/// `U11_RCOND_TOL`, [`NumericsError::NoConvergence`] from the Schur form.
pub fn riccati_hamiltonian(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
) -> Result<CareSolution> {
    let n = check_square("Riccati A", a)?;
    check_symmetric("Riccati G", g, n)?;
    check_symmetric("Riccati Q", q, n)?;
    if n == 0 {
        return Ok(CareSolution {
            x: DMatrix::zeros(0, 0),
            residual_rel: 0.0,
        });
    }
    let d = symplectic_scaling(a, g, q);
    let h = scaled_hamiltonian(a, g, q, &d);
    let (rs, k) = stable_first(&h)?;

    let min_abs_real = quasi_triangular_eigenvalues(&rs.t)
        .iter()
        .map(|l| l.re.abs())
        .fold(f64::INFINITY, f64::min);
    if k != n || min_abs_real <= IMAGINARY_AXIS_RTOL * h.norm() {
        return Err(NumericsError::ImaginaryAxis {
            what: format!(
                "Riccati Hamiltonian ({k} of {} eigenvalues in Re λ < 0, tolerance {:e})",
                2 * n,
                IMAGINARY_AXIS_RTOL * h.norm()
            ),
            min_abs_real,
        });
    }

    let u11t = rs.z.view((0, 0), (n, n)).transpose();
    let u21t = rs.z.view((n, 0), (n, n)).transpose();
    let mut x = u11t
        .lu()
        .solve(&u21t)
        .ok_or_else(|| {
            NumericsError::Singular("Riccati: U11 is singular (no stabilizing solution)".into())
        })?
        .transpose();
    let rcond = 1.0 / (1.0 + x.norm_squared()).sqrt();
    if !rcond.is_finite() || rcond < U11_RCOND_TOL || x.iter().any(|v| !v.is_finite()) {
        return Err(NumericsError::Singular(format!(
            "Riccati: U11 ill-conditioned (rcond ≈ {rcond:e} < {U11_RCOND_TOL:e}); no \
             stabilizing solution to working precision"
        )));
    }
    symmetrize(&mut x);
    // X = D X̃ D.
    for j in 0..n {
        for i in 0..n {
            x[(i, j)] *= d[i] * d[j];
        }
    }
    let residual_rel = riccati_residual_rel(a, g, q, &x);
    Ok(CareSolution { x, residual_rel })
}

/// The stabilizing solution of `Aᵀ X + X A − X B R⁻¹ Bᵀ X + Q = 0` (`A` n×n, `B` n×m, `Q` n×n
/// symmetric, `R` m×m symmetric positive definite), through [`riccati_hamiltonian`] with
/// `G = B R⁻¹ Bᵀ` formed from the Cholesky factor of R. `residual_rel` is that of the
/// equation with this G.
///
/// Errors: those of [`riccati_hamiltonian`], and [`NumericsError::InvalidArgument`] if R is not
/// symmetric positive definite.
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<CareSolution> {
    let n = check_square("CARE A", a)?;
    let m = b.ncols();
    check_shape("CARE B", b, n, m)?;
    check_finite("CARE B", b)?;
    check_symmetric("CARE R", r, m)?;
    let chol = r.clone().cholesky().ok_or_else(|| {
        NumericsError::InvalidArgument("CARE R must be symmetric positive definite".into())
    })?;
    // G = B R⁻¹ Bᵀ = Wᵀ W with W = L⁻¹ Bᵀ: symmetric positive semidefinite by construction.
    let w = chol
        .l()
        .solve_lower_triangular(&b.transpose())
        .ok_or_else(|| NumericsError::Singular("CARE: Cholesky factor of R".into()))?;
    let g = w.transpose() * &w;
    riccati_hamiltonian(a, &g, q)
}
