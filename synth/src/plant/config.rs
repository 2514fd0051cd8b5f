//! The plant description: serde types read from TOML, their defaults, and their validation.
//!
//! It holds what Yan & Salcudean (1996) put in Fig. 6 and eqs. (13)–(17): the master and slave
//! devices with their local PD loops `P = 1/(m s² + b s + k)` (Section II, remark 4), the
//! scalings `n_p`, `n_f` (eq. 5), the hand and environment impedances `H`, `E` (eq. 4, mass-
//! spring-damper `m s² + b s + k`), force sensing per site (reduction (ii) of Section II), the
//! one-way delays `W_T` per direction (remark 1, eq. 12), the measurement-noise and disturbance
//! weights (`W_in`, eq. 13) and the error outputs with their weights (`W_out`, the list
//! `z_1 … z_5` before eq. 13). A complete example is `synth/presets/kappa1.toml`.
//!
//! Errors name the field with its path from `plant.`: `plant.master.mass_kg must be > 0`.

use serde::{Deserialize, Serialize};

use super::delay_variation::DelayVariation;
use super::presets;
use super::weights::Weight;
use crate::error::{Result, SynthError};

/// A device (master or slave) with its local PD loop: `P(s) = 1/(m s² + b s + k)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Device {
    /// Moving mass m (kg), > 0.
    pub mass_kg: f64,
    /// Damping b of the device with its local D gain (N·s/m), ≥ 0.
    pub damping_n_s_per_m: f64,
    /// Stiffness k of the device with its local P gain (N/m), ≥ 0.
    pub stiffness_n_per_m: f64,
}

/// A hand or environment impedance (position to force, as the paper uses, eq. 4):
/// `Z(s) = m s² + b s + k`. A spring when damping and mass are zero (their defaults).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Impedance {
    /// Stiffness k (N/m), ≥ 0.
    pub stiffness_n_per_m: f64,
    /// Damping b (N·s/m), ≥ 0 (default 0).
    #[serde(default)]
    pub damping_n_s_per_m: f64,
    /// Mass m (kg), ≥ 0 (default 0).
    #[serde(default)]
    pub mass_kg: f64,
}

impl Impedance {
    /// True when the impedance is identically zero (free motion).
    pub fn is_zero(&self) -> bool {
        self.stiffness_n_per_m == 0.0 && self.damping_n_s_per_m == 0.0 && self.mass_kg == 0.0
    }
}

/// A one-way network delay `W_T = e^{-s T}`, modelled by a Padé approximant of `pade_order`.
/// `delay_s = 0` means no delay (`W_T = 1`, reduction (i) of Section II), whatever the order.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Delay {
    /// One-way delay T (s), ≥ 0 (default 0).
    #[serde(default)]
    pub delay_s: f64,
    /// Order of the Padé approximant; ≥ 1 when `delay_s > 0` (default 0).
    #[serde(default)]
    pub pade_order: usize,
}

impl Delay {
    /// True when this direction carries a delay.
    pub fn is_active(&self) -> bool {
        self.delay_s > 0.0
    }
}

/// The delay of each direction of the link. Commands (`f̂_sa + d_cs`) travel master → slave;
/// the slave's measurements (`f_e`, `x_s`) travel slave → master.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DelayConfig {
    /// Master → slave (commands; the outer `W_T` of the position-transparency output).
    #[serde(default)]
    pub master_to_slave: Delay,
    /// Slave → master (measurements; the `W_T` of `n_f W_T f_e`).
    #[serde(default)]
    pub slave_to_master: Delay,
    /// How far both directions' delays may move around their nominal values, designed for as
    /// an uncertainty (see [`super::delay_variation`]); absent: a fixed delay.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variation: Option<DelayVariation>,
}

