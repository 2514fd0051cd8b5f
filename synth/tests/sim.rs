//! The simulator against what can be known without it: the ideal law's exact scaling with
//! undelayed force measurements, determinism, and divergence being caught rather than silent.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use teleop_synth::control::{IdealLaw, PositionPd};
use teleop_synth::sim::{
    simulate, simulate_observed, Environment, Operator, Scenario, SignalLayout, SimSetup,
    TickPattern,
};

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn push_scenario(env: Environment) -> Scenario {
    Scenario {
        duration_s: 2.0,
        operator: Operator::Force {
            force: vec![[0.0, 0.0], [0.2, 2.0], [2.0, 2.0]],
        },
        environment: env,
        master: teleop_synth::sim::Device::PAPER_MASTER,
        slave: teleop_synth::sim::Device::PAPER_SLAVE,
        force_limit_n: None,
    }
}

/// Eq. (5) with the assumed devices (master = 4 × slave in every coefficient, n_f = n_m n_p)
/// gives x_m = n_p x_s and f_ma = n_f f_e. The only error is that the sampled law holds forces
/// over a period while the hand force ramps and the wall force varies: O(Ts) small.
#[test]
fn ideal_law_scales_motion_and_force_without_delay() {
    let layout =
        SignalLayout::from_names(&names(&["f_h", "f_e"]), &names(&["f_ma", "f_sa"])).unwrap();
    let setup = SimSetup {
        substeps: 8,
        ..SimSetup::with_delay(1e-4, 0.0, layout).unwrap()
    };
    let wall = Environment::Wall {
        position_m: 0.0001,
        stiffness_n_per_m: 500.0,
        damping_n_s_per_m: 0.0,
    };
    let mut k = IdealLaw::new(40.0, 10.0, 4.0).unwrap();
    let tr = simulate(&setup, &push_scenario(wall), &mut k).unwrap();
    assert!(tr.diverged_at_s.is_none());
    let peak_x_m = tr.x_m_m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(peak_x_m > 1e-3, "the hand moved the master: {peak_x_m}");
    let rel_track = tr.position_tracking_rms_m(10.0) / peak_x_m;
    assert!(rel_track < 2e-3, "x_m − n_p x_s relative rms {rel_track}");
    let scale = tr
        .force_scale_achieved(0.01)
        .expect("the slave touched the wall");
    assert!((scale - 40.0).abs() < 0.05, "force scale {scale}");
}

#[test]
fn same_inputs_give_the_same_trace() {
    let layout = SignalLayout::positions_only();
    let setup = SimSetup::with_delay(1e-3, 0.02, layout).unwrap();
    let run = || {
        let mut k = PositionPd::new(300.0, 5.0, 10.0, 40.0, 1e-3, 200.0).unwrap();
        simulate(&setup, &Scenario::free_then_wall(), &mut k).unwrap()
    };
    let (a, b) = (run(), run());
    assert_eq!(a.len(), 5000);
    assert_eq!(a.x_s_m, b.x_s_m);
    assert_eq!(a.f_ma_n, b.f_ma_n);
    // Delay shows up as exactly d samples between command and application.
    let d = 20;
    assert!((d..a.len()).all(|i| a.f_sa_n[i] == a.f_sa_cmd_n[i - d].clamp(-50.0, 50.0)));
}

/// A stiff position coupling with a 100 ms round trip oscillates and grows; the simulator must
/// say so (stop and mark the time) instead of returning garbage.
#[test]
fn divergence_is_detected() {
    let layout = SignalLayout::positions_only();
    let setup = SimSetup::with_delay(1e-3, 0.05, layout).unwrap();
    let mut scenario = push_scenario(Environment::Free);
    scenario.duration_s = 30.0;
    let mut k = PositionPd::new(20000.0, 0.0, 10.0, 40.0, 1e-3, 200.0).unwrap();
    let tr = simulate(&setup, &scenario, &mut k).unwrap();
    let t = tr.diverged_at_s.expect("diverged");
    assert!(t < 30.0 && tr.len() < 30000);
}

