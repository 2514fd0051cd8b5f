//! Closed-loop Bode data of the unweighted loop: the responses to the active hand force (and to
//! the active environment force) that Yan & Salcudean (1996) plot in Fig. 8 (κ₁), Fig. 10 (κ₂)
//! and Fig. 11 (κ₃): force tracking `f_ma/f_ha` against `n_f f_e/f_ha`, position tracking
//! `x_m/f_ha` against `n_p x_s/f_ha`. Ideal teleoperation makes each pair coincide.
//!
//! Computed with the exact delay by [`super::teleop_loop::ExactLoop`] (with no delay it is the
//! frequency response of the state-space loop). `f_e` is the force at the slave, undelayed.
//! With the slave in free motion (E = 0) `f_e ≡ 0`, so the force pair needs a contact stiffness.

use serde::Serialize;

use super::teleop_loop::{
    Delays, ExactLoop, OpenLoop, TeleopSystem, EXOGENOUS, OUTPUTS, OUT_F_MA, OUT_NF_FE,
};
use crate::error::{Result, SynthError};
use crate::sim::layout::SignalLayout;
use crate::Ss;

/// One closed-loop transfer function on the grid.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BodeCurve {
    /// Output signal (one of [`OUTPUTS`]).
    pub output: String,
    /// Input signal (one of [`EXOGENOUS`]).
    pub input: String,
    /// |G(jω)| (SI units of output per input).
    pub magnitude: Vec<f64>,
    /// 20 log₁₀ |G| (−∞, written as null in JSON, where G = 0).
    pub magnitude_db: Vec<f64>,
    /// Unwrapped phase in degrees.
    pub phase_deg: Vec<f64>,
}

/// Closed-loop Bode data for one environment and delay.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BodeData {
    /// Environment spring stiffness E (N/m) the data are for (the system's stiffness).
    pub environment_n_per_m: f64,
    /// One-way delays.
    pub delays: Delays,
    /// Frequencies (rad/s).
    pub w_rad_s: Vec<f64>,
    /// Every output of [`OUTPUTS`] for every input of [`EXOGENOUS`].
    pub curves: Vec<BodeCurve>,
}

impl BodeData {
    /// The curve from `input` to `output`.
    pub fn curve(&self, output: &str, input: &str) -> Option<&BodeCurve> {
        self.curves
            .iter()
            .find(|c| c.output == output && c.input == input)
    }
}

/// Unwrap a sequence of phases (rad) so successive values differ by less than π.
fn unwrap(phases: &[f64]) -> Vec<f64> {
    let tau = std::f64::consts::TAU;
    let mut out = Vec::with_capacity(phases.len());
    let mut offset = 0.0;
    let mut prev: Option<f64> = None;
    for &p in phases {
        if let Some(q) = prev {
            let d = p + offset - q;
            offset -= tau * (d / tau).round();
        }
        let v = p + offset;
        out.push(v);
        prev = Some(v);
    }
    out
}

/// Closed-loop Bode data of `sys` with controller `k` (layout `layout`) and one-way delays
/// `delays` (exact), over `w_rad_s`.
pub fn closed_loop_bode(
    sys: &TeleopSystem,
    k: &Ss,
    layout: &SignalLayout,
    delays: &Delays,
    w_rad_s: &[f64],
) -> Result<BodeData> {
    delays.validate()?;
    if let Some(w) = w_rad_s.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
        return Err(SynthError::InvalidArgument(format!(
            "Bode grid: frequency {w} rad/s must be finite and ≥ 0"
        )));
    }
    let ol = OpenLoop::new(sys, layout)?;
    let mut exact = ExactLoop::new(&ol, k)?;
    let responses = w_rad_s
        .iter()
        .map(|&w| exact.response(delays, w))
        .collect::<Result<Vec<_>>>()?;
    let mut curves = Vec::new();
    for (j, input) in EXOGENOUS.iter().enumerate() {
        for (i, output) in OUTPUTS.iter().enumerate() {
            let vals: Vec<_> = responses.iter().map(|g| g[(i, j)]).collect();
            let magnitude: Vec<f64> = vals.iter().map(|v| v.norm()).collect();
            let phases: Vec<f64> = vals.iter().map(|v| v.arg()).collect();
            curves.push(BodeCurve {
                output: (*output).to_string(),
                input: (*input).to_string(),
                magnitude_db: magnitude.iter().map(|m| 20.0 * m.log10()).collect(),
                magnitude,
                phase_deg: unwrap(&phases).iter().map(|p| p.to_degrees()).collect(),
            });
        }
    }
    Ok(BodeData {
        environment_n_per_m: sys.environment.stiffness_n_per_m,
        delays: *delays,
        w_rad_s: w_rad_s.to_vec(),
        curves,
    })
}

/// The force scaling achieved, `|f_ma| / |f_e|` in response to the hand force at `w_rad_s`
/// (use 0 for the static scaling): the design asks for `n_f`. Needs an environment that pushes
/// back (E ≠ 0), else `f_e ≡ 0` and the result is an error.
pub fn force_scaling(
    sys: &TeleopSystem,
    k: &Ss,
    layout: &SignalLayout,
    delays: &Delays,
    w_rad_s: f64,
) -> Result<f64> {
    let ol = OpenLoop::new(sys, layout)?;
    let g = ExactLoop::new(&ol, k)?.response(delays, w_rad_s)?;
    let (f_ma, nf_fe) = (g[(OUT_F_MA, 0)].norm(), g[(OUT_NF_FE, 0)].norm());
    if nf_fe == 0.0 {
        return Err(SynthError::InvalidArgument(format!(
            "force scaling: the environment force is zero at ω = {w_rad_s} rad/s (free motion?)"
        )));
    }
    Ok(f_ma * sys.n_f / nf_fe)
}

#[cfg(test)]
mod tests {
    use super::unwrap;

    #[test]
    fn unwrap_removes_jumps() {
        let p = [3.0, -3.0, -2.5, 3.1];
        let u = unwrap(&p);
        for w in u.windows(2) {
            assert!((w[1] - w[0]).abs() < std::f64::consts::PI);
        }
        assert!((u[1] - (-3.0 + std::f64::consts::TAU)).abs() < 1e-12);
    }
}
