//! The device flags both sites share (`--device`, `--device-timeout-ms`, `--device-config`),
//! flattened into each site's command line, and their checked form [`DeviceSetup`].

use std::path::PathBuf;

use clap::Args;

use crate::device_map::DeviceMap;
use crate::device_udp::DeviceChoice;
use crate::error::{Result, SiteError};
use crate::ros2_robot_config::Ros2RobotConfig;

/// The device flags of a site.
#[derive(Args, Clone, Debug)]
pub struct DeviceArgs {
    /// The device: `sim` (the scenario's simulated device), `udp:IP:PORT` — listen there
    /// for a device process on the teleop device link (docs/device-link.md; e.g.
    /// deploy/devices/example_device.c or emulated_device.py) and send its actuator forces to
    /// where its readings come from — or, on the slave, `ros2`: a ros2_control robot over
    /// rmw_zenoh, its joint states in and effort commands out (needs --device-config; README,
    /// "ROS 2").
    #[arg(long, value_name = "sim|udp:IP:PORT|ros2", default_value = "sim")]
    pub device: DeviceChoice,

    /// With `--device udp` or `ros2`: a reading older than this at a tick is a device fault (the slave
    /// goes to safe mode and ramps its force to zero; the master fades and disengages), ms.
    #[arg(long, value_name = "MS", default_value_t = 20.0)]
    pub device_timeout_ms: f64,

    /// With `--device udp`: the device TOML — which device axis is each teleop axis, its
    /// sign, units, force limit and workspace (README, "Connecting a real device"). Default:
    /// teleop axis i is the device's axis i, in m and N, unlimited. With `--device ros2`
    /// (required): the robot's file — domain, topics, the joint of each axis and its units
    /// (site-common/src/ros2_robot_config.rs, deploy/ros2/robot.toml).
    #[arg(long, value_name = "FILE")]
    pub device_config: Option<PathBuf>,
}

impl Default for DeviceArgs {
    fn default() -> Self {
        Self {
            device: DeviceChoice::Sim,
            device_timeout_ms: 20.0,
            device_config: None,
        }
    }
}

/// The checked device flags.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceSetup {
    /// Which device.
    pub choice: DeviceChoice,
    /// Its map (the identity without `--device-config`).
    pub map: DeviceMap,
    /// The device timeout, ns.
    pub timeout_ns: u64,
    /// The robot's file (`--device ros2`).
    pub robot: Option<Ros2RobotConfig>,
}

impl DeviceArgs {
    /// Checks the flags for a site of `axes` axes at period `ts_s` and reads the device TOML;
    /// errors name the flag (and the TOML's field).
    pub fn checked(&self, axes: usize, ts_s: f64) -> Result<DeviceSetup> {
        let ms = self.device_timeout_ms;
        let two_periods_ms = 2.0 * ts_s * 1e3;
        if !(ms.is_finite() && ms >= two_periods_ms && ms <= 3_600_000.0) {
            return Err(SiteError::config(
                "--device-timeout-ms",
                format!(
                    "{ms} ms: must be at least two periods ({two_periods_ms} ms; a device \
                     streaming at the site's rate would trip a shorter one) and at most an hour"
                ),
            ));
        }
        let mut robot = None;
        let map = match (&self.device_config, self.device) {
            (None, DeviceChoice::Ros2) => {
                return Err(SiteError::config(
                    "--device-config",
                    "--device ros2 needs the robot's file: its topics and the joint of each \
                     axis (deploy/ros2/robot.toml is an example)",
                ))
            }
            (Some(path), DeviceChoice::Ros2) => {
                robot = Some(Ros2RobotConfig::load(path, axes)?);
                DeviceMap::identity(axes)
            }
            (None, _) => DeviceMap::identity(axes),
            (Some(path), DeviceChoice::Udp(_)) => DeviceMap::load(path, axes)?,
            (Some(_), DeviceChoice::Sim) => {
                return Err(SiteError::config(
                    "--device-config",
                    "maps a device on the UDP link: it needs --device udp:IP:PORT",
                ))
            }
        };
        Ok(DeviceSetup {
            choice: self.device,
            map,
            timeout_ns: (ms * 1e6).round() as u64,
            robot,
        })
    }

    /// The flags as arguments of a site's command line (for a parent that starts one).
    pub fn to_argv(&self) -> Vec<String> {
        let mut v = vec![
            "--device".to_owned(),
            self.device.to_string(),
            "--device-timeout-ms".to_owned(),
            self.device_timeout_ms.to_string(),
        ];
        if let Some(p) = &self.device_config {
            v.push("--device-config".to_owned());
            v.push(p.display().to_string());
        }
        v
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn checks_the_timeout_and_the_config_flag_and_round_trips_argv() {
        let sim = DeviceArgs::default().checked(2, 1e-3).unwrap();
        assert_eq!(
            (sim.choice, sim.timeout_ns, sim.map),
            (DeviceChoice::Sim, 20_000_000, DeviceMap::identity(2))
        );
        let short = DeviceArgs {
            device_timeout_ms: 1.5,
            ..DeviceArgs::default()
        };
        let e = short.checked(1, 1e-3).unwrap_err().to_string();
        assert!(e.starts_with("--device-timeout-ms"), "{e}");
        let config_on_sim = DeviceArgs {
            device_config: Some("x.toml".into()),
            ..DeviceArgs::default()
        };
        let e = config_on_sim.checked(1, 1e-3).unwrap_err().to_string();
        assert!(e.starts_with("--device-config"), "{e}");
        let udp = DeviceArgs {
            device: "udp:127.0.0.1:9100".parse().unwrap(),
            device_timeout_ms: 30.0,
            device_config: Some("dev.toml".into()),
        };
        assert_eq!(
            udp.to_argv(),
            [
                "--device",
                "udp:127.0.0.1:9100",
                "--device-timeout-ms",
                "30",
                "--device-config",
                "dev.toml"
            ]
        );
    }
}
