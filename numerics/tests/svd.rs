//! The crate's one SVD boundary (`linalg::svd`, issue 15 §5): its backward-error check passes on
//! random matrices of the sizes the crate meets and fails on a corrupted factorization; its rank
//! rule finds the rank of constructed rank-deficient products `X·Yᵀ`; its edge cases (empty,
//! zero, 1×1, tall, wide, NaN) give answers or clear errors, never panics; the iteration cap is
//! far above what convergence needs; and the closed-form σ̄ of freqresp agrees with it.

// Test code: a failed unwrap is a failed test with a location (see clippy.toml).
#![allow(clippy::unwrap_used)]

use nalgebra::DMatrix;
use num_complex::Complex64;
use proptest::prelude::*;
use teleop_numerics::linalg::jacobi_svd::jacobi_svd;
use teleop_numerics::linalg::svd::{
    backward_error_bound, check_backward_error, check_singular_values, default_rank_rtol,
    is_full_rank, max_sweeps, numerical_rank, rcond, singular_values, svd,
};
use teleop_numerics::norms::freqresp::largest_singular_value;
use teleop_numerics::NumericsError;

/// A matrix from a flat list of entries in [-1, 1] (column-major).
fn real(m: usize, n: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(m, n, |i, j| v[(i + j * m) % v.len()])
}

fn complex(m: usize, n: usize, v: &[f64]) -> DMatrix<Complex64> {
    let l = v.len();
    DMatrix::from_fn(m, n, |i, j| {
        let k = 2 * (i + j * m);
        Complex64::new(v[k % l], v[(k + 1) % l])
    })
}

fn entries() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-1.0f64..1.0, 64..128)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The sizes of the crate's SVDs: D12/D21 and the loop matrices (a few rows), PBH matrices
    /// and staircase blocks (up to a few dozen), gramian products (the order, up to ~40).
    #[test]
    fn backward_error_check_passes_on_random_real_matrices(
        m in 1usize..40, n in 1usize..40, v in entries(), scale_exp in -20i32..20,
    ) {
        let a = real(m, n, &v) * 10f64.powi(scale_exp);
        let f = svd(&a, "random").unwrap();
        let sv = f.singular_values.as_slice();
        prop_assert!(sv.windows(2).all(|w| w[0] >= w[1]), "not descending: {sv:?}");
        prop_assert!(check_backward_error(&a, &f, "random").is_ok());
        let s = singular_values(&a, "random").unwrap();
        prop_assert!(check_singular_values(&a, &s, "random").is_ok());
        for (x, y) in s.iter().zip(f.singular_values.iter()) {
            prop_assert!((x - y).abs() <= 1e-13 * s[0], "{x} vs {y}");
        }
    }

    #[test]
    fn backward_error_check_passes_on_random_complex_matrices(
        m in 1usize..20, n in 1usize..20, v in entries(),
    ) {
        let a = complex(m, n, &v);
        let f = svd(&a, "random").unwrap();
        prop_assert!(check_backward_error(&a, &f, "random").is_ok());
        prop_assert!(singular_values(&a, "random").is_ok());
    }

    /// A factorization off by more than the bound is refused, whichever factor is wrong.
    #[test]
    fn backward_error_check_fails_on_a_corrupted_factorization(
        m in 2usize..30, n in 2usize..30, v in entries(), which in 0usize..3,
    ) {
        let a = real(m, n, &v);
        let mut f = svd(&a, "random").unwrap();
        // 100 times the bound, relative to ‖A‖_F ≥ σ₁.
        let kick = 100.0 * backward_error_bound(m, n) * a.norm();
        match which {
            0 => f.singular_values[0] += kick,
            1 => f.u[(0, 0)] += kick / f.singular_values[0],
            _ => f.v_t[(0, n - 1)] -= kick / f.singular_values[0],
        }
        let err = check_backward_error(&a, &f, "corrupted").unwrap_err();
        prop_assert!(matches!(err, NumericsError::NoConvergence { .. }), "{err}");
        prop_assert!(err.to_string().contains("corrupted"), "{err}");
    }

    /// Σσᵢ² = ‖A‖_F²: a singular value dropped or doubled is refused.
    #[test]
    fn singular_value_invariant_fails_on_wrong_values(
        m in 2usize..30, n in 2usize..30, v in entries(),
    ) {
        let a = real(m, n, &v);
        let mut s = singular_values(&a, "random").unwrap();
        s[0] *= 1.0 + 1e-6;
        prop_assert!(check_singular_values(&a, &s, "wrong").is_err());
    }

    /// `A = X·Yᵀ` with X m×r, Y n×r of full column rank has rank r by the default rule.
    #[test]
    fn rank_of_a_constructed_product_is_found(
        m in 1usize..30, n in 1usize..30, r in 0usize..30, v in entries(), w in entries(),
    ) {
        let r = r.min(m).min(n);
        let x = real(m, r, &v);
        let y = real(n, r, &w);
        // Random X, Y are of full column rank almost surely; skip the rare near-deficient one.
        let (sx, sy) = (singular_values(&x, "X").unwrap(), singular_values(&y, "Y").unwrap());
        prop_assume!(r == 0 || (rcond(sx.as_slice()) > 1e-6 && rcond(sy.as_slice()) > 1e-6));
        let a = &x * y.transpose();
        let s = singular_values(&a, "X·Yᵀ").unwrap();
        prop_assert_eq!(numerical_rank(s.as_slice(), default_rank_rtol(m, n)).unwrap(), r);
        let full = is_full_rank(s.as_slice(), default_rank_rtol(m, n)).unwrap();
        prop_assert_eq!(full, r == m.min(n));
    }

    /// freqresp's closed form for two rows or columns agrees with the shared SVD.
    #[test]
    fn closed_form_sigma_max_agrees_with_the_svd(
        k in 1usize..12, tall in any::<bool>(), v in entries(),
    ) {
        let g = if tall { complex(k, 2, &v) } else { complex(2, k, &v) };
        let closed = largest_singular_value(&g).unwrap();
        let s = singular_values(&g, "G").unwrap();
        prop_assert!((closed - s[0]).abs() <= 1e-13 * s[0], "{closed} vs {}", s[0]);
    }
}

