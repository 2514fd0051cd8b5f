//! The UNWEIGHTED teleoperation loop of Yan & Salcudean (1996): the devices, the hand and the
//! environment of eq. (4) and Fig. 6 with the controller closed around them, no weights, no
//! noise, no disturbance — the loop whose responses the paper plots in Figs. 8, 10 and 11 ("the
//! closed-loop responses for the unaugmented plant").
//!
//! Signals and signs are those of DESIGN.md:
//!
//! ```text
//!  master:  m_m ẍ_m + b_m ẋ_m + k_m x_m = f_h + f_ma,   f_h = f_ha − H x_m
//!  slave:   m_s ẍ_s + b_s ẋ_s + k_s x_s = f_e + f_sa@slave,   f_e = f_ea − E x_s
//!  link:    f_sa@slave = W_T,ms f_sa        (command, master → slave)
//!           x_s@master = W_T,sm x_s,  f_e@master = W_T,sm f_e   (measurements, slave → master)
//!  control: u = K y   (positive feedback),  y in the controller's input order (x_m, f_h local;
//!           x_s, f_e through the return delay),  u = [f_ma, f_sa] in its output order.
//! ```
//!
//! The device touching an impedance is one mechanical system ([`device_in_contact`], so `H` and
//! `E` may be mass–spring–dampers). The loop is built in three pieces so that the same open loop
//! serves every analysis:
//!
//! * [`OpenLoop`]: the delay-free physical side, inputs `[f_ha, f_ea, u…]`, outputs
//!   [`OUTPUTS`] then `y…` (undelayed), with flags saying which `u` and `y` cross the link;
//! * [`close_loop`]: wires an open loop and its delay blocks with
//!   [`crate::lti::connect::Connection`] ([`link`]) and closes the controller with
//!   [`crate::lti::lft::lft_lower`], in either time domain. [`closed_loop`] uses Padé blocks
//!   ([`crate::delay::pade::pade_ss`], eq. 12) or none; [`discrete_closed_loop`] the ZOH open
//!   loop and exact shift registers of `d` samples;
//! * [`ExactLoop`]: the closed-loop frequency response with the exact `e^{−jωT}` (the delay is
//!   unitary on the axis, so the loop closes algebraically at each frequency).

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::Serialize;

use crate::delay::pade::pade_ss;
use crate::discretize::zoh::zoh;
use crate::error::{Result, SynthError};
use crate::lti::connect::Connection;
use crate::lti::lft::lft_lower;
use crate::norms::freqresp::ResponseEvaluator;
use crate::plant::blocks::device_in_contact;
use crate::plant::{Device, Impedance, PlantConfig};
use crate::sim::layout::{Measurement, SignalLayout};
use crate::types::{Discrete, StateSpace, TimeDomain};
use crate::{Continuous, DSs, Ss};

/// Exogenous inputs of the closed loop, in order: the active hand and environment forces.
pub const EXOGENOUS: [&str; 2] = ["f_ha", "f_ea"];

/// Outputs of the closed loop, in order: master actuator force, scaled environment force at the
/// slave, master position, scaled slave position, and the slave actuator force as applied at the
/// slave (the controller's `f_sa` after the command delay). Ideal teleoperation (eq. 5) makes
/// the first two and the next two equal.
pub const OUTPUTS: [&str; 5] = ["f_ma", "n_f*f_e", "x_m", "n_p*x_s", "f_sa"];

/// Index of `f_ma` in [`OUTPUTS`].
pub const OUT_F_MA: usize = 0;
/// Index of `n_f f_e` in [`OUTPUTS`].
pub const OUT_NF_FE: usize = 1;
/// Index of `x_m` in [`OUTPUTS`].
pub const OUT_X_M: usize = 2;
/// Index of `n_p x_s` in [`OUTPUTS`].
pub const OUT_NP_XS: usize = 3;

/// The physical side of the teleoperator: devices with their local PD loops, the hand and
/// environment impedances, and the scalings the outputs use.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TeleopSystem {
    /// Master device `P_m = 1/(m s² + b s + k)`.
    pub master: Device,
    /// Slave device `P_s`.
    pub slave: Device,
    /// Hand impedance H.
    pub hand: Impedance,
    /// Environment impedance E.
    pub environment: Impedance,
    /// Motion scaling `x_m = n_p x_s`.
    pub n_p: f64,
    /// Force scaling `f_ma = n_f f_e`.
    pub n_f: f64,
}

