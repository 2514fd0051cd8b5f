//! Dense kernels against the reference fixtures (scipy `solve_continuous_are` and
//! `solve_continuous_lyapunov`, in `reference/care` and `reference/lyap`) and by invariants on
//! random well-posed problems: residuals, orthogonality, spectra, closed-loop stability.

// Helpers outside #[test] functions unwrap too: a failure there is a test failure.
#![allow(clippy::unwrap_used)]

mod common;

use nalgebra::DMatrix;
use num_complex::Complex64;
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use teleop_synth::linalg::care::{care, riccati_hamiltonian, riccati_residual_rel};
use teleop_synth::linalg::eig::{eigenvalues, quasi_triangular_eigenvalues};
use teleop_synth::linalg::hammarling::lyap_chol;
use teleop_synth::linalg::lyapunov::{dlyap, lyap};
use teleop_synth::linalg::schur_reorder::{anti_stable_first, ordered_schur, stable_first};
use teleop_synth::linalg::sylvester::sylvester;
use teleop_synth::NumericsError;

/// Tolerance of the fixtures' README: residual and X to 1e-9 relative.
const FIXTURE_RTOL: f64 = 1e-9;

fn rel_fro(x: &DMatrix<f64>, reference: &DMatrix<f64>) -> f64 {
    (x - reference).norm() / reference.norm()
}

/// `‖A X + X Aᵀ + Q‖_F / (‖A X‖_F + ‖X Aᵀ‖_F + ‖Q‖_F)`.
fn lyap_residual(a: &DMatrix<f64>, x: &DMatrix<f64>, q: &DMatrix<f64>) -> f64 {
    let ax = a * x;
    let xat = x * a.transpose();
    (&ax + &xat + q).norm() / (ax.norm() + xat.norm() + q.norm())
}

