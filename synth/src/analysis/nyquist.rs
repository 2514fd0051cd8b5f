//! Stability of the continuous loop with the EXACT delay `e^{−sT}`, by the generalized Nyquist
//! criterion.
//!
//! The delay is infinite-dimensional, so no finite state-space loop has it; but on the imaginary
//! axis it is just a unit-modulus factor. With the loop broken at the controller input,
//! `L(s) = Δ_y(s) G22(s) Δ_u(s) K(s)` (`Δ` the diagonal delay factors of
//! [`super::teleop_loop::ExactLoop`]), the closed-loop characteristic function is
//! `det(sI − A_G) det(sI − A_K) det(I − L(s))` up to a constant (Skogestad & Postlethwaite,
//! *Multivariable Feedback Control*, 2nd ed., 2005, §4.9, the generalized Nyquist theorem and
//! the determinant identity behind it; for loops with delays, which lie in the algebra of distributed systems for which the
//! argument principle still counts closed right-half-plane zeros: Desoer & Wang, "On the
//! generalized Nyquist stability criterion", IEEE Trans. Automatic Control 25(2), 1980,
//! 187–196). Hence, with `P` the open-loop poles in the open right half-plane (eigenvalues of
//! `A_G` and `A_K`) and `N` the anticlockwise encirclements of the origin by `det(I − L(jω))`
//! as ω runs over ℝ, the loop has `Z = P − N` closed-loop poles in the closed right half-plane,
//! and is stable iff `Z = 0` and the curve misses the origin.
//!
//! Method and its limits:
//!
//! * `G22` and `K` are real and rational, so `det(I − L(−jω))` is the conjugate of
//!   `det(I − L(jω))` and only ω ≥ 0 is walked: `N = Δφ/π` with `Δφ` the unwrapped phase change
//!   from ω = 0 to ∞.
//! * A delay-independent bound fixes where to stop: `|λᵢ(L(jω))| ≤ σ̄(G22(jω)) σ̄(K(jω)) = g(ω)`
//!   because the `Δ` are unitary. Where `g < 1/2` every factor `1 − λᵢ` lies in the disc of
//!   radius 1/2 about 1, so `det(I − L)` cannot encircle the origin there and its phase is the sum
//!   of principal arguments (|·| < π/6 each; at most 4 measurements, so the sum stays within
//!   ±2π/3). The walk stops at `ω_stop`, the grid frequency beyond which `g < 1/2` on the grid,
//!   and the tail to ∞ contributes `−Arg det(I − L(jω_stop))` (L(∞) = 0 is required: a loop
//!   with direct feedthrough, for which `g` does not roll off, is rejected — with a delay it
//!   would be of neutral type).
//! * `g` is sampled on a log grid (60 points per decade, three decades beyond the fastest
//!   open-loop pole, and at every open-loop pole's natural and damped frequency, so resonances are
//!   hit). Where `g ≥ 1/4` the walk also steps at most π/8 of delay phase per step
//!   (Δω·(T_ms + T_sm) ≤ π/8), and any step whose phase change exceeds π/4 is bisected.
//!   This is a sampled criterion: a winding narrower than the grid could in principle be missed,
//!   which is why the tests cross-check it against eigenvalues of high-order Padé loops.
//! * Open-loop poles on the imaginary axis (an undamped device, an integrating controller) need an
//!   indented contour, which is not implemented: they are rejected with an error.
//! * A closed-loop pole on (or within rounding of) the axis shows as `min |det(I − L)|` ≈ 0 and is
//!   reported unstable.

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::Serialize;

use super::teleop_loop::{phase_factors, Delays, OpenLoop};
use crate::error::{Result, SynthError};
use crate::linalg::eig::eigenvalues;
use crate::norms::freqresp::{largest_singular_value, ResponseEvaluator};
use crate::Ss;

