//! H∞ synthesis and the β iteration against the SLICOT fixtures in `reference/hinfsyn` and
//! `reference/paper`.
//!
//! Oracles: `gamma_opt` from SLICOT SB10AD (gtol 1e-8, each value re-checked with SB10FD +
//! AB13DD), `gamma_opt_unscaled` and `beta_opt` from SB10AD inside a β bisection
//! (`gen_paper.py`). Tolerances are the ones the reference README states: γ to 1e-4 relative,
//! closed loop stable with ‖F_l(P, K)‖∞ ≤ γ(1 + 1e-3), β to 0.5% relative. Every closed-loop
//! norm here is recomputed in the test with `norms::hinf::hinf_norm`, not taken from the
//! synthesis' own report.

// Test code: a failed unwrap is a failed test with a location (see clippy.toml).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{fixtures, rel, system};
use nalgebra::DMatrix;
use proptest::prelude::*;
use teleop_synth::hinf::beta::scale_outputs;
use teleop_synth::hinf::normalize::{normalize, D11Blocks};
use teleop_synth::hinf::{beta_opt, hinfsyn, BetaOptions, HinfOptions, PartitionedPlant};
use teleop_synth::linalg::eig::eigenvalues;
use teleop_synth::lti::lft::lft_lower;
use teleop_synth::norms::hinf::hinf_norm;
use teleop_synth::{Ss, SynthError};

/// γ agreement with SLICOT (reference README).
const GAMMA_RTOL: f64 = 1e-4;
/// Allowed excess of the recomputed closed-loop norm over γ (reference README).
const CLOSED_LOOP_RTOL: f64 = 1e-3;
/// β agreement with the fixture (reference README).
const BETA_RTOL: f64 = 5e-3;
/// Relative accuracy asked of the independent norm computation.
const NORM_RTOL: f64 = 1e-8;

/// Max Re λ of the closed-loop A.
fn spectral_abscissa(sys: &Ss) -> f64 {
    eigenvalues(sys.a())
        .unwrap()
        .iter()
        .fold(f64::NEG_INFINITY, |m, l| m.max(l.re))
}

/// Closed loop, its spectral abscissa and its H∞ norm, computed here.
fn closed_loop(plant: &Ss, k: &Ss, nmeas: usize, ncon: usize) -> (f64, f64) {
    let cl = lft_lower(plant, k, nmeas, ncon).unwrap();
    let abscissa = spectral_abscissa(&cl);
    assert!(
        abscissa < 0.0,
        "closed loop unstable: max Re λ = {abscissa}"
    );
    (abscissa, hinf_norm(&cl, NORM_RTOL).unwrap().norm)
}