fn max_real(a: &DMatrix<f64>) -> f64 {
    eigenvalues(a)
        .unwrap()
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn random_matrix(rng: &mut StdRng, r: usize, c: usize) -> DMatrix<f64> {
    DMatrix::from_fn(r, c, |_, _| rng.gen_range(-1.0..1.0))
}

/// A random matrix shifted so that its rightmost eigenvalue sits at `-margin`.
fn random_stable(rng: &mut StdRng, n: usize, margin: f64) -> DMatrix<f64> {
    let a = random_matrix(rng, n, n) * 2.0;
    let shift = max_real(&a) + margin;
    a - DMatrix::identity(n, n) * shift
}

// ---------------------------------------------------------------- fixtures

/// The fixtures' bar (reference/README.md): residual and X to 1e-9 relative.
///
/// One fixture, care_s3, is so ill-conditioned (‖X‖₂ ≈ 1.7e9, U₁₁ of the Hamiltonian with
/// rcond ≈ 1e-9) that no double-precision X meets that bar: scipy's own X has relative residual
/// 9.4e-8, and the exact solution (a 45-digit Newton iteration with mpmath from scipy's X,
/// residual < 1e-42) still has 5.6e-9 once rounded to double; scipy's X is 1.8e-7 from it. A
/// fixture is recognized as such when its oracle misses the bar itself; then ours must have a
/// residual no worse than twice the oracle's, and agree with the oracle within the Schur
/// method's forward-error estimate ε·cond(U₁₁) = ε √(1 + ‖X‖₂²), times 10.
#[test]
fn care_matches_scipy_fixtures() {
    let mut at_full_bar = 0;
    for (name, f) in common::fixtures("care") {
        let (a, b, q, r) = (
            common::matrix(&f["a"]),
            common::matrix(&f["b"]),
            common::matrix(&f["q"]),
            common::matrix(&f["r"]),
        );
        let x_ref = common::matrix(&f["x"]);
        let g = &b * r.clone().try_inverse().unwrap() * b.transpose();
        let sol = care(&a, &b, &q, &r).unwrap_or_else(|e| panic!("{name}: {e}"));
        let err = rel_fro(&sol.x, &x_ref);
        let oracle_residual = riccati_residual_rel(&a, &g, &q, &x_ref);
        let (res_tol, x_tol) = if oracle_residual <= FIXTURE_RTOL {
            at_full_bar += 1;
            (FIXTURE_RTOL, FIXTURE_RTOL)
        } else {
            let x_norm2 = x_ref.clone().symmetric_eigen().eigenvalues.amax();
            (
                2.0 * oracle_residual,
                10.0 * f64::EPSILON * (1.0 + x_norm2 * x_norm2).sqrt(),
            )
        };
        assert!(
            sol.residual_rel <= res_tol,
            "{name}: residual {:e} > {res_tol:e}",
            sol.residual_rel
        );
        assert!(
            err <= x_tol,
            "{name}: ‖X − X_ref‖/‖X_ref‖ = {err:e} > {x_tol:e}"
        );
        assert!(
            max_real(&(&a - g * &sol.x)) < 0.0,
            "{name}: closed loop not stable"
        );
    }
    assert_eq!(
        at_full_bar, 9,
        "all fixtures but care_s3 are held to the 1e-9 bar"
    );
}

#[test]
fn lyap_matches_scipy_fixtures() {
    for (name, f) in common::fixtures("lyap") {
        let (a, q) = (common::matrix(&f["a"]), common::matrix(&f["q"]));
        let x_ref = common::matrix(&f["x"]);
        let x = lyap(&a, &q).unwrap_or_else(|e| panic!("{name}: {e}"));
        let res = lyap_residual(&a, &x, &q);
        let err = rel_fro(&x, &x_ref);
        assert!(res <= FIXTURE_RTOL, "{name}: residual {res:e}");
        assert!(err <= FIXTURE_RTOL, "{name}: ‖X − X_ref‖/‖X_ref‖ = {err:e}");
        assert_eq!(x, x.transpose(), "{name}: X not symmetrized");
    }
}

#[test]
fn lyap_chol_matches_scipy_fixtures() {
    // Q = L Lᵀ (the fixtures' Q is positive definite), so X = U Uᵀ with U = lyap_chol(A, L).
    for (name, f) in common::fixtures("lyap") {
        let (a, q) = (common::matrix(&f["a"]), common::matrix(&f["q"]));
        let x_ref = common::matrix(&f["x"]);
        let l = q.clone().cholesky().unwrap().l();
        let u = lyap_chol(&a, &l).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(is_upper_triangular(&u), "{name}: U not upper triangular");
        let x = &u * u.transpose();
        let err = rel_fro(&x, &x_ref);
        assert!(
            err <= FIXTURE_RTOL,
            "{name}: ‖UUᵀ − X_ref‖/‖X_ref‖ = {err:e}"
        );
        assert!(
            lyap_residual(&a, &x, &q) <= FIXTURE_RTOL,
            "{name}: residual"
        );
    }
}

fn is_upper_triangular(u: &DMatrix<f64>) -> bool {
    (0..u.ncols()).all(|j| (j + 1..u.nrows()).all(|i| u[(i, j)] == 0.0))
}

// ---------------------------------------------------------------- ordered Schur

/// Check `A = Z T Zᵀ`, `Z` orthogonal, `T` in Schur canonical form, the spectrum kept, and the
/// first `k` eigenvalues (exactly those) selected.
fn check_ordered(a: &DMatrix<f64>, select: impl Fn(Complex64) -> bool) {
    let before = eigenvalues(a).unwrap();
    let (rs, k) = ordered_schur(a, &select).unwrap();
    let n = a.nrows();
    let scale = a.norm().max(1.0);
    let recon = (&rs.z * &rs.t * rs.z.transpose() - a).norm() / scale;
    assert!(recon <= 1e-13 * n as f64, "‖A − Z T Zᵀ‖/‖A‖ = {recon:e}");
    let orth = (rs.z.transpose() * &rs.z - DMatrix::identity(n, n)).norm();
    assert!(orth <= 1e-13 * n as f64, "‖ZᵀZ − I‖ = {orth:e}");
    for j in 0..n {
        for i in j + 2..n {
            assert_eq!(rs.t[(i, j)], 0.0, "T[{i}][{j}] below the block diagonal");
        }
    }
    let mut i = 0;
    while i + 1 < n {
        if rs.t[(i + 1, i)] != 0.0 {
            assert_eq!(
                rs.t[(i, i)],
                rs.t[(i + 1, i + 1)],
                "2×2 block at {i} not standardized"
            );
            assert!(
                rs.t[(i, i + 1)] * rs.t[(i + 1, i)] < 0.0,
                "2×2 block at {i}: real pair"
            );
            assert!(i + 2 >= n || rs.t[(i + 2, i + 1)] == 0.0);
            i += 2;
        } else {
            i += 1;
        }
    }
    let after = quasi_triangular_eigenvalues(&rs.t);
    let expected = before.iter().filter(|l| select(**l)).count();
    assert_eq!(k, expected, "selected count");
    for (idx, l) in after.iter().enumerate() {
        assert_eq!(
            select(*l),
            idx < k,
            "eigenvalue {idx} = {l} on the wrong side"
        );
    }
    // Same spectrum: greedy matching within a tolerance fit for a well-conditioned random A.
    let mut unused = before.clone();
    for l in &after {
        let (pos, d) = unused
            .iter()
            .enumerate()
            .map(|(p, m)| (p, (m - l).norm()))
            .fold((0, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b });
        assert!(d <= 1e-8 * scale, "eigenvalue {l} moved by {d:e}");
        unused.swap_remove(pos);
    }
}

/// `Q diag(blocks) Qᵀ` with rotation blocks `[[σ, ω], [−ω, σ]]`: a matrix with many complex pairs.
fn many_complex_pairs(rng: &mut StdRng, pairs: usize, reals: usize) -> DMatrix<f64> {
    let n = 2 * pairs + reals;
    let mut d = DMatrix::<f64>::zeros(n, n);
    for p in 0..pairs {
        let (s, w) = (rng.gen_range(-3.0..3.0), rng.gen_range(0.1..4.0));
        let i = 2 * p;
        d[(i, i)] = s;
        d[(i + 1, i + 1)] = s;
        d[(i, i + 1)] = w * rng.gen_range(0.5..2.0);
        d[(i + 1, i)] = -w;
    }
    for r in 0..reals {
        d[(2 * pairs + r, 2 * pairs + r)] = rng.gen_range(-3.0..3.0);
    }
    // Upper triangular coupling makes it non-normal.
    for j in 0..n {
        for i in 0..j {
            if d[(i, j)] == 0.0 {
                d[(i, j)] = rng.gen_range(-1.0..1.0);
            }
        }
    }
    let qr = random_matrix(rng, n, n).qr();
    let q = qr.q();
    &q * d * q.transpose()
}

#[test]
fn ordered_schur_many_complex_pairs() {
    let mut rng = StdRng::seed_from_u64(7);
    for (pairs, reals) in [(1, 0), (2, 0), (6, 0), (10, 3), (15, 1), (3, 7)] {
        let a = many_complex_pairs(&mut rng, pairs, reals);
        check_ordered(&a, |l| l.re < 0.0);
        check_ordered(&a, |l| l.re > 0.0);
        check_ordered(&a, |l| l.im != 0.0);
        check_ordered(&a, |l| l.im == 0.0);
        check_ordered(&a, |l| l.norm() < 2.0);
    }
}

#[test]
fn stable_and_anti_stable_first_split_the_spectrum() {
    let mut rng = StdRng::seed_from_u64(11);
    let a = random_matrix(&mut rng, 20, 20) * 3.0;
    let (rs, k) = stable_first(&a).unwrap();
    let (rs2, k2) = anti_stable_first(&a).unwrap();
    let ev = quasi_triangular_eigenvalues(&rs.t);
    let ev2 = quasi_triangular_eigenvalues(&rs2.t);
    assert!(ev[..k].iter().all(|l| l.re < 0.0) && ev[k..].iter().all(|l| l.re >= 0.0));
    assert!(ev2[..k2].iter().all(|l| l.re > 0.0) && ev2[k2..].iter().all(|l| l.re <= 0.0));
    assert_eq!(k + k2, 20);
}

#[test]
fn ordered_schur_rejects_bad_input() {
    let a = DMatrix::<f64>::zeros(2, 3);
    assert!(matches!(stable_first(&a), Err(NumericsError::Dimension(_))));
    let mut b = DMatrix::<f64>::identity(3, 3);
    b[(1, 2)] = f64::NAN;
    assert!(matches!(stable_first(&b), Err(NumericsError::NonFinite(_))));
}

// ---------------------------------------------------------------- Sylvester, Lyapunov

#[test]
fn sylvester_singular_when_spectra_touch() {
    let a = DMatrix::from_row_slice(2, 2, &[1.0, 3.0, 0.0, 2.0]);
    let b = DMatrix::from_row_slice(2, 2, &[-2.0, 0.0, 1.0, 5.0]);
    let c = DMatrix::from_element(2, 2, 1.0);
    assert!(matches!(
        sylvester(&a, &b, &c),
        Err(NumericsError::Singular(_))
    ));
    assert!(matches!(
        sylvester(&a, &b, &DMatrix::zeros(3, 2)),
        Err(NumericsError::Dimension(_))
    ));
}

#[test]
fn lyap_singular_and_dimension_errors() {
    // Eigenvalues ±1: λ₁ + λ₂ = 0.
    let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    assert!(matches!(
        lyap(&a, &DMatrix::identity(2, 2)),
        Err(NumericsError::Singular(_))
    ));
    assert!(matches!(
        lyap(&DMatrix::zeros(2, 3), &DMatrix::identity(2, 2)),
        Err(NumericsError::Dimension(_))
    ));
    assert!(matches!(
        lyap(&DMatrix::identity(2, 2), &DMatrix::identity(3, 3)),
        Err(NumericsError::Dimension(_))
    ));
    // Eigenvalues 2 and 1/2: λ₁λ₂ = 1.
    let d = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 0.0, 0.5]);
    assert!(matches!(
        dlyap(&d, &DMatrix::identity(2, 2)),
        Err(NumericsError::Singular(_))
    ));
}

