//! The generalized plant of Yan & Salcudean (1996), Fig. 6, by named-signal interconnection.
//!
//! The blocks of [`super::blocks`] are wired with [`crate::lti::connect::Connection`] by the
//! signal equations of Section II, not by typing the entries of eqs. (14)–(17) (those are a
//! test: `synth/tests/plant.rs` evaluates them and compares):
//!
//! ```text
//!  master site                          link                      slave site
//!  f_ma_act = f̂_ma + W_cm d̂_cm                                      f_sa_act = W_T,ms (f̂_sa + W_cs d̂_cs)
//!  [x_m, f_h] = Site_m(f_ma_act, f_ha)   ── commands W_T,ms ──▶     [x_s, f_e] = Site_s(f_sa_act, f_ea)
//!  f_e_back = W_T,sm f_e, x_s_back = W_T,sm x_s ◀── measurements W_T,sm ──
//!
//!  y = [f_h + W_fm n̂_fm,  f_e_back + W_fs n̂_fs,  x_m + W_pm n̂_pm,  x_s_back + W_ps n̂_ps]
//!  z: force_transparency_master    W (f_ma_act − n_f f_e_back)
//!     position_transparency_slave  W (x_s − W_T,ms P_m (f_h + n_f f_e_back) / n_p)
//!     kinematic_correspondence     W (x_m − n_p x_s)   or   W (W_T,ms x_m − n_p x_s)
//!     master_effort, slave_effort  W f̂_ma, W f̂_sa
//! ```
//!
//! `Site` is a device in contact with its impedance (`P_mH`, `P_sE` of eq. 14). The slave
//! disturbance enters before the command delay, as eqs. (16)–(17) have it (`W_T²` in column
//! `d̂_cs`); since `|W_T(jω)| = 1` this changes no norm. Signals are ordered as eq. (13) and the
//! reference fixtures: `w = [f_ha, f_ea, n̂_fm, n̂_fs, n̂_pm, n̂_ps, d̂_cm, d̂_cs]` (entries
//! present when configured), `u = [f̂_ma, f̂_sa]`, `z` in configuration order,
//! `y = [f̃_h, f̃_e, x̃_m, x̃_s]` (force entries with force sensing).
//!
//! With `[delay] variation` (issue 18) each delayed *loop* signal — the command, `x_s` and, when
//! measured, `f_e` — is received as `W_T u + s ŵ` and adds the output `ẑ = W u / s`, the
//! uncertainty channels of [`super::delay_variation`] (inputs after `d̂_cs`, outputs after the
//! configured errors, both outside φ).
//!
//! With `[passivity] wave_output` (Section II's last paragraphs, wave variables in Fig. 6) the
//! exogenous forces become the incident waves `a = f + b v` ([`WAVE_INPUTS`], in place of
//! `f_ha`, `f_ea`): each port is terminated by a damper `b` behind its wave, `f = a − b v`, so the
//! sites touch `H = E = b s`; the reflected waves `r = f − b v = 2 f − a` ([`WAVE_OUTPUTS`]) are
//! appended to z unweighted, before any delay-variation outputs, outside φ. `T_{a→r}` of the
//! closed loop is the teleoperator's scattering matrix ([`super::config::Passivity`]).
//!
//! The interconnection is then made minimal with [`crate::lti::minreal::minreal`] at
//! [`MINREAL_TOL`]. Resulting orders: the paper's design example (κ₁, κ₂, κ₄, κ₅) has order 12
//! (two devices, W1 and W2 of order 2, W3, W4, W_cm, W_cs of order 1); κ₃ has order 10 (its
//! disturbance weights are zero, so the disturbance inputs are kept with no dynamics). Each active delay adds its Padé
//! order once per delayed signal (e.g. κ₁ with Padé order q in both directions: `12 + 3q`, for
//! the command, `x_s` and `f_e`).

use super::blocks;
use super::config::{Delay, ErrorKind, Impedance, PlantConfig};
use super::delay_variation::DelayVariation;
use super::weights::Weight;
use crate::error::{Result, SynthError};
use crate::lti::connect::Connection;
use crate::lti::minreal::minreal;
use crate::{Continuous, Ss};

