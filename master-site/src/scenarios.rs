//! The built-in scenarios (`--scenario NAME`) and the controller the demo designs for a delay:
//! the site's choices, which `run` and the tools (`teleop-tools`' demo) share.

use anyhow::Result;
use teleop_site::SiteError;
use teleop_synth::sim::{Environment, Scenario};

/// Built-in scenario names.
pub const SCENARIOS: [&str; 3] = ["free-then-wall", "free", "soft1-free-then-wall"];

/// `soft1-free-then-wall`: free-then-wall on the floating devices of the soft1 preset (local
/// loops at 3 rad/s), where the delay-free design fails at 30 ms (README, "Soft devices").
const SOFT1_FREE_THEN_WALL: &str = include_str!("../../synth/scenarios/soft1-free-then-wall.toml");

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
        "soft1-free-then-wall" => Ok(Scenario::from_toml_str(SOFT1_FREE_THEN_WALL)?),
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

/// The preset and Padé order the demo designs for a one-way delay of `delay_ms`: kappa1, with
/// a second-order Padé approximant of the delay when there is one.
///
/// Why kappa1 at every delay (issue 18). Both kappa1 and kappa5 (E = 10 N/m in the plant),
/// designed with the delay as a second-order Padé approximant, stay stable on the demo's
/// scenario up to 50 ms each way and on walls of 3 000 and 30 000 N/m (`cargo run --release
/// -p master-site --example delay_choice`), with the same tracking; kappa5 is more
/// transparent to force (β = 0.443 / 0.438 at 5 / 20 ms against 0.346, force scale 39.0 /
/// 41.7 against 31.6 / 32.6 for n_f = 40). But kappa5 tolerates only ±1, ±2, ±3 and ±7.5 ms
/// of delay variation at 5, 10, 20 and 25 ms (`teleop-synth analyze`, "delay variation"),
/// kappa1 the whole ±30 ms grid; and a host that pauses the sites makes the delay vary more
/// than that: under `tests/scripts/pauser.py` kappa5 for 20 ms diverged in 6 of 10 demo runs,
/// kappa1 in none (BENCHMARKS.md, "A host that pauses the sites"), and kappa5 for 5 ms
/// tripped the divergence detector in 4 of 5 runs of the delay sweep on a host stealing 6 %.
/// So the default is the design that holds; `demo --preset kappa5` is there for the force
/// transparency on a host that does not pause.
pub fn preset_for_delay(delay_ms: f64) -> (&'static str, usize) {
    ("kappa1", pade_order_for_delay(delay_ms))
}

/// The Padé order the demo designs any preset with: 2 for a delay, 0 without.
pub fn pade_order_for_delay(delay_ms: f64) -> usize {
    if delay_ms > 0.0 {
        2
    } else {
        0
    }
}
