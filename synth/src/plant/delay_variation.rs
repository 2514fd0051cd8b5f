//! A design margin for delay variation (issue 18, item 3): the variation of each direction's
//! delay around its nominal value as a norm-bounded uncertainty of the generalized plant, with a
//! weight derived here.
//!
//! **The uncertainty.** A receiver sampled every `Ts` uses at step `k` the sample sent at step
//! `k − τ_k`, where the nominal design assumes `τ_k = d`. Over a jittery link, or a host that
//! pauses the sites at different moments (issue 18: 35–80 samples around 42), `τ_k` moves
//! anywhere in `[d − J, d + J]` — holding (a FIFO queue behind a late sample, `τ` up by one per
//! step), jumping down, even out of order. Write the received signal as the nominal delay plus
//! a perturbation, `u[k − τ_k] = u[k − d] + (Δu)[k]`. Two bounds hold for *every* sequence
//! `τ_k` in the range, with no limit on its rate (so they cover jumps, which the continuous-time
//! bounds of Kao & Lincoln, Automatica 40(8), 2004, for `τ̇ ≤ d < 1` do not), with `u = 0`
//! before time zero and `‖·‖` the ℓ² norm:
//!
//! 1. `‖Δu‖ ≤ c ‖u‖`, `c = 1 + √(2J + 1)`: the sample `u[j]` is used at step `k` only when
//!    `k − τ_k = j`, i.e. for at most `2J + 1` steps `k ∈ [j + d − J, j + d + J]`, so
//!    `‖u[· − τ]‖² ≤ (2J + 1)‖u‖²`; add the nominal term's `‖u‖`.
//! 2. `‖Δu‖ ≤ √2 J ‖(1 − z⁻¹) u‖`: `(Δu)[k]` is a sum of the `|τ_k − d| ≤ J` increments
//!    `v[j] = u[j] − u[j − 1]` with `j` in the window `(k − d − J, k − d + J]`, so by
//!    Cauchy–Schwarz `|(Δu)[k]|² ≤ J Σ_window |v[j]|²`; summing over `k`, each `j` falls in the
//!    window of `2J` steps, `‖Δu‖² ≤ 2J² ‖v‖²`.
//!
//! **The weight.** With `I = (1 − z⁻¹)⁻¹` the summation and `W⁻¹ = a + b I` (so `W` is a
//! high-pass), `Δ W⁻¹ v = a Δv + b Δ(Iv)` and the bounds give `‖Δ W⁻¹‖ ≤ a c + b √2 J`. Taking
//! `a = 1/(2c)` and `b = 1/(2√2 J)` (each bound spends half the unit budget) makes
//! `‖Δ W⁻¹‖ ≤ 1`: the perturbation is `Δ = Δ₁ W` with `‖Δ₁‖ ≤ 1`. The design is continuous
//! (Padé delays), so `W` enters with `1 − z⁻¹ ≈ Ts s` (the summation a backward-Euler
//! integrator):
//!
//! ```text
//!   W(s) = 2c · s / (s + ω_c),   ω_c = c / (√2 δ),   δ = J Ts (the range in seconds)
//! ```
//!
//! — `2√2 δ s` at low frequency (the exact delay error `|e^{−jωδ} − 1| ≈ δω` of a constant
//! offset, times 2√2: the price of arbitrary time variation), `2c` above `ω_c`.
//!
//! **The guarantee and its limits.** The plant builder adds, for each delayed signal `u` of the
//! loop (the command, and the slave's position and — when it is measured — force sent back),
//! an input `ŵ` with `delayed = W_T u + s ŵ` and an output `ẑ = W u / s`, the scale `s` (a
//! D-scaling of the small-gain test; 1 for forces, [`DelayVariation::position_scale_m_per_n`]
//! for positions: any positive scale keeps the guarantee, a good one lowers its cost). They are
//! not in φ (eq. 11), so a delivered design has `‖T_ẑŵ‖∞ < 1` and, by the small-gain theorem
//! (Zhou, Doyle & Glover 1996, Thm 9.1, in its operator form for any causal `Δ₁` with
//! `‖Δ₁‖ ≤ 1`), the loop stays stable for every delay sequence in the range. Two gaps remain
//! and are not hidden: the bound is for the continuous loop with the Padé model (its error
//! against the true delay is not in the weight), and the sites run the Tustin-discretized
//! controller. `teleop-synth analyze`'s jitter sweep (`sim::jitter`) checks the discrete
//! networked loop for what the design actually buys.

