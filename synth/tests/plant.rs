//! Tests of the teleoperation generalized plant (Yan & Salcudean 1996, Fig. 6, eqs. 13–20).
//!
//! Tolerances: a frequency response `G(jω)` matches a reference `R(jω)` when
//! `max_ij |G_ij − R_ij| ≤ tol · ‖R‖_F` at every frequency (entrywise, relative to the
//! Frobenius norm of the reference at that frequency); `tol = 1e-8` against the python-control
//! fixtures and the paper's equations.
//!
//! What the paper's equations (14)–(17) get wrong (checked below, in `paper_eq14_typo_*`):
//! * Entry (2, d̂_cs) of G'11 (eq. 14) and entry (2, f̂_sa) of G'12 (eq. 15) are printed as
//!   `P_sE W_T (1 + n_f P_m E P_sE W_T³ / n_p)`. From the definition of z₂ above eq. 13,
//!   `z₂ = x_s − W_T P_m (f_h + n_f W_T f_e)/n_p` with `x_s = W_T P_sE f̂_sa` and
//!   `f_e = −E x_s`, the entry is `P_sE W_T (1 + n_f P_m E W_T² / n_p)`: the printed factor
//!   carries an extra `P_sE W_T` (the second term of the sum was factored twice). The two agree
//!   only when `E = 0`; the design example (eq. 20) has no position-transparency output, so it
//!   is unaffected.
//! * Reduction (v) below eq. 17 says "remove rows 3 and 4" for the actuator outputs; in
//!   eqs. (13)–(15) those are rows 4 and 5 (rows 3 and 4 is the numbering of eq. 20).
//! * The weights are renumbered between Sections II and III: in Section II W₂ weighs position
//!   transparency and W₃ kinematic correspondence (both "low-pass"); in eq. 20 z₂ is kinematic
//!   correspondence with W₂ and W₃, W₄ weigh the actuators.
//!
//! Everything else in (14)–(17) is consistent with Fig. 6 and is compared entry by entry, with
//! one `W_T` per direction (`W_T²` = one trip each way).

// Helpers outside #[test] functions unwrap too: a failure there is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{load, reference_dir, system};
use nalgebra::DMatrix;
use num_complex::Complex64;
use proptest::prelude::*;
use teleop_synth::delay::pade::{pade, pade_ss};
use teleop_synth::linalg::eig::eigenvalues;
use teleop_synth::lti::lft::lft_lower;
use teleop_synth::lti::tf2ss::tfm2ss;
use teleop_synth::norms::freqresp::{freqresp, logspace};
use teleop_synth::norms::hinf::hinf_norm;
use teleop_synth::plant::{
    self, Delay, Device, ErrorKind, ErrorOutput, Impedance, PlantConfig, Weight,
};
use teleop_synth::{Ss, SynthError, TransferFunction, TransferMatrix};

type C = Complex64;

/// Tolerance of frequency-response comparisons (see the file header).
const FR_TOL: f64 = 1e-8;

/// `max_ij |g − r| / ‖r‖_F`.
fn rel_fr(g: &DMatrix<C>, r: &DMatrix<C>) -> f64 {
    assert_eq!(g.shape(), r.shape(), "response shapes differ");
    let diff = g
        .iter()
        .zip(r.iter())
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    diff / r.norm()
}

fn jw(w: f64) -> C {
    C::new(0.0, w)
}

// ---------------------------------------------------------------------------------------------
// 1. The presets against the reference fixtures (python-control, eq. 20).

