//! Balanced truncation against SLICOT AB09AD (`reference/balred`) and by invariants (Glover's
//! bound, balanced gramians, the unstable part kept exactly); the H2 norm against closed forms
//! and a sampled frequency integral.

// Helpers outside #[test] functions unwrap too: a failure there is a test failure.
#![allow(clippy::unwrap_used)]

mod common;

use nalgebra::DMatrix;
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use teleop_synth::linalg::eig::eigenvalues;
use teleop_synth::linalg::lyapunov::lyap;
use teleop_synth::norms::freqresp::ResponseEvaluator;
use teleop_synth::norms::h2::h2_norm;
use teleop_synth::norms::hinf::hinf_norm;
use teleop_synth::reduce::balred::balanced_truncation;
use teleop_synth::{NumericsError, Ss};

/// `G − G_r` as one system (same D, so its feedthrough is zero).
fn error_system(g: &Ss, gr: &Ss) -> Ss {
    let (n, r) = (g.nstates(), gr.nstates());
    let mut a = DMatrix::zeros(n + r, n + r);
    a.view_mut((0, 0), (n, n)).copy_from(g.a());
    a.view_mut((n, n), (r, r)).copy_from(gr.a());
    let mut b = DMatrix::zeros(n + r, g.ninputs());
    b.rows_mut(0, n).copy_from(g.b());
    b.rows_mut(n, r).copy_from(gr.b());
    let mut c = DMatrix::zeros(g.noutputs(), n + r);
    c.columns_mut(0, n).copy_from(g.c());
    c.columns_mut(n, r).copy_from(&(-gr.c()));
    Ss::new(a, b, c, g.d() - gr.d()).unwrap()
}

/// Hankel singular values of a stable system from its gramians, `√λ(P Q)`, descending.
fn hsv_from_gramians(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>) -> Vec<f64> {
    let p = lyap(a, &(b * b.transpose())).unwrap();
    let q = lyap(&a.transpose(), &(c.transpose() * c)).unwrap();
    let mut s: Vec<f64> = eigenvalues(&(p * q))
        .unwrap()
        .iter()
        .map(|l| l.re.max(0.0).sqrt())
        .collect();
    s.sort_by(|x, y| y.partial_cmp(x).unwrap());
    s
}

/// σ̄(G(jω)).
fn sigma_max(eval: &mut ResponseEvaluator, w: f64) -> f64 {
    eval.eval(w)
        .unwrap()
        .svd(false, false)
        .singular_values
        .max()
}

/// A lower estimate of ‖G‖∞ that needs no Schur form: σ̄ on a dense log grid spanning the
/// poles' magnitudes (and ω = 0), refined by golden-section search on log ω around the best
/// grid point.
fn peak_gain_on_grid(sys: &Ss) -> f64 {
    let mags: Vec<f64> = eigenvalues(sys.a())
        .unwrap()
        .iter()
        .map(|l| l.norm())
        .collect();
    let lo = mags.iter().copied().fold(f64::INFINITY, f64::min).max(1e-6) / 100.0;
    let hi = mags.iter().copied().fold(0.0, f64::max) * 100.0;
    let mut eval = ResponseEvaluator::new(sys).unwrap();
    let points = 2000;
    let step = (hi / lo).ln() / (points - 1) as f64;
    let grid: Vec<f64> = (0..points)
        .map(|k| (lo.ln() + step * k as f64).exp())
        .collect();
    let values: Vec<f64> = grid.iter().map(|&w| sigma_max(&mut eval, w)).collect();
    let (best, _) =
        values.iter().enumerate().fold(
            (0, f64::NEG_INFINITY),
            |b, (i, v)| if *v > b.1 { (i, *v) } else { b },
        );
    let (mut a, mut b) = (
        grid[best.saturating_sub(1)].ln(),
        grid[(best + 1).min(points - 1)].ln(),
    );
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..80 {
        let (x1, x2) = (b - phi * (b - a), a + phi * (b - a));
        if sigma_max(&mut eval, x1.exp()) > sigma_max(&mut eval, x2.exp()) {
            b = x2;
        } else {
            a = x1;
        }
    }
    let refined = sigma_max(&mut eval, (0.5 * (a + b)).exp());
    refined.max(values[best]).max(sigma_max(&mut eval, 0.0))
}

