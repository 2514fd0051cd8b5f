//! Real Schur form and eigenvalues through nalgebra, always with an iteration cap.
//!
//! nalgebra's `Schur::new` iterates without bound and can loop forever on some inputs; every
//! caller in this crate goes through [`real_schur`], which passes a cap and turns a miss into
//! [`SynthError::NoConvergence`].

use nalgebra::{DMatrix, Schur};
use num_complex::Complex64;

use crate::error::{Result, SynthError};

/// QR sweeps allowed per eigenvalue before giving up (LAPACK's `dhseqr` uses 30 per eigenvalue).
const SWEEPS_PER_EIGENVALUE: usize = 60;

/// A real Schur decomposition `A = Z T Zᵀ`, `Z` orthogonal, `T` quasi-upper-triangular.
#[derive(Clone, Debug)]
pub struct RealSchur {
    /// The quasi-triangular factor.
    pub t: DMatrix<f64>,
    /// The orthogonal Schur vectors.
    pub z: DMatrix<f64>,
}

/// The real Schur form of a square matrix.
pub fn real_schur(a: &DMatrix<f64>) -> Result<RealSchur> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(SynthError::Dimension(format!(
            "Schur form needs a square matrix, got {}×{}",
            n,
            a.ncols()
        )));
    }
    if n == 0 {
        return Ok(RealSchur {
            t: DMatrix::zeros(0, 0),
            z: DMatrix::zeros(0, 0),
        });
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(SynthError::NonFinite(
            "matrix passed to the Schur form".into(),
        ));
    }
    let cap = SWEEPS_PER_EIGENVALUE * n.max(10);
    let schur = Schur::try_new(a.clone(), f64::EPSILON, cap).ok_or(SynthError::NoConvergence {
        algorithm: "real Schur (nalgebra)",
        iterations: cap,
    })?;
    let (z, t) = schur.unpack();
    Ok(RealSchur { t, z })
}

/// Eigenvalues of a quasi-triangular `T`, read off its 1×1 and 2×2 diagonal blocks.
pub fn quasi_triangular_eigenvalues(t: &DMatrix<f64>) -> Vec<Complex64> {
    let n = t.nrows();
    let mut out = Vec::with_capacity(n);
    let mut i = 0;
    while i < n {
        if i + 1 < n && t[(i + 1, i)] != 0.0 {
            let (a, b, c, d) = (t[(i, i)], t[(i, i + 1)], t[(i + 1, i)], t[(i + 1, i + 1)]);
            let mean = 0.5 * (a + d);
            let disc = 0.25 * (a - d) * (a - d) + b * c;
            if disc < 0.0 {
                let im = (-disc).sqrt();
                out.push(Complex64::new(mean, im));
                out.push(Complex64::new(mean, -im));
            } else {
                let s = disc.sqrt();
                out.push(Complex64::new(mean + s, 0.0));
                out.push(Complex64::new(mean - s, 0.0));
            }
            i += 2;
        } else {
            out.push(Complex64::new(t[(i, i)], 0.0));
            i += 1;
        }
    }
    out
}

/// Eigenvalues of a square matrix (through its real Schur form).
pub fn eigenvalues(a: &DMatrix<f64>) -> Result<Vec<Complex64>> {
    Ok(quasi_triangular_eigenvalues(&real_schur(a)?.t))
}