fn check(field: &str, v: f64, positive: bool) -> Result<()> {
    if !v.is_finite() {
        return Err(SynthError::NonFinite(format!("{field} = {v}")));
    }
    if (positive && v <= 0.0) || v < 0.0 {
        let rule = if positive { "> 0" } else { ">= 0" };
        return Err(SynthError::InvalidArgument(format!(
            "{field} must be {rule}, got {v}"
        )));
    }
    Ok(())
}

fn check_device(field: &str, d: &Device) -> Result<()> {
    check(&format!("{field}.mass_kg"), d.mass_kg, true)?;
    check(
        &format!("{field}.damping_n_s_per_m"),
        d.damping_n_s_per_m,
        false,
    )?;
    check(
        &format!("{field}.stiffness_n_per_m"),
        d.stiffness_n_per_m,
        false,
    )
}

fn check_impedance(field: &str, z: &Impedance) -> Result<()> {
    check(
        &format!("{field}.stiffness_n_per_m"),
        z.stiffness_n_per_m,
        false,
    )?;
    check(
        &format!("{field}.damping_n_s_per_m"),
        z.damping_n_s_per_m,
        false,
    )?;
    check(&format!("{field}.mass_kg"), z.mass_kg, false)
}

impl TeleopSystem {
    /// The physical side of a plant description (its weights, noise and delays are ignored).
    pub fn from_config(cfg: &PlantConfig) -> Result<Self> {
        let sys = Self {
            master: cfg.master.clone(),
            slave: cfg.slave.clone(),
            hand: cfg.hand.clone(),
            environment: cfg.environment.clone(),
            n_p: cfg.n_p,
            n_f: cfg.n_f,
        };
        sys.validate()?;
        Ok(sys)
    }

    /// Check every value; errors name the field.
    pub fn validate(&self) -> Result<()> {
        check("n_p", self.n_p, true)?;
        check("n_f", self.n_f, true)?;
        check_device("master", &self.master)?;
        check_device("slave", &self.slave)?;
        check_impedance("hand", &self.hand)?;
        check_impedance("environment", &self.environment)
    }

    /// The same system touching `environment` instead.
    pub fn with_environment(&self, environment: Impedance) -> Result<Self> {
        check_impedance("environment", &environment)?;
        Ok(Self {
            environment,
            ..self.clone()
        })
    }

    /// The same system touching a pure spring `E = stiffness_n_per_m` (the sweeps' environment).
    pub fn with_environment_spring(&self, stiffness_n_per_m: f64) -> Result<Self> {
        self.with_environment(Impedance {
            stiffness_n_per_m,
            damping_n_s_per_m: 0.0,
            mass_kg: 0.0,
        })
    }
}

/// One-way delays of the link, in seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Delays {
    /// Master → slave (the slave's command `f_sa`).
    pub master_to_slave_s: f64,
    /// Slave → master (the returned measurements `x_s`, `f_e`).
    pub slave_to_master_s: f64,
}

impl Delays {
    /// No delay.
    pub fn none() -> Self {
        Self::default()
    }

    /// The same one-way delay `delay_s` in each direction.
    pub fn symmetric(delay_s: f64) -> Self {
        Self {
            master_to_slave_s: delay_s,
            slave_to_master_s: delay_s,
        }
    }

    /// Whether both directions are undelayed.
    pub fn is_zero(&self) -> bool {
        self.master_to_slave_s == 0.0 && self.slave_to_master_s == 0.0
    }

    /// Check both delays are finite and non-negative.
    pub fn validate(&self) -> Result<()> {
        check("delay master_to_slave_s", self.master_to_slave_s, false)?;
        check("delay slave_to_master_s", self.slave_to_master_s, false)
    }

    /// Each delay rounded to whole samples of `ts_s` (as the simulator and the sites apply it).
    pub fn samples(&self, ts_s: f64) -> Result<(usize, usize)> {
        self.validate()?;
        check("ts_s", ts_s, true)?;
        let d = |t: f64| (t / ts_s).round() as usize;
        Ok((d(self.master_to_slave_s), d(self.slave_to_master_s)))
    }
}

