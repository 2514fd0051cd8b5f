//! The paper's passivity extension (Yan & Salcudean 1996, Section II's last paragraphs; issue 13
//! §3): the wave-variable plant, the γ of its designs, and the independent passivity check.
//!
//! The oracle is passivity itself, decided without the synthesis: the positive-real test of the
//! teleoperator's admittance `Y: [f_h, f_e] → [v_m, v_s]` on a dense grid, and
//! `‖S_b‖∞ = ‖(I − bY)(I + bY)⁻¹‖∞ ≤ 1` by the H∞ norm and by the grid maximum. Tolerances:
//! `SCATTERING_TOL = 1e-8` on ‖S_b‖ (S_b(0) = I makes a passive design's norm exactly 1),
//! `PR_TOL = 1e-9` relative on λ_min(Y + Yᴴ); frequency responses compared to `1e-9` relative
//! (`1e-6` for loops closed by an H∞ controller, whose realization rounds them to about 1e-7).
//! Invariants only: no realization matrix is asserted.
//!
//! What is measured and asserted (the numbers are in PASSIVITY_NOTES.md):
//! * γ < 1 is infeasible at EVERY scaling, not only the power-amplifying one: the wave plant's
//!   feedthrough from `a` to `r` is I (devices have mass: `v(∞) = 0`) and a stable loop has
//!   `S_b(0) = I` (a held position has no velocity). So the paper's sufficient condition is never
//!   met here; the unit-scaling design comes within 0.3 % of the floor, its ‖S_b‖∞ exceeds 1 by
//!   about 5·10⁻⁴, and the oracle finds it (narrowly) not passive.
//! * The passive design the oracle confirms is the PD coupling at `n_f = 1/n_p` (the lever of
//!   the paper's forceps example).
//! * Minimizing γ at the paper's scaling, at the study's b = 10 N·s/m, shortens the delay the
//!   loop tolerates against κ₁ on all three device sets; the design impedance b matters more than
//!   anything (at b = 0.1 the wave design holds about as long as κ₁).

// Helpers outside #[test] functions unwrap too: a failure there is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;
use std::process::Command;

use nalgebra::DMatrix;
use num_complex::Complex64;
use teleop_synth::analysis::passivity::{
    admittance, check_passivity, default_grid, ideal_scattering, ideal_scattering_norm, scattering,
    scattering_at, PassivityCheck, SCATTERING_TOL,
};
use teleop_synth::analysis::passivity_study::{
    coupling_row, delay_comparison, kappa1_row, wave_config, StudyRow, IMPEDANCES_N_S_PER_M,
    STUDY_IMPEDANCE_N_S_PER_M,
};
use teleop_synth::analysis::{Boundary, TeleopSystem};
use teleop_synth::control::position_pd_ss;
use teleop_synth::design::{design, wave_design, DesignOptions, WaveDesign};
use teleop_synth::hinf::{hinfsyn, BetaOptions, HinfOptions};
use teleop_synth::lti::lft::lft_lower;
use teleop_synth::norms::freqresp::{freqresp, logspace, ResponseEvaluator};
use teleop_synth::plant::{self, Impedance, Passivity, PlantConfig};
use teleop_synth::sim::SignalLayout;
use teleop_synth::{Ss, SynthError};

type C = Complex64;

const B: f64 = STUDY_IMPEDANCE_N_S_PER_M;

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn positions() -> SignalLayout {
    SignalLayout::from_names(&names(&["x_m_meas", "x_s_meas"]), &names(&["f_ma", "f_sa"])).unwrap()
}

fn kappa1_at(n_p: f64, n_f: f64) -> TeleopSystem {
    let mut c = PlantConfig::preset("kappa1").unwrap();
    (c.n_p, c.n_f) = (n_p, n_f);
    TeleopSystem::from_config(&c).unwrap()
}

/// A dense grid: 5000 points, 10⁻³…10⁵ rad/s.
fn dense() -> Vec<f64> {
    logspace(-3.0, 5.0, 5000)
}

