//! The real Schur form of `linalg::hqr` (Hessenberg reduction + `dlahqr`), through
//! `linalg::eig::real_schur`: backward error and orthogonality at the `c · n · ε` level of
//! LAPACK's own test ratios (`dhst01`, threshold 20 in LAPACK's `nep.in`), the exact structure
//! the block swaps of `schur_reorder` rely on (quasi-triangular, 2×2 blocks only for complex
//! pairs, in standard form), eigenvalues against nalgebra's within each eigenvalue's condition
//! number, and hard cases: zero, repeated and defective eigenvalues, triangular input,
//! companion and graded matrices, cyclic permutations (where Francis' shifts alone stall), and
//! many random and Hamiltonian matrices with no NoConvergence.

// Helpers outside #[test] functions unwrap too: a failure there is a test failure.
#![allow(clippy::unwrap_used)]

use nalgebra::{DMatrix, Schur};
use num_complex::Complex64;
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use teleop_synth::linalg::eig::{eigenvalues, quasi_triangular_eigenvalues, real_schur, RealSchur};
use teleop_synth::linalg::hqr::{hessenberg, hqr_schur};
use teleop_synth::NumericsError;

const EPS: f64 = f64::EPSILON;
/// LAPACK's test threshold for its scaled ratios (`nep.in`: THRESH = 20).
const RATIO: f64 = 20.0;

fn random_matrix(rng: &mut StdRng, r: usize, c: usize) -> DMatrix<f64> {
    DMatrix::from_fn(r, c, |_, _| rng.gen_range(-1.0..1.0))
}

/// A random orthogonal matrix (the Q of a QR factorization of a random matrix).
fn random_orthogonal(rng: &mut StdRng, n: usize) -> DMatrix<f64> {
    random_matrix(rng, n, n).qr().q()
}

/// The Frobenius norm, scaled so that it neither overflows nor underflows (entries near
/// 1e±200 are tested).
fn fro(m: &DMatrix<f64>) -> f64 {
    let big = m.amax();
    if big == 0.0 {
        0.0
    } else {
        big * (m / big).norm()
    }
}

/// `‖A − Z T Zᵀ‖_F / (n ε ‖A‖_F)` (0 for the zero matrix when the residual is 0).
fn backward_ratio(a: &DMatrix<f64>, rs: &RealSchur) -> f64 {
    let n = a.nrows().max(1) as f64;
    let res = fro(&(a - &rs.z * &rs.t * rs.z.transpose()));
    if res == 0.0 {
        0.0
    } else {
        res / (n * EPS * fro(a))
    }
}

/// `‖ZᵀZ − I‖_F / (n ε)`.
fn orthogonality_ratio(z: &DMatrix<f64>) -> f64 {
    let n = z.nrows();
    (z.transpose() * z - DMatrix::identity(n, n)).norm() / (n.max(1) as f64 * EPS)
}

/// Why `t` is not in the standard real Schur form, if it is not: exact zeros below the
/// subdiagonal, no two consecutive nonzero subdiagonals, and each 2×2 block with equal diagonal
/// entries and off-diagonal entries of opposite sign (a complex pair).
fn structure_error(t: &DMatrix<f64>) -> Option<String> {
    let n = t.nrows();
    for j in 0..n {
        for i in j + 2..n {
            if t[(i, j)] != 0.0 {
                return Some(format!(
                    "t({i},{j}) = {:e} below the subdiagonal",
                    t[(i, j)]
                ));
            }
        }
    }
    let mut j = 0;
    while j + 1 < n {
        if t[(j + 1, j)] == 0.0 {
            j += 1;
            continue;
        }
        if j + 2 < n && t[(j + 2, j + 1)] != 0.0 {
            return Some(format!("consecutive subdiagonals at {j}"));
        }
        if t[(j, j)] != t[(j + 1, j + 1)] {
            return Some(format!("2×2 block at {j} has unequal diagonal"));
        }
        // Signs, not the product, which underflows for tiny entries.
        if t[(j, j + 1)] == 0.0 || t[(j, j + 1)].signum() == t[(j + 1, j)].signum() {
            return Some(format!(
                "2×2 block at {j} is not a complex pair in standard form"
            ));
        }
        j += 2;
    }
    None
}

