//! Real Schur form and eigenvalues, always with an iteration cap.
//!
//! [`real_schur`] is LAPACK's small-matrix path ported in [`crate::linalg::hqr`]: Householder
//! Hessenberg reduction (`dgehd2`, `dorghr`) and the Francis double-shift QR iteration of
//! `dlahqr` (Ahues–Tisseur deflation, exceptional shifts, `dlanv2`-standardized 2×2 blocks),
//! capped at `30 · max(10, n)` iterations per deflation. nalgebra's `Schur::new` iterates
//! without bound (and its capped variant has no exceptional shifts); nothing in this crate calls
//! it on a general matrix.

use nalgebra::DMatrix;
use num_complex::Complex64;

#[cfg(doc)]
use crate::error::NumericsError;
use crate::error::Result;
use crate::linalg::hqr::hqr_schur;

/// A real Schur decomposition `A = Z T Zᵀ`, `Z` orthogonal, `T` quasi-upper-triangular.
#[derive(Clone, Debug)]
pub struct RealSchur {
    /// The quasi-triangular factor.
    pub t: DMatrix<f64>,
    /// The orthogonal Schur vectors.
    pub z: DMatrix<f64>,
}

/// The real Schur form `A = Z T Zᵀ` of a square matrix: `T` upper quasi-triangular with exact
/// zeros below its block diagonal, each 2×2 diagonal block a complex-conjugate pair in LAPACK's
/// standard form (equal diagonal entries, off-diagonal entries of opposite sign), real
/// eigenvalues on 1×1 blocks. No balancing is applied.
///
/// Errors: [`NumericsError::Dimension`] if `a` is not square, [`NumericsError::NonFinite`] on a NaN
/// or infinite entry, [`NumericsError::NoConvergence`] if the QR iteration hits its cap
/// (`30 · max(10, n)` iterations for one deflation).
pub fn real_schur(a: &DMatrix<f64>) -> Result<RealSchur> {
    hqr_schur(a)
}

/// Eigenvalues of a quasi-triangular `T`, read off its 1×1 and 2×2 diagonal blocks (a 2×2
/// block with real eigenvalues, as other Schur forms may leave, gives both).
pub fn quasi_triangular_eigenvalues(t: &DMatrix<f64>) -> Vec<Complex64> {
    let n = t.nrows();
    let mut out = Vec::with_capacity(n);
    let mut i = 0;
    while i < n {
        if i + 1 < n && t[(i + 1, i)] != 0.0 {
            let (l1, l2) =
                block_eigenvalues(t[(i, i)], t[(i, i + 1)], t[(i + 1, i)], t[(i + 1, i + 1)]);
            out.push(l1);
            out.push(l2);
            i += 2;
        } else {
            out.push(Complex64::new(t[(i, i)], 0.0));
            i += 1;
        }
    }
    out
}

/// The eigenvalues of `[a b; c d]`, the one with Im ≥ 0 (or the larger real one) first.
/// Computed on the block scaled to unit 1-norm, so that `b c` neither underflows nor
/// overflows; a standardized complex block (`a = d`, `b c < 0`) gives `a ± i √|b| √|c|`
/// as in LAPACK `dlanv2`.
fn block_eigenvalues(a: f64, b: f64, c: f64, d: f64) -> (Complex64, Complex64) {
    if a == d && b != 0.0 && c != 0.0 && b.signum() != c.signum() {
        let im = b.abs().sqrt() * c.abs().sqrt();
        return (Complex64::new(a, im), Complex64::new(a, -im));
    }
    let s = a.abs() + b.abs() + c.abs() + d.abs();
    let (a, b, c, d) = (a / s, b / s, c / s, d / s);
    let mean = 0.5 * (a + d);
    let disc = 0.25 * (a - d) * (a - d) + b * c;
    if disc < 0.0 {
        let im = (-disc).sqrt();
        (
            Complex64::new(s * mean, s * im),
            Complex64::new(s * mean, -s * im),
        )
    } else {
        let r = disc.sqrt();
        (
            Complex64::new(s * (mean + r), 0.0),
            Complex64::new(s * (mean - r), 0.0),
        )
    }
}

/// Eigenvalues of a square matrix (through its real Schur form).
pub fn eigenvalues(a: &DMatrix<f64>) -> Result<Vec<Complex64>> {
    Ok(quasi_triangular_eigenvalues(&real_schur(a)?.t))
}
