//! Stability against the one-way network delay `T` (the same each way, `W_T = e^{−sT}` on the
//! command and on the returned measurements, Fig. 6 of Yan & Salcudean 1996), T from 0 to
//! 200 ms, for the continuous loop (exact delay, by the Nyquist test of [`super::nyquist`]) and
//! the sampled-data loop at Ts (exact sample delay `d = round(T/Ts)`, eigenvalues). The
//! environment is the system's own (free motion for κ₁).
//!
//! The continuous grid is 0 and a log grid from [`DelaySweepOptions::t_min_s`]; the discrete
//! grid is every sample count the continuous grid rounds to, and its boundary is bisected over
//! whole samples, so its limits are multiples of Ts.

use serde::Serialize;

use super::progress::Progress;
use super::stability::{ContinuousChecker, DiscreteChecker, PadeOptions};
use super::sweep::{run_sweep, Refine, Sweep};
use super::teleop_loop::{Delays, TeleopSystem};
use crate::error::{Result, SynthError};
use crate::norms::freqresp::logspace;
use crate::sim::layout::SignalLayout;
use crate::{DSs, Ss};

/// Options of [`delay_sweep`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DelaySweepOptions {
    /// Largest one-way delay (s, default 0.2).
    pub t_max_s: f64,
    /// Smallest non-zero delay of the log grid (s, default 1e-4); 0 is always included.
    pub t_min_s: f64,
    /// Log-grid density (default 12 per decade).
    pub points_per_decade: usize,
    /// Relative width of the bisected boundary (default 1e-3).
    pub rel_tol: f64,
    /// Absolute width of the bisected boundary (s, default 1e-6).
    pub abs_tol_s: f64,
    /// Padé orders for the growth-rate curve of the continuous loop.
    pub pade: PadeOptions,
    /// Compute the Padé growth rate at every continuous point (for the plot; default true).
    pub growth_curve: bool,
}

impl Default for DelaySweepOptions {
    fn default() -> Self {
        Self {
            t_max_s: 0.2,
            t_min_s: 1e-4,
            points_per_decade: 12,
            rel_tol: 1e-3,
            abs_tol_s: 1e-6,
            pade: PadeOptions::default(),
            growth_curve: true,
        }
    }
}

impl DelaySweepOptions {
    /// The continuous grid: 0, then log-spaced from `t_min` to `t_max`.
    pub fn grid(&self) -> Result<Vec<f64>> {
        let (lo, hi) = (self.t_min_s, self.t_max_s);
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo) {
            return Err(SynthError::InvalidArgument(format!(
                "delay sweep: need 0 < t_min ≤ t_max, got {lo} s and {hi} s"
            )));
        }
        let n = ((hi / lo).log10() * self.points_per_decade.max(1) as f64).ceil() as usize + 1;
        let mut g = vec![0.0];
        g.extend(logspace(lo.log10(), hi.log10(), n.max(2)));
        Ok(g)
    }
}

/// Both sweeps over T.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DelaySweep {
    /// The continuous loop with the exact delay (values in s).
    pub continuous: Sweep,
    /// The sampled-data loop (values in s, multiples of `ts_s`).
    pub discrete: Option<Sweep>,
    /// Its sample time.
    pub ts_s: Option<f64>,
}

/// Sweep the one-way delay for `k` and, when given, `kd` (at its own sample time).
pub fn delay_sweep(
    sys: &TeleopSystem,
    k: &Ss,
    kd: Option<&DSs>,
    layout: &SignalLayout,
    opts: &DelaySweepOptions,
    progress: Progress,
) -> Result<DelaySweep> {
    let grid = opts.grid()?;
    let mut checker = ContinuousChecker::new(sys, k, layout, opts.pade.clone(), opts.growth_curve)?;
    let bar = progress.bar(grid.len() as u64, "delay sweep (continuous)");
    let continuous = run_sweep(
        "one-way delay T",
        "s",
        &grid,
        Refine::Continuous {
            rel_tol: opts.rel_tol,
            abs_tol: opts.abs_tol_s,
        },
        &bar,
        &mut |t| checker.check(&Delays::symmetric(t)),
    )?;
    let (discrete, ts_s) = match kd {
        Some(kd) => {
            let ts = kd.ts_s();
            let checker = DiscreteChecker::new(sys, kd, layout)?;
            let d_max = (opts.t_max_s / ts).round();
            let samples: Vec<f64> = grid.iter().map(|t| (t / ts).round().min(d_max)).collect();
            let bar = progress.bar(samples.len() as u64, "delay sweep (discrete)");
            let sweep = run_sweep(
                "one-way delay T",
                "samples",
                &samples,
                Refine::Integer,
                &bar,
                &mut |d| {
                    let d = d as usize;
                    checker.check((d, d))
                },
            )?;
            (Some(sweep.scaled(ts, "s")), Some(ts))
        }
        None => (None, None),
    };
    Ok(DelaySweep {
        continuous,
        discrete,
        ts_s,
    })
}
