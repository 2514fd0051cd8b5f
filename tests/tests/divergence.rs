//! "The failure is caught, not silent": a loop that really goes unstable across the network is
//! caught by master-site's divergence detector (`master_site::divergence`) — fade out,
//! Disengage (the slave ramps to zero and idles on its local loop), a `Divergence` fault in
//! the recording, `divergence_trips` in the summary and the report, exit status 3.
//!
//! The unstable configuration: the position–position PD baseline with k_p = 1500 N/m and
//! k_d = 5 N·s/m through linkem at 20 ms each way. Offline first, as the test checks before it
//! runs anything: in `teleop_synth::sim` on the free-then-wall scenario *without* actuator
//! limits it diverges (a position beyond 1 m) at the loop delays the network gives (2·20 ms
//! plus a sample or two), and it stays bounded at 0–2 samples — the delay, not the gains
//! alone, makes it unstable. (The same PD is unstable for every one-way delay from 5 to 50 ms
//! tried offline; the default k_p = 300 N/m is stable at all of them.) With the 50 N limits the
//! sim's loop settles into a limit cycle: the master's command saturated 99 % of the time, the
//! slave ±12 cm from rest — the silent failure a run without the detector would end in.
//!
//! [`assert_divergence_caught`] takes any law, scenario and delay: the delay-free κ₁ design at
//! the delay where the analysis says it fails (a "soft devices" preset) plugs in as
//! `Law::Hinf { preset, design_delay_ms: 0.0, pade_order: 0 }` with a scenario whose `master`
//! and `slave` are that preset's devices.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::pair::{run_pair, Law, Link, PairRun, PairSpec};
use common::*;
use teleop_protocol::{CommandMode, EventKind, FaultCode, MasterMode, SlaveMode};
use teleop_synth::sim::Scenario;

const FADE_MS: f64 = 100.0;
const RAMP_MS: f64 = 20.0;

/// The simulator's verdict on `law` in `scenario` at a loop delay of `d` samples without
/// actuator limits: when it diverged, if it did.
fn diverges_offline(law: &Law, scenario: &Scenario, d: i64) -> Option<f64> {
    let mut sc = scenario.clone();
    sc.duration_s = 8.0;
    sc.force_limit_n = None;
    sim::simulate_law(law, &sc, d).diverged_at_s
}

/// Runs `law` in `scenario` over linkem at `delay_ms` each way and checks the divergence is
/// caught: first that the simulator calls the loop unstable at that delay, then every outcome
/// of the catch. The sites simulate the scenario's devices: for a preset with other devices
/// than the paper's, give a scenario with the preset's `master` and `slave`.
pub fn assert_divergence_caught(
    name: &str,
    law: Law,
    scenario: Scenario,
    delay_ms: f64,
) -> PairRun {
    let loop_delay = (2.0 * delay_ms).round() as i64;
    for d in loop_delay..=loop_delay + 3 {
        assert!(
            diverges_offline(&law, &scenario, d).is_some(),
            "{law:?} is stable offline at a loop delay of {d} samples: not a divergence test"
        );
    }
    let _guard = serial();
    let link = Link::Tcp {
        delay_ms,
        flags: vec![],
    };
    let mut spec = PairSpec::new(name, law, link, 10.0);
    spec.scenario = scenario;
    spec.master_flags = vec!["--fade-ms".into(), FADE_MS.to_string()];
    spec.slave_flags = vec!["--ramp-ms".into(), RAMP_MS.to_string()];
    let (run, ()) = run_pair(&spec, |_| {});
    check_caught(&run);
    run
}

