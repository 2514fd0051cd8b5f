//! Tustin and zero-order-hold discretization: against python-control's `c2d(method='tustin')`
//! (`reference/c2d`, compared through frequency responses, never matrices), against closed
//! forms and sampled continuous responses, and stepped with `DiscreteState`.

// An integration-test crate: a failed unwrap is a failed test with its location.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use teleop_synth::discretize::tustin::tustin;
use teleop_synth::discretize::zoh::{expm, zoh};
use teleop_synth::linalg::eig::eigenvalues;
use teleop_synth::norms::freqresp::{freqresp, logspace};
use teleop_synth::{DSs, DiscreteState, NumericsError, Ss};

const PI: f64 = std::f64::consts::PI;

/// A random stable system: entries uniform in [−1, 1], A shifted so that its rightmost pole
/// has real part −`margin`.
fn random_stable(seed: u64, n: usize, m: usize, p: usize, margin: f64) -> Ss {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut r =
        |rows: usize, cols: usize| DMatrix::from_fn(rows, cols, |_, _| rng.gen_range(-1.0..1.0));
    let a0 = r(n, n);
    let (b, c, d) = (r(n, m), r(p, n), r(p, m));
    let alpha = eigenvalues(&a0)
        .unwrap()
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max);
    Ss::new(a0 - DMatrix::identity(n, n) * (alpha + margin), b, c, d).unwrap()
}

fn rel_matrix(a: &DMatrix<Complex64>, b: &DMatrix<Complex64>) -> f64 {
    (a - b).norm() / b.norm().max(1e-300)
}

fn fixture_discrete(fx: &serde_json::Value) -> DSs {
    let s = common::system(&fx["discrete"]);
    let (a, b, c, d) = s.into_parts();
    DSs::new_discrete(a, b, c, d, fx["ts"].as_f64().unwrap()).unwrap()
}

// ---------------------------------------------------------------- Tustin

#[test]
fn tustin_matches_python_control_c2d() {
    for (name, fx) in common::fixtures("c2d") {
        let sys = common::system(&fx["system"]);
        let ts = fx["ts"].as_f64().unwrap();
        let prewarp = fx["prewarp_rad_s"].as_f64();
        let ours = tustin(&sys, ts, prewarp).unwrap();
        let theirs = fixture_discrete(&fx);
        assert_eq!(ours.ts_s(), ts);
        let w = logspace(-1.0, (0.95 * PI / ts).log10(), 40);
        for wk in w {
            let g = freqresp(&ours, wk).unwrap();
            let reference = freqresp(&theirs, wk).unwrap();
            assert!(rel_matrix(&g, &reference) < 1e-9, "{name}: ω = {wk}");
        }
        if let Some(w0) = prewarp {
            // Prewarping makes the discrete response exact at ω₀.
            let gd = freqresp(&ours, w0).unwrap();
            let gc = freqresp(&sys, w0).unwrap();
            assert!(
                rel_matrix(&gd, &gc) < 1e-9,
                "{name}: at the prewarp frequency"
            );
        }
    }
}

#[test]
fn tustin_maps_frequencies_by_the_bilinear_warp() {
    // Without prewarp, G_d(e^{jωTs}) = G_c(j (2/Ts) tan(ωTs/2)).
    let sys = random_stable(3, 5, 2, 2, 0.2);
    let ts = 0.1;
    let sysd = tustin(&sys, ts, None).unwrap();
    for wk in logspace(-2.0, (0.99 * PI / ts).log10(), 30) {
        let warped = 2.0 / ts * (wk * ts / 2.0).tan();
        let gd = freqresp(&sysd, wk).unwrap();
        let gc = freqresp(&sys, warped).unwrap();
        assert!(rel_matrix(&gd, &gc) < 1e-11, "ω = {wk}");
    }
}

