//! Position–position PD, the classical bilateral baseline: a virtual spring–damper couples the
//! scaled master position to the slave, and the master feels the coupling force scaled by n_f.
//!
//! ```text
//! e    = x_m / n_p − x_s
//! f_sa = k_p e + k_d ė
//! f_ma = −n_f (k_p e + k_d ė)
//! ```
//! `ė` is a backward difference through a first-order low-pass at `cutoff_rad_s` (Tustin), so
//! the D term does not amplify quantization noise. [`position_pd_ss`] is the same coupling in
//! continuous time, `C(s) = k_p + k_d s/(s/ω_c + 1)`, for the analyses.
//!
//! Power: the coupling delivers `f_ma v_m + f_sa v_s = c (v_s − n_f v_m)` to the ports, and
//! `ė = v_m/n_p − v_s`; with `n_f = 1/n_p` that is `−c ė`, the power into a spring (`k_p`) in
//! parallel with a damper in series with a spring (the filtered D term): passive, the lever of
//! the paper's forceps example (Section II's last paragraphs). Any other `n_f` is not.

use nalgebra::DMatrix;

use crate::error::{Result, SynthError};
use crate::Ss;

use super::Controller;

/// Inputs `[x_m, x_s]`, outputs `[f_ma, f_sa]`.
#[derive(Clone, Debug)]
pub struct PositionPd {
    kp_n_per_m: f64,
    kd_n_s_per_m: f64,
    n_p: f64,
    n_f: f64,
    ts_s: f64,
    alpha: f64,
    last_e: Option<f64>,
    de: f64,
}

impl PositionPd {
    /// Gains on the slave-side error, scalings, sample time and derivative filter cutoff.
    pub fn new(
        kp_n_per_m: f64,
        kd_n_s_per_m: f64,
        n_p: f64,
        n_f: f64,
        ts_s: f64,
        cutoff_rad_s: f64,
    ) -> Result<Self> {
        check(
            &[("k_p", kp_n_per_m), ("k_d", kd_n_s_per_m)],
            &[
                ("n_p", n_p),
                ("n_f", n_f),
                ("ts", ts_s),
                ("cutoff", cutoff_rad_s),
            ],
        )?;
        // Tustin low-pass: y_k = a y_{k-1} + (1 − a)·x_k with a = (2 − ωT)/(2 + ωT).
        let wt = cutoff_rad_s * ts_s;
        let alpha = (2.0 - wt) / (2.0 + wt);
        Ok(Self {
            kp_n_per_m,
            kd_n_s_per_m,
            n_p,
            n_f,
            ts_s,
            alpha,
            last_e: None,
            de: 0.0,
        })
    }
}

impl Controller for PositionPd {
    fn name(&self) -> &str {
        "position-position PD"
    }
    fn ninputs(&self) -> usize {
        2
    }
    fn noutputs(&self) -> usize {
        2
    }
    fn step(&mut self, y: &[f64], u: &mut [f64]) -> Result<()> {
        let ulen = u.len();
        let ([x_m, x_s], [f_ma, f_sa]) = (y, u) else {
            return Err(SynthError::Dimension(format!(
                "position PD takes y = [x_m, x_s] and gives u = [f_ma, f_sa]; got {} and {}",
                y.len(),
                ulen
            )));
        };
        let e = *x_m / self.n_p - *x_s;
        let raw = self.last_e.map_or(0.0, |last| (e - last) / self.ts_s);
        self.de = self.alpha * self.de + (1.0 - self.alpha) * raw;
        self.last_e = Some(e);
        let coupling = self.kp_n_per_m * e + self.kd_n_s_per_m * self.de;
        *f_sa = coupling;
        *f_ma = -self.n_f * coupling;
        Ok(())
    }
    fn reset(&mut self) {
        self.last_e = None;
        self.de = 0.0;
    }
}

/// The gains are finite and ≥ 0, the rest finite and > 0; the error names the first that is not.
fn check(non_negative: &[(&str, f64)], positive: &[(&str, f64)]) -> Result<()> {
    for (name, v) in non_negative {
        if !(v.is_finite() && *v >= 0.0) {
            return Err(SynthError::InvalidArgument(format!(
                "position PD: {name} must be ≥ 0, got {v}"
            )));
        }
    }
    for (name, v) in positive {
        if !(v.is_finite() && *v > 0.0) {
            return Err(SynthError::InvalidArgument(format!(
                "position PD: {name} must be > 0, got {v}"
            )));
        }
    }
    Ok(())
}

/// The continuous coupling `c = (k_p + k_d s/(s/ω_c + 1)) (x_m/n_p − x_s)`, `f_sa = c`,
/// `f_ma = −n_f c`: inputs `[x_m, x_s]`, outputs `[f_ma, f_sa]` (u = K y), one state.
pub fn position_pd_ss(
    kp_n_per_m: f64,
    kd_n_s_per_m: f64,
    cutoff_rad_s: f64,
    n_p: f64,
    n_f: f64,
) -> Result<Ss> {
    check(
        &[("k_p", kp_n_per_m), ("k_d", kd_n_s_per_m)],
        &[("n_p", n_p), ("n_f", n_f), ("cutoff", cutoff_rad_s)],
    )?;
    // k_d s/(τ s + 1) = k_d/τ − (k_d/τ)/(τ s + 1): state ẋ = (e − x)/τ, c = g e − (k_d/τ) x.
    let (tau, kd) = (1.0 / cutoff_rad_s, kd_n_s_per_m);
    let g = kp_n_per_m + kd / tau;
    let a = DMatrix::from_element(1, 1, -1.0 / tau);
    let b = DMatrix::from_row_slice(1, 2, &[1.0 / (tau * n_p), -1.0 / tau]);
    let c = DMatrix::from_row_slice(2, 1, &[n_f * kd / tau, -kd / tau]);
    let d = DMatrix::from_row_slice(2, 2, &[-n_f * g / n_p, n_f * g, g / n_p, -g]);
    Ok(Ss::new(a, b, c, d)?)
}