fn check_synthesis(name: &str, plant: &Ss, nmeas: usize, ncon: usize, gamma_ref: f64) {
    let sol = hinfsyn(plant, nmeas, ncon, &HinfOptions::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(
        rel(sol.gamma, gamma_ref) <= GAMMA_RTOL,
        "{name}: γ = {} vs SLICOT {gamma_ref} (rel {:e})",
        sol.gamma,
        rel(sol.gamma, gamma_ref)
    );
    let (_, norm) = closed_loop(plant, &sol.controller, nmeas, ncon);
    assert!(
        norm <= sol.gamma * (1.0 + CLOSED_LOOP_RTOL),
        "{name}: ‖F_l(P,K)‖∞ = {norm} > γ(1 + 1e-3), γ = {}",
        sol.gamma
    );
    // The controller has the plant's order and the right shape.
    assert_eq!(sol.controller.nstates(), plant.nstates(), "{name}");
    assert_eq!(sol.controller.ninputs(), nmeas, "{name}");
    assert_eq!(sol.controller.noutputs(), ncon, "{name}");
    // The report agrees with what we recomputed.
    assert!(
        rel(sol.closed_loop_hinf, norm) <= 1e-6,
        "{name}: reported norm"
    );
    let d = &sol.diagnostics;
    assert!(
        d.rho_ratio < 1.0 && d.closed_loop_spectral_abscissa < 0.0,
        "{name}"
    );
    assert!(
        d.gamma_lower < d.gamma_upper && d.gamma_upper <= sol.gamma,
        "{name}"
    );
    assert_eq!(d.iterations, d.trials.len(), "{name}");
}

#[test]
fn gamma_matches_slicot_on_every_fixture() {
    let all = fixtures("hinfsyn");
    assert!(all.len() >= 20, "expected the SLICOT fixture set");
    for (name, fx) in &all {
        let plant = system(&fx["plant"]);
        let nmeas = fx["nmeas"].as_u64().unwrap() as usize;
        let ncon = fx["ncon"].as_u64().unwrap() as usize;
        check_synthesis(name, &plant, nmeas, ncon, fx["gamma_opt"].as_f64().unwrap());
    }
}

/// The κ plants as stored are unscaled (β = 1): `gamma_opt_unscaled` is SB10AD's γ for them.
/// Two measurements (x_m, x_s) and two controls (f_ma, f_sa), as the fixture's `signals` say.
fn kappa_fixtures() -> Vec<(String, serde_json::Value)> {
    let all: Vec<_> = fixtures("paper")
        .into_iter()
        .filter(|(n, _)| n.starts_with("kappa"))
        .collect();
    assert_eq!(all.len(), 5, "κ₁…κ₅");
    for (name, fx) in &all {
        assert_eq!(fx["signals"]["y"].as_array().unwrap().len(), 2, "{name}");
        assert_eq!(fx["signals"]["u"].as_array().unwrap().len(), 2, "{name}");
    }
    all
}

#[test]
fn gamma_matches_slicot_on_the_paper_plants() {
    for (name, fx) in kappa_fixtures() {
        let plant = system(&fx["plant"]);
        let g = fx["gamma_opt_unscaled"].as_f64().unwrap();
        check_synthesis(&name, &plant, 2, 2, g);
    }
}

#[test]
fn beta_matches_the_fixture_on_the_paper_plants() {
    for (name, fx) in kappa_fixtures() {
        let plant = system(&fx["plant"]);
        let beta_ref = fx["beta_opt"].as_f64().unwrap();
        // φ = z1 (force tracking), z2 (kinematic correspondence).
        let z = fx["signals"]["z"].as_array().unwrap();
        assert!(z[0].as_str().unwrap().contains("force tracking"));
        assert!(z[1].as_str().unwrap().contains("kinematic"));
        let opts = BetaOptions::default();
        let sol = beta_opt(&plant, 2, 2, &[0, 1], &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            rel(sol.beta, beta_ref) <= BETA_RTOL,
            "{name}: β = {} vs {beta_ref}",
            sol.beta
        );
        assert!(rel(sol.backed_off_beta, sol.beta * (1.0 - opts.back_off)) <= 1e-12);
        // Scale z1, z2 by β_del ourselves and recompute the norm of the delivered loop.
        let mut c = plant.c().clone();
        let mut d = plant.d().clone();
        for i in 0..2 {
            c.row_mut(i).scale_mut(sol.backed_off_beta);
            d.row_mut(i).scale_mut(sol.backed_off_beta);
        }
        let scaled = Ss::new(plant.a().clone(), plant.b().clone(), c, d).unwrap();
        let (_, norm) = closed_loop(&scaled, &sol.controller, 2, 2);
        assert!(norm <= 1.0 + 1e-6, "{name}: scaled norm {norm} > 1");
        assert!(rel(sol.gamma_at_delivered, norm) <= 1e-6, "{name}");
    }
}

/// The first fixture, for the error-path tests.
fn first_fixture() -> (Ss, usize, usize, f64) {
    let (_, fx) = fixtures("hinfsyn").into_iter().next().unwrap();
    (
        system(&fx["plant"]),
        fx["nmeas"].as_u64().unwrap() as usize,
        fx["ncon"].as_u64().unwrap() as usize,
        fx["gamma_opt"].as_f64().unwrap(),
    )
}

#[test]
fn rank_deficient_d12_is_an_assumption_error_naming_d12() {
    let (plant, nmeas, ncon, _) = first_fixture();
    let (p1, m1) = (plant.noutputs() - nmeas, plant.ninputs() - ncon);
    let mut d = plant.d().clone();
    d.view_mut((0, m1), (p1, ncon)).fill(0.0);
    let bad = Ss::new(plant.a().clone(), plant.b().clone(), plant.c().clone(), d).unwrap();
    match hinfsyn(&bad, nmeas, ncon, &HinfOptions::default()) {
        Err(SynthError::Assumption(msg)) => assert!(msg.contains("D12"), "{msg}"),
        other => panic!("expected an Assumption error naming D12, got {other:?}"),
    }
}

#[test]
fn rank_deficient_d21_is_an_assumption_error_naming_d21() {
    let (plant, nmeas, ncon, _) = first_fixture();
    let (p1, m1) = (plant.noutputs() - nmeas, plant.ninputs() - ncon);
    let mut d = plant.d().clone();
    d.view_mut((p1, 0), (nmeas, m1)).fill(0.0);
    let bad = Ss::new(plant.a().clone(), plant.b().clone(), plant.c().clone(), d).unwrap();
    match hinfsyn(&bad, nmeas, ncon, &HinfOptions::default()) {
        Err(SynthError::Assumption(msg)) => assert!(msg.contains("D21"), "{msg}"),
        other => panic!("expected an Assumption error naming D21, got {other:?}"),
    }
}

/// Append a state with ẋ = +1·x, reached by no input (so no control moves it) but seen by
/// every output (so it is detectable).
fn with_uncontrollable_unstable_mode(plant: &Ss) -> Ss {
    let n = plant.nstates();
    let mut a = DMatrix::zeros(n + 1, n + 1);
    a.view_mut((0, 0), (n, n)).copy_from(plant.a());
    a[(n, n)] = 1.0;
    let mut b = DMatrix::zeros(n + 1, plant.ninputs());
    b.view_mut((0, 0), (n, plant.ninputs()))
        .copy_from(plant.b());
    let mut c = DMatrix::from_element(plant.noutputs(), n + 1, 1.0);
    c.view_mut((0, 0), (plant.noutputs(), n))
        .copy_from(plant.c());
    Ss::new(a, b, c, plant.d().clone()).unwrap()
}

#[test]
fn uncontrollable_unstable_mode_is_an_assumption_error_naming_stabilizability() {
    let (plant, nmeas, ncon, _) = first_fixture();
    let bad = with_uncontrollable_unstable_mode(&plant);
    match hinfsyn(&bad, nmeas, ncon, &HinfOptions::default()) {
        Err(SynthError::Assumption(msg)) => assert!(msg.contains("stabilizable"), "{msg}"),
        other => panic!("expected an Assumption error naming stabilizability, got {other:?}"),
    }
}

#[test]
fn gamma_max_below_the_optimum_is_infeasible() {
    let (plant, nmeas, ncon, gamma_opt) = first_fixture();
    let opts = HinfOptions {
        gamma_max: Some(0.9 * gamma_opt),
        ..HinfOptions::default()
    };
    match hinfsyn(&plant, nmeas, ncon, &opts) {
        Err(SynthError::Infeasible { gamma, reason }) => {
            assert!(gamma <= 0.9 * gamma_opt, "{gamma}");
            assert!(!reason.is_empty());
        }
        other => panic!("expected Infeasible, got {other:?}"),
    }
    // …and a cap just above the optimum is enough.
    let opts = HinfOptions {
        gamma_max: Some(1.01 * gamma_opt),
        ..HinfOptions::default()
    };
    let sol = hinfsyn(&plant, nmeas, ncon, &opts).unwrap();
    assert!(rel(sol.gamma, gamma_opt) <= GAMMA_RTOL);
}

#[test]
fn normalization_gives_identity_blocks_and_keeps_d11_singular_values() {
    let (plant, nmeas, ncon, _) = first_fixture();
    let pp = PartitionedPlant::new(&plant, nmeas, ncon).unwrap();
    let norm = normalize(&pp, 1e-8).unwrap();
    let (p1, m2, p2, m1) = (pp.p1(), pp.m2(), pp.p2(), pp.m1());
    // D̃12 = U12ᵀ D12 Tu = [0; I] as the transforms say (not just as stored).
    let d12 = &pp.d12 * &norm.tu;
    let gram = d12.transpose() * &d12; // = Tuᵀ D12ᵀ D12 Tu = I
    assert!((gram - DMatrix::<f64>::identity(m2, m2)).norm() < 1e-12);
    let d21 = &norm.ty * &pp.d21;
    let gram = &d21 * d21.transpose();
    assert!((gram - DMatrix::<f64>::identity(p2, p2)).norm() < 1e-12);
    assert_eq!(norm.plant.d12.shape(), (p1, m2));
    assert_eq!(norm.plant.d21.shape(), (p2, m1));
    // Orthogonal changes of z and w keep the singular values of D11.
    let sv = |m: &DMatrix<f64>| {
        let mut s: Vec<f64> = m.singular_values().iter().copied().collect();
        s.sort_by(f64::total_cmp);
        s
    };
    for (a, b) in sv(&pp.d11).iter().zip(sv(&norm.plant.d11).iter()) {
        assert!((a - b).abs() <= 1e-12 * (1.0 + a.abs()));
    }
}

#[test]
fn d11_lower_bound_by_hand() {
    // D12 = [0; 1], D21 = [0 1] already normalized; D11 = [[a, b], [c, d]]:
    // bound = max(‖[a b]‖, ‖[a; c]‖).
    let (a, b, c, d) = (0.3, -0.4, 1.2, 7.0);
    let plant = Ss::new(
        DMatrix::from_element(1, 1, -1.0),
        DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]),
        DMatrix::from_row_slice(3, 1, &[1.0, 1.0, 1.0]),
        DMatrix::from_row_slice(3, 3, &[a, b, 0.0, c, d, 1.0, 0.0, 1.0, 0.0]),
    )
    .unwrap();
    let pp = PartitionedPlant::new(&plant, 1, 1).unwrap();
    let norm = normalize(&pp, 1e-8).unwrap();
    let bound = D11Blocks::new(&norm.plant).lower_bound().unwrap();
    let expect = (a * a + b * b).sqrt().max((a * a + c * c).sqrt());
    assert!((bound - expect).abs() < 1e-12, "{bound} vs {expect}");
    // And the synthesis never reports a γ at or below it.
    let sol = hinfsyn(&plant, 1, 1, &HinfOptions::default()).unwrap();
    assert!(sol.gamma > bound);
    assert!(rel(sol.diagnostics.gamma_d11_bound, expect) < 1e-12);
}