#[test]
fn presets_match_reference_plants() {
    assert_eq!(
        plant::preset_names(),
        [
            "kappa1", "kappa2", "kappa3", "kappa4", "kappa5", "soft1", "paper1", "paper2",
            "paper3", "paper4", "paper5"
        ]
    );
    // The paper's presets have python-control fixtures; soft1 is checked in soft_devices.rs.
    for name in plant::preset_names()
        .into_iter()
        .filter(|n| n.starts_with("kappa"))
    {
        let fx = load(&reference_dir().join("paper").join(format!("{name}.json")));
        let reference = system(&fx["plant"]);
        let p = plant::build(&PlantConfig::preset(name).unwrap()).unwrap();
        let names = |key: &str| -> Vec<String> {
            fx["signals"][key]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap().to_string())
                .collect()
        };
        // The fixtures' w, u, y names are ours; z is named by description there.
        assert_eq!(p.w_names, names("w"), "{name}: w");
        assert_eq!(p.u_names, names("u"), "{name}: u");
        assert_eq!(p.y_names, names("y"), "{name}: y");
        assert_eq!(p.z_names.len(), names("z").len(), "{name}: z");
        assert_eq!((p.nmeas, p.ncon), (2, 2));
        assert_eq!(p.phi, [0, 1], "{name}: β on the first two outputs");
        assert_eq!(p.plant.ninputs(), reference.ninputs());
        assert_eq!(p.plant.noutputs(), reference.noutputs());
        assert_eq!(
            p.plant.nstates() as u64,
            fx["plant_order_minimal"].as_u64().unwrap(),
            "{name}: minimal order"
        );
        for w in logspace(-2.0, 4.0, 31) {
            let g = freqresp(&p.plant, w).unwrap();
            let r = freqresp(&reference, w).unwrap();
            let e = rel_fr(&g, &r);
            assert!(e <= FR_TOL, "{name} at {w} rad/s: relative error {e:e}");
        }
    }
}

#[test]
fn preset_parameters_are_the_assumed_table() {
    let table = load(&reference_dir().join("paper").join("table.json"));
    let p = &table["params"];
    let cfg = PlantConfig::preset("kappa1").unwrap();
    let f = |k: &str| p[k].as_f64().unwrap();
    assert_eq!(
        cfg.master,
        Device {
            mass_kg: f("mm"),
            damping_n_s_per_m: f("bm"),
            stiffness_n_per_m: f("km")
        }
    );
    assert_eq!(
        cfg.slave,
        Device {
            mass_kg: f("ms"),
            damping_n_s_per_m: f("bs"),
            stiffness_n_per_m: f("ks")
        }
    );
    assert_eq!((cfg.n_p, cfg.n_f), (f("np"), f("nf")));
    assert!(cfg.description.contains("ASSUMED"));
}

// ---------------------------------------------------------------------------------------------
// 2. The general plant against the paper's eqs. (13)–(17), evaluated as transfer functions.

/// Polynomial `m s² + b s + k` at `s`.
fn quad(m: f64, b: f64, k: f64, s: C) -> C {
    s * s * m + s * b + k
}

/// A configuration with everything of Fig. 6: force sensing at both sites, all five outputs
/// in the paper's order, every noise and disturbance weight, impedances with mass and damping.
fn full_config(ms_delay: Delay, sm_delay: Delay) -> PlantConfig {
    let mut cfg = PlantConfig::preset("kappa1").unwrap();
    cfg.sense_force_master = true;
    cfg.sense_force_slave = true;
    cfg.master = Device {
        mass_kg: 0.5,
        damping_n_s_per_m: 20.0,
        stiffness_n_per_m: 400.0,
    };
    cfg.hand = Impedance {
        stiffness_n_per_m: 150.0,
        damping_n_s_per_m: 3.0,
        mass_kg: 0.2,
    };
    cfg.environment = Impedance {
        stiffness_n_per_m: 300.0,
        damping_n_s_per_m: 1.5,
        mass_kg: 0.05,
    };
    cfg.delay.master_to_slave = ms_delay;
    cfg.delay.slave_to_master = sm_delay;
    cfg.noise.force_master = Some(Weight::new(&[0.02, 0.2], &[1.0, 50.0]));
    cfg.noise.force_slave = Some(Weight::constant(0.005));
    cfg.noise.position_master = Some(Weight::new(&[2.5e-6, 2.5e-4], &[1.0, 300.0]));
    cfg.errors = vec![
        ErrorOutput::new(
            ErrorKind::ForceTransparencyMaster,
            Weight::new(&[0.01, 2.0, 100.0], &[1.0, 50.0, 625.0]),
        ),
        ErrorOutput::new(
            ErrorKind::PositionTransparencySlave,
            Weight::new(&[100.0, 800.0], &[1.0, 20.0]),
        ),
        ErrorOutput::new(
            ErrorKind::KinematicCorrespondence,
            Weight::new(&[1.0, 80.0, 1600.0], &[1.0, 20.0, 100.0]),
        ),
        ErrorOutput::new(
            ErrorKind::MasterEffort,
            Weight::new(&[0.07, 4.2], &[1.0, 150.0]),
        ),
        ErrorOutput::new(
            ErrorKind::SlaveEffort,
            Weight::new(&[0.5, 27.5], &[1.0, 125.0]),
        ),
    ];
    cfg
}