/// Relative rank tolerance passed to [`minreal`]: a staircase singular value below
/// `1e-13·max(‖A‖_F, ‖B‖_F)` (or `‖C‖_F` for observability) counts as zero; about SLICOT
/// `TB01PD`'s default `n²ε` for the orders met here. The interconnection is minimal by
/// construction for every catalogue configuration, so `minreal` removes only what a
/// configuration makes structurally redundant (a weight with a pole-zero cancellation, a zero
/// weight with dynamics). A larger tolerance is harmful: the plant's couplings span many decades
/// (noise weights of 10⁻⁶, `‖A‖_F ≈ 10³`), its staircase has genuine blocks with singular values
/// near 10⁻¹⁰‖A‖, and zeroing them moved the κ₅ response by 10⁻⁸ at `tol = 10⁻¹⁰`.
pub const MINREAL_TOL: f64 = 1e-13;

/// The generalized plant with its signal bookkeeping.
///
/// ```text
///            ┌─────────┐
///   w ──────▶│         │──────▶ z      w = [f_ha, f_ea, n̂…, d̂…]   (w_names)
///            │  plant  │                z = weighted errors          (z_names)
///   u ──────▶│         │──────▶ y      u = [f̂_ma, f̂_sa]            (u_names)
///            └─────────┘                y = [f̃_h?, f̃_e?, x̃_m, x̃_s]  (y_names)
///   inputs [w; u], outputs [z; y]; the controller closes u = K y (positive feedback).
/// ```
#[derive(Clone, Debug)]
pub struct TeleopPlant {
    /// The minimal realization, inputs `[w; u]`, outputs `[z; y]`.
    pub plant: Ss,
    /// Number of measurements (the last `nmeas` outputs).
    pub nmeas: usize,
    /// Number of controls (the last `ncon` inputs).
    pub ncon: usize,
    /// Exogenous input names, in order (the delay variation's `dv_*_hat` last).
    pub w_names: Vec<String>,
    /// Error output names (the catalogue names of [`ErrorKind::as_str`]), in order, then
    /// under a delay variation its outputs `delay_variation_command`, `delay_variation_f_e`
    /// (with force sensing) and `delay_variation_x_s` (outside φ).
    pub z_names: Vec<String>,
    /// Control input names.
    pub u_names: Vec<String>,
    /// Measurement names.
    pub y_names: Vec<String>,
    /// Indices into z of the outputs β scales (φ of eq. 11).
    pub phi: Vec<usize>,
    /// Motion scaling.
    pub n_p: f64,
    /// Force scaling.
    pub n_f: f64,
    /// Delay of the master → slave direction (with its Padé order).
    pub delay_master_to_slave: Delay,
    /// Delay of the slave → master direction (with its Padé order).
    pub delay_slave_to_master: Delay,
    /// Order of the interconnection before [`minreal`].
    pub order_before_minreal: usize,
    /// The configuration's name.
    pub name: String,
}

impl TeleopPlant {
    /// The plant with the outputs of φ scaled by β (the `[β T_zw(φ); T_zw(φ̄)]` of eq. 11).
    pub fn with_beta(&self, beta: f64) -> Result<Ss> {
        if !beta.is_finite() || beta <= 0.0 {
            return Err(SynthError::InvalidArgument(format!(
                "beta must be finite and > 0, got {beta}"
            )));
        }
        let (mut c, mut d) = (self.plant.c().clone(), self.plant.d().clone());
        for &i in &self.phi {
            c.row_mut(i).scale_mut(beta);
            d.row_mut(i).scale_mut(beta);
        }
        Ok(Ss::new(
            self.plant.a().clone(),
            self.plant.b().clone(),
            c,
            d,
        )?)
    }

    /// Index of a named input among `[w; u]`.
    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.w_names
            .iter()
            .chain(&self.u_names)
            .position(|n| n == name)
    }

    /// Index of a named output among `[z; y]`.
    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.z_names
            .iter()
            .chain(&self.y_names)
            .position(|n| n == name)
    }
}

