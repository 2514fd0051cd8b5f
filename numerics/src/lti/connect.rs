//! Named-signal interconnection of state-space blocks, in the spirit of MATLAB `connect` and
//! `sysic` (Robust Control Toolbox): blocks read and write signals by name, summing junctions
//! combine signals, and `build` closes the whole static interconnection at once.
//!
//! Method (MATLAB `connect` semantics; the algebra is Zhou, Doyle & Glover, *Robust and Optimal
//! Control*, 1996, §3.6 and §10.1 on well-posedness): all blocks are appended into one block-
//! diagonal system `ẋ = Ax + Bu_b, y_b = Cx + Du_b`. Every block input reads one signal, which is
//! either a block output or an external input, so `u_b = M y_b + N w` with 0/1 matrices `M`, `N`;
//! likewise the external outputs `z = P y_b + Q w`. Eliminating the algebraic loop,
//! `(I − DM) y_b = Cx + DNw`, needs `I − DM` invertible (the interconnection is well posed); then
//!
//! ```text
//!   A_cl = A + B M E C,   B_cl = B (M E D N + N),   C_cl = P E C,   D_cl = P E D N + Q,
//!   E = (I − D M)⁻¹.
//! ```
//!
//! ```text
//! let mut net = Connection::<Continuous>::new();
//! net.block("P_m", &pm, &["f_m_total"], &["x_m"])?;
//! net.sum("f_m_total", &[("f_h", 1.0), ("f_ma", 1.0)])?;
//! net.gain("z1", 2.0, "x_m")?;
//! let sys = net.build(&["f_h", "f_ma"], &["x_m", "z1"])?;
//! ```
//!
//! Blocks that feed no external output stay in the result as unobservable states; call
//! [`crate::lti::minreal::minreal`] to remove them.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::linalg::balance::balance_scaling;
use crate::linalg::svd::singular_values;
use crate::lti::interconnect::WELL_POSED_RCOND;
use crate::lti::minreal::range_basis;
use crate::types::{StateSpace, TimeDomain};

/// Components of a loop's null vector at least this fraction of its largest one name the
/// signals of a loop that is not well posed.
const LOOP_SIGNAL_FRACTION: f64 = 1e-6;

/// One block (dynamic system, sum or gain) with the signals it reads and writes.
#[derive(Clone, Debug)]
struct Node {
    /// For messages: `block 'P_m'`, `sum 'f_m_total'`, `gain 'z1'`.
    label: String,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    inputs: Vec<String>,
    outputs: Vec<String>,
}

/// Where a signal comes from.
#[derive(Clone, Copy, Debug)]
enum Source {
    /// Index into the stacked block outputs `y_b`.
    BlockOutput(usize),
    /// Index into the external inputs `w`.
    External(usize),
}

/// A named-signal interconnection under construction. See the module documentation.
///
/// Rules: every signal is driven exactly once, by a block output or as an external input; any
/// number of block inputs may read it; external outputs may name any signal, external inputs
/// included. Registration errors (duplicate block name, wrong number of names, a signal driven
/// twice) are returned at once by [`Connection::block`]/[`Connection::sum`]; the others by
/// [`Connection::build`]. All are [`NumericsError::Interconnection`] naming the block or signal.
#[derive(Clone, Debug)]
pub struct Connection<T: TimeDomain> {
    nodes: Vec<Node>,
    block_names: BTreeSet<String>,
    /// Signal → label of the node that drives it.
    drivers: BTreeMap<String, String>,
    /// Fixed by the first dynamic block, or given to [`Connection::with_domain`].
    domain: Option<T>,
}

impl<T: TimeDomain> Default for Connection<T> {
    fn default() -> Self {
        Self::new()
    }
}

fn check_name(kind: &str, name: &str) -> Result<()> {
    if name.is_empty() {
        return Err(NumericsError::Interconnection(format!(
            "{kind} name must not be empty"
        )));
    }
    Ok(())
}

