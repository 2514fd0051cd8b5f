//! H∞ norm (Bruinsma–Steinbuch) and the Hessenberg frequency sweep on random stable systems
//! with a fixed seed: n = 12 (2 inputs, 3 outputs) and n = 40 (4 inputs, 3 outputs), of two
//! kinds: `shifted` (a random matrix shifted to Re λ ≤ −0.1, whose σ̄ often peaks at ω = 0)
//! and `modal` (lightly to moderately damped modes, ζ ∈ [0.02, 0.5], ω ∈ [0.1, 10] rad/s,
//! in a random orthogonal basis: resonant peaks, as in closed loops).
//!
//! Run: `cargo bench -p teleop-synth --bench hinfnorm`.

// A benchmark: a malformed fixed-seed system is a programming error worth a panic.
#![allow(clippy::panic)]

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::DMatrix;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use teleop_synth::linalg::eig::eigenvalues;
use teleop_synth::norms::freqresp::{logspace, sigma_grid};
use teleop_synth::norms::hinf::{hinf_norm, DEFAULT_REL_TOL};
use teleop_synth::Ss;

/// Entries uniform in [−1, 1], A shifted so that its rightmost pole is at Re = −0.1.
fn random_stable(seed: u64, n: usize, m: usize, p: usize) -> Ss {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut r =
        |rows: usize, cols: usize| DMatrix::from_fn(rows, cols, |_, _| rng.gen_range(-1.0..1.0));
    let a0 = r(n, n);
    let (b, c, d) = (r(n, m), r(p, n), r(p, m) * 0.1);
    let alpha = eigenvalues(&a0)
        .map(|l| l.iter().map(|v| v.re).fold(f64::NEG_INFINITY, f64::max))
        .unwrap_or(0.0);
    let a = a0 - DMatrix::identity(n, n) * (alpha + 0.1);
    match Ss::new(a, b, c, d) {
        Ok(sys) => sys,
        Err(e) => panic!("bench system: {e}"),
    }
}

/// Damped modes (and one real pole for odd n) in a random orthogonal basis.
fn random_modal(seed: u64, n: usize, m: usize, p: usize) -> Ss {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut modal = DMatrix::zeros(n, n);
    for k in (0..n - 1).step_by(2) {
        let w: f64 = 10f64.powf(rng.gen_range(-1.0..1.0));
        let zeta: f64 = rng.gen_range(0.02..0.5);
        let (re, im) = (-zeta * w, w * (1.0 - zeta * zeta).sqrt());
        modal[(k, k)] = re;
        modal[(k + 1, k + 1)] = re;
        modal[(k, k + 1)] = im;
        modal[(k + 1, k)] = -im;
    }
    if n % 2 == 1 {
        modal[(n - 1, n - 1)] = -rng.gen_range(0.1..10.0);
    }
    let mut r =
        |rows: usize, cols: usize| DMatrix::from_fn(rows, cols, |_, _| rng.gen_range(-1.0..1.0));
    let q = r(n, n).qr().q();
    let (b, c, d) = (r(n, m), r(p, n), r(p, m) * 0.1);
    match Ss::new(&q * modal * q.transpose(), b, c, d) {
        Ok(sys) => sys,
        Err(e) => panic!("bench system: {e}"),
    }
}

fn bench_hinf(c: &mut Criterion) {
    for (n, m, p) in [(12, 2, 3), (40, 4, 3)] {
        for (kind, sys) in [
            ("shifted", random_stable(2024, n, m, p)),
            ("modal", random_modal(2024, n, m, p)),
        ] {
            c.bench_function(&format!("hinf_norm {kind} n={n} m={m} p={p}"), |bench| {
                bench.iter(|| hinf_norm(black_box(&sys), DEFAULT_REL_TOL))
            });
        }
        let sys = random_modal(2024, n, m, p);
        let w = logspace(-2.0, 2.0, 200);
        c.bench_function(&format!("sigma_grid 200 pts n={n} m={m} p={p}"), |bench| {
            bench.iter(|| sigma_grid(black_box(&sys), &w))
        });
    }
}

criterion_group!(benches, bench_hinf);
criterion_main!(benches);