/// Weights on the measurement noise `n = W n̂` (eq. 13's `W_fm, W_fs, W_pm, W_ps`).
/// An absent weight removes the noise input altogether; a zero weight keeps it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseWeights {
    /// `W_fm`, on the master force measurement (needs `sense_force_master`).
    #[serde(default)]
    pub force_master: Option<Weight>,
    /// `W_fs`, on the slave force measurement (needs `sense_force_slave`).
    #[serde(default)]
    pub force_slave: Option<Weight>,
    /// `W_pm`, on the master position measurement.
    #[serde(default)]
    pub position_master: Option<Weight>,
    /// `W_ps`, on the slave position measurement.
    #[serde(default)]
    pub position_slave: Option<Weight>,
}

/// Weights on the actuator disturbances `d = W d̂` (eq. 13's `W_cm, W_cs`), added to the
/// controller outputs (Section II, remark 5). Absent removes the input; zero keeps it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceWeights {
    /// `W_cm`, at the master actuator.
    #[serde(default)]
    pub master: Option<Weight>,
    /// `W_cs`, at the slave actuator (before the master → slave delay, as eqs. 16–17 have it).
    #[serde(default)]
    pub slave: Option<Weight>,
}

/// Optional spectra of the active exogenous forces (the paper uses unity, eq. 13, but notes
/// that weights "might have been used in place of unity"). Absent = 1.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExogenousWeights {
    /// Weight on the active hand force `f_ha`.
    #[serde(default)]
    pub hand_force: Option<Weight>,
    /// Weight on the active environment force `f_ea`.
    #[serde(default)]
    pub environment_force: Option<Weight>,
}

/// The wave-variable channel of Yan & Salcudean (1996), Section II's last paragraphs: "by adding
/// an exogenous disturbance to (f + v) and including (f − v) as an unweighted output, system
/// passivity would be insured if the resulting γ is subunity".
///
/// The waves carry a characteristic impedance `b` (N·s/m) so that both terms are forces:
/// incident `a = f + b v`, reflected `r = f − b v`, per port (`f = [f_h, f_e]`, `v = [v_m, v_s]`,
/// power into the teleoperator `fᵀv = (‖a‖² − ‖r‖²)/(4b)`). With the option the plant's
/// exogenous forces are replaced by the incident waves `a_m`, `a_s` (inputs `wave_in_m`,
/// `wave_in_s`): each port is terminated by a source `a` behind a damper `b`, `f = a − b v`, and
/// the reflected waves `r = f − b v = 2 f − a` are added to z unweighted (`wave_out_m`,
/// `wave_out_s`, after the configured errors, outside φ). `T_{a→r}` is then the scattering
/// matrix `S_b = (I − bY)(I + bY)⁻¹` of the teleoperator's admittance `Y: f → v`
/// ([`crate::analysis::passivity`]). The 2-port is the teleoperator alone, so the hand and
/// environment impedances must be zero and the exogenous forces unweighted.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Passivity {
    /// Replace the exogenous forces by incident waves and add the reflected waves to z.
    pub wave_output: bool,
    /// Characteristic impedance `b` of the waves (N·s/m), > 0.
    pub impedance_n_s_per_m: f64,
}

impl Passivity {
    /// True when the wave channel is in the plant.
    pub fn is_active(&self) -> bool {
        self.wave_output
    }

    fn validate(&self, cfg: &PlantConfig) -> Result<()> {
        check_value(
            "plant.passivity.impedance_n_s_per_m",
            self.impedance_n_s_per_m,
            positive,
            "> 0",
        )?;
        if !self.wave_output {
            return Ok(());
        }
        if !cfg.hand.is_zero() || !cfg.environment.is_zero() {
            return Err(SynthError::InvalidArgument(
                "plant.passivity.wave_output needs plant.hand and plant.environment zero \
                 (the ports are the teleoperator's own; the waves terminate them)"
                    .into(),
            ));
        }
        if cfg.exogenous.hand_force.is_some() || cfg.exogenous.environment_force.is_some() {
            return Err(SynthError::InvalidArgument(
                "plant.passivity.wave_output replaces the exogenous forces by unit incident \
                 waves: plant.exogenous must be empty"
                    .into(),
            ));
        }
        Ok(())
    }
}

