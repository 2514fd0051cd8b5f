//! Section III of Yan & Salcudean (1996) as checkable claims (issue 13): for a device set, the
//! figures the paper reports — β of κ₁…κ₅, the spring stiffness at which κ₁'s and κ₅'s
//! continuous loops lose stability, κ₁'s static force scaling, κ₃'s loop with neither device
//! held at the experiments' 5 ms sampling — and one objective over their residuals, which `synth/examples/fit_paper.rs` minimizes
//! to identify the devices the paper's copy lost.
//!
//! The objective J = Σ_κ ln²(β_κ/β_κ^paper) + ln²(E₁/50) + max(0, ln(3000/E₅))² +
//! max(0, ln(20/s₁))² + [κ₃ unheld stable]: ratios in log so that every claim weighs alike
//! whatever its unit, one-sided where the paper gives a bound ("beyond 3000 N/m", "more than
//! 20×"), and 1 for the qualitative claim when missed.

use crate::analysis::{
    force_scaling, stiffness_sweep, Boundary, Delays, DiscreteChecker, Progress,
    StiffnessSweepOptions, TeleopSystem,
};
use crate::design::{design, Design, DesignOptions};
use crate::error::Result;
use crate::plant::{Device, Impedance, PlantConfig};
use crate::sim::SignalLayout;

/// β of κ₁…κ₅ as the paper prints them.
pub const PAPER_BETA: [f64; 5] = [0.320, 0.082, 2.4, 0.25, 0.402];
/// κ₁ loses stability against a spring of about this stiffness, N/m ("Hard Contact").
pub const PAPER_E1_N_PER_M: f64 = 50.0;
/// κ₅ stays stable beyond this stiffness, N/m.
pub const PAPER_E5_AT_LEAST: f64 = 3000.0;
/// κ₁'s force scaling is "roughly more than" this.
pub const PAPER_SCALING_AT_LEAST: f64 = 20.0;
/// The stiffest spring tried, N/m (an E of this means stable up to it).
pub const E_MAX: f64 = 1e4;
/// What one device set gives for every claim.
#[derive(Clone, Debug)]
pub struct Claims {
    /// β_opt of κ₁…κ₅.
    pub beta: [f64; 5],
    /// First unstable spring of κ₁, N/m.
    pub e1: f64,
    /// First unstable spring of κ₅, N/m.
    pub e5: f64,
    /// κ₁'s static force scaling with a 10 N/m spring.
    pub scaling1: f64,
    /// κ₃'s loop at the experiments' 5 ms is stable with a zero hand impedance in free space.
    pub kappa3_unheld_stable: bool,
}

impl Claims {
    /// The objective J (module documentation).
    pub fn objective(&self) -> f64 {
        let beta: f64 = self
            .beta
            .iter()
            .zip(PAPER_BETA)
            .map(|(b, p)| (b / p).ln().powi(2))
            .sum();
        let hinge = |x: f64| x.max(0.0).powi(2);
        beta + (self.e1 / PAPER_E1_N_PER_M).ln().powi(2)
            + hinge((PAPER_E5_AT_LEAST / self.e5).ln())
            + hinge((PAPER_SCALING_AT_LEAST / self.scaling1).ln())
            + f64::from(u8::from(self.kappa3_unheld_stable))
    }

    /// One line with every claim.
    pub fn line(&self) -> String {
        format!(
            "β κ₁…κ₅ {:.3} {:.3} {:.3} {:.3} {:.3} | E₁ {:.0} N/m | E₅ {} | s₁ {:.1}× | κ₃ unheld {} | J {:.3}",
            self.beta[0],
            self.beta[1],
            self.beta[2],
            self.beta[3],
            self.beta[4],
            self.e1,
            if self.e5 >= E_MAX { format!("≥ {E_MAX:.0}") } else { format!("{:.0}", self.e5) },
            self.scaling1,
            if self.kappa3_unheld_stable { "stable" } else { "unstable" },
            self.objective()
        )
    }
}

/// Preset `name` with its devices replaced by `devs`.
pub fn preset_with(name: &str, devs: Option<(Device, Device)>) -> Result<PlantConfig> {
    let mut c = PlantConfig::preset(name)?;
    if let Some((m, s)) = devs {
        c.master = m;
        c.slave = s;
    }
    Ok(c)
}

fn layout(d: &Design) -> Result<SignalLayout> {
    SignalLayout::from_names(&d.plant.y_names, &d.plant.u_names)
}

