//! `teleop-synth analyze`: closed-loop Bode data and stability sweeps over environment
//! stiffness and delay, for the continuous loop and the discrete loop at Ts; and, simulated,
//! the delay variation (order-preserving jitter) the discrete loop tolerates at its design
//! delay (`teleop_synth::sim::jitter`).

use super::output::outln;
use std::path::{Path, PathBuf};

use anyhow::Result;
use teleop_protocol::controller_file::ControllerFile;
use teleop_synth::analysis::progress::Progress;
use teleop_synth::analysis::report::{write_analysis, AnalysisInput, AnalysisOptions};
use teleop_synth::analysis::teleop_loop::{Delays, TeleopSystem};
use teleop_synth::control::StateSpaceController;
use teleop_synth::design::controllers;
use teleop_synth::plant::PlantConfig;
use teleop_synth::sim::{jitter, Scenario, SignalLayout, SimSetup};

use super::output::{bad_input, print_json};

/// Arguments of `analyze`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Controller file (from `teleop-synth design -o`).
    #[arg(long, value_name = "FILE")]
    controller: PathBuf,
    /// Plant description giving the devices; by default the design's own (its preset, or the
    /// config path recorded in the file's provenance).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Directory for the Bode data, sweep results and plots.
    #[arg(long, default_value = "analysis-out", value_name = "DIR")]
    out: PathBuf,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

fn read_config(path: &Path) -> Result<PlantConfig> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad_input(format!("cannot read {}: {e}", path.display())))?;
    PlantConfig::from_toml_str(&text).map_err(|e| bad_input(format!("{}: {e}", path.display())))
}

/// The devices the controller was designed for.
fn design_config(file: &ControllerFile, explicit: Option<&Path>) -> Result<PlantConfig> {
    if let Some(p) = explicit {
        return read_config(p);
    }
    let source = &file.provenance.source;
    if let Some(name) = source.strip_prefix("preset:") {
        return PlantConfig::preset(name).map_err(bad_input);
    }
    if let Some(path) = source.strip_prefix("config:") {
        return read_config(Path::new(path))
            .map_err(|e| bad_input(format!("the design's config ({e}); pass --config")));
    }
    Err(bad_input(format!(
        "provenance.source \"{source}\" names no preset or config; pass --config"
    )))
}

/// Run `analyze`.
pub fn run(args: &Args) -> Result<()> {
    let file = ControllerFile::load(&args.controller)
        .map_err(|e| bad_input(format!("{}: {e}", args.controller.display())))?;
    let (cont, disc) = controllers(&file).map_err(bad_input)?;
    let cfg = design_config(&file, args.config.as_deref())?;
    let input = AnalysisInput {
        name: file.provenance.source.clone(),
        system: TeleopSystem::from_config(&cfg).map_err(bad_input)?,
        controller: &cont,
        discrete: Some(&disc),
        ts_s: file.ts_s,
        y_names: &file.inputs,
        u_names: &file.outputs,
        design_delays: Delays::symmetric(file.design_delay_s),
    };
    let quiet = args.quiet || args.json;
    let opts = AnalysisOptions {
        progress: Progress { quiet },
        ..Default::default()
    };
    let summary = write_analysis(&args.out, &input, &opts)?;
    let variation = delay_variation(&file, &disc, &args.out)?;
    if args.json {
        let mut v = serde_json::to_value(&summary)?;
        v["delay_variation"] = serde_json::to_value(&variation)?;
        return print_json(&v);
    }
    outln!("{}", summary.to_string().trim_end());
    outln!(
        "delay variation (simulated, free-then-wall, order-preserving jitter around the design \
         delay of {:.0} ms each way): tolerates ±{} ms (tracking within {}× the fixed delay's \
         {:.3} mm, no saturation, {} seeds per amplitude); {}",
        file.design_delay_s * 1e3,
        variation.tolerated_jitter_ms,
        jitter::TRACKING_RATIO_LIMIT,
        variation.fixed_tracking_rms_m * 1e3,
        jitter::SEEDS,
        first_failure(&variation)
    );
    outln!("wrote {}", args.out.display());
    Ok(())
}

/// The jitter the discrete controller tolerates at its design delay (`sim::jitter`), also
/// written to `out/delay_variation.json`.
fn delay_variation(
    file: &ControllerFile,
    disc: &teleop_synth::DSs,
    out: &Path,
) -> Result<jitter::JitterTolerance> {
    let layout = SignalLayout::from_names(&file.inputs, &file.outputs).map_err(bad_input)?;
    let setup = SimSetup::with_delay(file.ts_s, file.design_delay_s, layout).map_err(bad_input)?;
    let mut k = StateSpaceController::new("H∞", disc.clone());
    let t = jitter::jitter_tolerance(&setup, &Scenario::free_then_wall(), &mut k, file.n_p)
        .map_err(bad_input)?;
    let path = out.join("delay_variation.json");
    std::fs::write(&path, serde_json::to_string_pretty(&t)? + "\n")
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    Ok(t)
}

fn first_failure(t: &jitter::JitterTolerance) -> String {
    match t.points.last() {
        Some(p) if p.jitter_ms > t.tolerated_jitter_ms => format!(
            "at ±{} ms: tracking {:.2}×, {} of {} seeds diverged or saturated",
            p.jitter_ms,
            p.worst_tracking_ratio,
            p.diverged_seeds,
            jitter::SEEDS
        ),
        _ => "no amplitude of the grid failed".into(),
    }
}
