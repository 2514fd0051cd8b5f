//! Dense kernels on random well-posed problems (fixed seeds): CARE (Laub), Hammarling's
//! Lyapunov factor and square-root balanced truncation at n = 12 and n = 40, plus the real Schur
//! form of the n = 12 Hamiltonian alone, to show where the CARE time goes.

// A benchmark set-up that fails should stop the run.
#![allow(clippy::unwrap_used)]

mod common;

use common::{care_problem, hamiltonian, random_matrix};
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::DMatrix;
use rand::rngs::StdRng;
use rand::SeedableRng;
use teleop_synth::linalg::care::care;
use teleop_synth::linalg::eig::{eigenvalues, real_schur};
use teleop_synth::linalg::hammarling::lyap_chol;
use teleop_synth::linalg::schur_reorder::stable_first;
use teleop_synth::reduce::balred::balanced_truncation;
use teleop_synth::Ss;

/// A random stable A (rightmost eigenvalue at −0.2).
fn random_stable(rng: &mut StdRng, n: usize) -> DMatrix<f64> {
    let a = random_matrix(rng, n, n) * 2.0;
    let shift = eigenvalues(&a)
        .unwrap()
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max);
    a - DMatrix::identity(n, n) * (shift + 0.2)
}

fn stable_system(n: usize, m: usize, p: usize, seed: u64) -> Ss {
    let mut rng = StdRng::seed_from_u64(seed);
    let a = random_stable(&mut rng, n);
    let b = random_matrix(&mut rng, n, m);
    let c = random_matrix(&mut rng, p, n);
    Ss::new(a, b, c, DMatrix::zeros(p, m)).unwrap()
}

fn benches(c: &mut Criterion) {
    for (n, m) in [(12, 3), (40, 5)] {
        let prob = care_problem(n, m, 42);
        let [a, b, q, r] = &prob;
        c.bench_function(&format!("care/n{n}"), |bench| {
            bench.iter(|| care(black_box(a), black_box(b), black_box(q), black_box(r)))
        });
        let h = hamiltonian(&prob);
        c.bench_function(&format!("real_schur_hamiltonian/n{n}"), |bench| {
            bench.iter(|| real_schur(black_box(&h)))
        });
        c.bench_function(&format!("stable_first_hamiltonian/n{n}"), |bench| {
            bench.iter(|| stable_first(black_box(&h)))
        });
        let sys = stable_system(n, m, m, 7);
        c.bench_function(&format!("lyap_chol/n{n}"), |bench| {
            bench.iter(|| lyap_chol(black_box(sys.a()), black_box(sys.b())))
        });
        c.bench_function(&format!("balanced_truncation/n{n}"), |bench| {
            bench.iter(|| balanced_truncation(black_box(&sys), n / 2))
        });
    }
}

criterion_group!(riccati, benches);
criterion_main!(riccati);