#[test]
fn tustin_errors() {
    // A pole at s = 2/Ts makes I − A Ts/2 singular.
    let ts = 0.01;
    let sys = Ss::new(
        DMatrix::from_element(1, 1, 2.0 / ts),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::zeros(1, 1),
    )
    .unwrap();
    assert!(matches!(
        tustin(&sys, ts, None),
        Err(NumericsError::Singular(_))
    ));
    let ok = random_stable(1, 3, 1, 1, 0.5);
    for bad_ts in [0.0, -1.0, f64::NAN] {
        assert!(matches!(
            tustin(&ok, bad_ts, None),
            Err(NumericsError::InvalidArgument(_))
        ));
    }
    for w0 in [0.0, -5.0, PI / ts, f64::INFINITY] {
        assert!(matches!(
            tustin(&ok, ts, Some(w0)),
            Err(NumericsError::InvalidArgument(_))
        ));
    }
    let gain = Ss::gain(DMatrix::from_element(2, 1, 3.0), teleop_synth::Continuous).unwrap();
    let gd = tustin(&gain, ts, Some(10.0)).unwrap();
    assert_eq!((gd.nstates(), gd.d()), (0, gain.d()));
}

#[test]
fn tustin_system_stepped_reproduces_its_sinusoidal_steady_state() {
    // An LTI system driven by sin(θk) settles to |G(e^{jθ})| sin(θk + ∠G(e^{jθ})).
    let sys = random_stable(7, 4, 1, 2, 1.0);
    let ts = 0.01;
    let sysd = tustin(&sys, ts, Some(20.0)).unwrap();
    let w = 20.0;
    let g = freqresp(&sysd, w).unwrap();
    let mut state = DiscreteState::new(&sysd);
    let mut y = [0.0; 2];
    let theta = w * ts;
    let settle = 4000; // transients decay like e^{-t}, t = 40 s
    for k in 0..settle + 500 {
        let u = (theta * k as f64).sin();
        state.step(&sysd, &[u], &mut y).unwrap();
        if k >= settle {
            for (i, yi) in y.iter().enumerate() {
                let expected = (g[(i, 0)] * Complex64::from_polar(1.0, theta * k as f64)).im;
                assert!(
                    (yi - expected).abs() < 1e-9,
                    "k = {k}, output {i}: {yi} vs {expected}"
                );
            }
        }
    }
    // DC gain on a step: G_d(1) = G_c(0).
    state.reset();
    let dc = freqresp(&sys, 0.0).unwrap();
    for _ in 0..settle {
        state.step(&sysd, &[1.0], &mut y).unwrap();
    }
    for (i, yi) in y.iter().enumerate() {
        assert!((yi - dc[(i, 0)].re).abs() < 1e-9);
    }
}

// ---------------------------------------------------------------- matrix exponential and ZOH

#[test]
fn expm_matches_nalgebra_and_closed_forms() {
    // Norms from below θ₃ to far above θ₁₃, so every Padé degree and the squaring are used.
    for (seed, scale) in [
        (0, 1e-3),
        (1, 0.1),
        (2, 0.5),
        (3, 1.5),
        (4, 3.0),
        (5, 20.0),
        (6, 200.0),
    ] {
        let mut rng = StdRng::seed_from_u64(seed);
        let n = 6;
        let a = DMatrix::from_fn(n, n, |_, _| rng.gen_range(-1.0..1.0)) * (scale / n as f64);
        let ours = expm(&a).unwrap();
        let theirs = a.exp();
        assert!(
            (&ours - &theirs).norm() < 1e-12 * theirs.norm(),
            "scale {scale}"
        );
        // e^{A}e^{-A} = I.
        let prod = &ours * expm(&(-&a)).unwrap();
        let cond = ours.norm() * expm(&(-&a)).unwrap().norm();
        assert!(
            (prod - DMatrix::identity(n, n)).norm() < 1e-13 * cond,
            "scale {scale}"
        );
    }
    // A rotation: exp([[0, t], [−t, 0]]) = [[cos t, sin t], [−sin t, cos t]].
    let t = 12.5;
    let rot = expm(&DMatrix::from_row_slice(2, 2, &[0.0, t, -t, 0.0])).unwrap();
    let expected = DMatrix::from_row_slice(2, 2, &[t.cos(), t.sin(), -t.sin(), t.cos()]);
    assert!((rot - expected).norm() < 1e-13);
    assert!(matches!(
        expm(&DMatrix::from_element(2, 2, f64::NAN)),
        Err(NumericsError::NonFinite(_))
    ));
    assert!(matches!(
        expm(&DMatrix::zeros(2, 3)),
        Err(NumericsError::Dimension(_))
    ));
    assert_eq!(expm(&DMatrix::zeros(0, 0)).unwrap().nrows(), 0);
}

