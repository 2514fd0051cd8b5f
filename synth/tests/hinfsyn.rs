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
use teleop_synth::{NumericsError, Ss};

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
        Err(NumericsError::Assumption(msg)) => assert!(msg.contains("D12"), "{msg}"),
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
        Err(NumericsError::Assumption(msg)) => assert!(msg.contains("D21"), "{msg}"),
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
        Err(NumericsError::Assumption(msg)) => assert!(msg.contains("stabilizable"), "{msg}"),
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
        Err(NumericsError::Infeasible { gamma, reason }) => {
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
            Err(NumericsError::InvalidArgument(_))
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

/// γ from which a random draw counts as ill-posed: γ in the 1e5s means an invariant zero all
/// but on the axis, where the optimum is a numerical limit, not a design. Such draws are
/// rejected (proptest draws another), whatever the synthesis answered.
const ILL_POSED_GAMMA: f64 = 1e4;

/// On a random well-posed plant the answer verifies itself: stable closed loop, norm within
/// γ(1 + 1e-3), and nothing feasible a little below γ.
fn random_plant_verifies(
    n: usize,
    m2: usize,
    p2: usize,
    seed: &[f64],
) -> Result<(), TestCaseError> {
    let (plant, nmeas, ncon) = random_plant(n, m2, p2, seed);
    match hinfsyn(&plant, nmeas, ncon, &HinfOptions::default()) {
        Ok(sol) => {
            let (_, norm) = closed_loop(&plant, &sol.controller, nmeas, ncon);
            prop_assert!(norm <= sol.gamma * (1.0 + CLOSED_LOOP_RTOL));
            prop_assume!(sol.gamma < ILL_POSED_GAMMA);
            let below = HinfOptions {
                gamma_max: Some(sol.gamma * (1.0 - 1e-3)),
                ..HinfOptions::default()
            };
            let again = hinfsyn(&plant, nmeas, ncon, &below);
            prop_assert!(
                matches!(again, Err(NumericsError::Infeasible { .. })),
                "γ = {} (upper end {}, back-offs {:?}) but below it: {:?}",
                sol.gamma,
                sol.diagnostics.gamma_upper,
                sol.diagnostics.backoffs,
                again.map(|s| (s.gamma, s.diagnostics.trials))
            );
        }
        // A random draw may violate an assumption (an imaginary-axis zero, an
        // unstabilizable mode); that must be reported as such, nothing else.
        Err(NumericsError::Assumption(_)) => {}
        // Beyond the well-posed range no controller at the numerical optimum need verify; the
        // synthesis says so (measured: 3 of 2400 draws, γ 4.8e5–2.1e6, 8 back-offs failed).
        Err(NumericsError::Infeasible { gamma, .. }) if gamma >= ILL_POSED_GAMMA => {
            return Err(TestCaseError::reject("an ill-posed draw"));
        }
        Err(e) => prop_assert!(false, "unexpected error {e}"),
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn random_plants_give_verified_controllers(
        n in 2usize..7,
        m2 in 1usize..3,
        p2 in 1usize..3,
        seed in proptest::collection::vec(-1.0f64..1.0, 97),
    ) {
        random_plant_verifies(n, m2, p2, &seed)?;
    }
}

/// The draw of [`a_near_singular_draw_backs_off_no_further_than_needed`].
#[rustfmt::skip]
const NEAR_SINGULAR_SEED: [f64; 97] = [0.8005981599698959, 0.625891111977242, -0.7173312585640211, -0.859037684141042, -0.11340676986836976, 0.6502334086030062, 0.9612385549713042, 0.2835249464875683, -0.34010041574942806, 0.5352734907285476, 0.46647735659060824, 0.10147364187802899, 0.9900079153539877, -0.6699622490557285, 0.7419767284308797, -0.7230199101875859, 0.7075488286619265, -0.8179797475029512, 0.7696312508661909, -0.26038138455604454, 0.912102299918569, -0.6841534767581349, 0.0, -0.17426664054579938, 0.47853838156536793, -0.6421316229359977, 0.20642470077162517, 0.999038887577051, 0.6711928187561258, -0.11183708383831627, -0.8644435801050105, -0.7661856183022775, 0.127042168702325, -0.8987302243001594, -0.10573637898085027, 0.8639889571133235, -0.7827078547584705, -0.49650013878025495, -0.21030283018680532, -0.18956663063080803, 0.9742769684774036, 0.35148606080568756, -0.8179107939392778, -0.2966156380695455, 0.9764288571827928, -0.16845810096620428, 0.8305331030287441, -0.0908772250400988, -0.8136611503545438, -0.0071221885248581316, 0.1481017574622952, -0.2378667595956673, -0.04622879093787769, -0.26661111538024296, 0.1602931069185913, -0.49083031955071593, 0.0490889856552097, 0.9542534820808986, 0.2027311002863622, -0.17656087017811206, -0.24783163000394323, -0.12546389391390786, 0.81730410220444, -0.07127267922459074, -0.998124959595272, -0.528096632639132, -0.19102189172531953, 0.8303739204176388, -0.6824502326146284, -0.45670416801681973, 0.7236119448617829, -0.06553868325385613, 0.41772861274888157, 0.3151048662555548, 0.6286951328539453, -0.29857677185692205, -0.5450928685083385, -0.35590315606865186, -0.9730245544396179, 0.6056095168617996, -0.10229170118548302, -0.6607468769064724, -0.5945907615405983, -0.6773734410971703, -0.5791854989955294, 0.8544532856157833, -0.025770129080509966, 0.11724438784649126, -0.430084091347322, 0.45169269517110516, 0.5150934807591577, 0.8565971169577821, 0.6755634569270057, 0.12592529451246254, 0.9471853169020066, 0.4260232375177416, 0.4520344040184155,];

/// A draw the property found in CI (2026-12-20): γ ≈ 9.0e3, an optimum near an ill-posed one.
/// Verification above the Riccati edge passed and failed irregularly, and the back-offs'
/// ×√10 steps overshot to 0.32 % above the edge while γ 0.1 % lower verified; the back-off is
/// now narrowed by bisection (`refine_backoff`).
#[test]
fn a_near_singular_draw_backs_off_no_further_than_needed() {
    let seed = NEAR_SINGULAR_SEED;
    random_plant_verifies(4, 1, 1, &seed).unwrap();
}

/// The draw of [`a_frequency_response_singular_at_the_edge_is_backed_off`].
#[rustfmt::skip]
const SINGULAR_RESPONSE_SEED: [f64; 97] = [0.4548060227154745, 0.8540398231325399, 0.1582847359214554, -0.46715054122446936, 0.06231713518487254, -0.11394382773417167, -0.8142523589878932, -0.7562353031563608, -0.25932693052560707, -0.6740356381977664, 0.45869516408136557, -0.10624910227814358, -0.971303635228167, 0.018854789264021735, -0.8500648003225818, 0.8438735294596553, -0.378643551706215, 0.19222066173116734, 0.5432161269712082, -0.753974316334826, -0.7632120847671994, -0.7260509578046817, 0.03150703320838767, -0.6407705305937862, 0.8177911034778975, -0.8664343412239403, -0.6146567584690117, -0.7277676141915415, -0.8021798498760447, 0.6414975605659274, -0.28576596519543135, -0.6597581469112777, 0.3593539502943665, -0.597815478639736, -0.6129772783499217, 0.98595342423694, 0.9915149010570887, -0.7083670651785673, 0.3663088676931612, 0.22000555045834572, -0.506283356419015, 0.6723743856307693, -0.3387007526785058, -0.006863898399249928, 0.10290503481396555, -0.5612732497232997, -0.139464068670305, -0.7984507076177122, 0.759413582453565, -0.19119327309080356, -0.9542748813530352, 0.334747884094997, -0.033706147213692764, -0.9401701509303856, -0.9126946521677964, 0.1234151602665709, -0.09026055112354832, 0.5580084692431129, -0.16386794094648968, 0.9914721772410984, -0.9290179847080143, 0.8773381122108024, -0.7982448467567971, -0.0036155533614245787, -0.6705835819678193, -0.7787351510999626, -0.27648348021704083, -0.8305416201576036, -0.9867059214250459, -0.321864210804647, -0.631457134103812, -0.08860585579148349, 0.5948780571742548, -0.17096849277407378, -0.8577783439689145, -0.6319558904974757, -0.6649046268924232, 0.14287465932117552, 0.4248400989761003, 0.09090870556206179, -0.22411175635216926, 0.06968412501456266, -0.9471807216969634, -0.09781674418890651, -0.5312731388987902, 0.35835701165478845, 0.5872182029359097, -0.36613385121057884, 0.9170504624063656, -0.781207097834225, -0.17658991268383495, 0.4344630066958925, -0.8828400297879065, 0.6041407731172165, -0.18881461817486242, -0.9873412947170207, -0.20299304023809606,];

/// A draw the property found (γ ≈ 5.8e4): at the Riccati edge the closed loop is so badly
/// scaled that its frequency response is singular at s = 0 to rounding. That is a reason to
/// back off like any failed verification, not an error of the synthesis.
#[test]
fn a_frequency_response_singular_at_the_edge_is_backed_off() {
    let seed = SINGULAR_RESPONSE_SEED;
    let (plant, nmeas, ncon) = random_plant(5, 1, 1, &seed);
    let sol = hinfsyn(&plant, nmeas, ncon, &HinfOptions::default()).unwrap();
    assert!(
        sol.diagnostics.backoffs[0].contains("a pole of the system"),
        "{:?}",
        sol.diagnostics.backoffs
    );
    let (abscissa, norm) = closed_loop(&plant, &sol.controller, nmeas, ncon);
    assert!(abscissa < 0.0, "closed loop max Re λ = {abscissa}");
    assert!(
        norm <= sol.gamma * (1.0 + CLOSED_LOOP_RTOL),
        "{norm} vs γ = {}",
        sol.gamma
    );
}

#[test]
fn partition_rejects_bad_sizes() {
    let (plant, _, _, _) = first_fixture();
    let m = plant.ninputs();
    assert!(PartitionedPlant::new(&plant, 1, m).is_err());
    assert!(PartitionedPlant::new(&plant, 0, 1).is_err());
}
