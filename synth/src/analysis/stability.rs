//! Stability verdicts of the unweighted loop, continuous and sampled-data, one value of the
//! environment and delay at a time.
//!
//! * **Continuous, no delay**: eigenvalues of the state-space loop of
//!   [`super::teleop_loop::closed_loop`] (internal stability: every state of devices and
//!   controller), exact up to rounding. The growth rate is the spectral abscissa `max Re λ`.
//! * **Continuous, with delay**: the exact-delay generalized Nyquist test of
//!   [`super::nyquist`] decides. The growth rate reported beside it is the spectral abscissa of a
//!   Padé loop (eq. 12) whose order is raised (4, 8, 16, 32) until the rightmost pole moves less
//!   than [`PadeOptions::rel_tol`]; the Padé loop's own verdict is kept as a cross-check
//!   (`pade_stable`). The Padé loop is not used for the verdict because a fixed order is wrong
//!   at large `ωT` (its phase error grows beyond `ωT ≈ order`).
//! * **Sampled-data at Ts**: eigenvalues of the loop of
//!   [`super::teleop_loop::discrete_closed_loop`]: devices discretized by zero-order hold, which
//!   is exact at the sampling instants when the actuator forces are held over each period
//!   (Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, 3rd ed., 1998, ch. 4,
//!   the discrete equivalent of a plant driven through a zero-order hold), the discrete controller, and the delay as an exact shift register of
//!   `d = round(T/Ts)` samples each way. Stable iff every `|λ| < 1`; the growth rate is
//!   `ln(max |λ|)/Ts`, directly comparable with the continuous spectral abscissa.

use serde::Serialize;

use super::nyquist::{NyquistLoop, NyquistVerdict};
use super::teleop_loop::{
    closed_loop_from, discrete_closed_loop_from, Delays, OpenLoop, TeleopSystem,
};
use crate::discretize::zoh::zoh;
use crate::error::{Result, SynthError};
use crate::linalg::eig::eigenvalues;
use crate::sim::layout::SignalLayout;
use crate::{DSs, Ss};

/// How a verdict was reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Eigenvalues of the continuous state-space loop (no delay).
    Eigenvalues,
    /// Generalized Nyquist criterion with the exact delay.
    Nyquist,
    /// Eigenvalues of the sampled-data loop (ZOH devices, shift-register delays).
    SampledEigenvalues,
}

/// The stability of one loop.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    /// Asymptotically stable.
    pub stable: bool,
    /// Decay rate of the slowest mode, 1/s (negative when stable): `max Re λ` (continuous; of
    /// the Padé loop when delayed) or `ln(max |λ|)/Ts` (sampled). `None` when not computed.
    pub growth_rate_per_s: Option<f64>,
    /// How `stable` was decided.
    pub method: Method,
    /// Padé order of the loop giving `growth_rate_per_s`, for a delayed continuous loop.
    pub pade_order: Option<usize>,
    /// The Padé loop's own verdict (a cross-check of the Nyquist one).
    pub pade_stable: Option<bool>,
    /// Details of the Nyquist test, when it decided.
    pub nyquist: Option<NyquistVerdict>,
}

/// Orders tried for the Padé growth rate of a delayed continuous loop.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PadeOptions {
    /// Orders tried in turn, increasing (default 4, 8, 16, 32).
    pub orders: Vec<usize>,
    /// Converged when the rightmost pole moves by at most `rel_tol·max(1, |λ|)` (default 1e-3).
    pub rel_tol: f64,
}

impl Default for PadeOptions {
    fn default() -> Self {
        Self {
            orders: vec![4, 8, 16, 32],
            rel_tol: 1e-3,
        }
    }
}

/// `max Re λ(a)` (−∞ for an empty matrix).
pub fn spectral_abscissa(a: &nalgebra::DMatrix<f64>) -> Result<f64> {
    Ok(eigenvalues(a)?
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max))
}

/// `max |λ(a)|` (0 for an empty matrix).
pub fn spectral_radius(a: &nalgebra::DMatrix<f64>) -> Result<f64> {
    Ok(eigenvalues(a)?.iter().map(|l| l.norm()).fold(0.0, f64::max))
}

