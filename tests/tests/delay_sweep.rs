//! The delay sweep: 0, 5, 20 and 50 ms one way through linkem (TCP, between the sites' Zenoh
//! endpoints, as `master-site demo --delay-ms` places it), each with the controller the demo
//! designs for that delay (`master_site::scenarios::preset_for_delay`: kappa1, with a second-order
//! Padé approximant of the delay when there is one — kappa5 up to 20 ms until issue 18 showed
//! it tolerates ±1–3 ms of delay variation; designs cached in
//! `CARGO_TARGET_TMPDIR/controller-cache`), on the free-then-wall scenario for 5 s. Unlike the
//! demo the sites run without a playout buffer, so the loop delay is the link's.
//!
//! **Stable**: the run ends by its duration, engaged once from start to end, with no fault at
//! the master, no watchdog trip and no safe mode at the slave, no divergence trip, and the
//! devices within what the offline twin reaches (2 %).
//!
//! **The loop delay is the one emulated**: the total delay D measured from the recording (see
//! `common::sim`) is the round trip 2·T plus the sites' own share, 0 to 4 samples.
//!
//! **Tracking, and the bounds.** The yardstick is the offline twin, `teleop_synth::sim` with
//! the same controller, scenario and the timing the run had (as master-site's
//! `tests/sim_agreement.rs` does without delay):
//! - the master's trajectory x_m agrees with the twin's to 0.5 % (relative RMS difference).
//!   The bilateral coupling is what the network carries, and it moves x_m by 15–22 % (the twin
//!   without a controller, computed here: the bound must be a tenth of it or less), the delay
//!   itself by 0.2–1.5 % (the twin at 0 against 5–50 ms); one sample of delay by 0.02 %. The
//!   twin is fed the run's own timing (`testkit`'s `tick_pattern`: the deadlines the master
//!   skipped, the command the slave applied in each period, the age of each measurement), so
//!   a host that holds the sites past deadlines is in the twin too (issue 17); what it does
//!   not model is the sites' sampling phase, a fraction of a period;
//! - the tracking error's RMS (x_m − n_p·x_s, x_s as the master received it, the report's
//!   `position_tracking_rms_m`) is within 1 % of the twin's. One sample of delay moves it by
//!   about 0.003 % (the error is dominated by the slave lagging the hand through the stiff
//!   local loops, not by the link), so the twin pins it down: 3.89 mm at 0 and 5 ms, 4.10 mm
//!   at 20 ms, 4.23 mm at 50 ms. 1 % is a margin for what the twin does not model — the sites'
//!   sampling phase — measured at ≤ 0.06 %.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::pair::{run_pair, Law, Link, PairRun, PairSpec};
use common::*;
use teleop_protocol::MasterMode;

const DURATION_S: f64 = 5.0;
/// Largest relative RMS difference of x_m from the twin's (see the module documentation).
const X_M_TOLERANCE: f64 = 0.005;

fn assert_stable(run: &PairRun, delay_ms: f64) {
    let what = format!(
        "{delay_ms} ms (longest stall of a process {:.0} ms)",
        common::pair::host_stall_ms(run)
    );
    common::pair::assert_no_faults(run, &what);
    assert_eq!(
        run.master["stopped_by"], "duration",
        "{what}: {}",
        run.master
    );
    // Engaged once, from the first engage to the end.
    assert_eq!(run.master["engagements"], 1, "{what}: {}", run.master);
}

fn sweep(delay_ms: f64) {
    let _guard = serial();
    let law = Law::demo_design(delay_ms);
    let link = if delay_ms > 0.0 {
        Link::Tcp {
            delay_ms,
            flags: vec![],
        }
    } else {
        Link::Direct
    };
    let spec = PairSpec::new(
        &format!("sweep-{delay_ms}ms"),
        law.clone(),
        link,
        DURATION_S,
    );
    let (run, ()) = run_pair(&spec, |_| {});
    assert_stable(&run, delay_ms);
    check_against_the_twin(&run, &law, delay_ms);
}