/// W_T of one direction at `s` (1 without delay).
fn wt(d: &Delay, s: C) -> C {
    if d.is_active() {
        pade(d.delay_s, d.pade_order).unwrap().eval(s)
    } else {
        C::new(1.0, 0.0)
    }
}

/// The plant of eq. (13), `[W_out G'11 W_in, W_out G'12; G21 W_in, G22]`, with G'11, G'12,
/// G21, G22 of eqs. (14)–(17) at `s`, for a [`full_config`]-shaped configuration. The paper has
/// one `W_T`; here `wa` is master → slave and `wb` slave → master, so each `W_T²` of the paper
/// is `wa·wb`. `printed_z2_dcs` selects the paper's printed entry (2, d̂_cs)/(2, f̂_sa)
/// instead of the one derived from the definition of z₂ (see the file header).
fn paper_plant(cfg: &PlantConfig, s: C, printed_z2_dcs: bool) -> DMatrix<C> {
    let (n_p, n_f) = (cfg.n_p, cfg.n_f);
    let dev = |d: &Device| quad(d.mass_kg, d.damping_n_s_per_m, d.stiffness_n_per_m, s).inv();
    let imp = |z: &Impedance| quad(z.mass_kg, z.damping_n_s_per_m, z.stiffness_n_per_m, s);
    let (pm, ps, h, e) = (
        dev(&cfg.master),
        dev(&cfg.slave),
        imp(&cfg.hand),
        imp(&cfg.environment),
    );
    let one = C::new(1.0, 0.0);
    let zero = C::new(0.0, 0.0);
    let pmh = pm / (one + pm * h);
    let pse = ps / (one + ps * e);
    let wa = wt(&cfg.delay.master_to_slave, s);
    let wb = wt(&cfg.delay.slave_to_master, s);
    let z2_dcs = if printed_z2_dcs {
        pse * wa * (one + pm * e * pse * wa * wa * wb * n_f / n_p)
    } else {
        pse * wa * (one + pm * e * wa * wb * n_f / n_p)
    };
    // Columns: f_ha f_ea n_fm n_fs n_pm n_ps d_cm d_cs | f_ma f_sa.
    #[rustfmt::skip]
    let g11 = [
        [zero, -wb * n_f / (one + ps * e), zero, zero, zero, zero, one, e * pse * wa * wb * n_f],
        [-wa * pmh / n_p, (ps - wa * wb * pm * n_f / n_p) / (one + ps * e), zero, zero, zero, zero,
         wa * pm * h * pmh / n_p, z2_dcs],
        [pmh, -pse * n_p, zero, zero, zero, zero, pmh, -pse * wa * n_p],
        [zero; 8],
        [zero; 8],
    ];
    #[rustfmt::skip]
    let g12 = [
        [one, e * pse * wa * wb * n_f],
        [wa * pm * h * pmh / n_p, z2_dcs],
        [pmh, -pse * wa * n_p],
        [one, zero],
        [zero, one],
    ];
    #[rustfmt::skip]
    let g21 = [
        [one / (one + pm * h), zero, one, zero, zero, zero, -h * pmh, zero],
        [zero, wb / (one + ps * e), zero, one, zero, zero, zero, -wa * wb * e * pse],
        [pmh, zero, zero, zero, one, zero, pmh, zero],
        [zero, wb * pse, zero, zero, zero, one, zero, wa * wb * pse],
    ];
    #[rustfmt::skip]
    let g22 = [
        [-h * pmh, zero],
        [zero, -wa * wb * e * pse],
        [pmh, zero],
        [zero, wa * wb * pse],
    ];
    let wv = |w: &Option<Weight>| w.as_ref().unwrap().eval(s);
    let w_in = [
        one,
        one,
        wv(&cfg.noise.force_master),
        wv(&cfg.noise.force_slave),
        wv(&cfg.noise.position_master),
        wv(&cfg.noise.position_slave),
        wv(&cfg.disturbance.master),
        wv(&cfg.disturbance.slave),
    ];
    let w_out: Vec<C> = cfg.errors.iter().map(|o| o.weight.eval(s)).collect();
    DMatrix::from_fn(9, 10, |i, j| match (i < 5, j < 8) {
        (true, true) => w_out[i] * g11[i][j] * w_in[j],
        (true, false) => w_out[i] * g12[i][j - 8],
        (false, true) => g21[i - 5][j] * w_in[j],
        (false, false) => g22[i - 5][j - 8],
    })
}

