//! `teleop-synth paper`: the paper's design example (Yan & Salcudean 1996, Section III)
//! regenerated for device sets — the stiff κ devices, soft1's floating ones and the devices
//! identified from the paper's results (`paper1` … `paper5`, `synth/examples/fit_paper.rs`).
//! Writes `claims.json` and `claims.md` (the claims table, paper first: β of κ₁…κ₅, κ₁'s and
//! κ₅'s stability against a spring E, κ₁'s force scaling, κ₃ unheld at 5 ms; the README's
//! "Results beside the paper" is this file) and, per set, the closed-loop tracking Bode
//! magnitudes the paper plots — Fig. 8 (κ₁), 10 (κ₂), 11 (κ₃) and 13 (κ₄): force tracking f_ma
//! against n_f·f_e and position tracking x_m against n_p·x_s, both per unit hand force, with the
//! slave on a 10 N/m spring (f_e needs one).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde_json::json;
use teleop_synth::analysis::paper_claims::{claims_of, designs, markdown_table, Claims};
use teleop_synth::analysis::{closed_loop_bode, Delays, TeleopSystem};
use teleop_synth::design::Design;
use teleop_synth::norms::freqresp::logspace;
use teleop_synth::plant::{Device, PlantConfig};
use teleop_synth::plot::{line_plot, LinePlot, Series};
use teleop_synth::sim::SignalLayout;

use super::output::{bad_input, outln};

/// The device sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Devices {
    /// The stiff devices of kappa1 … kappa5 (assumed).
    Kappa,
    /// The floating devices of soft1 (assumed).
    Soft1,
    /// The devices identified from the paper's results (paper1 … paper5).
    Paper,
    /// All three.
    All,
}

/// Flags of `teleop-synth paper`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Which device sets.
    #[arg(long, value_enum, default_value_t = Devices::All)]
    pub devices: Devices,
}

/// The figures: (paper figure, κ preset).
const FIGURES: [(&str, usize); 4] = [("fig8", 1), ("fig10", 2), ("fig11", 3), ("fig13", 4)];

/// A device set: its key (the figures' directory), its name in the table, its devices (None:
/// the presets' own).
type DeviceSet = (&'static str, &'static str, Option<(Device, Device)>);

fn sets(which: Devices) -> Result<Vec<DeviceSet>> {
    let of = |preset: &str| -> Result<Option<(Device, Device)>> {
        let p = PlantConfig::preset(preset)?;
        Ok(Some((p.master, p.slave)))
    };
    let all = [
        ("kappa", "stiff κ (assumed)", None),
        ("soft1", "soft1 (assumed)", of("soft1")?),
        ("paper", "identified (`paper1`…`paper5`)", of("paper1")?),
    ];
    Ok(all
        .into_iter()
        .filter(|(key, _, _)| match which {
            Devices::All => true,
            Devices::Kappa => *key == "kappa",
            Devices::Soft1 => *key == "soft1",
            Devices::Paper => *key == "paper",
        })
        .collect())
}

/// Run `paper`.
pub fn run(args: &Args) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .map_err(|e| bad_input(format!("cannot create {}: {e}", args.out.display())))?;
    let mut rows: Vec<(&str, &str, Claims)> = Vec::new();
    for (key, name, devs) in sets(args.devices)? {
        eprintln!("paper: {name}: designs, stability, force scaling, unheld loop, figures");
        let designs = designs(devs).with_context(|| format!("the designs of {name}"))?;
        let c = claims_of(&designs).with_context(|| format!("the claims of {name}"))?;
        figures(&args.out.join(key), name, &designs)?;
        rows.push((key, name, c));
    }
    let table = markdown_table(&rows.iter().map(|(_, n, c)| (*n, c)).collect::<Vec<_>>());
    write(&args.out.join("claims.md"), &table)?;
    let j = json!({
        "paper": {"beta": [0.320, 0.082, 2.4, 0.25, 0.402], "e1_n_per_m": 50.0,
                  "e5_at_least_n_per_m": 3000.0, "scaling_at_least": 20.0,
                  "kappa3_unheld": "oscillates"},
        "sets": rows.iter().map(|(key, name, c)| json!({
            "key": key, "name": name, "beta": c.beta, "e1_n_per_m": c.e1, "e5_n_per_m": c.e5,
            "force_scaling": c.scaling1, "kappa3_unheld_stable": c.kappa3_unheld_stable,
            "objective": c.objective()})).collect::<Vec<_>>(),
    });
    write(
        &args.out.join("claims.json"),
        &serde_json::to_string_pretty(&j)?,
    )?;
    outln!("{}", table.trim_end());
    outln!(
        "claims.md, claims.json and the figures in {}",
        args.out.display()
    );
    Ok(())
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// The tracking Bode magnitudes of κ₁…κ₄ (of the set's `designs`), as Figs. 8, 10, 11 and 13.
fn figures(dir: &Path, name: &str, designs: &[Design; 5]) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let w = logspace(-1.0, 4.0, 200);
    for (fig, kappa) in FIGURES {
        let d = &designs[kappa - 1];
        let sys = TeleopSystem::from_config(&d.config)?.with_environment_spring(10.0)?;
        let layout = SignalLayout::from_names(&d.plant.y_names, &d.plant.u_names)?;
        let bode = closed_loop_bode(&sys, &d.controller, &layout, &Delays::none(), &w)?;
        for (what, outputs) in [
            ("force", ["f_ma", "n_f*f_e"]),
            ("position", ["x_m", "n_p*x_s"]),
        ] {
            let series: Vec<Series> = outputs
                .iter()
                .filter_map(|o| bode.curve(o, "f_ha"))
                .map(|c| Series {
                    name: format!("{} / f_ha", c.output),
                    points: w
                        .iter()
                        .copied()
                        .zip(c.magnitude_db.iter().copied())
                        .collect(),
                })
                .collect();
            let title = format!(
                "{fig}: κ{kappa} {what} tracking, {} devices (E = 10 N/m)",
                name.replace('`', "")
            );
            line_plot(
                &dir.join(format!("{fig}_{what}")),
                &LinePlot {
                    title: &title,
                    x_label: "ω (rad/s)",
                    y_label: "magnitude (dB)",
                    log_x: true,
                    series: &series,
                },
            )?;
        }
    }
    Ok(())
}
