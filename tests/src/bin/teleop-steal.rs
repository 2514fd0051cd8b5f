//! `teleop-steal`: takes CPU away from everything else on this machine at a chosen share, as a
//! hypervisor that steals time does (issue 17; the algorithm is in `teleop_tests::steal`).
//! Runs until SIGINT/SIGTERM or `--duration-s`, then prints what it took as JSON on stdout.
//! Bad flags exit 2; a machine that refuses SCHED_FIFO exits 1, saying so.

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use clap::Parser;
use signal_hook::consts::{SIGINT, SIGTERM};
use teleop_tests::steal::{self, parse_burst_ms, Pattern, StealConfig, StealError};

/// Steal CPU time from every other thread: one SCHED_FIFO thread pinned to each CPU spins for a
/// burst of a few ms at random gaps, taking --percent of each CPU.
#[derive(Debug, Parser)]
#[command(
    name = "teleop-steal",
    version,
    after_help = "Examples:\n  \
      teleop-steal --percent 5                      # 5 % of every CPU, all at once, 2-8 ms bursts\n  \
      teleop-steal --percent 10 --pattern independent --burst-ms 4..30\n  \
      teleop-steal --percent 10 --duration-s 60 & CI=true bash .ci/run\n\
      Needs root or CAP_SYS_NICE (SCHED_FIFO). On SIGINT/SIGTERM or after --duration-s it \
      prints per CPU the bursts and the share actually taken (measured) as JSON."
)]
struct Args {
    /// Share of each CPU to take, percent (above 0, at most 50).
    #[arg(long, default_value_t = 5.0)]
    percent: f64,
    /// Burst length in ms: MS, or MIN..MAX drawn uniformly.
    #[arg(long, default_value = "2..8", value_parser = parse_burst)]
    burst_ms: (f64, f64),
    /// `together`: every CPU at the same moments (a paused VM); `independent`: each CPU on its
    /// own random schedule (one process stopped while others run).
    #[arg(long, value_enum, default_value_t = Pattern::Together)]
    pattern: Pattern,
    /// SCHED_FIFO priority of the spinners (above the sites' 10).
    #[arg(long, default_value_t = steal::DEFAULT_PRIORITY)]
    priority: u8,
    /// Seed of the random schedules.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Spread of the gaps around their mean, 0 to 1 (gaps drawn from mean·(1 ± S)); 0 makes
    /// the bursts periodic, as a host's CPU quota throttles a VM once per quota period (e.g.
    /// `--percent 25 --burst-ms 25 --gap-spread 0`: 25 ms of every 100 ms).
    #[arg(long, default_value_t = steal::DEFAULT_GAP_SPREAD)]
    gap_spread: f64,
    /// Stop after this many seconds (default: at SIGINT or SIGTERM).
    #[arg(long)]
    duration_s: Option<f64>,
}

fn parse_burst(s: &str) -> Result<(f64, f64), String> {
    parse_burst_ms(s).map_err(|e| e.to_string())
}

fn main() -> ExitCode {
    let args = Args::parse();
    let cfg = StealConfig {
        percent: args.percent,
        burst_ms: args.burst_ms,
        pattern: args.pattern,
        priority: args.priority,
        seed: args.seed,
        gap_spread: args.gap_spread,
    };
    if let Err(e) = cfg.validate() {
        eprintln!("teleop-steal: {e}");
        return ExitCode::from(2);
    }
    if let Some(d) = args.duration_s {
        if !(d.is_finite() && d > 0.0) {
            eprintln!("teleop-steal: --duration-s {d}: give a positive number of seconds");
            return ExitCode::from(2);
        }
    }
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        if let Err(e) = signal_hook::flag::register(sig, Arc::clone(&stop)) {
            eprintln!("teleop-steal: installing the signal handler: {e}");
            return ExitCode::FAILURE;
        }
    }
    if let Some(d) = args.duration_s {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_secs_f64(d));
            stop.store(true, Ordering::Relaxed);
        });
    }
    match steal::run(&cfg, &stop) {
        Ok(report) => {
            println!("{}", serde_json::to_string(&report).unwrap_or_default());
            ExitCode::SUCCESS
        }
        Err(e @ StealError::Setup { .. }) | Err(e @ StealError::NoCpu) => {
            eprintln!("teleop-steal: {e}");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("teleop-steal: {e}");
            ExitCode::from(2)
        }
    }
}
