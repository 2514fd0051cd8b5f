//! The command line: `master-site run | demo | report | replay` (and the hidden `bench` and `pong` the
//! benchmarks use); all but `run` are `teleop-tools`' ([`crate::tools`]). Exit status: 0 done, 1 run-time failure, 2 bad flag, config or scenario
//! (the message names the field) — see `teleop_site::exit` — and 3 ([`EXIT_DIVERGED`]) when
//! `run` or `demo` caught the closed loop diverging and stopped it (see
//! [`crate::divergence`]).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::cmd;
use crate::divergence::{Diverged, EXIT_DIVERGED};
use crate::tools::{self, ToolArgs};

/// The master site of a teleop session: runs the controller beside the master device and
/// closes the force-reflecting loop with `slave-site` over Zenoh.
#[derive(Parser, Debug)]
#[command(name = "master-site", version, about, long_about = None,
          after_help = "Exit status: 0 done, 1 run-time failure, 2 bad flag, configuration or \
                        scenario, 3 the closed loop diverged and was stopped (run, demo).")]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run the master site: controller, simulated master device and operator, Zenoh loop.
    Run(Box<cmd::run::RunArgs>),
    /// Design (or load a cached) controller, start slave-site (and the link emulator for a
    /// delay), run a scenario, stop everything, write recordings, report and plots.
    #[command(disable_help_flag = true)]
    Demo(ToolArgs),
    /// Recompute the report and plots of a run from its recordings.
    #[command(disable_help_flag = true)]
    Report(ToolArgs),
    /// Feed a master recording's inputs through the tick core again: reproduce its commands
    /// bit for bit, or see what another controller would have commanded (--controller).
    #[command(disable_help_flag = true)]
    Replay(ToolArgs),
    /// Run the session offline: both sites' tick cores and simulated devices over a link of
    /// --link-delay-ms each way, in simulated time, with the flags of `run`.
    #[command(disable_help_flag = true)]
    Twin(ToolArgs),
    /// Benchmarks of the runtime (loop period, round trip against a plain Zenoh ping/pong).
    #[command(hide = true, disable_help_flag = true)]
    Bench(ToolArgs),
    /// Echo ping payloads back (the far end of the bench's plain Zenoh ping/pong).
    #[command(hide = true, disable_help_flag = true)]
    Pong(ToolArgs),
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
        Command::Run(args) => cmd::run::main(&args),
        Command::Demo(args) => tools::hand_over("demo", &args),
        Command::Report(args) => tools::hand_over("report", &args),
        Command::Replay(args) => tools::hand_over("replay", &args),
        Command::Twin(args) => tools::hand_over("twin", &args),
        Command::Bench(args) => tools::hand_over("bench", &args),
        Command::Pong(args) => tools::hand_over("pong", &args),
    }
}

/// Writes `text` and a newline to stdout. A closed pipe (`master-site report … | head`) ends
/// the output quietly instead of panicking as `println!` would.
pub fn print_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.map_err(|e| anyhow::anyhow!("writing to stdout: {e}")),
    }
}
