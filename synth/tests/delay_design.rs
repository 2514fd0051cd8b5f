//! Delay-aware design, demonstrated: κ₁ (Yan & Salcudean 1996, Section III) designed without
//! delay and with a second-order Padé model of a one-way delay T ∈ {5, 20, 50, 100} ms in each
//! direction (Section II, remark 1, eq. 12; the paper's conclusion reports that designs with a
//! first-order approximation "did show greater robustness to delays"). For every design: the
//! largest one-way delay the unweighted loop tolerates, continuous (exact delay, Nyquist) and
//! sampled at Ts = 1 ms (exact sample delay, eigenvalues), with the round-trip loop gain that
//! explains it; the hard-contact limits of κ₁ and κ₅; the force scaling achieved; and the 20 ms
//! design run in the time-domain simulator with the exact 20 ms delay each way.
//!
//! The numbers are printed (`--nocapture`) for the README. The assertions are the structural
//! facts, not the numbers: a design for T tolerates T; a round-trip gain below one means no
//! delay in the range destabilizes (two independent methods agree); the 50 ms design tolerates
//! at least what the delay-free one does; the simulation stays bounded and tracks.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use teleop_synth::analysis::*;
use teleop_synth::control::StateSpaceController;
use teleop_synth::design::{design, Design, DesignOptions};
use teleop_synth::plant::PlantConfig;
use teleop_synth::sim::{self, Environment, Scenario, SignalLayout, SimSetup};

const TS_S: f64 = 1e-3;

fn design_kappa(name: &str, delay_s: f64) -> Design {
    let opts = DesignOptions {
        ts_s: TS_S,
        delay_override: (delay_s > 0.0).then_some((delay_s, 2)),
        ..Default::default()
    };
    design(&PlantConfig::preset(name).unwrap(), &opts)
        .unwrap_or_else(|e| panic!("{name} with T = {delay_s} s: design failed: {e}"))
}

fn system_and_layout(d: &Design) -> (TeleopSystem, SignalLayout) {
    (
        TeleopSystem::from_config(&d.config).unwrap(),
        layout_from_names(&d.plant.y_names, &d.plant.u_names).unwrap(),
    )
}

/// "stable to X ms" or "> range".
fn limit_ms(b: &Boundary) -> String {
    match b {
        Boundary::StableThroughout { up_to } => format!("≥ {:.0} (whole range)", up_to * 1e3),
        Boundary::UnstableAtStart { .. } => "unstable at 0".into(),
        Boundary::Lost { stable_up_to, .. } => format!("{:.2}", stable_up_to * 1e3),
    }
}

/// The boundary as a number, ∞ when stable over the whole range, −∞ when unstable at its start.
fn as_value(b: &Boundary) -> f64 {
    match b {
        Boundary::StableThroughout { .. } => f64::INFINITY,
        Boundary::UnstableAtStart { .. } => f64::NEG_INFINITY,
        Boundary::Lost { stable_up_to, .. } => *stable_up_to,
    }
}