/// The controller's signal names turned into a layout (`y` names such as `x_m_meas`, `f_e_meas`;
/// `u` names containing `f_ma` and `f_sa`); errors name the unknown signal.
pub fn layout_from_names(y_names: &[String], u_names: &[String]) -> Result<SignalLayout> {
    SignalLayout::from_names(y_names, u_names)
}

/// The delay-free open loop: the physical side as seen by the controller.
///
/// ```text
///            ┌──────────────┐
///  f_ha ────▶│              │────▶ OUTPUTS = [f_ma, n_f f_e, x_m, n_p x_s, f_sa (applied)]
///  f_ea ────▶│  devices, H, │
///  u_0… ────▶│  E (no link) │────▶ y_0… (the controller's inputs, undelayed)
///            └──────────────┘
/// ```
///
/// `remote_u[i]` marks the command that crosses the link (`f_sa`); `remote_y[j]` the
/// measurements that come back over it (`x_s`, `f_e`).
#[derive(Clone, Debug)]
pub struct OpenLoop {
    /// Inputs `[f_ha, f_ea, u_0 … u_{m−1}]`, outputs `[OUTPUTS…, y_0 … y_{p−1}]`.
    pub plant: Ss,
    /// Which controller outputs travel master → slave.
    pub remote_u: Vec<bool>,
    /// Which controller inputs travel slave → master.
    pub remote_y: Vec<bool>,
}

/// Signal name of controller output `i` at the controller.
fn u_name(i: usize) -> String {
    format!("u{i}")
}

/// Signal name of controller input `j` at the controller.
fn y_name(j: usize) -> String {
    format!("y{j}")
}

impl OpenLoop {
    /// The open loop of `sys` for a controller with signal layout `layout`.
    pub fn new(sys: &TeleopSystem, layout: &SignalLayout) -> Result<Self> {
        sys.validate()?;
        let m = layout.noutputs;
        if layout.f_ma >= m || layout.f_sa >= m || layout.f_ma == layout.f_sa {
            return Err(SynthError::Dimension(format!(
                "controller layout: f_ma at {} and f_sa at {} must be distinct outputs of {m}",
                layout.f_ma, layout.f_sa
            )));
        }
        let mut net = Connection::<Continuous>::new();
        let master = device_in_contact(&sys.master, &sys.hand)?;
        let slave = device_in_contact(&sys.slave, &sys.environment)?;
        let (fma, fsa) = (u_name(layout.f_ma), u_name(layout.f_sa));
        net.block("master", &master, &[&fma, "f_ha"], &["x_m", "f_h"])?;
        net.block("slave", &slave, &[&fsa, "f_ea"], &["x_s", "f_e"])?;
        net.gain("n_f*f_e", sys.n_f, "f_e")?;
        net.gain("n_p*x_s", sys.n_p, "x_s")?;
        net.sum("f_ma", &[(&fma, 1.0)])?;
        net.sum("f_sa", &[(&fsa, 1.0)])?;
        let mut outputs: Vec<String> = OUTPUTS.iter().map(|s| s.to_string()).collect();
        for meas in &layout.inputs {
            outputs.push(
                match meas {
                    Measurement::MasterPosition => "x_m",
                    Measurement::SlavePosition => "x_s",
                    Measurement::HandForce => "f_h",
                    Measurement::EnvironmentForce => "f_e",
                }
                .to_string(),
            );
        }
        let mut inputs: Vec<String> = EXOGENOUS.iter().map(|s| s.to_string()).collect();
        inputs.extend((0..m).map(u_name));
        let ins: Vec<&str> = inputs.iter().map(String::as_str).collect();
        let outs: Vec<&str> = outputs.iter().map(String::as_str).collect();
        let plant = net.build(&ins, &outs)?;
        Ok(Self {
            plant,
            remote_u: (0..m).map(|i| i == layout.f_sa).collect(),
            remote_y: layout.inputs.iter().map(|m| m.is_remote()).collect(),
        })
    }

    /// Number of controller outputs.
    pub fn nu(&self) -> usize {
        self.remote_u.len()
    }