/// The Schur form with every invariant checked; returns it for further checks.
fn checked_schur(a: &DMatrix<f64>) -> RealSchur {
    let rs = real_schur(a).unwrap();
    let n = a.nrows();
    assert_eq!(rs.t.shape(), (n, n));
    assert_eq!(rs.z.shape(), (n, n));
    let back = backward_ratio(a, &rs);
    assert!(back <= RATIO, "‖A − Z T Zᵀ‖_F / (n ε ‖A‖_F) = {back}");
    let orth = orthogonality_ratio(&rs.z);
    assert!(orth <= RATIO, "‖ZᵀZ − I‖_F / (n ε) = {orth}");
    let why = structure_error(&rs.t);
    assert!(why.is_none(), "T not in standard real Schur form: {why:?}");
    rs
}

/// The condition number `1 / |yᴴ x|` of a simple eigenvalue `lambda` of `a` (unit left and
/// right eigenvectors `y`, `x` from the smallest singular triple of `A − λ I`).
fn eigenvalue_condition(a: &DMatrix<f64>, lambda: Complex64) -> f64 {
    let n = a.nrows();
    // The condition number is scale invariant; work at ‖A‖_F = 1 to keep the SVD in range.
    let scale = if fro(a) > 0.0 { fro(a) } else { 1.0 };
    let (a, lambda) = (a / scale, lambda / scale);
    let m = DMatrix::from_fn(n, n, |i, j| {
        Complex64::new(a[(i, j)], 0.0)
            - if i == j {
                lambda
            } else {
                Complex64::new(0.0, 0.0)
            }
    });
    let svd = nalgebra::SVD::try_new(m, true, true, 1e-15, 10_000).unwrap();
    let k = (0..n)
        .min_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]))
        .unwrap();
    let y = svd.u.as_ref().unwrap().column(k).into_owned();
    let x = svd.v_t.as_ref().unwrap().row(k).adjoint();
    1.0 / y.dotc(&x).norm()
}

/// Every eigenvalue in `ours` matches a distinct one in `reference` within
/// `c · n · ε · ‖A‖_F · cond(λ)`: the first-order perturbation bound for both backward-stable
/// computations.
fn assert_eigenvalues_match(a: &DMatrix<f64>, ours: &[Complex64], reference: &[Complex64]) {
    assert_eq!(ours.len(), reference.len());
    let n = a.nrows() as f64;
    let mut used = vec![false; reference.len()];
    for &l in ours {
        let tol = 2.0 * RATIO * n * EPS * fro(a) * eigenvalue_condition(a, l);
        let (k, d) = reference
            .iter()
            .enumerate()
            .filter(|(k, _)| !used[*k])
            .map(|(k, r)| (k, (r - l).norm()))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap();
        assert!(
            d <= tol,
            "λ = {l}: nearest reference eigenvalue {d:e} away (tol {tol:e})"
        );
        used[k] = true;
    }
}

/// nalgebra's eigenvalues (capped; the test fails rather than hangs if it stalls).
fn nalgebra_eigenvalues(a: &DMatrix<f64>) -> Vec<Complex64> {
    let cap = 60 * a.nrows().max(10);
    let schur = Schur::try_new(a.clone(), EPS, cap).unwrap();
    schur.complex_eigenvalues().iter().copied().collect()
}

