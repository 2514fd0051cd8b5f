//! How much delay variation a design tolerates (issue 18, "a design margin for delay
//! variation"): the closed loop of [`super::simulate_observed`] under order-preserving jitter of
//! growing amplitude, against the same loop under the fixed delay it was designed for.
//!
//! **The variation.** Each direction is a FIFO link: the sample sent at step `j` would arrive
//! at `j + d + U_j`, `U_j` uniform on the integers of `[−J, J]` samples, but never before its
//! predecessor (order preserved, as on TCP and as linkem emulates `--jitter-ms`); each step
//! the receiver uses the newest sample that has arrived. The delay the loop sees then grows at
//! rate one sample per sample while a late sample holds the queue and drops at once when it
//! arrives — the pattern that took the κ₅ design for 20 ms, stable under every fixed delay, to
//! divergence over a jittery link (`site-common`'s playout module, issue 6) and over a host that
//! pauses the sites irregularly (issue 18: loop delay 35–80 samples around 42). Its range is
//! `[d − J, d + J]` and its rate of change up to one sample per sample: the worst a FIFO link
//! can do for that range.
//!
//! **The verdict.** For each amplitude of a grid and each of a few seeds, the loop must not
//! diverge nor reach the actuators' force limit, and its position tracking RMS (x_m − n_p·x_s) must stay within
//! [`TRACKING_RATIO_LIMIT`] times the fixed-delay run's; the tolerated jitter is the largest
//! amplitude of the grid up to which every seed passed. This is a sweep, not a proof: a seed
//! that did not happen to produce the worst sequence of the range passes where another would
//! not, so the result is an estimate from above of the bound a small-gain argument would give
//! (Kao & Lincoln, "Simple stability criteria for systems with time-varying delays",
//! Automatica 40(8), 2004, treat the delay variation as an uncertainty with a gain bound; that
//! bound is conservative, this sweep optimistic).

use crate::control::Controller;
use crate::error::{Result, SynthError};

use super::pattern::TickPattern;
use super::run::{simulate, simulate_observed, SimSetup};
use super::scenario::Scenario;

/// A run whose tracking RMS exceeds the fixed-delay run's by more than this factor has
/// degraded: the bound issue 18 sets for a loop under an irregular host.
pub const TRACKING_RATIO_LIMIT: f64 = 1.5;

/// Amplitudes tried, ms (each way).
pub const JITTER_GRID_MS: [f64; 9] = [1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0];

/// Seeds per amplitude.
pub const SEEDS: u64 = 3;

/// One amplitude of the sweep.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct JitterPoint {
    /// The amplitude J, ms each way.
    pub jitter_ms: f64,
    /// The largest tracking RMS over the seeds, as a multiple of the fixed-delay run's.
    pub worst_tracking_ratio: f64,
    /// Seeds whose run diverged or reached the actuator force limit.
    pub diverged_seeds: u64,
}

/// The sweep's result.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct JitterTolerance {
    /// The fixed one-way delay the jitter is centred on, samples.
    pub delay_samples: usize,
    /// Tracking RMS of the fixed-delay run, m.
    pub fixed_tracking_rms_m: f64,
    /// The amplitudes tried, up to the first that failed (inclusive).
    pub points: Vec<JitterPoint>,
    /// The largest amplitude every seed passed at, and every smaller one, ms (0 when the first
    /// already failed).
    pub tolerated_jitter_ms: f64,
}

/// Per step, the delay (samples) of the newest sample a receiver holds behind a FIFO link of
/// delay `delay` ± `jitter` samples, never below zero (see the module documentation); before
/// the first arrival it is reported as `delay + jitter`.
pub fn fifo_delays(steps: usize, delay: usize, jitter: usize, seed: u64) -> Vec<usize> {
    let mut rng = SplitMix64(seed);
    let mut arrival = Vec::with_capacity(steps);
    let mut last = 0usize;
    for j in 0..steps {
        let extra = rng.below(2 * jitter as u64 + 1) as usize;
        // j + delay − jitter + extra, never before it was sent (a delay below zero is zero),
        // never before its predecessor.
        let t = (j + delay + extra).saturating_sub(jitter).max(j).max(last);
        arrival.push(t);
        last = t;
    }
    let mut out = Vec::with_capacity(steps);
    let mut newest: Option<usize> = None;
    let mut next = 0;
    for k in 0..steps {
        while next < steps && arrival[next] <= k {
            newest = Some(next);
            next += 1;
        }
        // Arrivals are never before their send step, so j ≤ k.
        out.push(newest.map_or(delay + jitter, |j| k.saturating_sub(j)));
    }
    out
}

