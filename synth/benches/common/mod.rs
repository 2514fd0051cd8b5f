//! Random problem generators shared by the dense-kernel benches (riccati.rs, schur.rs): fixed
//! seeds, so every run times the same matrices.

use nalgebra::DMatrix;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Entries uniform in [−1, 1).
pub fn random_matrix(rng: &mut StdRng, r: usize, c: usize) -> DMatrix<f64> {
    DMatrix::from_fn(r, c, |_, _| rng.gen_range(-1.0..1.0))
}

/// A CARE with random (unstable) A, B n×m, Q = CᵀC, R = I.
pub fn care_problem(n: usize, m: usize, seed: u64) -> [DMatrix<f64>; 4] {
    let mut rng = StdRng::seed_from_u64(seed);
    let a = random_matrix(&mut rng, n, n) * 2.0;
    let b = random_matrix(&mut rng, n, m);
    let c = random_matrix(&mut rng, m, n);
    [a, b, c.transpose() * &c, DMatrix::identity(m, m)]
}

/// The Hamiltonian `[A −BBᵀ; −Q −Aᵀ]` of a CARE problem (order 2n).
pub fn hamiltonian([a, b, q, _]: &[DMatrix<f64>; 4]) -> DMatrix<f64> {
    let n = a.nrows();
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n))
        .copy_from(&(-(b * b.transpose())));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    h
}