fn sorted_real(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

/// The Hamiltonian `[A −BBᵀ; −CᵀC −Aᵀ]` of a random CARE.
fn hamiltonian(rng: &mut StdRng, n: usize, m: usize) -> DMatrix<f64> {
    let a = random_matrix(rng, n, n) * 2.0;
    let b = random_matrix(rng, n, m);
    let c = random_matrix(rng, m, n);
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(&a);
    h.view_mut((0, n), (n, n))
        .copy_from(&(-(&b * b.transpose())));
    h.view_mut((n, 0), (n, n))
        .copy_from(&(-(c.transpose() * &c)));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    h
}

// ---------------------------------------------------------------- Hessenberg reduction

#[test]
fn hessenberg_is_an_orthogonal_similarity() {
    let mut rng = StdRng::seed_from_u64(1);
    for n in [0, 1, 2, 3, 7, 24] {
        let a = random_matrix(&mut rng, n, n);
        let (h, q) = hessenberg(&a).unwrap();
        for j in 0..n {
            for i in j + 2..n {
                assert_eq!(h[(i, j)], 0.0, "n = {n}: h({i},{j})");
            }
        }
        let rs = RealSchur { t: h, z: q };
        assert!(backward_ratio(&a, &rs) <= RATIO, "n = {n}");
        assert!(orthogonality_ratio(&rs.z) <= RATIO, "n = {n}");
    }
}

#[test]
fn hessenberg_rejects_bad_input() {
    let rect = DMatrix::<f64>::zeros(2, 3);
    assert!(matches!(
        hessenberg(&rect),
        Err(NumericsError::Dimension(_))
    ));
    let mut nan = DMatrix::<f64>::identity(3, 3);
    nan[(2, 0)] = f64::NAN;
    assert!(matches!(hessenberg(&nan), Err(NumericsError::NonFinite(_))));
}

// ---------------------------------------------------------------- random matrices

#[test]
fn random_matrices_match_nalgebra_eigenvalues() {
    let mut rng = StdRng::seed_from_u64(2);
    for n in [3, 5, 10, 20, 40] {
        for _ in 0..3 {
            let a = random_matrix(&mut rng, n, n);
            let rs = checked_schur(&a);
            let ours = quasi_triangular_eigenvalues(&rs.t);
            assert_eigenvalues_match(&a, &ours, &nalgebra_eigenvalues(&a));
        }
    }
}

#[test]
fn small_matrices_keep_trace_and_determinant() {
    let mut rng = StdRng::seed_from_u64(3);
    for n in 1..=6 {
        for _ in 0..20 {
            let a = random_matrix(&mut rng, n, n);
            let ev = eigenvalues(&a).unwrap();
            let trace: Complex64 = ev.iter().sum();
            let det: Complex64 = ev.iter().product();
            let scale = a.norm();
            assert!((trace.re - a.trace()).abs() <= RATIO * n as f64 * EPS * scale);
            assert!(trace.im.abs() <= RATIO * n as f64 * EPS * scale);
            // det is a degree-n polynomial in the entries: relative error ~ n ε ‖A‖ⁿ.
            let det_tol = RATIO * n as f64 * EPS * scale.powi(n as i32);
            assert!((det.re - a.determinant()).abs() <= det_tol, "n = {n}");
            assert!(det.im.abs() <= det_tol);
        }
    }
}

// ---------------------------------------------------------------- small orders

#[test]
fn orders_zero_one_two() {
    let empty = DMatrix::<f64>::zeros(0, 0);
    let rs = real_schur(&empty).unwrap();
    assert_eq!(rs.t.shape(), (0, 0));
    assert_eq!(rs.z.shape(), (0, 0));

    let one = DMatrix::from_element(1, 1, -3.5);
    let rs = checked_schur(&one);
    assert_eq!(rs.t[(0, 0)], -3.5);
    assert_eq!(rs.z[(0, 0)], 1.0);

    // Complex pair 1 ± 2i, not yet standardized.
    let pair = DMatrix::from_row_slice(2, 2, &[2.0, -5.0, 1.0, 0.0]);
    let rs = checked_schur(&pair);
    assert!(rs.t[(1, 0)] != 0.0);
    let ev = quasi_triangular_eigenvalues(&rs.t);
    for (l, expect) in ev
        .iter()
        .zip([Complex64::new(1.0, 2.0), Complex64::new(1.0, -2.0)])
    {
        assert!((l - expect).norm() <= 10.0 * EPS * 5.0, "{l} vs {expect}");
    }

    // Real eigenvalues 3 and −1: split into 1×1 blocks.
    let real = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
    let rs = checked_schur(&real);
    assert_eq!(rs.t[(1, 0)], 0.0);
    let d = sorted_real(vec![rs.t[(0, 0)], rs.t[(1, 1)]]);
    assert!((d[0] + 1.0).abs() <= 10.0 * EPS && (d[1] - 3.0).abs() <= 10.0 * EPS);

    // Already in standard form: left as is.
    let std_form = DMatrix::from_row_slice(2, 2, &[0.5, 3.0, -2.0, 0.5]);
    let rs = checked_schur(&std_form);
    assert_eq!(rs.t, std_form);
}

#[test]
fn rejects_bad_input() {
    let rect = DMatrix::<f64>::zeros(3, 2);
    assert!(matches!(
        real_schur(&rect),
        Err(NumericsError::Dimension(_))
    ));
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut a = DMatrix::<f64>::identity(4, 4);
        a[(1, 2)] = bad;
        assert!(matches!(real_schur(&a), Err(NumericsError::NonFinite(_))));
        assert!(matches!(hqr_schur(&a), Err(NumericsError::NonFinite(_))));
    }
}