/// Points per decade of the delay-independent base grid.
const POINTS_PER_DECADE: f64 = 60.0;
/// The base grid extends this factor beyond the fastest open-loop pole.
const BEYOND_FASTEST_POLE: f64 = 1e3;
/// Where `g(ω) ≥` this, the walk limits the delay phase per step.
const DELAY_STEP_GAIN: f64 = 0.25;
/// Largest delay phase per step (rad) where the loop gain is not small.
const MAX_DELAY_PHASE_STEP: f64 = std::f64::consts::PI / 8.0;
/// Steps whose phase change exceeds this are bisected.
const MAX_PHASE_STEP: f64 = std::f64::consts::PI / 4.0;
/// Recursion depth of the bisection of one step.
const MAX_BISECTIONS: usize = 40;
/// `|det(I − L)|` below this counts as passing through the origin (a pole on the axis).
const MARGINAL_RETURN_DIFFERENCE: f64 = 1e-10;
/// Open-loop poles with `|Re λ| ≤` this times `max(1, |λ|)` count as on the imaginary axis.
const AXIS_POLE_TOL: f64 = 1e-10;

/// One frequency of the base grid with its delay-free responses.
#[derive(Clone, Debug)]
struct BasePoint {
    w: f64,
    g22: DMatrix<Complex64>,
    k: DMatrix<Complex64>,
    gain_bound: f64,
}

/// The verdict of the Nyquist test for one pair of delays.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NyquistVerdict {
    /// Closed loop asymptotically stable.
    pub stable: bool,
    /// Open-loop poles in the open right half-plane (P).
    pub open_loop_unstable_poles: usize,
    /// Anticlockwise encirclements of the origin by `det(I − L(jω))`, ω ∈ ℝ (N).
    pub encirclements: i64,
    /// Closed-loop poles in the closed right half-plane, `Z = P − N`.
    pub closed_loop_unstable_poles: i64,
    /// Smallest `|det(I − L(jω))|` met on the walk.
    pub min_return_difference: f64,
    /// Frequency beyond which the loop gain bound is below 1/2 (rad/s).
    pub w_stop_rad_s: f64,
    /// Frequencies evaluated.
    pub evaluations: usize,
}

/// The loop `L = Δ_y G22 Δ_u K` prepared for repeated Nyquist tests at different delays.
#[derive(Clone, Debug)]
pub struct NyquistLoop {
    g22: ResponseEvaluator,
    k: ResponseEvaluator,
    remote_u: Vec<bool>,
    remote_y: Vec<bool>,
    open_loop_unstable: usize,
    base: Vec<BasePoint>,
    /// Index into `base` of `ω_stop`.
    stop: usize,
}

/// Open-loop poles: the count in the open right half-plane, and all of them.
fn open_loop_poles(g22: &Ss, k: &Ss) -> Result<(usize, Vec<Complex64>)> {
    let mut poles = eigenvalues(g22.a())?;
    poles.extend(eigenvalues(k.a())?);
    if let Some(p) = poles
        .iter()
        .find(|p| p.re.abs() <= AXIS_POLE_TOL * p.norm().max(1.0))
    {
        return Err(SynthError::Assumption(format!(
            "Nyquist test: the open loop has a pole on the imaginary axis ({:.6}{:+.6}i); an \
             indented contour is not implemented (an undamped device or an integrating controller)",
            p.re, p.im
        )));
    }
    let unstable = poles.iter().filter(|p| p.re > 0.0).count();
    Ok((unstable, poles))
}

/// The base grid: 0, a log grid around the poles, and the poles' frequencies.
fn base_frequencies(poles: &[Complex64]) -> Vec<f64> {
    let mags: Vec<f64> = poles
        .iter()
        .map(|p| p.norm())
        .filter(|m| *m > 0.0)
        .collect();
    let fastest = mags.iter().copied().fold(1.0, f64::max);
    let slowest = mags.iter().copied().fold(1.0, f64::min);
    let (lo, hi) = (
        (slowest * 1e-3).max(1e-9).log10(),
        (fastest * BEYOND_FASTEST_POLE).log10(),
    );
    let n = ((hi - lo) * POINTS_PER_DECADE).ceil() as usize + 1;
    let mut w: Vec<f64> = crate::norms::freqresp::logspace(lo, hi, n);
    w.push(0.0);
    for p in poles.iter().filter(|p| p.im.abs() > 0.0) {
        w.push(p.norm());
        w.push(p.im.abs());
    }
    w.sort_by(f64::total_cmp);
    w.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs());
    w
}

