//! Frequency response, H∞ norm and Padé delay approximants, against the reference fixtures
//! (`reference/hinfnorm`: SLICOT AB13DD; `reference/pade`: python-control `pade`) and against
//! invariants on random stable systems.

// An integration-test crate: a failed unwrap is a failed test with its location.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use nalgebra::DMatrix;
use num_complex::Complex64;
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use teleop_synth::delay::pade::{pade, pade_ss};
use teleop_synth::discretize::tustin::tustin;
use teleop_synth::linalg::eig::eigenvalues;
use teleop_synth::norms::freqresp::{freqresp, freqresp_grid, logspace, sigma_grid, sigma_max};
use teleop_synth::norms::hinf::{hinf_norm, hinf_norm_discrete, DEFAULT_REL_TOL};
use teleop_synth::{DSs, NumericsError, Ss, StateSpace, SynthError, TimeDomain};

/// A random stable system: entries uniform in [−1, 1] (D's scaled by `d_scale`), A shifted so
/// that its rightmost pole has real part −`margin`.
fn random_stable(seed: u64, n: usize, m: usize, p: usize, d_scale: f64, margin: f64) -> Ss {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut r =
        |rows: usize, cols: usize| DMatrix::from_fn(rows, cols, |_, _| rng.gen_range(-1.0..1.0));
    let a0 = r(n, n);
    let b = r(n, m);
    let c = r(p, n);
    let d = r(p, m) * d_scale;
    let alpha = eigenvalues(&a0)
        .unwrap()
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max);
    let a = a0 - DMatrix::identity(n, n) * (alpha + margin);
    Ss::new(a, b, c, d).unwrap()
}

