//! `teleop-synth c2d`: continuous to discrete time.

use super::output::outln;
use std::path::PathBuf;

use anyhow::Result;
use serde_json::json;
use teleop_synth::discretize::{tustin::tustin, zoh::zoh};
use teleop_synth::io::system_file::discrete_to_json;

use super::output::{bad_input, print_json, read_continuous, write_json};

/// Discretization method.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum Method {
    /// Bilinear transform s = 2/Ts (z − 1)/(z + 1), optionally prewarped.
    Tustin,
    /// Zero-order hold on the inputs.
    Zoh,
}

/// Arguments of `c2d`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Continuous-time system file.
    #[arg(long, value_name = "FILE")]
    system: PathBuf,
    /// Sample time in seconds.
    #[arg(long, value_name = "SECS")]
    ts: f64,
    /// Prewarp frequency in rad/s (Tustin only): the responses then agree exactly there.
    #[arg(long, value_name = "RAD_PER_S")]
    prewarp: Option<f64>,
    /// Method.
    #[arg(long, value_enum, default_value_t = Method::Tustin)]
    method: Method,
    /// Also write the discrete system to this file.
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Print {"system": {a, b, c, d, ts}} as JSON.
    #[arg(long)]
    json: bool,
}

/// Run `c2d`.
pub fn run(args: &Args) -> Result<()> {
    let sys = read_continuous(&args.system)?;
    let dsys = match args.method {
        Method::Tustin => tustin(&sys, args.ts, args.prewarp),
        Method::Zoh if args.prewarp.is_some() => {
            return Err(bad_input("--prewarp applies to --method tustin only"))
        }
        Method::Zoh => zoh(&sys, args.ts),
    }
    .map_err(bad_input)?;
    let system = discrete_to_json(&dsys);
    if let Some(path) = &args.output {
        write_json(path, &system)?;
    }
    if args.json {
        print_json(&json!({ "system": system }))
    } else {
        outln!("{}", serde_json::to_string_pretty(&system)?);
        Ok(())
    }
}
