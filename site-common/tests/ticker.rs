//! Ticker: deadlines stay on the absolute grid however long each tick's work takes (no drift),
//! overruns are counted as misses and skipped deadlines keep the grid.

// Helpers outside #[test] functions may unwrap too: a failure there is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::time::{Duration, Instant};

use teleop_site::Ticker;

fn busy_for(d: Duration) {
    let end = Instant::now() + d;
    while Instant::now() < end {
        std::hint::spin_loop();
    }
}

#[test]
fn deadlines_stay_on_the_grid_despite_uneven_work() {
    let period = Duration::from_millis(2);
    let n = 300u64;
    let mut t = Ticker::new(period);
    let first = t.wait();
    let mut last = first;
    for k in 1..n {
        // Uneven work, up to 60 % of a period: a relative sleep would drift by all of it.
        busy_for(period * (k % 7) as u32 / 10);
        let tick = t.wait();
        assert!(tick.woke_at >= tick.deadline);
        assert_eq!(tick.deadline, first.deadline + period * tick.index as u32);
        last = tick;
    }
    let s = t.timing();
    // Work never exceeded the period, so on an idle machine nothing is missed; on a loaded one
    // a preempted tick may be (and is skipped). Either way the grid holds: the index counts
    // the periods elapsed since the start, and the only lateness is the last tick's own.
    assert_eq!(
        last.index + 1,
        n + s.deadlines_skipped,
        "ticks + skipped = grid index"
    );
    let elapsed = last.woke_at - first.deadline;
    let expected = period * last.index as u32;
    assert!(elapsed >= expected);
    assert_eq!(
        elapsed - expected,
        last.woke_late_by,
        "no accumulated lateness"
    );
    assert_eq!(s.ticks, n);
    assert_eq!(s.period_us.count, n - 1);
    assert_eq!(s.period_error_us.count, n - 1);
    eprintln!("uneven work: {s:?}");
}

#[test]
fn an_overrun_counts_its_missed_deadlines_and_skips_to_the_grid() {
    // 20 ms periods leave room for scheduler noise; what noise can still change (a tick
    // preempted past a further deadline) is checked as an invariant, not a number.
    let period = Duration::from_millis(20);
    let mut t = Ticker::new(period);
    let a = t.wait();
    // 2.5 periods of work: deadlines a+1 and a+2 pass; the next tick runs at once, as the
    // latest passed grid point.
    busy_for(period * 5 / 2);
    let b = t.wait();
    assert!(b.missed >= 2, "{b:?}");
    assert_eq!(
        b.index,
        a.index + b.missed,
        "missed a+1 ..= a+missed, runs as the last"
    );
    assert_eq!(b.deadline, a.deadline + period * b.missed as u32);
    assert!(b.woke_at >= b.deadline);
    // Back on the grid: the next tick is the next grid point (or later ones, if preempted).
    let c = t.wait();
    assert_eq!(c.deadline, a.deadline + period * c.index as u32);
    assert_eq!(c.index, b.index + c.missed.max(1));
    let s = t.timing();
    assert_eq!(s.deadline_misses, b.missed + c.missed);
    assert_eq!(
        s.deadlines_skipped,
        (b.missed - 1) + c.missed.saturating_sub(1)
    );
    assert_eq!(s.ticks, 3);
    if (b.missed, c.missed) != (2, 0) {
        eprintln!("scheduler noise: b {b:?}, c {c:?}");
    }
}

#[test]
fn period_statistics_centre_on_the_nominal_period() {
    let period = Duration::from_millis(1);
    let mut t = Ticker::new(period);
    for _ in 0..500 {
        t.wait();
    }
    let s = t.timing();
    let p = s.period_us;
    assert_eq!((p.count, s.nominal_period_us), (499, 1000.0));
    assert!(p.min <= p.p50 && p.p50 <= p.p99 && p.p99 <= p.max, "{s:?}");
    // The median period is the nominal one to within scheduler noise.
    assert!((p.p50 - 1000.0).abs() <= 50.0, "{s:?}");
    // The error is |period − nominal|, period by period: its largest is the period farthest
    // from the nominal one (both exact).
    let e = s.period_error_us;
    let farthest = (p.max - 1000.0).abs().max((p.min - 1000.0).abs());
    assert!((e.max - farthest).abs() < 1e-6, "{s:?}");
    assert!(e.min <= e.p50 && e.p50 <= e.p99 && e.p99 <= e.max, "{s:?}");
    // The mean distance is at least the mean's distance (|·| is convex).
    assert!(e.mean + 1e-6 >= (p.mean - 1000.0).abs(), "{s:?}");
    assert_eq!(e.count, p.count);
}

#[test]
fn a_miss_while_the_thread_did_not_run_is_told_from_an_overrun_of_its_work() {
    let period = Duration::from_millis(20);
    // Not running: the tick's "work" is a sleep of 2.5 periods — wall time with no CPU time,
    // as when a hypervisor or a higher-priority thread holds the CPU.
    let mut t = Ticker::new(period);
    t.wait();
    std::thread::sleep(period * 5 / 2);
    let b = t.wait();
    assert!(b.missed >= 2, "{b:?}");
    let s = t.timing();
    assert_eq!(t.missed_not_running(), t.missed(), "{s:?}");
    assert_eq!(s.deadline_misses_not_running, t.missed());
    // The deadlines it never ticked are the machine's too.
    assert_eq!(s.deadlines_skipped_not_running, s.deadlines_skipped);
    assert_eq!(s.deadlines_skipped, b.missed - 1);

    // Running: the same overrun spent computing. Only a stall of half a period (10 ms) inside
    // it could count it as not running; that is the machine, so such an attempt is repeated
    // (up to ten times: a throttled VM stalls that long in most 50 ms windows for minutes).
    let mut counted = u64::MAX;
    for _ in 0..10 {
        let mut t = Ticker::new(period);
        t.wait();
        busy_for(period * 5 / 2);
        let b = t.wait();
        assert!(b.missed >= 2, "{b:?}");
        counted = t.missed_not_running();
        if counted == 0 {
            break;
        }
        eprintln!("a stall during the busy tick: {:?}", t.timing());
    }
    assert_eq!(
        counted, 0,
        "an overrun of the loop's own work counted as the machine's"
    );
}