/// Damped modes (ζ ∈ [0.02, 0.5], ω ∈ [0.1, 10] rad/s, and one real pole for odd n) in a
/// random orthogonal basis: resonant peaks away from the pole-based starting candidates.
fn random_modal(seed: u64, n: usize, m: usize, p: usize, with_d: bool) -> Ss {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut modal = DMatrix::zeros(n, n);
    for k in (0..n.saturating_sub(1)).step_by(2) {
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
    let (b, c) = (r(n, m), r(p, n));
    let d = if with_d {
        r(p, m)
    } else {
        DMatrix::zeros(p, m)
    };
    Ss::new(&q * modal * q.transpose(), b, c, d).unwrap()
}

/// G at the complex point `s` by a dense complex LU (independent of the Hessenberg path).
fn dense_response<T: TimeDomain>(sys: &StateSpace<T>, s: Complex64) -> DMatrix<Complex64> {
    let n = sys.nstates();
    let cplx = |m: &DMatrix<f64>| m.map(|v| Complex64::new(v, 0.0));
    let shifted = DMatrix::<Complex64>::identity(n, n) * s - cplx(sys.a());
    let x = shifted.lu().solve(&cplx(sys.b())).unwrap();
    cplx(sys.c()) * x + cplx(sys.d())
}

fn rel_matrix(a: &DMatrix<Complex64>, b: &DMatrix<Complex64>) -> f64 {
    (a - b).norm() / b.norm().max(1e-300)
}

fn svd_max(g: &DMatrix<Complex64>) -> f64 {
    g.clone().svd(false, false).singular_values.max()
}

// ---------------------------------------------------------------- frequency response

#[test]
fn freqresp_matches_dense_solve_continuous_and_discrete() {
    for seed in 0..6 {
        let sys = random_stable(seed, 3 + 2 * seed as usize, 2, 3, 1.0, 0.1);
        let w = logspace(-2.0, 2.0, 25);
        let grid = freqresp_grid(&sys, &w).unwrap();
        for (wk, g) in w.iter().zip(&grid) {
            let reference = dense_response(&sys, Complex64::new(0.0, *wk));
            assert!(rel_matrix(g, &reference) < 1e-11, "seed {seed}, ω = {wk}");
            assert!(rel_matrix(&freqresp(&sys, *wk).unwrap(), &reference) < 1e-11);
        }
        let ts = 0.05;
        let (a, b, c, d) = sys.clone().into_parts();
        // Any matrices make a discrete system; scale A inside the unit disk for realism.
        let sysd = DSs::new_discrete(a * 0.1, b, c, d, ts).unwrap();
        for wk in logspace(-1.0, (std::f64::consts::PI / ts).log10(), 20) {
            let z = Complex64::from_polar(1.0, wk * ts);
            let g = freqresp(&sysd, wk).unwrap();
            assert!(
                rel_matrix(&g, &dense_response(&sysd, z)) < 1e-11,
                "discrete ω = {wk}"
            );
        }
    }
}

#[test]
fn freqresp_of_static_gain_is_d() {
    let d = DMatrix::from_row_slice(2, 3, &[1.0, -2.0, 0.5, 0.0, 3.0, 4.0]);
    let sys = Ss::gain(d.clone(), teleop_synth::Continuous).unwrap();
    for w in [0.0, 1.0, 1e6] {
        let g = freqresp(&sys, w).unwrap();
        assert_eq!(g, d.map(|v| Complex64::new(v, 0.0)));
    }
    let s = sigma_grid(&sys, &[0.0, 10.0]).unwrap();
    let expected = svd_max(&d.map(|v| Complex64::new(v, 0.0)));
    assert!(s.iter().all(|v| (v - expected).abs() < 1e-14 * expected));
}

#[test]
fn frequency_at_a_pole_is_singular_not_nan() {
    let osc = Ss::new(
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]),
        DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
        DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
        DMatrix::zeros(1, 1),
    )
    .unwrap();
    assert!(matches!(
        freqresp(&osc, 1.0),
        Err(NumericsError::Singular(_))
    ));
    assert!(matches!(
        sigma_max(&osc, -1.0),
        Err(NumericsError::Singular(_))
    ));
    assert!(freqresp(&osc, 0.5).unwrap()[(0, 0)].re.is_finite());
    let integrator = Ss::new(
        DMatrix::zeros(1, 1),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::zeros(1, 1),
    )
    .unwrap();
    assert!(matches!(
        freqresp(&integrator, 0.0),
        Err(NumericsError::Singular(_))
    ));
    let accumulator = DSs::new_discrete(
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::zeros(1, 1),
        0.01,
    )
    .unwrap();
    assert!(matches!(
        freqresp(&accumulator, 0.0),
        Err(NumericsError::Singular(_))
    ));
    assert!(matches!(
        freqresp(&osc, f64::NAN),
        Err(NumericsError::NonFinite(_))
    ));
}

#[test]
fn sigma_grid_is_the_largest_singular_value_of_the_response() {
    let sys = random_stable(11, 8, 3, 2, 1.0, 0.2);
    let w = logspace(-1.0, 1.5, 30);
    let sig = sigma_grid(&sys, &w).unwrap();
    for (wk, s) in w.iter().zip(&sig) {
        let reference = svd_max(&dense_response(&sys, Complex64::new(0.0, *wk)));
        assert!(common::rel(*s, reference) < 1e-11);
        assert!(common::rel(sigma_max(&sys, *wk).unwrap(), reference) < 1e-11);
    }
}

#[test]
fn logspace_endpoints_and_spacing() {
    assert!(logspace(0.0, 1.0, 0).is_empty());
    assert_eq!(logspace(2.0, 5.0, 1), vec![100.0]);
    let w = logspace(-1.0, 2.0, 4);
    let expected = [0.1, 1.0, 10.0, 100.0];
    for (a, b) in w.iter().zip(expected) {
        assert!(common::rel(*a, b) < 1e-14);
    }
}

// ---------------------------------------------------------------- H∞ norm