    /// Number of controller inputs.
    pub fn ny(&self) -> usize {
        self.remote_y.len()
    }

    /// The loop part `G22: u → y` (delay-free).
    pub fn loop_part(&self) -> Result<Ss> {
        let (no, ne) = (OUTPUTS.len(), EXOGENOUS.len());
        let rows: Vec<usize> = (no..no + self.ny()).collect();
        let cols: Vec<usize> = (ne..ne + self.nu()).collect();
        Ok(self.plant.select(&rows, &cols)?)
    }

    /// Check that `k` fits this open loop (inputs y, outputs u).
    pub fn check_controller<T: TimeDomain>(&self, k: &StateSpace<T>) -> Result<()> {
        if k.ninputs() != self.ny() || k.noutputs() != self.nu() {
            return Err(SynthError::Dimension(format!(
                "controller must have {} inputs (y) and {} outputs (u) as its signal names say, \
                 got {} inputs and {} outputs",
                self.ny(),
                self.nu(),
                k.ninputs(),
                k.noutputs()
            )));
        }
        Ok(())
    }
}

/// Close `plant` (an [`OpenLoop`]'s plant, or its discretization) with the controller `k`,
/// inserting `cmd_delay` (SISO) on every remote command and `meas_delay` (SISO) on every remote
/// measurement. The result maps [`EXOGENOUS`] to [`OUTPUTS`]; its states are the plant's, those
/// of every delay block, then the controller's.
///
/// The link is wired with [`Connection`] (a feedforward interconnection: plant and delay
/// blocks); the controller is then closed by [`lft_lower`], whose loop matrix is only the small
/// `I − D22 D_K`. (Closing the controller inside the connection too would put the controller's
/// feedthrough into the connection's whole-diagram loop matrix, where a numerically-zero but
/// non-zero `D_K` — 10⁻¹¹, as H∞ controllers come out — made its well-posedness test fail.)
pub fn close_loop<T: TimeDomain>(
    plant: &StateSpace<T>,
    remote_u: &[bool],
    remote_y: &[bool],
    k: &StateSpace<T>,
    cmd_delay: &StateSpace<T>,
    meas_delay: &StateSpace<T>,
) -> Result<StateSpace<T>> {
    let linked = link(plant, remote_u, remote_y, cmd_delay, meas_delay)?;
    if k.ninputs() != remote_y.len() || k.noutputs() != remote_u.len() {
        return Err(SynthError::Dimension(format!(
            "controller must have {} inputs and {} outputs, got {} and {}",
            remote_y.len(),
            remote_u.len(),
            k.ninputs(),
            k.noutputs()
        )));
    }
    Ok(lft_lower(&linked, k, remote_y.len(), remote_u.len())?)
}

/// The open loop seen through the link: inputs `[f_ha, f_ea, u…]` (the commands as the
/// controller sends them), outputs `[OUTPUTS…, y…]` (the measurements as the controller receives
/// them), with `cmd_delay` on every remote command and `meas_delay` on every remote measurement.
pub fn link<T: TimeDomain>(
    plant: &StateSpace<T>,
    remote_u: &[bool],
    remote_y: &[bool],
    cmd_delay: &StateSpace<T>,
    meas_delay: &StateSpace<T>,
) -> Result<StateSpace<T>> {
    let (nu, ny) = (remote_u.len(), remote_y.len());
    let (ne, no) = (EXOGENOUS.len(), OUTPUTS.len());
    if plant.ninputs() != ne + nu || plant.noutputs() != no + ny {
        return Err(SynthError::Dimension(format!(
            "open loop must have {} inputs and {} outputs, got {} and {}",
            ne + nu,
            no + ny,
            plant.ninputs(),
            plant.noutputs()
        )));
    }
    for (name, d) in [
        ("command delay", cmd_delay),
        ("measurement delay", meas_delay),
    ] {
        if d.ninputs() != 1 || d.noutputs() != 1 {
            return Err(SynthError::Dimension(format!(
                "{name} must be SISO, got {}×{}",
                d.noutputs(),
                d.ninputs()
            )));
        }
    }
    let mut net = Connection::<T>::new();
    // Plant: reads the (delayed) commands, writes the outputs and the raw measurements.
    let mut p_in: Vec<String> = EXOGENOUS.iter().map(|s| s.to_string()).collect();
    for (i, &remote) in remote_u.iter().enumerate() {
        let name = u_name(i);
        if remote {
            let at_slave = format!("{name}@slave");
            net.block(&format!("delay {name}"), cmd_delay, &[&name], &[&at_slave])?;
            p_in.push(at_slave);
        } else {
            p_in.push(name);
        }
    }
    let mut p_out: Vec<String> = OUTPUTS.iter().map(|s| s.to_string()).collect();
    for (j, &remote) in remote_y.iter().enumerate() {
        let (name, raw) = (y_name(j), format!("{}:raw", y_name(j)));
        if remote {
            net.block(&format!("delay {name}"), meas_delay, &[&raw], &[&name])?;
        } else {
            net.sum(&name, &[(&raw, 1.0)])?;
        }
        p_out.push(raw);
    }
    net.block("plant", plant, &refs(&p_in), &refs(&p_out))?;
    let mut ext_in: Vec<String> = EXOGENOUS.iter().map(|s| s.to_string()).collect();
    ext_in.extend((0..nu).map(u_name));
    let mut ext_out: Vec<String> = OUTPUTS.iter().map(|s| s.to_string()).collect();
    ext_out.extend((0..ny).map(y_name));
    Ok(net.build(&refs(&ext_in), &refs(&ext_out))?)
}

