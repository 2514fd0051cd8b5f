//! SISO rational transfer functions `num(s)/den(s)` and matrices of them.
//!
//! Coefficients are stored highest power first, as MATLAB, python-control and the `pade`
//! fixtures use. Conversion to state space lives in [`crate::lti::tf2ss`].

use num_complex::Complex64;

use crate::error::{NumericsError, Result};

/// A proper SISO transfer function `num(s)/den(s)`, coefficients highest power first.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    num: Vec<f64>,
    den: Vec<f64>,
}

/// Drop leading zeros (keeping at least one coefficient).
fn trim_leading_zeros(c: &[f64]) -> Vec<f64> {
    let first = c
        .iter()
        .position(|&v| v != 0.0)
        .unwrap_or(c.len().saturating_sub(1));
    c[first..].to_vec()
}

impl TransferFunction {
    /// `num/den`; both must be non-empty and finite, `den` not identically zero, and the
    /// function proper (degree of `num` ≤ degree of `den`).
    pub fn new(num: &[f64], den: &[f64]) -> Result<Self> {
        if num.is_empty() || den.is_empty() {
            return Err(NumericsError::InvalidArgument(
                "transfer function: numerator and denominator need at least one coefficient".into(),
            ));
        }
        if num.iter().chain(den).any(|v| !v.is_finite()) {
            return Err(NumericsError::NonFinite(
                "transfer function coefficients".into(),
            ));
        }
        if den.iter().all(|&v| v == 0.0) {
            return Err(NumericsError::InvalidArgument(
                "transfer function: denominator is zero".into(),
            ));
        }
        let num = trim_leading_zeros(num);
        let den = trim_leading_zeros(den);
        if num.len() > den.len() && num.iter().any(|&v| v != 0.0) {
            return Err(NumericsError::InvalidArgument(format!(
                "transfer function is improper: numerator degree {} > denominator degree {}",
                num.len() - 1,
                den.len() - 1
            )));
        }
        Ok(Self { num, den })
    }

    /// A constant gain.
    pub fn gain(k: f64) -> Result<Self> {
        Self::new(&[k], &[1.0])
    }

    /// Numerator coefficients, highest power first.
    pub fn num(&self) -> &[f64] {
        &self.num
    }

    /// Denominator coefficients, highest power first.
    pub fn den(&self) -> &[f64] {
        &self.den
    }

    /// Value at complex frequency `s`.
    pub fn eval(&self, s: Complex64) -> Complex64 {
        horner(&self.num, s) / horner(&self.den, s)
    }
}

/// Evaluate a polynomial (highest power first) at `s`.
pub fn horner(c: &[f64], s: Complex64) -> Complex64 {
    c.iter()
        .fold(Complex64::new(0.0, 0.0), |acc, &v| acc * s + v)
}

/// A p×m matrix of SISO transfer functions, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferMatrix {
    rows: Vec<Vec<TransferFunction>>,
}

impl TransferMatrix {
    /// From rows of entries; every row must have the same non-zero length.
    pub fn new(rows: Vec<Vec<TransferFunction>>) -> Result<Self> {
        let m = rows.first().map_or(0, Vec::len);
        if rows.is_empty() || m == 0 {
            return Err(NumericsError::Dimension(
                "transfer matrix must be at least 1×1".into(),
            ));
        }
        if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != m) {
            return Err(NumericsError::Dimension(format!(
                "transfer matrix row {i} has {} entries, row 0 has {m}",
                r.len()
            )));
        }
        Ok(Self { rows })
    }

    /// Number of outputs.
    pub fn noutputs(&self) -> usize {
        self.rows.len()
    }

    /// Number of inputs.
    pub fn ninputs(&self) -> usize {
        self.rows.first().map_or(0, Vec::len)
    }

    /// Entry (i, j).
    pub fn entry(&self, i: usize, j: usize) -> Option<&TransferFunction> {
        self.rows.get(i).and_then(|r| r.get(j))
    }

    /// The rows.
    pub fn rows(&self) -> &[Vec<TransferFunction>] {
        &self.rows
    }
}