fn random_matrix(rng: &mut StdRng, r: usize, c: usize) -> DMatrix<f64> {
    DMatrix::from_fn(r, c, |_, _| rng.gen_range(-1.0..1.0))
}

fn random_stable(rng: &mut StdRng, n: usize, margin: f64) -> DMatrix<f64> {
    let a = random_matrix(rng, n, n) * 2.0;
    let shift = eigenvalues(&a)
        .unwrap()
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max);
    a - DMatrix::identity(n, n) * (shift + margin)
}

// ---------------------------------------------------------------- fixtures

#[test]
fn balred_matches_slicot_ab09ad() {
    for (name, f) in common::fixtures("balred") {
        let sys = common::system(&f["system"]);
        let order = f["order"].as_u64().unwrap() as usize;
        let hsv_ref = common::vector(&f["hankel_singular_values"]);
        let bt = balanced_truncation(&sys, order).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(bt.n_unstable, 0, "{name}");
        assert_eq!(bt.system.nstates(), order, "{name}: order");
        assert_eq!(bt.hankel_singular_values.len(), hsv_ref.len(), "{name}");
        // Reference README: singular values to 1e-6 of the largest.
        for (i, (s, r)) in bt.hankel_singular_values.iter().zip(&hsv_ref).enumerate() {
            assert!(
                (s - r).abs() <= 1e-6 * hsv_ref[0],
                "{name}: σ{i} = {s} vs {r}"
            );
        }
        let bound_ref = f["error_bound"].as_f64().unwrap();
        assert!(
            common::rel(bt.error_bound, bound_ref) <= 1e-6,
            "{name}: bound"
        );
        // Glover's bound holds, and the error equals that of SLICOT's reduced model (balanced
        // truncation is unique when σ_r > σ_{r+1}), to the H∞ tolerances (1e-8 here, 1e-10
        // in the fixture).
        let err = hinf_norm(&error_system(&sys, &bt.system), 1e-8)
            .unwrap()
            .norm;
        let err_ref = f["reduction_error_hinf"].as_f64().unwrap();
        assert!(
            err <= bt.error_bound,
            "{name}: ‖G − G_r‖∞ = {err} > bound {}",
            bt.error_bound
        );
        assert!(
            common::rel(err, err_ref) <= 1e-6,
            "{name}: error {err} vs SLICOT {err_ref}"
        );
        // The reduced system keeps D and is stable.
        assert_eq!(bt.system.d(), sys.d());
        assert!(
            eigenvalues(bt.system.a())
                .unwrap()
                .iter()
                .all(|l| l.re < 0.0),
            "{name}"
        );
    }
}

// ---------------------------------------------------------------- invariants

#[test]
fn reduced_system_is_balanced() {
    let mut rng = StdRng::seed_from_u64(5);
    let a = random_stable(&mut rng, 12, 0.3);
    let (b, c) = (
        random_matrix(&mut rng, 12, 2),
        random_matrix(&mut rng, 3, 12),
    );
    let sys = Ss::new(a, b, c, DMatrix::zeros(3, 2)).unwrap();
    let bt = balanced_truncation(&sys, 6).unwrap();
    let r = &bt.system;
    let p = lyap(r.a(), &(r.b() * r.b().transpose())).unwrap();
    let q = lyap(&r.a().transpose(), &(r.c().transpose() * r.c())).unwrap();
    let sigma = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(
        &bt.hankel_singular_values[..6],
    ));
    let s1 = bt.hankel_singular_values[0];
    assert!(
        (&p - &sigma).norm() <= 1e-9 * s1,
        "P_r ≠ Σ_r: {:e}",
        (&p - &sigma).norm()
    );
    assert!(
        (&q - &sigma).norm() <= 1e-9 * s1,
        "Q_r ≠ Σ_r: {:e}",
        (&q - &sigma).norm()
    );
}

