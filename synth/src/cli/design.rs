//! `teleop-synth design`: plant → β iteration → controller → optional reduction → Tustin →
//! controller file.

use super::output::outln;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use serde_json::json;
use teleop_synth::design::{controller_file, design, Design, DesignOptions};
use teleop_synth::hinf::BetaOptions;
use teleop_synth::io::system_file::continuous_to_json;
use teleop_synth::plant::PlantConfig;

use super::output::{bad_input, print_json};

/// Arguments of `design`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["preset", "config"])))]
pub struct Args {
    /// A preset: kappa1 … kappa5 (the paper's design example, device parameters assumed) or
    /// soft1 (κ₁ on floating devices).
    #[arg(long, value_name = "NAME")]
    preset: Option<String>,
    /// A plant description in TOML (see synth/presets/kappa1.toml for the format).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Control period for the discrete controller, in seconds.
    #[arg(long, default_value_t = 0.001, value_name = "SECS")]
    ts: f64,
    /// One-way network delay to design for, each direction, in ms (overrides the config).
    #[arg(long = "delay-ms", value_name = "T", requires = "pade_order")]
    delay_ms: Option<f64>,
    /// Order of the Padé approximant of the delay.
    #[arg(long = "pade-order", value_name = "N")]
    pade_order: Option<usize>,
    /// Design for a delay that moves within ±R ms of its nominal value (each direction, any
    /// rate, jumps included): the variation becomes an uncertainty of the plant with the
    /// weight of README "A design margin for delay variation", and the delivered controller
    /// keeps the loop stable for every delay sequence of the range (small-gain test, printed).
    /// Costs β. Overrides `[delay] variation` of the config.
    #[arg(
        long = "delay-variation-ms",
        value_name = "R",
        allow_negative_numbers = true
    )]
    delay_variation_ms: Option<f64>,
    /// Fraction of β_opt given up for the delivered controller, in [0, 1): the controller is
    /// designed at β = (1 − back-off)·β_opt. The default 0.02 gives a well-conditioned
    /// controller; a delay-aware design for soft devices needs more (see README, "Soft devices").
    #[arg(long = "back-off", default_value_t = 0.02, value_name = "F", value_parser = parse_back_off,
          allow_negative_numbers = true)]
    back_off: f64,
    /// Reduce the controller to this order (balanced truncation), then re-verify it.
    #[arg(long = "reduce-order", value_name = "R")]
    reduce_order: Option<usize>,
    /// Number of axes the controller file declares (one copy of the controller per axis).
    #[arg(long, default_value_t = 1, value_name = "N")]
    axes: u32,
    /// Write the controller file here (TOML).
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Print {"beta", "gamma", "controller": {a, b, c, d}, …} as JSON.
    #[arg(long)]
    json: bool,
}

/// `--back-off`: a finite fraction in [0, 1).
fn parse_back_off(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(f) if (0.0..1.0).contains(&f) => Ok(f),
        _ => Err(format!(
            "{s:?}: the back-off is the fraction of β_opt given up, a number in [0, 1)"
        )),
    }
}

fn load_config(args: &Args) -> Result<(PlantConfig, String)> {
    if let Some(name) = &args.preset {
        let cfg = PlantConfig::preset(name).map_err(bad_input)?;
        return Ok((cfg, format!("preset:{name}")));
    }
    let path = args
        .config
        .as_ref()
        .ok_or_else(|| bad_input("give --preset or --config"))?;
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad_input(format!("cannot read {}: {e}", path.display())))?;
    let cfg = PlantConfig::from_toml_str(&text)
        .map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
    Ok((cfg, format!("config:{}", path.display())))
}