#[test]
fn lyap_chol_scalar_and_unstable() {
    // a p + p a + b² = 0  ⇒  p = b² / (−2a).
    let a = DMatrix::from_element(1, 1, -3.0);
    let b = DMatrix::from_element(1, 1, 2.0);
    let u = lyap_chol(&a, &b).unwrap();
    assert!((u[(0, 0)] - (4.0f64 / 6.0).sqrt()).abs() <= 1e-15);
    let unstable = DMatrix::from_row_slice(2, 2, &[-1.0, 2.0, 0.0, 0.0]);
    assert!(matches!(
        lyap_chol(&unstable, &DMatrix::identity(2, 2)),
        Err(NumericsError::Unstable(_))
    ));
    // A B with fewer columns than states, and B = 0.
    let a3 = DMatrix::from_row_slice(3, 3, &[-1.0, 4.0, 0.5, -4.0, -1.0, 0.0, 0.0, 0.0, -2.0]);
    let b3 = DMatrix::from_row_slice(3, 1, &[1.0, 0.0, 1.0]);
    let u3 = lyap_chol(&a3, &b3).unwrap();
    let p = &u3 * u3.transpose();
    assert!(lyap_residual(&a3, &p, &(&b3 * b3.transpose())) <= 1e-14);
    assert_eq!(
        lyap_chol(&a3, &DMatrix::zeros(3, 2)).unwrap(),
        DMatrix::zeros(3, 3)
    );
}