#[test]
fn empty_zero_and_scalar_matrices() {
    let empty = DMatrix::<f64>::zeros(3, 0);
    assert_eq!(singular_values(&empty, "empty").unwrap().len(), 0);
    let f = svd(&empty, "empty").unwrap();
    assert_eq!((f.u.shape(), f.v_t.shape()), ((3, 0), (0, 0)));
    assert!(is_full_rank(&[], 0.1).unwrap());

    let zero = DMatrix::<f64>::zeros(4, 3);
    let s = singular_values(&zero, "zero").unwrap();
    assert!(s.iter().all(|x| *x == 0.0));
    assert_eq!(
        numerical_rank(s.as_slice(), default_rank_rtol(4, 3)).unwrap(),
        0
    );
    let f = svd(&zero, "zero").unwrap();
    assert!(check_backward_error(&zero, &f, "zero").is_ok());
    assert_eq!(rcond(s.as_slice()), 0.0);

    let one = DMatrix::from_element(1, 1, -3.0);
    let f = svd(&one, "scalar").unwrap();
    assert_eq!(f.singular_values[0], 3.0);
    assert_eq!(
        numerical_rank(f.singular_values.as_slice(), 0.0).unwrap(),
        1
    );
}

#[test]
fn tall_and_wide_have_min_dimension_values_and_the_same_rank() {
    let v: Vec<f64> = (0..40).map(|i| (f64::from(i) * 0.7).sin()).collect();
    let tall = real(7, 3, &v);
    let wide = tall.transpose();
    let (st, sw) = (
        singular_values(&tall, "tall").unwrap(),
        singular_values(&wide, "wide").unwrap(),
    );
    assert_eq!((st.len(), sw.len()), (3, 3));
    for (a, b) in st.iter().zip(sw.iter()) {
        assert!((a - b).abs() <= 1e-14 * st[0]);
    }
    let (ft, fw) = (svd(&tall, "tall").unwrap(), svd(&wide, "wide").unwrap());
    assert_eq!((ft.u.shape(), ft.v_t.shape()), ((7, 3), (3, 3)));
    assert_eq!((fw.u.shape(), fw.v_t.shape()), ((3, 3), (3, 7)));
}