/// The [`TickPattern`] of a loop whose both directions are FIFO links of `delay` ± `jitter`
/// samples (independent draws: seeds `seed` and `seed + 1_000_003`), every deadline met.
pub fn jitter_pattern(steps: usize, delay: usize, jitter: usize, seed: u64) -> TickPattern {
    TickPattern {
        ran: vec![true; steps],
        cmd_delay_samples: fifo_delays(steps, delay, jitter, seed),
        meas_delay_samples: fifo_delays(steps, delay, jitter, seed.wrapping_add(1_000_003)),
        catch_up: false,
    }
}

/// Sweeps [`JITTER_GRID_MS`] around the fixed one-way delay of `setup` (its
/// `delay_cmd_samples`, the same each way), [`SEEDS`] seeds each, until an amplitude fails.
pub fn jitter_tolerance(
    setup: &SimSetup,
    scenario: &Scenario,
    controller: &mut dyn Controller,
    n_p: f64,
) -> Result<JitterTolerance> {
    let delay = setup.delay_cmd_samples;
    let fixed = SimSetup {
        delay_meas_samples: delay,
        ..setup.clone()
    };
    let reference = simulate(&fixed, scenario, controller)?;
    if !healthy(&reference, scenario) {
        return Err(SynthError::InvalidArgument(format!(
            "the loop diverges or saturates its actuators under the fixed delay of {delay} \
             samples: no jitter to tolerate"
        )));
    }
    let fixed_rms = reference.position_tracking_rms_m(n_p);
    let steps = (scenario.duration_s / setup.ts_s).round() as usize;
    let mut points = Vec::new();
    let mut tolerated_jitter_ms = 0.0;
    for jitter_ms in JITTER_GRID_MS {
        let jitter = (jitter_ms * 1e-3 / setup.ts_s).round() as usize;
        let mut point = JitterPoint {
            jitter_ms,
            worst_tracking_ratio: 0.0,
            diverged_seeds: 0,
        };
        for seed in 1..=SEEDS {
            let pattern = jitter_pattern(steps, delay, jitter, seed);
            let tr = simulate_observed(setup, scenario, controller, &pattern)?;
            let ratio = tr.position_tracking_rms_m(n_p) / fixed_rms;
            point.diverged_seeds += u64::from(!healthy(&tr, scenario));
            point.worst_tracking_ratio = point.worst_tracking_ratio.max(ratio);
        }
        let passed =
            point.diverged_seeds == 0 && point.worst_tracking_ratio <= TRACKING_RATIO_LIMIT;
        points.push(point);
        if !passed {
            break;
        }
        tolerated_jitter_ms = jitter_ms;
    }
    Ok(JitterTolerance {
        delay_samples: delay,
        fixed_tracking_rms_m: fixed_rms,
        points,
        tolerated_jitter_ms,
    })
}

/// Neither diverged nor at the scenario's actuator force limit anywhere: a loop that
/// oscillates at the limit is unstable without leaving the simulator's divergence bound (and
/// the sites' divergence detector counts saturation as a sign of it, `master-site`'s
/// `divergence` module).
fn healthy(tr: &super::Trace, scenario: &Scenario) -> bool {
    let saturated = |f: &f64| scenario.force_limit_n.is_some_and(|l| f.abs() >= l);
    tr.diverged_at_s.is_none()
        && !tr.f_ma_n.iter().any(saturated)
        && !tr.f_sa_cmd_n.iter().any(saturated)
}

/// SplitMix64 (Steele, Lea & Flood, "Fast splittable pseudorandom number generators",
/// OOPSLA 2014): the sweep's draws are reproducible from the seed alone.
pub(crate) struct SplitMix64(pub(crate) u64);

impl SplitMix64 {
    pub(crate) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform on `0..n` (`n` ≥ 1; the modulo bias is below 2⁻⁵⁰ for the n used here).
    pub(crate) fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_jitter_is_the_fixed_delay_after_the_first_arrival() {
        let d = fifo_delays(50, 7, 0, 1);
        assert!(d.iter().all(|x| *x == 7), "{d:?}");
    }

    #[test]
    fn fifo_delays_stay_in_range_and_grow_at_most_one_per_step() {
        let (delay, jitter) = (20, 5);
        let d = fifo_delays(5000, delay, jitter, 42);
        // In steady state the newest arrived sample is at least delay − jitter old and, since
        // each later one is at most delay + jitter late, at most delay + jitter old.
        for x in &d[100..] {
            assert!((delay - jitter..=delay + jitter).contains(x), "{x}");
        }
        for w in d.windows(2) {
            assert!(
                w[1] <= w[0] + 1,
                "a FIFO's delay grows by one per step at most"
            );
        }
        let distinct: std::collections::BTreeSet<_> = d[100..].iter().collect();
        assert!(distinct.len() > 5, "the delay varies: {distinct:?}");
        assert_eq!(d, fifo_delays(5000, delay, jitter, 42), "reproducible");
        assert_ne!(d, fifo_delays(5000, delay, jitter, 43));
    }
}
