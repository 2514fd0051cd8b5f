//! The loop through the network, and delay-independent stability.
//!
//! The master and slave sites do not touch: in open loop the master's measurements depend only
//! on the master's command and the slave's only on `f_sa`. Ordering `y = [y_l; y_r]` (local,
//! remote) and `u = [u_l; f_sa]`, the delayed loop is `G22 = diag(G_m, z G_s)` with
//! `z = e^{−s(T_ms + T_sm)}` the round trip, and a Schur complement gives
//!
//! ```text
//!   det(I − G22 K) = det(I − G_m K_ll) · (1 − z ℓ(s)),
//!   ℓ = (K_rr + K_rl (I − G_m K_ll)⁻¹ G_m K_lr) G_s        (a scalar: one remote command)
//! ```
//!
//! `ℓ` is the loop the slave's command closes through the link. The first factor does not
//! depend on the delay; the second can vanish on the imaginary axis only where `|ℓ(jω)| = 1`.
//! So if the undelayed loop is stable and `|ℓ(jω)| < 1` at every frequency, the loop is stable
//! for EVERY delay in each direction (delay-independent stability: a small-gain argument on
//! the unit-modulus round trip, cf. Chen, Gu & Nett, "A new method for computing delay margins
//! for stability of linear delay systems", Systems & Control Letters 26, 1995, 107–117, whose
//! frequency-sweeping test this is for a scalar delayed channel). `|ℓ| ≥ 1` somewhere makes a
//! finite delay margin possible (not certain); the Nyquist sweep then decides.
//!
//! Evaluated on a frequency grid, so a peak between grid points could be missed; the grid is
//! dense (60 points per decade) and includes the open-loop pole frequencies.

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::Serialize;

use super::teleop_loop::OpenLoop;
use crate::error::{Result, SynthError};
use crate::linalg::eig::eigenvalues;
use crate::norms::freqresp::{logspace, ResponseEvaluator};
use crate::Ss;

/// The peak of the round-trip loop gain `|ℓ(jω)|`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RoundTrip {
    /// `max |ℓ(jω)|` on the grid.
    pub peak_gain: f64,
    /// Where it is reached (rad/s).
    pub peak_w_rad_s: f64,
    /// `peak_gain < 1`: with a stable undelayed loop, stable for every delay.
    pub below_one: bool,
}

/// `max |ℓ(jω)|` for open loop `ol` closed by `k` (see the module documentation).
pub fn round_trip_gain(ol: &OpenLoop, k: &Ss) -> Result<RoundTrip> {
    ol.check_controller(k)?;
    let remote_u: Vec<usize> = (0..ol.nu()).filter(|&i| ol.remote_u[i]).collect();
    if remote_u.len() != 1 {
        return Err(SynthError::Assumption(format!(
            "round-trip gain: expected exactly one command over the link, got {}",
            remote_u.len()
        )));
    }
    let r = remote_u[0];
    let lu: Vec<usize> = (0..ol.nu()).filter(|&i| i != r).collect();
    let ly: Vec<usize> = (0..ol.ny()).filter(|&j| !ol.remote_y[j]).collect();
    let ry: Vec<usize> = (0..ol.ny()).filter(|&j| ol.remote_y[j]).collect();
    let g22 = ol.loop_part()?;
    let mut poles = eigenvalues(g22.a())?;
    poles.extend(eigenvalues(k.a())?);
    let fastest = poles.iter().map(|p| p.norm()).fold(1.0, f64::max);
    let hi = (fastest * 1e3).log10();
    let n = ((hi + 3.0) * 60.0).ceil() as usize + 1;
    let mut grid = logspace(-3.0, hi, n);
    grid.extend(
        poles
            .iter()
            .filter(|p| p.im.abs() > 0.0)
            .map(|p| p.im.abs()),
    );
    let mut ge = ResponseEvaluator::new(&g22)?;
    let mut ke = ResponseEvaluator::new(k)?;
    let mut best = RoundTrip {
        peak_gain: 0.0,
        peak_w_rad_s: 0.0,
        below_one: true,
    };
    for w in grid {
        let (g, kk) = (ge.eval(w)?, ke.eval(w)?);
        let pick = |m: &DMatrix<Complex64>, rows: &[usize], cols: &[usize]| {
            DMatrix::from_fn(rows.len(), cols.len(), |i, j| m[(rows[i], cols[j])])
        };
        let gm = pick(&g, &ly, &lu);
        let gs = pick(&g, &ry, &[r]);
        let (kll, klr) = (pick(&kk, &lu, &ly), pick(&kk, &lu, &ry));
        let (krl, krr) = (pick(&kk, &[r], &ly), pick(&kk, &[r], &ry));
        let a = DMatrix::identity(ly.len(), ly.len()) - &gm * &kll;
        let rhs = &gm * &klr;
        let x = a.lu().solve(&rhs).ok_or_else(|| {
            SynthError::Singular(format!(
                "round-trip gain: the master's local loop I − G_m K_ll is singular at {w} rad/s"
            ))
        })?;
        let ell = (krr + krl * x) * gs;
        let mag = ell[(0, 0)].norm();
        if mag > best.peak_gain {
            best.peak_gain = mag;
            best.peak_w_rad_s = w;
        }
    }
    best.below_one = best.peak_gain < 1.0;
    Ok(best)
}