/// The catalogue of error outputs (the list before eq. 13 of Yan & Salcudean 1996).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// Force transparency at the master, `W (f_ma − n_f W_T f_e)`, with `f_ma = f̂_ma + d_cm`
    /// the force the master actuator applies (column 7 of eq. 14 row 1).
    ForceTransparencyMaster,
    /// Position transparency at the slave, `W (x_s − W_T P_m (f_h + n_f W_T f_e) / n_p)`.
    PositionTransparencySlave,
    /// Kinematic correspondence `W (x_m − n_p x_s)`, or delay-aligned `W (W_T x_m − n_p x_s)`.
    KinematicCorrespondence,
    /// Master actuator effort `W f̂_ma` (the controller's command).
    MasterEffort,
    /// Slave actuator effort `W f̂_sa` (the controller's command).
    SlaveEffort,
}

impl ErrorKind {
    /// Every kind, in the paper's order.
    pub const ALL: [ErrorKind; 5] = [
        ErrorKind::ForceTransparencyMaster,
        ErrorKind::PositionTransparencySlave,
        ErrorKind::KinematicCorrespondence,
        ErrorKind::MasterEffort,
        ErrorKind::SlaveEffort,
    ];

    /// The name used in configurations and in the plant's `z_names`.
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorKind::ForceTransparencyMaster => "force_transparency_master",
            ErrorKind::PositionTransparencySlave => "position_transparency_slave",
            ErrorKind::KinematicCorrespondence => "kinematic_correspondence",
            ErrorKind::MasterEffort => "master_effort",
            ErrorKind::SlaveEffort => "slave_effort",
        }
    }

    /// Parse a configuration name; `field` names it in the error.
    pub fn parse(name: &str, field: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|k| k.as_str() == name)
            .ok_or_else(|| {
                let known: Vec<&str> = Self::ALL.iter().map(|k| k.as_str()).collect();
                SynthError::InvalidArgument(format!(
                    "{field}: unknown error output \"{name}\" (expected one of {})",
                    known.join(", ")
                ))
            })
    }
}

/// One error output `z_i`: its kind (a name from the catalogue, see [`ErrorKind`]), its
/// weight, and whether β scales it (membership of φ, eq. 11).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ErrorOutput {
    /// A name of [`ErrorKind::as_str`], e.g. `"force_transparency_master"`. Kept as text so
    /// that an unknown name is reported with its field path by validation.
    pub kind: String,
    /// The weight `W_i`.
    pub weight: Weight,
    /// Scale this output by β in the β-iteration (eq. 11); default false.
    #[serde(default)]
    pub beta: bool,
    /// Only for `kinematic_correspondence`: compare the delayed master position,
    /// `W (W_T x_m − n_p x_s)`; default false.
    #[serde(default)]
    pub delay_aligned: bool,
}

impl ErrorOutput {
    /// An output of `kind` weighted by `weight`, not in φ, not delay-aligned.
    pub fn new(kind: ErrorKind, weight: Weight) -> Self {
        Self {
            kind: kind.as_str().to_string(),
            weight,
            beta: false,
            delay_aligned: false,
        }
    }
}

