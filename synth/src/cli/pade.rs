//! `teleop-synth pade`: the Padé approximant of a delay.

use super::output::outln;
use anyhow::Result;
use serde_json::json;
use teleop_synth::delay::pade::pade;

use super::output::{bad_input, print_json};

/// Arguments of `pade`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Delay T in seconds.
    #[arg(long = "delay-s", value_name = "T")]
    delay_s: f64,
    /// Order of numerator and denominator.
    #[arg(long, value_name = "N")]
    order: usize,
    /// Print {"num": [..], "den": [..]} (descending powers of s, den monic) as JSON.
    #[arg(long)]
    json: bool,
}

/// Run `pade`.
pub fn run(args: &Args) -> Result<()> {
    let tf = pade(args.delay_s, args.order).map_err(bad_input)?;
    if args.json {
        return print_json(&json!({"num": tf.num(), "den": tf.den()}));
    }
    outln!(
        "e^(-s·{} s) ≈ num(s)/den(s), descending powers of s:",
        args.delay_s
    );
    outln!("num = {:?}", tf.num());
    outln!("den = {:?}", tf.den());
    Ok(())
}
