//! `teleop-synth balred`: square-root balanced truncation to a given order.

use super::output::outln;
use std::path::PathBuf;

use anyhow::Result;
use serde_json::json;
use teleop_synth::io::system_file::continuous_to_json;
use teleop_synth::reduce::balred::balanced_truncation;

use super::output::{bad_input, print_json, read_continuous, write_json};

/// Arguments of `balred`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Continuous-time system file.
    #[arg(long, value_name = "FILE")]
    system: PathBuf,
    /// Order of the reduced system (the unstable part, kept whole, counts towards it).
    #[arg(long, value_name = "R")]
    order: usize,
    /// Also write the reduced system to this file.
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Print {"hankel_singular_values", "error_bound", "system"} as JSON.
    #[arg(long)]
    json: bool,
}

/// Run `balred`.
pub fn run(args: &Args) -> Result<()> {
    let sys = read_continuous(&args.system)?;
    let red = balanced_truncation(&sys, args.order).map_err(bad_input)?;
    let system = continuous_to_json(&red.system);
    if let Some(path) = &args.output {
        write_json(path, &system)?;
    }
    if args.json {
        return print_json(&json!({
            "hankel_singular_values": red.hankel_singular_values,
            "error_bound": red.error_bound,
            "n_unstable": red.n_unstable,
            "system": system,
        }));
    }
    outln!(
        "order {} → {} ({} unstable states kept)",
        sys.nstates(),
        red.system.nstates(),
        red.n_unstable
    );
    outln!("Hankel singular values of the stable part:");
    for (i, h) in red.hankel_singular_values.iter().enumerate() {
        outln!(
            "  σ{:<3} {h:.6e}{}",
            i + 1,
            if i + red.n_unstable >= args.order {
                "  (discarded)"
            } else {
                ""
            }
        );
    }
    outln!(
        "error bound ‖G − G_r‖∞ ≤ 2 Σ discarded = {:.6e}",
        red.error_bound
    );
    Ok(())
}