// ---------------------------------------------------------------- Riccati error paths

#[test]
fn riccati_imaginary_axis() {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]);
    let z = DMatrix::<f64>::zeros(2, 2);
    match riccati_hamiltonian(&a, &z, &z) {
        Err(NumericsError::ImaginaryAxis { min_abs_real, .. }) => assert!(min_abs_real < 1e-10),
        other => panic!("expected ImaginaryAxis, got {other:?}"),
    }
    // Indefinite G: A = 0, G = −1, Q = 1 gives H = [[0, 1], [−1, 0]], eigenvalues ±i (simple).
    let zero = DMatrix::<f64>::zeros(1, 1);
    let one = DMatrix::from_element(1, 1, 1.0);
    assert!(matches!(
        riccati_hamiltonian(&zero, &(-&one), &one),
        Err(NumericsError::ImaginaryAxis { .. })
    ));
    // The H∞ X-equation below its γ (G = B₂B₂ᵀ − B₁B₁ᵀ/γ² dominated by the B₁ term) has
    // imaginary-axis eigenvalues too.
    let mut rng = StdRng::seed_from_u64(3);
    let n = 8;
    let a = random_matrix(&mut rng, n, n);
    let b1 = random_matrix(&mut rng, n, 2);
    let b2 = random_matrix(&mut rng, n, 2);
    let c1 = random_matrix(&mut rng, 3, n);
    let g = &b2 * b2.transpose() * 1e-6 - &b1 * b1.transpose();
    assert!(matches!(
        riccati_hamiltonian(&a, &g, &(c1.transpose() * &c1)),
        Err(NumericsError::ImaginaryAxis { .. })
    ));
}