#[test]
fn zoh_of_a_first_order_lag_has_the_closed_form() {
    // k/(s + a) held: G_d(z) = (k/a)(1 − e^{−aTs})/(z − e^{−aTs}).
    let (a, k, ts) = (3.0_f64, 2.0_f64, 0.05_f64);
    let sys = Ss::new(
        DMatrix::from_element(1, 1, -a),
        DMatrix::from_element(1, 1, k),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::zeros(1, 1),
    )
    .unwrap();
    let sysd = zoh(&sys, ts).unwrap();
    let pole = (-a * ts).exp();
    for wk in logspace(-1.0, (PI / ts).log10(), 25) {
        let z = Complex64::from_polar(1.0, wk * ts);
        let expected = (k / a) * (1.0 - pole) / (z - pole);
        let g = freqresp(&sysd, wk).unwrap()[(0, 0)];
        assert!((g - expected).norm() < 1e-13 * expected.norm(), "ω = {wk}");
    }
}

/// The continuous step response at t: y = C ∫₀ᵗ e^{Aτ} dτ B + D, the integral read off
/// nalgebra's exponential of the augmented matrix `[[A, B], [0, 0]]·t` (Van Loan 1978), so no
/// `A⁻¹` enters. The earlier oracle, `C A⁻¹(e^{At} − I) B`, can lose `cond(A)·ε` on the random
/// systems whose `A` is ill-conditioned, the size of the rare miss once seen (1.05e-11 against
/// 1e-11, not reproduced in 3000 cases since); with this one 3000 cases pass too.
fn continuous_step(sys: &Ss, t: f64) -> DMatrix<f64> {
    let (n, m) = (sys.nstates(), sys.ninputs());
    let mut aug = DMatrix::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(sys.a());
    aug.view_mut((0, n), (n, m)).copy_from(sys.b());
    let e = (aug * t).exp();
    sys.c() * e.view((0, n), (n, m)) + sys.d()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn zoh_step_response_samples_the_continuous_one(seed in any::<u64>(), n in 1usize..8, m in 1usize..3, p in 1usize..3, ts in 0.01f64..0.5) {
        let sys = random_stable(seed, n, m, p, 0.5);
        let sysd = zoh(&sys, ts).unwrap();
        for j in 0..m {
            // A step on input j: the held input is exactly the step, so the samples agree.
            let mut state = DiscreteState::new(&sysd);
            let mut u = vec![0.0; m];
            u[j] = 1.0;
            let mut y = vec![0.0; p];
            for k in 0..40 {
                let expected = continuous_step(&sys, k as f64 * ts);
                state.step(&sysd, &u, &mut y).unwrap();
                let yv = DVector::from_column_slice(&y);
                let scale = expected.column(j).norm().max(sys.d().norm()).max(1.0);
                prop_assert!((yv - expected.column(j)).norm() < 1e-11 * scale, "k = {k}");
            }
        }
        // DC gain is preserved: G_d(1) = G_c(0).
        let gd = freqresp(&sysd, 0.0).unwrap();
        let gc = freqresp(&sys, 0.0).unwrap();
        prop_assert!(rel_matrix(&gd, &gc) < 1e-11);
    }
}

#[test]
fn zoh_errors_and_static_gain() {
    let sys = random_stable(2, 3, 1, 1, 0.5);
    assert!(matches!(
        zoh(&sys, 0.0),
        Err(NumericsError::InvalidArgument(_))
    ));
    let gain = Ss::gain(DMatrix::from_element(1, 2, -1.5), teleop_synth::Continuous).unwrap();
    let gd = zoh(&gain, 0.1).unwrap();
    assert_eq!((gd.nstates(), gd.d()), (0, gain.d()));
}