/// The names as `&str`.
fn refs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// The unity gain in domain `domain` (an undelayed link).
fn unity<T: TimeDomain>(domain: T) -> Result<StateSpace<T>> {
    Ok(StateSpace::gain(DMatrix::from_element(1, 1, 1.0), domain)?)
}

/// The continuous closed loop `[f_ha, f_ea] → OUTPUTS` of `sys` with controller `k` (signal
/// layout `layout`), each one-way delay of `delays` modelled by a Padé approximant of
/// `pade_order` (ignored when the delays are zero; must be ≥ 1 otherwise). With no delay the
/// loop is exact.
pub fn closed_loop(
    sys: &TeleopSystem,
    k: &Ss,
    layout: &SignalLayout,
    delays: &Delays,
    pade_order: usize,
) -> Result<Ss> {
    let ol = OpenLoop::new(sys, layout)?;
    ol.check_controller(k)?;
    closed_loop_from(&ol, k, delays, pade_order)
}

/// [`closed_loop`] from an already built open loop.
pub fn closed_loop_from(ol: &OpenLoop, k: &Ss, delays: &Delays, pade_order: usize) -> Result<Ss> {
    delays.validate()?;
    let block = |t: f64| {
        if t == 0.0 {
            unity(Continuous)
        } else {
            pade_ss(t, pade_order)
        }
    };
    let cmd = block(delays.master_to_slave_s)?;
    let meas = block(delays.slave_to_master_s)?;
    close_loop(&ol.plant, &ol.remote_u, &ol.remote_y, k, &cmd, &meas)
}

/// A delay of exactly `d` samples as a shift register: `y_k = u_{k−d}` (zero initial state), the
/// unity gain for `d = 0`. States `x_k = [u_{k−1}, …, u_{k−d}]`.
pub fn sample_delay(d: usize, ts_s: f64) -> Result<DSs> {
    let domain = Discrete::new(ts_s)?;
    if d == 0 {
        return unity(domain);
    }
    let mut a = DMatrix::zeros(d, d);
    for i in 1..d {
        a[(i, i - 1)] = 1.0;
    }
    let mut b = DMatrix::zeros(d, 1);
    b[(0, 0)] = 1.0;
    let mut c = DMatrix::zeros(1, d);
    c[(0, d - 1)] = 1.0;
    Ok(StateSpace::with_domain(
        a,
        b,
        c,
        DMatrix::zeros(1, 1),
        domain,
    )?)
}

/// The sampled-data loop at the controller's sample time: the open loop discretized by ZOH
/// (exact at the sampling instants for actuator forces held over each period), the discrete
/// controller `kd`, and shift registers of `samples = (master→slave, slave→master)` samples.
pub fn discrete_closed_loop(
    sys: &TeleopSystem,
    kd: &DSs,
    layout: &SignalLayout,
    samples: (usize, usize),
) -> Result<DSs> {
    let ol = OpenLoop::new(sys, layout)?;
    ol.check_controller(kd)?;
    let plant = zoh(&ol.plant, kd.ts_s())?;
    discrete_closed_loop_from(&plant, &ol, kd, samples)
}