#[test]
fn full_order_keeps_the_transfer_function() {
    let mut rng = StdRng::seed_from_u64(9);
    let a = random_stable(&mut rng, 7, 0.5);
    let (b, c, d) = (
        random_matrix(&mut rng, 7, 2),
        random_matrix(&mut rng, 2, 7),
        random_matrix(&mut rng, 2, 2),
    );
    let sys = Ss::new(a, b, c, d).unwrap();
    let bt = balanced_truncation(&sys, 7).unwrap();
    assert_eq!(bt.error_bound, 0.0);
    let err = hinf_norm(&error_system(&sys, &bt.system), 1e-8)
        .unwrap()
        .norm;
    let g = hinf_norm(&sys, 1e-8).unwrap().norm;
    assert!(err <= 1e-10 * g, "‖G − G_r‖∞ = {err:e}");
}

/// A stable part and an unstable part (two real poles and a complex pair in Re λ ≥ 0, one of
/// them at 0), mixed by a random non-orthogonal similarity.
fn system_with_unstable_part(rng: &mut StdRng, ns: usize) -> (Ss, Ss, DMatrix<f64>) {
    let nu = 4;
    let n = ns + nu;
    let a_s = random_stable(rng, ns, 0.3);
    let a_u = DMatrix::from_row_slice(
        nu,
        nu,
        &[
            0.0, 0.3, 0.1, 0.0, 0.0, 0.7, 0.2, 0.0, 0.0, 0.0, 0.2, 1.5, 0.0, 0.0, -1.5, 0.2,
        ],
    );
    let mut a = DMatrix::zeros(n, n);
    a.view_mut((0, 0), (ns, ns)).copy_from(&a_s);
    a.view_mut((ns, ns), (nu, nu)).copy_from(&a_u);
    let (b, c) = (random_matrix(rng, n, 2), random_matrix(rng, 2, n));
    let stable = Ss::new(
        a_s,
        b.rows(0, ns).into_owned(),
        c.columns(0, ns).into_owned(),
        DMatrix::zeros(2, 2),
    )
    .unwrap();
    let t = random_matrix(rng, n, n) + DMatrix::identity(n, n) * 2.0;
    let sys = Ss::new(a, b, c, DMatrix::zeros(2, 2))
        .unwrap()
        .transform(&t)
        .unwrap();
    let unstable_poles = a_u;
    (sys, stable, unstable_poles)
}