use serde::{Deserialize, Serialize};

use super::weights::Weight;
use crate::error::{Result, SynthError};

fn default_period_s() -> f64 {
    1e-3
}

fn default_position_scale() -> f64 {
    DEFAULT_POSITION_SCALE_M_PER_N
}

/// Default D-scale of the position channels, m per N: 1 mm against 1 N. The scale trades the
/// variation channels' couplings into the performance outputs (`ŵ_x` acts like a position
/// noise of `scale` metres) against their own loop gain (`ẑ_x` grows as `1/scale`). Measured on
/// κ₅ for 20 ms and ±2 ms (β_opt): 0.163 at 1 m/N, 0.179 at 10 mm/N, 0.219 at 1 mm/N, no
/// feasible design at 0.1 mm/N; for ±1 ms: 0.209 at 3 mm/N, 0.219 at 1 mm/N, 0.027 at
/// 0.3 mm/N. A per-plant search of the scales (D–K iteration) would do better; not built.
pub const DEFAULT_POSITION_SCALE_M_PER_N: f64 = 1e-3;

/// The accepted position scales, m per N: below 10 µm/N the weight's `1/scale` makes the
/// interconnection numerically singular (measured: at 1 µm/N, I − D·M has reciprocal condition
/// 2·10⁻¹⁴); above 1 km/N the position channel is ignored and the scale is surely a unit slip.
pub const POSITION_SCALE_RANGE_M_PER_N: (f64, f64) = (1e-5, 1e3);

/// How far each direction's delay may move around its nominal `delay_s` (TOML
/// `[delay] variation = { range_s = 0.002 }`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DelayVariation {
    /// The delay of each direction stays within ±`range_s` of its nominal value (s), > 0.
    pub range_s: f64,
    /// The loop's sampling period, over which the bound is derived (s), > 0 (default 1 ms, the
    /// sites' period).
    #[serde(default = "default_period_s")]
    pub period_s: f64,
    /// D-scale of the position channels (m per N), > 0 (default
    /// [`DEFAULT_POSITION_SCALE_M_PER_N`]).
    #[serde(default = "default_position_scale")]
    pub position_scale_m_per_n: f64,
}

impl DelayVariation {
    /// A variation of ±`range_s` sampled every `period_s`, with the default position scale.
    pub fn new(range_s: f64, period_s: f64) -> Self {
        Self {
            range_s,
            period_s,
            position_scale_m_per_n: DEFAULT_POSITION_SCALE_M_PER_N,
        }
    }

    /// The range in whole samples, `J = ⌈range_s / period_s⌉` (at least 1).
    pub fn range_samples(&self) -> usize {
        // Validated: both positive and finite; a range below one period still moves a sample.
        let j = (self.range_s / self.period_s - 1e-9).ceil();
        (j.max(1.0)) as usize
    }

    /// The bound `c = 1 + √(2J + 1)` on `‖Δ‖` (bound 1 of the module documentation).
    pub fn gain_bound(&self) -> f64 {
        1.0 + (2.0 * self.range_samples() as f64 + 1.0).sqrt()
    }

    /// The weight `W(s) = 2c s / (s + c/(√2 δ))`, `δ = J·period_s`.
    pub fn weight(&self) -> Weight {
        let c = self.gain_bound();
        let delta_s = self.range_samples() as f64 * self.period_s;
        let corner = c / (std::f64::consts::SQRT_2 * delta_s);
        Weight::new(&[2.0 * c, 0.0], &[1.0, corner])
    }

