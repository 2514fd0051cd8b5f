//! `master-site`: see the library ([`master_site`]) and `master-site --help`.

fn main() -> std::process::ExitCode {
    master_site::cli::main()
}