// ---------------------------------------------------------------- hard cases

#[test]
fn zero_matrix() {
    let a = DMatrix::<f64>::zeros(6, 6);
    let rs = checked_schur(&a);
    assert_eq!(rs.t, a);
    assert_eq!(rs.z, DMatrix::identity(6, 6));
}

#[test]
fn already_triangular_is_left_exactly() {
    let mut rng = StdRng::seed_from_u64(4);
    let a = DMatrix::from_fn(9, 9, |i, j| {
        if i <= j {
            rng.gen_range(-2.0..2.0)
        } else {
            0.0
        }
    });
    let rs = checked_schur(&a);
    assert_eq!(rs.t, a);
    assert_eq!(rs.z, DMatrix::identity(9, 9));
}

#[test]
fn lower_triangular_eigenvalues_are_its_diagonal() {
    let mut rng = StdRng::seed_from_u64(5);
    let n = 12;
    // Distinct diagonal entries, well separated.
    let a = DMatrix::from_fn(n, n, |i, j| match i.cmp(&j) {
        std::cmp::Ordering::Equal => i as f64 - 5.5,
        std::cmp::Ordering::Greater => rng.gen_range(-1.0..1.0),
        std::cmp::Ordering::Less => 0.0,
    });
    let rs = checked_schur(&a);
    let ev = quasi_triangular_eigenvalues(&rs.t);
    let expect: Vec<Complex64> = (0..n).map(|i| Complex64::new(a[(i, i)], 0.0)).collect();
    assert_eigenvalues_match(&a, &ev, &expect);
}

#[test]
fn repeated_eigenvalues_of_a_normal_matrix() {
    let mut rng = StdRng::seed_from_u64(6);
    let n = 10;
    let q = random_orthogonal(&mut rng, n);
    let d = DMatrix::from_diagonal(&nalgebra::DVector::from_fn(n, |i, _| {
        if i < 6 {
            2.0
        } else {
            -1.0
        }
    }));
    let a = &q * d * q.transpose();
    let rs = checked_schur(&a);
    // Normal: eigenvalues perturbed by at most the backward error.
    let tol = RATIO * n as f64 * EPS * a.norm();
    let mut ev = quasi_triangular_eigenvalues(&rs.t);
    ev.sort_by(|x, y| x.re.total_cmp(&y.re));
    for (k, l) in ev.iter().enumerate() {
        let expect = if k < 4 { -1.0 } else { 2.0 };
        assert!((l - expect).norm() <= tol, "λ{k} = {l}");
    }
}

#[test]
fn jordan_blocks() {
    let mut rng = StdRng::seed_from_u64(7);
    for (n, lambda) in [(4, 1.0), (6, 0.0), (5, -2.0)] {
        let j = DMatrix::from_fn(n, n, |r, c| {
            if r == c {
                lambda
            } else if c == r + 1 {
                1.0
            } else {
                0.0
            }
        });
        // As given (already triangular) and hidden by an orthogonal similarity.
        let rs = checked_schur(&j);
        assert_eq!(rs.t, j);
        let q = random_orthogonal(&mut rng, n);
        let a = &q * &j * q.transpose();
        let rs = checked_schur(&a);
        let ev = quasi_triangular_eigenvalues(&rs.t);
        // A perturbation δ of a Jordan block moves its eigenvalue by about δ^(1/n).
        let delta = RATIO * n as f64 * EPS * a.norm();
        let spread = 2.0 * delta.powf(1.0 / n as f64);
        for l in &ev {
            assert!(
                (l - lambda).norm() <= spread,
                "n = {n}: λ = {l}, bound {spread:e}"
            );
        }
        // The mean is well conditioned (the trace).
        let mean: Complex64 = ev.iter().sum::<Complex64>() / n as f64;
        assert!((mean - lambda).norm() <= delta, "n = {n}: mean {mean}");
    }
}

