//! `master-site demo`: the README's first command. Designs (or loads the cached) controller
//! for the delay, starts `slave-site` — and the link emulator `linkem` between the two sites'
//! Zenoh endpoints when a delay is asked for — runs the scenario with the master loop in this
//! process, stops every child cleanly, then writes `report.json` and the plots from the two
//! recordings and prints a short summary.
//!
//! Topology (loopback): the slave listens on one port; without delay the master connects to
//! it, with delay `linkem` listens on a second port, forwards to the slave's with the delay
//! each way, and the master connects to `linkem`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use teleop_site::args::CpuLatencyBound;
use teleop_site::live::LiveArgs;
use teleop_site::{RtConfig, Shutdown, SiteError};

use crate::demo::pair::{run_pair, PairConfig};
use crate::report;
use master_site::controller::ControllerKind;
use master_site::scenarios::{pade_order_for_delay, preset_for_delay, scenario};

/// Flags of `master-site demo`.
#[derive(Args, Clone, Debug)]
pub struct DemoArgs {
    /// Scenario time to run, s.
    #[arg(long, value_name = "S", default_value_t = 6.0)]
    pub duration_s: f64,

    /// One-way delay to emulate between the sites (and design for), ms.
    #[arg(long, value_name = "D", default_value_t = 0.0)]
    pub delay_ms: f64,

    /// Jitter to emulate on top of the delay, ms: each way uniform on D ± J, order preserved
    /// (a late packet holds back its followers, as on a TCP link).
    #[arg(
        long,
        value_name = "J",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub jitter_ms: f64,

    /// Playout buffer of both sites (README, "Jittery links"): `auto` (default) is off without
    /// delay and jitter, else 2J + 5 ms (the link's jitter and the host's: a machine that
    /// pauses the sites makes the delay vary too); or a margin in ms, or `off`. With the
    /// buffer the controller is designed for the delay it makes: D − J + margin.
    #[arg(long, value_name = "MS|auto|off", default_value = "auto")]
    pub playout_ms: String,

    /// Step the master's controller once per tick even after skipped deadlines (catch-up off,
    /// as `run --no-catch-up`): for comparing what catch-up buys on a host that pauses the
    /// sites (README, "A host that steals CPU").
    #[arg(long)]
    pub no_catch_up: bool,

    /// No idle loop beside the master's (the machine's floor, `run --floor-probe`, on by
    /// default so that `report.json` states the loop's misses and jitter against the host's).
    #[arg(long)]
    pub no_floor_probe: bool,

    /// Both sites mirror the session to ROS 2 in DOMAIN (`--ros2` alone: 0), as `run --ros2`
    /// and `slave-site --ros2` (README, "ROS 2"; the session name must be a ROS name).
    #[arg(long, value_name = "DOMAIN", num_args = 0..=1, default_missing_value = "0")]
    pub ros2: Option<u32>,