/// The force scale of a run in which f_ma answers f_e exactly (×25) but 30 samples late, and the
/// slave bounces (contact on and off): the impulse ratio finds 25 whatever the lag, where a
/// same-instant comparison does not (the trace ends after the last answer).
#[test]
fn force_scale_is_the_impulse_ratio_and_survives_delay_and_bouncing() {
    use teleop_synth::sim::Trace;
    let (lag, n_f, n) = (30usize, 25.0, 2000usize);
    let mut tr = Trace::with_capacity(n);
    for i in 0..n {
        // Contact from sample 500 to 1700, bouncing: 40 samples on, 40 off.
        let f_e = if (500..1700).contains(&i) && (i / 40) % 2 == 0 {
            -0.5 - 0.001 * (i % 40) as f64
        } else {
            0.0
        };
        tr.f_e_n.push(f_e);
    }
    tr.f_ma_n = (0..n)
        .map(|i| i.checked_sub(lag).map_or(0.0, |j| n_f * tr.f_e_n[j]))
        .collect();
    let scale = tr.force_scale_achieved(0.05).unwrap();
    assert!((scale - n_f).abs() < 1e-9, "impulse ratio {scale}");
    // What a same-instant slope would have said: nothing like n_f.
    let (num, den) = tr
        .f_ma_n
        .iter()
        .zip(&tr.f_e_n)
        .filter(|(_, fe)| fe.abs() > 0.05)
        .fold((0.0, 0.0), |(a, b), (fma, fe)| (a + fma * fe, b + fe * fe));
    assert!(
        (num / den - n_f).abs() > 5.0,
        "same-instant slope {}",
        num / den
    );
    // No contact, no scale.
    tr.f_e_n.iter_mut().for_each(|f| *f = 0.0);
    assert_eq!(tr.force_scale_achieved(0.05), None);
}

fn pd() -> PositionPd {
    PositionPd::new(300.0, 5.0, 10.0, 40.0, 1e-3, 200.0).unwrap()
}

/// A pattern in which every step ran at a constant delay is the fixed-delay simulation, to
/// the bit; a pattern that does not cover the scenario, or starts on a skipped step, is refused.
#[test]
fn an_observed_pattern_of_every_tick_at_one_delay_is_the_fixed_delay_loop() {
    let layout = SignalLayout::positions_only();
    let setup = SimSetup {
        delay_meas_samples: 7,
        ..SimSetup::with_delay(1e-3, 0.02, layout).unwrap()
    };
    let scenario = Scenario::free_then_wall();
    let fixed = simulate(&setup, &scenario, &mut pd()).unwrap();
    let steps = fixed.len();
    let pattern = TickPattern {
        ran: vec![true; steps],
        cmd_delay_samples: vec![20; steps],
        meas_delay_samples: vec![7; steps],
        catch_up: true,
    };
    let observed = simulate_observed(&setup, &scenario, &mut pd(), &pattern).unwrap();
    assert_eq!(fixed.x_m_m, observed.x_m_m);
    assert_eq!(fixed.f_sa_n, observed.f_sa_n);

    let short = TickPattern {
        ran: vec![true; steps - 1],
        ..pattern.clone()
    };
    let e = simulate_observed(&setup, &scenario, &mut pd(), &short).unwrap_err();
    assert!(e.to_string().contains("tick pattern"), "{e}");
    let mut late_start = pattern.clone();
    late_start.ran[0] = false;
    let e = simulate_observed(&setup, &scenario, &mut pd(), &late_start).unwrap_err();
    assert!(e.to_string().contains("first step"), "{e}");
}

/// At a skipped step the actuators hold their forces; the catching-up controller steps on
/// its held inputs, the other does not, and the two loops then differ.
#[test]
fn skipped_steps_hold_the_forces_and_catch_up_steps_the_controller() {
    let layout = SignalLayout::positions_only();
    let setup = SimSetup {
        delay_meas_samples: 0,
        ..SimSetup::with_delay(1e-3, 0.0, layout).unwrap()
    };
    let scenario = Scenario::free_then_wall();
    let steps = (scenario.duration_s / setup.ts_s).round() as usize;
    // Five periods in every hundred skipped, from 1 s on.
    let ran: Vec<bool> = (0..steps).map(|k| k < 1000 || k % 100 >= 5).collect();
    let run = |catch_up| {
        let pattern = TickPattern {
            ran: ran.clone(),
            cmd_delay_samples: vec![2; steps],
            meas_delay_samples: vec![0; steps],
            catch_up,
        };
        simulate_observed(&setup, &scenario, &mut pd(), &pattern).unwrap()
    };
    let (with, without) = (run(true), run(false));
    for tr in [&with, &without] {
        for (k, &r) in ran.iter().enumerate().skip(1) {
            if !r {
                assert_eq!(tr.f_ma_n[k], tr.f_ma_n[k - 1], "f_ma not held at {k}");
                assert_eq!(
                    tr.f_sa_cmd_n[k],
                    tr.f_sa_cmd_n[k - 1],
                    "a command sent at {k}"
                );
            }
        }
    }
    assert_eq!(with.x_m_m[..1000], without.x_m_m[..1000]);
    assert_ne!(with.x_m_m[1100..], without.x_m_m[1100..]);
}

