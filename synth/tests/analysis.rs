//! Tests of `teleop_synth::analysis`: the unweighted loop against independently built loops
//! (the plant builder's plant with unit weights through `lft_lower`, and hand-written loop
//! equations), the ideal law's exact scalings, the exact-delay Nyquist verdict against
//! eigenvalues of high-order Padé loops, the sampled-data verdict against the time-domain
//! simulator, the sweeps' boundaries, and the written report.
//!
//! The controllers are hand-made (a position–position PD coupling, optionally with force
//! terms): the tests check the analysis, not a design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nalgebra::DMatrix;
use num_complex::Complex64 as C;
use teleop_synth::analysis::nyquist::NyquistLoop;
use teleop_synth::analysis::stability::spectral_abscissa;
use teleop_synth::analysis::*;
use teleop_synth::control::{Controller, IdealLaw, StateSpaceController};
use teleop_synth::discretize::tustin::tustin;
use teleop_synth::linalg::eig::eigenvalues;
use teleop_synth::lti::lft::lft_lower;
use teleop_synth::norms::freqresp::{freqresp, logspace};
use teleop_synth::plant::{
    self, Delay, DelayConfig, Device, ErrorKind, ErrorOutput, Impedance, PlantConfig, Weight,
};
use teleop_synth::sim::{self, Environment, Operator, Scenario, SignalLayout, SimSetup};
use teleop_synth::types::DiscreteState;
use teleop_synth::{DSs, Ss, SynthError};

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn positions() -> SignalLayout {
    layout_from_names(&names(&["x_m_meas", "x_s_meas"]), &names(&["f_ma", "f_sa"])).unwrap()
}

fn kappa1_system() -> TeleopSystem {
    TeleopSystem::from_config(&PlantConfig::preset("kappa1").unwrap()).unwrap()
}

/// Position–position PD coupling, continuous: `c = (kp + kd s/(τ s + 1)) (x_m/n_p − x_s)`,
/// `f_sa = c`, `f_ma = −n_f c`; inputs `[x_m, x_s]`. `sign = −1` mirrors the filter pole into
/// the right half-plane (an unstable controller, for the Nyquist pole count).
fn pd_with(kp: f64, kd: f64, tau: f64, n_p: f64, n_f: f64, sign: f64) -> Ss {
    let g = kp + kd / tau;
    let a = DMatrix::from_element(1, 1, -sign / tau);
    let b = DMatrix::from_row_slice(1, 2, &[1.0 / n_p, -1.0]);
    let c = DMatrix::from_row_slice(2, 1, &[n_f * kd / (tau * tau), -kd / (tau * tau)]);
    let d = DMatrix::from_row_slice(2, 2, &[-n_f * g / n_p, n_f * g, g / n_p, -g]);
    Ss::new(a, b, c, d).unwrap()
}

/// The PD coupling the tests use: stiff enough that a few ms of delay destabilize it.
fn pd() -> Ss {
    pd_with(2000.0, 40.0, 1.0 / 200.0, 10.0, 40.0, 1.0)
}

/// The coupling's transfer function `C(s)`.
fn pd_tf(s: C) -> C {
    let (kp, kd, tau) = (2000.0, 40.0, 1.0 / 200.0);
    C::new(kp, 0.0) + kd * s / (tau * s + 1.0)
}

/// A softer coupling, for comparisons of responses: the stiff one amplifies the open loop's
/// rounding (1e-13) by its loop gain, the soft one keeps the closed loop well conditioned.
fn soft_pd() -> Ss {
    pd_with(200.0, 5.0, 1.0 / 200.0, 10.0, 40.0, 1.0)
}

/// A coupling plus force terms, inputs `[f_h, f_e, x_m, x_s]`: `f_ma += a f_e`, `f_sa += b f_h`.
fn with_forces(k: &Ss, a_fe: f64, b_fh: f64) -> Ss {
    let mut bb = DMatrix::zeros(1, 4);
    bb.view_mut((0, 2), (1, 2)).copy_from(k.b());
    let mut d = DMatrix::zeros(2, 4);
    d.view_mut((0, 2), (2, 2)).copy_from(k.d());
    d[(0, 1)] = a_fe;
    d[(1, 0)] = b_fh;
    Ss::new(k.a().clone(), bb, k.c().clone(), d).unwrap()
}

fn rel(a: C, b: C) -> f64 {
    (a - b).norm() / b.norm().max(1e-300)
}

// ---------------------------------------------------------------------------------------------
// 1. The loop against independently built loops.

