//! The standing assumptions of H∞ output-feedback synthesis, checked before any γ is tried
//! (Glover & Doyle 1988, §2; Doyle, Glover, Khargonekar & Francis 1989, (A1)–(A4);
//! Zhou, Doyle & Glover 1996, §17.1; SLICOT SB10FD INFO = 1–4):
//!
//! - (A1) (A, B2) stabilizable and (C2, A) detectable: otherwise no controller stabilizes;
//! - (A2) D12 full column rank and D21 full row rank (checked in `normalize`);
//! - (A3) `[A − jωI  B2; C1  D12]` full column rank for every ω;
//! - (A4) `[A − jωI  B1; C2  D21]` full row rank for every ω.
//!
//! (A3)/(A4) failing means the X or Y Hamiltonian has imaginary-axis eigenvalues for every γ;
//! testing them up front turns a bisection that can never succeed into an error that names
//! the cause.

use super::plant::PartitionedPlant;
use crate::error::{NumericsError, Result};
use crate::lti::structure::{imaginary_axis_zeros, is_detectable, is_stabilizable};

/// Check (A1), (A3) and (A4); `tol` is passed to the structural tests (`None`: their defaults).
pub(crate) fn check(p: &PartitionedPlant, tol: Option<f64>) -> Result<()> {
    if !is_stabilizable(&p.a, &p.b2, tol)? {
        return Err(NumericsError::Assumption(
            "(A, B2) is not stabilizable: an unstable mode cannot be moved by the controls u"
                .into(),
        ));
    }
    if !is_detectable(&p.a, &p.c2, tol)? {
        return Err(NumericsError::Assumption(
            "(C2, A) is not detectable: an unstable mode is invisible in the measurements y".into(),
        ));
    }
    let z12 = imaginary_axis_zeros(&p.a, &p.b2, &p.c1, &p.d12, tol)?;
    if !z12.is_empty() {
        return Err(NumericsError::Assumption(format!(
            "[A − jωI, B2; C1, D12] loses column rank on the imaginary axis \
             (u → z has imaginary-axis zeros at ω = {z12:?} rad/s)"
        )));
    }
    let z21 = imaginary_axis_zeros(&p.a, &p.b1, &p.c2, &p.d21, tol)?;
    if !z21.is_empty() {
        return Err(NumericsError::Assumption(format!(
            "[A − jωI, B1; C2, D21] loses row rank on the imaginary axis \
             (w → y has imaginary-axis zeros at ω = {z21:?} rad/s)"
        )));
    }
    Ok(())
}
