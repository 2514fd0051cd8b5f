//! The command line: `teleop-tools demo | report | replay` (and the hidden `bench` and `pong` the
//! benchmarks use), which `master-site` hands its own subcommands of those names to. Exit
//! status as `master-site`'s: 0 done, 1 run-time failure, 2 bad flag, config or scenario (the
//! message names the field) — see `teleop_site::exit` — and 3 ([`EXIT_DIVERGED`]) when `demo`
//! caught the closed loop diverging and stopped it.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use master_site::divergence::{Diverged, EXIT_DIVERGED};

use crate::cmd;

/// The tools around a teleop session: the demo, reports and replay of recordings, benchmarks.
/// Usually run as `master-site demo`, `master-site report`, `master-site replay`.
#[derive(Parser, Debug)]
#[command(name = "master-site", version, about, long_about = None,
          after_help = "Exit status: 0 done, 1 run-time failure, 2 bad flag, configuration or \
                        scenario, 3 the closed loop diverged and was stopped (demo).")]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Design (or load a cached) controller, start slave-site (and the link emulator for a
    /// delay), run a scenario, stop everything, write recordings, report and plots.
    Demo(cmd::demo::DemoArgs),
    /// Recompute the report and plots of a run from its recordings.
    Report(cmd::report::ReportArgs),
    /// Feed a master recording's inputs through the tick core again: reproduce its commands
    /// bit for bit, or see what another controller would have commanded (--controller).
    Replay(cmd::replay::ReplayArgs),
    /// Run the session offline: both sites' tick cores and simulated devices over a link of
    /// --link-delay-ms each way, in simulated time, with the flags of `master-site run`.
    Twin(Box<cmd::twin::TwinArgs>),
    /// Benchmarks of the runtime (loop period, round trip against a plain Zenoh ping/pong).
    #[command(hide = true)]
    Bench(cmd::bench::BenchArgs),
    /// Echo ping payloads back (the far end of the bench's plain Zenoh ping/pong).
    #[command(hide = true)]
    Pong(cmd::bench::PongArgs),
}

/// Parses the command line and runs it; the whole of `main`.
pub fn main() -> ExitCode {
    // clap prints help and version (status 0) and flag errors (status 2) itself.
    let cli = Cli::parse();
    match run(cli) {
        Err(e) if e.downcast_ref::<Diverged>().is_some() => {
            eprintln!("error: {e:#}");
            ExitCode::from(EXIT_DIVERGED)
        }
        result => teleop_site::exit::main(|| result),
    }
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Demo(args) => cmd::demo::main(&args),
        Command::Report(args) => cmd::report::main(&args),
        Command::Replay(args) => cmd::replay::main(&args),
        Command::Twin(args) => cmd::twin::main(&args),
        Command::Bench(args) => cmd::bench::main(&args),
        Command::Pong(args) => cmd::bench::pong(&args),
    }
}
