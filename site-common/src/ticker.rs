//! A periodic timer on absolute deadlines, with deadline-miss counting and period statistics
//! ([`LoopTiming`], what both sites' summaries report of their loops).
//!
//! Deadline `k` is `start + k·period` (the start is the first `wait`), computed from the start, never from the previous wake-up,
//! so lateness does not accumulate (no drift). [`Ticker::wait`] sleeps until shortly before the
//! deadline, then spins the rest (the operating system's sleep overshoots by tens of
//! microseconds; the spin margin buys accuracy with CPU).
//!
//! A **deadline miss** is a job that finished after its deadline: when `wait` is called after
//! the deadline it was to wait for has already passed (the previous tick's work overran). Then
//! the tick runs at once; if whole periods were lost, their deadlines are skipped (the ticker
//! keeps its grid and does not burst to catch up) and each lost deadline counts as missed.
//! Waking up late from a sleep is not a miss; it shows in [`Tick::woke_late_by`] and in the
//! period statistics.
//!
//! **Whose miss.** A miss is counted as one *while not running* when the loop's thread was kept
//! from executing for at least half a period in the tick that overran: it woke that late
//! from its sleep, or its work took that much longer in wall time than in the thread's own CPU
//! time (`CLOCK_THREAD_CPUTIME_ID`, which leaves out time the CPU spent elsewhere — with a
//! hypervisor's steal-time accounting, also time the vCPU did not run at all). Such a miss is
//! the machine's — the hypervisor, interrupts, a higher-priority thread — not the loop's own
//! work; the rest are overruns of the work itself. Reading the thread clock costs one
//! non-blocking system call per tick.
//!
//! The period statistics are a [`Histogram`] of the periods (wake-up to wake-up), each quantile
//! within 0.1 % of its value, allocated once in [`Ticker::new`] (`wait` allocates nothing);
//! the quantiles of the errors |period − nominal| come from it (within half a bin, 0.26 µs at
//! 1 ms), their sum and least beside it (one record a tick, as the loop's budget wants).

use std::time::{Duration, Instant};

use crate::clock::thread_cpu_time;
use crate::histogram::{Histogram, Quantiles};

/// One tick, as returned by [`Ticker::wait`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tick {
    /// Number of this tick's deadline on the grid (0 for the start; gaps when deadlines were
    /// skipped).
    pub index: u64,
    /// The absolute deadline of this tick.
    pub deadline: Instant,
    /// When `wait` returned.
    pub woke_at: Instant,
    /// How long after the deadline `wait` returned.
    pub woke_late_by: Duration,
    /// Deadlines missed since the previous tick (0 normally; see the module documentation).
    pub missed: u64,
}

/// A loop's timing since its ticker was made: the one schema both sites' JSON summaries carry,
/// under the key `loop_timing` (issue 15 §3), so that the same fact has the same key at the
/// master and at the slave. Each duration is in the unit its name says; the quantiles come from
/// the ticker's [`Histogram`] of periods (the periods' within 0.1 %, the errors' within half a
/// bin of the periods, 0.26 µs at 1 ms; count, maximum, minimum and mean exact).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct LoopTiming {
    /// The nominal period, µs.
    pub nominal_period_us: f64,
    /// Ticks run.
    pub ticks: u64,
    /// Periods, wake-up to wake-up, µs (`count`: the periods measured, ticks − 1).
    pub period_us: Quantiles,
    /// |period − nominal| of each period, µs: the jitter.
    pub period_error_us: Quantiles,
    /// Deadlines missed (see the module documentation).
    pub deadline_misses: u64,
    /// Of those, the ones missed while the loop's thread was kept from running: the machine's,
    /// not the loop's own work (see the module documentation).
    pub deadline_misses_not_running: u64,
    /// Deadlines that never got a tick (missed, and the loop ran late past them).
    pub deadlines_skipped: u64,
    /// Of those, the ones skipped while the thread was kept from running: the deadlines the
    /// machine, not the loop, took away (a test compares ticks run with ticks due less these).
    pub deadlines_skipped_not_running: u64,
}