/// Run `design`.
pub fn run(args: &Args) -> Result<()> {
    let started = Instant::now();
    let (config, source) = load_config(args)?;
    let delay_override = match (args.delay_ms, args.pade_order) {
        (Some(ms), Some(n)) => Some((ms * 1e-3, n)),
        (None, Some(_)) => return Err(bad_input("--pade-order needs --delay-ms")),
        _ => None,
    };
    let delay_variation = match args.delay_variation_ms {
        Some(ms) if !(ms.is_finite() && ms > 0.0) => {
            return Err(bad_input(format!(
                "--delay-variation-ms must be a finite range > 0 ms, got {ms}"
            )))
        }
        Some(ms) => Some(teleop_synth::plant::DelayVariation::new(ms * 1e-3, args.ts)),
        None => None,
    };
    let opts = DesignOptions {
        ts_s: args.ts,
        delay_override,
        delay_variation,
        reduce_order: args.reduce_order,
        beta: BetaOptions {
            back_off: args.back_off,
            ..Default::default()
        },
    };
    if !args.json {
        eprintln!("designing {source} …");
    }
    let d =
        design(&config, &opts)
            .map_err(bad_input)
            .with_context(|| match &opts.delay_variation {
                Some(v) => format!(
                "design failed for a delay variation of ±{} ms (a smaller range may be feasible: \
                 README, \"A design margin for delay variation\")",
                v.range_s * 1e3
            ),
                None => "design failed".into(),
            })?;
    let file = controller_file(&d, &source, args.axes).map_err(bad_input)?;
    if let Some(path) = &args.output {
        file.save(path)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    }
    let total_s = started.elapsed().as_secs_f64();
    if args.json {
        return print_json(&json!({
            // β_opt is the paper's κ; the controller is delivered slightly inside it (back-off).
            "beta": d.beta.beta,
            "beta_delivered": d.beta.backed_off_beta,
            "gamma": d.gamma,
            "variation_gain": d.variation_gain,
            "plant_order": d.plant.plant.nstates(),
            "controller_order": d.controller.nstates(),
            "controller": continuous_to_json(&d.controller),
            "discrete": teleop_synth::io::system_file::discrete_to_json(&d.discrete),
            "hankel_singular_values": d.hankel_singular_values,
            "content_hash": file.content_hash,
            "seconds": {"plant": d.seconds.plant_s, "beta": d.seconds.beta_s, "finish": d.seconds.finish_s, "total": total_s},
        }));
    }
    print_summary(&d, args, &file.content_hash, &opts);
    outln!("took {:.1} ms", total_s * 1e3);
    Ok(())
}

/// The human-readable account of a design.
fn print_summary(d: &Design, args: &Args, content_hash: &str, opts: &DesignOptions) {
    outln!(
        "plant {} ({} states; delay {} s each way, Padé order {})",
        d.plant.name,
        d.plant.plant.nstates(),
        d.plant.delay_master_to_slave.delay_s,
        d.plant.delay_master_to_slave.pade_order
    );
    outln!(
        "β_opt = {:.6}; delivered at β = {:.6} ({}% back-off) with γ = {:.6}",
        d.beta.beta,
        d.beta.backed_off_beta,
        (opts.beta.back_off * 100.0),
        d.gamma
    );
    if let (Some(g), Some(v)) = (d.variation_gain, d.config.delay.variation) {
        outln!(
            "delay variation ±{} ms ({} samples): ‖T_ẑŵ‖∞ = {g:.4} {} 1 — {}",
            v.range_s * 1e3,
            v.range_samples(),
            if g < 1.0 { "<" } else { "≥" },
            if g < 1.0 {
                "stable for every delay sequence of the range"
            } else {
                "NOT guaranteed (small-gain test fails)"
            }
        );
    }
    outln!(
        "controller order {} → Tustin at Ts = {} s",
        d.controller.nstates(),
        args.ts
    );
    if let Some(b) = d.reduction_error_bound {
        outln!("reduced by balanced truncation, error bound {b:.3e}");
    }
    match &args.output {
        Some(p) => outln!("wrote {} (hash {})", p.display(), &content_hash[..16]),
        None => outln!("(no -o given: nothing written)"),
    }
}
