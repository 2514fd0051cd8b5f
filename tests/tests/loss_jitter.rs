//! 10 % loss with 5 ms jitter at 20 ms each way: the loop stays stable and tracks no worse than
//! twice the clean 20 ms run, both measured here over the same stretch of the scenario.
//!
//! **Why UDP, and how.** Loss only exists on UDP in linkem (a lost chunk of a TCP byte stream
//! would corrupt it, not emulate a link), so both sites speak Zenoh over `udp/` endpoints
//! through linkem's UDP proxy. Zenoh 1.10 has no retransmission on UDP: a lost declaration
//! (subscriber, liveliness token) would cut a stream for good, so the run starts loss-free and
//! the loss and jitter are switched on through linkem's control port once the master has
//! engaged — by then every declaration has crossed both ways (an engage needs the slave's
//! states at the master and the master's commands at the slave), and the sites declare nothing
//! later. What follows is what the control streams see on a lossy link: each command and each
//! state lost with probability 0.1, delays uniform in 20 ± 5 ms (order preserved: a packet never
//! overtakes its predecessor, so the effective jitter is one-sided and bunched).
//!
//! (The alternative, the control streams on a UDP link and everything else on a TCP link to the
//! same peer, is Zenoh's multilink: `transport/unicast/max_links: 2` and a `udp/…?prio=1-1;rel=1`
//! endpoint, which zenoh-transport's link selection (`unicast/universal/tx.rs`) matches to
//! `RealTime` messages while declarations (priority `Control`) take the TCP link. It needs
//! zenoh's `transport_multilink` cargo feature, off in this workspace; without it the second link
//! is refused and everything stays on TCP, as tried. A best-effort publisher reliability would
//! further need zenoh's `unstable` feature.)
//!
//! **The playout buffer.** The lossy run's sites use `--playout-ms 11` (the jitter's 10 ms peak
//! to peak and a period): each sample is handed to the loop at a constant delay after it was
//! sent (the least delay seen plus 11 ms, so about 26 ms each way), instead of the newest one
//! each tick. Without it the delay the loop sees swings by the jitter from tick to tick — order
//! preserved, a late packet holds back its followers and they arrive in a bunch — and the κ₅
//! design, stable under every fixed delay, went unstable in about one run in ten to twenty
//! (f_ma chattering from ~0.7 s after the switch, growing until the divergence detector stopped
//! the run); `TELEOP_LOSS_JITTER_PLAYOUT_MS=off` runs it so (BENCHMARKS.md, "loss and jitter").
//! The clean run is the deployment `master-site demo` makes over a delayed link since issue 18:
//! behind the 5 ms margin that covers the host's own jitter (`HOST_MARGIN_MS`). Without it, on
//! a host that pauses the sites, κ₅ — which tolerates ±3 ms of delay variation at 20 ms
//! (`teleop-synth analyze`) — tripped the divergence detector in the clean leg too (the CI run
//! of 2026-12-20). Tracking RMS hardly tells the two apart (the scenario's motion dominates
//! it); the chatter of f_ma does, and is bounded too.
//!
//! **The design** is κ₅ for 20 ms, named here rather than taken from the demo (which now runs
//! κ₁): the sharp design is the one the buffer is for, and the one this test guards.
//!
//! The bound: 2× the clean run's tracking RMS (x_m − n_p·x_s, x_s as the master received it)
//! over the ticks after the switch. Losing 10 % of the samples holds the previous value one
//! more period, and the buffer adds 6 ms each way to the 20 ms; the kappa5 design for 20 ms
//! tracks 4.1 mm RMS clean where the delay-free run tracks 3.9 mm (`master-site demo`), so a few
//! more ms cost little, and twice the clean error is a loop that has clearly degraded.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::pair::{assert_no_faults, run_pair, Law, Link, PairRun, PairSpec};
use common::*;
use teleop_protocol::{MasterMode, SlaveMode};

const DELAY_MS: f64 = 20.0;
/// Largest RMS of f_ma's change per tick in the lossy run, N. It sits between the two
/// populations measured (BENCHMARKS.md, "loss and jitter", 25 runs each): 0.14–0.18 N with the
/// playout buffer, 1.1–9.0 N without, where it is the onset of the instability that, now and
/// then, grows until the divergence detector stops the run. Half a newton per millisecond on
/// the operator's hand is a buzz, not force feedback.
const CHATTER_LIMIT_N: f64 = 0.5;

/// The lossy run's chatter may be this many times the clean run's when that is above
/// [`CHATTER_LIMIT_N`] (a host that paused the sites: see `compare`).
const CHATTER_OVER_CLEAN: f64 = 2.0;

/// The playout margin of the lossy run: the jitter's 10 ms peak to peak and a period.
const PLAYOUT_MS: f64 = 11.0;

