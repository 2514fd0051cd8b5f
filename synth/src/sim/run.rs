//! The fixed-step closed loop. Each tick k (t = k·Ts), in the order the sites use:
//! the master reads its device and the newest slave measurement (delayed by `delay_meas`
//! samples), steps the controller, applies `f_ma` at once and sends `f_sa`, which the slave
//! applies `delay_cmd` samples later; then both devices are integrated over the period with
//! the actuator forces held.

use crate::control::Controller;
use crate::error::{Result, SynthError};

use super::dynamics::{environment_force, hand_force, Twin, TwinState};
use super::layout::{Measurement, SignalLayout};
use super::pattern::TickPattern;
use super::scenario::{interpolate, Operator, Scenario};
use super::trace::Trace;

/// A position beyond this (in m) means the loop has diverged: the devices move centimetres.
pub const DIVERGED_POSITION_M: f64 = 1.0;

/// How to run the loop.
#[derive(Clone, Debug)]
pub struct SimSetup {
    /// Control period in seconds.
    pub ts_s: f64,
    /// Master→slave delay in samples.
    pub delay_cmd_samples: usize,
    /// Slave→master delay in samples.
    pub delay_meas_samples: usize,
    /// RK4 substeps per period for the devices.
    pub substeps: usize,
    /// Which measurement feeds which controller input.
    pub layout: SignalLayout,
}

impl SimSetup {
    /// The same one-way delay each way, rounded to whole samples.
    pub fn with_delay(ts_s: f64, delay_s: f64, layout: SignalLayout) -> Result<Self> {
        if !(ts_s.is_finite() && ts_s > 0.0) {
            return Err(SynthError::InvalidArgument(format!(
                "ts must be > 0 s, got {ts_s}"
            )));
        }
        if !(delay_s.is_finite() && delay_s >= 0.0) {
            return Err(SynthError::InvalidArgument(format!(
                "delay must be ≥ 0 s, got {delay_s}"
            )));
        }
        let d = (delay_s / ts_s).round() as usize;
        Ok(Self {
            ts_s,
            delay_cmd_samples: d,
            delay_meas_samples: d,
            substeps: 4,
            layout,
        })
    }
}

fn saturate(f: f64, limit: Option<f64>) -> f64 {
    match limit {
        Some(l) => f.clamp(-l, l),
        None => f,
    }
}

/// Run `scenario` with `controller` (reset first). The trace stops early, marked diverged, if
/// a position leaves ±[`DIVERGED_POSITION_M`] or turns non-finite.
pub fn simulate(
    setup: &SimSetup,
    scenario: &Scenario,
    controller: &mut dyn Controller,
) -> Result<Trace> {
    run_loop(setup, scenario, controller, None)
}

/// [`simulate`] under the timing a real run showed ([`TickPattern`]): the master ticks only
/// where it did, and the slave applies each period the command the pattern's delay names
/// (`setup.delay_cmd_samples` is then unused).
pub fn simulate_observed(
    setup: &SimSetup,
    scenario: &Scenario,
    controller: &mut dyn Controller,
    pattern: &TickPattern,
) -> Result<Trace> {
    pattern.validate((scenario.duration_s / setup.ts_s).round() as usize)?;
    run_loop(setup, scenario, controller, Some(pattern))
}

fn run_loop(
    setup: &SimSetup,
    scenario: &Scenario,
    controller: &mut dyn Controller,
    pattern: Option<&TickPattern>,
) -> Result<Trace> {
    scenario.validate()?;
    let layout = &setup.layout;
    if controller.ninputs() != layout.inputs.len() || controller.noutputs() != layout.noutputs {
        return Err(SynthError::Dimension(format!(
            "controller is {}×{} (outputs×inputs) but the signal layout says {}×{}",
            controller.noutputs(),
            controller.ninputs(),
            layout.noutputs,
            layout.inputs.len()
        )));
    }
    controller.reset();
    let twin = Twin {
        master: scenario.master,
        slave: scenario.slave,
        operator: &scenario.operator,
        environment: &scenario.environment,
    };
    let steps = (scenario.duration_s / setup.ts_s).round() as usize;
    let mut trace = Trace::with_capacity(steps);
    // Every command sent and every slave measurement, by step: the slave applies the command
    // `delay_cmd` steps back, the master sees the measurement `delay_meas` steps back.
    let mut sent = Vec::with_capacity(steps);
    let mut measured: Vec<[f64; 2]> = Vec::with_capacity(steps);
    let (mut y, mut u) = (vec![0.0; layout.inputs.len()], vec![0.0; layout.noutputs]);
    let mut discarded = vec![0.0; layout.noutputs];
    let mut f_ma = 0.0;
    let mut s = TwinState::default();
    for k in 0..steps {
        let t = k as f64 * setup.ts_s;
        let f_h = hand_force(&scenario.operator, t, s.x_m, s.v_m);
        let f_e = environment_force(&scenario.environment, s.x_s, s.v_s);
        let (delay_cmd, delay_meas) = pattern
            .and_then(|p| p.delays(k))
            .unwrap_or((setup.delay_cmd_samples, setup.delay_meas_samples));
        measured.push([s.x_s, f_e]);
        let remote = k.checked_sub(delay_meas).map_or([0.0; 2], |j| measured[j]);
        if pattern.is_none_or(|p| p.ran(k)) {
            for (yi, m) in y.iter_mut().zip(&layout.inputs) {
                *yi = match m {
                    Measurement::MasterPosition => s.x_m,
                    Measurement::HandForce => f_h,
                    Measurement::SlavePosition => remote[0],
                    Measurement::EnvironmentForce => remote[1],
                };
            }
            controller.step(&y, &mut u)?;
            f_ma = saturate(u[layout.f_ma], scenario.force_limit_n);
        } else if pattern.is_some_and(|p| p.catch_up) {
            // Skipped by the host: the actuator holds f_ma, no command goes out, and the
            // catching-up controller steps on its last inputs (outputs unused).
            controller.step(&y, &mut discarded)?;
        }
        sent.push(u[layout.f_sa]);
        let applied = k.checked_sub(delay_cmd).map_or(0.0, |j| sent[j]);
        let f_sa = saturate(applied, scenario.force_limit_n);
        let x_ref = match &scenario.operator {
            Operator::Impedance { reference, .. } => interpolate(reference, t).0,
            Operator::Force { .. } => f64::NAN,
        };
        trace.push(t, x_ref, &s, f_h, f_e, f_ma, u[layout.f_sa], f_sa);
        twin.advance(&mut s, t, setup.ts_s, setup.substeps, f_ma, f_sa);
        let finite = [s.x_m, s.v_m, s.x_s, s.v_s].iter().all(|v| v.is_finite());
        if !finite || s.x_m.abs() > DIVERGED_POSITION_M || s.x_s.abs() > DIVERGED_POSITION_M {
            trace.diverged_at_s = Some(t + setup.ts_s);
            break;
        }
    }
    Ok(trace)
}