#[test]
fn delay_aware_kappa1_designs_and_the_delays_they_tolerate() {
    let sweep_opts = DelaySweepOptions {
        points_per_decade: 6,
        growth_curve: false,
        ..Default::default()
    };
    let mut rows = Vec::new();
    for t in [0.0, 0.005, 0.02, 0.05, 0.1] {
        let d = design_kappa("kappa1", t);
        let (sys, layout) = system_and_layout(&d);
        let sweep = delay_sweep(
            &sys,
            &d.controller,
            Some(&d.discrete),
            &layout,
            &sweep_opts,
            Progress::quiet(),
        )
        .unwrap();
        let disc = sweep.discrete.as_ref().unwrap().boundary;
        let cont = sweep.continuous.boundary;
        // A design for T tolerates T: the exact delay, continuous and sampled.
        if t > 0.0 {
            let mut c =
                ContinuousChecker::new(&sys, &d.controller, &layout, PadeOptions::default(), false)
                    .unwrap();
            assert!(c.check(&Delays::symmetric(t)).unwrap().stable, "T = {t}");
            let dc = DiscreteChecker::new(&sys, &d.discrete, &layout).unwrap();
            let n = (t / TS_S).round() as usize;
            assert!(dc.check((n, n)).unwrap().stable, "T = {t}, {n} samples");
            assert!(as_value(&cont) >= t && as_value(&disc) >= t);
        }
        // Two methods: the round-trip gain below one certifies every delay; the sweeps must then
        // find no loss anywhere in the range.
        let rt = round_trip_gain(&OpenLoop::new(&sys, &layout).unwrap(), &d.controller).unwrap();
        if rt.below_one {
            assert!(cont.is_stable_throughout(), "T = {t}: {cont:?} with {rt:?}");
            assert!(disc.is_stable_throughout(), "T = {t}: {disc:?} with {rt:?}");
        }
        let contact = sys.with_environment_spring(10.0).unwrap();
        let fs = force_scaling(&contact, &d.controller, &layout, &Delays::symmetric(t), 0.0).ok();
        rows.push((t, d.beta.beta, d.controller.nstates(), cont, disc, rt, fs));
    }
    // The 50 ms design tolerates at least what the delay-free κ₁ does.
    assert!(as_value(&rows[3].3) >= as_value(&rows[0].3));
    assert!(as_value(&rows[3].4) >= as_value(&rows[0].4));
    eprintln!(
        "\n| κ₁ designed for T | β | order | largest stable T, continuous (ms) | largest stable \
         T, Ts = 1 ms (ms) | max |ℓ(jω)| (round trip) | |f_ma|/|f_e| at DC, E = 10 N/m |"
    );
    eprintln!("|---|---|---|---|---|---|---|");
    for (t, beta, order, cont, disc, rt, fs) in &rows {
        eprintln!(
            "| {} | {beta:.4} | {order} | {} | {} | {:.3} at {:.2} rad/s | {} |",
            if *t == 0.0 {
                "no delay".to_string()
            } else {
                format!("{:.0} ms (Padé 2)", t * 1e3)
            },
            limit_ms(cont),
            limit_ms(disc),
            rt.peak_gain,
            rt.peak_w_rad_s,
            fs.map_or("—".into(), |f| format!("{f:.1}"))
        );
    }
}

/// Run `scenario` with the design's discrete controller and `delay_s` each way.
fn simulate(d: &Design, scenario: &Scenario, delay_s: f64) -> sim::Trace {
    let layout = SignalLayout::from_names(&d.plant.y_names, &d.plant.u_names).unwrap();
    let setup = SimSetup::with_delay(TS_S, delay_s, layout).unwrap();
    let mut ctl = StateSpaceController::new("kappa1", d.discrete.clone());
    sim::simulate(&setup, scenario, &mut ctl).unwrap()
}

/// `(max |x_m|, rms(x_m − n_p x_s), rms(x_ref))` of a run.
fn metrics(tr: &sim::Trace, n_p: f64) -> (f64, f64, f64) {
    let x_max = tr.x_m_m.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let ref_rms = (tr.x_ref_m.iter().map(|x| x * x).sum::<f64>() / tr.len() as f64).sqrt();
    (x_max, tr.position_tracking_rms_m(n_p), ref_rms)
}

