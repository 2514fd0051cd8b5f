//! The CPU the hypervisor took from this VM over a stretch of a test: "steal", the 8th value
//! of `/proc/stat`'s `cpu` line — time a vCPU was ready to run and the host ran something
//! else. No process inside the VM can cause it, so a test that failed while the host stole is
//! a test the machine spoiled, not the system under test (see `procs.rs`'s repeat
//! rules).

use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::procs::STALL_ATTEMPTS;

pub use crate::proc_stat::{parse_cpu_line, read_cpu_line, share_between};

/// Share of all CPU time (every vCPU, idle included, as `.ci/run` reports it) that the host may
/// steal over a run before the run counts as spoiled. A quiet host steals 0.1–0.5 % (this VM,
/// 2026-12-20); the CI run that failed seven test binaries stole 13 % over the whole test step,
/// and its worst runs missed more than half of their deadlines while not running.
pub const HOST_STEAL_LIMIT: f64 = 0.02;

/// Measures the host's steal from [`StealMeter::start`] on.
#[derive(Clone, Copy, Debug)]
pub struct StealMeter {
    start: Option<(u64, u64)>,
}

impl StealMeter {
    /// Starts measuring now (a machine without `/proc/stat` reports no steal).
    pub fn start() -> Self {
        Self {
            start: read_cpu_line(),
        }
    }

    /// Share of all CPU time since the start that the host stole (0 when unknown).
    pub fn share(&self) -> f64 {
        share_between(self.start, read_cpu_line())
    }
}

/// Idle time before the n-th repeat (n from 1) of a run the host spoiled: 3, 5, 10 then 15 s,
/// 33 s per test at most. The host steals in spells of its own (measured: BENCHMARKS.md, "A host
/// that throttles?"), which a longer wait each time gives more chance to end; a host that steals
/// all along (`teleop-steal`) makes every pair test run five times, so the pauses stay short:
/// with 3/10/20/30 s the fresh-clone CI under `teleop-steal --percent 5` took 41 minutes.
pub fn repeat_pause(n: usize) -> Duration {
    const PAUSES_S: [u64; 4] = [3, 5, 10, 15];
    Duration::from_secs(PAUSES_S[(n.max(1) - 1).min(PAUSES_S.len() - 1)])
}

/// Longest wait, after a repeat's pause, for the host to stop stealing: the spells measured here
/// under our own load were minutes long (25–54 % stolen, 2026-12-21 02:15 UTC) and ended within
/// a minute of the load stopping (0.7 %), so a repeat that waits for a quiet window gets a fair
/// machine where one on a fixed pause met the same spell five times.
pub const CALM_WAIT_MAX: Duration = Duration::from_secs(30);

/// The window over which a calm host is measured.
const CALM_WINDOW: Duration = Duration::from_secs(2);

/// Waits, up to `max`, until a [`CALM_WINDOW`] in which the host stole at most
/// [`HOST_STEAL_LIMIT`]; returns how long it waited and the last window's share.
pub fn wait_for_a_calm_host(max: Duration) -> (Duration, f64) {
    let start = Instant::now();
    loop {
        let meter = StealMeter::start();
        std::thread::sleep(CALM_WINDOW);
        let share = meter.share();
        if share <= HOST_STEAL_LIMIT || start.elapsed() >= max {
            return (start.elapsed(), share);
        }
    }
}

/// Runs `body(attempt)` — a test's whole timing-dependent part, asserting as it goes — and
/// when it fails while the host stole more than [`HOST_STEAL_LIMIT`] of the CPU, runs it again
/// after [`repeat_pause`] and a wait for a calm host ([`wait_for_a_calm_host`], at most
/// [`CALM_WAIT_MAX`]), up to [`STALL_ATTEMPTS`] times; a failure on a host that did not
/// steal, or on the last attempt, fails the test with its own message. For bounds that cannot
/// be stated relative to what the machine delivered (a round trip through the test's own
/// threads, a watchdog's reaction on the wall clock): the bound stays exactly as strict, and a
/// run the machine spoiled costs a repeat, not a landing. `body` must be repeatable (fresh
/// directories and names per attempt). Retries stop early once the CI's [`RetryBudget`] is
/// spent.
pub fn retry_if_host_stole<T>(what: &str, body: impl FnMut(usize) -> T) -> T {
    let host = Host {
        steal: &|| {
            let meter = StealMeter::start();
            Box::new(move || meter.share())
        },
        pause: &repeat_pause,
        calm: &|| wait_for_a_calm_host(CALM_WAIT_MAX),
        budget: RetryBudget::from_env(),
    };
    retry_on(what, &host, body)
}

/// What [`retry_on`] asks of the machine: a steal meter (started by `steal()`, read by calling
/// what it returns), the pause before the n-th repeat, the wait for a calm host after it (how
/// long it took, the last share), the shared budget. The tests of this file give it a host of
/// their own.
struct Host<'a> {
    steal: &'a dyn Fn() -> Box<dyn Fn() -> f64>,
    pause: &'a dyn Fn(usize) -> Duration,
    calm: &'a dyn Fn() -> (Duration, f64),
    budget: RetryBudget,
}

