//! The controllers the loop runs, one per axis, behind `teleop_synth::control::Controller`:
//! the H∞ state-space controller of a controller file, and the baselines on the same
//! runtime — the ideal law of the paper's eq. (5), a position–position PD, and that PD with
//! time-domain passivity (TDPA: the observers and controllers are the sites' own, at each
//! device port, `teleop_site::tdpa`; the law here is the PD's).
//!
//! The controller file names its inputs and outputs (`y = [f̃_h?, f̃_e?, x̃_m, x̃_s]`,
//! `u = [f_ma, f_sa]`, DESIGN.md's convention `u = K y`); [`SignalLayout`] maps them to the
//! measurements, so a controller designed with force sensing runs unchanged.

use anyhow::{anyhow, bail, Context, Result};
use nalgebra::DMatrix;
use teleop_protocol::controller_file::{ControllerFile, StateSpaceMatrices};
use teleop_synth::control::{Controller, IdealLaw, PositionPd, StateSpaceController};
use teleop_synth::discretize::tustin::tustin;
use teleop_synth::sim::layout::Measurement;
use teleop_synth::sim::{Scenario, SignalLayout};
use teleop_synth::{DSs, Ss};

use crate::device::MasterSample;

/// Which control law runs.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// The H∞ controller of the controller file (or designed from the preset).
    Hinf,
    /// The ideal law of eq. (5): needs f_h and f_e; no kinematic correspondence.
    Ideal,
    /// Position–position PD coupling.
    Pd,
    /// The same PD with time-domain passivity at both device ports (`teleop_site::tdpa`):
    /// each site's passivity observer and controller keep the network between the devices
    /// passive, whatever the delay.
    Tdpa,
}

/// Gains of the position–position PD baseline.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PdGains {
    /// Stiffness on the slave-side position error, N/m.
    pub kp_n_per_m: f64,
    /// Damping on its derivative, N·s/m.
    pub kd_n_s_per_m: f64,
    /// Cutoff of the derivative filter, rad/s.
    pub cutoff_rad_s: f64,
}

impl Default for PdGains {
    /// The gains the simulator's tests use with the paper's devices.
    fn default() -> Self {
        Self {
            kp_n_per_m: 300.0,
            kd_n_s_per_m: 5.0,
            cutoff_rad_s: 200.0,
        }
    }
}

/// Makes one axis's controller.
type MakeController = dyn Fn() -> Result<Box<dyn Controller>>;

/// What the loop needs to know about the running controller (for logs, metadata, reports).
#[derive(Clone, Debug, serde::Serialize)]
pub struct ControllerInfo {
    /// Kind.
    pub kind: ControllerKind,
    /// Name (the law, or the file's provenance).
    pub name: String,
    /// Content hash of the controller file (empty for the baselines without one).
    pub content_hash: String,
    /// Motion scaling n_p.
    pub n_p: f64,
    /// Force scaling n_f.
    pub n_f: f64,
    /// Controller order (states).
    pub order: usize,
    /// Input signal names, in order.
    pub inputs: Vec<String>,
    /// Design delay, s (H∞ only).
    pub design_delay_s: f64,
}

/// One controller per axis with its signal layout and scratch vectors (no allocation per step).
#[derive(Debug)]
pub struct ControllerBank {
    info: ControllerInfo,
    per_axis: Vec<Box<dyn Controller>>,
    layout: SignalLayout,
    y: Vec<f64>,
    u: Vec<f64>,
}

fn matrix(field: &str, rows: &[Vec<f64>], nrows: usize, ncols: usize) -> Result<DMatrix<f64>> {
    if rows.len() != nrows || rows.iter().any(|r| r.len() != ncols) {
        bail!("controller file: {field} is not {nrows}×{ncols}");
    }
    Ok(DMatrix::from_fn(nrows, ncols, |i, j| rows[i][j]))
}

fn parts(prefix: &str, m: &StateSpaceMatrices, p: usize, q: usize) -> Result<[DMatrix<f64>; 4]> {
    let n = m.nstates();
    Ok([
        matrix(&format!("{prefix}.a"), &m.a, n, n)?,
        matrix(&format!("{prefix}.b"), &m.b, n, q)?,
        matrix(&format!("{prefix}.c"), &m.c, p, n)?,
        matrix(&format!("{prefix}.d"), &m.d, p, q)?,
    ])
}

