//! H2 norm of a continuous, stable, strictly proper system from a Cholesky factor of its
//! controllability gramian.
//!
//! `‖G‖₂² = (1/2π) ∫ ‖G(jω)‖_F² dω = tr(C P Cᵀ)` with `A P + P Aᵀ + B Bᵀ = 0` (Zhou, Doyle &
//! Glover, *Robust and Optimal Control*, 1996, ch. 4). With `P = U Uᵀ` from Hammarling's
//! method (Hammarling 1982, IMA J. Numer. Anal. 2; see [`crate::linalg::hammarling`]) this is
//! `‖C U‖_F`, a sum of squares that cannot cancel, so the norm keeps full relative accuracy even
//! when `P` is ill-conditioned.

use crate::error::{NumericsError, Result};
use crate::linalg::hammarling::lyap_chol;
use crate::Ss;

/// The H2 norm of a continuous system `(A, B, C, D)`.
///
/// Errors: [`NumericsError::InvalidArgument`] ("H2 norm infinite: D ≠ 0") if any entry of D is
/// nonzero; [`NumericsError::Unstable`] if A has an eigenvalue with Re λ ≥ 0 (the norm is then
/// infinite or undefined); [`NumericsError::NoConvergence`] from the Schur form.
pub fn h2_norm(sys: &Ss) -> Result<f64> {
    if sys.d().iter().any(|v| *v != 0.0) {
        return Err(NumericsError::InvalidArgument(
            "H2 norm infinite: D ≠ 0".into(),
        ));
    }
    if sys.nstates() == 0 {
        return Ok(0.0);
    }
    let u = lyap_chol(sys.a(), sys.b())?;
    Ok((sys.c() * u).norm())
}