/// A plant description whose error outputs, with unit weights and no noise or disturbance,
/// are the unweighted signals: `f_ma − n_f W_T f_e`, `x_m − n_p x_s`, `f_ma`, `f_sa`.
fn unit_weight_config(delay: Delay, sense_forces: bool) -> PlantConfig {
    let mut cfg = PlantConfig::preset("kappa1").unwrap();
    cfg.noise = Default::default();
    cfg.disturbance = Default::default();
    cfg.sense_force_master = sense_forces;
    cfg.sense_force_slave = sense_forces;
    cfg.hand = Impedance {
        stiffness_n_per_m: 150.0,
        damping_n_s_per_m: 3.0,
        mass_kg: 0.0,
    };
    cfg.environment = Impedance {
        stiffness_n_per_m: 400.0,
        damping_n_s_per_m: 2.0,
        mass_kg: 0.05,
    };
    cfg.delay = DelayConfig {
        master_to_slave: delay,
        slave_to_master: delay,
        variation: None,
    };
    let one = Weight::constant(1.0);
    cfg.errors = [
        ErrorKind::ForceTransparencyMaster,
        ErrorKind::KinematicCorrespondence,
        ErrorKind::MasterEffort,
        ErrorKind::SlaveEffort,
    ]
    .into_iter()
    .map(|k| ErrorOutput::new(k, one.clone()))
    .collect();
    cfg
}

/// Compare the analysis loop (state space with Padé `order`, and the exact closure when there
/// is no delay) with the plant builder's plant closed by eq. (9) of the paper,
/// `T_zw = G11 + G12 K (I − G22 K)⁻¹ G21`, evaluated frequency by frequency, and (without
/// delay) with `lft_lower` of it, as z = [f_ma − n_f W_T f_e, x_m − n_p x_s, f_ma, f_sa].
///
/// (With a delay the state-space `lft_lower` is not used as the oracle: that closed loop has
/// ‖A‖ ≈ 3·10⁷, and its frequency response at 3000 rad/s differs from its own eq. (9) closure
/// by a relative 10⁻⁶ — evaluation rounding, not a different loop.)
fn check_against_plant_builder(cfg: &PlantConfig, k: &Ss) {
    let p = plant::build(cfg).unwrap();
    assert_eq!(p.w_names, ["f_ha", "f_ea"]);
    let (nz, nw) = (p.z_names.len(), p.w_names.len());
    let (ny, nu) = (p.nmeas, p.ncon);
    let lft = lft_lower(&p.plant, k, ny, nu).unwrap();
    let sys = TeleopSystem::from_config(cfg).unwrap();
    let layout = layout_from_names(&p.y_names, &p.u_names).unwrap();
    let d = cfg.delay.master_to_slave;
    let delays = Delays::symmetric(d.delay_s);
    let cl = closed_loop(&sys, k, &layout, &delays, d.pade_order.max(1)).unwrap();
    let ol = OpenLoop::new(&sys, &layout).unwrap();
    let mut exact = ExactLoop::new(&ol, k).unwrap();
    let pade_wt = d
        .is_active()
        .then(|| teleop_synth::delay::pade::pade_ss(d.delay_s, d.pade_order).unwrap());
    let mut worst = 0.0_f64;
    for w in logspace(-1.0, 3.5, 46) {
        let g = freqresp(&p.plant, w).unwrap();
        let kk = freqresp(k, w).unwrap();
        let (g11, g12) = (g.view((0, 0), (nz, nw)), g.view((0, nw), (nz, nu)));
        let (g21, g22) = (g.view((nz, 0), (ny, nw)), g.view((nz, nw), (ny, nu)));
        let loop_inv = (DMatrix::<C>::identity(ny, ny) - g22 * &kk)
            .try_inverse()
            .unwrap();
        let eq9 = g11 + g12 * &kk * loop_inv * g21;
        let mut references = vec![eq9];
        if !d.is_active() {
            references.push(freqresp(&lft, w).unwrap());
        }
        let wt = pade_wt
            .as_ref()
            .map_or(C::new(1.0, 0.0), |s| freqresp(s, w).unwrap()[(0, 0)]);
        let mut ours = vec![freqresp(&cl, w).unwrap()];
        if !d.is_active() {
            ours.push(exact.response(&Delays::none(), w).unwrap());
        }
        for r in &references {
            for g in &ours {
                for j in 0..2 {
                    // Output 4 is f_sa applied at the slave; the plant's effort output is f̂_sa
                    // as the controller sends it, one (all-pass, non-zero) W_T earlier.
                    let z = [
                        g[(0, j)] - wt * g[(1, j)],
                        g[(2, j)] - g[(3, j)],
                        g[(0, j)],
                        g[(4, j)] / wt,
                    ];
                    let scale = r.column(j).iter().map(|x| x.norm()).fold(0.0, f64::max);
                    for (i, v) in z.iter().enumerate() {
                        worst = worst.max((v - r[(i, j)]).norm() / scale);
                    }
                }
            }
        }
    }
    assert!(
        worst < 1e-9,
        "loop differs from the plant builder's by {worst:e}"
    );
}

