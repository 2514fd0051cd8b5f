//! A design as a controller file (the protocol crate's format) and back: plain matrix data is
//! all the two crates share.

use std::time::{SystemTime, UNIX_EPOCH};

use nalgebra::DMatrix;
use teleop_protocol::controller_file::{
    ControllerFile, Provenance, StateSpaceMatrices, FORMAT_VERSION,
};

use crate::error::{Result, SynthError};
use crate::{DSs, Ss};

use super::Design;

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

fn matrices<T: crate::TimeDomain>(s: &crate::StateSpace<T>) -> StateSpaceMatrices {
    StateSpaceMatrices {
        a: rows(s.a()),
        b: rows(s.b()),
        c: rows(s.c()),
        d: rows(s.d()),
    }
}

fn matrix(name: &str, r: &[Vec<f64>], nrows: usize, ncols: usize) -> Result<DMatrix<f64>> {
    if r.len() != nrows || r.iter().any(|row| row.len() != ncols) {
        return Err(SynthError::Parse(format!(
            "controller file: {name} must be {nrows}×{ncols}"
        )));
    }
    Ok(DMatrix::from_fn(nrows, ncols, |i, j| r[i][j]))
}

fn system_parts(
    name: &str,
    m: &StateSpaceMatrices,
    p: usize,
    q: usize,
) -> Result<[DMatrix<f64>; 4]> {
    let n = m.nstates();
    Ok([
        matrix(&format!("{name}.a"), &m.a, n, n)?,
        matrix(&format!("{name}.b"), &m.b, n, q)?,
        matrix(&format!("{name}.c"), &m.c, p, n)?,
        matrix(&format!("{name}.d"), &m.d, p, q)?,
    ])
}

/// Strip the measurement decoration of the plant's names (`x_m_meas` → `x_m`).
fn signal_name(n: &str) -> String {
    n.trim_end_matches("_meas").to_string()
}

/// The controller file of a design, sealed (validated and hashed). `source` is
/// `preset:<name>` or `config:<path>`.
pub fn controller_file(design: &Design, source: &str, axes: u32) -> Result<ControllerFile> {
    let created_unix_s = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let delay = design.plant.delay_master_to_slave;
    let mut file = ControllerFile {
        format_version: FORMAT_VERSION,
        content_hash: String::new(),
        ts_s: design.discrete.ts_s(),
        gamma: design.gamma,
        beta: design.beta.backed_off_beta,
        design_delay_s: delay.delay_s,
        pade_order: u32::try_from(delay.pade_order).unwrap_or(u32::MAX),
        n_p: design.plant.n_p,
        n_f: design.plant.n_f,
        axes,
        inputs: design
            .plant
            .y_names
            .iter()
            .map(|n| signal_name(n))
            .collect(),
        outputs: design.plant.u_names.clone(),
        provenance: Provenance {
            source: source.to_string(),
            tool_version: format!("teleop-synth {}", env!("CARGO_PKG_VERSION")),
            created_unix_s,
        },
        continuous: matrices(&design.controller),
        discrete: matrices(&design.discrete),
    };
    file.seal().map_err(|e| SynthError::Parse(e.to_string()))?;
    Ok(file)
}

/// The continuous and discrete controllers held by a (validated) controller file.
pub fn controllers(file: &ControllerFile) -> Result<(Ss, DSs)> {
    let (p, q) = (file.outputs.len(), file.inputs.len());
    let [a, b, c, d] = system_parts("continuous", &file.continuous, p, q)?;
    let cont = Ss::new(a, b, c, d)?;
    let [a, b, c, d] = system_parts("discrete", &file.discrete, p, q)?;
    let disc = DSs::new_discrete(a, b, c, d, file.ts_s)?;
    Ok((cont, disc))
}