#[test]
fn hinf_norm_matches_slicot_ab13dd() {
    for (name, fx) in common::fixtures("hinfnorm") {
        let sys = common::system(&fx["system"]);
        let expected = fx["hinf_norm"].as_f64().unwrap();
        let expected_peak = fx["peak_frequency_rad_s"].as_f64().unwrap();
        let r = hinf_norm(&sys, DEFAULT_REL_TOL).unwrap();
        assert!(
            common::rel(r.norm, expected) < 1e-6,
            "{name}: {} vs {expected}",
            r.norm
        );
        // σ̄ at our peak reaches the norm, and so does σ̄ at SLICOT's peak.
        let at_peak = sigma_max(&sys, r.peak_frequency_rad_s).unwrap();
        assert!(
            common::rel(at_peak, r.norm) < 1e-6,
            "{name}: σ̄(peak) = {at_peak}"
        );
        let at_ref_peak = sigma_max(&sys, expected_peak).unwrap();
        assert!(common::rel(at_ref_peak, r.norm) < 1e-6, "{name}");
        // Peaks can be flat, so frequencies are compared loosely.
        let dw = (r.peak_frequency_rad_s - expected_peak).abs();
        assert!(
            dw <= 1e-2 * expected_peak.max(1.0),
            "{name}: peak {} vs {expected_peak}",
            r.peak_frequency_rad_s
        );
    }
}