    /// Check the values; `path` is the field's path (`plant.delay.variation`).
    pub fn validate(&self, path: &str) -> Result<()> {
        for (name, v) in [
            ("range_s", self.range_s),
            ("period_s", self.period_s),
            ("position_scale_m_per_n", self.position_scale_m_per_n),
        ] {
            if !v.is_finite() {
                return Err(SynthError::NonFinite(format!("{path}.{name} = {v}")));
            }
            if v <= 0.0 {
                return Err(SynthError::InvalidArgument(format!(
                    "{path}.{name} must be > 0, got {v}"
                )));
            }
        }
        let (lo, hi) = POSITION_SCALE_RANGE_M_PER_N;
        if !(lo..=hi).contains(&self.position_scale_m_per_n) {
            return Err(SynthError::InvalidArgument(format!(
                "{path}.position_scale_m_per_n must be in [{lo:e}, {hi:e}] m/N, got {}",
                self.position_scale_m_per_n
            )));
        }
        if self.range_s / self.period_s > MAX_RANGE_SAMPLES as f64 {
            return Err(SynthError::InvalidArgument(format!(
                "{path}.range_s = {} s is {:.0} periods of {} s; at most {MAX_RANGE_SAMPLES} \
                 (the weight's high-frequency gain grows as √(2J+1), and no design is feasible \
                 long before)",
                self.range_s,
                self.range_s / self.period_s,
                self.period_s
            )));
        }
        Ok(())
    }
}

/// The largest range accepted, in samples.
pub const MAX_RANGE_SAMPLES: usize = 10_000;

#[cfg(test)]
mod tests {
    use super::*;

    /// `(Δu)[k] = u[k − τ_k] − u[k − d]`, `u = 0` before 0.
    fn perturbation(u: &[f64], tau: &[usize], d: usize) -> Vec<f64> {
        let at = |i: isize| if i >= 0 { u[i as usize] } else { 0.0 };
        (0..u.len())
            .map(|k| at(k as isize - tau[k] as isize) - at(k as isize - d as isize))
            .collect()
    }

    fn norm(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum::<f64>().sqrt()
    }

    /// The simulator's SplitMix64, with the two draws these tests use.
    struct Rng(crate::sim::jitter::SplitMix64);
    impl Rng {
        fn unit(&mut self) -> f64 {
            (self.0.next() >> 11) as f64 / (1u64 << 53) as f64
        }
        fn below(&mut self, n: usize) -> usize {
            self.0.below(n as u64) as usize
        }
    }

    /// Delay sequences in `[d − J, d + J]`: uniform draws, a FIFO queue behind late samples
    /// (the hold-then-jump pattern), and a saw that holds for the whole range.
    fn patterns(rng: &mut Rng, n: usize, d: usize, j: usize) -> Vec<Vec<usize>> {
        let uniform = (0..n).map(|_| d - j + rng.below(2 * j + 1)).collect();
        let mut fifo = Vec::with_capacity(n);
        let mut tau = d;
        for _ in 0..n {
            tau = if rng.unit() < 0.1 || tau >= d + j {
                d - j + rng.below(j + 1)
            } else {
                tau + 1
            };
            fifo.push(tau);
        }
        let saw = (0..n).map(|k| d - j + k % (2 * j + 1)).collect();
        vec![uniform, fifo, saw]
    }

    /// Random signals: white, smooth (a random walk), and a single spike.
    fn signals(rng: &mut Rng, n: usize) -> Vec<Vec<f64>> {
        let white: Vec<f64> = (0..n).map(|_| rng.unit() - 0.5).collect();
        let walk = white
            .iter()
            .scan(0.0, |s, v| {
                *s += v;
                Some(*s)
            })
            .collect();
        let mut spike = vec![0.0; n];
        spike[n / 3] = 1.0;
        vec![white, walk, spike]
    }

