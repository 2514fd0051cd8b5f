//! Command-line interface: one file per subcommand. Errors print with their whole cause chain;
//! bad input (a malformed or missing file, an invalid argument) exits with status 2, any other
//! failure with 1, as clap does for usage errors.

mod analyze;
mod balred;
mod c2d;
mod design;
mod hinfnorm;
mod hinfsyn;
mod output;
mod pade;
mod paper;
mod passivity;
mod simulate;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub use output::BadInput;

/// H∞ design tools for bilateral teleoperation (Yan & Salcudean, 1996).
///
/// System files are JSON: {"a": n×n, "b": n×m, "c": p×n, "d": p×m} as row-major nested arrays,
/// with "ts" (seconds) added for discrete time. Every subcommand takes --json for machine output.
#[derive(Debug, Parser)]
#[command(name = "teleop-synth", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// H∞ norm and peak frequency of a stable continuous or discrete system.
    Hinfnorm(hinfnorm::Args),
    /// Balanced truncation to a given order (square-root method; unstable part kept).
    Balred(balred::Args),
    /// Discretize a continuous system (Tustin, optionally prewarped, or zero-order hold).
    C2d(c2d::Args),
    /// Padé approximant of the delay e^{-sT}.
    Pade(pade::Args),
    /// γ-optimal H∞ output-feedback synthesis on a plant file (u = K y).
    Hinfsyn(hinfsyn::Args),
    /// Design a teleoperation controller: plant → β iteration → reduction → Tustin → file.
    Design(design::Args),
    /// Simulate a controller file in a scenario (deterministic, exact sample delays).
    Simulate(simulate::Args),
    /// Closed-loop Bode data, stiffness and delay stability sweeps, plots (PNG + SVG).
    Analyze(analyze::Args),
    /// The paper's Section III for device sets: the claims table and its Figs. 8, 10, 11, 13.
    Paper(paper::Args),
    /// The paper's passivity extension: wave-variable designs, γ, ‖S‖∞ and PR checks, delays.
    Passivity(passivity::Args),
}

/// Parse the arguments, run the subcommand, map errors to exit codes.
pub fn run() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Hinfnorm(a) => hinfnorm::run(&a),
        Command::Balred(a) => balred::run(&a),
        Command::C2d(a) => c2d::run(&a),
        Command::Pade(a) => pade::run(&a),
        Command::Hinfsyn(a) => hinfsyn::run(&a),
        Command::Design(a) => design::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::Analyze(a) => analyze::run(&a),
        Command::Paper(a) => paper::run(&a),
        Command::Passivity(a) => passivity::run(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.chain().any(|c| c.downcast_ref::<BadInput>().is_some()) {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}