/// Principal argument of `b/a`.
fn phase_step(a: Complex64, b: Complex64) -> f64 {
    (b / a).arg()
}

impl NyquistLoop {
    /// Prepare the loop of open loop `ol` with continuous controller `k`.
    pub fn new(ol: &OpenLoop, k: &Ss) -> Result<Self> {
        ol.check_controller(k)?;
        let g22_sys = ol.loop_part()?;
        let (open_loop_unstable, poles) = open_loop_poles(&g22_sys, k)?;
        let mut g22 = ResponseEvaluator::new(&g22_sys)?;
        let mut kev = ResponseEvaluator::new(k)?;
        let mut base = Vec::new();
        for w in base_frequencies(&poles) {
            let (gw, kw) = (g22.eval(w)?, kev.eval(w)?);
            let gain_bound = largest_singular_value(&gw)? * largest_singular_value(&kw)?;
            base.push(BasePoint {
                w,
                g22: gw,
                k: kw,
                gain_bound,
            });
        }
        let last = base.last().map_or(0.0, |b| b.gain_bound);
        if last >= 0.5 {
            return Err(SynthError::Assumption(format!(
                "Nyquist test: the loop gain bound σ̄(G22)σ̄(K) is still {last:.3} at {:.3e} \
                 rad/s; the loop has direct feedthrough (L(∞) ≠ 0), which the exact-delay test \
                 does not handle",
                base.last().map_or(0.0, |b| b.w)
            )));
        }
        let stop = base
            .iter()
            .rposition(|b| b.gain_bound >= 0.5)
            .map_or(0, |i| i + 1);
        Ok(Self {
            g22,
            k: kev,
            remote_u: ol.remote_u.clone(),
            remote_y: ol.remote_y.clone(),
            open_loop_unstable,
            base,
            stop,
        })
    }

    /// Open-loop poles in the open right half-plane.
    pub fn open_loop_unstable_poles(&self) -> usize {
        self.open_loop_unstable
    }

    /// `det(I − Δ_y G22 Δ_u K)` from responses at `w`.
    fn return_difference(
        &self,
        delays: &Delays,
        w: f64,
        g22: &DMatrix<Complex64>,
        k: &DMatrix<Complex64>,
    ) -> Complex64 {
        let du = phase_factors(&self.remote_u, delays.master_to_slave_s, w);
        let dy = phase_factors(&self.remote_y, delays.slave_to_master_s, w);
        let ny = self.remote_y.len();
        let g = DMatrix::from_fn(ny, self.remote_u.len(), |i, j| dy[i] * g22[(i, j)] * du[j]);
        (DMatrix::identity(ny, ny) - g * k).determinant()
    }

    /// `det(I − L(jw))` at a frequency off the base grid.
    fn eval(&mut self, delays: &Delays, w: f64) -> Result<Complex64> {
        let (g, k) = (self.g22.eval(w)?, self.k.eval(w)?);
        Ok(self.return_difference(delays, w, &g, &k))
    }