fn check_caught(run: &PairRun) {
    // Exit status 3 and the counts.
    assert_eq!(
        run.master_status.code(),
        Some(i32::from(master_site::divergence::EXIT_DIVERGED)),
        "master-site run must exit 3 after a divergence"
    );
    assert_eq!(run.master["divergence_trips"], 1, "{}", run.master);
    assert_eq!(run.master["stopped_by"], "divergence");
    assert_eq!(run.report.divergence_trips, 1);
    let cause = &run.master["divergence"];
    assert!(cause["cause"].is_string(), "{cause}");
    // The fault is recorded: the transition and the loud event.
    let m = &run.m;
    let trip = m
        .events
        .iter()
        .find(|e| {
            e.msg.kind == EventKind::Transition
                && e.msg.fault == FaultCode::Divergence
                && e.msg.reason.as_str().starts_with("Engaged -> Fading")
        })
        .expect("the Divergence transition in the master's recording");
    assert!(m.events.iter().any(|e| e.msg.kind == EventKind::Fault
        && e.msg.fault == FaultCode::Divergence
        && e.msg.reason.as_str().starts_with("DIVERGENCE")));
    // From the trip on: fading, then zero feedback in Safe; never engaged again.
    let after: Vec<_> = m.ticks.iter().filter(|t| t.log_ns >= trip.log_ns).collect();
    assert!(after.iter().all(|t| t.msg.mode != MasterMode::Engaged));
    let first_safe = after
        .iter()
        .position(|t| t.msg.mode == MasterMode::Safe)
        .expect("the master reached Safe");
    // On the master's clock (its fade runs on it), from the first tick logged at the trip:
    // log times also hold the time the host held the loop before a record (issue 17).
    let fade_ms =
        (after[first_safe].msg.master_time_ns - after[0].msg.master_time_ns) as f64 * 1e-6;
    assert!(fade_ms <= FADE_MS + 5.0, "the fade took {fade_ms:.1} ms");
    for t in &after[first_safe..] {
        assert_eq!(t.msg.f_ma.as_slice()[0], 0.0, "f_ma in Safe after the trip");
    }
    // Every command after the trip tick disengages with zero force.
    let trip_seq = after[0].msg.seq;
    let cmds: Vec<_> = m.commands.iter().filter(|c| c.msg.seq > trip_seq).collect();
    assert!(!cmds.is_empty());
    for c in &cmds {
        assert_eq!(c.msg.mode, CommandMode::Disengage, "seq {}", c.msg.seq);
        assert_eq!(c.msg.f_sa.as_slice()[0], 0.0);
    }
    // The slave took a Disengage, ramped its actuator to zero and idles on its local loop.
    let s = &run.s;
    let first_disengage = cmds[0].msg.seq;
    let idle = s
        .states
        .iter()
        .find(|x| x.msg.applied_cmd_seq >= first_disengage)
        .expect("the slave applied the Disengage");
    assert_eq!(idle.msg.mode, SlaveMode::Idle);
    // On the slave's own clock, which its ramp runs on: a loop the host held between a tick
    // and its recording logs a state of a tick inside the ramp after the ramp's end (seen under
    // teleop-steal at 10 %: 1.96 N "after" the ramp by log time).
    let ramp_end = idle.msg.slave_time_ns + ((RAMP_MS + 3.0) * 1e6) as u64;
    for x in s.states.iter().filter(|x| x.msg.slave_time_ns >= ramp_end) {
        assert_eq!(x.msg.mode, SlaveMode::Idle);
        assert_eq!(
            x.msg.f_sa_applied.as_slice()[0],
            0.0,
            "slave force after the ramp"
        );
    }
    assert_eq!(run.slave["final_mode"], "idle");
    // How quickly: from the controller's first saturated tick (f_ma at the limit) to the trip.
    let limit = m
        .ticks
        .iter()
        .map(|t| t.msg.f_ma.as_slice()[0].abs())
        .fold(0.0, f64::max);
    let first_sat = m
        .ticks
        .iter()
        .find(|t| t.msg.f_ma.as_slice()[0].abs() >= limit - 1e-9)
        .unwrap();
    let engaged_s = run.report.engaged_s;
    eprintln!(
        "caught: {} after {engaged_s:.2} s engaged, {:.0} ms after f_ma first reached {limit:.1} N; \
         faded out in {fade_ms:.1} ms; max |x_m| {:.1} mm, max |x_s| {:.1} mm",
        run.master["divergence"],
        (trip.log_ns as f64 - first_sat.log_ns as f64) * 1e-6,
        max_abs(m.ticks.iter().map(|t| t.msg.x_m.as_slice()[0])) * 1e3,
        max_abs(s.states.iter().map(|x| x.msg.x_s.as_slice()[0])) * 1e3,
    );
}

#[test]
fn unstable_pd_at_20_ms_is_caught_by_the_divergence_detector() {
    retry_if_host_stole(
        "unstable_pd_at_20_ms_is_caught_by_the_divergence_detector",
        |_| unstable_pd_at_20_ms_is_caught_by_the_divergence_detector_once(),
    );
}

fn unstable_pd_at_20_ms_is_caught_by_the_divergence_detector_once() {
    let law = Law::Pd {
        kp_n_per_m: 1500.0,
        kd_n_s_per_m: 5.0,
    };
    let scenario = sim::scenario(10.0);
    // The contrast offline: the same gains without delay are stable.
    for d in 0..=2 {
        assert_eq!(
            diverges_offline(&law, &scenario, d),
            None,
            "stable at {d} samples"
        );
    }
    assert_divergence_caught("diverge-pd20", law, scenario, 20.0);
}

/// The soft1 devices' free-then-wall scenario (synth/scenarios/soft1-free-then-wall.toml),
/// stretched to `duration_s`.
fn soft1_scenario(duration_s: f64) -> Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../synth/scenarios/soft1-free-then-wall.toml"
    );
    let mut s = Scenario::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    s.duration_s = duration_s;
    s
}

/// The case: the delay-free κ₁ design run at the delay where the analysis says it
/// fails. With the assumed paper devices nothing fails at any delay (README, "Results"); on the
/// floating devices of `soft1` (κ₁'s weights, local PD loops at 3 rad/s) the delay-free design
/// loses stability at 25.1 ms one way continuous, 23 ms discrete (synth/tests/soft_devices.rs,
/// README "Soft devices"), so at 30 ms each way it must diverge across the network — and be
/// caught. Offline the same controller is stable at the 0–2 samples of loop delay a direct
/// link gives, so it is the delay that breaks it.
#[test]
fn delay_free_soft_kappa1_at_30_ms_is_caught_by_the_divergence_detector() {
    retry_if_host_stole(
        "delay_free_soft_kappa1_at_30_ms_is_caught_by_the_divergence_detector",
        |_| delay_free_soft_kappa1_at_30_ms_is_caught_by_the_divergence_detector_once(),
    );
}

fn delay_free_soft_kappa1_at_30_ms_is_caught_by_the_divergence_detector_once() {
    let law = Law::Hinf {
        preset: "soft1".into(),
        design_delay_ms: 0.0,
        pade_order: 0,
    };
    let scenario = soft1_scenario(10.0);
    for d in 0..=2 {
        assert_eq!(
            diverges_offline(&law, &scenario, d),
            None,
            "stable at {d} samples"
        );
    }
    assert_divergence_caught("diverge-soft1-30", law, scenario, 30.0);
}
