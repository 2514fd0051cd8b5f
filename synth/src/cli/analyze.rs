//! `teleop-synth analyze`: closed-loop Bode data and stability sweeps over environment
//! stiffness and delay, for the continuous loop and the discrete loop at Ts.

use super::output::outln;
use std::path::{Path, PathBuf};

use anyhow::Result;
use teleop_protocol::controller_file::ControllerFile;
use teleop_synth::analysis::progress::Progress;
use teleop_synth::analysis::report::{write_analysis, AnalysisInput, AnalysisOptions};
use teleop_synth::analysis::teleop_loop::{Delays, TeleopSystem};
use teleop_synth::design::controllers;
use teleop_synth::plant::PlantConfig;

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
    if args.json {
        return print_json(&serde_json::to_value(&summary)?);
    }
    outln!("{}", summary.to_string().trim_end());
    outln!("wrote {}", args.out.display());
    Ok(())
}