#[test]
fn companion_matrix_of_known_roots() {
    // (s + 1)(s + 2)(s + 3)(s − 4)(s² − s + 4.25): roots −1, −2, −3, 4, 0.5 ± 2i.
    let roots = [
        Complex64::new(-1.0, 0.0),
        Complex64::new(-2.0, 0.0),
        Complex64::new(-3.0, 0.0),
        Complex64::new(4.0, 0.0),
        Complex64::new(0.5, 2.0),
        Complex64::new(0.5, -2.0),
    ];
    let mut coeffs = vec![Complex64::new(1.0, 0.0)];
    for r in roots {
        let mut next = vec![Complex64::new(0.0, 0.0); coeffs.len() + 1];
        for (k, c) in coeffs.iter().enumerate() {
            next[k] += c;
            next[k + 1] -= c * r;
        }
        coeffs = next;
    }
    let n = roots.len();
    // First row −c₁ … −c_n, ones on the subdiagonal.
    let a = DMatrix::from_fn(n, n, |i, j| {
        if i == 0 {
            -coeffs[j + 1].re
        } else if i == j + 1 {
            1.0
        } else {
            0.0
        }
    });
    let rs = checked_schur(&a);
    let ev = quasi_triangular_eigenvalues(&rs.t);
    assert_eigenvalues_match(&a, &ev, &roots);
    assert_eq!(ev.iter().filter(|l| l.im != 0.0).count(), 2);
}

#[test]
fn graded_matrix() {
    let mut rng = StdRng::seed_from_u64(8);
    let n = 10;
    // Entries graded from 1 down to 1e-18 along the diagonal: a(i,j) = m(i,j) 10^(−(i+j)).
    let a = DMatrix::from_fn(n, n, |i, j| {
        rng.gen_range(-1.0..1.0) * 10f64.powi(-((i + j) as i32))
    });
    let rs = checked_schur(&a);
    let ev = quasi_triangular_eigenvalues(&rs.t);
    assert_eigenvalues_match(&a, &ev, &nalgebra_eigenvalues(&a));
}

#[test]
fn cyclic_permutations_need_exceptional_shifts() {
    // The shift of the trailing 2×2 is zero and an orthogonal matrix is a fixed point of
    // unshifted QR: only the exceptional shifts move it. Eigenvalues: the n-th roots of unity.
    for n in 3..=12 {
        let a = DMatrix::from_fn(n, n, |i, j| if i == (j + 1) % n { 1.0 } else { 0.0 });
        let rs = checked_schur(&a);
        let ev = quasi_triangular_eigenvalues(&rs.t);
        let roots: Vec<Complex64> = (0..n)
            .map(|k| Complex64::from_polar(1.0, 2.0 * std::f64::consts::PI * k as f64 / n as f64))
            .collect();
        // Normal matrix: every eigenvalue has condition 1.
        let tol = 2.0 * RATIO * n as f64 * EPS * a.norm();
        for l in &ev {
            let d = roots
                .iter()
                .map(|r| (r - l).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                d <= tol,
                "n = {n}: λ = {l}, {d:e} from the nearest root of unity"
            );
        }
    }
}

#[test]
fn badly_scaled_and_tiny_entries() {
    let mut rng = StdRng::seed_from_u64(9);
    for scale in [1e-200, 1e-10, 1e10, 1e200] {
        let a = random_matrix(&mut rng, 15, 15) * scale;
        let rs = checked_schur(&a);
        let ours = quasi_triangular_eigenvalues(&rs.t);
        let unit = quasi_triangular_eigenvalues(&real_schur(&(&a / scale)).unwrap().t);
        // Scaling commutes with the iteration up to rounding.
        let scaled: Vec<Complex64> = unit.iter().map(|l| l * scale).collect();
        assert_eigenvalues_match(&a, &ours, &scaled);
    }
}