/// `--playout-ms` of the lossy run: [`PLAYOUT_MS`], or `TELEOP_LOSS_JITTER_PLAYOUT_MS` (`off`
/// runs the lossy leg without the buffer: the A/B measurement of BENCHMARKS.md).
fn playout_ms() -> String {
    std::env::var("TELEOP_LOSS_JITTER_PLAYOUT_MS").unwrap_or_else(|_| PLAYOUT_MS.to_string())
}

/// Runs the 20 ms UDP pair for `duration_s`; with `impaired`, switches 10 % loss and 5 ms
/// jitter on once the master has engaged. Returns the run and the master tick from which the
/// impairment applied (the same tick of scenario time is used for the clean run).
fn run(name: &str, duration_s: f64, impaired: bool) -> (PairRun, Option<(u64, serde_json::Value)>) {
    let law = Law::Hinf {
        preset: "kappa5".into(),
        design_delay_ms: DELAY_MS,
        pade_order: 2,
    };
    let mut spec = PairSpec::new(name, law, Link::Udp { delay_ms: DELAY_MS }, duration_s);
    let margin = if impaired {
        playout_ms()
    } else {
        teleop_tools::cmd::demo::HOST_MARGIN_MS.to_string()
    };
    let playout = vec!["--playout-ms".to_owned(), margin];
    spec.master_flags.extend(playout.clone());
    spec.slave_flags.extend(playout);
    let (run, switched) = run_pair(&spec, |live| {
        live.wait_engaged(200);
        impaired.then(|| {
            let link = live.linkem.unwrap();
            let before = link.control("stats");
            link.control("loss both 0.1");
            link.control("jitter both 5");
            (wall_ns(), before)
        })
    });
    let at = switched.map(|(t_ns, before)| {
        let tick = run
            .m
            .ticks
            .iter()
            .find(|t| t.log_ns >= t_ns)
            .expect("ticks after the switch");
        (tick.msg.seq, before)
    });
    (run, at)
}

/// The first engaged tick's sequence number.
fn first_engaged(r: &PairRun) -> u64 {
    r.m.ticks
        .iter()
        .find(|t| t.msg.mode == MasterMode::Engaged)
        .unwrap()
        .msg
        .seq
}

/// Tracking RMS (x_m − n_p·x_s as received) over engaged ticks from scenario tick `from` on.
fn tracking_rms_from(r: &PairRun, from: u64) -> f64 {
    let k0 = first_engaged(r);
    let n_p = r.report.n_p;
    rms(r.m.ticks.iter().filter_map(|t| {
        let s = t.msg.slave_state?;
        (t.msg.mode == MasterMode::Engaged && t.msg.seq >= k0 + from)
            .then(|| t.msg.x_m.as_slice()[0] - n_p * s.x_s.as_slice()[0])
    }))
}

/// RMS of f_ma's change per tick over engaged ticks from scenario tick `from` on, N: the
/// chatter with which the failure this test guards against begins. Only changes over one
/// period count: across deadlines the host made the loop skip (a gap in the ticks' sequence
/// numbers, which are deadline numbers), the caught-up controller's output moved as many
/// periods further, a step the host made, not chatter. On a quiet host that is every pair.
fn chatter_from(r: &PairRun, from: u64) -> f64 {
    let k0 = first_engaged(r);
    let f: Vec<(u64, f64)> =
        r.m.ticks
            .iter()
            .filter(|t| t.msg.mode == MasterMode::Engaged && t.msg.seq >= k0 + from)
            .map(|t| (t.msg.seq, t.msg.f_ma.as_slice()[0]))
            .collect();
    rms(f
        .windows(2)
        .filter(|w| w[1].0 == w[0].0 + 1)
        .map(|w| w[1].1 - w[0].1))
}

fn assert_stable(r: &PairRun, what: &str) {
    assert_no_faults(r, what);
    assert!(r.s.states.iter().all(|s| s.msg.mode != SlaveMode::Safe));
    let x_m = max_abs(r.m.ticks.iter().map(|t| t.msg.x_m.as_slice()[0]));
    // The hand's reference spans 4 cm; the master moves at most 9 mm with these devices.
    assert!(x_m < 0.02, "{what}: max |x_m| = {x_m} m");
}

/// linkem's drop counters between two `stats` answers: (in, lost) per direction.
fn lost(before: &serde_json::Value, after: &serde_json::Value) -> [(u64, u64); 2] {
    ["a_to_b", "b_to_a"].map(|d| {
        let n = |v: &serde_json::Value, k: &str| v[d][k].as_u64().unwrap();
        (
            n(after, "packets_in") - n(&before["stats"], "packets_in"),
            n(after, "dropped_loss") - n(&before["stats"], "dropped_loss"),
        )
    })
}

