//! Stability against the environment stiffness: the slave touching a spring `E` (the
//! `f_e = f_ea − E x_s` of eq. 4), E from 0 to 10⁴ N/m, for the continuous loop and the
//! sampled-data loop at Ts, at a fixed one-way delay (the design delay, default none).
//!
//! Yan & Salcudean (1996), Section III, "Hard Contact": κ₁ (designed for free motion) went
//! unstable in simulation from about 50 N/m, κ₅ (designed with E = 10 N/m in the plant)
//! stayed stable beyond 3000 N/m. Grid: 0 and a log grid from [`StiffnessSweepOptions::e_min_n_per_m`]
//! to [`StiffnessSweepOptions::e_max_n_per_m`]; the first loss is bisected (see
//! [`super::sweep`]). Verdicts as [`super::stability`]: eigenvalues without delay, the Nyquist
//! test with one.

use serde::Serialize;

use super::progress::Progress;
use super::stability::{ContinuousChecker, DiscreteChecker, PadeOptions};
use super::sweep::{run_sweep, Refine, Sweep};
use super::teleop_loop::{Delays, TeleopSystem};
use crate::error::{Result, SynthError};
use crate::norms::freqresp::logspace;
use crate::sim::layout::SignalLayout;
use crate::{DSs, Ss};

/// Options of [`stiffness_sweep`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StiffnessSweepOptions {
    /// Largest stiffness (N/m, default 10⁴).
    pub e_max_n_per_m: f64,
    /// Smallest non-zero stiffness of the log grid (N/m, default 1); 0 is always included.
    pub e_min_n_per_m: f64,
    /// Log-grid density (default 10 per decade).
    pub points_per_decade: usize,
    /// Relative width of the bisected boundary (default 1e-3).
    pub rel_tol: f64,
    /// One-way delays held fixed during the sweep (default none).
    pub delays: Delays,
    /// Padé orders for the growth rate of a delayed continuous loop.
    pub pade: PadeOptions,
}

impl Default for StiffnessSweepOptions {
    fn default() -> Self {
        Self {
            e_max_n_per_m: 1e4,
            e_min_n_per_m: 1.0,
            points_per_decade: 10,
            rel_tol: 1e-3,
            delays: Delays::none(),
            pade: PadeOptions::default(),
        }
    }
}

impl StiffnessSweepOptions {
    /// The grid: 0, then log-spaced from `e_min` to `e_max`.
    pub fn grid(&self) -> Result<Vec<f64>> {
        let (lo, hi) = (self.e_min_n_per_m, self.e_max_n_per_m);
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo) {
            return Err(SynthError::InvalidArgument(format!(
                "stiffness sweep: need 0 < e_min ≤ e_max, got {lo} and {hi}"
            )));
        }
        let decades = (hi / lo).log10();
        let n = (decades * self.points_per_decade.max(1) as f64).ceil() as usize + 1;
        let mut g = vec![0.0];
        g.extend(logspace(lo.log10(), hi.log10(), n.max(2)));
        Ok(g)
    }
}

/// Both sweeps over E.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StiffnessSweep {
    /// The one-way delays held during the sweep.
    pub delays: Delays,
    /// The continuous loop.
    pub continuous: Sweep,
    /// The sampled-data loop, when a discrete controller was given.
    pub discrete: Option<Sweep>,
    /// Its sample time.
    pub ts_s: Option<f64>,
    /// Its delay in samples each way, `round(T/Ts)`.
    pub delay_samples: Option<(usize, usize)>,
}

/// Sweep the environment stiffness for the continuous controller `k` and, when given, the
/// discrete controller `kd` (at its own sample time). `sys.environment` is replaced by a spring.
pub fn stiffness_sweep(
    sys: &TeleopSystem,
    k: &Ss,
    kd: Option<&DSs>,
    layout: &SignalLayout,
    opts: &StiffnessSweepOptions,
    progress: Progress,
) -> Result<StiffnessSweep> {
    let grid = opts.grid()?;
    let refine = Refine::Continuous {
        rel_tol: opts.rel_tol,
        abs_tol: 0.0,
    };
    let delays = opts.delays;
    let bar = progress.bar(grid.len() as u64, "E sweep (continuous)");
    let continuous = run_sweep(
        "environment stiffness E",
        "N/m",
        &grid,
        refine,
        &bar,
        &mut |e| {
            let s = sys.with_environment_spring(e)?;
            ContinuousChecker::new(&s, k, layout, opts.pade.clone(), true)?.check(&delays)
        },
    )?;
    let (discrete, ts_s, delay_samples) = match kd {
        Some(kd) => {
            let samples = delays.samples(kd.ts_s())?;
            let bar = progress.bar(grid.len() as u64, "E sweep (discrete)");
            let sweep = run_sweep(
                "environment stiffness E",
                "N/m",
                &grid,
                refine,
                &bar,
                &mut |e| {
                    let s = sys.with_environment_spring(e)?;
                    DiscreteChecker::new(&s, kd, layout)?.check(samples)
                },
            )?;
            (Some(sweep), Some(kd.ts_s()), Some(samples))
        }
        None => (None, None, None),
    };
    Ok(StiffnessSweep {
        delays,
        continuous,
        discrete,
        ts_s,
        delay_samples,
    })
}