/// Absolute-deadline periodic timer. See the module documentation.
#[derive(Debug)]
pub struct Ticker {
    period: Duration,
    spin: Duration,
    start: Instant,
    next_index: u64,
    last_woke: Option<Instant>,
    /// How late the last tick woke, and the thread's CPU clock then.
    last_late: Duration,
    cpu_at_wake: Duration,
    periods: Histogram,
    /// Sum and least of |period − nominal|, ns (its quantiles come from `periods`).
    error_sum_ns: u128,
    error_min_ns: u64,
    ticks: u64,
    missed: u64,
    skipped: u64,
    missed_not_running: u64,
    skipped_not_running: u64,
}

/// Default spin margin: a quarter period, at most 200 µs.
fn default_spin(period: Duration) -> Duration {
    (period / 4).min(Duration::from_micros(200))
}

/// `d` in whole ns (saturating).
fn whole_ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// Ticks of `period` elapsed in `d`, floored.
fn whole_periods(d: Duration, period: Duration) -> u64 {
    let p = period.as_nanos().max(1);
    u64::try_from(d.as_nanos() / p).unwrap_or(u64::MAX)
}

impl Ticker {
    /// A ticker of `period` (a zero period is raised to 1 µs). The grid starts at the first
    /// [`Ticker::wait`], which returns at once as tick 0. Spins the last quarter period, at most
    /// 200 µs.
    pub fn new(period: Duration) -> Self {
        let period = period.max(Duration::from_micros(1));
        Self::with_spin(period, default_spin(period))
    }

    /// Like [`Ticker::new`] with a chosen spin margin (`Duration::ZERO`: sleep only).
    pub fn with_spin(period: Duration, spin: Duration) -> Self {
        let period = period.max(Duration::from_micros(1));
        Self {
            period,
            spin: spin.min(period),
            start: Instant::now(),
            next_index: 0,
            last_woke: None,
            last_late: Duration::ZERO,
            cpu_at_wake: Duration::ZERO,
            periods: Histogram::new(),
            error_sum_ns: 0,
            error_min_ns: u64::MAX,
            ticks: 0,
            missed: 0,
            skipped: 0,
            missed_not_running: 0,
            skipped_not_running: 0,
        }
    }

    /// Restarts the grid: the next `wait` returns at once as tick 0. Statistics are kept.
    pub fn restart(&mut self) {
        self.start = Instant::now();
        self.next_index = 0;
        self.last_woke = None;
    }

    /// The nominal period.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// The absolute deadline of grid index `k`.
    pub fn deadline_of(&self, k: u64) -> Instant {
        let k32 = u32::try_from(k).unwrap_or(u32::MAX);
        // Duration * u32 keeps ns precision; beyond 2^32 ticks fall back to float seconds.
        let offset = if u64::from(k32) == k {
            self.period * k32
        } else {
            Duration::from_secs_f64(self.period.as_secs_f64() * k as f64)
        };
        self.start + offset
    }

    /// Waits for the next deadline and returns the tick. Never allocates.
    pub fn wait(&mut self) -> Tick {
        if self.next_index == 0 && self.last_woke.is_none() {
            return self.first_tick();
        }
        let mut index = self.next_index;
        let mut deadline = self.deadline_of(index);
        let entered = Instant::now();
        let mut missed = 0;
        if entered > deadline {
            // The previous tick overran: this deadline is missed, and so is each later one
            // already passed; run now, on the latest passed grid point.
            let behind = whole_periods(entered - deadline, self.period);
            missed = behind + 1;
            self.skipped += behind;
            index += behind;
            deadline = self.deadline_of(index);
            if self.kept_from_running(entered) >= self.period / 2 {
                self.missed_not_running += missed;
                self.skipped_not_running += behind;
            }
        } else {
            self.sleep_until(deadline);
        }
        let woke_at = Instant::now();
        self.next_index = index + 1;
        self.missed += missed;
        self.record(woke_at);
        let woke_late_by = woke_at.saturating_duration_since(deadline);
        self.last_late = woke_late_by;
        self.cpu_at_wake = thread_cpu_time();
        Tick {
            index,
            deadline,
            woke_at,
            woke_late_by,
            missed,
        }
    }

