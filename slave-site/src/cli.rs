//! The command line of `slave-site` and its checked form, [`SlaveConfig`].

use std::path::PathBuf;
use std::time::Duration;

use clap::Parser;
use teleop_site::device_args::{DeviceArgs, DeviceSetup};
use teleop_site::device_udp::DeviceChoice;
use teleop_site::{CommonArgs, SiteError};
use teleop_synth::sim::Scenario;

/// `slave-site`: applies the master's force commands to the slave device and returns its state.
#[derive(Parser, Debug, Clone)]
#[command(
    name = "slave-site",
    version,
    about = "The slave site of a teleop session: applies the master's force commands to the \
             (simulated) slave device, returns its state, and falls back to a safe state when \
             commands stop or arrive invalid.",
    after_help = "Prints a JSON summary on stdout at exit. Exit status: 0 after a normal stop \
                  (duration, Ctrl-C/SIGTERM, stdin closed with --stop-on-stdin-eof), 1 on a \
                  run-time failure, 2 on a bad flag, configuration or scenario."
)]
pub struct Cli {
    /// Zenoh session, session name, axes, period and recording.
    #[command(flatten)]
    pub common: CommonArgs,

    /// Scenario TOML (teleop-synth's format): the environment (free, or a wall) and the slave
    /// device are taken from it; the operator part is ignored. Needed with `--device sim`.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,

    /// The slave device and its link (a robot's driver as a separate process).
    #[command(flatten)]
    pub device: DeviceArgs,

    /// The live view (Foxglove WebSocket).
    #[command(flatten)]
    pub live: teleop_site::live::LiveArgs,

    /// Safe mode after this long without a valid command while engaged, ms.
    #[arg(long, value_name = "MS", default_value_t = 50.0, value_parser = positive_ms)]
    pub watchdog_ms: f64,

    /// Reject commands asking more than this force on any axis, N.
    #[arg(long, value_name = "N", default_value_t = 50.0, value_parser = positive)]
    pub force_limit_n: f64,

    /// Reject commands older than this when the loop takes them (local receipt time), ms.
    #[arg(long, value_name = "MS", default_value_t = 100.0, value_parser = positive_ms)]
    pub max_command_age_ms: f64,

    /// On leaving engaged mode the actuator force ramps linearly to zero in this time, ms
    /// (0: at once).
    #[arg(long, value_name = "MS", default_value_t = 20.0, value_parser = non_negative_ms)]
    pub ramp_ms: f64,

    /// Stop after this many seconds (default: run until stopped).
    #[arg(long, value_name = "S", value_parser = positive)]
    pub duration_s: Option<f64>,

    /// RK4 substeps per period of the simulated slave (1 to 1000).
    #[arg(long, value_name = "N", default_value_t = 4,
          value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub substeps: u32,

    /// Also stop cleanly when standard input is closed (for a parent process).
    #[arg(long)]
    pub stop_on_stdin_eof: bool,

    /// Also write the JSON summary to this file.
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
}

fn number(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{v} is not finite"))
    }
}

fn positive(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{v}: must be > 0"))
    }
}

fn positive_ms(s: &str) -> Result<f64, String> {
    let v = positive(s)?;
    if v <= 3_600_000.0 {
        Ok(v)
    } else {
        Err(format!("{v} ms: more than an hour"))
    }
}

fn non_negative_ms(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if (0.0..=3_600_000.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} ms: must be 0 to 3600000"))
    }
}

fn ms_to_ns(ms: f64) -> u64 {
    (ms * 1e6).round() as u64
}

/// The checked configuration of a run.
#[derive(Clone, Debug)]
pub struct SlaveConfig {
    /// The command line it came from.
    pub cli: Cli,
    /// The scenario (absent with a device on the UDP link and no `--scenario`).
    pub scenario: Option<Scenario>,
    /// The device, its map and timeout.
    pub device: DeviceSetup,
    /// Watchdog time, ns.
    pub watchdog_ns: u64,
    /// Ramp time, ns.
    pub ramp_ns: u64,
    /// Age limit, ns.
    pub max_age_ns: u64,
    /// Run length (None: until stopped).
    pub duration: Option<Duration>,
}

impl SlaveConfig {
    /// Checks the flags together and reads the scenario; errors name the flag or the
    /// scenario field (usage errors: exit status 2).
    pub fn from_cli(cli: Cli) -> Result<Self, SiteError> {
        cli.common.validate()?;
        let ts_ms = cli.common.ts_s * 1e3;
        if cli.watchdog_ms < 2.0 * ts_ms {
            return Err(SiteError::config(
                "--watchdog-ms",
                format!(
                    "{} ms is shorter than two periods ({} ms): it would trip between commands",
                    cli.watchdog_ms,
                    2.0 * ts_ms
                ),
            ));
        }
        if cli.max_command_age_ms < ts_ms {
            return Err(SiteError::config(
                "--max-command-age-ms",
                format!(
                    "{} ms is shorter than a period ({ts_ms} ms)",
                    cli.max_command_age_ms
                ),
            ));
        }
        if let Some(ms) = cli.common.playout_ms.0 {
            // A released command is up to the margin (plus the tick's wait) old on receipt
            // time: it must stay inside the age limit and the watchdog.
            let limit = cli.max_command_age_ms.min(cli.watchdog_ms) - ts_ms;
            if ms >= limit {
                return Err(SiteError::config(
                    "--playout-ms",
                    format!(
                        "{ms} ms leaves no room below --max-command-age-ms ({} ms) and \
                         --watchdog-ms ({} ms) less a period: every command would be too old \
                         or trip the watchdog",
                        cli.max_command_age_ms, cli.watchdog_ms
                    ),
                ));
            }
        }
        let device = cli.device.checked(cli.common.axes, cli.common.ts_s)?;
        let scenario = match (&cli.scenario, device.choice) {
            (Some(path), _) => Some(read_scenario(path)?),
            (None, DeviceChoice::Udp(_) | DeviceChoice::Ros2) => None,
            (None, DeviceChoice::Sim) => {
                return Err(SiteError::config(
                    "--scenario",
                    "the simulated device (--device sim) needs a scenario file",
                ))
            }
        };
        Ok(Self {
            device,
            watchdog_ns: ms_to_ns(cli.watchdog_ms),
            ramp_ns: ms_to_ns(cli.ramp_ms),
            max_age_ns: ms_to_ns(cli.max_command_age_ms),
            duration: cli.duration_s.map(Duration::from_secs_f64),
            scenario,
            cli,
        })
    }
}

/// Reads and validates a scenario file; errors name the file and the field.
pub fn read_scenario(path: &std::path::Path) -> Result<Scenario, SiteError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        SiteError::config("--scenario", format!("cannot read {}: {e}", path.display()))
    })?;
    Scenario::from_toml_str(&text)
        .map_err(|e| SiteError::config("--scenario", format!("{}: {e}", path.display())))
}