    /// Serve live views while the demo runs: the master on IP:PORT (`--live` alone:
    /// 127.0.0.1:8765, Foxglove's default), the slave on the next port. In Foxglove, "Open
    /// connection" → ws://127.0.0.1:8765 (see the README, "Watching a session").
    #[arg(long, value_name = "IP:PORT", num_args = 0..=1,
          default_missing_value = "127.0.0.1:8765")]
    pub live: Option<std::net::SocketAddr>,

    /// Messages per second on the live views' plot channels.
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    pub live_rate_hz: f64,

    /// Scenario: free-then-wall (free motion, then a push into a stiff wall), free, or a
    /// scenario TOML file.
    #[arg(long, value_name = "NAME", default_value = "free-then-wall")]
    pub scenario: String,

    /// Output directory (recordings, report, plots, the controller cache).
    #[arg(long, value_name = "DIR", default_value = "demo-out")]
    pub out: PathBuf,

    /// Control law (the baselines run on the same runtime).
    #[arg(long, value_enum, default_value_t = ControllerKind::Hinf)]
    pub controller_kind: ControllerKind,

    /// Plant preset of the H∞ design (kappa1 … kappa5, soft1, paper1 … paper5); default kappa1,
    /// the design that tolerates the delay variation a pausing host makes (kappa5 is more
    /// transparent to force but tolerates ±1–3 ms: `teleop-synth analyze`). Designed with a
    /// second-order Padé approximant of the delay when there is one.
    #[arg(long, value_name = "NAME")]
    pub preset: Option<String>,

    /// Design the H∞ controller for a delay that varies ±R ms around the one it is designed
    /// for (as `run --design-variation-ms`; 0: a fixed delay).
    #[arg(long, value_name = "R", default_value_t = 0.0)]
    pub design_variation_ms: f64,

    /// Fraction of the optimal β the H∞ design gives up, 0 ≤ F < 1 (as `run
    /// --design-back-off`; default the pipeline's 0.02).
    #[arg(long, value_name = "F")]
    pub design_back_off: Option<f64>,

    /// The slave's device: `sim` (default), or `udp:IP:PORT` — slave-site listens there for a
    /// device process on the teleop device link (docs/device-link.md), e.g.
    /// `deploy/devices/example_device --site 127.0.0.1:9100 --wall-m 0.0002 --wall-stiffness
    /// 3000 --wall-damping 2`, the demo's wall — or `ros2`: a ros2_control robot over
    /// rmw_zenoh (needs --slave-device-config: deploy/ros2/robot.toml; README, "ROS 2").
    #[arg(long, value_name = "sim|udp:IP:PORT|ros2", default_value = "sim")]
    pub slave_device: teleop_site::device_udp::DeviceChoice,

    /// The slave device's TOML (axis map, units, limits; as slave-site `--device-config`), or
    /// with `--slave-device ros2` the robot's file (topics, joints, units).
    #[arg(long, value_name = "FILE")]
    pub slave_device_config: Option<PathBuf>,

    /// The master's device: `sim` (default: the scenario's device and operator), or
    /// `udp:IP:PORT` — the master listens there for a device process, e.g.
    /// `python3 deploy/devices/emulated_device.py --site 127.0.0.1:9200 --report hand
    /// --hand-force 0:0,1:2,2:-2,3:0`; the loop engages while its enable is pressed.
    #[arg(long, value_name = "sim|udp:IP:PORT", default_value = "sim")]
    pub master_device: teleop_site::device_udp::DeviceChoice,

    /// The master device's TOML (as `run --device-config`).
    #[arg(long, value_name = "FILE")]
    pub master_device_config: Option<PathBuf>,

    /// Control period, s.
    #[arg(long = "ts", value_name = "SECS", default_value_t = 0.001)]
    pub ts_s: f64,

    /// SCHED_FIFO priority of both sites' loops (0: normal scheduling; see `run --help`).
    #[arg(long, value_name = "P", default_value_t = teleop_site::realtime::DEFAULT_PRIORITY,
          value_parser = clap::value_parser!(u8).range(0..=i64::from(teleop_site::realtime::MAX_PRIORITY)))]
    pub rt_priority: u8,

    /// Both sites hold idle CPUs to this wake-up bound while they loop, µs, or `off` (see
    /// `run --help`).
    #[arg(long, value_name = "US|off", default_value = "off")]
    pub cpu_latency_us: CpuLatencyBound,

    /// No status line once a second.
    #[arg(long)]
    pub quiet: bool,

    /// The paper's story, one run after another over the same emulated link (default 30 ms
    /// each way; --delay-ms for another) on the soft1 devices (floating flotors, as the
    /// paper's): H∞ designed without delay, H∞ designed for the delay with Padé (and the
    /// back-off that holds it), the position–position PD, the ideal law, and the PD with
    /// time-domain passivity (TDPA); a table with each network's energy from the recordings,
    /// DIR/compare.json and overlay plots, each run's files in DIR/<run>/ (README, "The story").
    #[arg(long)]
    pub compare: bool,
}

/// `master-site demo`.
pub fn main(args: &DemoArgs) -> Result<()> {
    if args.compare {
        return crate::cmd::compare::main(args);
    }
    let config = pair_config(args)?;
    let shutdown = Shutdown::install()?;
    let jitter = if args.jitter_ms > 0.0 {
        format!(" ± {} ms", args.jitter_ms)
    } else {
        String::new()
    };
    let buffer = match config.playout_ms {
        Some(m) => format!(
            "; playout buffer {m} ms on both sites, so designed for {} ms",
            config.design_delay_ms
        ),
        None => String::new(),
    };
    eprintln!(
        "demo: {} s of {} with {:?}, {} ms{jitter} one-way delay{buffer}, output in {}",
        args.duration_s,
        args.scenario,
        args.controller_kind,
        args.delay_ms,
        args.out.display()
    );
    let run = run_pair(&config, &shutdown)?;
    let (Some(master_mcap), Some(slave_mcap)) = (&run.master_mcap, &run.slave_mcap) else {
        anyhow::bail!("internal: the demo records both sites");
    };
    let (rep, files) = report::write_report(master_mcap, Some(slave_mcap), &args.out)?;
    run.write_summaries(&args.out)?;
    master_site::cli::print_stdout(&report::human(&rep, &args.out, &files))?;
    match run.master.run.divergence {
        Some(d) => Err(master_site::divergence::Diverged(d).into()),
        None => Ok(()),
    }
}