#[test]
fn non_finite_input_is_a_clear_error_naming_the_context() {
    for bad in [f64::NAN, f64::INFINITY] {
        let mut a = DMatrix::from_element(3, 3, 1.0);
        a[(1, 2)] = bad;
        for err in [
            singular_values(&a, "the test matrix").unwrap_err(),
            svd(&a, "the test matrix").unwrap_err(),
        ] {
            assert!(matches!(err, NumericsError::NonFinite(_)), "{err}");
            assert!(err.to_string().contains("the test matrix[1][2]"), "{err}");
        }
    }
    let mut g = DMatrix::from_element(3, 3, Complex64::new(1.0, 0.0));
    g[(0, 0)] = Complex64::new(0.0, f64::NAN);
    assert!(matches!(
        singular_values(&g, "G").unwrap_err(),
        NumericsError::NonFinite(_)
    ));
    assert!(matches!(
        numerical_rank(&[1.0, f64::NAN], 1e-8).unwrap_err(),
        NumericsError::NonFinite(_)
    ));
    assert!(matches!(
        numerical_rank(&[1.0, -0.5], 1e-8).unwrap_err(),
        NumericsError::NonFinite(_)
    ));
    for tol in [-1e-8, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            numerical_rank(&[1.0], tol).unwrap_err(),
            NumericsError::InvalidArgument(_)
        ));
    }
}

#[test]
fn threshold_is_strict_and_relative() {
    // σᵢ > rtol·σ_max, strictly: a value exactly at the threshold does not count.
    assert_eq!(numerical_rank(&[2.0, 1.0], 0.5).unwrap(), 1);
    assert_eq!(numerical_rank(&[2.0, 1.0 + 1e-12], 0.5).unwrap(), 2);
    // Relative: scaling all values changes nothing, down to subnormal ones.
    assert_eq!(numerical_rank(&[2e-300, 1e-300], 0.4).unwrap(), 2);
    assert_eq!(numerical_rank(&[0.0, 0.0], 0.0).unwrap(), 0);
    assert_eq!(default_rank_rtol(3, 7), 7.0 * f64::EPSILON);
    assert_eq!(default_rank_rtol(0, 0), f64::EPSILON);
}

