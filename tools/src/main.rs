//! `teleop-tools`: see the library ([`teleop_tools`]); `master-site demo|report|replay` run it.

fn main() -> std::process::ExitCode {
    teleop_tools::cli::main()
}
