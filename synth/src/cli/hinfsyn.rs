//! `teleop-synth hinfsyn`: γ-optimal H∞ synthesis on a plant file.

use super::output::outln;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use serde_json::json;
use teleop_synth::hinf::{hinfsyn, HinfOptions};
use teleop_synth::io::system_file::continuous_to_json;

use super::output::{bad_input, print_json, read_continuous};

/// Arguments of `hinfsyn`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Plant file: inputs [w; u], outputs [z; y] (u = K y, the last inputs and outputs).
    #[arg(long, value_name = "FILE")]
    plant: PathBuf,
    /// Number of measurements y (the last outputs).
    #[arg(long, value_name = "N")]
    nmeas: usize,
    /// Number of controls u (the last inputs).
    #[arg(long, value_name = "M")]
    ncon: usize,
    /// Relative tolerance of the γ iteration.
    #[arg(long, default_value_t = 1e-6, value_name = "REL")]
    tol: f64,
    /// Print {"gamma", "controller", "solve_seconds"} as JSON.
    #[arg(long)]
    json: bool,
}

/// Run `hinfsyn`.
pub fn run(args: &Args) -> Result<()> {
    if !(args.tol > 0.0 && args.tol < 1.0) {
        return Err(bad_input(format!(
            "--tol must be in (0, 1), got {}",
            args.tol
        )));
    }
    let plant = read_continuous(&args.plant)?;
    let opts = HinfOptions {
        rel_tol: args.tol,
        ..Default::default()
    };
    let t = Instant::now();
    let sol = hinfsyn(&plant, args.nmeas, args.ncon, &opts).map_err(bad_input)?;
    let solve_seconds = t.elapsed().as_secs_f64();
    if args.json {
        return print_json(&json!({
            "gamma": sol.gamma,
            "closed_loop_hinf": sol.closed_loop_hinf,
            "controller": continuous_to_json(&sol.controller),
            "solve_seconds": solve_seconds,
            "iterations": sol.diagnostics.iterations,
        }));
    }
    outln!(
        "γ = {:.9} (‖lft(P, K)‖∞ = {:.9}, recomputed)",
        sol.gamma,
        sol.closed_loop_hinf
    );
    outln!(
        "controller order {}, {} γ tests, {:.2} ms",
        sol.controller.nstates(),
        sol.diagnostics.iterations,
        solve_seconds * 1e3
    );
    Ok(())
}