/// The discrete controller of `file` at `ts_s`: its `[discrete]` section when it was made for
/// `ts_s`, otherwise the Tustin discretization of `[continuous]` at `ts_s` (and a note why).
pub fn discrete_system(file: &ControllerFile, ts_s: f64) -> Result<(DSs, Option<String>)> {
    let (p, q) = (file.outputs.len(), file.inputs.len());
    if (file.ts_s - ts_s).abs() <= 1e-12 * ts_s.max(1e-12) {
        let [a, b, c, d] = parts("discrete", &file.discrete, p, q)?;
        return Ok((DSs::new_discrete(a, b, c, d, ts_s)?, None));
    }
    let [a, b, c, d] = parts("continuous", &file.continuous, p, q)?;
    let sys = tustin(&Ss::new(a, b, c, d)?, ts_s, None)
        .context("discretizing the file's continuous controller at --ts")?;
    let note = format!(
        "controller file is for ts_s = {} s; re-discretized its continuous controller (Tustin) at {} s",
        file.ts_s, ts_s
    );
    Ok((sys, Some(note)))
}

/// Build `kind` for `axes` axes. `file` is needed for H∞ and supplies n_p and n_f to the
/// baselines when present (otherwise the paper's 10 and 40); `scenario` gives the mass ratio
/// the ideal law needs.
pub fn build(
    kind: ControllerKind,
    file: Option<&ControllerFile>,
    scenario: &Scenario,
    axes: usize,
    ts_s: f64,
    pd: PdGains,
) -> Result<(ControllerBank, Option<String>)> {
    let (n_p, n_f) = file.map_or((10.0, 40.0), |f| (f.n_p, f.n_f));
    let mut note = None;
    let (layout, info, make) = match kind {
        ControllerKind::Hinf => {
            let (parts, n) = hinf_parts(file, ts_s, n_p, n_f)?;
            note = n;
            parts
        }
        ControllerKind::Ideal => {
            let n_m = scenario.master.mass_kg / scenario.slave.mass_kg;
            let law = IdealLaw::new(n_f, n_p, n_m)?;
            let layout = SignalLayout::from_names(
                &["f_h".to_owned(), "f_e".to_owned()],
                &["f_ma".to_owned(), "f_sa".to_owned()],
            )?;
            let info = baseline_info(kind, "ideal law (eq. 5)", file, n_p, n_f, &["f_h", "f_e"]);
            let make: Box<MakeController> =
                Box::new(move || Ok(Box::new(law.clone()) as Box<dyn Controller>));
            (layout, info, make)
        }
        ControllerKind::Pd | ControllerKind::Tdpa => {
            let law = PositionPd::new(
                pd.kp_n_per_m,
                pd.kd_n_s_per_m,
                n_p,
                n_f,
                ts_s,
                pd.cutoff_rad_s,
            )?;
            let name = if kind == ControllerKind::Tdpa {
                "position-position PD with time-domain passivity"
            } else {
                "position-position PD"
            };
            let info = baseline_info(kind, name, file, n_p, n_f, &["x_m", "x_s"]);
            let make: Box<MakeController> =
                Box::new(move || Ok(Box::new(law.clone()) as Box<dyn Controller>));
            (SignalLayout::positions_only(), info, make)
        }
    };
    let per_axis = (0..axes).map(|_| make()).collect::<Result<Vec<_>>>()?;
    if let Some(k) = per_axis.first() {
        if k.ninputs() != layout.inputs.len() || k.noutputs() != layout.noutputs {
            bail!(
                "controller is {}×{} (outputs×inputs) but its signals say {}×{}",
                k.noutputs(),
                k.ninputs(),
                layout.noutputs,
                layout.inputs.len()
            );
        }
    }
    let bank = ControllerBank {
        y: vec![0.0; layout.inputs.len()],
        u: vec![0.0; layout.noutputs],
        info,
        per_axis,
        layout,
    };
    Ok((bank, note))
}

/// The parts of an H∞ bank: layout, info and maker, and a note when re-discretized.
type Parts = (SignalLayout, ControllerInfo, Box<MakeController>);

