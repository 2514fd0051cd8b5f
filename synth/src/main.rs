//! `teleop-synth`: design, reduce, discretize and analyse H∞ teleoperation controllers.
//! The work is in [`cli`]; this file only hands over the exit code.

mod cli;

fn main() -> std::process::ExitCode {
    cli::run()
}
