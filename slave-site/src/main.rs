//! `slave-site`: see the library's documentation, or `slave-site --help`.

use clap::Parser;

fn main() -> std::process::ExitCode {
    teleop_site::exit::main(|| slave_site::run(slave_site::Cli::parse()))
}
