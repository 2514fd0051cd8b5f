//! The generalized plant of H∞ output-feedback synthesis, split into its w/u/z/y blocks
//! (Doyle, Glover, Khargonekar & Francis 1989, eq. (1); Zhou, Doyle & Glover 1996, §14.1):
//!
//! ```text
//!              ┌──────────────────────┐
//!   w (m1) ───►│  A  │  B1    B2      │───► z (p1)   errors to keep small
//!              │─────┼──────────────  │
//!   u (m2) ───►│  C1 │  D11   D12     │
//!              │  C2 │  D21   D22     │───► y (p2)   measurements
//!              └──────────────────────┘
//!                  ▲                 │
//!                  │    u = K y      │
//!                  └──────[ K ]◄─────┘
//! ```
//!
//! Inputs are ordered `[w; u]` and outputs `[z; y]`: the last `ncon` inputs are the controls
//! `u` and the last `nmeas` outputs the measurements `y`, as in SLICOT SB10FD and MATLAB.

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::Ss;

/// A continuous plant with its inputs split `[w; u]` and outputs `[z; y]`.
#[derive(Clone, Debug)]
pub struct PartitionedPlant {
    /// State matrix, n×n.
    pub a: DMatrix<f64>,
    /// Disturbance input matrix, n×m1.
    pub b1: DMatrix<f64>,
    /// Control input matrix, n×m2.
    pub b2: DMatrix<f64>,
    /// Error output matrix, p1×n.
    pub c1: DMatrix<f64>,
    /// Measurement output matrix, p2×n.
    pub c2: DMatrix<f64>,
    /// w → z feedthrough, p1×m1.
    pub d11: DMatrix<f64>,
    /// u → z feedthrough, p1×m2.
    pub d12: DMatrix<f64>,
    /// w → y feedthrough, p2×m1.
    pub d21: DMatrix<f64>,
    /// u → y feedthrough, p2×m2.
    pub d22: DMatrix<f64>,
}

impl PartitionedPlant {
    /// Split `plant` with its last `ncon` inputs as `u` and its last `nmeas` outputs as `y`.
    ///
    /// Requires at least one disturbance, one error, one measurement and one control, and
    /// `m1 ≥ p2`, `p1 ≥ m2` (otherwise D21 cannot have full row rank nor D12 full column rank).
    pub fn new(plant: &Ss, nmeas: usize, ncon: usize) -> Result<Self> {
        let (p, m) = (plant.noutputs(), plant.ninputs());
        if ncon == 0 || nmeas == 0 {
            return Err(NumericsError::InvalidArgument(format!(
                "H∞ synthesis needs ncon ≥ 1 and nmeas ≥ 1, got ncon = {ncon}, nmeas = {nmeas}"
            )));
        }
        if ncon >= m || nmeas >= p {
            return Err(NumericsError::Dimension(format!(
                "plant has {m} inputs and {p} outputs: need ncon = {ncon} < {m} and \
                 nmeas = {nmeas} < {p} so that w and z are not empty"
            )));
        }
        let (m1, p1) = (m - ncon, p - nmeas);
        let (a, b, c, d) = (plant.a(), plant.b(), plant.c(), plant.d());
        Ok(Self {
            a: a.clone(),
            b1: b.columns(0, m1).into_owned(),
            b2: b.columns(m1, ncon).into_owned(),
            c1: c.rows(0, p1).into_owned(),
            c2: c.rows(p1, nmeas).into_owned(),
            d11: d.view((0, 0), (p1, m1)).into_owned(),
            d12: d.view((0, m1), (p1, ncon)).into_owned(),
            d21: d.view((p1, 0), (nmeas, m1)).into_owned(),
            d22: d.view((p1, m1), (nmeas, ncon)).into_owned(),
        })
    }

    /// Number of states n.
    pub fn n(&self) -> usize {
        self.a.nrows()
    }
    /// Number of disturbances m1.
    pub fn m1(&self) -> usize {
        self.b1.ncols()
    }
    /// Number of controls m2.
    pub fn m2(&self) -> usize {
        self.b2.ncols()
    }
    /// Number of errors p1.
    pub fn p1(&self) -> usize {
        self.c1.nrows()
    }
    /// Number of measurements p2.
    pub fn p2(&self) -> usize {
        self.c2.nrows()
    }

    /// `B = [B1 B2]`.
    pub fn b(&self) -> DMatrix<f64> {
        hcat(&self.b1, &self.b2)
    }
    /// `C = [C1; C2]`.
    pub fn c(&self) -> DMatrix<f64> {
        vcat(&self.c1, &self.c2)
    }
    /// `D = [D11 D12; D21 D22]`.
    pub fn d(&self) -> DMatrix<f64> {
        vcat(&hcat(&self.d11, &self.d12), &hcat(&self.d21, &self.d22))
    }

    /// The plant as one state-space system (inputs `[w; u]`, outputs `[z; y]`).
    pub fn to_ss(&self) -> Result<Ss> {
        Ss::new(self.a.clone(), self.b(), self.c(), self.d())
    }
}

/// `[a b]` (same number of rows).
pub(crate) fn hcat(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(a.nrows(), a.ncols() + b.ncols());
    out.columns_mut(0, a.ncols()).copy_from(a);
    out.columns_mut(a.ncols(), b.ncols()).copy_from(b);
    out
}

/// `[a; b]` (same number of columns).
pub(crate) fn vcat(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(a.nrows() + b.nrows(), a.ncols());
    out.rows_mut(0, a.nrows()).copy_from(a);
    out.rows_mut(a.nrows(), b.nrows()).copy_from(b);
    out
}
