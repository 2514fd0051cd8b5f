//! The demo's orchestration: child processes, built-in scenarios, the controller choice.

pub mod children;
pub mod pair;

use anyhow::Result;
use teleop_site::SiteError;
use teleop_synth::sim::{Environment, Scenario};

/// Built-in scenario names.
pub const SCENARIOS: [&str; 2] = ["free-then-wall", "free"];

/// Where the demo puts the wall, m (slave coordinates).
///
/// `Scenario::free_then_wall()` places it at 2 mm, which the slave never reaches: the hand
/// (200 N/m) against the master's local loop (720 N/m) takes x_m to at most 8.7 mm, so
/// x_s ≤ 0.87 mm even with perfect tracking (0.33 mm with kappa1). At 0.1 mm the free phase
/// (x_s within ±0.07 mm) stays free and the push makes contact.
pub const DEMO_WALL_M: f64 = 1e-4;

/// A built-in scenario by name, or a scenario TOML file (a name ending in `.toml`).
pub fn scenario(name: &str) -> Result<Scenario> {
    if name.ends_with(".toml") {
        return crate::cmd::run::load_scenario(Some(&name.into()));
    }
    match name {
        "free-then-wall" => {
            let mut s = Scenario::free_then_wall();
            if let Environment::Wall { position_m, .. } = &mut s.environment {
                *position_m = DEMO_WALL_M;
            }
            Ok(s)
        }
        "free" => Ok(Scenario {
            environment: Environment::Free,
            ..Scenario::free_then_wall()
        }),
        _ => Err(SiteError::config(
            "--scenario",
            format!(
                "unknown scenario \"{name}\" (built in: {}; or a path ending in .toml)",
                SCENARIOS.join(", ")
            ),
        )
        .into()),
    }
}

/// The preset and Padé order the demo designs for a one-way delay of `delay_ms`.
///
/// Without delay: `kappa1`, the paper's design example. With delay, both kappa1 and kappa5
/// (E = 10 N/m in the plant) designed with the delay as a second-order Padé approximant stay
/// stable on the demo's scenario up to 50 ms each way and on walls of 3 000 and 30 000 N/m
/// (`cargo run --release -p master-site --example delay_choice`); they differ in force
/// transparency. At 5 and 20 ms kappa5 reaches β = 0.443 / 0.438 (kappa1 0.346) and a force
/// scale of 39.0 / 41.7 against n_f = 40 (kappa1 31.6 / 32.6) with the same tracking
/// (3.55 / 3.74 mm RMS against 3.59 / 3.70 mm); at 50 ms kappa5 overshoots to 54 while kappa1
/// gives 36. So: kappa5 up to 20 ms, kappa1 beyond.
pub fn preset_for_delay(delay_ms: f64) -> (&'static str, usize) {
    if delay_ms <= 0.0 {
        ("kappa1", 0)
    } else if delay_ms <= 20.0 {
        ("kappa5", 2)
    } else {
        ("kappa1", 2)
    }
}
