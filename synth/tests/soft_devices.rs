//! κ₁ on floating devices (preset `soft1`): where the delay-free design of Yan & Salcudean
//! (1996, Section III) goes unstable, and what designing for the delay (Section II, remark 1,
//! eq. 12: a Padé model of `W_T = e^{−sT}` in the plant) buys.
//!
//! `soft1` is κ₁ with both local PD loops at 3 rad/s instead of 30 (ζ = 0.7 kept): the paper's
//! maglev flotors are rigid bodies in free space (eq. 4), held only by a weak local loop
//! (remark 4). For the delay-free design the test asserts: stability lost, continuous (exact
//! delay, generalized Nyquist) and sampled at Ts = 1 ms (exact sample delays), below the
//! one-way delay T* = 30 ms, and unstable at T*; lost in contact against a spring below the
//! demo's 3000 N/m wall. For designs for T* with a second-order Padé model each way: with the
//! pipeline's default 2% β back-off the design is UNSTABLE at T* (a finding, asserted so that
//! a change to it is noticed); designed further inside the feasibility edge (back-off 50%) it
//! is stable from 0 to beyond T*, while the delay-free design at the same back-off is not — the
//! delay model, not the back-off alone, makes the difference. The simulator (exact delay lines)
//! agrees: at T* the delay-free design diverges in the free-then-wall scenario and in free
//! motion, the delay-aware one runs and tracks.
//!
//! The numbers are printed (`--nocapture`) for the README's "Soft devices" table; the
//! assertions are the verdicts.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use teleop_synth::analysis::*;
use teleop_synth::control::StateSpaceController;
use teleop_synth::design::{design, Design, DesignOptions};
use teleop_synth::hinf::BetaOptions;
use teleop_synth::plant::{self, PlantConfig};
use teleop_synth::sim::{self, Device, Environment, Scenario, SignalLayout, SimSetup};

const TS_S: f64 = 1e-3;
/// The one-way delay of the demonstration.
const T_STAR_S: f64 = 0.030;
/// The pipeline's default back-off (`BetaOptions::default`).
const DEFAULT_BACK_OFF: f64 = 0.02;
/// The back-off under which the delay-aware design holds T*.
const AWARE_BACK_OFF: f64 = 0.5;
/// The demo's wall stiffness (`Scenario::free_then_wall`).
const WALL_N_PER_M: f64 = 3000.0;

fn soft1() -> PlantConfig {
    PlantConfig::preset("soft1").unwrap()
}

/// soft1 designed for `delay` = (one-way T, Padé order) or none, at `back_off`.
fn design_soft(delay: Option<(f64, usize)>, back_off: f64) -> Design {
    let opts = DesignOptions {
        ts_s: TS_S,
        delay_override: delay,
        beta: BetaOptions {
            back_off,
            ..Default::default()
        },
        ..Default::default()
    };
    design(&soft1(), &opts).unwrap_or_else(|e| panic!("soft1 {delay:?}, {back_off}: {e}"))
}

fn system_and_layout(d: &Design) -> (TeleopSystem, SignalLayout) {
    (
        TeleopSystem::from_config(&d.config).unwrap(),
        layout_from_names(&d.plant.y_names, &d.plant.u_names).unwrap(),
    )
}

/// Stability at one-way delay `t_s` each way: (continuous, exact delay; sampled, round(T/Ts)).
fn stable_at(sys: &TeleopSystem, d: &Design, layout: &SignalLayout, t_s: f64) -> (bool, bool) {
    let mut c =
        ContinuousChecker::new(sys, &d.controller, layout, PadeOptions::default(), false).unwrap();
    let dc = DiscreteChecker::new(sys, &d.discrete, layout).unwrap();
    let n = (t_s / TS_S).round() as usize;
    (
        c.check(&Delays::symmetric(t_s)).unwrap().stable,
        dc.check((n, n)).unwrap().stable,
    )
}

/// The boundary as a number: ∞ when stable over the whole range, −∞ when unstable at 0.
fn as_value(b: &Boundary) -> f64 {
    match b {
        Boundary::StableThroughout { .. } => f64::INFINITY,
        Boundary::UnstableAtStart { .. } => f64::NEG_INFINITY,
        Boundary::Lost { stable_up_to, .. } => *stable_up_to,
    }
}