/// The interconnection under construction.
struct Net {
    conn: Connection<Continuous>,
    /// Running count of blocks, to give each a unique name.
    nblocks: usize,
}

impl Net {
    fn new() -> Self {
        Self {
            conn: Connection::<Continuous>::new(),
            nblocks: 0,
        }
    }

    fn block(&mut self, label: &str, sys: &Ss, inputs: &[&str], outputs: &[&str]) -> Result<()> {
        self.nblocks += 1;
        let name = format!("{}:{label}", self.nblocks);
        self.conn.block(&name, sys, inputs, outputs)?;
        Ok(())
    }

    fn sum(&mut self, out: &str, terms: &[(&str, f64)]) -> Result<()> {
        self.conn.sum(out, terms)?;
        Ok(())
    }

    /// `out = W input`; `field` names the weight in errors.
    fn weighted(&mut self, out: &str, w: &Weight, input: &str, field: &str) -> Result<()> {
        let sys = blocks::weight(w, field)?;
        self.block(field, &sys, &[input], &[out])
    }

    /// `out = W input`, or `out = input` when there is no weight.
    fn maybe_weighted(
        &mut self,
        out: &str,
        w: Option<&Weight>,
        input: &str,
        field: &str,
    ) -> Result<()> {
        match w {
            Some(w) => self.weighted(out, w, input, field),
            None => self.sum(out, &[(input, 1.0)]),
        }
    }

    /// `out = W_T input` for one direction (a fresh Padé block), or `out = input`.
    fn delayed(&mut self, out: &str, d: &Delay, input: &str, label: &str) -> Result<()> {
        match blocks::delay(d)? {
            Some(sys) => self.block(label, &sys, &[input], &[out]),
            None => self.sum(out, &[(input, 1.0)]),
        }
    }

    /// `out = W_T input`, and under a delay variation `out = W_T input + scale·ŵ` with the
    /// output `ẑ = W input / scale` ([`super::delay_variation`]); records `ŵ`, `ẑ`.
    fn delayed_varied(
        &mut self,
        out: &str,
        d: &Delay,
        input: &str,
        label: &str,
        varied: &Varied,
        inputs: &mut Inputs,
    ) -> Result<()> {
        let Some(v) = &varied.variation else {
            return self.delayed(out, d, input, label);
        };
        let nominal = format!("{out}:nominal");
        self.delayed(&nominal, d, input, label)?;
        let field = "plant.delay.variation";
        let sys = blocks::weight(&v.weight().scaled(1.0 / varied.scale), field)?;
        self.block(varied.z, &sys, &[input], &[varied.z])?;
        self.sum(out, &[(&nominal, 1.0), (varied.w, varied.scale)])?;
        inputs.variation.push(varied.w);
        inputs.variation_z.push(varied.z.to_string());
        Ok(())
    }

    /// `out = base + W noise_hat` when the noise is configured, else `out = base`; returns the
    /// name of the noise input if one was added.
    fn with_additive(
        &mut self,
        out: &str,
        base: &str,
        w: Option<&Weight>,
        input: &'static str,
        field: &str,
    ) -> Result<Option<&'static str>> {
        match w {
            Some(w) => {
                let n = format!("{input}:weighted");
                self.weighted(&n, w, input, field)?;
                self.sum(out, &[(base, 1.0), (&n, 1.0)])?;
                Ok(Some(input))
            }
            None => {
                self.sum(out, &[(base, 1.0)])?;
                Ok(None)
            }
        }
    }
}

/// One delayed signal's delay-variation channel: its input `ŵ`, output `ẑ` and D-scale.
struct Varied {
    variation: Option<DelayVariation>,
    w: &'static str,
    z: &'static str,
    scale: f64,
}

impl Varied {
    fn new(cfg: &PlantConfig, w: &'static str, z: &'static str, position: bool) -> Self {
        let variation = cfg.delay.variation;
        let scale = match (&variation, position) {
            (Some(v), true) => v.position_scale_m_per_n,
            _ => 1.0,
        };
        Self {
            variation,
            w,
            z,
            scale,
        }
    }
}

