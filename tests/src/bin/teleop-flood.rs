//! `teleop-flood`: the hostile publisher of the fault scenarios (a test tool, not installed
//! with the sites). Everything is in [`teleop_tests::flood`].

use clap::Parser;

fn main() -> std::process::ExitCode {
    let args = teleop_tests::flood::Args::parse();
    teleop_site::exit::main(|| teleop_tests::flood::main(&args))
}
