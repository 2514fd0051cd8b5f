//! `teleop-router`: a Zenoh router for routed teleop sessions (see `teleop_site::router`).

fn main() -> std::process::ExitCode {
    teleop_site::router::main()
}