fn wave(n_p: f64, n_f: f64) -> WaveDesign {
    wave_design(
        &wave_config(None, n_p, n_f).unwrap(),
        &BetaOptions::default(),
    )
    .unwrap()
}

fn wave_admittance(d: &WaveDesign) -> Ss {
    let sys = TeleopSystem::from_config(&d.config).unwrap();
    let layout = SignalLayout::from_names(&d.plant.y_names, &d.plant.u_names).unwrap();
    admittance(&sys, &d.controller, &layout).unwrap()
}

/// `1/(m s² + b s + k)` of a device at `s`.
fn device_tf(d: &plant::Device, s: C) -> C {
    1.0 / (d.mass_kg * s * s + d.damping_n_s_per_m * s + d.stiffness_n_per_m)
}

fn rel(a: &DMatrix<C>, b: &DMatrix<C>) -> f64 {
    (a - b).norm() / b.norm().max(1e-300)
}

// ---------------------------------------------------------------------------------------------
// The plant option.

#[test]
fn the_wave_option_names_its_signals_and_parses_from_toml() {
    let text = format!(
        "{}\n[passivity]\nwave_output = true\nimpedance_n_s_per_m = 10.0\n",
        plant::preset_toml("kappa1").unwrap()
    );
    let cfg = PlantConfig::from_toml_str(&text).unwrap();
    assert_eq!(cfg.wave_impedance_n_s_per_m(), Some(10.0));
    let p = plant::build(&cfg).unwrap();
    assert_eq!(&p.w_names[..2], ["wave_in_m", "wave_in_s"]);
    assert_eq!(
        &p.z_names[p.z_names.len() - 2..],
        ["wave_out_m", "wave_out_s"]
    );
    // The wave rows are outside φ and the controller's signals are unchanged.
    assert_eq!(p.phi, [0, 1]);
    assert_eq!(p.y_names, ["x_m_meas", "x_s_meas"]);
    // Off, the plant is κ₁'s.
    let off = PlantConfig {
        passivity: Some(Passivity {
            wave_output: false,
            impedance_n_s_per_m: 10.0,
        }),
        ..cfg.clone()
    };
    assert_eq!(plant::build(&off).unwrap().w_names[..2], ["f_ha", "f_ea"]);
}

#[test]
fn the_wave_option_rejects_what_it_cannot_mean() {
    let mut cfg = wave_config(None, 1.0, 1.0).unwrap();
    cfg.hand = Impedance {
        stiffness_n_per_m: 10.0,
        ..Impedance::default()
    };
    let e = plant::build(&cfg).unwrap_err().to_string();
    assert!(e.contains("plant.hand"), "{e}");
    let mut cfg = wave_config(None, 1.0, 1.0).unwrap();
    cfg.passivity = Some(Passivity {
        wave_output: true,
        impedance_n_s_per_m: 0.0,
    });
    let e = plant::build(&cfg).unwrap_err().to_string();
    assert!(e.contains("plant.passivity.impedance_n_s_per_m"), "{e}");
    // The β pipeline refuses it and says why.
    let e = design(
        &wave_config(None, 1.0, 1.0).unwrap(),
        &DesignOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, SynthError::InvalidArgument(_)), "{e}");
    assert!(e.to_string().contains("wave_design"), "{e}");
}

/// The wave plant's reflected-wave outputs.
fn wave_rows(p: &plant::TeleopPlant) -> Vec<usize> {
    ["wave_out_m", "wave_out_s"]
        .iter()
        .map(|n| p.output_index(n).unwrap())
        .collect()
}