    /// The Nyquist verdict for `delays` (see the module documentation).
    pub fn verdict(&mut self, delays: &Delays) -> Result<NyquistVerdict> {
        delays.validate()?;
        let any_u = self.remote_u.iter().any(|&r| r);
        let any_y = self.remote_y.iter().any(|&r| r);
        let rate = f64::from(u8::from(any_u)) * delays.master_to_slave_s
            + f64::from(u8::from(any_y)) * delays.slave_to_master_s;
        let mut walk = Walk {
            min_abs: f64::INFINITY,
            evaluations: 0,
        };
        let first = &self.base[0];
        let f0 = self.return_difference(delays, first.w, &first.g22, &first.k);
        walk.see(f0);
        let mut phase = 0.0;
        let mut prev = (first.w, f0);
        for i in 1..=self.stop.min(self.base.len() - 1) {
            let (w, gain) = {
                let (b, a) = (&self.base[i], &self.base[i - 1]);
                (b.w, b.gain_bound.max(a.gain_bound))
            };
            let fb = {
                let b = &self.base[i];
                self.return_difference(delays, w, &b.g22, &b.k)
            };
            // Where the loop gain is not small, the delay may turn det(I − L) around the
            // origin: limit the delay phase per step.
            let pieces = if gain >= DELAY_STEP_GAIN && rate > 0.0 {
                (((w - prev.0) * rate) / MAX_DELAY_PHASE_STEP)
                    .ceil()
                    .max(1.0) as usize
            } else {
                1
            };
            let w0 = prev.0;
            for p in 1..=pieces {
                let (wp, fp) = if p == pieces {
                    (w, fb)
                } else {
                    let wp = w0 + (w - w0) * p as f64 / pieces as f64;
                    walk.evaluations += 1;
                    (wp, self.eval(delays, wp)?)
                };
                phase += self.step(delays, &mut walk, prev, (wp, fp), 0)?;
                prev = (wp, fp);
            }
        }
        // Tail: beyond ω_stop the phase moves without wrapping from Arg f(ω_stop) to
        // Arg f(j∞) = 0 (L(∞) = 0). So `phase` is φ(∞) − φ(0), and by conjugate symmetry the
        // whole axis turns twice that: N = 2·phase/(2π).
        phase -= prev.1.arg();
        let n = phase / std::f64::consts::PI;
        let encirclements = n.round();
        if (n - encirclements).abs() > 0.05 {
            return Err(SynthError::Assumption(format!(
                "Nyquist test: the phase change {phase:.4} rad is not a multiple of π"
            )));
        }
        let encirclements = encirclements as i64;
        let z = self.open_loop_unstable as i64 - encirclements;
        if z < 0 {
            return Err(SynthError::Assumption(format!(
                "Nyquist test: {encirclements} anticlockwise encirclements exceed the {} \
                 open-loop unstable poles (the frequency walk missed part of the curve)",
                self.open_loop_unstable
            )));
        }
        let marginal = walk.min_abs < MARGINAL_RETURN_DIFFERENCE;
        Ok(NyquistVerdict {
            stable: z == 0 && !marginal,
            open_loop_unstable_poles: self.open_loop_unstable,
            encirclements,
            closed_loop_unstable_poles: z,
            min_return_difference: walk.min_abs,
            w_stop_rad_s: self.base[self.stop.min(self.base.len() - 1)].w,
            evaluations: walk.evaluations + self.base.len(),
        })
    }

    /// Phase change from `a` to `b`, bisecting while a step exceeds [`MAX_PHASE_STEP`].
    fn step(
        &mut self,
        delays: &Delays,
        walk: &mut Walk,
        a: (f64, Complex64),
        b: (f64, Complex64),
        depth: usize,
    ) -> Result<f64> {
        walk.see(b.1);
        let d = phase_step(a.1, b.1);
        if d.abs() <= MAX_PHASE_STEP || walk.min_abs < MARGINAL_RETURN_DIFFERENCE {
            return Ok(d);
        }
        if depth >= MAX_BISECTIONS || (b.0 - a.0) <= 1e-13 * b.0.abs() {
            return Err(SynthError::NoConvergence {
                algorithm: "Nyquist frequency walk (phase step bisection)",
                iterations: depth,
                context: format!("phase step between {:e} and {:e} rad/s", a.0, b.0),
            });
        }
        let wm = 0.5 * (a.0 + b.0);
        let fm = self.eval(delays, wm)?;
        walk.evaluations += 1;
        let left = self.step(delays, walk, a, (wm, fm), depth + 1)?;
        let right = self.step(delays, walk, (wm, fm), b, depth + 1)?;
        Ok(left + right)
    }
}

/// Book-keeping of one walk.
struct Walk {
    min_abs: f64,
    evaluations: usize,
}

impl Walk {
    fn see(&mut self, f: Complex64) {
        self.min_abs = self.min_abs.min(f.norm());
    }
}