/// The cap counts nalgebra's sweeps; on random and graded matrices of up to 60 columns the
/// fewest sweeps that converge stay below a tenth of it. (Tests may call nalgebra directly: the
/// boundary is for the library's code.)
#[test]
fn cap_is_far_above_the_sweeps_convergence_needs() {
    let sweeps_needed = |a: &DMatrix<f64>| {
        let (mut lo, mut hi) = (1usize, max_sweeps(a.nrows(), a.ncols()));
        assert!(nalgebra::SVD::try_new(a.clone(), true, true, 5.0 * f64::EPSILON, hi).is_some());
        while lo < hi {
            let mid = (lo + hi) / 2;
            if nalgebra::SVD::try_new(a.clone(), true, true, 5.0 * f64::EPSILON, mid).is_some() {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        lo
    };
    let v: Vec<f64> = (0..9000).map(|i| (f64::from(i) * 1.618).sin()).collect();
    for k in [4, 10, 20, 40, 60] {
        for graded in [false, true] {
            let mut a = real(k + 3, k, &v);
            if graded {
                for j in 0..k {
                    a.column_mut(j).scale_mut(10f64.powi(-(j as i32) % 16));
                }
            }
            let need = sweeps_needed(&a);
            assert!(
                need * 10 <= max_sweeps(k + 3, k),
                "{k}: {need} sweeps of {}",
                max_sweeps(k + 3, k)
            );
        }
    }
}

/// The entries of a 17×26 matrix (repeated column-major, as `real` builds it) on which nalgebra's
/// Golub–Kahan SVD returned a wrong factorization of `A`, `Aᴴ` and `A` with its columns
/// reversed alike (‖A − UΣVᴴ‖_F = 1.77; found by the corrupted-factorization property test).
const DEFEATS_GOLUB_KAHAN: [f64; 68] = [
    0.41332485125203394,
    0.28217432957467714,
    -0.33816022528957235,
    -0.7817584372668145,
    -0.6366679689681078,
    0.08837910660466247,
    -0.18161199546581516,
    0.005476417860455094,
    0.5752881535162857,
    -0.31993440677215823,
    -0.35644140441479083,
    0.8226204069823542,
    -0.23849206821615077,
    0.16116161766400805,
    -0.43741806992123533,
    -0.702522268493439,
    -0.8651995230424685,
    -0.3080155345938812,
    -0.1292688212708203,
    0.8117626857330098,
    -0.27945417191934685,
    -0.5029949311753286,
    -0.12638994108819715,
    -0.2803648276472952,
    0.275015615897915,
    0.547058140623718,
    0.40240182465635765,
    0.429194465843022,
    -0.25668296737633567,
    -0.039010000306859485,
    -0.12808144866207727,
    0.0,
    -0.29821916981088387,
    -0.8393945305015226,
    -0.7752590899598811,
    -0.9677397055597573,
    0.7446626299508077,
    0.0,
    -0.30655585067167457,
    0.5406449019939806,
    0.3874809998158933,
    0.8762565061935881,
    0.9624893185034714,
    -0.01908022843421013,
    -0.37458288090027847,
    -0.7371177042149032,
    -0.7972035254857317,
    -0.30161915541882206,
    -0.4624727212033141,
    0.6055391287392449,
    0.6132070585401613,
    0.14292986508764638,
    -0.1516973211370901,
    0.6528933058033827,
    -0.19355590218943755,
    0.0691391149164661,
    -0.9798739763681764,
    -0.664065782482569,
    0.5110810611822358,
    0.7294360018160592,
    0.8786800825158072,
    0.09669524946578671,
    -0.6960369234797259,
    0.5854358290074901,
    0.6673928943636057,
    0.020072544408634926,
    0.7769120281685248,
    -0.9954046513039915,
];

/// That matrix now factors (the one-sided Jacobi fallback), to the backward-error bound, with
/// orthonormal factors, and its singular values agree with the invariant.
#[test]
fn a_matrix_that_defeats_golub_kahan_factors_by_jacobi() {
    let a = real(17, 26, &DEFEATS_GOLUB_KAHAN);
    let f = svd(&a, "regression").unwrap();
    check_backward_error(&a, &f, "regression").unwrap();
    let k = f.singular_values.len();
    assert_eq!((f.u.shape(), f.v_t.shape()), ((17, k), (k, 26)));
    let eye = DMatrix::<f64>::identity(k, k);
    assert!((f.u.transpose() * &f.u - &eye).norm() < 1e-12);
    assert!((&f.v_t * f.v_t.transpose() - &eye).norm() < 1e-12);
    let s = singular_values(&a, "regression").unwrap();
    check_singular_values(&a, &s, "regression").unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// One-sided Jacobi alone, against nalgebra's values where nalgebra's factorization passes
    /// its check: the same singular values (to 1e-12 σ₁), the backward-error bound, orthonormal
    /// factors — tall, wide, rank-deficient (repeating entries), real and complex.
    #[test]
    fn jacobi_agrees_with_golub_kahan(m in 1usize..25, n in 1usize..25, v in entries(), cplx in any::<bool>()) {
        fn check<T: nalgebra::ComplexField<RealField = f64>>(a: &DMatrix<T>) -> Result<(), TestCaseError> {
            let j = jacobi_svd(a, "jacobi").unwrap();
            prop_assert!(check_backward_error(a, &j, "jacobi").is_ok());
            let k = j.singular_values.len();
            let eye = DMatrix::<T>::identity(k, k);
            prop_assert!((j.u.adjoint() * &j.u - &eye).norm() < 1e-11, "UᴴU");
            prop_assert!((&j.v_t * j.v_t.adjoint() - &eye).norm() < 1e-11, "VᴴV");
            let s = singular_values(a, "jacobi").unwrap();
            let sv = j.singular_values.as_slice();
            prop_assert!(sv.windows(2).all(|w| w[0] >= w[1]), "not descending: {sv:?}");
            for (x, y) in s.iter().zip(sv) {
                prop_assert!((x - y).abs() <= 1e-12 * s[0].max(1.0), "{x} vs {y}");
            }
            Ok(())
        }
        if cplx {
            check(&complex(m, n, &v))?;
        } else {
            check(&real(m, n, &v))?;
        }
    }
}