/// The whole description of a teleoperation generalized plant (Fig. 6 of the paper).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// A short name (e.g. `kappa1`).
    #[serde(default)]
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Motion scaling, `x_m = n_p x_s`; > 0.
    pub n_p: f64,
    /// Force scaling, `f_ma = n_f f_e`; > 0.
    pub n_f: f64,
    /// Measure the hand force at the master (adds `f̃_h` to y, `n̂_fm` to w).
    #[serde(default)]
    pub sense_force_master: bool,
    /// Measure the environment force at the slave (adds `f̃_e` to y, `n̂_fs` to w).
    #[serde(default)]
    pub sense_force_slave: bool,
    /// The master device `P_m`.
    pub master: Device,
    /// The slave device `P_s`.
    pub slave: Device,
    /// Hand impedance H (default zero).
    #[serde(default)]
    pub hand: Impedance,
    /// Environment impedance E (default zero).
    #[serde(default)]
    pub environment: Impedance,
    /// One-way delays (default none).
    #[serde(default)]
    pub delay: DelayConfig,
    /// Spectra of the active forces (default unity).
    #[serde(default)]
    pub exogenous: ExogenousWeights,
    /// Measurement-noise weights.
    #[serde(default)]
    pub noise: NoiseWeights,
    /// Actuator-disturbance weights.
    #[serde(default)]
    pub disturbance: DisturbanceWeights,
    /// The error outputs z, in order (TOML `[[errors]]`).
    pub errors: Vec<ErrorOutput>,
    /// The wave-variable channel (TOML `[passivity]`); absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub passivity: Option<Passivity>,
}

/// Reject a non-finite value or one that fails `ok`, naming the field.
fn check_value(field: &str, v: f64, ok: fn(f64) -> bool, rule: &str) -> Result<()> {
    if !v.is_finite() {
        return Err(SynthError::NonFinite(format!("{field} = {v}")));
    }
    if !ok(v) {
        return Err(SynthError::InvalidArgument(format!(
            "{field} must be {rule}, got {v}"
        )));
    }
    Ok(())
}

fn positive(v: f64) -> bool {
    v > 0.0
}

fn non_negative(v: f64) -> bool {
    v >= 0.0
}

impl Device {
    fn validate(&self, path: &str) -> Result<()> {
        check_value(&format!("{path}.mass_kg"), self.mass_kg, positive, "> 0")?;
        check_value(
            &format!("{path}.damping_n_s_per_m"),
            self.damping_n_s_per_m,
            non_negative,
            ">= 0",
        )?;
        check_value(
            &format!("{path}.stiffness_n_per_m"),
            self.stiffness_n_per_m,
            non_negative,
            ">= 0",
        )
    }
}

impl Impedance {
    fn validate(&self, path: &str) -> Result<()> {
        check_value(
            &format!("{path}.stiffness_n_per_m"),
            self.stiffness_n_per_m,
            non_negative,
            ">= 0",
        )?;
        check_value(
            &format!("{path}.damping_n_s_per_m"),
            self.damping_n_s_per_m,
            non_negative,
            ">= 0",
        )?;
        check_value(
            &format!("{path}.mass_kg"),
            self.mass_kg,
            non_negative,
            ">= 0",
        )
    }
}

/// Padé orders above this are numerically useless (the coefficients span many decades).
pub const MAX_PADE_ORDER: usize = 10;

impl Delay {
    fn validate(&self, path: &str) -> Result<()> {
        check_value(
            &format!("{path}.delay_s"),
            self.delay_s,
            non_negative,
            ">= 0",
        )?;
        if self.is_active() && !(1..=MAX_PADE_ORDER).contains(&self.pade_order) {
            return Err(SynthError::InvalidArgument(format!(
                "{path}.pade_order must be in 1..={MAX_PADE_ORDER} when delay_s > 0, got {}",
                self.pade_order
            )));
        }
        Ok(())
    }
}

/// Validate an optional weight, naming it.
fn check_weight(field: &str, w: Option<&Weight>) -> Result<()> {
    w.map_or(Ok(()), |w| w.check(field))
}

