//! Transfer function to state space.
//!
//! A proper SISO `num(s)/den(s)` is realized in controllable canonical form, the realization
//! MATLAB's `tf2ss` returns (T. Kailath, *Linear Systems*, 1980, §2.1; Zhou, Doyle & Glover,
//! *Robust and Optimal Control*, 1996, §3.5). With `den = s^n + a₁s^{n−1} + … + aₙ` (after
//! dividing by the leading coefficient) and `num = b₀s^n + … + bₙ`:
//!
//! ```text
//!       ┌ −a₁ −a₂ … −aₙ ┐       ┌ 1 ┐
//!   A = │  1   0  …  0  │,  B = │ 0 │,  C = [b₁−a₁b₀ … bₙ−aₙb₀],  D = b₀.
//!       │      ⋱  ⋱     │       │ ⋮ │
//!       └  0   …  1  0  ┘       └ 0 ┘
//! ```
//!
//! A transfer matrix is realized entry by entry, each row assembled by `hstack` and the rows by
//! `vstack` ([`crate::lti::interconnect`]); the result has the sum of the entries' orders and is in
//! general not minimal (entries sharing poles give repeated modes): call
//! [`crate::lti::minreal::minreal`] on it when a minimal realization is needed.

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::lti::interconnect::{hstack, vstack};
use crate::types::{TransferFunction, TransferMatrix};
use crate::Ss;

/// A state-space realization (controllable canonical form) of a proper SISO transfer function;
/// a constant has no states.
pub fn tf2ss(tf: &TransferFunction) -> Result<Ss> {
    let den = tf.den();
    let lead = den[0];
    if lead == 0.0 {
        return Err(NumericsError::InvalidArgument(
            "transfer function: leading denominator coefficient is zero".into(),
        ));
    }
    let n = den.len() - 1;
    if tf.num().len() > den.len() {
        return Err(NumericsError::InvalidArgument(format!(
            "transfer function is improper: numerator has {} coefficients, denominator {}",
            tf.num().len(),
            den.len()
        )));
    }
    // Monic denominator; numerator padded on the left to n+1 coefficients.
    let a_coef: Vec<f64> = den.iter().map(|v| v / lead).collect();
    let mut b_coef = vec![0.0; den.len() - tf.num().len()];
    b_coef.extend(tf.num().iter().map(|v| v / lead));
    let d0 = b_coef[0];

    let mut a = DMatrix::zeros(n, n);
    for j in 0..n {
        a[(0, j)] = -a_coef[j + 1];
    }
    for i in 1..n {
        a[(i, i - 1)] = 1.0;
    }
    let mut b = DMatrix::zeros(n, 1);
    if n > 0 {
        b[(0, 0)] = 1.0;
    }
    let c = DMatrix::from_fn(1, n, |_, j| b_coef[j + 1] - a_coef[j + 1] * d0);
    Ss::new(a, b, c, DMatrix::from_element(1, 1, d0))
}

/// A state-space realization of a transfer matrix, entry by entry (not minimal in general; see
/// the module documentation).
pub fn tfm2ss(tfm: &TransferMatrix) -> Result<Ss> {
    let mut rows: Option<Ss> = None;
    for row in tfm.rows() {
        let mut acc: Option<Ss> = None;
        for entry in row {
            let g = tf2ss(entry)?;
            acc = Some(match acc {
                None => g,
                Some(prev) => hstack(&prev, &g)?,
            });
        }
        let row_sys =
            acc.ok_or_else(|| NumericsError::Dimension("transfer matrix row is empty".into()))?;
        rows = Some(match rows {
            None => row_sys,
            Some(prev) => vstack(&prev, &row_sys)?,
        });
    }
    rows.ok_or_else(|| NumericsError::Dimension("transfer matrix has no rows".into()))
}