fn ms(b: &Boundary) -> String {
    match b {
        Boundary::StableThroughout { up_to } => format!("≥ {:.0}", up_to * 1e3),
        Boundary::UnstableAtStart { .. } => "unstable at 0".into(),
        Boundary::Lost { stable_up_to, .. } => format!("{:.1}", stable_up_to * 1e3),
    }
}

/// The largest one-way delay from 0 each loop tolerates (the `analyze` sweep, 0–200 ms).
fn delay_limits(sys: &TeleopSystem, d: &Design, layout: &SignalLayout) -> (Boundary, Boundary) {
    let opts = DelaySweepOptions {
        points_per_decade: 12,
        growth_curve: false,
        ..Default::default()
    };
    let s = delay_sweep(
        sys,
        &d.controller,
        Some(&d.discrete),
        layout,
        &opts,
        Progress::quiet(),
    )
    .unwrap();
    (s.continuous.boundary, s.discrete.unwrap().boundary)
}

#[test]
fn soft1_is_kappa1_with_only_the_local_loops_changed() {
    assert!(plant::preset_names().contains(&"soft1"));
    let soft = soft1();
    let mut k1 = PlantConfig::preset("kappa1").unwrap();
    // Same masses (and so n_m = 4 = n_f / n_p), weights, scalings, noise, disturbances.
    assert_eq!(soft.master.mass_kg, k1.master.mass_kg);
    assert_eq!(soft.slave.mass_kg, k1.slave.mass_kg);
    k1.name = soft.name.clone();
    k1.description = soft.description.clone();
    k1.master = soft.master.clone();
    k1.slave = soft.slave.clone();
    assert_eq!(k1, soft);
    // Both loops at ω_n = 3 rad/s, ζ = 0.7 (κ₁: 30 rad/s, 0.7).
    for dev in [&soft.master, &soft.slave] {
        let wn = (dev.stiffness_n_per_m / dev.mass_kg).sqrt();
        let zeta = dev.damping_n_s_per_m / (2.0 * (dev.stiffness_n_per_m * dev.mass_kg).sqrt());
        assert!(
            (wn - 3.0).abs() < 1e-12 && (zeta - 0.7).abs() < 1e-12,
            "{dev:?}"
        );
    }
    // The simulator's scenario file carries the same devices around the built-in scenario.
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/soft1-free-then-wall.toml"
    );
    let file = Scenario::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    assert_eq!(file, soft_scenario());
}