#[test]
fn riccati_singular_u11() {
    // A = 1, G = 0, Q = 1 (not stabilizable): H = [[1, 0], [−1, −1]], whose stable
    // eigenvector is [0; 1], so U11 = 0 and there is no stabilizing solution.
    let one = DMatrix::from_element(1, 1, 1.0);
    let zero = DMatrix::from_element(1, 1, 0.0);
    assert!(matches!(
        riccati_hamiltonian(&one, &zero, &one),
        Err(NumericsError::Singular(_))
    ));
    // A = −1, G = 0, Q = 0: H = diag(−1, 1), stable eigenvector [1; 0], X = 0.
    let sol = riccati_hamiltonian(&(-&one), &zero, &zero).unwrap();
    assert_eq!(sol.x[(0, 0)], 0.0);
}

#[test]
fn riccati_bad_input() {
    let a = DMatrix::<f64>::zeros(2, 3);
    let g = DMatrix::<f64>::zeros(2, 2);
    assert!(matches!(
        riccati_hamiltonian(&a, &g, &g),
        Err(NumericsError::Dimension(_))
    ));
    let a = DMatrix::<f64>::identity(2, 2);
    assert!(matches!(
        riccati_hamiltonian(&a, &DMatrix::zeros(3, 3), &g),
        Err(NumericsError::Dimension(_))
    ));
    let nonsym = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 0.0, 1.0]);
    assert!(matches!(
        riccati_hamiltonian(&a, &g, &nonsym),
        Err(NumericsError::InvalidArgument(_))
    ));
    let mut nan = g.clone();
    nan[(0, 0)] = f64::NAN;
    assert!(matches!(
        riccati_hamiltonian(&a, &nan, &g),
        Err(NumericsError::NonFinite(_))
    ));
    let b = DMatrix::<f64>::identity(2, 1);
    let r_indef = DMatrix::from_element(1, 1, -1.0);
    assert!(matches!(
        care(&a, &b, &DMatrix::identity(2, 2), &r_indef),
        Err(NumericsError::InvalidArgument(_))
    ));
    assert!(matches!(
        care(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(2, 2)),
        Err(NumericsError::Dimension(_))
    ));
}

#[test]
fn riccati_indefinite_g_hinf_type() {
    // Aᵀ X + X A + X (B₁B₁ᵀ/γ² − B₂B₂ᵀ) X + C₁ᵀC₁ = 0, i.e. G = B₂B₂ᵀ − B₁B₁ᵀ/γ² (indefinite):
    // the X∞ equation of the H∞ state-feedback problem at a γ large enough for it to be solvable.
    let mut rng = StdRng::seed_from_u64(3);
    for _ in 0..5 {
        let n = 8;
        let a = random_matrix(&mut rng, n, n);
        let b1 = random_matrix(&mut rng, n, 2);
        let b2 = random_matrix(&mut rng, n, 2);
        let c1 = random_matrix(&mut rng, 3, n);
        let gamma = 50.0;
        let g = &b2 * b2.transpose() - &b1 * b1.transpose() / (gamma * gamma);
        let q = c1.transpose() * &c1;
        let sol = riccati_hamiltonian(&a, &g, &q).unwrap();
        assert!(sol.residual_rel <= 1e-9, "residual {:e}", sol.residual_rel);
        assert!(max_real(&(&a - &g * &sol.x)) < 0.0);
        assert_eq!(sol.x, sol.x.transpose());
    }
}