const NO_DELAY: Delay = Delay {
    delay_s: 0.0,
    pade_order: 0,
};

#[test]
fn general_plant_matches_paper_eqs_14_to_17() {
    let cases = [
        (NO_DELAY, NO_DELAY),
        // The paper's single W_T (same delay both ways) …
        (
            Delay {
                delay_s: 0.02,
                pade_order: 3,
            },
            Delay {
                delay_s: 0.02,
                pade_order: 3,
            },
        ),
        // … and different delays per direction.
        (
            Delay {
                delay_s: 0.015,
                pade_order: 2,
            },
            Delay {
                delay_s: 0.04,
                pade_order: 4,
            },
        ),
    ];
    for (ms, sm) in cases {
        let cfg = full_config(ms, sm);
        let p = plant::build(&cfg).unwrap();
        assert_eq!(
            p.w_names,
            [
                "f_ha", "f_ea", "n_fm_hat", "n_fs_hat", "n_pm_hat", "n_ps_hat", "d_cm_hat",
                "d_cs_hat"
            ]
        );
        assert_eq!(p.y_names, ["f_h_meas", "f_e_meas", "x_m_meas", "x_s_meas"]);
        assert_eq!(p.z_names.len(), 5);
        assert_eq!((p.nmeas, p.ncon), (4, 2));
        // Minimal by construction: W_cm, W_cs, W_fm, W_pm (1 each), the two sites and the
        // master model in z₂ (2 each), W1 (2), W_z2 (1), W2 (2), W3, W4 (1 each) = 17, plus the
        // Padé blocks of the command and of the expected master motion (master → slave) and of
        // f_e and x_s (slave → master).
        let q = |d: &Delay| if d.is_active() { d.pade_order } else { 0 };
        assert_eq!(p.plant.nstates(), 17 + 2 * q(&ms) + 2 * q(&sm));
        assert_eq!(p.order_before_minreal, p.plant.nstates());
        for w in [0.3, 3.0, 30.0, 300.0] {
            let g = freqresp(&p.plant, w).unwrap();
            let r = paper_plant(&cfg, jw(w), false);
            let e = rel_fr(&g, &r);
            assert!(
                e <= FR_TOL,
                "delays {ms:?}/{sm:?} at {w} rad/s: relative error {e:e}"
            );
        }
    }
}

#[test]
fn paper_eq14_typo_in_z2_slave_disturbance_entry() {
    let d = Delay {
        delay_s: 0.02,
        pade_order: 3,
    };
    let cfg = full_config(d, d);
    let p = plant::build(&cfg).unwrap();
    let z2 = p.output_index("position_transparency_slave").unwrap();
    for w in [0.3, 3.0, 30.0] {
        let g = freqresp(&p.plant, w).unwrap();
        let derived = paper_plant(&cfg, jw(w), false);
        let printed = paper_plant(&cfg, jw(w), true);
        for input in ["d_cs_hat", "f_sa"] {
            let j = p.input_index(input).unwrap();
            let ok = (g[(z2, j)] - derived[(z2, j)]).norm() / derived[(z2, j)].norm();
            let bad = (g[(z2, j)] - printed[(z2, j)]).norm() / printed[(z2, j)].norm();
            assert!(ok <= FR_TOL, "{input} at {w}: derived entry off by {ok:e}");
            assert!(
                bad > 1e-3,
                "{input} at {w}: the printed entry should differ, got {bad:e}"
            );
        }
    }
    // With E = 0 the printed and derived entries coincide (eq. 20's free-motion case).
    let mut free = cfg.clone();
    free.environment = Impedance::default();
    let (a, b) = (
        paper_plant(&free, jw(3.0), false),
        paper_plant(&free, jw(3.0), true),
    );
    assert!(rel_fr(&a, &b) < 1e-15);
}

// ---------------------------------------------------------------------------------------------
// 3. The ideal law (eq. 5) gives perfect transparency without delay, noise or disturbance.

