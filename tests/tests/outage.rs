//! A 2 s outage of the link (linkem over TCP, 5 ms each way, `stall`: nothing crosses while
//! the link is down, and what was held is delivered when it comes back), scheduled in linkem
//! 3 s after its start, while the sites run the demo's design for 5 ms (kappa1):
//!
//! - the slave is in safe mode within its watchdog (50 ms) plus two periods of the outage
//!   start (plus whatever time the host held the slave's loop in between: measured from its
//!   recording, a few tenths of a ms on a quiet host);
//! - the master's force feedback fades out (stale state after 50 ms — plus what the host held
//!   the master, likewise — then a monotone fade over 100 ms (likewise) to exactly zero, held
//!   at zero in Safe);
//! - after the link returns the master re-engages — only once the slave has idled on its
//!   Disengage — and no actuator force steps beyond the limits: f_ma and every slave command
//!   move by at most the rate limit per period, and the slave's applied force equals the
//!   master's command it echoes or ramps down to zero within its ramp.
//!
//! **The common clock.** linkem prints its start on the wall clock (`started_unix_ns`, read
//! with the monotonic instant its scheduled windows count from), and both sites stamp their
//! recordings with the wall time read at their start plus monotonic time since
//! (`teleop_site::clock`): on one host the three share a time line to microseconds, so the
//! outage start is `started_unix_ns + 3 s` on the recordings' log times. (The control port's
//! `outage on` would place it only to within the control thread's scheduling, tens of ms on a
//! loaded machine.)

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::collections::HashMap;

use common::pair::{run_pair, Law, Link, PairRun, PairSpec};
use common::*;
use teleop_protocol::{CommandMode, FaultCode, MasterMode, SlaveMode};

const DELAY_MS: f64 = 5.0;
const OUTAGE_S: f64 = 2.0;
/// When the outage starts, s after linkem's start (the master engages well before).
const OUTAGE_AT_S: f64 = 3.0;
const WATCHDOG_MS: f64 = 50.0;
const STALE_MS: f64 = 50.0;
const FADE_MS: f64 = 100.0;
const RAMP_MS: f64 = 20.0;
const TS_MS: f64 = 1.0;
/// A rate limit well above what the controller asks in this scenario but low enough that a
/// re-engage step would hit it: 2 N per period.
const RATE_N_PER_S: f64 = 2000.0;
const FORCE_LIMIT_N: f64 = 50.0;

fn ms(a: u64, b: u64) -> f64 {
    (a as f64 - b as f64) * 1e-6
}

/// Runs the sites through linkem with the scheduled outage; returns the run and the outage's
/// start and end on the recordings' clock.
fn run_with_outage() -> (PairRun, u64, u64) {
    let mut spec = PairSpec::new(
        "outage",
        Law::demo_design(DELAY_MS),
        Link::Tcp {
            delay_ms: DELAY_MS,
            flags: vec!["--outage".into(), format!("{OUTAGE_AT_S}:{OUTAGE_S}")],
        },
        7.0,
    );
    let rate = RATE_N_PER_S.to_string();
    let master = [
        "--stale-ms",
        "50",
        "--fade-ms",
        "100",
        "--rate-limit-n-per-s",
        &rate,
    ];
    spec.master_flags = master.iter().map(|s| (*s).to_owned()).collect();
    let slave = ["--watchdog-ms", "50", "--ramp-ms", "20"];
    spec.slave_flags = slave.iter().map(|s| (*s).to_owned()).collect();
    let (run, started) = run_pair(&spec, |live| live.linkem.unwrap().started_unix_ns);
    let t0 = started + (OUTAGE_AT_S * 1e9) as u64;
    let t1 = t0 + (OUTAGE_S * 1e9) as u64;
    assert!(
        run.master_status.success(),
        "master exit {:?}",
        run.master_status
    );
    let engaged_at = run
        .m
        .ticks
        .iter()
        .find(|t| t.msg.mode == MasterMode::Engaged)
        .unwrap()
        .log_ns;
    assert!(
        ms(t0, engaged_at) >= 1000.0,
        "engaged only {:.0} ms before the outage: start-up took too long",
        ms(t0, engaged_at)
    );
    (run, t0, t1)
}