impl PlantConfig {
    /// Parse and validate a TOML description. Syntax and shape errors (a missing or unknown
    /// key, a wrong type) are [`SynthError::Parse`] with the parser's line, column and key;
    /// value errors are those of [`PlantConfig::validate`].
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let cfg: Self =
            toml::from_str(text).map_err(|e| SynthError::Parse(format!("plant config: {e}")))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The TOML text of this description.
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| SynthError::Parse(format!("plant config: {e}")))
    }

    /// A built-in preset (the paper's design example `kappa1` … `kappa5`, and `soft1`; see
    /// [`super::preset_names`]), parsed from `synth/presets/<name>.toml`.
    pub fn preset(name: &str) -> Result<Self> {
        let text = presets::preset_toml(name).ok_or_else(|| {
            SynthError::InvalidArgument(format!(
                "unknown plant preset \"{name}\" (known: {})",
                presets::preset_names().join(", ")
            ))
        })?;
        Self::from_toml_str(text)
    }

    /// The error-output kinds, in order (validated).
    pub fn error_kinds(&self) -> Result<Vec<ErrorKind>> {
        self.errors
            .iter()
            .enumerate()
            .map(|(i, e)| ErrorKind::parse(&e.kind, &format!("plant.errors[{i}].kind")))
            .collect()
    }

    /// Check every value; errors name the field (`plant.master.mass_kg must be > 0, got -1`).
    pub fn validate(&self) -> Result<()> {
        check_value("plant.n_p", self.n_p, positive, "> 0")?;
        check_value("plant.n_f", self.n_f, positive, "> 0")?;
        self.master.validate("plant.master")?;
        self.slave.validate("plant.slave")?;
        self.hand.validate("plant.hand")?;
        self.environment.validate("plant.environment")?;
        self.delay
            .master_to_slave
            .validate("plant.delay.master_to_slave")?;
        self.delay
            .slave_to_master
            .validate("plant.delay.slave_to_master")?;
        if let Some(v) = &self.delay.variation {
            v.validate("plant.delay.variation")?;
        }
        self.validate_input_weights()?;
        if let Some(p) = &self.passivity {
            p.validate(self)?;
        }
        self.validate_errors()
    }

    /// The wave channel's characteristic impedance `b` (N·s/m) when it is in the plant.
    pub fn wave_impedance_n_s_per_m(&self) -> Option<f64> {
        self.passivity
            .filter(Passivity::is_active)
            .map(|p| p.impedance_n_s_per_m)
    }

    fn validate_input_weights(&self) -> Result<()> {
        let x = &self.exogenous;
        check_weight("plant.exogenous.hand_force", x.hand_force.as_ref())?;
        check_weight(
            "plant.exogenous.environment_force",
            x.environment_force.as_ref(),
        )?;
        let n = &self.noise;
        for (field, w, sensed) in [
            (
                "plant.noise.force_master",
                &n.force_master,
                self.sense_force_master,
            ),
            (
                "plant.noise.force_slave",
                &n.force_slave,
                self.sense_force_slave,
            ),
        ] {
            if w.is_some() && !sensed {
                let site = &field["plant.noise.force_".len()..];
                return Err(SynthError::InvalidArgument(format!(
                    "{field} is set but plant.sense_force_{site} is false"
                )));
            }
            check_weight(field, w.as_ref())?;
        }
        check_weight("plant.noise.position_master", n.position_master.as_ref())?;
        check_weight("plant.noise.position_slave", n.position_slave.as_ref())?;
        let d = &self.disturbance;
        check_weight("plant.disturbance.master", d.master.as_ref())?;
        check_weight("plant.disturbance.slave", d.slave.as_ref())
    }

    fn validate_errors(&self) -> Result<()> {
        if self.errors.is_empty() {
            return Err(SynthError::InvalidArgument(
                "plant.errors must list at least one error output".into(),
            ));
        }
        let kinds = self.error_kinds()?;
        for (i, (e, kind)) in self.errors.iter().zip(&kinds).enumerate() {
            if kinds[..i].contains(kind) {
                return Err(SynthError::InvalidArgument(format!(
                    "plant.errors[{i}].kind: \"{}\" is listed twice",
                    e.kind
                )));
            }
            if e.delay_aligned && *kind != ErrorKind::KinematicCorrespondence {
                return Err(SynthError::InvalidArgument(format!(
                    "plant.errors[{i}].delay_aligned applies only to kinematic_correspondence"
                )));
            }
            e.weight.check(&format!("plant.errors[{i}].weight"))?;
        }
        Ok(())
    }
}