// ---------------------------------------------------------------- property tests

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    // Well-posed as the fixtures' README means it: A stable (margin ≥ 0.05), so X stays moderate.
    // (With an unstable A and one input, a nearly uncontrollable unstable mode makes ‖X‖ ~ 1e7
    // and U₁₁ that ill-conditioned; the Schur method is then only ε·cond(U₁₁) accurate — see
    // care_matches_scipy_fixtures for such a case.)
    fn prop_care_residual_stable_psd(seed in any::<u64>(), n in 1usize..14, m in 1usize..4, p in 1usize..4, margin in 0.05f64..1.0) {
        let mut rng = StdRng::seed_from_u64(seed);
        let a = random_stable(&mut rng, n, margin);
        let b = random_matrix(&mut rng, n, m);
        let c = random_matrix(&mut rng, p, n);
        let q = c.transpose() * &c;
        let r = DMatrix::identity(m, m);
        let sol = care(&a, &b, &q, &r).unwrap();
        prop_assert!(sol.residual_rel <= 1e-9, "residual {:e}", sol.residual_rel);
        let g = &b * b.transpose();
        prop_assert!(max_real(&(&a - g * &sol.x)) < 0.0, "closed loop not stable");
        prop_assert_eq!(&sol.x, &sol.x.transpose());
        let min_eig = sol.x.clone().symmetric_eigen().eigenvalues.min();
        prop_assert!(min_eig >= -1e-9 * sol.x.norm().max(1.0), "X not PSD: {min_eig:e}");
    }

    #[test]
    fn prop_lyap_residual(seed in any::<u64>(), n in 1usize..16) {
        let mut rng = StdRng::seed_from_u64(seed);
        let a = random_stable(&mut rng, n, 0.2);
        let w = random_matrix(&mut rng, n, n);
        let q = &w * w.transpose();
        let x = lyap(&a, &q).unwrap();
        prop_assert!(lyap_residual(&a, &x, &q) <= 1e-9);
        // A general (non-symmetric) right-hand side too.
        let x2 = lyap(&a, &w).unwrap();
        prop_assert!(lyap_residual(&a, &x2, &w) <= 1e-9);
    }

    #[test]
    fn prop_dlyap_residual(seed in any::<u64>(), n in 1usize..16) {
        let mut rng = StdRng::seed_from_u64(seed);
        let a0 = random_matrix(&mut rng, n, n);
        let rho = eigenvalues(&a0).unwrap().iter().map(|l| l.norm()).fold(0.0, f64::max);
        let a = a0 * (0.9 / rho.max(1e-3));
        let w = random_matrix(&mut rng, n, n);
        let q = &w * w.transpose();
        let x = dlyap(&a, &q).unwrap();
        let axa = &a * &x * a.transpose();
        let res = (&axa - &x + &q).norm() / (axa.norm() + x.norm() + q.norm());
        prop_assert!(res <= 1e-9, "residual {res:e}");
    }

    #[test]
    fn prop_lyap_chol_matches_lyap(seed in any::<u64>(), n in 1usize..16, m in 1usize..4) {
        let mut rng = StdRng::seed_from_u64(seed);
        let a = random_stable(&mut rng, n, 0.2);
        let b = random_matrix(&mut rng, n, m);
        let u = lyap_chol(&a, &b).unwrap();
        prop_assert!(is_upper_triangular(&u));
        prop_assert!((0..n).all(|i| u[(i, i)] >= 0.0));
        let bbt = &b * b.transpose();
        let p = &u * u.transpose();
        prop_assert!(lyap_residual(&a, &p, &bbt) <= 1e-9, "residual");
        let p_ref = lyap(&a, &bbt).unwrap();
        prop_assert!(rel_fro(&p, &p_ref) <= 1e-8, "UUᵀ vs lyap: {:e}", rel_fro(&p, &p_ref));
    }

    #[test]
    fn prop_sylvester_residual(seed in any::<u64>(), m in 1usize..12, n in 1usize..12) {
        let mut rng = StdRng::seed_from_u64(seed);
        let a = random_matrix(&mut rng, m, m) + DMatrix::identity(m, m) * 3.0;
        let b = random_matrix(&mut rng, n, n) + DMatrix::identity(n, n) * 1.5;
        let c = random_matrix(&mut rng, m, n);
        let x = sylvester(&a, &b, &c).unwrap();
        let (ax, xb) = (&a * &x, &x * &b);
        let res = (&ax + &xb - &c).norm() / (ax.norm() + xb.norm() + c.norm());
        prop_assert!(res <= 1e-12, "residual {res:e}");
    }

    #[test]
    fn prop_ordered_schur_invariants(seed in any::<u64>(), n in 1usize..24, cut in -1.0f64..1.0) {
        let mut rng = StdRng::seed_from_u64(seed);
        let a = random_matrix(&mut rng, n, n) * 2.0;
        check_ordered(&a, |l| l.re < cut);
        check_ordered(&a, |l| l.im.abs() > 0.5);
    }
}
