//! The cost of the one SVD boundary (`linalg::svd`, issue 15 §5) over a bare nalgebra SVD, at the
//! crate's sizes: a 3×4 complex frequency response (σ̄ without vectors, the H∞ norm's inner loop
//! when neither side has one or two channels), D12 of 4×2 with vectors (hinfsyn's
//! normalization), and a 12×12 gramian product with vectors (balanced truncation). The boundary
//! adds a finiteness scan, then `Σσ² = ‖A‖_F²` without vectors or the product `UΣVᴴ` with them.
//! Run: `cargo bench -p teleop-synth --bench svd`.

// A benchmark set-up that fails should stop the run.
#![allow(clippy::unwrap_used)]

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::{DMatrix, SVD};
use num_complex::Complex64;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use teleop_synth::linalg::svd::{singular_values, svd};

/// Entries uniform in [−1, 1) (as `common::random_matrix`, whose other helpers this bench
/// does not use).
fn random_matrix(rng: &mut StdRng, r: usize, c: usize) -> DMatrix<f64> {
    DMatrix::from_fn(r, c, |_, _| rng.gen_range(-1.0..1.0))
}

fn svd_benches(c: &mut Criterion) {
    let mut rng = StdRng::seed_from_u64(15);
    let (re, im) = (random_matrix(&mut rng, 3, 4), random_matrix(&mut rng, 3, 4));
    let g = DMatrix::from_fn(3, 4, |i, j| Complex64::new(re[(i, j)], im[(i, j)]));
    c.bench_function("3x4 complex values: bare nalgebra", |b| {
        b.iter(|| {
            SVD::try_new(
                black_box(&g).clone(),
                false,
                false,
                5.0 * f64::EPSILON,
                1000,
            )
        })
    });
    c.bench_function("3x4 complex values: linalg::svd", |b| {
        b.iter(|| singular_values(black_box(&g), "G").unwrap())
    });
    for (m, n) in [(4, 2), (12, 12)] {
        let a = random_matrix(&mut rng, m, n);
        c.bench_function(&format!("{m}x{n} real with vectors: bare nalgebra"), |b| {
            b.iter(|| SVD::try_new(black_box(&a).clone(), true, true, 5.0 * f64::EPSILON, 1000))
        });
        c.bench_function(&format!("{m}x{n} real with vectors: linalg::svd"), |b| {
            b.iter(|| svd(black_box(&a), "A").unwrap())
        });
    }
}

criterion_group!(benches, svd_benches);
criterion_main!(benches);