    #[test]
    fn both_bounds_and_the_weighted_bound_hold_for_every_drawn_delay_sequence() {
        let mut rng = Rng(crate::sim::jitter::SplitMix64(18));
        let n = 600;
        for j in [1, 2, 5, 13] {
            let d = 3 * j;
            let v = DelayVariation::new(j as f64 * 1e-3, 1e-3);
            let (c, a, b) = (
                v.gain_bound(),
                0.5 / v.gain_bound(),
                0.5 / (std::f64::consts::SQRT_2 * j as f64),
            );
            for _ in 0..20 {
                for tau in patterns(&mut rng, n, d, j) {
                    for u in signals(&mut rng, n) {
                        let du = norm(&perturbation(&u, &tau, d));
                        assert!(du <= c * norm(&u) * (1.0 + 1e-12), "bound 1, J = {j}");
                        let incr: Vec<f64> = (0..n)
                            .map(|k| u[k] - if k > 0 { u[k - 1] } else { 0.0 })
                            .collect();
                        let b2 = std::f64::consts::SQRT_2 * j as f64 * norm(&incr);
                        assert!(du <= b2 * (1.0 + 1e-12), "bound 2, J = {j}");
                        // u = W⁻¹ v = a v + b Σ v: ‖Δu‖ ≤ ‖v‖.
                        let w_inv: Vec<f64> = u
                            .iter()
                            .scan(0.0, |s, x| {
                                *s += x;
                                Some(a * x + b * *s)
                            })
                            .collect();
                        let dw = norm(&perturbation(&w_inv, &tau, d));
                        assert!(dw <= norm(&u) * (1.0 + 1e-12), "weighted, J = {j}");
                    }
                }
            }
        }
    }

    #[test]
    fn bound_one_is_nearly_attained_by_a_spike_held_over_the_whole_range() {
        // The sample u[j0] used at every step of [j0 + d − J, j0 + d + J]: ‖Δu‖ = √(2J),
        // against c = 1 + √(2J + 1) — the bound is not vacuous.
        for j in [5usize, 20, 50] {
            let (n, d, j0) = (500, 3 * j, 10);
            let mut u = vec![0.0; n];
            u[j0] = 1.0;
            let tau: Vec<usize> = (0..n)
                .map(|k| {
                    let hold = k >= j0 + d - j && k <= j0 + d + j;
                    if hold {
                        k - j0
                    } else {
                        d
                    }
                })
                .collect();
            let du = norm(&perturbation(&u, &tau, d));
            assert!(
                (du - (2.0 * j as f64).sqrt()).abs() < 1e-12,
                "J = {j}: ‖Δu‖ = {du}"
            );
            let ratio = du / DelayVariation::new(j as f64, 1.0).gain_bound();
            assert!(ratio > 0.7 && ratio <= 1.0, "J = {j}: {ratio}");
        }
    }

    #[test]
    fn the_weight_is_the_documented_high_pass() {
        let v = DelayVariation::new(5e-3, 1e-3);
        let c = 1.0 + 11f64.sqrt();
        assert!((v.gain_bound() - c).abs() < 1e-12);
        let w = v.weight();
        let low = w.eval(num_complex::Complex64::new(0.0, 1e-3)).norm();
        let high = w.eval(num_complex::Complex64::new(0.0, 1e9)).norm();
        assert!((low / 1e-3 - 2.0 * std::f64::consts::SQRT_2 * 5e-3).abs() < 1e-6);
        assert!((high - 2.0 * c).abs() < 1e-6);
        w.check("w").unwrap();
    }

    #[test]
    fn range_samples_rounds_up_and_bad_values_name_the_field() {
        assert_eq!(DelayVariation::new(2e-3, 1e-3).range_samples(), 2);
        assert_eq!(DelayVariation::new(2.5e-3, 1e-3).range_samples(), 3);
        assert_eq!(DelayVariation::new(1e-5, 1e-3).range_samples(), 1);
        let e = DelayVariation::new(-1.0, 1e-3).validate("plant.delay.variation");
        assert!(e
            .unwrap_err()
            .to_string()
            .contains("plant.delay.variation.range_s"));
        let e = DelayVariation::new(f64::NAN, 1e-3).validate("p");
        assert!(e.unwrap_err().to_string().contains("p.range_s"));
        let e = DelayVariation::new(100.0, 1e-3).validate("p");
        assert!(e.unwrap_err().to_string().contains("at most"));
    }
}
