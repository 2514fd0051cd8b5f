//! Command-line flags of the `linkem` binary and their merge with the TOML file.
//!
//! Precedence: the file (`--config`), then the both-direction flags (`--delay-ms`, ...), then
//! the per-direction flags (`--a-to-b-delay-ms`, `--b-to-a-...`). Scheduled outages from
//! `--outage` are added to the file's. The merged result is validated like a file, so errors
//! name the config key (`a_to_b.delay_ms`, `listen`, ...).

use std::path::PathBuf;

use clap::Parser;

use super::config::{LinkConfig, RawConfig, RawDirection, RawGilbertElliott, RawOutage};
use super::error::{LinkemError, Result};

/// User-space link emulator: a UDP or TCP proxy that delays, jitters, drops, duplicates and
/// cuts traffic, each direction on its own.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "linkem",
    version,
    allow_negative_numbers = true,
    after_help = "Directions: a_to_b = client -> target, b_to_a = target -> client. \
                  Flags without a direction set both; --a-to-b-*/--b-to-a-* override them.\n\
                  On SIGINT/SIGTERM the counters are printed as JSON on stdout (exit 0); once \
                  listening, one JSON line with the bound addresses and the start time \
                  (started_unix_ns, the origin of --outage) is printed on stderr. \
                  Bad configuration exits with status 2."
)]
pub struct Args {
    /// TOML config file; flags given as well override its values.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Where clients connect: tcp/IP:PORT or udp/IP:PORT (port 0 picks one).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Option<String>,
    /// Where traffic is forwarded: tcp/IP:PORT or udp/IP:PORT (same transport as --listen).
    #[arg(long, value_name = "ENDPOINT")]
    pub target: Option<String>,
    /// Control port, loopback only: [tcp/]IP:PORT, one command per line, JSON answers.
    #[arg(long, value_name = "ADDR")]
    pub control: Option<String>,
    /// TCP behaviour during an outage: stall (hold data, deliver after) or reset (cut).
    #[arg(long, value_name = "stall|reset")]
    pub outage_mode: Option<String>,
    /// Scheduled outage, seconds since start (repeatable), e.g. --outage 5:2.
    #[arg(long = "outage", value_name = "START_S:DURATION_S")]
    pub outages: Vec<String>,
    /// Seed of the random draws (default: from the clock).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Queue limit in bytes (UDP: per direction, tail drop; TCP: per connection and direction).
    #[arg(long, value_name = "BYTES")]
    pub queue_bytes: Option<i64>,
    /// SCHED_FIFO priority of the timing-critical threads, 0 for normal scheduling [default: 10].
    #[arg(long, value_name = "0..=99")]
    pub rt_priority: Option<i64>,
    /// How long before each release the releaser stops sleeping and spins, µs: accuracy
    /// bought with CPU (each packet spins it in full) [default: 50].
    #[arg(long, value_name = "0..=1000")]
    pub spin_us: Option<i64>,
    #[command(flatten, next_help_heading = "Both directions")]
    pub both: BothFlags,
    #[command(flatten, next_help_heading = "Client -> target only")]
    pub a_to_b: AToBFlags,
    #[command(flatten, next_help_heading = "Target -> client only")]
    pub b_to_a: BToAFlags,
}

/// One direction's flags, whichever prefix they were given with.
#[derive(Debug, Clone, Default)]
pub struct DirectionFlags {
    /// `delay_ms`.
    pub delay_ms: Option<f64>,
    /// `jitter_ms`.
    pub jitter_ms: Option<f64>,
    /// `jitter`.
    pub jitter: Option<String>,
    /// `loss`.
    pub loss: Option<f64>,
    /// `duplicate`.
    pub duplicate: Option<f64>,
    /// `reorder` (only `true` can be given).
    pub reorder: bool,
    /// `gilbert_elliott` as `P_GB,P_BG[,LOSS_GOOD,LOSS_BAD]`.
    pub gilbert_elliott: Option<String>,
}

macro_rules! direction_flags {
    ($name:ident, $prefix:literal, $what:literal) => {
        #[doc = concat!("Impairment flags for ", $what, ".")]
        #[derive(Debug, Clone, Default, clap::Args)]
        pub struct $name {
            #[arg(
                id = concat!($prefix, "delay-ms"), long = concat!($prefix, "delay-ms"), value_name = "MS",
                help = concat!("Fixed delay, ", $what, ".")
            )]
            pub delay_ms: Option<f64>,
            #[arg(
                id = concat!($prefix, "jitter-ms"), long = concat!($prefix, "jitter-ms"), value_name = "MS",
                help = concat!("Jitter scale, ", $what, ": half-width (uniform) or sigma (normal).")
            )]
            pub jitter_ms: Option<f64>,
            #[arg(
                id = concat!($prefix, "jitter"), long = concat!($prefix, "jitter"), value_name = "uniform|normal",
                help = concat!("Jitter distribution, ", $what, " (default uniform; clipped at 0).")
            )]
            pub jitter: Option<String>,
            #[arg(
                id = concat!($prefix, "loss"), long = concat!($prefix, "loss"), value_name = "P",
                help = concat!("Independent loss probability, ", $what, " (UDP).")
            )]
            pub loss: Option<f64>,
            #[arg(
                id = concat!($prefix, "gilbert-elliott"), long = concat!($prefix, "gilbert-elliott"), value_name = "P_GB,P_BG[,LG,LB]",
                help = concat!("Bursty loss, ", $what, " (UDP): Gilbert-Elliott P_GB,P_BG[,LOSS_GOOD,LOSS_BAD].")
            )]
            pub gilbert_elliott: Option<String>,
            #[arg(
                id = concat!($prefix, "duplicate"), long = concat!($prefix, "duplicate"), value_name = "P",
                help = concat!("Duplication probability, ", $what, " (UDP).")
            )]
            pub duplicate: Option<f64>,
            #[arg(
                id = concat!($prefix, "reorder"), long = concat!($prefix, "reorder"),
                help = concat!("Let packets overtake each other, ", $what, " (UDP; default: order preserved).")
            )]
            pub reorder: bool,
        }

        impl From<&$name> for DirectionFlags {
            fn from(f: &$name) -> Self {
                Self {
                    delay_ms: f.delay_ms,
                    jitter_ms: f.jitter_ms,
                    jitter: f.jitter.clone(),
                    loss: f.loss,
                    duplicate: f.duplicate,
                    reorder: f.reorder,
                    gilbert_elliott: f.gilbert_elliott.clone(),
                }
            }
        }
    };
}

