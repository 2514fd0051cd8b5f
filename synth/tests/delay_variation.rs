//! The design option for delay variation (issue 18, item 3; `plant::delay_variation`): the
//! plant's variation channels are the weight and the scale the module derives, and nothing
//! else changes; a design for κ₅ at 20 ms with ±2 ms passes its small-gain test at a cost in
//! β; the discrete loop it delivers survives arbitrary delay sequences of that range (so does
//! the fixed-delay design, measured: at ±2 samples the difference is not there yet), and the
//! simulated jitter sweep shows what it buys against the fixed-delay design (±3 ms against
//! the whole grid, ±30 ms, when this was written).
//!
//! The numbers are printed (`--nocapture`) for the README, "A design margin for delay
//! variation".
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use num_complex::Complex64;
use teleop_synth::control::StateSpaceController;
use teleop_synth::design::{design, Design, DesignOptions};
use teleop_synth::lti::lft::lft_lower;
use teleop_synth::norms::freqresp::{freqresp, sigma_grid};
use teleop_synth::plant::{build, DelayVariation, PlantConfig};
use teleop_synth::sim::{jitter, Scenario, SignalLayout, SimSetup, TickPattern};

const TS_S: f64 = 1e-3;
const DELAY_S: f64 = 0.020;
const RANGE_S: f64 = 0.002;

fn kappa5(variation: Option<DelayVariation>) -> PlantConfig {
    let mut cfg = PlantConfig::preset("kappa5").unwrap();
    for d in [
        &mut cfg.delay.master_to_slave,
        &mut cfg.delay.slave_to_master,
    ] {
        d.delay_s = DELAY_S;
        d.pade_order = 2;
    }
    cfg.delay.variation = variation;
    cfg
}

fn design_kappa5(variation: Option<DelayVariation>) -> Design {
    let opts = DesignOptions {
        ts_s: TS_S,
        ..Default::default()
    };
    design(&kappa5(variation), &opts).unwrap()
}

fn log_grid() -> Vec<f64> {
    (0..=160)
        .map(|i| 10f64.powf(-2.0 + 7.0 * i as f64 / 160.0))
        .collect()
}

#[test]
fn the_variation_channels_are_the_weight_and_the_scale_and_leave_the_rest_alone() {
    let v = DelayVariation::new(RANGE_S, TS_S);
    let (plain, varied) = (
        build(&kappa5(None)).unwrap(),
        build(&kappa5(Some(v))).unwrap(),
    );
    let dv_w = ["dv_cmd_hat", "dv_x_s_hat"];
    let dv_z = ["delay_variation_command", "delay_variation_x_s"];
    assert_eq!(&varied.w_names[varied.w_names.len() - 2..], dv_w);
    assert_eq!(&varied.z_names[varied.z_names.len() - 2..], dv_z);
    let idx_in = |p: &teleop_synth::plant::TeleopPlant, n: &str| p.input_index(n).unwrap();
    let idx_out = |p: &teleop_synth::plant::TeleopPlant, n: &str| p.output_index(n).unwrap();
    let weight = v.weight();
    for w in log_grid() {
        let (a, b) = (
            freqresp(&plain.plant, w).unwrap(),
            freqresp(&varied.plant, w).unwrap(),
        );
        // Every old channel is unchanged.
        for zo in plain.z_names.iter().chain(&plain.y_names) {
            for wi in plain.w_names.iter().chain(&plain.u_names) {
                let (x, y) = (
                    a[(idx_out(&plain, zo), idx_in(&plain, wi))],
                    b[(idx_out(&varied, zo), idx_in(&varied, wi))],
                );
                assert!(
                    (x - y).norm() <= 1e-8 * (1.0 + x.norm()),
                    "{zo} ← {wi} at {w}"
                );
            }
        }
        // ẑ_cmd = W f_sa; ŵ_x enters the slave position measurement with the scale.
        let s = Complex64::new(0.0, w);
        let z_cmd = b[(idx_out(&varied, dv_z[0]), idx_in(&varied, "f_sa"))];
        assert!((z_cmd - weight.eval(s)).norm() <= 1e-8 * weight.eval(s).norm().max(1e-12));
        let y_x = b[(idx_out(&varied, "x_s_meas"), idx_in(&varied, dv_w[1]))];
        let scale = v.position_scale_m_per_n;
        assert!(
            (y_x - scale).norm() <= 1e-8 * scale,
            "x_s_meas ← ŵ_x at {w}: {y_x}"
        );
    }
}