/// A device TOML for a simulated device is a mistake: said naming the demo's flag.
fn check_device_configs(args: &DemoArgs) -> Result<()> {
    for (flag, config, device) in [
        (
            "--slave-device-config",
            &args.slave_device_config,
            args.slave_device,
        ),
        (
            "--master-device-config",
            &args.master_device_config,
            args.master_device,
        ),
    ] {
        if config.is_some() && device == teleop_site::device_udp::DeviceChoice::Sim {
            let why = "maps a device on the UDP link or a ROS 2 robot: give its --…-device \
                       udp:IP:PORT (or, on the slave, ros2) too";
            return Err(SiteError::config(flag, why).into());
        }
    }
    Ok(())
}

/// The checked flags as the run of both sites; errors name the flag.
/// The demo's session: `demo-<pid>`, or with --ros2 `demo_<pid>` (the name is a topic token
/// then, and ROS names allow no '-').
fn session_name(args: &DemoArgs) -> String {
    let sep = if args.ros2.is_some() { '_' } else { '-' };
    format!("demo{sep}{}", std::process::id())
}

pub(crate) fn pair_config(args: &DemoArgs) -> Result<PairConfig> {
    for (flag, v) in [
        ("--duration-s", args.duration_s),
        ("--delay-ms", args.delay_ms),
        ("--jitter-ms", args.jitter_ms),
        ("--design-variation-ms", args.design_variation_ms),
    ] {
        if !v.is_finite() || v < 0.0 || (flag == "--duration-s" && v == 0.0) {
            let bound = if flag == "--duration-s" {
                "> 0"
            } else {
                "≥ 0"
            };
            let why = format!("must be finite and {bound}, got {v}");
            return Err(SiteError::config(flag, why).into());
        }
    }
    check_device_configs(args)?;
    let playout_ms = playout(args)?;
    // The buffer releases at the least delay (D − J) plus its margin: design for that.
    let design_delay_ms = match playout_ms {
        Some(m) => (args.delay_ms - args.jitter_ms).max(0.0) + m,
        None => args.delay_ms,
    };
    let (preset, pade) = match &args.preset {
        Some(name) if teleop_synth::plant::preset_toml(name).is_some() => {
            (name.as_str(), pade_order_for_delay(design_delay_ms))
        }
        Some(name) => {
            let known = teleop_synth::plant::preset_names().join(", ");
            let why = format!("unknown preset \"{name}\" (built in: {known})");
            return Err(SiteError::config("--preset", why).into());
        }
        None => preset_for_delay(design_delay_ms),
    };
    Ok(PairConfig {
        out: args.out.clone(),
        stem: String::new(),
        session: session_name(args),
        ts_s: args.ts_s,
        duration_s: args.duration_s,
        delay_ms: args.delay_ms,
        jitter_ms: args.jitter_ms,
        playout_ms,
        design_delay_ms,
        scenario: scenario(&args.scenario)?,
        controller_kind: args.controller_kind,
        preset: (preset.to_owned(), pade),
        design_variation_ms: args.design_variation_ms,
        design_back_off: args.design_back_off,
        slave_device: teleop_site::device_args::DeviceArgs {
            device: args.slave_device,
            device_config: args.slave_device_config.clone(),
            ..teleop_site::device_args::DeviceArgs::default()
        },
        master_device: teleop_site::device_args::DeviceArgs {
            device: args.master_device,
            device_config: args.master_device_config.clone(),
            ..teleop_site::device_args::DeviceArgs::default()
        },
        record: true,
        quiet: args.quiet,
        realtime: RtConfig {
            priority: args.rt_priority,
            cpu_latency_us: args.cpu_latency_us.0,
        },
        catch_up: !args.no_catch_up,
        floor_probe: !args.no_floor_probe,
        ros2: args.ros2,
        master_live: LiveArgs {
            live: args.live,
            live_rate_hz: args.live_rate_hz,
        },
        slave_live: LiveArgs {
            live: args.live.map(|a| {
                std::net::SocketAddr::new(a.ip(), if a.port() == 0 { 0 } else { a.port() + 1 })
            }),
            live_rate_hz: args.live_rate_hz,
        },
    })
}