/// [`retry_if_host_stole`] on `host`. A repeat is booked as the failed attempt's time plus the
/// pause (the next attempt's own time is not known yet).
fn retry_on<T>(what: &str, host: &Host<'_>, mut body: impl FnMut(usize) -> T) -> T {
    let attempts = attempts();
    for attempt in 1..=attempts {
        let started = Instant::now();
        let stolen_since = (host.steal)();
        let outcome = catch_unwind(AssertUnwindSafe(|| body(attempt)));
        let stolen = stolen_since();
        let pause = (host.pause)(attempt);
        match outcome {
            Ok(v) => return v,
            Err(panic)
                if stolen > HOST_STEAL_LIMIT
                    && attempt < attempts
                    && host.budget.spend(started.elapsed() + pause) =>
            {
                eprintln!(
                    "{what}: failed (above) while the host stole {:.1} % of the CPU (limit \
                     {:.1} %), which says nothing about the system under test; running it again \
                     in {pause:?} (attempt {} of {attempts})",
                    100.0 * stolen,
                    100.0 * HOST_STEAL_LIMIT,
                    attempt + 1
                );
                drop(panic);
                std::thread::sleep(pause);
                let (waited, share) = (host.calm)();
                if !waited.is_zero() {
                    eprintln!(
                        "{what}: waited {waited:.1?} more for the host to calm down (last {:.1} s: \
                         {:.1} % stolen)",
                        CALM_WINDOW.as_secs_f64(),
                        100.0 * share
                    );
                    host.budget.spend(waited);
                }
            }
            Err(panic) => {
                eprintln!(
                    "{what}: failed on attempt {attempt} with the host stealing {:.1} % (limit \
                     {:.1} %)",
                    100.0 * stolen,
                    100.0 * HOST_STEAL_LIMIT
                );
                resume_unwind(panic)
            }
        }
    }
    unreachable!("the last attempt returns or fails")
}

/// The environment variable that, set (to anything), makes every run count as it is: no
/// repeat for host steal here, none for a site's stall in `procs::repeat_unstalled`. For a
/// measurement that pauses the sites on purpose (`tests/scripts/loss-jitter-ab.sh --pause`):
/// there every run is "stalled", and judging the least stalled of five would pick the runs
/// the pauser happened to spare.
pub const NO_REPEATS_VAR: &str = "TELEOP_NO_REPEATS";

/// How many attempts a test gets: [`STALL_ATTEMPTS`], or one with [`NO_REPEATS_VAR`] set.
pub fn attempts() -> usize {
    if std::env::var_os(NO_REPEATS_VAR).is_some() {
        1
    } else {
        STALL_ATTEMPTS
    }
}

/// The environment variable naming the file in which `.ci/run` keeps the time spent on
/// [`retry_if_host_stole`]'s repeats across every test binary of one CI run.
pub const RETRY_LOG_VAR: &str = "TELEOP_HOST_RETRY_LOG";

/// Time all repeats of one CI run may take together. The CI must finish within 90 minutes
/// and takes 8–10 on a quiet host (a fresh clone's build adds 5–10): 30 minutes of repeats
/// still ends a run that a host spoils throughout in about an hour. Measured: the in-place CI
/// of 2026-12-21 03:00 UTC, the host stealing 16 % over the tests (45 % in its spells), spent
/// 975 s of the then 20-minute budget on 20 repeats and passed; a few more spoiled runs would
/// have failed it. Each test alone is capped by [`STALL_ATTEMPTS`].
pub const RETRY_BUDGET: Duration = Duration::from_secs(30 * 60);

/// The repeats' shared account: one line of milliseconds per repeat in the file named by
/// [`RETRY_LOG_VAR`] (appended whole, so parallel tests and binaries add up); no file, no
/// shared limit (a developer's `cargo test`).
#[derive(Debug)]
pub struct RetryBudget {
    log: Option<PathBuf>,
}

impl RetryBudget {
    /// The account `.ci/run` named, if any.
    pub fn from_env() -> Self {
        Self {
            log: std::env::var_os(RETRY_LOG_VAR).map(PathBuf::from),
        }
    }

    /// Milliseconds spent so far.
    fn spent_ms(&self) -> u64 {
        let Some(log) = &self.log else { return 0 };
        std::fs::read_to_string(log)
            .unwrap_or_default()
            .lines()
            .filter_map(|l| l.trim().parse::<u64>().ok())
            .sum()
    }