#[test]
fn a_design_for_the_variation_passes_its_small_gain_test_at_a_cost_in_beta() {
    let nominal = design_kappa5(None);
    let robust = design_kappa5(Some(DelayVariation::new(RANGE_S, TS_S)));
    let gain = robust.variation_gain.unwrap();
    println!(
        "κ₅, 20 ms: β_opt {:.4} fixed delay, {:.4} for ±{} ms (‖T_ẑŵ‖∞ = {gain:.4})",
        nominal.beta.beta,
        robust.beta.beta,
        RANGE_S * 1e3
    );
    assert!(nominal.variation_gain.is_none());
    assert!(gain < 1.0, "small-gain test: {gain}");
    assert!(
        robust.beta.beta < nominal.beta.beta,
        "robustness is paid for in β"
    );
    // Oracle for the reported norm: the closed loop's σ_max over a frequency grid.
    let p = &robust.plant;
    let cl = lft_lower(&p.plant, &robust.controller, p.nmeas, p.ncon).unwrap();
    let pick = |names: &[String], pre: &str| -> Vec<usize> {
        (0..names.len())
            .filter(|&i| names[i].starts_with(pre))
            .collect()
    };
    let sub = cl
        .select(
            &pick(&p.z_names, "delay_variation_"),
            &pick(&p.w_names, "dv_"),
        )
        .unwrap();
    let peak = sigma_grid(&sub, &log_grid())
        .unwrap()
        .into_iter()
        .fold(0.0, f64::max);
    assert!(
        peak <= gain * (1.0 + 1e-6),
        "grid {peak} above the norm {gain}"
    );
    assert!(peak >= 0.9 * gain, "grid {peak} far below the norm {gain}");
}

fn setup_and_controller(d: &Design) -> (SimSetup, StateSpaceController) {
    let layout = SignalLayout::from_names(&d.plant.y_names, &d.plant.u_names).unwrap();
    let setup = SimSetup::with_delay(TS_S, DELAY_S, layout).unwrap();
    (setup, StateSpaceController::new("H∞", d.discrete.clone()))
}

/// Per step a delay drawn uniformly from `[d − j, d + j]`, independently: jumps of any size,
/// samples used out of order — every sequence the small-gain test covers.
fn arbitrary_delays(steps: usize, d: usize, j: usize, seed: u64) -> Vec<usize> {
    let mut x = seed;
    (0..steps)
        .map(|_| {
            x = x
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            d - j + ((x >> 33) % (2 * j as u64 + 1)) as usize
        })
        .collect()
}

#[test]
fn the_discrete_loop_survives_arbitrary_delay_sequences_of_the_range_and_tolerates_more_jitter() {
    let robust = design_kappa5(Some(DelayVariation::new(RANGE_S, TS_S)));
    let nominal = design_kappa5(None);
    let scenario = Scenario::free_then_wall();
    let steps = (scenario.duration_s / TS_S).round() as usize;
    let (d, j) = (
        (DELAY_S / TS_S).round() as usize,
        (RANGE_S / TS_S).round() as usize,
    );
    let (setup, mut k) = setup_and_controller(&robust);
    for seed in 1..=5 {
        let pattern = TickPattern {
            ran: vec![true; steps],
            cmd_delay_samples: arbitrary_delays(steps, d, j, seed),
            meas_delay_samples: arbitrary_delays(steps, d, j, seed + 100),
            catch_up: false,
        };
        let tr = teleop_synth::sim::simulate_observed(&setup, &scenario, &mut k, &pattern).unwrap();
        let limit = scenario.force_limit_n.unwrap_or(f64::INFINITY);
        assert!(tr.diverged_at_s.is_none(), "seed {seed} diverged");
        assert!(
            tr.f_ma_n.iter().all(|f| f.abs() < limit),
            "seed {seed} saturated"
        );
    }
    let tol = |d: &Design| {
        let (setup, mut k) = setup_and_controller(d);
        jitter::jitter_tolerance(&setup, &scenario, &mut k, d.plant.n_p).unwrap()
    };
    let (t_nominal, t_robust) = (tol(&nominal), tol(&robust));
    println!(
        "FIFO jitter tolerated (sim, free-then-wall): ±{} ms fixed-delay design (tracking {:.3} mm), \
         ±{} ms ±{} ms design (tracking {:.3} mm)",
        t_nominal.tolerated_jitter_ms,
        t_nominal.fixed_tracking_rms_m * 1e3,
        t_robust.tolerated_jitter_ms,
        RANGE_S * 1e3,
        t_robust.fixed_tracking_rms_m * 1e3
    );
    assert!(
        t_robust.tolerated_jitter_ms >= 2.0 * t_nominal.tolerated_jitter_ms.max(RANGE_S * 1e3),
        "the variation design tolerates ±{} ms, the fixed-delay one ±{} ms",
        t_robust.tolerated_jitter_ms,
        t_nominal.tolerated_jitter_ms
    );
}

#[test]
fn bad_variations_are_refused_naming_the_field() {
    let mut cfg = kappa5(Some(DelayVariation::new(0.0, TS_S)));
    let e = build(&cfg).unwrap_err().to_string();
    assert!(e.contains("plant.delay.variation.range_s"), "{e}");
    cfg.delay.variation = Some(DelayVariation::new(RANGE_S, f64::INFINITY));
    let e = build(&cfg).unwrap_err().to_string();
    assert!(e.contains("plant.delay.variation.period_s"), "{e}");
    let text = "[delay]\nvariation = { range_s = 0.002, rate = 1 }\n";
    let base = teleop_synth::plant::preset_toml("kappa5").unwrap();
    let e = PlantConfig::from_toml_str(&base.replace("[delay]", text))
        .unwrap_err()
        .to_string();
    assert!(e.contains("rate"), "{e}");
}