#[test]
fn unstable_part_kept_whole() {
    let mut rng = StdRng::seed_from_u64(21);
    let (sys, stable, a_u) = system_with_unstable_part(&mut rng, 10);
    let bt = balanced_truncation(&sys, 9).unwrap();
    assert_eq!(bt.n_unstable, 4);
    assert_eq!(bt.system.nstates(), 9);
    // HSVs are those of the stable part alone.
    let hsv = hsv_from_gramians(stable.a(), stable.b(), stable.c());
    for (s, r) in bt.hankel_singular_values.iter().zip(&hsv) {
        assert!((s - r).abs() <= 1e-8 * hsv[0], "σ = {s} vs {r}");
    }
    // The unstable poles survive exactly (to rounding).
    let poles = eigenvalues(bt.system.a()).unwrap();
    for l in eigenvalues(&a_u).unwrap() {
        let d = poles
            .iter()
            .map(|p| (p - l).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(d <= 1e-9, "unstable pole {l} lost (nearest at {d:e})");
    }
    // G − G_r = G_s − G_sr is stable; Glover's bound holds for it.
    let bt_s = balanced_truncation(&stable, 5).unwrap();
    let e = error_system(&stable, &bt_s.system);
    let err_direct = hinf_norm(&e, 1e-8).unwrap().norm;
    assert!(err_direct <= bt_s.error_bound);
    assert!(common::rel(bt.error_bound, bt_s.error_bound) <= 1e-8);
    // G − G_r of the full system equals G_s − G_sr pointwise: the unstable part cancels (its
    // realization has a pole at 0, so compare responses rather than take a norm).
    let mut eg = ResponseEvaluator::new(&sys).unwrap();
    let mut er = ResponseEvaluator::new(&bt.system).unwrap();
    let mut es = ResponseEvaluator::new(&e).unwrap();
    for k in 0..200 {
        let w = 10f64.powf(-2.0 + 5.0 * k as f64 / 199.0);
        let diff = eg.eval(w).unwrap() - er.eval(w).unwrap();
        let diff_s = es.eval(w).unwrap();
        let scale = eg.eval(w).unwrap().norm().max(1.0);
        assert!(
            (&diff - &diff_s).norm() <= 1e-8 * scale,
            "ω = {w}: unstable part not exact"
        );
    }
}

#[test]
fn balred_rejects_bad_orders() {
    let mut rng = StdRng::seed_from_u64(2);
    let (sys, _, _) = system_with_unstable_part(&mut rng, 5);
    assert!(matches!(
        balanced_truncation(&sys, 3),
        Err(NumericsError::InvalidArgument(_))
    ));
    assert!(matches!(
        balanced_truncation(&sys, 10),
        Err(NumericsError::InvalidArgument(_))
    ));
    let bt = balanced_truncation(&sys, 4).unwrap();
    assert_eq!(bt.system.nstates(), 4);
    assert_eq!(bt.hankel_singular_values.len(), 5);
}

#[test]
fn non_minimal_stable_part_drops_zero_hsvs() {
    // An uncontrollable stable mode: its HSV is 0, so order n is cut to the minimal order.
    let a = DMatrix::from_row_slice(3, 3, &[-1.0, 0.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0, -3.0]);
    let b = DMatrix::from_row_slice(3, 1, &[1.0, 1.0, 0.0]);
    let c = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]);
    let sys = Ss::new(a, b, c, DMatrix::zeros(1, 1)).unwrap();
    let bt = balanced_truncation(&sys, 3).unwrap();
    assert_eq!(bt.system.nstates(), 2);
    let err = hinf_norm(&error_system(&sys, &bt.system), 1e-8)
        .unwrap()
        .norm;
    assert!(err <= 1e-12, "{err:e}");
}

// ---------------------------------------------------------------- H2 norm

#[test]
fn h2_first_order_closed_form() {
    for a in [0.01, 0.5, 1.0, 3.0, 1e3] {
        let sys = Ss::new(
            DMatrix::from_element(1, 1, -a),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::zeros(1, 1),
        )
        .unwrap();
        let h2 = h2_norm(&sys).unwrap();
        assert!(
            common::rel(h2, 1.0 / (2.0 * a).sqrt()) <= 1e-14,
            "a = {a}: {h2}"
        );
    }
    // ω₀²/(s² + 2ζω₀ s + ω₀²): ‖·‖₂² = ω₀ / (4ζ).
    let (w0, zeta) = (3.0, 0.2);
    let sys = Ss::new(
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w0 * w0, -2.0 * zeta * w0]),
        DMatrix::from_row_slice(2, 1, &[0.0, w0 * w0]),
        DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
        DMatrix::zeros(1, 1),
    )
    .unwrap();
    assert!(common::rel(h2_norm(&sys).unwrap(), (w0 / (4.0 * zeta)).sqrt()) <= 1e-13);
}