/// Why the master catches up (`master-site`'s `MasterLoop::catch_up`): with deadlines skipped
/// in bursts, the κ₁ loop whose controller steps on its held inputs through the gap stays
/// closer to the loop that ticked every period than the one whose controller stepped once
/// (printed with `--nocapture`: x_m relative RMS differences 1.5–2.2× smaller with catch-up).
#[test]
fn catching_up_on_held_inputs_stays_closer_to_the_every_tick_loop() {
    let opts = teleop_synth::design::DesignOptions {
        ts_s: 1e-3,
        ..Default::default()
    };
    let plant = teleop_synth::plant::PlantConfig::preset("kappa1").unwrap();
    let d = teleop_synth::design::design(&plant, &opts).unwrap();
    let layout = SignalLayout::from_names(&d.plant.y_names, &d.plant.u_names).unwrap();
    let setup = SimSetup {
        delay_cmd_samples: 2,
        delay_meas_samples: 0,
        ..SimSetup::with_delay(1e-3, 0.0, layout).unwrap()
    };
    let scenario = Scenario::free_then_wall();
    let controller = || teleop_synth::control::StateSpaceController::new("k1", d.discrete.clone());
    let every = simulate(&setup, &scenario, &mut controller()).unwrap();
    let steps = every.len();
    let rms = |v: &mut dyn Iterator<Item = f64>| {
        let (s, n) = v.fold((0.0, 0.0), |(s, n), x| (s + x * x, n + 1.0));
        (s / n).sqrt()
    };
    let scale = rms(&mut every.x_m_m.iter().copied());
    for (burst, period) in [(1, 20), (3, 30), (5, 50), (8, 80)] {
        let ran: Vec<bool> = (0..steps).map(|k| k < 10 || k % period >= burst).collect();
        let diff = |catch_up| {
            let pattern = TickPattern {
                ran: ran.clone(),
                cmd_delay_samples: vec![2; steps],
                meas_delay_samples: vec![0; steps],
                catch_up,
            };
            let tr = simulate_observed(&setup, &scenario, &mut controller(), &pattern).unwrap();
            rms(&mut every.x_m_m.iter().zip(&tr.x_m_m).map(|(a, b)| a - b)) / scale
        };
        let (with, without) = (diff(true), diff(false));
        eprintln!("{burst} of every {period} skipped: x_m off by {with:.5} with catch-up, {without:.5} without");
        assert!(with < without, "{burst}/{period}: {with} against {without}");
    }
}

/// The delay-variation sweep (`sim::jitter`): zero jitter is the fixed-delay loop to the bit;
/// a weakly coupled law tolerates every amplitude of the grid, a stiffer one less (small-gain
/// intuition: the variation is an uncertainty the loop gain multiplies); a loop that is
/// unstable under the fixed delay is refused.
#[test]
fn jitter_tolerance_orders_laws_by_loop_gain_and_starts_from_the_fixed_loop() {
    use teleop_synth::sim::jitter::{jitter_pattern, jitter_tolerance, JITTER_GRID_MS};
    let layout = SignalLayout::positions_only();
    let setup = SimSetup::with_delay(1e-3, 0.02, layout).unwrap();
    let scenario = Scenario::free_then_wall();
    let steps = (scenario.duration_s / 1e-3).round() as usize;
    let fixed = simulate(
        &SimSetup {
            delay_meas_samples: 20,
            ..setup.clone()
        },
        &scenario,
        &mut pd(),
    )
    .unwrap();
    // Around a delay smaller than the jitter the delay is never negative.
    let short = teleop_synth::sim::jitter::fifo_delays(2000, 1, 3, 5);
    assert!(short.iter().all(|d| *d <= 4), "{short:?}");
    let none = simulate_observed(
        &setup,
        &scenario,
        &mut pd(),
        &jitter_pattern(steps, 20, 0, 9),
    )
    .unwrap();
    assert_eq!(fixed.x_m_m, none.x_m_m);

    let law = |kp: f64, kd: f64| PositionPd::new(kp, kd, 10.0, 40.0, 1e-3, 200.0).unwrap();
    let soft = jitter_tolerance(&setup, &scenario, &mut law(30.0, 0.5), 10.0).unwrap();
    assert_eq!(
        soft.tolerated_jitter_ms,
        *JITTER_GRID_MS.last().unwrap(),
        "{soft:?}"
    );
    // Near its fixed-delay limit at 20 ms (kp = 1000 N/m oscillates at the force limit).
    let stiff = jitter_tolerance(&setup, &scenario, &mut law(500.0, 20.0), 10.0).unwrap();
    assert!(
        stiff.tolerated_jitter_ms < soft.tolerated_jitter_ms,
        "{stiff:?}"
    );
    let last = stiff.points.last().unwrap();
    assert!(
        last.diverged_seeds > 0 || last.worst_tracking_ratio > 1.5,
        "{last:?}"
    );

    let unstable = jitter_tolerance(&setup, &scenario, &mut law(1000.0, 5.0), 10.0).unwrap_err();
    assert!(unstable.to_string().contains("fixed delay"), "{unstable}");
}
