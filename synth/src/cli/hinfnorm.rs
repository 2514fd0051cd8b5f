//! `teleop-synth hinfnorm`: the H∞ norm of a stable system and the frequency of its peak.

use super::output::outln;
use std::path::PathBuf;

use anyhow::Result;
use serde_json::json;
use teleop_synth::io::system_file::SystemFile;
use teleop_synth::norms::hinf::{hinf_norm, hinf_norm_discrete, HinfNorm};

use super::output::{bad_input, print_json, read_system};

/// Arguments of `hinfnorm`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// System file (JSON a, b, c, d; "ts" for discrete time).
    #[arg(long, value_name = "FILE")]
    system: PathBuf,
    /// Relative tolerance of the Hamiltonian iteration.
    #[arg(long, default_value_t = 1e-8, value_name = "REL")]
    tol: f64,
    /// Print {"hinf_norm", "peak_frequency_rad_s"} as JSON.
    #[arg(long)]
    json: bool,
}

/// Run `hinfnorm`.
pub fn run(args: &Args) -> Result<()> {
    if !(args.tol > 0.0 && args.tol < 1.0) {
        return Err(bad_input(format!(
            "--tol must be in (0, 1), got {}",
            args.tol
        )));
    }
    let sys = read_system(&args.system)?;
    // An unstable system has no finite H∞ norm: that is a property of the input, so exit 2.
    let HinfNorm {
        norm,
        peak_frequency_rad_s,
    } = match &sys {
        SystemFile::Continuous(s) => hinf_norm(s, args.tol),
        SystemFile::Discrete(s) => hinf_norm_discrete(s, args.tol),
    }
    .map_err(bad_input)?;
    if args.json {
        print_json(&json!({"hinf_norm": norm, "peak_frequency_rad_s": peak_frequency_rad_s}))
    } else {
        outln!("H∞ norm {norm:.10} at ω = {peak_frequency_rad_s:.6} rad/s");
        Ok(())
    }
}