/// The loop delay, x_m, the tracking error and the devices' range against the offline twin.
fn check_against_the_twin(run: &PairRun, law: &Law, delay_ms: f64) {
    // The loop delay is the emulated round trip plus the sites' share.
    let delays = sim::loop_delays(&run.m);
    let d = sim::dominant_delay(&delays);
    let round_trip = (2.0 * delay_ms).round() as i64;
    assert!(
        (round_trip..=round_trip + 4).contains(&d),
        "loop delay {d} samples at {delay_ms} ms each way: {delays:?}"
    );

    // The twin over the engaged stretch, indexed by tick − first engaged tick.
    let engaged: Vec<_> = run
        .m
        .ticks
        .iter()
        .filter(|t| t.msg.mode == MasterMode::Engaged)
        .collect();
    let k0 = engaged[0].msg.seq;
    let span = engaged.last().unwrap().msg.seq - k0 + 1;
    let scenario = sim::scenario(span as f64 * 1e-3);
    // The twin runs the timing this run had: a host that held the sites past deadlines is
    // then in the twin too, and only the software is compared.
    let pattern = tick_pattern(&run.m, k0, span as usize);
    let twin = sim::simulate_law_observed(law, &scenario, &pattern);
    assert_eq!(twin.diverged_at_s, None);
    let net: Vec<(usize, f64)> = engaged
        .iter()
        .map(|t| ((t.msg.seq - k0) as usize, t.msg.x_m.as_slice()[0]))
        .filter(|(i, _)| *i < twin.len())
        .collect();
    let scale = rms(net.iter().map(|(i, _)| twin.x_m_m[*i]));
    // Relative RMS difference from the twin's x_m of `value(tick, networked x_m)`.
    let rel = |value: &dyn Fn(usize, f64) -> f64| {
        rms(net.iter().map(|(i, x)| value(*i, *x) - twin.x_m_m[*i])) / scale
    };
    let err = rel(&|_, x| x);
    // The bound must discriminate: without its coupling (no controller) the master would
    // move 15-22 % (relative RMS) differently.
    let uncoupled = sim::simulate_law(
        &Law::Pd {
            kp_n_per_m: 0.0,
            kd_n_s_per_m: 0.0,
        },
        &scenario,
        d,
    );
    let coupling = rel(&|i, _| uncoupled.x_m_m[i]);
    assert!(
        coupling > 10.0 * X_M_TOLERANCE,
        "coupling effect {coupling}"
    );
    assert!(
        err <= X_M_TOLERANCE,
        "{delay_ms} ms: x_m differs from the twin by {err:.5} (relative RMS) > \
         {X_M_TOLERANCE}; loop delays {delays:?}; {} deadline misses at the master, {} at the \
         slave",
        run.report.deadline_misses,
        run.slave["loop_timing"]["deadline_misses"]
    );

    // Tracking within 1 % of the twin's.
    let n_p = run.report.n_p;
    let rms_net = run.report.position_tracking_rms_m.unwrap();
    let rms_twin = twin.position_tracking_rms_m(n_p);
    assert!(
        (rms_net / rms_twin - 1.0).abs() <= 0.01,
        "{delay_ms} ms: tracking {:.4} mm, the twin {:.4} mm",
        rms_net * 1e3,
        rms_twin * 1e3
    );
    let (x_m, x_s) = check_range(run, &twin, delay_ms);
    eprintln!(
        "{delay_ms} ms ({}): loop delay {d} samples ({:.2} mean); tracking {:.4} mm (twin \
         {:.4} mm); x_m vs twin {:.5} (coupling {coupling:.3}); max |x_m| {:.2} mm, |x_s| \
         {:.3} mm; rtt p50 {:.2} ms p99 {:.2} ms; {} deadline misses",
        run.report.controller,
        sim::mean_delay(&delays),
        rms_net * 1e3,
        rms_twin * 1e3,
        err,
        x_m * 1e3,
        x_s * 1e3,
        run.report.rtt_ms.p50,
        run.report.rtt_ms.p99,
        run.report.deadline_misses
    );
}

/// Bounded: the devices go no further than the twin's (2 %). Returns the maxima of |x_m|
/// and |x_s|.
fn check_range(run: &PairRun, twin: &teleop_synth::sim::Trace, delay_ms: f64) -> (f64, f64) {
    let engaged = run
        .m
        .ticks
        .iter()
        .filter(|t| t.msg.mode == MasterMode::Engaged);
    let x_m = max_abs(engaged.map(|t| t.msg.x_m.as_slice()[0]));
    let x_s = max_abs(run.s.states.iter().map(|x| x.msg.x_s.as_slice()[0]));
    let (tx_m, tx_s) = (
        max_abs(twin.x_m_m.iter().copied()),
        max_abs(twin.x_s_m.iter().copied()),
    );
    assert!(
        x_m <= 1.02 * tx_m,
        "{delay_ms} ms: max |x_m| {x_m} (twin {tx_m})"
    );
    assert!(
        x_s <= 1.02 * tx_s,
        "{delay_ms} ms: max |x_s| {x_s} (twin {tx_s})"
    );
    (x_m, x_s)
}

#[test]
fn delay_0_ms_kappa1_stable_and_tracking_like_its_twin() {
    retry_if_host_stole(
        "delay_0_ms_kappa1_stable_and_tracking_like_its_twin",
        |_| delay_0_ms_kappa1_stable_and_tracking_like_its_twin_once(),
    );
}

fn delay_0_ms_kappa1_stable_and_tracking_like_its_twin_once() {
    sweep(0.0);
}

#[test]
fn delay_5_ms_kappa1_stable_and_tracking_like_its_twin() {
    retry_if_host_stole(
        "delay_5_ms_kappa1_stable_and_tracking_like_its_twin",
        |_| delay_5_ms_kappa1_stable_and_tracking_like_its_twin_once(),
    );
}

fn delay_5_ms_kappa1_stable_and_tracking_like_its_twin_once() {
    sweep(5.0);
}

#[test]
fn delay_20_ms_kappa1_stable_and_tracking_like_its_twin() {
    retry_if_host_stole(
        "delay_20_ms_kappa1_stable_and_tracking_like_its_twin",
        |_| delay_20_ms_kappa1_stable_and_tracking_like_its_twin_once(),
    );
}

fn delay_20_ms_kappa1_stable_and_tracking_like_its_twin_once() {
    sweep(20.0);
}

#[test]
fn delay_50_ms_kappa1_stable_and_tracking_like_its_twin() {
    retry_if_host_stole(
        "delay_50_ms_kappa1_stable_and_tracking_like_its_twin",
        |_| delay_50_ms_kappa1_stable_and_tracking_like_its_twin_once(),
    );
}

fn delay_50_ms_kappa1_stable_and_tracking_like_its_twin_once() {
    sweep(50.0);
}
