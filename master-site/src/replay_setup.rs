//! What a replay (`master-site replay`, in `teleop-tools`) needs besides the recorded ticks:
//! the tick core's settings and the control law, which `run` writes into its recording's
//! metadata under [`SETUP_KEY`] beside the controller file and the device TOML.

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::controller::{ControllerKind, PdGains};
use crate::tick::CoreConfig;

/// The metadata key of the [`ReplaySetup`] (TOML).
pub const SETUP_KEY: &str = "replay_setup";
/// The metadata key of the controller file's TOML (H∞ runs).
pub const CONTROLLER_FILE_KEY: &str = "controller_file";
/// The metadata key of the device TOML's text (`--device-config`).
pub const DEVICE_CONFIG_KEY: &str = "device_config";

/// What a replay needs besides the controller file and the scenario, recorded by `run`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReplaySetup {
    /// The tick core's settings.
    pub core: CoreConfig,
    /// The control law.
    pub controller_kind: ControllerKind,
    /// The PD baseline's gains.
    pub pd: PdGains,
    /// Axes.
    pub axes: usize,
}

impl ReplaySetup {
    /// As TOML, for the metadata.
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string(self).context("encoding the replay setup")
    }

    /// From the metadata's TOML.
    pub fn from_toml(text: &str) -> Result<Self> {
        toml::from_str(text).context("the recording's replay_setup metadata")
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::controller::{ControllerKind, PdGains};
    use crate::divergence::DivergenceConfig;
    use crate::safety::SafetyConfig;

    #[test]
    fn the_setup_survives_its_toml_with_infinite_thresholds() {
        let setup = ReplaySetup {
            core: CoreConfig {
                ts_s: 1e-3,
                safety: SafetyConfig {
                    stale_ns: 50_000_000,
                    fade_ns: 100_000_000,
                    rearm_ticks: 20,
                    engage_timeout_ns: 500_000_000,
                },
                force_limit_n: 50.0,
                rate_limit_n_per_s: f64::INFINITY,
                divergence: DivergenceConfig {
                    workspace_m: f64::INFINITY,
                    saturation_window_s: 0.25,
                },
                catch_up: true,
            },
            controller_kind: ControllerKind::Pd,
            pd: PdGains::default(),
            axes: 3,
        };
        assert_eq!(
            ReplaySetup::from_toml(&setup.to_toml().unwrap()).unwrap(),
            setup
        );
    }
}