/// The ideal law of eq. (5), generalized from rigid bodies to devices with local PD loops:
/// with `f_ma = n_f f_e` (z₁ = 0), `x_m = P_m (f_h + n_f f_e)`, and `x_s = P_s (f_e + f_sa)`,
/// asking `x_s = x_m / n_p` (z₃ = 0, hence z₂ = 0) gives
/// `f_sa = R (f_h + n_f f_e)/n_p − f_e` with `R = P_m/P_s = (m_s s² + b_s s + k_s)/(m_m s² +
/// b_m s + k_m)`, biproper, so K is proper and the loop is closed in state space. When the
/// devices are proportional (`P_s = n_m P_m`) R = 1/n_m and this is eq. (5) exactly:
/// `f_sa = (f_h + (n_f − n_m n_p) f_e)/(n_m n_p)`. `u = K y`, `y = [f̃_h, f̃_e, x̃_m, x̃_s]`.
fn ideal_controller(cfg: &PlantConfig) -> Ss {
    let (m, s) = (&cfg.master, &cfg.slave);
    let pm_den = [m.mass_kg, m.damping_n_s_per_m, m.stiffness_n_per_m];
    let ps_den = [s.mass_kg, s.damping_n_s_per_m, s.stiffness_n_per_m];
    let (n_p, n_f) = (cfg.n_p, cfg.n_f);
    let tf = |num: &[f64], den: &[f64]| TransferFunction::new(num, den).unwrap();
    let zero = tf(&[0.0], &[1.0]);
    // R/n_p and n_f R/n_p − 1 over the common denominator n_p (m_m s² + b_m s + k_m).
    let den: Vec<f64> = pm_den.iter().map(|c| c * n_p).collect();
    let r_np = tf(&ps_den, &den);
    let num2: Vec<f64> = (0..3).map(|i| n_f * ps_den[i] - n_p * pm_den[i]).collect();
    let fe_gain = tf(&num2, &den);
    let k = TransferMatrix::new(vec![
        vec![zero.clone(), tf(&[n_f], &[1.0]), zero.clone(), zero.clone()],
        vec![r_np, fe_gain, zero.clone(), zero],
    ])
    .unwrap();
    tfm2ss(&k).unwrap()
}

/// A configuration for the ideal law: forces sensed at both sites, no delay, no noise, no
/// disturbance, the three transparency outputs first.
fn ideal_config(master: Device) -> PlantConfig {
    let mut cfg = full_config(NO_DELAY, NO_DELAY);
    cfg.master = master;
    cfg.noise = Default::default();
    cfg.disturbance = Default::default();
    cfg
}

fn check_ideal_law(cfg: &PlantConfig) {
    let p = plant::build(cfg).unwrap();
    assert_eq!(p.w_names, ["f_ha", "f_ea"]);
    let k = ideal_controller(cfg);
    let cl = lft_lower(&p.plant, &k, p.nmeas, p.ncon).unwrap();
    let poles = eigenvalues(cl.a()).unwrap();
    assert!(
        poles.iter().all(|l| l.re < 0.0),
        "ideal closed loop unstable: {poles:?}"
    );
    // Transparency outputs z1..z3 from [f_ha, f_ea]; the reference scale is the same block of
    // the open loop (K = 0).
    let rows = [0, 1, 2];
    let cols = [0, 1];
    let closed = cl.select(&rows, &cols).unwrap();
    let open = p.plant.select(&rows, &cols).unwrap();
    let mut worst = 0.0_f64;
    for w in logspace(-2.0, 4.0, 61) {
        let gc = freqresp(&closed, w).unwrap();
        let go = freqresp(&open, w).unwrap();
        worst = worst.max(gc.norm() / go.norm());
    }
    assert!(
        worst <= 1e-9,
        "ideal law leaves relative transparency error {worst:e}"
    );
    // The same through the H∞ norm itself (Bruinsma–Steinbuch), not only on the grid.
    let closed_norm = hinf_norm(&closed, 1e-6).unwrap().norm;
    let open_norm = hinf_norm(&open, 1e-6).unwrap().norm;
    assert!(
        closed_norm <= 1e-9 * open_norm,
        "‖T(f_ha, f_ea → z1..z3)‖∞ = {closed_norm:e} vs open loop {open_norm:e}"
    );
    // And the transparency is not trivially zero: the effort outputs are driven.
    let effort = freqresp(&cl.select(&[3, 4], &cols).unwrap(), 3.0).unwrap();
    assert!(effort.norm() > 1e-3);
}