impl<T: TimeDomain> Connection<T> {
    /// An empty interconnection; the time domain is taken from the first block.
    pub fn new() -> Self {
        Self {
            nodes: Vec::new(),
            block_names: BTreeSet::new(),
            drivers: BTreeMap::new(),
            domain: None,
        }
    }

    /// An empty interconnection in the given time domain (needed when it has only sums and gains).
    pub fn with_domain(domain: T) -> Self {
        Self {
            domain: Some(domain),
            ..Self::new()
        }
    }

    /// Add the system `sys` as block `name`, reading its inputs from the signals `inputs` and
    /// driving the signals `outputs` (one name per input and output, in order).
    pub fn block(
        &mut self,
        name: &str,
        sys: &StateSpace<T>,
        inputs: &[&str],
        outputs: &[&str],
    ) -> Result<()> {
        check_name("block", name)?;
        if self.block_names.contains(name) {
            return Err(NumericsError::Interconnection(format!(
                "duplicate block name '{name}'"
            )));
        }
        if inputs.len() != sys.ninputs() || outputs.len() != sys.noutputs() {
            return Err(NumericsError::Interconnection(format!(
                "block '{name}' has {} inputs and {} outputs, but {} input names and {} output \
                 names were given",
                sys.ninputs(),
                sys.noutputs(),
                inputs.len(),
                outputs.len()
            )));
        }
        if let Some(domain) = self.domain {
            domain.check_compatible(&sys.domain())?;
        }
        let label = format!("block '{name}'");
        self.add_node(
            label,
            [sys.a(), sys.b(), sys.c(), sys.d()].map(Clone::clone),
            inputs,
            outputs,
        )?;
        self.block_names.insert(name.to_owned());
        self.domain = Some(sys.domain());
        Ok(())
    }

    /// A summing junction: signal `output` = Σ gain·signal over `terms`.
    pub fn sum(&mut self, output: &str, terms: &[(&str, f64)]) -> Result<()> {
        self.static_node(format!("sum '{output}'"), output, terms)
    }

    /// A static gain: signal `output` = `k`·`input`.
    pub fn gain(&mut self, output: &str, k: f64, input: &str) -> Result<()> {
        self.static_node(format!("gain '{output}'"), output, &[(input, k)])
    }

    /// A static one-output node `output = Σ gain·signal`.
    fn static_node(&mut self, label: String, output: &str, terms: &[(&str, f64)]) -> Result<()> {
        if terms.is_empty() {
            return Err(NumericsError::Interconnection(format!(
                "{label} has no terms"
            )));
        }
        if let Some((s, g)) = terms.iter().find(|(_, g)| !g.is_finite()) {
            return Err(NumericsError::NonFinite(format!(
                "{label}: gain {g} on signal '{s}'"
            )));
        }
        let k = terms.len();
        let d = DMatrix::from_fn(1, k, |_, j| terms[j].1);
        let names: Vec<&str> = terms.iter().map(|(s, _)| *s).collect();
        let parts = [
            DMatrix::zeros(0, 0),
            DMatrix::zeros(0, k),
            DMatrix::zeros(1, 0),
            d,
        ];
        self.add_node(label, parts, &names, &[output])
    }

    /// Register a node after checking that its output signals are not driven yet.
    fn add_node(
        &mut self,
        label: String,
        [a, b, c, d]: [DMatrix<f64>; 4],
        inputs: &[&str],
        outputs: &[&str],
    ) -> Result<()> {
        for s in inputs {
            check_name("signal", s)?;
        }
        for (i, s) in outputs.iter().enumerate() {
            check_name("signal", s)?;
            let earlier = self
                .drivers
                .get(*s)
                .cloned()
                .or_else(|| outputs[..i].contains(s).then(|| label.clone()));
            if let Some(other) = earlier {
                return Err(NumericsError::Interconnection(format!(
                    "signal '{s}' is driven twice: by {other} and by {label}"
                )));
            }
        }
        for s in outputs {
            self.drivers.insert((*s).to_owned(), label.clone());
        }
        self.nodes.push(Node {
            label,
            a,
            b,
            c,
            d,
            inputs: inputs.iter().map(|s| (*s).to_owned()).collect(),
            outputs: outputs.iter().map(|s| (*s).to_owned()).collect(),
        });
        Ok(())
    }

