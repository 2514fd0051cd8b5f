//! `teleop-synth passivity`: issue 13 §3, the paper's passivity extension (Yan & Salcudean 1996,
//! Section II's last paragraphs) — the γ-optimal designs of κ₁'s plant with the wave output at
//! three scalings, κ₁ itself and the PD coupling, each checked independently (positive-real test
//! of the admittance, ‖S_b‖∞ by the norm and on a dense grid, at five impedances b), with the
//! largest stable one-way delay (exact) against κ₁'s on three device sets
//! ([`teleop_synth::analysis::passivity_study`]). Writes `passivity.md`, `passivity.json` and
//! `scattering.{png,svg}` (σ̄(S_b(jω)) of every design at the study's b).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use serde_json::json;
use teleop_synth::analysis::passivity_study::{
    delay_comparison, ideal_table, markdown, scattering_curve, study_rows, DelayComparison,
    StudyRow, STUDY_IMPEDANCE_N_S_PER_M,
};
use teleop_synth::norms::freqresp::logspace;
use teleop_synth::plant::PlantConfig;
use teleop_synth::plot::{line_plot, LinePlot, Series};

use super::output::{bad_input, outln};

/// Flags of `teleop-synth passivity`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// The ideal teleoperator's scalings: the study's, and `n_p = n_f = 10` (n_f/n_p = 1, yet
/// n_p n_f = 100: not passive).
const IDEAL_PAIRS: [(f64, f64); 4] = [(1.0, 1.0), (10.0, 0.1), (10.0, 10.0), (10.0, 40.0)];

/// Run `passivity`.
pub fn run(args: &Args) -> Result<()> {
    let t0 = Instant::now();
    std::fs::create_dir_all(&args.out)
        .map_err(|e| bad_input(format!("cannot create {}: {e}", args.out.display())))?;
    eprintln!("passivity: κ₁, wave designs, PD couplings (κ devices)");
    let rows = study_rows().context("the study's designs")?;
    let ideal = ideal_table(&IDEAL_PAIRS)?;
    eprintln!("passivity: reading (b), wave designs at four b on three device sets");
    let delays = delays()?;
    let table = markdown(&rows, &ideal, &delays);
    write(&args.out.join("passivity.md"), &table)?;
    let j = json!({
        "impedance_n_s_per_m": STUDY_IMPEDANCE_N_S_PER_M,
        "rows": rows,
        "ideal": ideal,
        "delay_comparison": delays,
        "seconds": t0.elapsed().as_secs_f64(),
    });
    write(
        &args.out.join("passivity.json"),
        &serde_json::to_string_pretty(&j)?,
    )?;
    plot(&args.out.join("scattering"), &rows)?;
    outln!("{}", table.trim_end());
    outln!(
        "passivity.md, passivity.json and scattering.png/.svg in {} ({:.1} s)",
        args.out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Reading (b) on the κ devices, soft1's and the identified ones.
fn delays() -> Result<Vec<DelayComparison>> {
    let mut out = vec![delay_comparison("stiff κ (assumed)", None)?];
    for (name, preset) in [
        ("soft1 (assumed)", "soft1"),
        ("identified (paper1)", "paper1"),
    ] {
        let p = PlantConfig::preset(preset)?;
        out.push(delay_comparison(name, Some((p.master, p.slave)))?);
    }
    Ok(out)
}

fn plot(stem: &Path, rows: &[StudyRow]) -> Result<()> {
    let w = logspace(-2.0, 4.0, 400);
    let series = rows
        .iter()
        .map(|r| {
            let s = scattering_curve(r, STUDY_IMPEDANCE_N_S_PER_M, &w)?;
            Ok(Series {
                name: r.name.clone(),
                points: w.iter().copied().zip(s).collect(),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let title = format!("σ̄(S_b(jω)), b = {STUDY_IMPEDANCE_N_S_PER_M} N·s/m: passive iff ≤ 1");
    line_plot(
        stem,
        &LinePlot {
            title: &title,
            x_label: "ω (rad/s)",
            y_label: "σ̄(S_b)",
            log_x: true,
            series: &series,
        },
    )?;
    Ok(())
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}