#[test]
fn loop_matches_the_plant_builders_plant_closed_by_eq9() {
    // Positions only, and with force sensing (four measurements, hand and environment with
    // damping and an environment mass, so the force measurements have feedthrough).
    check_against_plant_builder(&unit_weight_config(Delay::default(), false), &soft_pd());
    check_against_plant_builder(
        &unit_weight_config(Delay::default(), true),
        &with_forces(&soft_pd(), 12.0, 0.1),
    );
    // A Padé delay of order 2 each way: the plant builder's W_T on f_sa, x_s and f_e.
    let d = Delay {
        delay_s: 0.02,
        pade_order: 2,
    };
    check_against_plant_builder(&unit_weight_config(d, false), &soft_pd());
    check_against_plant_builder(
        &unit_weight_config(d, true),
        &with_forces(&soft_pd(), 12.0, 0.1),
    );
}

/// The loop equations written out for the PD coupling with springs H and E and the exact
/// delay: `x_m = (f_ha − n_f C e)/Z_m`, `x_s = (f_ea + W C e)/Z_s`, `e = x_m/n_p − W x_s`,
/// `Z = m s² + b s + k + K_imp`, `W = e^{−sT}`.
fn hand_loop(sys: &TeleopSystem, t: f64, s: C, f_ha: f64, f_ea: f64) -> [C; 5] {
    let z = |d: &Device, k_imp: f64| {
        d.mass_kg * s * s + d.damping_n_s_per_m * s + d.stiffness_n_per_m + k_imp
    };
    let zm = z(&sys.master, sys.hand.stiffness_n_per_m);
    let zs = z(&sys.slave, sys.environment.stiffness_n_per_m);
    let w = (-s * t).exp();
    let c = pd_tf(s);
    let (n_p, n_f) = (sys.n_p, sys.n_f);
    // e (1 + n_f C/(n_p Z_m) + W² C/Z_s) = f_ha/(n_p Z_m) − W f_ea/Z_s
    let e = (f_ha / (n_p * zm) - w * f_ea / zs) / (1.0 + n_f * c / (n_p * zm) + w * w * c / zs);
    let x_m = (f_ha - n_f * c * e) / zm;
    let x_s = (f_ea + w * c * e) / zs;
    let f_e = f_ea - sys.environment.stiffness_n_per_m * x_s;
    // The last output is f_sa as applied at the slave, after the command delay.
    [-n_f * c * e, n_f * f_e, x_m, n_p * x_s, w * c * e]
}

#[test]
fn exact_closure_matches_hand_written_loop_equations() {
    let sys = kappa1_system().with_environment_spring(300.0).unwrap();
    let sys = TeleopSystem {
        hand: Impedance {
            stiffness_n_per_m: 80.0,
            ..Default::default()
        },
        ..sys
    };
    let ol = OpenLoop::new(&sys, &positions()).unwrap();
    let mut exact = ExactLoop::new(&ol, &pd()).unwrap();
    let cl = closed_loop(&sys, &pd(), &positions(), &Delays::none(), 1).unwrap();
    for t in [0.0, 0.002, 0.02] {
        for w in [0.3, 7.0, 31.0, 150.0, 900.0] {
            let g = exact.response(&Delays::symmetric(t), w).unwrap();
            let s = C::new(0.0, w);
            for (j, (f_ha, f_ea)) in [(1.0, 0.0), (0.0, 1.0)].into_iter().enumerate() {
                let hand = hand_loop(&sys, t, s, f_ha, f_ea);
                for (i, h) in hand.iter().enumerate() {
                    assert!(
                        rel(g[(i, j)], *h) < 1e-10,
                        "T={t} ω={w} out {i} in {j}: {} vs {h}",
                        g[(i, j)]
                    );
                }
            }
            if t == 0.0 {
                let g_ss = freqresp(&cl, w).unwrap();
                assert!((g_ss - &g).norm() <= 1e-10 * g.norm());
            }
        }
    }
}