/// Input names in eq. (13) order (present ones only), then the delay-variation inputs; and
/// the delay-variation outputs, which follow the configured errors in z.
#[derive(Default)]
struct Inputs {
    /// The exogenous forces are incident waves (`[passivity] wave_output`).
    waves: bool,
    noise_force: Vec<&'static str>,
    noise_position: Vec<&'static str>,
    disturbance: Vec<&'static str>,
    variation: Vec<&'static str>,
    variation_z: Vec<String>,
}

impl Inputs {
    fn w_names(&self) -> Vec<String> {
        let forces = if self.waves {
            WAVE_INPUTS
        } else {
            ["f_ha", "f_ea"]
        };
        forces
            .into_iter()
            .chain(self.noise_force.iter().copied())
            .chain(self.noise_position.iter().copied())
            .chain(self.disturbance.iter().copied())
            .chain(self.variation.iter().copied())
            .map(String::from)
            .collect()
    }
}

/// The incident waves `a = f + b v` at the master and slave ports, the exogenous inputs in
/// place of `f_ha`, `f_ea` under `[passivity] wave_output`.
pub const WAVE_INPUTS: [&str; 2] = ["wave_in_m", "wave_in_s"];
/// The reflected waves `r = f − b v` at the master and slave ports, the last outputs of z
/// before any delay-variation outputs under `[passivity] wave_output`.
pub const WAVE_OUTPUTS: [&str; 2] = ["wave_out_m", "wave_out_s"];

/// Build the plant of `config` (validated first). See the module documentation for the
/// signals, their order, and the resulting state dimension.
pub fn build(config: &PlantConfig) -> Result<TeleopPlant> {
    config.validate()?;
    let kinds = config.error_kinds()?;
    let mut net = Net::new();
    let mut inputs = Inputs {
        waves: config.wave_impedance_n_s_per_m().is_some(),
        ..Inputs::default()
    };
    wire_sites(&mut net, config, &mut inputs)?;
    let y_names = wire_measurements(&mut net, config, &kinds, &mut inputs)?;
    let mut z_names = wire_errors(&mut net, config, &kinds)?;
    if inputs.waves {
        wire_waves(&mut net)?;
        z_names.extend(WAVE_OUTPUTS.iter().map(|n| n.to_string()));
    }
    z_names.extend(inputs.variation_z.iter().cloned());

    let w_names = inputs.w_names();
    let u_names: Vec<String> = vec!["f_ma".into(), "f_sa".into()];
    let ext_in: Vec<&str> = w_names.iter().chain(&u_names).map(String::as_str).collect();
    let ext_out: Vec<&str> = z_names.iter().chain(&y_names).map(String::as_str).collect();
    let full = net.conn.build(&ext_in, &ext_out)?;
    let plant = minreal(&full, Some(MINREAL_TOL))?;

    let phi = config
        .errors
        .iter()
        .enumerate()
        .filter(|(_, e)| e.beta)
        .map(|(i, _)| i)
        .collect();
    Ok(TeleopPlant {
        order_before_minreal: full.nstates(),
        plant,
        nmeas: y_names.len(),
        ncon: u_names.len(),
        w_names,
        z_names,
        u_names,
        y_names,
        phi,
        n_p: config.n_p,
        n_f: config.n_f,
        delay_master_to_slave: config.delay.master_to_slave,
        delay_slave_to_master: config.delay.slave_to_master,
        name: config.name.clone(),
    })
}

/// The reflected waves `r = f − b v = 2 f − a` (the port force is `f = a − b v`).
fn wire_waves(net: &mut Net) -> Result<()> {
    for (r, f, a) in [
        (WAVE_OUTPUTS[0], "f_h", "f_ha:weighted"),
        (WAVE_OUTPUTS[1], "f_e", "f_ea:weighted"),
    ] {
        net.sum(r, &[(f, 2.0), (a, -1.0)])?;
    }
    Ok(())
}