/// max σ̄ over a dense logarithmic grid, then refined by golden-section search around the best
/// grid point (a lower bound on the norm that approaches it).
fn refined_grid_max(sys: &Ss) -> f64 {
    let w = logspace(-3.0, 3.0, 3000);
    let s = sigma_grid(sys, &w).unwrap();
    let (k, mut best) =
        s.iter()
            .copied()
            .enumerate()
            .fold((0, 0.0), |b, (i, v)| if v > b.1 { (i, v) } else { b });
    let (mut lo, mut hi) = (
        if k == 0 { 0.0 } else { w[k - 1] },
        w[(k + 1).min(w.len() - 1)],
    );
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..80 {
        let (x1, x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        let (f1, f2) = (sigma_max(sys, x1).unwrap(), sigma_max(sys, x2).unwrap());
        best = best.max(f1).max(f2);
        if f1 > f2 {
            hi = x2;
        } else {
            lo = x1;
        }
    }
    best.max(sigma_max(sys, 0.0).unwrap())
}

/// The invariants every H∞ norm must satisfy against σ̄ sampled independently.
fn check_hinf_against_sampling(sys: &Ss, seed: u64) -> Result<(), TestCaseError> {
    let r = hinf_norm(sys, 1e-10).unwrap();
    let mut rng = StdRng::seed_from_u64(seed ^ 0x5eed);
    for _ in 0..50 {
        let w = 10f64.powf(rng.gen_range(-3.0..3.0));
        let s = sigma_max(sys, w).unwrap();
        prop_assert!(r.norm >= s * (1.0 - 1e-8), "norm {} < σ̄({w}) = {s}", r.norm);
    }
    let grid = refined_grid_max(sys);
    prop_assert!(r.norm >= grid * (1.0 - 1e-8));
    // The grid search cannot see a supremum approached only at ω → ∞.
    if r.peak_frequency_rad_s.is_finite() {
        prop_assert!(
            r.norm <= grid * (1.0 + 1e-6),
            "norm {} vs refined grid {grid}",
            r.norm
        );
    }
    let at_peak = if r.peak_frequency_rad_s.is_finite() {
        sigma_max(sys, r.peak_frequency_rad_s).unwrap()
    } else {
        sys.d().clone().svd(false, false).singular_values.max()
    };
    prop_assert!(common::rel(at_peak, r.norm) < 1e-9);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    #[test]
    fn hinf_norm_bounds_sigma_and_is_reached(seed in any::<u64>(), n in 1usize..12, m in 1usize..4, p in 1usize..4, d_scale in prop_oneof![Just(0.0), Just(1.0), Just(3.0)]) {
        // d_scale = 3 makes σ̄(D) often the best starting candidate, the ill-conditioned case.
        check_hinf_against_sampling(&random_stable(seed, n, m, p, d_scale, 0.3), seed)?;
    }

    #[test]
    fn hinf_norm_of_resonant_systems_bounds_sigma_and_is_reached(seed in any::<u64>(), n in 2usize..16, m in 1usize..4, p in 1usize..4, with_d in any::<bool>()) {
        check_hinf_against_sampling(&random_modal(seed, n, m, p, with_d), seed)?;
    }
}

#[test]
fn hinf_norm_when_feedthrough_dominates_the_starting_candidates() {
    // Found by the property test: real poles only, σ̄(D) = 0.8076 above σ̄(0) = 0.755, while the
    // peak is 0.96 near ω = 0.7. At γ just above σ̄(D) the Hamiltonian is so ill-conditioned that
    // the crossing near ω = 0.2 came out as a real pair ±0.35; the screening test at
    // (1 + 10⁻³)·σ̄(D) must find it.
    let sys = Ss::new(
        DMatrix::from_column_slice(
            2,
            2,
            &[
                -0.6078757146487461,
                0.42728681134188795,
                0.5806106082146796,
                -1.105803262847043,
            ],
        ),
        DMatrix::from_column_slice(2, 1, &[0.6618372787883939, -0.7008171254303344]),
        DMatrix::from_column_slice(
            3,
            2,
            &[
                -0.31682888491770855,
                -0.023936369090348464,
                -0.5458180233113459,
                -0.3102986790046054,
                0.7575275391174952,
                -0.7531974984787415,
            ],
        ),
        DMatrix::from_column_slice(
            3,
            1,
            &[0.7650646047555965, -0.1440672566372454, 0.21496972367403044],
        ),
    )
    .unwrap();
    let r = hinf_norm(&sys, 1e-10).unwrap();
    let grid = refined_grid_max(&sys);
    assert!(
        r.norm >= grid * (1.0 - 1e-10) && r.norm <= grid * (1.0 + 1e-8),
        "{} vs {grid}",
        r.norm
    );
    assert!(common::rel(sigma_max(&sys, r.peak_frequency_rad_s).unwrap(), r.norm) < 1e-12);
}

#[test]
fn hinf_norm_of_a_resonance_is_its_peak() {
    // G = ω₀²/(s² + 2ζω₀ s + ω₀²): peak 1/(2ζ√(1−ζ²)) at ω₀√(1−2ζ²).
    let (w0, zeta) = (7.0_f64, 0.01_f64);
    let sys = Ss::new(
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w0 * w0, -2.0 * zeta * w0]),
        DMatrix::from_row_slice(2, 1, &[0.0, w0 * w0]),
        DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
        DMatrix::zeros(1, 1),
    )
    .unwrap();
    let r = hinf_norm(&sys, 1e-10).unwrap();
    let peak = 1.0 / (2.0 * zeta * (1.0 - zeta * zeta).sqrt());
    assert!(common::rel(r.norm, peak) < 1e-9, "{} vs {peak}", r.norm);
    assert!(
        common::rel(
            r.peak_frequency_rad_s,
            w0 * (1.0 - 2.0 * zeta * zeta).sqrt()
        ) < 1e-4
    );
}

#[test]
fn hinf_norm_reached_at_infinity_and_of_zero_and_static_systems() {
    // (s + 0.1)/(s + 1): |G| rises from 0.1 to 1 as ω → ∞.
    let sys = Ss::new(
        DMatrix::from_element(1, 1, -1.0),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::from_element(1, 1, -0.9),
        DMatrix::from_element(1, 1, 1.0),
    )
    .unwrap();
    for tol in [DEFAULT_REL_TOL, 1e-12, 1e-15] {
        let r = hinf_norm(&sys, tol).unwrap();
        assert!(
            common::rel(r.norm, 1.0) <= tol.max(1e-12),
            "tol {tol}: {}",
            r.norm
        );
        assert_eq!(r.peak_frequency_rad_s, f64::INFINITY);
    }

    let zero = Ss::new(
        DMatrix::from_element(1, 1, -1.0),
        DMatrix::zeros(1, 2),
        DMatrix::zeros(1, 1),
        DMatrix::zeros(1, 2),
    )
    .unwrap();
    assert_eq!(hinf_norm(&zero, DEFAULT_REL_TOL).unwrap().norm, 0.0);

    let gain = Ss::gain(
        DMatrix::from_row_slice(1, 2, &[3.0, 4.0]),
        teleop_synth::Continuous,
    )
    .unwrap();
    assert!(common::rel(hinf_norm(&gain, DEFAULT_REL_TOL).unwrap().norm, 5.0) < 1e-15);
}