/// Random Hamiltonians of CAREs at n = 1..12 (2n up to 24): the matrices whose stall under
/// nalgebra's QR motivated this port. None may hit the iteration cap.
#[test]
fn many_random_hamiltonians_converge() {
    let mut rng = StdRng::seed_from_u64(10);
    let mut count = 0;
    for _ in 0..3000 {
        let n = rng.gen_range(1..=12);
        let m = rng.gen_range(1..=3);
        let h = hamiltonian(&mut rng, n, m);
        let rs = real_schur(&h);
        assert!(rs.is_ok(), "Hamiltonian of order {}: {:?}", 2 * n, rs.err());
        let rs = rs.unwrap();
        assert!(backward_ratio(&h, &rs) <= RATIO);
        assert!(orthogonality_ratio(&rs.z) <= RATIO);
        assert!(structure_error(&rs.t).is_none());
        count += 1;
    }
    assert_eq!(count, 3000);
}

/// A balanced 4×4 Hamiltonian of a random CARE (balanced as `linalg::care` does) on which
/// nalgebra's capped `Schur::try_new` stalls (found by search: about one such matrix in 500 of
/// order 4 to 8). Column-major, bit-exact.
#[test]
fn hamiltonian_that_stalled_nalgebra() {
    let bits: [u64; 16] = [
        0x3ff2cca5dcd240d8,
        0x3ff0c1d312372e70,
        0xbfcd1c8e2343a2c3,
        0x3fba513470d81fd5,
        0x3ff6df26368acfec,
        0xbff088fbff082c28,
        0x3fba513470d81fd5,
        0xbfa7ca84dcbb7bde,
        0xbfca4e6cfc3cdc51,
        0xbfc71dc26e2d4042,
        0xbff2cca5dcd240d8,
        0xbff6df26368acfec,
        0xbfc71dc26e2d4042,
        0xbfc45020d4b5221f,
        0xbff0c1d312372e70,
        0x3ff088fbff082c28,
    ];
    let h = DMatrix::from_column_slice(4, 4, &bits.map(f64::from_bits));
    let rs = checked_schur(&h);
    let ev = quasi_triangular_eigenvalues(&rs.t);
    // A Hamiltonian spectrum is symmetric about the imaginary axis: −λ is an eigenvalue too.
    let mirrored: Vec<Complex64> = ev.iter().map(|l| -l).collect();
    assert_eigenvalues_match(&h, &ev, &mirrored);
    let det: Complex64 = ev.iter().product();
    let det_tol = RATIO * 4.0 * EPS * fro(&h).powi(4);
    assert!((det.re - h.determinant()).abs() <= det_tol && det.im.abs() <= det_tol);
}

// ---------------------------------------------------------------- property tests

/// Random matrices of the kinds met in this crate: dense uniform, sparse with integer entries
/// (exact ties and zero subdiagonals), and rank-deficient.
fn random_kind(rng: &mut StdRng, n: usize, kind: u8) -> DMatrix<f64> {
    match kind {
        0 => random_matrix(rng, n, n) * 3.0,
        1 => DMatrix::from_fn(n, n, |_, _| {
            if rng.gen_bool(0.3) {
                f64::from(rng.gen_range(-3i32..=3))
            } else {
                0.0
            }
        }),
        _ => {
            let r = (n / 2).max(1);
            random_matrix(rng, n, r) * random_matrix(rng, r, n)
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn prop_schur_invariants(seed in any::<u64>(), n in 1usize..=40, kind in 0u8..3) {
        let mut rng = StdRng::seed_from_u64(seed);
        let a = random_kind(&mut rng, n, kind);
        let rs = real_schur(&a);
        prop_assert!(rs.is_ok(), "n = {n}, kind {kind}: {:?}", rs.err());
        let rs = rs.unwrap();
        let back = backward_ratio(&a, &rs);
        prop_assert!(back <= RATIO, "backward ratio {back}");
        let orth = orthogonality_ratio(&rs.z);
        prop_assert!(orth <= RATIO, "orthogonality ratio {orth}");
        prop_assert!(structure_error(&rs.t).is_none(), "{:?}", structure_error(&rs.t));
        let trace: f64 = quasi_triangular_eigenvalues(&rs.t).iter().map(|l| l.re).sum();
        prop_assert!((trace - a.trace()).abs() <= RATIO * n as f64 * EPS * a.norm().max(1e-300));
    }
}