    /// The interconnected system from the external inputs `inputs` to the external outputs
    /// `outputs` (in the given orders). Its states are those of the blocks, in the order the
    /// blocks were added.
    pub fn build(&self, inputs: &[&str], outputs: &[&str]) -> Result<StateSpace<T>> {
        let domain = self.domain.ok_or_else(|| {
            NumericsError::Interconnection(
                "no block fixes the time domain; create the connection with \
                 Connection::with_domain"
                    .into(),
            )
        })?;
        let sources = self.sources(inputs)?;
        let resolve = |s: &str, reader: &str| {
            sources.get(s).copied().ok_or_else(|| {
                NumericsError::Interconnection(format!(
                    "signal '{s}' {reader} is not driven: no block output produces it and it is \
                     not an external input"
                ))
            })
        };
        let (a, b, c, d) = self.appended();
        let (mu, py, nw) = (d.ncols(), d.nrows(), inputs.len());

        // u_b = M y_b + N w.
        let mut m = DMatrix::zeros(mu, py);
        let mut n = DMatrix::zeros(mu, nw);
        let mut row = 0;
        for node in &self.nodes {
            for s in &node.inputs {
                match resolve(s, &format!("read by {}", node.label))? {
                    Source::BlockOutput(j) => m[(row, j)] = 1.0,
                    Source::External(k) => n[(row, k)] = 1.0,
                }
                row += 1;
            }
        }
        // z = P y_b + Q w.
        let mut p = DMatrix::zeros(outputs.len(), py);
        let mut q = DMatrix::zeros(outputs.len(), nw);
        for (i, s) in outputs.iter().enumerate() {
            match resolve(s, "named as an external output") {
                Ok(Source::BlockOutput(j)) => p[(i, j)] = 1.0,
                Ok(Source::External(k)) => q[(i, k)] = 1.0,
                Err(_) => {
                    return Err(NumericsError::Interconnection(format!(
                        "unknown external output '{s}': no block output or external input has \
                         that name"
                    )))
                }
            }
        }

        let e = self.loop_inverse(&d, &m)?;
        let me = &m * &e;
        let a_cl = &a + &b * &me * &c;
        let b_cl = &b * (&me * &d * &n + &n);
        let c_cl = &p * &e * &c;
        let d_cl = &p * &e * &d * &n + &q;
        StateSpace::with_domain(a_cl, b_cl, c_cl, d_cl, domain)
    }

    /// Map every signal to its source, after checking the external inputs.
    fn sources(&self, inputs: &[&str]) -> Result<BTreeMap<String, Source>> {
        let mut sources = BTreeMap::new();
        let mut offset = 0;
        for node in &self.nodes {
            for (i, s) in node.outputs.iter().enumerate() {
                sources.insert(s.clone(), Source::BlockOutput(offset + i));
            }
            offset += node.outputs.len();
        }
        for (k, s) in inputs.iter().enumerate() {
            check_name("external input", s)?;
            if let Some(label) = self.drivers.get(*s) {
                return Err(NumericsError::Interconnection(format!(
                    "signal '{s}' is driven twice: by {label} and as an external input"
                )));
            }
            if sources
                .insert((*s).to_owned(), Source::External(k))
                .is_some()
            {
                return Err(NumericsError::Interconnection(format!(
                    "signal '{s}' is driven twice: listed twice as an external input"
                )));
            }
        }
        Ok(sources)
    }