#[test]
fn scaling_all_outputs_by_beta_gives_beta_opt_one_over_gamma_opt() {
    // The paper's remark: with φ = every error output, β_opt = 1/γ_opt.
    let (plant, nmeas, ncon, gamma_opt) = first_fixture();
    let p1 = plant.noutputs() - nmeas;
    let phi: Vec<usize> = (0..p1).collect();
    let sol = beta_opt(&plant, nmeas, ncon, &phi, &BetaOptions::default()).unwrap();
    assert!(
        rel(sol.beta, 1.0 / gamma_opt) <= 2e-4,
        "β = {} vs 1/γ = {}",
        sol.beta,
        1.0 / gamma_opt
    );
    let scaled = scale_outputs(&plant, &phi, sol.backed_off_beta).unwrap();
    let (_, norm) = closed_loop(&scaled, &sol.controller, nmeas, ncon);
    assert!(norm <= 1.0 + 1e-6);
}

#[test]
fn beta_rejects_bad_phi() {
    let (plant, nmeas, ncon, _) = first_fixture();
    let p1 = plant.noutputs() - nmeas;
    for phi in [vec![], vec![p1], vec![0, 0]] {
        assert!(matches!(
            beta_opt(&plant, nmeas, ncon, &phi, &BetaOptions::default()),
            Err(SynthError::InvalidArgument(_))
        ));
    }
}