/// The first unstable spring stiffness of `d`'s continuous loop without delay (E_MAX if none).
pub fn first_unstable_e(d: &Design) -> Result<f64> {
    let sys = TeleopSystem::from_config(&d.config)?;
    let opts = StiffnessSweepOptions {
        points_per_decade: 6,
        rel_tol: 1e-2,
        ..StiffnessSweepOptions::default()
    };
    let sweep = stiffness_sweep(
        &sys,
        &d.controller,
        None,
        &layout(d)?,
        &opts,
        Progress::quiet(),
    )?;
    Ok(match sweep.continuous.boundary {
        Boundary::StableThroughout { .. } => E_MAX,
        Boundary::UnstableAtStart { .. } => 0.0,
        Boundary::Lost { first_unstable, .. } => first_unstable,
    })
}

/// The sampling period of the paper's experiments (its controllers Tustin-discretized at 5 ms),
/// where κ₃ "was unstable when neither manipulator was held".
pub const EXPERIMENT_TS_S: f64 = 0.005;

/// Whether `d`'s loop, its controller Tustin-discretized at the experiments' 5 ms, is stable
/// with neither device held (no hand, free space).
pub fn unheld_stable(d: &Design) -> Result<bool> {
    let mut sys = TeleopSystem::from_config(&d.config)?.with_environment_spring(0.0)?;
    sys.hand = Impedance {
        stiffness_n_per_m: 0.0,
        damping_n_s_per_m: 0.0,
        mass_kg: 0.0,
    };
    let kd = crate::discretize::tustin::tustin(&d.controller, EXPERIMENT_TS_S, None)?;
    Ok(DiscreteChecker::new(&sys, &kd, &layout(d)?)?
        .check((0, 0))?
        .stable)
}

/// The claims of the κ presets on devices `devs` (their own devices with `None`).
pub fn claims(devs: Option<(Device, Device)>) -> Result<Claims> {
    claims_of(&designs(devs)?)
}

/// The designs of κ₁…κ₅ on devices `devs` (the presets' own with `None`), in order.
pub fn designs(devs: Option<(Device, Device)>) -> Result<[Design; 5]> {
    let opts = DesignOptions::default();
    let one = |k: usize| design(&preset_with(&format!("kappa{k}"), devs.clone())?, &opts);
    Ok([one(1)?, one(2)?, one(3)?, one(4)?, one(5)?])
}

/// The claims of the designs of κ₁…κ₅ ([`designs`]).
pub fn claims_of(designs: &[Design; 5]) -> Result<Claims> {
    let beta = designs.each_ref().map(|d| d.beta.beta);
    let k1 = &designs[0];
    let spring10 = TeleopSystem::from_config(&k1.config)?.with_environment_spring(10.0)?;
    Ok(Claims {
        beta,
        e1: first_unstable_e(k1)?,
        e5: first_unstable_e(&designs[4])?,
        scaling1: force_scaling(
            &spring10,
            &k1.controller,
            &layout(k1)?,
            &Delays::none(),
            0.0,
        )?,
        kappa3_unheld_stable: unheld_stable(&designs[2])?,
    })
}

/// The claims table (Markdown) of named device sets, the paper's own figures first: what
/// `teleop-synth paper` writes as `claims.md` and the README's "Results beside the paper" shows.
pub fn markdown_table(rows: &[(&str, &Claims)]) -> String {
    let mut t = String::from(
        "| device set | β κ₁ | κ₂ | κ₃ | κ₄ | κ₅ | κ₁ unstable from | κ₅ stable to | force scaling \
         s₁ | κ₃ unheld at 5 ms | J |\n|---|---|---|---|---|---|---|---|---|---|---|\n\
         | paper | 0.320 | 0.082 | 2.4 | 0.25 | 0.402 | ~50 N/m | > 3000 N/m | > 20× | oscillates | 0 |\n",
    );
    for (name, c) in rows {
        let e1 = if c.e1 >= E_MAX {
            "stable to 10⁴".to_owned()
        } else {
            format!("{:.0} N/m", c.e1)
        };
        let e5 = if c.e5 >= E_MAX {
            "≥ 10⁴".to_owned()
        } else {
            format!("{:.0} N/m", c.e5)
        };
        let unheld = if c.kappa3_unheld_stable {
            "stable"
        } else {
            "oscillates"
        };
        t.push_str(&format!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {e1} | {e5} | {:.1}× | {unheld} | {:.3} |\n",
            c.beta[0], c.beta[1], c.beta[2], c.beta[3], c.beta[4], c.scaling1, c.objective()
        ));
    }
    t
}
