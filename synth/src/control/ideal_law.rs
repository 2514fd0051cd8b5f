//! The ideal law of Yan & Salcudean (1996), eq. (5), a baseline needing both force sensors:
//!
//! ```text
//! f_ma = n_f f_e
//! f_sa = (f_h + (n_f − n_m n_p) f_e) / (n_m n_p),     n_m = m_m / m_s
//! ```
//!
//! With exact, undelayed measurements it gives `x_m = n_p x_s` and `f_ma = n_f f_e` for rigid
//! bodies, and for devices whose local loops scale with the masses (the assumed parameters do:
//! every master coefficient is 4× the slave's). It has no kinematic-correspondence term, so
//! position drifts, and delay destroys it: the reason the paper designs by H∞.

use crate::error::{Result, SynthError};

use super::Controller;

/// Inputs `[f_h, f_e]`, outputs `[f_ma, f_sa]`.
#[derive(Clone, Debug)]
pub struct IdealLaw {
    n_f: f64,
    n_m_n_p: f64,
}

impl IdealLaw {
    /// From the force scaling `n_f`, motion scaling `n_p` and mass ratio `n_m = m_m / m_s`.
    pub fn new(n_f: f64, n_p: f64, n_m: f64) -> Result<Self> {
        for (name, v) in [("n_f", n_f), ("n_p", n_p), ("n_m", n_m)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SynthError::InvalidArgument(format!(
                    "ideal law: {name} must be > 0, got {v}"
                )));
            }
        }
        Ok(Self {
            n_f,
            n_m_n_p: n_m * n_p,
        })
    }
}

impl Controller for IdealLaw {
    fn name(&self) -> &str {
        "ideal law (eq. 5)"
    }
    fn ninputs(&self) -> usize {
        2
    }
    fn noutputs(&self) -> usize {
        2
    }
    fn step(&mut self, y: &[f64], u: &mut [f64]) -> Result<()> {
        let ulen = u.len();
        let ([f_h, f_e], [f_ma, f_sa]) = (y, u) else {
            return Err(SynthError::Dimension(format!(
                "ideal law takes y = [f_h, f_e] and gives u = [f_ma, f_sa]; got {} and {}",
                y.len(),
                ulen
            )));
        };
        *f_ma = self.n_f * *f_e;
        *f_sa = (*f_h + (self.n_f - self.n_m_n_p) * *f_e) / self.n_m_n_p;
        Ok(())
    }
    fn reset(&mut self) {}
}