/// The slave: engaged up to the outage, safe within the watchdog plus two periods of its
/// start, for the watchdog. Returns the delay, ms.
fn check_slave_safe(s: &SlaveData, t0: u64) -> f64 {
    assert!(s
        .states
        .iter()
        .filter(|x| x.log_ns < t0 && x.log_ns >= t0 - 1_000_000_000)
        .all(|x| x.msg.mode == SlaveMode::Engaged));
    let safe = s
        .states
        .iter()
        .find(|x| x.log_ns >= t0 && x.msg.mode == SlaveMode::Safe)
        .expect("the slave in safe mode after the outage start");
    let slave_ms = ms(safe.log_ns, t0);
    assert_eq!(safe.msg.fault, FaultCode::CommandTimeout);
    let held = held_ms(
        s.states
            .iter()
            .map(|x| x.log_ns)
            .filter(|t| *t >= t0 && *t <= safe.log_ns),
    );
    assert!(
        slave_ms <= WATCHDOG_MS + 2.0 * TS_MS + held,
        "slave safe {slave_ms:.2} ms after the outage start (the host held it {held:.1} ms)"
    );
    slave_ms
}

/// How long the host held a loop over the times its ticks were logged, ms: the sum of every
/// gap between consecutive ticks beyond one period. A loop the host paused checks its
/// watchdog that much later; on a quiet host this is a few tenths of a millisecond.
fn held_ms(log_ns: impl Iterator<Item = u64>) -> f64 {
    let t: Vec<u64> = log_ns.collect();
    t.windows(2)
        .map(|w| (ms(w[1], w[0]) - TS_MS).max(0.0))
        .sum()
}

/// The master: fading after the stale time, a monotone fade to exactly zero, zero in Safe
/// until a re-engage after the link returned, on the proof that the Disengage got through.
fn check_master_fade_and_reengage(run: &PairRun, t0: u64, t1: u64, slave_ms: f64) {
    let ticks: Vec<_> = run.m.ticks.iter().filter(|t| t.log_ns >= t0).collect();
    let fading = ticks
        .iter()
        .position(|t| t.msg.mode == MasterMode::Fading)
        .expect("the master fading");
    let master_ms = ms(ticks[fading].log_ns, t0);
    let held = held_ms(ticks[..=fading].iter().map(|t| t.log_ns));
    assert!(
        master_ms <= STALE_MS + 2.0 * TS_MS + held,
        "master fading {master_ms:.2} ms after the outage start (the host held it {held:.1} ms)"
    );
    let safe_at = fading
        + ticks[fading..]
            .iter()
            .position(|t| t.msg.mode == MasterMode::Safe)
            .expect("the master in Safe");
    let fade_ms = ms(ticks[safe_at].log_ns, ticks[fading].log_ns);
    // The fade is a schedule in time: it ends at the first tick past it, later by what the
    // host held the loop then.
    let held = held_ms(ticks[fading..=safe_at].iter().map(|t| t.log_ns));
    assert!(
        fade_ms <= FADE_MS + 2.0 * TS_MS + held,
        "fade took {fade_ms:.1} ms (the host held the master {held:.1} ms of it)"
    );
    for w in ticks[fading..=safe_at].windows(2) {
        let (a, b) = (w[0].msg.f_ma.as_slice()[0], w[1].msg.f_ma.as_slice()[0]);
        assert!(b.abs() <= a.abs() + 1e-12, "the fade grew: {a} -> {b}");
    }
    let reengage = ticks
        .iter()
        .position(|t| t.log_ns >= t1 && t.msg.mode == MasterMode::Engaged)
        .expect("a re-engage after the link returned");
    assert!(ticks[safe_at..reengage]
        .iter()
        .all(|t| t.msg.mode == MasterMode::Safe && t.msg.f_ma.as_slice()[0] == 0.0));
    let idle_before = ticks[..reengage]
        .iter()
        .rev()
        .take_while(|t| t.msg.slave_state.is_some_and(|x| x.mode == SlaveMode::Idle))
        .count();
    assert!(
        idle_before >= 20,
        "{idle_before} idle states before the re-engage"
    );
    assert_eq!(run.master["engagements"], 2, "{}", run.master);
    assert_eq!(run.master["faults"], 1);
    eprintln!(
        "slave safe after {slave_ms:.2} ms, master fading after {master_ms:.2} ms, faded out in \
         {fade_ms:.1} ms, re-engaged {:.0} ms after the link returned",
        ms(ticks[reengage].log_ns, t1)
    );
}