#[test]
fn ideal_law_eq5_is_transparent_for_proportional_devices() {
    // The preset devices: P_s = 4 P_m, so K is static and is eq. (5) itself.
    let cfg = ideal_config(PlantConfig::preset("kappa1").unwrap().master);
    let k = ideal_controller(&cfg);
    let n_m = cfg.master.mass_kg / cfg.slave.mass_kg;
    let (n_p, n_f) = (cfg.n_p, cfg.n_f);
    let eq5 = DMatrix::from_row_slice(
        2,
        4,
        &[
            0.0,
            n_f,
            0.0,
            0.0,
            1.0 / (n_m * n_p),
            (n_f - n_m * n_p) / (n_m * n_p),
            0.0,
            0.0,
        ],
    );
    for w in [0.1, 10.0, 1e3] {
        let kw = freqresp(&k, w).unwrap();
        let e = kw
            .iter()
            .zip(eq5.iter())
            .map(|(a, b)| (a - C::new(*b, 0.0)).norm())
            .fold(0.0, f64::max);
        assert!(e <= 1e-12 * n_f, "K differs from eq. (5) by {e:e}");
    }
    check_ideal_law(&cfg);
}

#[test]
fn ideal_law_is_transparent_for_dissimilar_devices() {
    // Devices that are not proportional: K = [0 n_f 0 0; R/n_p n_f R/n_p − 1 0 0] is dynamic.
    check_ideal_law(&ideal_config(Device {
        mass_kg: 0.5,
        damping_n_s_per_m: 20.0,
        stiffness_n_per_m: 400.0,
    }));
}

// ---------------------------------------------------------------------------------------------
// 4. A delay-aware plant.

#[test]
fn delay_aware_plant_builds_with_all_pass_delays() {
    let d = Delay {
        delay_s: 0.02,
        pade_order: 2,
    };
    let mut cfg = PlantConfig::preset("kappa1").unwrap();
    cfg.delay.master_to_slave = d;
    cfg.delay.slave_to_master = d;
    let delayed = plant::build(&cfg).unwrap();
    let base = plant::build(&PlantConfig::preset("kappa1").unwrap()).unwrap();
    // κ₁'s 12 states plus one Padé block (order 2) for each delayed signal: the command
    // f̂_sa + d_cs, and the measurements x_s and f_e sent back.
    assert_eq!(delayed.plant.nstates(), 12 + 3 * d.pade_order);
    assert_eq!(
        (delayed.w_names.clone(), delayed.y_names.clone()),
        (base.w_names.clone(), base.y_names.clone())
    );
    assert_eq!(delayed.delay_master_to_slave, d);
    assert_eq!(delayed.delay_slave_to_master, d);
    // The Padé block itself is all-pass.
    let block = pade_ss(d.delay_s, d.pade_order).unwrap();
    for w in logspace(-1.0, 4.0, 26) {
        let m = freqresp(&block, w).unwrap()[(0, 0)].norm();
        assert!((m - 1.0).abs() <= 1e-12, "|W_T(j{w})| = {m}");
    }
    // In the plant: x̃_s / f̂_sa carries W_T twice (there and back), z₁ / f_ea once (back).
    let y_xs = delayed.output_index("x_s_meas").unwrap();
    let u_fsa = delayed.input_index("f_sa").unwrap();
    let z1 = delayed.output_index("force_transparency_master").unwrap();
    let w_fea = delayed.input_index("f_ea").unwrap();
    for w in logspace(-1.0, 3.0, 21) {
        let gd = freqresp(&delayed.plant, w).unwrap();
        let g0 = freqresp(&base.plant, w).unwrap();
        let wt = pade(d.delay_s, d.pade_order).unwrap().eval(jw(w));
        let round_trip = gd[(y_xs, u_fsa)] / g0[(y_xs, u_fsa)];
        let one_way = gd[(z1, w_fea)] / g0[(z1, w_fea)];
        assert!(
            (round_trip.norm() - 1.0).abs() <= 1e-9,
            "round trip gain {}",
            round_trip.norm()
        );
        assert!(
            (round_trip - wt * wt).norm() <= 1e-9,
            "round trip {round_trip} vs W_T² {}",
            wt * wt
        );
        assert!(
            (one_way - wt).norm() <= 1e-9,
            "one way {one_way} vs W_T {wt}"
        );
    }
}