/// `(1/π) ∫₀^∞ ‖G(jω)‖_F² dω` by composite Simpson in θ, ω = tan θ (the integrand tends to
/// `‖CB‖_F²` as θ → π/2).
fn h2_by_quadrature(sys: &Ss, intervals: usize) -> f64 {
    let mut eval = ResponseEvaluator::new(sys).unwrap();
    let cb2 = (sys.c() * sys.b()).norm_squared();
    let h = std::f64::consts::FRAC_PI_2 / intervals as f64;
    let mut sum = 0.0;
    for k in 0..=intervals {
        let theta = k as f64 * h;
        let f = if k == intervals {
            cb2
        } else {
            let w = theta.tan();
            eval.eval(w).unwrap().norm_squared() * (1.0 + w * w)
        };
        let weight = if k == 0 || k == intervals {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        sum += weight * f;
    }
    (sum * h / 3.0 / std::f64::consts::PI).sqrt()
}

#[test]
fn h2_matches_frequency_integral() {
    let mut rng = StdRng::seed_from_u64(13);
    for _ in 0..4 {
        let n = 6;
        let a = random_stable(&mut rng, n, 0.4);
        let (b, c) = (random_matrix(&mut rng, n, 2), random_matrix(&mut rng, 3, n));
        let sys = Ss::new(a, b, c, DMatrix::zeros(3, 2)).unwrap();
        let h2 = h2_norm(&sys).unwrap();
        let quad = h2_by_quadrature(&sys, 40_000);
        assert!(
            common::rel(h2, quad) <= 1e-7,
            "h2 {h2} vs quadrature {quad}"
        );
    }
}

#[test]
fn h2_errors() {
    let a = DMatrix::from_element(1, 1, -1.0);
    let one = DMatrix::from_element(1, 1, 1.0);
    let sys = Ss::new(a, one.clone(), one.clone(), one.clone()).unwrap();
    assert!(matches!(
        h2_norm(&sys),
        Err(NumericsError::InvalidArgument(_))
    ));
    let unstable = Ss::new(one.clone(), one.clone(), one, DMatrix::zeros(1, 1)).unwrap();
    assert!(matches!(
        h2_norm(&unstable),
        Err(NumericsError::Unstable(_))
    ));
}

// ---------------------------------------------------------------- property tests

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn prop_balred_bound_and_hsv(seed in any::<u64>(), n in 2usize..14, m in 1usize..3, p in 1usize..3, frac in 0.1f64..0.9) {
        let mut rng = StdRng::seed_from_u64(seed);
        let a = random_stable(&mut rng, n, 0.2);
        let (b, c) = (random_matrix(&mut rng, n, m), random_matrix(&mut rng, p, n));
        let sys = Ss::new(a.clone(), b.clone(), c.clone(), DMatrix::zeros(p, m)).unwrap();
        let order = ((n as f64 * frac) as usize).max(1);
        let bt = balanced_truncation(&sys, order).unwrap();
        let hsv = hsv_from_gramians(&a, &b, &c);
        // √λ(PQ) is only √ε-accurate relative to σ₁ for the small σᵢ; hence the README's 1e-6.
        for (s, r) in bt.hankel_singular_values.iter().zip(&hsv) {
            prop_assert!((s - r).abs() <= 1e-6 * hsv[0], "σ = {} vs {}", s, r);
        }
        // Glover's bound on the peak of σ̄(G − G_r) (found on a grid: hinf_norm's Hamiltonian
        // Schur form stalls on rare random inputs, which is not what this test is about).
        let err = peak_gain_on_grid(&error_system(&sys, &bt.system));
        prop_assert!(err <= bt.error_bound * (1.0 + 1e-9) + 1e-12 * hsv[0], "err {} > bound {}", err, bt.error_bound);
    }

    #[test]
    fn prop_h2_matches_gramian_trace(seed in any::<u64>(), n in 1usize..14) {
        let mut rng = StdRng::seed_from_u64(seed);
        let a = random_stable(&mut rng, n, 0.2);
        let (b, c) = (random_matrix(&mut rng, n, 2), random_matrix(&mut rng, 2, n));
        let sys = Ss::new(a.clone(), b.clone(), c.clone(), DMatrix::zeros(2, 2)).unwrap();
        let q = lyap(&a.transpose(), &(c.transpose() * &c)).unwrap();
        let trace = (b.transpose() * q * &b).trace();
        let h2 = h2_norm(&sys).unwrap();
        prop_assert!(common::rel(h2 * h2, trace) <= 1e-9, "{} vs {}", h2 * h2, trace);
    }
}