/// No force step beyond the limits anywhere: f_ma and the commanded f_sa by at most the rate
/// limit per period; the slave applies exactly the command it echoes, or ramps to zero.
fn check_force_steps(m: &MasterData, s: &SlaveData) {
    let step_n = RATE_N_PER_S * TS_MS * 1e-3;
    for w in m.ticks.windows(2) {
        let gap = (w[1].msg.seq - w[0].msg.seq) as f64;
        let d = (w[1].msg.f_ma.as_slice()[0] - w[0].msg.f_ma.as_slice()[0]).abs();
        assert!(
            d <= step_n * gap + 1e-9,
            "f_ma stepped {d} N at tick {}",
            w[1].msg.seq
        );
        assert!(w[1].msg.f_ma.as_slice()[0].abs() <= FORCE_LIMIT_N);
    }
    for w in m.commands.windows(2) {
        let gap = (w[1].msg.seq - w[0].msg.seq) as f64;
        let d = (w[1].msg.f_sa.as_slice()[0] - w[0].msg.f_sa.as_slice()[0]).abs();
        assert!(d <= step_n * gap + 1e-9, "f_sa command stepped {d} N");
    }
    let sent: HashMap<u64, (CommandMode, f64)> = m
        .commands
        .iter()
        .map(|c| (c.msg.seq, (c.msg.mode, c.msg.f_sa.as_slice()[0])))
        .collect();
    let mut ramp_from = 0.0f64;
    for w in s.states.windows(2) {
        let (a, b) = (&w[0].msg, &w[1].msg);
        let (fa, fb) = (a.f_sa_applied.as_slice()[0], b.f_sa_applied.as_slice()[0]);
        if b.mode == SlaveMode::Engaged {
            // What it applies is the master's (rate-limited) command it echoes.
            let (mode, f) = *sent
                .get(&b.applied_cmd_seq)
                .expect("the applied command in the master's recording");
            assert_eq!(mode, CommandMode::Engage);
            assert_eq!(
                fb, f,
                "slave applied {fb} for command {}",
                b.applied_cmd_seq
            );
            ramp_from = fb;
        } else {
            // Leaving Engaged it ramps to zero: |f|/ramp per unit of its own time.
            let dt_ms = (b.slave_time_ns - a.slave_time_ns) as f64 * 1e-6;
            assert!(
                (fb - fa).abs() <= ramp_from.abs() * dt_ms / RAMP_MS + 1e-9,
                "slave force stepped {fa} -> {fb} while {:?}",
                b.mode
            );
        }
    }
}

#[test]
fn two_second_outage_safe_mode_fade_and_a_smooth_reengage() {
    retry_if_host_stole(
        "two_second_outage_safe_mode_fade_and_a_smooth_reengage",
        |_| two_second_outage_safe_mode_fade_and_a_smooth_reengage_once(),
    );
}

fn two_second_outage_safe_mode_fade_and_a_smooth_reengage_once() {
    let _guard = serial();
    let (run, t0, t1) = run_with_outage();
    let slave_ms = check_slave_safe(&run.s, t0);
    check_master_fade_and_reengage(&run, t0, t1, slave_ms);
    check_force_steps(&run.m, &run.s);
    eprintln!("limit hits: {}", run.master["limit_hits"]);
}