#[test]
fn hinf_norm_rejects_unstable_systems_and_bad_tolerances() {
    let mk = |a: f64| {
        Ss::new(
            DMatrix::from_element(1, 1, a),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::zeros(1, 1),
        )
        .unwrap()
    };
    assert!(matches!(
        hinf_norm(&mk(0.5), DEFAULT_REL_TOL),
        Err(NumericsError::Unstable(_))
    ));
    assert!(matches!(
        hinf_norm(&mk(0.0), DEFAULT_REL_TOL),
        Err(NumericsError::Unstable(_))
    ));
    let osc = Ss::new(
        DMatrix::from_row_slice(2, 2, &[0.0, 2.0, -2.0, 0.0]),
        DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
        DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
        DMatrix::zeros(1, 1),
    )
    .unwrap();
    assert!(matches!(
        hinf_norm(&osc, DEFAULT_REL_TOL),
        Err(NumericsError::Unstable(_))
    ));
    for tol in [0.0, -1e-8, 1.0, f64::NAN] {
        assert!(matches!(
            hinf_norm(&mk(-1.0), tol),
            Err(NumericsError::InvalidArgument(_))
        ));
    }
    let unstable_d = DSs::new_discrete(
        DMatrix::from_element(1, 1, -1.0),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::zeros(1, 1),
        0.1,
    )
    .unwrap();
    assert!(matches!(
        hinf_norm_discrete(&unstable_d, DEFAULT_REL_TOL),
        Err(NumericsError::Unstable(_))
    ));
}

#[test]
fn discrete_hinf_norm_of_a_tustin_system_equals_the_continuous_norm() {
    // The bilinear transform maps the imaginary axis onto the unit circle, so the norm is
    // unchanged and the peak moves to ω_d = (2/Ts)·atan(ω_c·Ts/2).
    for seed in 0..8 {
        let sys = random_stable(100 + seed, 6, 2, 2, (seed % 2) as f64, 0.3);
        let ts = 0.2;
        let sysd = tustin(&sys, ts, None).unwrap();
        let rc = hinf_norm(&sys, 1e-10).unwrap();
        let rd = hinf_norm_discrete(&sysd, 1e-10).unwrap();
        assert!(
            common::rel(rd.norm, rc.norm) < 1e-8,
            "seed {seed}: {} vs {}",
            rd.norm,
            rc.norm
        );
        let at_peak = sigma_max(&sysd, rd.peak_frequency_rad_s).unwrap();
        assert!(common::rel(at_peak, rd.norm) < 1e-8);
        assert!(rd.peak_frequency_rad_s <= std::f64::consts::PI / ts * (1.0 + 1e-15));
        let mapped = 2.0 / ts * (rc.peak_frequency_rad_s * ts / 2.0).atan();
        assert!(
            (mapped - rd.peak_frequency_rad_s).abs() < 1e-3 * mapped.max(1.0),
            "seed {seed}"
        );
    }
}

// ---------------------------------------------------------------- Padé