#[test]
fn delay_free_design_loses_t_star_and_the_delay_aware_one_holds_it() {
    let pade2 = Some((T_STAR_S, 2));
    let designs = [
        (
            "no delay",
            design_soft(None, DEFAULT_BACK_OFF),
            DEFAULT_BACK_OFF,
        ),
        (
            "no delay",
            design_soft(None, AWARE_BACK_OFF),
            AWARE_BACK_OFF,
        ),
        (
            "30 ms, Padé 2",
            design_soft(pade2, DEFAULT_BACK_OFF),
            DEFAULT_BACK_OFF,
        ),
        ("30 ms, Padé 2", design_soft(pade2, 0.3), 0.3),
        (
            "30 ms, Padé 2",
            design_soft(pade2, AWARE_BACK_OFF),
            AWARE_BACK_OFF,
        ),
        ("30 ms, Padé 1", design_soft(Some((T_STAR_S, 1)), 0.3), 0.3),
    ];
    let mut rows = Vec::new();
    for (label, d, back_off) in &designs {
        let (sys, layout) = system_and_layout(d);
        let (cont, disc) = delay_limits(&sys, d, &layout);
        let at_t_star = stable_at(&sys, d, &layout, T_STAR_S);
        let rt = round_trip_gain(&OpenLoop::new(&sys, &layout).unwrap(), &d.controller).unwrap();
        rows.push((label, *back_off, d, cont, disc, at_t_star, rt));
    }
    // (a) The delay-free design: stable without delay, lost below T* by both methods, unstable
    // at T* itself (the loop is not delay-independently stable: max |ℓ| > 1).
    for row in &rows[..2] {
        let (_, bo, _, cont, disc, at, rt) = row;
        assert!(cont.largest_stable().is_some(), "back-off {bo}: {cont:?}");
        assert!(
            as_value(cont) < T_STAR_S && as_value(disc) < T_STAR_S,
            "{bo}"
        );
        assert_eq!(*at, (false, false), "back-off {bo}: stable at T*");
        assert!(!rt.below_one, "back-off {bo}: {rt:?}");
    }
    // (b) Designed for T* with the pipeline's defaults: unstable at T* (continuous and sampled).
    assert_eq!(rows[2].5, (false, false), "default back-off at T*");
    // (b) Designed for T* at 50% back-off: stable at T*, and on the whole range [0, T*].
    let aware = &rows[4];
    assert_eq!(aware.5, (true, true), "back-off 50% at T*");
    assert!(as_value(&aware.3) >= T_STAR_S && as_value(&aware.4) >= T_STAR_S);
    // Its margin beyond T* is larger than the delay-free design's margin at all.
    assert!(as_value(&aware.3) > as_value(&rows[1].3));

    eprintln!(
        "\n| soft1 designed for | β back-off | β_opt | β delivered | order | largest stable T \
         from 0, continuous (ms) | same, Ts = 1 ms (ms) | stable at T* = 30 ms (cont. / disc.) \
         | max |ℓ(jω)| |"
    );
    eprintln!("|---|---|---|---|---|---|---|---|---|");
    let yn = |b: bool| if b { "yes" } else { "no" };
    for (label, bo, d, cont, disc, at, rt) in &rows {
        eprintln!(
            "| {label} | {:.0}% | {:.4} | {:.4} | {} | {} | {} | {} / {} | {:.2} at {:.1} rad/s |",
            bo * 100.0,
            d.beta.beta,
            d.beta.backed_off_beta,
            d.controller.nstates(),
            ms(cont),
            ms(disc),
            yn(at.0),
            yn(at.1),
            rt.peak_gain,
            rt.peak_w_rad_s
        );
    }
}

#[test]
fn delay_free_design_is_unstable_against_a_stiff_spring_without_delay() {
    let d = design_soft(None, DEFAULT_BACK_OFF);
    let (sys, layout) = system_and_layout(&d);
    let opts = StiffnessSweepOptions {
        points_per_decade: 10,
        ..Default::default()
    };
    let s = stiffness_sweep(
        &sys,
        &d.controller,
        Some(&d.discrete),
        &layout,
        &opts,
        Progress::quiet(),
    )
    .unwrap();
    let (c, dsc) = (s.continuous.boundary, s.discrete.unwrap().boundary);
    // The paper's κ₁ "unstable for impedances as low as 50 N/m": here too well below the wall.
    assert!(
        c.largest_stable().is_some_and(|e| e < WALL_N_PER_M),
        "{c:?}"
    );
    assert!(
        dsc.largest_stable().is_some_and(|e| e < WALL_N_PER_M),
        "{dsc:?}"
    );
    // And against the demo's wall itself, stable only for small delays, lost below T*.
    let wall = sys.with_environment_spring(WALL_N_PER_M).unwrap();
    let (wc, wd) = delay_limits(&wall, &d, &layout);
    assert!(as_value(&wc) < T_STAR_S && as_value(&wd) < T_STAR_S);
    eprintln!(
        "soft1, delay-free design: stable up to E = {:.1} N/m (continuous), {:.1} N/m (Ts = 1 \
         ms); against E = {WALL_N_PER_M} N/m up to T = {} ms (continuous), {} ms (Ts = 1 ms)",
        as_value(&c),
        as_value(&dsc),
        ms(&wc),
        ms(&wd)
    );
}

/// `Scenario::free_then_wall` on the soft1 devices (the simulator takes devices from the
/// scenario).
fn soft_scenario() -> Scenario {
    let cfg = soft1();
    let dev = |d: &teleop_synth::plant::Device| Device {
        mass_kg: d.mass_kg,
        damping_n_s_per_m: d.damping_n_s_per_m,
        stiffness_n_per_m: d.stiffness_n_per_m,
    };
    Scenario {
        master: dev(&cfg.master),
        slave: dev(&cfg.slave),
        ..Scenario::free_then_wall()
    }
}