direction_flags!(BothFlags, "", "both directions");
direction_flags!(AToBFlags, "a-to-b-", "client -> target");
direction_flags!(BToAFlags, "b-to-a-", "target -> client");

impl Args {
    /// The file (if any) merged with the flags, validated.
    pub fn to_config(&self) -> Result<LinkConfig> {
        self.to_raw()?.validate()
    }

    /// The file (if any) merged with the flags, not yet validated.
    pub fn to_raw(&self) -> Result<RawConfig> {
        let mut raw = match &self.config {
            Some(path) => RawConfig::from_file(path)?,
            None => RawConfig::default(),
        };
        set(&mut raw.listen, self.listen.clone());
        set(&mut raw.target, self.target.clone());
        set(&mut raw.control, self.control.clone());
        set(&mut raw.outage_mode, self.outage_mode.clone());
        set(&mut raw.seed, self.seed);
        set(&mut raw.queue_bytes, self.queue_bytes);
        set(&mut raw.rt_priority, self.rt_priority);
        set(&mut raw.spin_us, self.spin_us);
        for (i, text) in self.outages.iter().enumerate() {
            raw.outages.push(parse_outage(i, text)?);
        }
        let both = DirectionFlags::from(&self.both);
        both.apply("a_to_b", &mut raw.a_to_b)?;
        both.apply("b_to_a", &mut raw.b_to_a)?;
        DirectionFlags::from(&self.a_to_b).apply("a_to_b", &mut raw.a_to_b)?;
        DirectionFlags::from(&self.b_to_a).apply("b_to_a", &mut raw.b_to_a)?;
        Ok(raw)
    }
}

fn set<T>(slot: &mut Option<T>, value: Option<T>) {
    if value.is_some() {
        *slot = value;
    }
}

fn parse_outage(index: usize, text: &str) -> Result<RawOutage> {
    let bad = || {
        LinkemError::config(
            "outages",
            format!(
                "--outage #{}: `{text}` is not START_S:DURATION_S",
                index + 1
            ),
        )
    };
    let (start, duration) = text.split_once(':').ok_or_else(bad)?;
    Ok(RawOutage {
        start_s: start.trim().parse().map_err(|_| bad())?,
        duration_s: duration.trim().parse().map_err(|_| bad())?,
    })
}

impl DirectionFlags {
    /// Writes the given flags over `raw` (the table of direction `dir`).
    pub fn apply(&self, dir: &str, raw: &mut RawDirection) -> Result<()> {
        set(&mut raw.delay_ms, self.delay_ms);
        set(&mut raw.jitter_ms, self.jitter_ms);
        set(&mut raw.jitter, self.jitter.clone());
        set(&mut raw.loss, self.loss);
        set(&mut raw.duplicate, self.duplicate);
        if self.reorder {
            raw.reorder = Some(true);
        }
        if let Some(text) = &self.gilbert_elliott {
            raw.gilbert_elliott = Some(parse_gilbert_elliott(dir, text)?);
        }
        Ok(())
    }
}

fn parse_gilbert_elliott(dir: &str, text: &str) -> Result<RawGilbertElliott> {
    let field = format!("{dir}.gilbert_elliott");
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| LinkemError::config(&field, format!("`{text}`: not a list of numbers")))?;
    match *values.as_slice() {
        [p_good_to_bad, p_bad_to_good] => Ok(RawGilbertElliott {
            p_good_to_bad,
            p_bad_to_good,
            loss_good: None,
            loss_bad: None,
        }),
        [p_good_to_bad, p_bad_to_good, loss_good, loss_bad] => Ok(RawGilbertElliott {
            p_good_to_bad,
            p_bad_to_good,
            loss_good: Some(loss_good),
            loss_bad: Some(loss_bad),
        }),
        _ => Err(LinkemError::config(
            field,
            format!("`{text}`: expected P_GB,P_BG or P_GB,P_BG,LOSS_GOOD,LOSS_BAD"),
        )),
    }
}