    /// All nodes appended block-diagonally: `(A, B, C, D)`.
    fn appended(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let (n, m, p) = self.nodes.iter().fold((0, 0, 0), |(n, m, p), nd| {
            (n + nd.a.nrows(), m + nd.d.ncols(), p + nd.d.nrows())
        });
        let mut a = DMatrix::zeros(n, n);
        let mut b = DMatrix::zeros(n, m);
        let mut c = DMatrix::zeros(p, n);
        let mut d = DMatrix::zeros(p, m);
        let (mut i, mut j, mut k) = (0, 0, 0);
        for nd in &self.nodes {
            let (ni, mi, pi) = (nd.a.nrows(), nd.d.ncols(), nd.d.nrows());
            a.view_mut((i, i), (ni, ni)).copy_from(&nd.a);
            b.view_mut((i, j), (ni, mi)).copy_from(&nd.b);
            c.view_mut((k, i), (pi, ni)).copy_from(&nd.c);
            d.view_mut((k, j), (pi, mi)).copy_from(&nd.d);
            i += ni;
            j += mi;
            k += pi;
        }
        (a, b, c, d)
    }

    /// `(I − D M)⁻¹`, or an error naming the signals of the ill-posed algebraic loop.
    ///
    /// Well-posedness must not depend on the signals' units, and a change of units is a
    /// diagonal similarity of the loop matrix; so the conditioning is judged on the balanced
    /// `F_b = S⁻¹ (I − D M) S` ([`balance_scaling`], exact powers of two). Unbalanced, a loop
    /// that is nilpotent but carries large gains (a 10⁻¹¹ controller feedthrough closing a
    /// path through a 10⁴ N/m stiffness) has σ_min/σ_max ≈ 10⁻¹⁵ while det = 1, and was
    /// wrongly called ill posed; balanced, its condition is that of the loop itself.
    fn loop_inverse(&self, d: &DMatrix<f64>, m: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        let py = d.nrows();
        let f = DMatrix::identity(py, py) - d * m;
        if py == 0 {
            return Ok(f);
        }
        let mut abs = f.abs();
        abs.fill_diagonal(0.0);
        let scale = balance_scaling(&abs);
        let fb = DMatrix::from_fn(py, py, |i, j| f[(i, j)] * scale[j] / scale[i]);
        let s = singular_values(&fb, "algebraic loop I − D·M")?;
        let rc = if s.max() > 0.0 {
            s.min() / s.max()
        } else {
            0.0
        };
        if rc >= WELL_POSED_RCOND {
            if let Some(inv_b) = fb.clone().try_inverse() {
                // F⁻¹ = S F_b⁻¹ S⁻¹.
                return Ok(DMatrix::from_fn(py, py, |i, j| {
                    inv_b[(i, j)] * scale[i] / scale[j]
                }));
            }
        }
        // A null vector of F_b is a nonzero (unit-free) y_b that the loop sustains with no input:
        // its support names the signals on the loop. The trailing columns of the pivoted QR
        // basis of F_bᵀ span that null space (the last column if the QR finds full rank).
        let (basis, rank) = range_basis(&fb.transpose(), WELL_POSED_RCOND * s.max());
        let v = basis.column(rank.min(py - 1));
        let big = v.amax();
        let all: Vec<&str> = self
            .nodes
            .iter()
            .flat_map(|nd| nd.outputs.iter().map(String::as_str))
            .collect();
        let names = v
            .iter()
            .zip(&all)
            .filter(|(x, _)| x.abs() >= LOOP_SIGNAL_FRACTION * big)
            .map(|(_, name)| format!("'{name}'"))
            .collect::<Vec<_>>()
            .join(", ");
        Err(NumericsError::Interconnection(format!(
            "algebraic loop through signals {names} is not well posed: I − D·M is singular \
             (reciprocal condition {rc:e})"
        )))
    }
}