#[test]
fn pade_coefficients_match_python_control() {
    // Each coefficient is compared relative to its own magnitude.
    for (name, fx) in common::fixtures("pade") {
        let t = fx["delay_s"].as_f64().unwrap();
        let order = fx["order"].as_u64().unwrap() as usize;
        let tf = pade(t, order).unwrap();
        for (what, ours, theirs) in [
            ("num", tf.num(), common::vector(&fx["num"])),
            ("den", tf.den(), common::vector(&fx["den"])),
        ] {
            assert_eq!(ours.len(), theirs.len(), "{name} {what}");
            for (k, (a, b)) in ours.iter().zip(&theirs).enumerate() {
                assert!(
                    common::rel(*a, *b) < 1e-10,
                    "{name} {what}[{k}]: {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn pade_arguments() {
    let unit = pade(0.0, 3).unwrap();
    assert_eq!((unit.num(), unit.den()), (&[1.0][..], &[1.0][..]));
    let unit_ss = pade_ss(0.0, 3).unwrap();
    assert_eq!((unit_ss.nstates(), unit_ss.d()[(0, 0)]), (0, 1.0));
    for (t, n) in [(-0.1, 2), (0.1, 0)] {
        assert!(matches!(pade(t, n), Err(SynthError::InvalidArgument(_))));
        assert!(matches!(pade_ss(t, n), Err(SynthError::InvalidArgument(_))));
    }
    for t in [f64::NAN, f64::INFINITY] {
        assert!(matches!(pade(t, 2), Err(SynthError::NonFinite(_))));
        assert!(matches!(pade_ss(t, 2), Err(SynthError::NonFinite(_))));
    }
}

#[test]
fn pade_ss_equals_pade_tf_and_is_all_pass() {
    for (t, n) in [
        (0.001, 1),
        (0.001, 3),
        (0.005, 2),
        (0.02, 5),
        (0.1, 4),
        (0.1, 6),
        (1.0, 8),
    ] {
        let tf = pade(t, n).unwrap();
        let ss = pade_ss(t, n).unwrap();
        assert_eq!(ss.nstates(), n);
        let w = logspace((0.01 / t).log10(), (100.0 / t).log10(), 40);
        for (wk, g) in w.iter().zip(freqresp_grid(&ss, &w).unwrap()) {
            let s = Complex64::new(0.0, *wk);
            let expected = tf.eval(s);
            assert!(
                (g[(0, 0)] - expected).norm() < 1e-10,
                "T={t}, n={n}, ω={wk}"
            );
            assert!((g[(0, 0)].norm() - 1.0).abs() < 1e-10);
        }
        assert!(eigenvalues(ss.a()).unwrap().iter().all(|l| l.re < 0.0));
    }
}

#[test]
fn pade_ss_stays_accurate_for_high_orders_and_long_delays() {
    // For ωT ≤ 1 the [n/n] approximant's phase error is below (ωT)^(2n+1)/((2n)!·(2n+1)!)-ish,
    // far below rounding for n ≥ 8: the realization must reproduce e^{-jωT} itself.
    for (t, n) in [(1.0, 8), (10.0, 12), (0.02, 20), (5.0, 30), (1e-3, 40)] {
        let ss = pade_ss(t, n).unwrap();
        let w = logspace((1e-3 / t).log10(), (1.0 / t).log10(), 30);
        for (wk, g) in w.iter().zip(freqresp_grid(&ss, &w).unwrap()) {
            let exact = Complex64::from_polar(1.0, -wk * t);
            assert!(
                (g[(0, 0)] - exact).norm() < 1e-10,
                "T={t}, n={n}, ω={wk}: {}",
                g[(0, 0)]
            );
        }
        let far = logspace((1.0 / t).log10(), (1e4 / t).log10(), 30);
        for g in freqresp_grid(&ss, &far).unwrap() {
            assert!((g[(0, 0)].norm() - 1.0).abs() < 1e-10, "T={t}, n={n}");
        }
        // Balanced lossless structure: A + Aᵀ + BBᵀ = 0 and C = −D Bᵀ (both Gramians = I).
        let (a, b, c, d) = ss.clone().into_parts();
        let lyap = &a + a.transpose() + &b * b.transpose();
        assert!(lyap.norm() < 1e-12 * a.norm());
        assert!((c + b.transpose() * d[(0, 0)]).norm() < 1e-14 * b.norm());
        assert!(hinf_norm(&ss, DEFAULT_REL_TOL)
            .map(|r| (r.norm - 1.0).abs() < 1e-7)
            .unwrap());
    }
}
