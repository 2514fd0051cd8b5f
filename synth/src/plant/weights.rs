//! Weighting functions of the generalized plant: proper, stable SISO transfer functions
//! `W(s) = num(s)/den(s)`, written in a configuration as `{ num = [...], den = [...] }`
//! (coefficients highest power first, `den` defaulting to `[1.0]` for a constant).
//!
//! Yan & Salcudean (1996) weight the error outputs (`W_out = diag{W_1 … W_5}`, eq. 13) and the
//! exogenous inputs (`W_in = diag{1, 1, W_fm, W_fs, W_pm, W_ps, W_cm, W_cs}`, eq. 13): noise
//! `n = W n̂` and disturbances `d = W d̂` with `‖n̂‖₂, ‖d̂‖₂ ≤ 1`. A weight enters the plant as a
//! block, so it must be proper; and its poles become poles of the plant that no controller can
//! move, so it must be stable (poles in the open left half-plane) for the H∞ problem to be
//! stabilizable and detectable. Both are checked here, with errors that name the field.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SynthError};
use crate::linalg::eig::eigenvalues;
use crate::types::transfer_function::horner;
use crate::TransferFunction;

/// Default denominator of a weight: a constant.
fn unit_den() -> Vec<f64> {
    vec![1.0]
}

/// A weighting transfer function `num(s)/den(s)`, coefficients highest power first.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Weight {
    /// Numerator coefficients, highest power first.
    pub num: Vec<f64>,
    /// Denominator coefficients, highest power first (default `[1.0]`).
    #[serde(default = "unit_den")]
    pub den: Vec<f64>,
}

impl Weight {
    /// `num/den` (not validated here; [`Weight::check`] and the plant builder validate).
    pub fn new(num: &[f64], den: &[f64]) -> Self {
        Self {
            num: num.to_vec(),
            den: den.to_vec(),
        }
    }

    /// A constant weight `k`.
    pub fn constant(k: f64) -> Self {
        Self::new(&[k], &[1.0])
    }

    /// The weight multiplied by `k`.
    pub fn scaled(&self, k: f64) -> Self {
        Self {
            num: self.num.iter().map(|c| c * k).collect(),
            den: self.den.clone(),
        }
    }

    /// True when the numerator is identically zero (the signal is switched off but kept, so
    /// that the signal list does not change, as in the paper's κ₃ with `W_cm = W_cs = 0`).
    pub fn is_zero(&self) -> bool {
        self.num.iter().all(|&c| c == 0.0)
    }

    /// Value at complex frequency `s` (no validation; a zero denominator gives ∞/NaN).
    pub fn eval(&self, s: Complex64) -> Complex64 {
        horner(&self.num, s) / horner(&self.den, s)
    }

    /// The weight as a validated transfer function; `field` (e.g. `plant.errors[0].weight`)
    /// names it in any error. Checks: coefficients finite, denominator non-zero, proper, and
    /// every pole in the open left half-plane.
    pub fn transfer_function(&self, field: &str) -> Result<TransferFunction> {
        if self.num.is_empty() || self.den.is_empty() {
            return Err(SynthError::InvalidArgument(format!(
                "{field}: num and den need at least one coefficient"
            )));
        }
        if self.num.iter().chain(&self.den).any(|c| !c.is_finite()) {
            return Err(SynthError::NonFinite(format!("{field} coefficients")));
        }
        let (nd, dd) = (degree(&self.num), degree(&self.den));
        let dd = dd.ok_or_else(|| {
            SynthError::InvalidArgument(format!("{field}: denominator is identically zero"))
        })?;
        if let Some(nd) = nd.filter(|&nd| nd > dd) {
            return Err(SynthError::InvalidArgument(format!(
                "{field} is improper: numerator degree {nd} > denominator degree {dd}"
            )));
        }
        self.check_stable(field)?;
        TransferFunction::new(&self.num, &self.den)
            .map_err(|e| SynthError::InvalidArgument(format!("{field}: {e}")))
    }

    /// Validate (see [`Weight::transfer_function`]) without keeping the result.
    pub fn check(&self, field: &str) -> Result<()> {
        self.transfer_function(field).map(|_| ())
    }

    /// Poles are the roots of `den`: eigenvalues of its companion matrix.
    fn check_stable(&self, field: &str) -> Result<()> {
        let den = trim(&self.den);
        let n = den.len().saturating_sub(1);
        if n == 0 {
            return Ok(());
        }
        // Companion matrix of the monic denominator s^n + a_1 s^{n-1} + … + a_n.
        let lead = den[0];
        let comp = nalgebra::DMatrix::from_fn(n, n, |i, j| {
            if i == 0 {
                -den[j + 1] / lead
            } else if i == j + 1 {
                1.0
            } else {
                0.0
            }
        });
        let poles = eigenvalues(&comp)?;
        if let Some(p) = poles.iter().find(|p| p.re >= 0.0) {
            return Err(SynthError::InvalidArgument(format!(
                "{field} has a pole at {:.6}{:+.6}i in the closed right half-plane; \
                 weights must be stable",
                p.re, p.im
            )));
        }
        Ok(())
    }
}

/// Coefficients without leading zeros (at least one kept).
fn trim(c: &[f64]) -> &[f64] {
    let first = c
        .iter()
        .position(|&v| v != 0.0)
        .unwrap_or(c.len().saturating_sub(1));
    &c[first..]
}

/// Degree of a polynomial, `None` when it is identically zero.
fn degree(c: &[f64]) -> Option<usize> {
    c.iter()
        .position(|&v| v != 0.0)
        .map(|first| c.len() - 1 - first)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn improper_weight_names_the_field() {
        let w = Weight::new(&[1.0, 0.0, 0.0], &[1.0, 1.0]);
        let e = w.check("plant.errors[1].weight").unwrap_err().to_string();
        assert!(e.contains("plant.errors[1].weight is improper"), "{e}");
    }

    #[test]
    fn unstable_weight_is_rejected() {
        let w = Weight::new(&[1.0], &[1.0, -2.0]);
        let e = w
            .check("plant.noise.position_master")
            .unwrap_err()
            .to_string();
        assert!(e.contains("plant.noise.position_master has a pole"), "{e}");
    }

    #[test]
    fn zero_and_constant_weights_are_valid() {
        assert!(Weight::new(&[0.0], &[1.0, 1.0]).check("w").is_ok());
        assert!(Weight::new(&[0.0], &[1.0, 1.0]).is_zero());
        assert!(Weight::constant(2.5e-6).check("w").is_ok());
        // Leading zeros of the numerator do not count toward its degree.
        assert!(Weight::new(&[0.0, 0.0, 1.0], &[1.0, 1.0])
            .check("w")
            .is_ok());
    }
}
