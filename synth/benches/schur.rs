//! The real Schur form: nalgebra's `Schur::try_new` (the old `real_schur`) against the port of
//! LAPACK `dgehd2`/`dorghr` + `dlahqr` in `linalg::hqr` (the new one), at n = 24 and n = 80 on
//! random matrices and on Hamiltonians of random CAREs (fixed seeds); then the CARE (Laub's
//! Schur method, balanced Hamiltonian of order 2n) at n = 12 and n = 40 with the new form.

// A benchmark set-up that fails should stop the run.
#![allow(clippy::unwrap_used)]

mod common;

use common::{care_problem, hamiltonian, random_matrix};
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::{DMatrix, Schur};
use rand::rngs::StdRng;
use rand::SeedableRng;
use teleop_synth::linalg::care::care;
use teleop_synth::linalg::eig::real_schur;

/// The old `real_schur`: nalgebra with the cap it used (60 sweeps per eigenvalue).
fn nalgebra_schur(a: &DMatrix<f64>) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let cap = 60 * a.nrows().max(10);
    Schur::try_new(a.clone(), f64::EPSILON, cap).map(Schur::unpack)
}

fn schur_benches(c: &mut Criterion) {
    for n in [24, 80] {
        let mut rng = StdRng::seed_from_u64(n as u64);
        let random = random_matrix(&mut rng, n, n);
        let ham = hamiltonian(&care_problem(n / 2, 3.min(n / 2), 42));
        for (kind, a) in [("random", &random), ("hamiltonian", &ham)] {
            let mut group = c.benchmark_group(format!("real_schur_{kind}/n{n}"));
            group.bench_function("nalgebra", |bench| {
                bench.iter(|| nalgebra_schur(black_box(a)))
            });
            group.bench_function("hqr", |bench| bench.iter(|| real_schur(black_box(a))));
            group.finish();
        }
    }
}

fn care_benches(c: &mut Criterion) {
    for (n, m) in [(12, 3), (40, 5)] {
        let [a, b, q, r] = &care_problem(n, m, 42);
        c.bench_function(&format!("care_with_hqr/n{n}"), |bench| {
            bench.iter(|| care(black_box(a), black_box(b), black_box(q), black_box(r)))
        });
    }
}

criterion_group!(schur, schur_benches, care_benches);
criterion_main!(schur);