/// A random plant with the shapes of `gen_reference.py`'s `random_plant`: D12 of full column
/// rank and D21 of full row rank with singular values in [0.3, 3], a little D11 and D22.
fn random_plant(n: usize, m2: usize, p2: usize, seed: &[f64]) -> (Ss, usize, usize) {
    let m1 = p2 + 1;
    let p1 = m2 + 1;
    let mut it = seed.iter().copied().cycle();
    let mut next = |r: usize, c: usize| DMatrix::from_fn(r, c, |_, _| it.next().unwrap());
    let a = next(n, n);
    let b = next(n, m1 + m2);
    let c = next(p1 + p2, n);
    let mut d = next(p1 + p2, m1 + m2) * 0.2;
    // Dominant identity-like blocks keep D12/D21 well conditioned.
    for i in 0..m2 {
        d[(p1 - m2 + i, m1 + i)] += 1.5;
    }
    for i in 0..p2 {
        d[(p1 + i, m1 - p2 + i)] += 1.5;
    }
    (Ss::new(a, b, c, d).unwrap(), p2, m2)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    /// On random well-posed plants the answer verifies itself: stable closed loop, norm within
    /// γ(1 + 1e-3), and nothing feasible a little below γ.
    #[test]
    fn random_plants_give_verified_controllers(
        n in 2usize..7,
        m2 in 1usize..3,
        p2 in 1usize..3,
        seed in proptest::collection::vec(-1.0f64..1.0, 97),
    ) {
        let (plant, nmeas, ncon) = random_plant(n, m2, p2, &seed);
        match hinfsyn(&plant, nmeas, ncon, &HinfOptions::default()) {
            Ok(sol) => {
                let (_, norm) = closed_loop(&plant, &sol.controller, nmeas, ncon);
                prop_assert!(norm <= sol.gamma * (1.0 + CLOSED_LOOP_RTOL));
                // Well-posed draws only below: γ in the 1e5s means an invariant zero all but
                // on the axis, where the optimum is a numerical limit, not a design.
                prop_assume!(sol.gamma < 1e4);
                let below = HinfOptions { gamma_max: Some(sol.gamma * (1.0 - 1e-3)), ..HinfOptions::default() };
                let again = hinfsyn(&plant, nmeas, ncon, &below);
                prop_assert!(
                    matches!(again, Err(SynthError::Infeasible { .. })),
                    "γ = {} (upper end {}, back-offs {:?}) but below it: {:?}",
                    sol.gamma, sol.diagnostics.gamma_upper, sol.diagnostics.backoffs,
                    again.map(|s| (s.gamma, s.diagnostics.trials))
                );
            }
            // A random draw may violate an assumption (an imaginary-axis zero, an
            // unstabilizable mode); that must be reported as such, nothing else.
            Err(SynthError::Assumption(_)) => {}
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }
}

#[test]
fn partition_rejects_bad_sizes() {
    let (plant, _, _, _) = first_fixture();
    let m = plant.ninputs();
    assert!(PartitionedPlant::new(&plant, 1, m).is_err());
    assert!(PartitionedPlant::new(&plant, 0, 1).is_err());
}