/// The spectral abscissa of the Padé loop, raising the order until the rightmost pole settles:
/// `(abscissa, order)`. The last order is returned even if it has not settled.
pub fn pade_growth_rate(
    ol: &OpenLoop,
    k: &Ss,
    delays: &Delays,
    opts: &PadeOptions,
) -> Result<(f64, usize)> {
    if opts.orders.is_empty() {
        return Err(SynthError::InvalidArgument(
            "Padé options: at least one order".into(),
        ));
    }
    let mut last: Option<f64> = None;
    let mut result = (f64::NAN, 0);
    for &q in &opts.orders {
        let cl = closed_loop_from(ol, k, delays, q)?;
        let sigma = spectral_abscissa(cl.a())?;
        result = (sigma, q);
        if let Some(prev) = last {
            if (sigma - prev).abs() <= opts.rel_tol * sigma.abs().max(1.0) {
                break;
            }
        }
        last = Some(sigma);
    }
    Ok(result)
}

/// Continuous-loop verdicts for one system (one environment), reused across delays.
#[derive(Debug)]
pub struct ContinuousChecker<'a> {
    ol: OpenLoop,
    k: &'a Ss,
    nyquist: Option<NyquistLoop>,
    pade: PadeOptions,
    growth: bool,
}

impl<'a> ContinuousChecker<'a> {
    /// For `sys` closed by `k` (layout `layout`). `growth`: also compute the Padé growth rate of
    /// delayed loops (for plots; costs a few eigenvalue problems per delay).
    pub fn new(
        sys: &TeleopSystem,
        k: &'a Ss,
        layout: &SignalLayout,
        pade: PadeOptions,
        growth: bool,
    ) -> Result<Self> {
        let ol = OpenLoop::new(sys, layout)?;
        ol.check_controller(k)?;
        Ok(Self {
            ol,
            k,
            nyquist: None,
            pade,
            growth,
        })
    }

    /// The verdict at `delays`.
    pub fn check(&mut self, delays: &Delays) -> Result<Verdict> {
        delays.validate()?;
        if delays.is_zero() {
            let cl = closed_loop_from(&self.ol, self.k, delays, 1)?;
            let sigma = spectral_abscissa(cl.a())?;
            return Ok(Verdict {
                stable: sigma < 0.0,
                growth_rate_per_s: Some(sigma),
                method: Method::Eigenvalues,
                pade_order: None,
                pade_stable: None,
                nyquist: None,
            });
        }
        let nyq = match &mut self.nyquist {
            Some(n) => n,
            None => self.nyquist.insert(NyquistLoop::new(&self.ol, self.k)?),
        };
        let nv = nyq.verdict(delays)?;
        let (growth, order) = if self.growth {
            let (s, q) = pade_growth_rate(&self.ol, self.k, delays, &self.pade)?;
            (Some(s), Some(q))
        } else {
            (None, None)
        };
        Ok(Verdict {
            stable: nv.stable,
            growth_rate_per_s: growth,
            method: Method::Nyquist,
            pade_order: order,
            pade_stable: growth.map(|s| s < 0.0),
            nyquist: Some(nv),
        })
    }
}

/// Sampled-data verdicts for one system (one environment), reused across delays.
#[derive(Debug)]
pub struct DiscreteChecker<'a> {
    ol: OpenLoop,
    plant_d: DSs,
    kd: &'a DSs,
}

impl<'a> DiscreteChecker<'a> {
    /// For `sys` closed by the discrete controller `kd` at its sample time.
    pub fn new(sys: &TeleopSystem, kd: &'a DSs, layout: &SignalLayout) -> Result<Self> {
        let ol = OpenLoop::new(sys, layout)?;
        ol.check_controller(kd)?;
        let plant_d = zoh(&ol.plant, kd.ts_s())?;
        Ok(Self { ol, plant_d, kd })
    }

    /// The sample time.
    pub fn ts_s(&self) -> f64 {
        self.kd.ts_s()
    }

    /// The verdict with `samples = (master→slave, slave→master)` samples of delay.
    pub fn check(&self, samples: (usize, usize)) -> Result<Verdict> {
        let cl = discrete_closed_loop_from(&self.plant_d, &self.ol, self.kd, samples)?;
        let rho = spectral_radius(cl.a())?;
        Ok(Verdict {
            stable: rho < 1.0,
            growth_rate_per_s: Some(rho.max(f64::MIN_POSITIVE).ln() / self.kd.ts_s()),
            method: Method::SampledEigenvalues,
            pade_order: None,
            pade_stable: None,
            nyquist: None,
        })
    }
}