fn run(d: &Design, scenario: &Scenario, delay_s: f64) -> sim::Trace {
    let layout = SignalLayout::from_names(&d.plant.y_names, &d.plant.u_names).unwrap();
    let setup = SimSetup::with_delay(TS_S, delay_s, layout).unwrap();
    let mut ctl = StateSpaceController::new("soft1", d.discrete.clone());
    sim::simulate(&setup, scenario, &mut ctl).unwrap()
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().map(|x| x.abs()).fold(0.0, f64::max)
}

#[test]
fn simulator_delay_free_diverges_at_t_star_delay_aware_runs() {
    let nominal = design_soft(None, DEFAULT_BACK_OFF);
    let aware = design_soft(Some((T_STAR_S, 2)), AWARE_BACK_OFF);
    let aware_default = design_soft(Some((T_STAR_S, 2)), DEFAULT_BACK_OFF);
    let n_p = nominal.config.n_p;
    let wall = soft_scenario();
    // Free motion, run longer: the free-motion instability grows at about 1.4 /s.
    let free = Scenario {
        environment: Environment::Free,
        duration_s: 12.0,
        ..soft_scenario()
    };
    let limit = wall.force_limit_n.unwrap();
    for (label, scenario) in [("free_then_wall", &wall), ("free motion, 12 s", &free)] {
        let steps = (scenario.duration_s / TS_S).round() as usize;
        // Without delay the delay-free design runs (the wall is unilateral and the operator's
        // hand holds the master, so contact alone does not destabilize it here).
        let base = run(&nominal, scenario, 0.0);
        assert!(
            base.diverged_at_s.is_none(),
            "{label}: nominal without delay"
        );
        let lost = run(&nominal, scenario, T_STAR_S);
        let t_div = lost.diverged_at_s;
        assert!(
            t_div.is_some(),
            "{label}: the delay-free design did not diverge"
        );
        let held = run(&aware, scenario, T_STAR_S);
        assert!(
            held.diverged_at_s.is_none(),
            "{label}: delay-aware diverged"
        );
        assert_eq!(held.len(), steps, "{label}: the whole run");
        let ref_max = max_abs(&held.x_ref_m);
        let ref_rms = (held.x_ref_m.iter().map(|x| x * x).sum::<f64>() / held.len() as f64).sqrt();
        let (x_max, err) = (max_abs(&held.x_m_m), held.position_tracking_rms_m(n_p));
        assert!(x_max < ref_max, "{label}: |x_m| reached {x_max} m");
        // In free motion the slave follows; at the wall it is held while the (soft) master
        // follows the hand, so x_m − n_p x_s is then the penetration the wall prevents.
        if matches!(scenario.environment, Environment::Free) {
            assert!(err < ref_rms, "{label}: tracking error {err} m");
            // Settled at the end (the reference is back at 0 from 5 s on).
            let tail = &held.x_m_m[held.len() - 1000..];
            let spread = tail.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                - tail.iter().copied().fold(f64::INFINITY, f64::min);
            assert!(
                spread < 0.01 * ref_max,
                "{label}: still moving by {spread} m"
            );
        }
        let sat = |tr: &sim::Trace| tr.f_ma_n.iter().filter(|f| f.abs() >= limit).count();
        assert_eq!(sat(&held), 0, "{label}: delay-aware design saturates");
        // The default-back-off design for T*: bounded only by the actuator limit.
        let def = run(&aware_default, scenario, T_STAR_S);
        eprintln!(
            "{label}, T = {:.0} ms: delay-free design diverged at {:.2} s; delay-aware (Padé 2, \
             back-off 50%) max |x_m| = {x_max:.4} m, rms(x_m − n_p x_s) = {err:.5} m (delay-free \
             without delay {:.5} m); delay-aware at 2% back-off: f_ma at the {limit} N limit for \
             {} of {} steps, rms error {:.3} m",
            T_STAR_S * 1e3,
            t_div.unwrap(),
            base.position_tracking_rms_m(n_p),
            sat(&def),
            def.len(),
            def.position_tracking_rms_m(n_p)
        );
        assert!(sat(&def) > def.len() / 2, "{label}: default back-off");
    }
}
