//! Delay jitter: the distribution a packet's (or TCP chunk's) extra delay is drawn from.
//!
//! - `uniform` (default): the delay is `delay + U(−J, +J)`, J = `jitter_ms`, as netem's plain
//!   `delay D J` without correlation.
//! - `normal`: the delay is `delay + N(0, σ²)`, σ = `jitter_ms` (Box–Muller from two uniforms).
//!
//! Either way the total is clipped at 0: a packet is never released before it arrived. With
//! `reorder = false` (and always on TCP) the release instant is further raised to its
//! predecessor's, so order-preserving jitter shifts the delay distribution up (see
//! [`super::impairment`]).

use std::time::Duration;

use rand::Rng;

/// Shape of the jitter distribution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum JitterDist {
    /// Uniform on [−J, +J].
    #[default]
    Uniform,
    /// Normal with standard deviation J.
    Normal,
}

impl JitterDist {
    /// Parses `uniform` or `normal`.
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "uniform" => Some(Self::Uniform),
            "normal" => Some(Self::Normal),
            _ => None,
        }
    }
}

/// Draws one delay: `delay_ms` plus a jitter sample of scale `jitter_ms`, clipped at 0.
///
/// Both inputs are validated finite and non-negative by the config.
pub fn sample_delay<R: Rng>(
    delay_ms: f64,
    jitter_ms: f64,
    dist: JitterDist,
    rng: &mut R,
) -> Duration {
    let extra_ms = if jitter_ms > 0.0 {
        match dist {
            JitterDist::Uniform => rng.gen_range(-jitter_ms..=jitter_ms),
            JitterDist::Normal => jitter_ms * standard_normal(rng),
        }
    } else {
        0.0
    };
    let total_ms = delay_ms + extra_ms;
    if total_ms.is_finite() && total_ms > 0.0 {
        Duration::from_secs_f64(total_ms / 1e3)
    } else {
        Duration::ZERO
    }
}

/// One N(0, 1) sample by the Box–Muller transform.
fn standard_normal<R: Rng>(rng: &mut R) -> f64 {
    // 1 − U lies in (0, 1], so the logarithm is finite.
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