/// With no controller the wave block is the devices' own scattering, port by port:
/// `S_i = (1 − b s P_i)/(1 + b s P_i)` (each device's admittance is `s P_i`).
#[test]
fn the_open_loop_wave_block_is_the_devices_scattering() {
    let cfg = wave_config(None, 10.0, 40.0).unwrap();
    let p = plant::build(&cfg).unwrap();
    let rows = wave_rows(&p);
    let cols: Vec<usize> = ["wave_in_m", "wave_in_s"]
        .iter()
        .map(|n| p.input_index(n).unwrap())
        .collect();
    let block = p.plant.select(&rows, &cols).unwrap();
    for w in logspace(-2.0, 4.0, 40) {
        let s = C::new(0.0, w);
        let port = |d: &plant::Device| {
            let y = s * device_tf(d, s);
            (1.0 - B * y) / (1.0 + B * y)
        };
        let expected = DMatrix::from_row_slice(
            2,
            2,
            &[
                port(&cfg.master),
                C::new(0.0, 0.0),
                C::new(0.0, 0.0),
                port(&cfg.slave),
            ],
        );
        let got = freqresp(&block, w).unwrap();
        assert!(rel(&got, &expected) < 1e-9, "ω = {w}: {got} vs {expected}");
    }
}

/// With any controller in the loop, the wave plant's `T_{a→r}` is the scattering matrix of the
/// unterminated teleoperator's admittance: the plant option and the oracle agree pointwise.
#[test]
fn the_closed_wave_block_is_the_scattering_of_the_admittance() {
    let cfg = wave_config(None, 10.0, 40.0).unwrap();
    let p = plant::build(&cfg).unwrap();
    let rows = wave_rows(&p);
    let cols = [0, 1];
    let pd = position_pd_ss(200.0, 5.0, 200.0, 10.0, 40.0).unwrap();
    let synthesized = wave_design(&cfg, &BetaOptions::default())
        .unwrap()
        .controller;
    for k in [pd, synthesized] {
        let cl = lft_lower(&p.plant, &k, p.nmeas, p.ncon).unwrap();
        let block = cl.select(&rows, &cols).unwrap();
        let sys = TeleopSystem::from_config(&cfg).unwrap();
        let y = admittance(&sys, &k, &positions()).unwrap();
        for w in logspace(-2.0, 4.0, 40) {
            let expected = scattering_at(&freqresp(&y, w).unwrap(), B).unwrap();
            let got = freqresp(&block, w).unwrap();
            // 1e-6: the H∞ controller's realization (poles from 10⁻¹ to 10⁴ rad/s and more)
            // rounds the two loops apart by about 1e-7.
            let e = rel(&got, &expected);
            assert!(e < 1e-6, "ω = {w}, K of order {}: {e:e}", k.nstates());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The oracle's algebra.

/// `Y` of the devices alone (K = 0) is `diag(s P_m, s P_s)`, and the state-space `S_b` of
/// [`scattering`] (the ports terminated) matches the formula `(I − bY)(I + bY)⁻¹` on a grid.
#[test]
fn admittance_and_scattering_agree_with_their_formulas() {
    let sys = kappa1_at(10.0, 40.0);
    let zero = Ss::new(
        DMatrix::zeros(0, 0),
        DMatrix::zeros(0, 2),
        DMatrix::zeros(2, 0),
        DMatrix::zeros(2, 2),
    )
    .unwrap();
    let y0 = admittance(&sys, &zero, &positions()).unwrap();
    let k = position_pd_ss(200.0, 5.0, 200.0, 10.0, 40.0).unwrap();
    let y = admittance(&sys, &k, &positions()).unwrap();
    for w in logspace(-2.0, 4.0, 40) {
        let s = C::new(0.0, w);
        let zero_c = C::new(0.0, 0.0);
        let expected = DMatrix::from_row_slice(
            2,
            2,
            &[
                s * device_tf(&sys.master, s),
                zero_c,
                zero_c,
                s * device_tf(&sys.slave, s),
            ],
        );
        assert!(rel(&freqresp(&y0, w).unwrap(), &expected) < 1e-9, "ω = {w}");
        for b in IMPEDANCES_N_S_PER_M {
            let by_formula = scattering_at(&freqresp(&y, w).unwrap(), b).unwrap();
            let by_ss = freqresp(&scattering(&y, b).unwrap(), w).unwrap();
            assert!(rel(&by_ss, &by_formula) < 1e-9, "ω = {w}, b = {b}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// (1) A passive design, confirmed on a dense grid and by the norm; and the unit-scaling wave
// design, as close to passive as γ gets it.

fn assert_passive(y: &Ss, what: &str) {
    for b in IMPEDANCES_N_S_PER_M {
        let c = check_passivity(y, b, &dense()).unwrap();
        let norm = c.scattering_hinf.unwrap();
        assert!(
            norm <= 1.0 + SCATTERING_TOL,
            "{what}, b = {b}: ‖S‖∞ = {norm}"
        );
        assert!(
            c.scattering_grid_max <= 1.0 + SCATTERING_TOL,
            "{what}, b = {b}: {c:?}"
        );
        assert!(
            c.positive_real && c.bounded_real && c.passive(),
            "{what}, b = {b}: {c:?}"
        );
    }
}

#[test]
fn the_lever_coupling_is_passive_by_every_test() {
    // n_f = 1/n_p: the forceps; and unit scaling.
    for (n_p, n_f) in [(10.0, 0.1), (1.0, 1.0)] {
        let k = position_pd_ss(200.0, 5.0, 200.0, n_p, n_f).unwrap();
        let y = admittance(&kappa1_at(n_p, n_f), &k, &positions()).unwrap();
        assert_passive(&y, &format!("PD coupling n_p = {n_p}, n_f = {n_f}"));
    }
}

#[test]
fn gamma_below_one_is_infeasible_at_every_scaling() {
    for (n_p, n_f) in [(1.0, 1.0), (10.0, 0.1), (10.0, 40.0)] {
        let p = plant::build(&wave_config(None, n_p, n_f).unwrap()).unwrap();
        let opts = HinfOptions {
            gamma_max: Some(1.0),
            ..HinfOptions::default()
        };
        let e = hinfsyn(&p.plant, p.nmeas, p.ncon, &opts).unwrap_err();
        assert!(
            matches!(e, teleop_synth::NumericsError::Infeasible { .. }),
            "n_p = {n_p}, n_f = {n_f}: {e}"
        );
        // The D11 bound (the wave rows' feedthrough I, stacked with what no controller can
        // change at ω → ∞) is above 1 already.
        assert!(e.to_string().contains("D11 bound"), "{e}");
    }
}

#[test]
fn the_unit_scaling_wave_design_sits_on_the_boundary() {
    let d = wave(1.0, 1.0);
    // γ_opt is within 0.3 % of its floor 1, and the wave rows bind at the peak.
    assert!(d.gamma > 1.0 && d.gamma < 1.003, "γ_opt = {}", d.gamma);
    assert!(d.closed_loop_hinf <= d.gamma / 0.98 * (1.0 + 1e-6));
    assert_eq!(d.binding, "wave_out");
    // What γ certifies: ‖S_b‖∞ ≤ γ (a block of the closed loop).
    assert!(d.scattering_hinf <= d.closed_loop_hinf);
    // The oracle, from the admittance alone, finds the synthesis loop's S_b.
    let y = wave_admittance(&d);
    let c = check_passivity(&y, B, &dense()).unwrap();
    let norm = c.scattering_hinf.unwrap();
    assert!(
        (norm - d.scattering_hinf).abs() <= 1e-6 * norm,
        "{norm} vs {}",
        d.scattering_hinf
    );
    assert!((c.scattering_grid_max - norm).abs() <= 1e-6, "{c:?}");
    // Measured: above 1 by about 5e-4 (γ allows up to 1.0106), and not passive by either test.
    assert!(norm > 1.0 + 1e-5 && norm < 1.001, "‖S_b‖∞ = {norm}");
    assert!(!c.positive_real && !c.bounded_real, "{c:?}");
}

// ---------------------------------------------------------------------------------------------
// (2) The paper's power-amplifying scaling.

#[test]
fn the_ideal_scaled_teleoperator_is_passive_only_when_n_p_n_f_is_one() {
    for b in IMPEDANCES_N_S_PER_M {
        for (n_p, n_f) in [(1.0, 1.0), (10.0, 0.1), (0.5, 2.0)] {
            // Lossless: S_bᵀ S_b = I.
            let s = ideal_scattering(n_p, n_f, b).unwrap();
            let e = (s.transpose() * &s - DMatrix::identity(2, 2)).norm();
            assert!(e < 1e-12, "n_p = {n_p}, n_f = {n_f}, b = {b}: {e}");
        }
        // n_f/n_p = 1 is not the condition: n_p = n_f = 10 amplifies power 100 times.
        assert!((ideal_scattering_norm(10.0, 10.0, b).unwrap() - 10.0).abs() < 1e-9);
        let paper = ideal_scattering_norm(10.0, 40.0, b).unwrap();
        assert!(paper > 16.0 && paper < 16.1, "b = {b}: {paper}");
    }
}

#[test]
fn the_paper_scaling_wave_design_is_far_from_passive() {
    let d = wave(10.0, 40.0);
    assert!(d.gamma > 3.0, "γ_opt = {}", d.gamma);
    let c = check_passivity(&wave_admittance(&d), B, &dense()).unwrap();
    assert!(c.scattering_hinf.unwrap() > 2.5, "{c:?}");
    assert!(!c.passive() && c.agree(), "{c:?}");
    assert!(c.pr_min_eigenvalue < -0.1, "{c:?}");
}

// ---------------------------------------------------------------------------------------------
// (3) The check can fail.

#[test]
fn non_passive_designs_are_flagged() {
    let k1 = kappa1_row(None).unwrap();
    let c = &k1.check;
    assert!(!c.positive_real && !c.bounded_real, "κ₁: {c:?}");
    assert!(
        c.scattering_hinf.unwrap() > 5.0 && c.pr_min_eigenvalue < -0.5,
        "κ₁: {c:?}"
    );
    // The same coupling that passes at n_f = 1/n_p fails at the paper's n_f = 40.
    let k = position_pd_ss(200.0, 5.0, 200.0, 10.0, 40.0).unwrap();
    let y = admittance(&kappa1_at(10.0, 40.0), &k, &positions()).unwrap();
    let c = check_passivity(&y, B, &dense()).unwrap();
    assert!(!c.positive_real && !c.bounded_real, "{c:?}");
    assert!(c.scattering_hinf.unwrap() > 4.0, "{c:?}");
}

// ---------------------------------------------------------------------------------------------
// (4) The verdict does not depend on b.

fn verdicts(y: &Ss) -> Vec<(bool, bool)> {
    IMPEDANCES_N_S_PER_M
        .iter()
        .map(|&b| {
            let c: PassivityCheck = check_passivity(y, b, &default_grid()).unwrap();
            (c.positive_real, c.bounded_real)
        })
        .collect()
}

#[test]
fn the_verdict_is_the_same_for_every_impedance() {
    let mut ys: Vec<(String, Ss)> = Vec::new();
    for (n_p, n_f) in [(10.0, 0.1), (10.0, 40.0)] {
        let k = position_pd_ss(200.0, 5.0, 200.0, n_p, n_f).unwrap();
        ys.push((
            format!("PD {n_p}/{n_f}"),
            admittance(&kappa1_at(n_p, n_f), &k, &positions()).unwrap(),
        ));
    }
    for (n_p, n_f) in [(1.0, 1.0), (10.0, 0.1), (10.0, 40.0)] {
        ys.push((
            format!("wave {n_p}/{n_f}"),
            wave_admittance(&wave(n_p, n_f)),
        ));
    }
    for (what, y) in &ys {
        let v = verdicts(y);
        assert!(
            v.iter().all(|&(pr, br)| pr == br),
            "{what}: PR and BR disagree: {v:?}"
        );
        assert!(
            v.iter().all(|x| *x == v[0]),
            "{what}: the verdict moves with b: {v:?}"
        );
    }
    // ‖S_b‖∞ itself does move with b (only the side of 1 it is on does not).
    let y = &ys[4].1;
    let n = |b: f64| {
        check_passivity(y, b, &default_grid())
            .unwrap()
            .scattering_hinf
            .unwrap()
    };
    assert!((n(0.1) - n(1000.0)).abs() > 1.0, "{} {}", n(0.1), n(1000.0));
}

// ---------------------------------------------------------------------------------------------
// (5) Reading (b): minimizing γ against κ₁, by the largest stable exact delay.

/// The largest stable one-way delay, s (∞ when stable over the whole sweep).
fn largest(b: &Boundary) -> f64 {
    match b {
        Boundary::StableThroughout { .. } => f64::INFINITY,
        Boundary::UnstableAtStart { .. } => 0.0,
        Boundary::Lost { stable_up_to, .. } => *stable_up_to,
    }
}

/// Measured, per device set (largest stable one-way delay, ms; γ_opt in brackets):
///
/// | devices | κ₁ | wave b = 0.1 | b = 1 | b = 10 | b = 100 |
/// |---|---|---|---|---|---|
/// | κ | ≥ 200 | ≥ 200 (1.585) | ≥ 200 (1.971) | 23.9 (3.088) | 1.22 (3.372) |
/// | soft1 | 25.1 | 26.0 (2.439) | 16.1 (5.326) | 7.17 (5.833) | 1.12 (5.884) |
/// | paper1 | 5.19 | 5.96 (2.228) | 1.14 (2.987) | 0.65 (3.526) | 0.34 (3.657) |
///
/// Within the wave family, the smaller γ_opt (the smaller the design impedance), the longer
/// the delay; against κ₁ the wave design at the study's b = 10 N·s/m tolerates far less, and the
/// one at b = 0.1 N·s/m about as much (a little more on soft1's and the identified devices).
#[test]
fn minimizing_gamma_and_the_tolerated_delay_against_kappa1() {
    let sets: [(&str, Option<&str>); 3] = [
        ("κ", None),
        ("soft1", Some("soft1")),
        ("paper1", Some("paper1")),
    ];
    for (name, preset) in sets {
        let devs = preset.map(|p| {
            let c = PlantConfig::preset(p).unwrap();
            (c.master, c.slave)
        });
        let d = delay_comparison(name, devs).unwrap();
        let k1 = largest(&d.kappa1);
        assert!(k1 > 0.0, "{name}: κ₁ {:?}", d.kappa1);
        for pair in d.wave.windows(2) {
            assert!(pair[1].gamma_opt > pair[0].gamma_opt, "{name}: {pair:?}");
            assert!(
                largest(&pair[1].delay) <= largest(&pair[0].delay),
                "{name}: {pair:?}"
            );
        }
        let at10 = largest(&d.at(STUDY_IMPEDANCE_N_S_PER_M).unwrap().delay);
        assert!(
            at10 > 0.0 && at10 < 0.5 * k1,
            "{name}: b = 10: {at10} s against κ₁'s {k1} s"
        );
        let at01 = largest(&d.at(0.1).unwrap().delay);
        assert!(at01 >= k1, "{name}: b = 0.1: {at01} s against κ₁'s {k1} s");
    }
}

#[test]
fn the_study_rows_carry_their_checks() {
    let r: StudyRow = coupling_row(10.0, 0.1).unwrap();
    assert!(r.check.passive() && r.synthesis.is_none());
    assert_eq!(r.verdict_by_impedance.len(), IMPEDANCES_N_S_PER_M.len());
    let mut eval = ResponseEvaluator::new(&r.admittance).unwrap();
    assert_eq!(eval.eval(1.0).unwrap().shape(), (2, 2));
}

#[test]
fn the_passivity_command_writes_its_table_json_and_plot() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("passivity-command");
    let o = Command::new(env!("CARGO_BIN_EXE_teleop-synth"))
        .args(["passivity", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("passivity.md")).unwrap();
    for row in [
        "| κ₁ (β design) |",
        "| wave, n_p = 1, n_f = 1 |",
        "| PD coupling, n_p = 10, n_f = 0.1 |",
    ] {
        assert!(md.contains(row), "{md}");
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("passivity.json")).unwrap())
            .unwrap();
    assert_eq!(j["rows"].as_array().unwrap().len(), 6);
    assert_eq!(j["delay_comparison"].as_array().unwrap().len(), 3);
    for ext in ["png", "svg"] {
        assert!(out.join(format!("scattering.{ext}")).is_file());
    }
}

// ---------------------------------------------------------------------------------------------
// Why: the structural floor, and the static reciprocity a passive 2-port needs.

/// `S_b(0) = I` (a stable loop holds a position: `Y(0) = 0`) and `S_b(∞) = I` (the devices have
/// mass: `Y(∞) = 0`), for every design: ‖S_b‖∞ ≥ 1, and hinfsyn's D11 bound is ≥ 1.
#[test]
fn the_scattering_matrix_is_the_identity_at_dc_and_at_infinity() {
    for (n_p, n_f) in [(1.0, 1.0), (10.0, 0.1), (10.0, 40.0)] {
        let y = wave_admittance(&wave(n_p, n_f));
        for b in IMPEDANCES_N_S_PER_M {
            let s0 = scattering_at(&freqresp(&y, 1e-9).unwrap(), b).unwrap();
            let d = scattering(&y, b).unwrap().d().clone();
            let id = DMatrix::<f64>::identity(2, 2);
            // Y(0) = 0 up to the rounding of the velocity realization's cancellation
            // C A (−A)⁻¹ B + C B (about 10⁻⁸ absolute; ‖X(0)‖ ≈ 10⁻²), which b amplifies.
            let y0 = freqresp(&y, 1e-9).unwrap().norm();
            assert!(y0 < 1e-7, "‖Y(0)‖ = {y0:e}");
            let e0 = (s0 - id.map(|v| C::new(v, 0.0))).norm();
            assert!(
                e0 <= 2.5 * b * y0 + 1e-12,
                "S_b(0), b = {b}: {e0:e}, ‖Y(0)‖ = {y0:e}"
            );
            assert!((d - id).norm() < 1e-9, "S_b(∞), b = {b}");
        }
    }
}

/// At low frequency `Y(jω) ≈ jω X(0)`, so `Y + Yᴴ ≈ jω (X(0) − X(0)ᵀ)`, whose eigenvalues are
/// `±ω |X₁₂(0) − X₂₁(0)|`: a passive teleoperator must have a reciprocal static compliance,
/// `X(0) = X(0)ᵀ`. Held in kinematic correspondence (`x_m = n_p x_s`, so `X₁ⱼ = n_p X₂ⱼ`),
/// reciprocity gives `X₁₂ = X₂₁ = X₁₁/n_p`, and with the master held still (`x_m = 0`) the hand
/// force `f_h = −(X₁₂/X₁₁) f_e = −f_e/n_p`: the force scaling of a lever, `n_f = 1/n_p`. A design
/// asked for `n_f = 40` at `n_p = 10` cannot be reciprocal; and H∞ cannot enforce the equality
/// at all near DC, where the violation `≈ b ω |ΔX|` of ‖S_b‖ − 1 vanishes under any γ > 1.
#[test]
fn the_low_frequency_violation_is_the_static_non_reciprocity() {
    for (n_p, n_f) in [(1.0, 1.0), (10.0, 0.1), (10.0, 40.0)] {
        let y = wave_admittance(&wave(n_p, n_f));
        let w = 1e-4;
        let yw = freqresp(&y, w).unwrap();
        let x = &yw / C::new(0.0, w);
        let asym = (x[(0, 1)] - x[(1, 0)]).norm();
        let lam = check_passivity(&y, B, &[w]).unwrap().pr_min_eigenvalue;
        assert!(asym > 1e-5, "n_p = {n_p}, n_f = {n_f}: |ΔX(0)| = {asym}");
        assert!(
            (lam / (w * asym) + 1.0).abs() < 0.01,
            "n_p = {n_p}, n_f = {n_f}: {lam} vs −{}",
            w * asym
        );
    }
}