    /// How long the thread did not run in the tick that ends at `entered`: how late it woke,
    /// plus its work's wall time beyond its CPU time.
    fn kept_from_running(&self, entered: Instant) -> Duration {
        let Some(woke) = self.last_woke else {
            return Duration::ZERO;
        };
        let wall = entered.saturating_duration_since(woke);
        let cpu = thread_cpu_time().saturating_sub(self.cpu_at_wake);
        self.last_late + wall.saturating_sub(cpu)
    }

    /// The first tick after `new` or `restart`: the grid starts now.
    fn first_tick(&mut self) -> Tick {
        let now = Instant::now();
        self.start = now;
        self.next_index = 1;
        self.record(now);
        self.last_late = Duration::ZERO;
        self.cpu_at_wake = thread_cpu_time();
        Tick {
            index: 0,
            deadline: now,
            woke_at: now,
            woke_late_by: Duration::ZERO,
            missed: 0,
        }
    }

    /// Sleeps until `spin` before `deadline`, then spins.
    fn sleep_until(&self, deadline: Instant) {
        let now = Instant::now();
        if let Some(left) = deadline.checked_duration_since(now) {
            if left > self.spin {
                std::thread::sleep(left - self.spin);
            }
        }
        while Instant::now() < deadline {
            std::hint::spin_loop();
        }
    }

    fn record(&mut self, woke_at: Instant) {
        self.ticks += 1;
        if let Some(prev) = self.last_woke {
            let period = woke_at.saturating_duration_since(prev);
            self.periods.record(period);
            let error = whole_ns(period.abs_diff(self.period));
            self.error_sum_ns += u128::from(error);
            self.error_min_ns = self.error_min_ns.min(error);
        }
        self.last_woke = Some(woke_at);
    }

    /// Deadlines missed so far.
    pub fn missed(&self) -> u64 {
        self.missed
    }

    /// Of [`Ticker::missed`], those missed while the thread was kept from running (see the
    /// module documentation).
    pub fn missed_not_running(&self) -> u64 {
        self.missed_not_running
    }

    /// Ticks returned so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The quantiles of |period − nominal|, µs: p50 and p99 from the periods' histogram
    /// (within half a bin: 0.26 µs at 1 ms), the rest exact.
    fn period_errors_us(&self) -> Quantiles {
        let count = self.periods.count();
        if count == 0 {
            return Quantiles::default();
        }
        let nominal = whole_ns(self.period);
        let p = self.periods.quantiles_ns();
        let max = (p.max - nominal as f64)
            .abs()
            .max((p.min - nominal as f64).abs());
        let min = self.error_min_ns as f64;
        let at = |q: f64| {
            self.periods
                .quantile_distance_ns(q, nominal)
                .clamp(min, max)
        };
        Quantiles {
            count,
            p50: at(0.5),
            p99: at(0.99),
            max,
            min,
            mean: self.error_sum_ns as f64 / count as f64,
        }
        .scaled(1e3)
    }

    /// The loop's timing so far (allocation-free; cheap enough to call at the end).
    pub fn timing(&self) -> LoopTiming {
        LoopTiming {
            nominal_period_us: self.period.as_secs_f64() * 1e6,
            ticks: self.ticks,
            period_us: self.periods.quantiles_us(),
            period_error_us: self.period_errors_us(),
            deadline_misses: self.missed,
            deadline_misses_not_running: self.missed_not_running,
            deadlines_skipped: self.skipped,
            deadlines_skipped_not_running: self.skipped_not_running,
        }
    }
}
