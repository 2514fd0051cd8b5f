//! `teleop-synth simulate`: run a controller file through the deterministic simulator and
//! write the traces (CSV), plots and a summary.

use super::output::outln;
use std::path::PathBuf;

use anyhow::{Context, Result};
use serde_json::json;
use teleop_protocol::controller_file::ControllerFile;
use teleop_synth::control::StateSpaceController;
use teleop_synth::design::controllers;
use teleop_synth::plot::{line_plot, LinePlot, Series};
use teleop_synth::sim::{simulate, Scenario, SignalLayout, SimSetup, Trace};

use super::output::{bad_input, print_json};

/// Arguments of `simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Controller file (from `teleop-synth design -o`).
    #[arg(long, value_name = "FILE")]
    controller: PathBuf,
    /// Scenario TOML (see `teleop_synth::sim::scenario`), or `free-then-wall` for the built-in one.
    #[arg(long, value_name = "FILE|NAME", default_value = "free-then-wall")]
    scenario: String,
    /// Exact one-way delay in each direction, ms (a whole number of samples at the file's Ts).
    #[arg(long = "delay-ms", default_value_t = 0.0, value_name = "T")]
    delay_ms: f64,
    /// Directory for trace.csv, plots and summary.json.
    #[arg(long, default_value = "sim-out", value_name = "DIR")]
    out: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

fn load_scenario(arg: &str) -> Result<Scenario> {
    if arg == "free-then-wall" {
        return Ok(Scenario::free_then_wall());
    }
    let text = std::fs::read_to_string(arg)
        .map_err(|e| bad_input(format!("cannot read scenario {arg}: {e}")))?;
    Scenario::from_toml_str(&text).map_err(|e| bad_input(format!("{arg}: {e}")))
}

fn plots(out: &std::path::Path, tr: &Trace, n_p: f64, n_f: f64) -> Result<()> {
    let series = |name: &str, ys: &[f64], k: f64| Series {
        name: name.into(),
        points: tr.t_s.iter().zip(ys).map(|(t, y)| (*t, k * y)).collect(),
    };
    let pos = [
        series("x_m", &tr.x_m_m, 1e3),
        series("n_p·x_s", &tr.x_s_m, n_p * 1e3),
    ];
    line_plot(
        &out.join("positions"),
        &LinePlot {
            title: "Master against scaled slave position",
            x_label: "t (s)",
            y_label: "position (mm)",
            log_x: false,
            series: &pos,
        },
    )?;
    let force = [
        series("f_ma", &tr.f_ma_n, 1.0),
        series("n_f·f_e", &tr.f_e_n, n_f),
    ];
    line_plot(
        &out.join("forces"),
        &LinePlot {
            title: "Master actuator against scaled environment force",
            x_label: "t (s)",
            y_label: "force (N)",
            log_x: false,
            series: &force,
        },
    )?;
    Ok(())
}

/// Run `simulate`.
pub fn run(args: &Args) -> Result<()> {
    let file = ControllerFile::load(&args.controller)
        .map_err(|e| bad_input(format!("{}: {e}", args.controller.display())))?;
    let (_, discrete) = controllers(&file).map_err(bad_input)?;
    let scenario = load_scenario(&args.scenario)?;
    let layout = SignalLayout::from_names(&file.inputs, &file.outputs).map_err(bad_input)?;
    let setup = SimSetup::with_delay(file.ts_s, args.delay_ms * 1e-3, layout).map_err(bad_input)?;
    let mut k = StateSpaceController::new("H∞", discrete);
    let trace = simulate(&setup, &scenario, &mut k)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let csv = args.out.join("trace.csv");
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(&csv).with_context(|| format!("cannot write {}", csv.display()))?,
    );
    trace.write_csv(&mut w)?;
    plots(&args.out, &trace, file.n_p, file.n_f)?;
    // Contact: samples above a tenth of the peak environment force (the κ designs give
    // forces of tens of mN, so no absolute threshold fits every design).
    let peak_contact_n = trace.f_e_n.iter().fold(0.0f64, |m, f| m.max(f.abs()));
    // The design asks f_ma = n_f f_e (DESIGN.md signs), so the achieved scale is the slope of
    // f_ma against f_e over the contact samples.
    let summary = json!({
        "steps": trace.len(),
        "delay_samples": setup.delay_cmd_samples,
        "diverged_at_s": trace.diverged_at_s,
        "position_tracking_rms_m": trace.position_tracking_rms_m(file.n_p),
        "force_scale_achieved": trace.force_scale_achieved(0.1 * peak_contact_n),
    });
    std::fs::write(
        args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    if args.json {
        return print_json(&summary);
    }
    outln!(
        "{} steps at Ts = {} s, delay {} samples each way",
        trace.len(),
        file.ts_s,
        setup.delay_cmd_samples
    );
    match trace.diverged_at_s {
        Some(t) => outln!("DIVERGED at t = {t:.3} s"),
        None => outln!("stable over the run"),
    }
    outln!(
        "position tracking rms (x_m − n_p x_s): {:.3e} m",
        trace.position_tracking_rms_m(file.n_p)
    );
    outln!(
        "force scale achieved in contact: {}",
        summary["force_scale_achieved"]
    );
    outln!(
        "wrote {}/{{trace.csv, positions.png/svg, forces.png/svg, summary.json}}",
        args.out.display()
    );
    Ok(())
}