#[test]
fn delay_aligned_kinematic_correspondence_delays_the_master_position() {
    let d = Delay {
        delay_s: 0.03,
        pade_order: 3,
    };
    let mut cfg = PlantConfig::preset("kappa1").unwrap();
    cfg.delay.master_to_slave = d;
    cfg.errors[1].delay_aligned = true;
    let p = plant::build(&cfg).unwrap();
    // Command delay and x_m delay (3 each); the slave → master direction has none.
    assert_eq!(p.plant.nstates(), 12 + 2 * d.pade_order);
    let mut plain = PlantConfig::preset("kappa1").unwrap();
    plain.delay.master_to_slave = d;
    let q = plant::build(&plain).unwrap();
    let (z2, f_ha) = (
        p.output_index("kinematic_correspondence").unwrap(),
        p.input_index("f_ha").unwrap(),
    );
    for w in [0.5, 5.0, 50.0] {
        let wt = pade(d.delay_s, d.pade_order).unwrap().eval(jw(w));
        // f_ha moves only the master: z₂ / f_ha = W₂ W_T P_mH aligned, W₂ P_mH otherwise.
        let ratio =
            freqresp(&p.plant, w).unwrap()[(z2, f_ha)] / freqresp(&q.plant, w).unwrap()[(z2, f_ha)];
        assert!((ratio - wt).norm() <= 1e-9, "{ratio} vs {wt}");
    }
}

#[test]
fn beta_scales_only_phi() {
    let p = plant::build(&PlantConfig::preset("kappa1").unwrap()).unwrap();
    let scaled = p.with_beta(0.25).unwrap();
    let (g, gs) = (
        freqresp(&p.plant, 7.0).unwrap(),
        freqresp(&scaled, 7.0).unwrap(),
    );
    for i in 0..g.nrows() {
        let f = if p.phi.contains(&i) { 0.25 } else { 1.0 };
        for j in 0..g.ncols() {
            assert!((gs[(i, j)] - g[(i, j)] * f).norm() <= 1e-14 * g.norm());
        }
    }
    assert!(p.with_beta(-1.0).is_err());
}

// ---------------------------------------------------------------------------------------------
// 5. Configuration errors name the field.

fn kappa1_text() -> String {
    plant::preset_toml("kappa1").unwrap().to_string()
}

fn err_of(text: &str) -> SynthError {
    PlantConfig::from_toml_str(text).unwrap_err()
}

#[test]
fn malformed_toml_is_a_parse_error_with_its_location() {
    let text = kappa1_text().replace("[master]", "[master");
    let e = err_of(&text);
    assert!(matches!(e, SynthError::Parse(_)), "{e:?}");
    assert!(e.to_string().contains("line"), "{e}");
    // A wrong type names the key.
    let e = err_of(&kappa1_text().replace("n_p = 10.0", "n_p = \"ten\""));
    assert!(
        matches!(e, SynthError::Parse(_)) && e.to_string().contains("n_p"),
        "{e}"
    );
    // A misspelt key is named.
    let e = err_of(&kappa1_text().replace("mass_kg = 0.8", "mas_kg = 0.8"));
    assert!(
        matches!(e, SynthError::Parse(_)) && e.to_string().contains("mas_kg"),
        "{e}"
    );
}

#[test]
fn negative_mass_names_the_field() {
    let e = err_of(&kappa1_text().replace("mass_kg = 0.8", "mass_kg = -0.8"));
    assert!(matches!(e, SynthError::InvalidArgument(_)), "{e:?}");
    assert!(
        e.to_string().contains("plant.master.mass_kg must be > 0"),
        "{e}"
    );
    let e = err_of(&kappa1_text().replace(
        "[environment]               # E\nstiffness_n_per_m = 0.0",
        "[environment]\nstiffness_n_per_m = 1.0\nmass_kg = -1.0",
    ));
    assert!(
        e.to_string()
            .contains("plant.environment.mass_kg must be >= 0"),
        "{e}"
    );
}

#[test]
fn improper_weight_names_the_field() {
    let text = kappa1_text().replace(
        "weight = { num = [0.01, 2.0, 100.0], den = [1.0, 50.0, 625.0] }",
        "weight = { num = [1.0, 0.01, 2.0, 100.0], den = [1.0, 50.0, 625.0] }",
    );
    let e = err_of(&text);
    assert!(
        e.to_string().contains("plant.errors[0].weight is improper"),
        "{e}"
    );
    // An unstable weight too.
    let e = err_of(&kappa1_text().replace("den = [1.0, 150.0]", "den = [1.0, -150.0]"));
    assert!(
        e.to_string().contains("plant.errors[2].weight has a pole"),
        "{e}"
    );
}