/// What the master and slave touch: the configured `H`, `E`, or under `[passivity]` the wave
/// termination, a damper `b` behind the incident wave (`f = a − b v`, `H = E = b s`).
fn terminations(cfg: &PlantConfig) -> (Impedance, Impedance) {
    match cfg.wave_impedance_n_s_per_m() {
        Some(b) => {
            let damper = Impedance {
                stiffness_n_per_m: 0.0,
                damping_n_s_per_m: b,
                mass_kg: 0.0,
            };
            (damper.clone(), damper)
        }
        None => (cfg.hand.clone(), cfg.environment.clone()),
    }
}

/// Exogenous forces (or incident waves), disturbances, both sites and the command link.
fn wire_sites(net: &mut Net, cfg: &PlantConfig, inputs: &mut Inputs) -> Result<()> {
    if inputs.waves {
        net.sum("f_ha", &[(WAVE_INPUTS[0], 1.0)])?;
        net.sum("f_ea", &[(WAVE_INPUTS[1], 1.0)])?;
    }
    let (hand, environment) = terminations(cfg);
    let x = &cfg.exogenous;
    net.maybe_weighted(
        "f_ha:weighted",
        x.hand_force.as_ref(),
        "f_ha",
        "plant.exogenous.hand_force",
    )?;
    net.maybe_weighted(
        "f_ea:weighted",
        x.environment_force.as_ref(),
        "f_ea",
        "plant.exogenous.environment_force",
    )?;
    let d = &cfg.disturbance;
    // Master: the actuator applies the command plus its disturbance (remark 5).
    if let Some(dm) = net.with_additive(
        "f_ma_act",
        "f_ma",
        d.master.as_ref(),
        "d_cm_hat",
        "plant.disturbance.master",
    )? {
        inputs.disturbance.push(dm);
    }
    let master = blocks::device_in_contact(&cfg.master, &hand)?;
    net.block(
        "master",
        &master,
        &["f_ma_act", "f_ha:weighted"],
        &["x_m", "f_h"],
    )?;
    // Slave: command plus disturbance, then the master → slave delay (eqs. 16–17).
    if let Some(ds) = net.with_additive(
        "f_sa_cmd",
        "f_sa",
        d.slave.as_ref(),
        "d_cs_hat",
        "plant.disturbance.slave",
    )? {
        inputs.disturbance.push(ds);
    }
    net.delayed_varied(
        "f_sa_act",
        &cfg.delay.master_to_slave,
        "f_sa_cmd",
        "delay master_to_slave: command",
        &Varied::new(cfg, "dv_cmd_hat", "delay_variation_command", false),
        inputs,
    )?;
    let slave = blocks::device_in_contact(&cfg.slave, &environment)?;
    net.block(
        "slave",
        &slave,
        &["f_sa_act", "f_ea:weighted"],
        &["x_s", "f_e"],
    )?;
    Ok(())
}

/// True when the master side needs the environment force sent back over the link.
fn needs_force_back(cfg: &PlantConfig, kinds: &[ErrorKind]) -> bool {
    cfg.sense_force_slave
        || kinds.iter().any(|k| {
            matches!(
                k,
                ErrorKind::ForceTransparencyMaster | ErrorKind::PositionTransparencySlave
            )
        })
}