/// The playout margin `auto` adds for the host's own jitter, ms: a host that pauses the sites
/// and linkem irregularly for 1–4 ms at a time (tests/scripts/pauser.py, 30 % of the time)
/// made the κ₅ design for 20 ms diverge in 6 of 10 demo runs without a buffer, and κ₅ for
/// 25 ms behind 5 ms in none of 5 (BENCHMARKS.md, "A host that pauses the sites"); κ₅
/// tolerates ±3 ms of delay variation at 20 ms (`teleop-synth analyze`). It covers those
/// pauses and a period; longer ones no buffer can re-time (a paused sender sends nothing).
pub const HOST_MARGIN_MS: f64 = 5.0;

/// `--playout-ms` of the demo: `auto` is off on a direct link (no delay, no jitter), else 2J
/// plus [`HOST_MARGIN_MS`].
fn playout(args: &DemoArgs) -> Result<Option<f64>> {
    if args.playout_ms.trim().eq_ignore_ascii_case("auto") {
        let linked = args.delay_ms > 0.0 || args.jitter_ms > 0.0;
        return Ok(linked.then_some(2.0 * args.jitter_ms + HOST_MARGIN_MS));
    }
    teleop_site::playout::parse_margin_ms(&args.playout_ms)
        .map_err(|m| SiteError::config("--playout-ms", format!("{m} (or `auto`)")).into())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        demo: DemoArgs,
    }

    fn config(flags: &[&str]) -> PairConfig {
        let cli = Cli::try_parse_from(std::iter::once("demo").chain(flags.iter().copied()));
        pair_config(&cli.unwrap().demo).unwrap()
    }

    #[test]
    fn with_ros2_the_session_is_a_ros_name_and_both_sites_mirror() {
        let plain = config(&[]);
        assert_eq!(plain.ros2, None);
        let c = config(&["--ros2"]);
        assert_eq!(c.ros2, Some(0));
        let topic = format!("/teleop/{}/state", c.session);
        assert!(
            teleop_protocol::ros2::rmw_zenoh::ros_name("topic", &topic).is_ok(),
            "{topic}"
        );
        assert_eq!(config(&["--ros2", "7"]).ros2, Some(7));
    }

    #[test]
    fn auto_buffers_every_delayed_link_for_the_host_and_designs_for_the_delay_it_makes() {
        let direct = config(&[]);
        assert_eq!((direct.playout_ms, direct.design_delay_ms), (None, 0.0));
        assert_eq!(direct.preset.0, "kappa1");
        let delayed = config(&["--delay-ms", "10"]);
        assert_eq!(delayed.playout_ms, Some(HOST_MARGIN_MS));
        assert_eq!(delayed.design_delay_ms, 10.0 + HOST_MARGIN_MS);
        assert_eq!(delayed.preset, ("kappa1".to_owned(), 2));
        let jittery = config(&["--delay-ms", "10", "--jitter-ms", "3"]);
        assert_eq!(jittery.playout_ms, Some(6.0 + HOST_MARGIN_MS));
        assert_eq!(jittery.design_delay_ms, 7.0 + 6.0 + HOST_MARGIN_MS);
        let off = config(&["--delay-ms", "20", "--playout-ms", "off"]);
        assert_eq!((off.playout_ms, off.design_delay_ms), (None, 20.0));
        assert_eq!(off.preset.0, "kappa1");
        let chosen = config(&["--delay-ms", "20", "--preset", "kappa5"]);
        assert_eq!(chosen.preset, ("kappa5".to_owned(), 2));
        let e = pair_config(
            &Cli::try_parse_from(["demo", "--preset", "kappa9"])
                .unwrap()
                .demo,
        )
        .unwrap_err();
        assert!(e.to_string().contains("--preset"), "{e}");
        let e = pair_config(
            &Cli::try_parse_from(["demo", "--master-device-config", "d.toml"])
                .unwrap()
                .demo,
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("--master-device-config"), "{e}");
    }
}