#[test]
fn unknown_error_output_names_the_field() {
    let e = err_of(&kappa1_text().replace(
        "kind = \"kinematic_correspondence\"",
        "kind = \"position_tracking\"",
    ));
    assert!(matches!(e, SynthError::InvalidArgument(_)), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("plant.errors[1].kind") && msg.contains("position_tracking"),
        "{msg}"
    );
    assert!(
        msg.contains("kinematic_correspondence"),
        "the message lists the catalogue: {msg}"
    );
}

#[test]
fn other_inconsistencies_are_rejected() {
    let delay = kappa1_text().replace(
        "master_to_slave = { delay_s = 0.0, pade_order = 0 }",
        "master_to_slave = { delay_s = 0.02, pade_order = 0 }",
    );
    assert!(err_of(&delay)
        .to_string()
        .contains("plant.delay.master_to_slave.pade_order"));
    let noise = kappa1_text().replace("[noise]", "[noise]\nforce_master = { num = [0.01] }");
    assert!(err_of(&noise)
        .to_string()
        .contains("plant.noise.force_master is set but plant.sense_force_master is false"));
    let twice = kappa1_text().replace("kind = \"slave_effort\"", "kind = \"master_effort\"");
    assert!(err_of(&twice).to_string().contains("plant.errors[3].kind"));
    let aligned = kappa1_text().replace(
        "kind = \"master_effort\"",
        "kind = \"master_effort\"\ndelay_aligned = true",
    );
    assert!(err_of(&aligned)
        .to_string()
        .contains("plant.errors[2].delay_aligned"));
    let e = PlantConfig::preset("kappa9").unwrap_err().to_string();
    assert!(e.contains("kappa9") && e.contains("kappa1"), "{e}");
    // build() validates configurations made in code, too.
    let mut cfg = PlantConfig::preset("kappa1").unwrap();
    cfg.slave.stiffness_n_per_m = f64::NAN;
    assert!(plant::build(&cfg)
        .unwrap_err()
        .to_string()
        .contains("plant.slave.stiffness_n_per_m"));
}

#[test]
fn toml_round_trip() {
    for name in plant::preset_names() {
        let cfg = PlantConfig::preset(name).unwrap();
        let text = cfg.to_toml_string().unwrap();
        assert_eq!(PlantConfig::from_toml_str(&text).unwrap(), cfg, "{name}");
    }
}

// ---------------------------------------------------------------------------------------------
// Property: random devices, impedances and scalings agree with eqs. (14)–(17).

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn random_plants_match_paper_equations(
        mm in 0.1f64..2.0, bm in 1.0f64..50.0, km in 10.0f64..1000.0,
        ms in 0.05f64..1.0, bs in 1.0f64..20.0, ks in 10.0f64..500.0,
        hk in 0.0f64..300.0, hb in 0.0f64..5.0, hm in 0.0f64..0.3,
        ek in 0.0f64..1000.0, eb in 0.0f64..5.0, em in 0.0f64..0.3,
        n_p in 0.5f64..20.0, n_f in 0.5f64..50.0,
        // No delay, or 0.1 ms to 50 ms: a shorter delay (a tenth of the 1 ms loop period) is
        // not worth modelling, and its Padé poles beyond 10⁵ rad/s make the realization so
        // stiff (‖A‖ ≈ 10⁶ against devices at 10 rad/s) that its frequency response is only
        // good to ~10⁻⁷ there — a property of the realization, not of the equations checked.
        t_s in prop_oneof![Just(0.0), 1e-4f64..0.05], order in 1usize..4,
        w in 0.1f64..200.0,
    ) {
        let d = Delay { delay_s: t_s, pade_order: order };
        let mut cfg = full_config(d, d);
        cfg.master = Device { mass_kg: mm, damping_n_s_per_m: bm, stiffness_n_per_m: km };
        cfg.slave = Device { mass_kg: ms, damping_n_s_per_m: bs, stiffness_n_per_m: ks };
        cfg.hand = Impedance { stiffness_n_per_m: hk, damping_n_s_per_m: hb, mass_kg: hm };
        cfg.environment = Impedance { stiffness_n_per_m: ek, damping_n_s_per_m: eb, mass_kg: em };
        cfg.n_p = n_p;
        cfg.n_f = n_f;
        let p = plant::build(&cfg).unwrap();
        let e = rel_fr(&freqresp(&p.plant, w).unwrap(), &paper_plant(&cfg, jw(w), false));
        prop_assert!(e <= FR_TOL, "relative error {:e}", e);
    }
}