/// The gains of `control::IdealLaw` (eq. 5), read off by stepping it on unit vectors.
fn ideal_law_gains(sys: &TeleopSystem) -> Ss {
    let n_m = sys.master.mass_kg / sys.slave.mass_kg;
    let mut law = IdealLaw::new(sys.n_f, sys.n_p, n_m).unwrap();
    let mut d = DMatrix::zeros(2, 2);
    for j in 0..2 {
        let mut y = [0.0; 2];
        y[j] = 1.0;
        let mut u = [0.0; 2];
        law.step(&y, &mut u).unwrap();
        d[(0, j)] = u[0];
        d[(1, j)] = u[1];
    }
    Ss::gain(d, teleop_synth::Continuous).unwrap()
}

#[test]
fn ideal_law_scales_forces_and_positions_exactly() {
    let layout =
        layout_from_names(&names(&["f_h_meas", "f_e_meas"]), &names(&["f_ma", "f_sa"])).unwrap();
    let w = logspace(-1.0, 3.0, 81);
    for e in [0.0, 10.0, 2000.0] {
        let sys = kappa1_system().with_environment_spring(e).unwrap();
        let k = ideal_law_gains(&sys);
        let cl = closed_loop(&sys, &k, &layout, &Delays::none(), 1).unwrap();
        assert!(spectral_abscissa(cl.a()).unwrap() < 0.0, "E = {e}");
        let bode = closed_loop_bode(&sys, &k, &layout, &Delays::none(), &w).unwrap();
        for input in EXOGENOUS {
            let c = |o: &str| bode.curve(o, input).unwrap();
            let (fm, fe) = (c("f_ma"), c("n_f*f_e"));
            let (xm, xs) = (c("x_m"), c("n_p*x_s"));
            for i in 0..w.len() {
                let scale = fm.magnitude[i].max(fe.magnitude[i]).max(1e-300);
                assert!((fm.magnitude[i] - fe.magnitude[i]).abs() <= 1e-9 * scale);
                assert!((xm.magnitude[i] - xs.magnitude[i]).abs() <= 1e-9 * xm.magnitude[i]);
                assert!(xm.magnitude[i] > 0.0);
            }
            if e > 0.0 {
                assert!(
                    fm.magnitude.iter().all(|m| *m > 0.0),
                    "force response vanishes"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 2. Continuous stability with delay: Nyquist against Padé eigenvalues.

/// Closed-loop eigenvalues in the right half-plane of the Padé loop of order `q`.
fn pade_unstable_count(ol: &OpenLoop, k: &Ss, t: f64, q: usize) -> (usize, f64) {
    let cl = teleop_synth::analysis::teleop_loop::closed_loop_from(ol, k, &Delays::symmetric(t), q)
        .unwrap();
    let ev = eigenvalues(cl.a()).unwrap();
    let n = ev.iter().filter(|l| l.re > 0.0).count();
    (n, ev.iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max))
}

#[test]
fn nyquist_counts_match_high_order_pade_eigenvalues() {
    let sys = kappa1_system();
    let ol = OpenLoop::new(&sys, &positions()).unwrap();
    let k = pd();
    let mut nyq = NyquistLoop::new(&ol, &k).unwrap();
    assert_eq!(nyq.open_loop_unstable_poles(), 0);
    // Delays below, near and well beyond the first loss (≈ 2.8 ms for this coupling): the
    // number of closed-loop right-half-plane poles grows by pairs.
    let mut seen = std::collections::BTreeSet::new();
    for t in [
        0.0, 0.001, 0.0025, 0.0027, 0.0029, 0.004, 0.008, 0.015, 0.03, 0.06, 0.1,
    ] {
        let v = nyq.verdict(&Delays::symmetric(t)).unwrap();
        let q = if t == 0.0 { 1 } else { 40 };
        let (n, sigma) = pade_unstable_count(&ol, &k, t, q);
        assert_eq!(
            v.closed_loop_unstable_poles, n as i64,
            "T = {t}: Nyquist Z = {} but the Padé({q}) loop has {n} (abscissa {sigma})",
            v.closed_loop_unstable_poles
        );
        assert_eq!(v.stable, n == 0);
        seen.insert(n);
    }
    assert!(
        seen.len() >= 3,
        "the delays should cross more than one pole pair: {seen:?}"
    );
}

#[test]
fn nyquist_counts_unstable_controller_poles() {
    // The PD coupling with its filter pole mirrored to +200 rad/s: P = 1.
    let sys = kappa1_system();
    let ol = OpenLoop::new(&sys, &positions()).unwrap();
    for (kp, kd) in [(2000.0, 40.0), (100.0, 0.5)] {
        let k = pd_with(kp, kd, 1.0 / 200.0, 10.0, 40.0, -1.0);
        let mut nyq = NyquistLoop::new(&ol, &k).unwrap();
        assert_eq!(nyq.open_loop_unstable_poles(), 1);
        for t in [0.0, 0.001, 0.01] {
            let v = nyq.verdict(&Delays::symmetric(t)).unwrap();
            let (n, _) = pade_unstable_count(&ol, &k, t, if t == 0.0 { 1 } else { 24 });
            assert_eq!(v.closed_loop_unstable_poles, n as i64, "kp={kp} T={t}");
        }
    }
}

#[test]
fn pade_growth_rate_converges_to_the_nyquist_boundary() {
    let sys = kappa1_system();
    let k = pd();
    let sweep = delay_sweep(
        &sys,
        &k,
        None,
        &positions(),
        &DelaySweepOptions {
            t_max_s: 0.01,
            t_min_s: 1e-3,
            points_per_decade: 8,
            ..Default::default()
        },
        Progress::quiet(),
    )
    .unwrap();
    let Boundary::Lost {
        stable_up_to,
        first_unstable,
    } = sweep.continuous.boundary
    else {
        panic!(
            "expected a delay limit, got {:?}",
            sweep.continuous.boundary
        );
    };
    assert!(first_unstable - stable_up_to <= 1e-3 * first_unstable + 1e-6);
    // Every point: the converged Padé loop agrees with the exact-delay verdict.
    for p in sweep.continuous.points.iter().filter(|p| p.value > 0.0) {
        let v = &p.verdict;
        assert_eq!(v.method, Method::Nyquist);
        assert_eq!(v.pade_stable, Some(v.stable), "T = {}", p.value);
    }
    // Around the boundary the growth rate changes sign.
    let at = |t: f64| {
        sweep
            .continuous
            .points
            .iter()
            .find(|p| p.value == t)
            .unwrap()
            .verdict
            .growth_rate_per_s
            .unwrap()
    };
    assert!(at(stable_up_to) < 0.0 && at(first_unstable) > 0.0);
}

// ---------------------------------------------------------------------------------------------
// 3. The sampled-data loop against the simulator.

#[test]
fn sample_delay_shifts_by_exactly_d_samples() {
    for d in 0..5 {
        let sys: DSs = sample_delay(d, 1e-3).unwrap();
        let mut st = DiscreteState::new(&sys);
        let mut y = [0.0];
        for k in 0..12 {
            st.step(&sys, &[k as f64 + 1.0], &mut y).unwrap();
            let expect = if k >= d { (k - d) as f64 + 1.0 } else { 0.0 };
            assert_eq!(y[0], expect, "d = {d}, k = {k}");
        }
    }
}

/// Run the simulator in free motion with a force pulse on the master, delay `d` samples.
fn simulate_free(kd: &DSs, d: usize, duration_s: f64) -> sim::Trace {
    let ts = kd.ts_s();
    let setup = SimSetup::with_delay(ts, d as f64 * ts, SignalLayout::positions_only()).unwrap();
    assert_eq!(setup.delay_cmd_samples, d);
    let scenario = Scenario {
        duration_s,
        operator: Operator::Force {
            force: vec![[0.0, 0.0], [0.01, 1.0], [0.05, 1.0], [0.06, 0.0]],
        },
        environment: Environment::Free,
        master: sim::Device::PAPER_MASTER,
        slave: sim::Device::PAPER_SLAVE,
        force_limit_n: None,
    };
    let mut ctl = StateSpaceController::new("pd", kd.clone());
    sim::simulate(&setup, &scenario, &mut ctl).unwrap()
}

/// Largest |x_m| over the rows of `t_s` in `[from, to)`.
fn peak(tr: &sim::Trace, from: f64, to: f64) -> f64 {
    tr.t_s
        .iter()
        .zip(&tr.x_m_m)
        .filter(|(t, _)| **t >= from && **t < to)
        .map(|(_, x)| x.abs())
        .fold(0.0, f64::max)
}

#[test]
fn sampled_verdict_agrees_with_the_simulator_across_the_delay_limit() {
    let sys = kappa1_system();
    let k = pd();
    for ts in [1e-3, 2e-3] {
        let kd = tustin(&k, ts, None).unwrap();
        let sweep = delay_sweep(
            &sys,
            &k,
            Some(&kd),
            &positions(),
            &DelaySweepOptions {
                t_max_s: 0.05,
                t_min_s: 1e-3,
                points_per_decade: 4,
                growth_curve: false,
                ..Default::default()
            },
            Progress::quiet(),
        )
        .unwrap();
        let dsweep = sweep.discrete.unwrap();
        let Boundary::Lost {
            stable_up_to,
            first_unstable,
        } = dsweep.boundary
        else {
            panic!(
                "Ts = {ts}: expected a sampled delay limit, got {:?}",
                dsweep.boundary
            );
        };
        let (d_ok, d_bad) = (
            (stable_up_to / ts).round() as usize,
            (first_unstable / ts).round() as usize,
        );
        assert_eq!(
            d_bad,
            d_ok + 1,
            "integer bisection ends on adjacent sample counts"
        );
        let checker = DiscreteChecker::new(&sys, &kd, &positions()).unwrap();
        let g_ok = checker
            .check((d_ok, d_ok))
            .unwrap()
            .growth_rate_per_s
            .unwrap();
        let g_bad = checker
            .check((d_bad, d_bad))
            .unwrap()
            .growth_rate_per_s
            .unwrap();
        assert!(g_ok < 0.0 && g_bad > 0.0, "growth {g_ok}, {g_bad}");
        // Stable side: the pulse response decays by e^{g t}; run until it has fallen 1000×.
        let dur = (3.0 * 1e3f64.ln() / -g_ok).clamp(2.0, 60.0);
        let tr = simulate_free(&kd, d_ok, dur);
        assert!(tr.diverged_at_s.is_none(), "Ts={ts} d={d_ok} diverged");
        let (early, late) = (peak(&tr, 0.0, 0.5), peak(&tr, 0.9 * dur, dur));
        assert!(
            late < 0.05 * early,
            "d={d_ok}: late {late:e} vs early {early:e}"
        );
        // Unstable side: grows by e^{g t} from about a millimetre to the 1 m divergence limit.
        let dur = (2.0 + 2.0 * 1e4f64.ln() / g_bad).min(120.0);
        let tr = simulate_free(&kd, d_bad, dur);
        assert!(
            tr.diverged_at_s.is_some(),
            "Ts={ts} d={d_bad} did not diverge in {dur} s"
        );
        // The continuous loop (exact delay) tolerates more than the sampled one.
        let cont = sweep.continuous.boundary.largest_stable().unwrap();
        assert!(
            cont > stable_up_to,
            "continuous {cont} vs sampled {stable_up_to}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 4. Sweeps.

#[test]
fn stiffness_sweep_brackets_its_boundary() {
    let sys = kappa1_system();
    let k = pd();
    let kd = tustin(&k, 1e-3, None).unwrap();
    // At 2 ms of delay each way the coupling loses stability against a stiff spring.
    let opts = StiffnessSweepOptions {
        delays: Delays::symmetric(0.002),
        points_per_decade: 4,
        ..Default::default()
    };
    let s = stiffness_sweep(&sys, &k, Some(&kd), &positions(), &opts, Progress::quiet()).unwrap();
    let Boundary::Lost {
        stable_up_to,
        first_unstable,
    } = s.continuous.boundary
    else {
        panic!(
            "expected a stiffness limit, got {:?}",
            s.continuous.boundary
        );
    };
    assert!(first_unstable - stable_up_to <= 1e-3 * first_unstable);
    for (e, want) in [(stable_up_to, true), (first_unstable, false)] {
        let v = ContinuousChecker::new(
            &sys.with_environment_spring(e).unwrap(),
            &k,
            &positions(),
            PadeOptions::default(),
            false,
        )
        .unwrap()
        .check(&Delays::symmetric(0.002))
        .unwrap();
        assert_eq!(v.stable, want, "E = {e}");
    }
    // Every point below the limit is stable, the grid is 0 plus a log grid, sorted.
    for p in &s.continuous.points {
        if p.value <= stable_up_to {
            assert!(p.verdict.stable, "E = {}", p.value);
        }
    }
    assert_eq!(s.continuous.points[0].value, 0.0);
    assert!(s
        .continuous
        .points
        .windows(2)
        .all(|w| w[0].value < w[1].value));
    // Two samples of delay at 1 ms: the sampled loop is already unstable in free motion.
    assert_eq!(s.delay_samples, Some((2, 2)));
    assert!(s.discrete.unwrap().boundary.is_unstable_at_start());
    // Without delay the PD coupling is stable against any spring, both ways (eigenvalues).
    let s0 = stiffness_sweep(
        &sys,
        &k,
        Some(&kd),
        &positions(),
        &StiffnessSweepOptions {
            points_per_decade: 3,
            ..Default::default()
        },
        Progress::quiet(),
    )
    .unwrap();
    assert!(s0.continuous.boundary.is_stable_throughout());
    assert!(s0.discrete.unwrap().boundary.is_stable_throughout());
    assert!(s0
        .continuous
        .points
        .iter()
        .all(|p| p.verdict.method == Method::Eigenvalues));
}

#[test]
fn force_reflection_loses_stability_against_stiffness_without_delay() {
    // Direct force reflection f_ma += n_f f_e on top of the coupling: a stiff enough spring
    // destabilizes it with no delay at all, so the boundary comes from eigenvalues.
    let sys = kappa1_system();
    let layout = layout_from_names(
        &names(&["f_h_meas", "f_e_meas", "x_m_meas", "x_s_meas"]),
        &names(&["f_ma", "f_sa"]),
    )
    .unwrap();
    let k = with_forces(&pd(), 4.0 * sys.n_f, 0.0);
    let s = stiffness_sweep(
        &sys,
        &k,
        None,
        &layout,
        &StiffnessSweepOptions {
            points_per_decade: 5,
            ..Default::default()
        },
        Progress::quiet(),
    )
    .unwrap();
    let e_max = s
        .continuous
        .boundary
        .largest_stable()
        .unwrap_or_else(|| panic!("expected a limit: {:?}", s.continuous.boundary));
    let at = |e: f64| {
        let cl = closed_loop(
            &sys.with_environment_spring(e).unwrap(),
            &k,
            &layout,
            &Delays::none(),
            1,
        )
        .unwrap();
        spectral_abscissa(cl.a()).unwrap()
    };
    assert!(at(e_max) < 0.0 && at(e_max * 1.01) > 0.0, "E limit {e_max}");
}

// ---------------------------------------------------------------------------------------------
// 5. The report.

/// Every file of the report exists, is not empty and is listed in the summary.
fn check_report_files(dir: &std::path::Path, summary: &AnalysisSummary) {
    for f in [
        "bode.csv",
        "bode.json",
        "bode_force.png",
        "bode_force.svg",
        "bode_position.png",
        "bode_position.svg",
        "stiffness_sweep.json",
        "stiffness_sweep.png",
        "stiffness_sweep.svg",
        "delay_sweep.json",
        "delay_sweep.png",
        "delay_sweep.svg",
        "summary.json",
        "summary.txt",
    ] {
        let path = dir.join(f);
        let len = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        assert!(len > 100, "{} missing or empty", path.display());
        assert!(summary.files.contains(&path), "{f} not listed");
    }
}

#[test]
fn report_writes_data_plots_and_a_summary() {
    let dir = std::env::temp_dir().join(format!("teleop-analysis-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let sys = kappa1_system();
    let k = pd();
    let (y, u) = (names(&["x_m_meas", "x_s_meas"]), names(&["f_ma", "f_sa"]));
    let input = AnalysisInput {
        name: "pd".into(),
        system: sys.clone(),
        controller: &k,
        discrete: None,
        ts_s: 1e-3,
        y_names: &y,
        u_names: &u,
        design_delays: Delays::none(),
    };
    let opts = AnalysisOptions {
        w_points: 60,
        stiffness: StiffnessSweepOptions {
            points_per_decade: 3,
            ..Default::default()
        },
        delay: DelaySweepOptions {
            points_per_decade: 4,
            growth_curve: false,
            ..Default::default()
        },
        progress: Progress::quiet(),
        ..Default::default()
    };
    let summary = write_analysis(&dir, &input, &opts).unwrap();
    check_report_files(&dir, &summary);
    // The summary is what the sweeps give directly.
    let kd = tustin(&k, 1e-3, None).unwrap();
    let direct = delay_sweep(
        &sys,
        &k,
        Some(&kd),
        &positions(),
        &opts.delay,
        Progress::quiet(),
    )
    .unwrap();
    assert_eq!(summary.delay_continuous, direct.continuous.boundary);
    assert_eq!(summary.delay_discrete, direct.discrete.map(|d| d.boundary));
    assert!(summary.stable && summary.stable_in_contact);
    assert!(summary.largest_stable_delay_continuous_s.unwrap() > 0.002);
    assert_eq!(summary.largest_stable_e_continuous_n_per_m, None);
    assert!(summary.stiffness_continuous.is_stable_throughout());
    // The coupling's static force scaling: f_ma = −n_f c and f_sa = c balance f_e at DC.
    let fs = summary.static_force_scaling.unwrap();
    assert!(fs > 0.0 && fs.is_finite());
    let text = std::fs::read_to_string(dir.join("summary.txt")).unwrap();
    assert!(text.contains("one-way delay, continuous") && text.contains("stable up to"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["delay_continuous"]["kind"], "lost");
    let csv = std::fs::read_to_string(dir.join("bode.csv")).unwrap();
    assert_eq!(csv.lines().count(), 61);
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .contains("contact:n_f*f_e/f_ha:db"));
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------------
// 6. Errors.

#[test]
fn bad_inputs_are_errors_not_panics() {
    let sys = kappa1_system();
    // A controller with the wrong number of inputs for its names.
    let k3 = Ss::gain(DMatrix::zeros(2, 3), teleop_synth::Continuous).unwrap();
    let e = closed_loop(&sys, &k3, &positions(), &Delays::none(), 1).unwrap_err();
    assert!(matches!(e, SynthError::Dimension(_)), "{e}");
    // An unknown signal name.
    let e = layout_from_names(&names(&["x_q"]), &names(&["f_ma", "f_sa"])).unwrap_err();
    assert!(e.to_string().contains("x_q"));
    // A negative delay, a non-finite stiffness.
    let e = closed_loop(&sys, &pd(), &positions(), &Delays::symmetric(-1.0), 2).unwrap_err();
    assert!(matches!(e, SynthError::InvalidArgument(_)), "{e}");
    assert!(sys.with_environment_spring(f64::NAN).is_err());
    // Devices without a local loop (a free mass) put open-loop poles on the axis: the Nyquist
    // test refuses rather than guessing.
    let free = TeleopSystem {
        master: Device {
            mass_kg: 0.8,
            damping_n_s_per_m: 0.0,
            stiffness_n_per_m: 0.0,
        },
        ..sys.clone()
    };
    let ol = OpenLoop::new(&free, &positions()).unwrap();
    let e = NyquistLoop::new(&ol, &pd()).unwrap_err();
    assert!(matches!(e, SynthError::Assumption(_)), "{e}");
    // A delayed loop with direct feedthrough (neutral type) is refused too.
    let mass_env = sys
        .with_environment(Impedance {
            stiffness_n_per_m: 10.0,
            damping_n_s_per_m: 0.0,
            mass_kg: 0.2,
        })
        .unwrap();
    let layout = layout_from_names(
        &names(&["f_h_meas", "f_e_meas", "x_m_meas", "x_s_meas"]),
        &names(&["f_ma", "f_sa"]),
    )
    .unwrap();
    let mut kf = with_forces(&pd(), 0.0, 0.0);
    let mut d = kf.d().clone();
    d[(1, 1)] = 1.0; // f_sa += f_e: a loop through the environment mass' feedthrough
    kf = Ss::new(kf.a().clone(), kf.b().clone(), kf.c().clone(), d).unwrap();
    let ol = OpenLoop::new(&mass_env, &layout).unwrap();
    let e = NyquistLoop::new(&ol, &kf).unwrap_err();
    assert!(matches!(e, SynthError::Assumption(_)), "{e}");
    // An empty or inverted sweep range.
    let bad = StiffnessSweepOptions {
        e_min_n_per_m: 10.0,
        e_max_n_per_m: 1.0,
        ..Default::default()
    };
    assert!(stiffness_sweep(&sys, &pd(), None, &positions(), &bad, Progress::quiet()).is_err());
}

#[test]
fn round_trip_gain_below_one_means_no_delay_destabilizes() {
    let sys = kappa1_system();
    let ol = OpenLoop::new(&sys, &positions()).unwrap();
    let opts = DelaySweepOptions {
        t_max_s: 0.2,
        t_min_s: 1e-3,
        points_per_decade: 6,
        growth_curve: false,
        ..Default::default()
    };
    // The soft coupling: below one, and indeed stable for every delay of the range.
    let soft = round_trip_gain(&ol, &soft_pd()).unwrap();
    assert!(soft.below_one, "{soft:?}");
    let s = delay_sweep(
        &sys,
        &soft_pd(),
        None,
        &positions(),
        &opts,
        Progress::quiet(),
    )
    .unwrap();
    assert!(s.continuous.boundary.is_stable_throughout());
    // The stiff one: above one, and it has a finite delay margin, found where the round trip
    // can turn −1: T·ω ≥ the phase still missing at a frequency where |ℓ| ≥ 1.
    let stiff = round_trip_gain(&ol, &pd()).unwrap();
    assert!(!stiff.below_one && stiff.peak_gain > 1.0, "{stiff:?}");
    let s = delay_sweep(&sys, &pd(), None, &positions(), &opts, Progress::quiet()).unwrap();
    assert!(s.continuous.boundary.largest_stable().is_some());
    // Delay-independent: the soft coupling at 1 s of delay is still stable.
    let mut nyq = NyquistLoop::new(&ol, &soft_pd()).unwrap();
    assert!(nyq.verdict(&Delays::symmetric(1.0)).unwrap().stable);
}