/// [`discrete_closed_loop`] from an already discretized open loop (`plant_d = zoh(ol.plant)`).
pub fn discrete_closed_loop_from(
    plant_d: &DSs,
    ol: &OpenLoop,
    kd: &DSs,
    samples: (usize, usize),
) -> Result<DSs> {
    plant_d.domain().check_compatible(&kd.domain())?;
    let cmd = sample_delay(samples.0, kd.ts_s())?;
    let meas = sample_delay(samples.1, kd.ts_s())?;
    close_loop(plant_d, &ol.remote_u, &ol.remote_y, kd, &cmd, &meas)
}

/// The closed-loop frequency response with the exact delays `e^{−jωT}`:
///
/// ```text
///  z = G11 w + G12 Δ_u u,   y = Δ_y (G21 w + G22 Δ_u u),   u = K y
///  ⇒  z = [G11 + G12 Δ_u (I − K Δ_y G22 Δ_u)⁻¹ K Δ_y G21] w
/// ```
///
/// with `Δ_u`, `Δ_y` diagonal: `e^{−jωT_ms}` on the remote command, `e^{−jωT_sm}` on the remote
/// measurements, 1 elsewhere. With no delay this is the frequency response of [`closed_loop`].
#[derive(Clone, Debug)]
pub struct ExactLoop {
    plant: ResponseEvaluator,
    k: ResponseEvaluator,
    remote_u: Vec<bool>,
    remote_y: Vec<bool>,
}

impl ExactLoop {
    /// From an open loop and a continuous controller.
    pub fn new(ol: &OpenLoop, k: &Ss) -> Result<Self> {
        ol.check_controller(k)?;
        Ok(Self {
            plant: ResponseEvaluator::new(&ol.plant)?,
            k: ResponseEvaluator::new(k)?,
            remote_u: ol.remote_u.clone(),
            remote_y: ol.remote_y.clone(),
        })
    }

    /// `z/w` at `w_rad_s`: [`OUTPUTS`] × [`EXOGENOUS`].
    pub fn response(&mut self, delays: &Delays, w_rad_s: f64) -> Result<DMatrix<Complex64>> {
        let g = self.plant.eval(w_rad_s)?;
        let kk = self.k.eval(w_rad_s)?;
        let (ne, no) = (EXOGENOUS.len(), OUTPUTS.len());
        let (nu, ny) = (self.remote_u.len(), self.remote_y.len());
        let du = phase_factors(&self.remote_u, delays.master_to_slave_s, w_rad_s);
        let dy = phase_factors(&self.remote_y, delays.slave_to_master_s, w_rad_s);
        let g11 = g.view((0, 0), (no, ne)).into_owned();
        // G12 Δ_u, Δ_y G21, Δ_y G22 Δ_u.
        let g12 = DMatrix::from_fn(no, nu, |i, j| g[(i, ne + j)] * du[j]);
        let g21 = DMatrix::from_fn(ny, ne, |i, j| dy[i] * g[(no + i, j)]);
        let g22 = DMatrix::from_fn(ny, nu, |i, j| dy[i] * g[(no + i, ne + j)] * du[j]);
        let lhs = DMatrix::identity(nu, nu) - &kk * &g22;
        let rhs = &kk * &g21;
        let u = lhs.lu().solve(&rhs).ok_or_else(|| {
            SynthError::Singular(format!(
                "return difference I − K G22 at ω = {w_rad_s} rad/s (closed-loop pole on the axis)"
            ))
        })?;
        Ok(g11 + g12 * u)
    }
}

/// `e^{−jωT}` where `mask` is set, 1 elsewhere.
pub(crate) fn phase_factors(mask: &[bool], delay_s: f64, w_rad_s: f64) -> Vec<Complex64> {
    let d = Complex64::from_polar(1.0, -w_rad_s * delay_s);
    mask.iter()
        .map(|&r| if r { d } else { Complex64::new(1.0, 0.0) })
        .collect()
}