#[test]
fn twenty_ms_design_is_stable_in_simulation_with_the_exact_delay() {
    let aware = design_kappa("kappa1", 0.02);
    let nominal = design_kappa("kappa1", 0.0);
    let n_p = aware.config.n_p;
    let wall = Scenario::free_then_wall();
    let free = Scenario {
        environment: Environment::Free,
        ..Scenario::free_then_wall()
    };
    for (label, scenario) in [("free_then_wall", &wall), ("free motion", &free)] {
        let tr = simulate(&aware, scenario, 0.02);
        assert!(tr.diverged_at_s.is_none(), "{label}: diverged");
        assert_eq!(tr.len(), 5000, "{label}: the whole 5 s run");
        let (x_max, err, ref_rms) = metrics(&tr, n_p);
        // The nominal design without any delay, and with the same 20 ms (which the analysis
        // finds it tolerates: its round-trip gain is below one).
        let (_, err_nominal, _) = metrics(&simulate(&nominal, scenario, 0.0), n_p);
        let delayed_nominal = simulate(&nominal, scenario, 0.02);
        assert!(
            delayed_nominal.diverged_at_s.is_none(),
            "{label}: nominal diverged"
        );
        let (_, err_nominal_delayed, _) = metrics(&delayed_nominal, n_p);
        eprintln!(
            "{label}: 20 ms design with 20 ms delay: max |x_m| = {x_max:.4} m, \
             rms(x_m − n_p x_s) = {err:.5} m (nominal design: {err_nominal:.5} m without \
             delay, {err_nominal_delayed:.5} m with 20 ms), rms(x_ref) = {ref_rms:.4} m"
        );
        // Bounded: the master stays within the operator's reference, and the kinematic error
        // stays below the size of the commanded motion.
        let ref_max = tr.x_ref_m.iter().map(|x| x.abs()).fold(0.0, f64::max);
        assert!(x_max < ref_max, "{label}: |x_m| reached {x_max} m");
        assert!(err < ref_rms, "{label}: tracking error {err} m");
        // Settled at the end (the reference returns to 0 at 5 s and the last 0.2 s are quiet).
        let tail = &tr.x_m_m[tr.len() - 200..];
        let spread = tail.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - tail.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            spread < 0.1 * ref_max,
            "{label}: still moving by {spread} m"
        );
    }
}

#[test]
fn hard_contact_limits_and_force_scaling_of_kappa1_and_kappa5() {
    let opts = StiffnessSweepOptions {
        points_per_decade: 6,
        ..Default::default()
    };
    let mut rows = Vec::new();
    for name in ["kappa1", "kappa5"] {
        let d = design_kappa(name, 0.0);
        let (sys, layout) = system_and_layout(&d);
        let s = stiffness_sweep(
            &sys,
            &d.controller,
            Some(&d.discrete),
            &layout,
            &opts,
            Progress::quiet(),
        )
        .unwrap();
        // The design's own environment is inside the stable range.
        let e0 = d.config.environment.stiffness_n_per_m;
        assert!(as_value(&s.continuous.boundary) >= e0, "{name}");
        assert!(
            as_value(&s.discrete.as_ref().unwrap().boundary) >= e0,
            "{name}"
        );
        let scal = |e: f64, w: f64| {
            force_scaling(
                &sys.with_environment_spring(e).unwrap(),
                &d.controller,
                &layout,
                &Delays::none(),
                w,
            )
            .ok()
        };
        let sim_scale = simulate(&d, &Scenario::free_then_wall(), 0.0).force_scale_achieved(0.05);
        rows.push((
            name,
            d.beta.beta,
            s.continuous.boundary,
            s.discrete.unwrap().boundary,
            [
                scal(10.0, 0.0),
                scal(10.0, 1.0),
                scal(1000.0, 0.0),
                scal(3000.0, 0.0),
            ],
            sim_scale,
        ));
    }
    // κ₅, designed in contact, tolerates at least the stiffness κ₁ does.
    assert!(as_value(&rows[1].2) >= as_value(&rows[0].2));
    let e = |b: &Boundary| match b {
        Boundary::StableThroughout { up_to } => format!("≥ {up_to:.0} (whole range)"),
        Boundary::UnstableAtStart { .. } => "unstable at 0".into(),
        Boundary::Lost { stable_up_to, .. } => format!("{stable_up_to:.1}"),
    };
    let f = |v: &Option<f64>| v.map_or("—".into(), |x| format!("{x:.1}"));
    eprintln!(
        "\n| design | β | largest stable E, continuous (N/m) | largest stable E, Ts = 1 ms \
         (N/m) | |f_ma|/|f_e|: E=10 DC | E=10 1 rad/s | E=1000 DC | E=3000 DC | simulated \
         free_then_wall (3000 N/m wall) |"
    );
    eprintln!("|---|---|---|---|---|---|---|---|---|");
    for (name, beta, c, dsc, sc, sim_scale) in &rows {
        eprintln!(
            "| {name} | {beta:.4} | {} | {} | {} | {} | {} | {} | {} |",
            e(c),
            e(dsc),
            f(&sc[0]),
            f(&sc[1]),
            f(&sc[2]),
            f(&sc[3]),
            f(sim_scale)
        );
    }
}