fn hinf_parts(
    file: Option<&ControllerFile>,
    ts_s: f64,
    n_p: f64,
    n_f: f64,
) -> Result<(Parts, Option<String>)> {
    let file = file.ok_or_else(|| {
        anyhow!("--controller-kind hinf needs --controller FILE or --preset NAME")
    })?;
    let layout = SignalLayout::from_names(&file.inputs, &file.outputs)?;
    let (sys, note) = discrete_system(file, ts_s)?;
    let info = ControllerInfo {
        kind: ControllerKind::Hinf,
        name: format!("H∞ ({})", file.provenance.source),
        content_hash: file.content_hash.clone(),
        n_p,
        n_f,
        order: sys.nstates(),
        inputs: file.inputs.clone(),
        design_delay_s: file.design_delay_s,
    };
    let name = info.name.clone();
    let make: Box<MakeController> = Box::new(move || {
        Ok(Box::new(StateSpaceController::new(name.clone(), sys.clone())) as Box<dyn Controller>)
    });
    Ok(((layout, info, make), note))
}

fn baseline_info(
    kind: ControllerKind,
    name: &str,
    file: Option<&ControllerFile>,
    n_p: f64,
    n_f: f64,
    inputs: &[&str],
) -> ControllerInfo {
    ControllerInfo {
        kind,
        name: name.to_owned(),
        content_hash: file.map(|f| f.content_hash.clone()).unwrap_or_default(),
        n_p,
        n_f,
        order: 0,
        inputs: inputs.iter().map(|s| (*s).to_owned()).collect(),
        design_delay_s: 0.0,
    }
}

impl ControllerBank {
    /// What runs.
    pub fn info(&self) -> &ControllerInfo {
        &self.info
    }

    /// Number of axes.
    pub fn axes(&self) -> usize {
        self.per_axis.len()
    }

    /// Return every axis's controller to its initial state (before engaging).
    pub fn reset(&mut self) {
        for k in &mut self.per_axis {
            k.reset();
        }
    }

    /// One period of axis `axis`: local sample, the slave's `x_s` and `f_e` from the newest
    /// state; returns `(f_ma, f_sa)` before limits.
    pub fn step(
        &mut self,
        axis: usize,
        local: &MasterSample,
        x_s: f64,
        f_e: f64,
    ) -> Result<(f64, f64)> {
        for (yi, m) in self.y.iter_mut().zip(&self.layout.inputs) {
            *yi = match m {
                Measurement::MasterPosition => local.x_m,
                Measurement::HandForce => local.f_h,
                Measurement::SlavePosition => x_s,
                Measurement::EnvironmentForce => f_e,
            };
        }
        let k = self
            .per_axis
            .get_mut(axis)
            .ok_or_else(|| anyhow!("axis {axis} out of range"))?;
        k.step(&self.y, &mut self.u)?;
        let get = |i: usize| self.u.get(i).copied().unwrap_or(0.0);
        Ok((get(self.layout.f_ma), get(self.layout.f_sa)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn baselines_build_and_follow_their_laws() {
        let sc = Scenario::free_then_wall();
        let (mut ideal, _) = build(
            ControllerKind::Ideal,
            None,
            &sc,
            2,
            1e-3,
            PdGains::default(),
        )
        .unwrap();
        let local = MasterSample {
            x_m: 0.0,
            v_m: 0.0,
            f_h: 1.0,
        };
        let (f_ma, f_sa) = ideal.step(1, &local, 0.0, -0.5).unwrap();
        assert_eq!(f_ma, -20.0);
        // f_sa = (f_h + (n_f − n_m n_p) f_e) / (n_m n_p) with n_m = 4, n_p = 10, n_f = 40.
        assert!((f_sa - 1.0 / 40.0).abs() < 1e-12);
        let (mut pd, _) =
            build(ControllerKind::Pd, None, &sc, 1, 1e-3, PdGains::default()).unwrap();
        let local = MasterSample { x_m: 0.01, ..local };
        let (f_ma, f_sa) = pd.step(0, &local, 0.0, 0.0).unwrap();
        assert!((f_sa - 0.3).abs() < 1e-12 && (f_ma + 12.0).abs() < 1e-12);
        assert!(pd.step(1, &local, 0.0, 0.0).is_err());
        assert!(build(ControllerKind::Hinf, None, &sc, 1, 1e-3, PdGains::default()).is_err());
    }
}