/// The measurements y, in eq. (13) order; returns their names.
fn wire_measurements(
    net: &mut Net,
    cfg: &PlantConfig,
    kinds: &[ErrorKind],
    inputs: &mut Inputs,
) -> Result<Vec<String>> {
    let sm = &cfg.delay.slave_to_master;
    let n = &cfg.noise;
    let mut y = Vec::new();
    if cfg.sense_force_slave {
        // The measured force crosses the varying link; the loop sees its variation.
        let varied = Varied::new(cfg, "dv_f_e_hat", "delay_variation_f_e", false);
        let label = "delay slave_to_master: f_e";
        net.delayed_varied("f_e_back", sm, "f_e", label, &varied, inputs)?;
    } else if needs_force_back(cfg, kinds) {
        // Only the error outputs use it: a performance signal, not a loop signal.
        net.delayed("f_e_back", sm, "f_e", "delay slave_to_master: f_e")?;
    }
    if cfg.sense_force_master {
        let field = "plant.noise.force_master";
        if let Some(i) = net.with_additive(
            "f_h_meas",
            "f_h",
            n.force_master.as_ref(),
            "n_fm_hat",
            field,
        )? {
            inputs.noise_force.push(i);
        }
        y.push("f_h_meas".to_string());
    }
    if cfg.sense_force_slave {
        let field = "plant.noise.force_slave";
        if let Some(i) = net.with_additive(
            "f_e_meas",
            "f_e_back",
            n.force_slave.as_ref(),
            "n_fs_hat",
            field,
        )? {
            inputs.noise_force.push(i);
        }
        y.push("f_e_meas".to_string());
    }
    let field = "plant.noise.position_master";
    if let Some(i) = net.with_additive(
        "x_m_meas",
        "x_m",
        n.position_master.as_ref(),
        "n_pm_hat",
        field,
    )? {
        inputs.noise_position.push(i);
    }
    y.push("x_m_meas".to_string());
    let varied = Varied::new(cfg, "dv_x_s_hat", "delay_variation_x_s", true);
    let label = "delay slave_to_master: x_s";
    net.delayed_varied("x_s_back", sm, "x_s", label, &varied, inputs)?;
    let field = "plant.noise.position_slave";
    if let Some(i) = net.with_additive(
        "x_s_meas",
        "x_s_back",
        n.position_slave.as_ref(),
        "n_ps_hat",
        field,
    )? {
        inputs.noise_position.push(i);
    }
    y.push("x_s_meas".to_string());
    Ok(y)
}

/// The error outputs z, in configuration order; returns their names.
fn wire_errors(net: &mut Net, cfg: &PlantConfig, kinds: &[ErrorKind]) -> Result<Vec<String>> {
    let ms = &cfg.delay.master_to_slave;
    let mut z = Vec::with_capacity(kinds.len());
    for (i, (e, kind)) in cfg.errors.iter().zip(kinds).enumerate() {
        let raw = format!("e:{}", kind.as_str());
        match kind {
            // f_ma − n_f W_T f_e, with f_ma the applied force (eq. 14, row 1, column d̂_cm).
            ErrorKind::ForceTransparencyMaster => {
                net.sum(&raw, &[("f_ma_act", 1.0), ("f_e_back", -cfg.n_f)])?;
            }
            // x_s − W_T P_m (f_h + n_f W_T f_e)/n_p: the "expected" master motion, delayed.
            ErrorKind::PositionTransparencySlave => {
                net.sum("q_expected", &[("f_h", 1.0), ("f_e_back", cfg.n_f)])?;
                let model = blocks::device(&cfg.master)?;
                net.block("master model", &model, &["q_expected"], &["x_m_expected"])?;
                net.delayed(
                    "x_m_expected_at_slave",
                    ms,
                    "x_m_expected",
                    "delay master_to_slave: expected x_m",
                )?;
                net.sum(
                    &raw,
                    &[("x_s", 1.0), ("x_m_expected_at_slave", -1.0 / cfg.n_p)],
                )?;
            }
            ErrorKind::KinematicCorrespondence => {
                let xm = if e.delay_aligned {
                    net.delayed("x_m_at_slave", ms, "x_m", "delay master_to_slave: x_m")?;
                    "x_m_at_slave"
                } else {
                    "x_m"
                };
                net.sum(&raw, &[(xm, 1.0), ("x_s", -cfg.n_p)])?;
            }
            ErrorKind::MasterEffort => net.sum(&raw, &[("f_ma", 1.0)])?,
            ErrorKind::SlaveEffort => net.sum(&raw, &[("f_sa", 1.0)])?,
        }
        let name = kind.as_str();
        net.weighted(name, &e.weight, &raw, &format!("plant.errors[{i}].weight"))?;
        z.push(name.to_string());
    }
    Ok(z)
}