    /// Books `cost` and says whether it fits in [`RETRY_BUDGET`] (a refusal is said on stderr).
    pub fn spend(&self, cost: Duration) -> bool {
        use std::io::Write;
        let Some(log) = &self.log else { return true };
        let spent = Duration::from_millis(self.spent_ms());
        if spent + cost > RETRY_BUDGET {
            eprintln!(
                "no repeat: this CI run's repeats have taken {spent:?} of {RETRY_BUDGET:?} ({})",
                log.display()
            );
            return false;
        }
        let line = format!("{}\n", cost.as_millis());
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
            .and_then(|mut f| f.write_all(line.as_bytes()))
            .is_ok()
    }
}

#[cfg(test)]
mod steal_tests {
    #[allow(unused_imports)]
    use super::*;

    #[test]
    fn the_steal_share_is_read_from_the_cpu_line() {
        let stat = "cpu  100 5 50 800 10 1 2 32 0 0\ncpu0 50 2 25 400 5 0 1 16 0 0\n";
        assert_eq!(parse_cpu_line(stat), Some((32, 1000)));
        assert_eq!(parse_cpu_line("cpu0 1 2 3\n"), None);
        assert_eq!(parse_cpu_line("cpu  1 2 x 4 5 6 7 8\n"), None);
        assert!((share_between(Some((32, 1000)), Some((82, 2000))) - 0.05).abs() < 1e-12);
        assert_eq!(share_between(Some((32, 1000)), Some((32, 1000))), 0.0);
        assert_eq!(share_between(None, Some((1, 2))), 0.0);
    }

    /// A host that steals `share` over every run and never makes a repeat wait.
    fn host(share: f64, budget: RetryBudget) -> Host<'static> {
        let steal: Box<dyn Fn() -> Box<dyn Fn() -> f64>> =
            Box::new(move || Box::new(move || share));
        Host {
            steal: Box::leak(steal),
            pause: &|_| Duration::ZERO,
            calm: &|| (Duration::ZERO, 0.0),
            budget,
        }
    }

    fn no_budget() -> RetryBudget {
        RetryBudget { log: None }
    }

    /// Runs `retry_on` with a body that fails its first `failures` attempts; returns the
    /// attempt that passed (None: the test failed) and how many ran.
    fn outcome(host: &Host<'_>, failures: usize) -> (Option<usize>, usize) {
        let mut runs = 0;
        let passed = catch_unwind(AssertUnwindSafe(|| {
            retry_on("t", host, |a| {
                runs += 1;
                assert!(a > failures, "the system under test failed");
                a
            })
        }))
        .ok();
        (passed, runs)
    }

    #[test]
    fn a_failure_without_steal_fails_at_once_and_a_pass_returns() {
        assert_eq!(outcome(&host(0.0, no_budget()), 0), (Some(1), 1));
        assert_eq!(outcome(&host(0.0, no_budget()), 1), (None, 1));
        assert_eq!(
            outcome(&host(HOST_STEAL_LIMIT, no_budget()), 1),
            (None, 1),
            "at the limit"
        );
    }

    #[test]
    fn a_failure_while_the_host_stole_is_repeated_up_to_the_attempts() {
        let stealing = host(0.05, no_budget());
        assert_eq!(outcome(&stealing, 2), (Some(3), 3));
        assert_eq!(outcome(&stealing, STALL_ATTEMPTS), (None, STALL_ATTEMPTS));
    }

    #[test]
    fn a_spent_budget_stops_the_repeats() {
        let log = std::env::temp_dir().join(format!("retry-spent-{}", std::process::id()));
        std::fs::write(&log, format!("{}\n", RETRY_BUDGET.as_millis())).unwrap();
        let spent = host(
            0.05,
            RetryBudget {
                log: Some(log.clone()),
            },
        );
        assert_eq!(outcome(&spent, 1), (None, 1));
        // A test's scratch file; absent is as good as removed.
        let _ = std::fs::remove_file(&log);
    }

    #[test]
    fn the_budget_adds_up_every_repeat_and_refuses_past_its_end() {
        let log = std::env::temp_dir().join(format!("retry-budget-{}", std::process::id()));
        // A test's scratch file; absent is as good as removed.
        let _ = std::fs::remove_file(&log);
        let budget = RetryBudget {
            log: Some(log.clone()),
        };
        assert!(budget.spend(Duration::from_secs(600)));
        assert!(budget.spend(Duration::from_secs(500)));
        assert_eq!(budget.spent_ms(), 1_100_000);
        let left = RETRY_BUDGET - Duration::from_secs(1100);
        assert!(
            !budget.spend(left + Duration::from_secs(1)),
            "past the budget"
        );
        assert!(budget.spend(left));
        assert!(RetryBudget { log: None }.spend(Duration::from_secs(10_000)));
        // A test's scratch file; absent is as good as removed.
        let _ = std::fs::remove_file(&log);
    }

    #[test]
    fn repeats_wait_longer_each_time() {
        let s: Vec<u64> = (1..=6).map(|n| repeat_pause(n).as_secs()).collect();
        assert_eq!(s, [3, 5, 10, 15, 15, 15]);
    }
}