fn compare(duration_s: f64) {
    let _guard = serial();
    let (clean, _) = run("loss-clean", duration_s, false);
    let (lossy, at) = run("loss-lossy", duration_s, true);
    let (switch_seq, before) = at.unwrap();
    assert_stable(&clean, "clean");
    assert_stable(&lossy, "lossy");
    // The impairment really applied: about 10 % of each direction's datagrams lost after the
    // switch (±4.5 binomial standard deviations).
    for (dir, (n, l)) in ["a_to_b", "b_to_a"]
        .iter()
        .zip(lost(&before, lossy.link_stats.as_ref().unwrap()))
    {
        let sd = (n as f64 * 0.1 * 0.9).sqrt();
        assert!(
            (l as f64 - 0.1 * n as f64).abs() <= 4.5 * sd,
            "{dir}: {l} of {n} lost"
        );
        eprintln!("{dir}: {l} of {n} datagrams lost after the switch");
    }
    let from = switch_seq - first_engaged(&lossy);
    let (rc, rl) = (
        tracking_rms_from(&clean, from),
        tracking_rms_from(&lossy, from),
    );
    let (cc, cl) = (chatter_from(&clean, from), chatter_from(&lossy, from));
    eprintln!(
        "tracking rms from scenario {:.2} s: clean {:.3} mm, 10 % loss + 5 ms jitter {:.3} mm \
         (ratio {:.2}); f_ma change per tick rms clean {:.2e} N, lossy {:.2e} N (ratio {:.2}); \
         rtt p50/p99 clean {:.2}/{:.2} ms, lossy {:.2}/{:.2} ms; playout {}",
        from as f64 * 1e-3,
        rc * 1e3,
        rl * 1e3,
        rl / rc,
        cc,
        cl,
        cl / cc,
        clean.report.rtt_ms.p50,
        clean.report.rtt_ms.p99,
        lossy.report.rtt_ms.p50,
        lossy.report.rtt_ms.p99,
        lossy.master["playout"]
    );
    assert!(rl <= 2.0 * rc, "lossy tracking {rl} > 2 × clean {rc}");
    // A host that pauses the sites makes f_ma step after each pause in both runs (the states
    // held back arrive at once); the clean run measures how much, so the bound is the limit or
    // twice the clean run's, whichever is larger. On a quiet host the clean run's is 0.1-0.2 N
    // and the limit applies unchanged.
    let chatter_bound = CHATTER_LIMIT_N.max(CHATTER_OVER_CLEAN * cc);
    assert!(
        cl <= chatter_bound,
        "f_ma chatters: its change per tick has an RMS of {cl:.3} N (> {chatter_bound:.3} N: \
         {CHATTER_LIMIT_N} N or {CHATTER_OVER_CLEAN} × the clean run's {cc:.3} N): the \
         beginning of the instability the playout buffer prevents"
    );
}

/// Stable (no fault, no safe mode, no divergence trip), tracking within twice the clean run,
/// and force feedback that does not chatter: the RMS of f_ma's change per tick after the switch
/// at most [`CHATTER_LIMIT_N`] (or twice the clean run's, on a host that paused the sites). The lossy leg runs with the playout buffer (module doc).
#[test]
fn loss_and_jitter_at_20_ms_stay_stable_and_track_within_twice_the_clean_run() {
    retry_if_host_stole(
        "loss_and_jitter_at_20_ms_stay_stable_and_track_within_twice_the_clean_run",
        |_| loss_and_jitter_at_20_ms_stay_stable_and_track_within_twice_the_clean_run_once(),
    );
}

fn loss_and_jitter_at_20_ms_stay_stable_and_track_within_twice_the_clean_run_once() {
    compare(6.0);
}

/// The soak: ten minutes of the same (after the scenario's 5 s script the hand holds the
/// master at rest; the loop keeps closing through the lossy link). Run it with
/// `cargo test --workspace --release --test loss_jitter -- --ignored --nocapture` (about 21
/// minutes: a clean and a lossy run).
///
/// **It cannot pass on the project's 2-vCPU VM**, whatever the link: the VM stops every
/// process for 50–130 ms about every 120 s (the clean leg of 2026-12-12: the master's own
/// loop idle 48 ms at 39.5 s, 23 ms at 159.5 s, 33 ms at 279.7 s, 26 ms at 399.7 s; states
/// missing for 131, 88, 82 and 90 ms; no major page fault in any site), which trips the
/// 50 ms watchdog and the stale-state limit each time — so a ten-minute run is never
/// fault-free there, and every repeat stalls too. It is for a host that does not stall.
#[test]
#[ignore = "10-minute soak; run with --ignored"]
fn soak_ten_minutes_of_loss_and_jitter() {
    compare(600.0);
}
