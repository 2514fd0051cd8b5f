//! State-space systems `ẋ = A x + B u, y = C x + D u` (continuous) or
//! `x⁺ = A x + B u, y = C x + D u` (discrete, with a sample time in seconds).
//!
//! The time domain is part of the type: a [`StateSpace<Continuous>`] cannot be stepped and a
//! [`StateSpace<Discrete>`] cannot be interconnected with a continuous one, because functions
//! that combine systems take the same `T` for both.

use nalgebra::{DMatrix, DVector};

use crate::error::{NumericsError, Result};

/// Marker for the time domain of a system.
pub trait TimeDomain: Copy + Clone + std::fmt::Debug + PartialEq + Send + Sync + 'static {
    /// Sample time in seconds, `None` for continuous time.
    fn sample_time_s(&self) -> Option<f64>;
    /// Check that two domains may be combined (same sample time).
    fn check_compatible(&self, other: &Self) -> Result<()>;
}

/// Continuous time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Continuous;

/// Discrete time with sample time `ts_s` seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Discrete {
    ts_s: f64,
}

impl Discrete {
    /// A discrete domain; `ts_s` must be finite and positive.
    pub fn new(ts_s: f64) -> Result<Self> {
        if !(ts_s.is_finite() && ts_s > 0.0) {
            return Err(NumericsError::InvalidArgument(format!(
                "sample time must be finite and > 0 s, got {ts_s}"
            )));
        }
        Ok(Self { ts_s })
    }

    /// Sample time in seconds.
    pub fn ts_s(&self) -> f64 {
        self.ts_s
    }
}

impl TimeDomain for Continuous {
    fn sample_time_s(&self) -> Option<f64> {
        None
    }
    fn check_compatible(&self, _other: &Self) -> Result<()> {
        Ok(())
    }
}

impl TimeDomain for Discrete {
    fn sample_time_s(&self) -> Option<f64> {
        Some(self.ts_s)
    }
    fn check_compatible(&self, other: &Self) -> Result<()> {
        let tol = 1e-12 * self.ts_s.abs().max(other.ts_s.abs());
        if (self.ts_s - other.ts_s).abs() > tol {
            return Err(NumericsError::InvalidArgument(format!(
                "cannot combine discrete systems with sample times {} s and {} s",
                self.ts_s, other.ts_s
            )));
        }
        Ok(())
    }
}

/// A state-space system in time domain `T`.
#[derive(Clone, Debug, PartialEq)]
pub struct StateSpace<T: TimeDomain> {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    domain: T,
}

/// Check that a matrix has the expected shape, naming it in the error.
pub(crate) fn check_shape(name: &str, m: &DMatrix<f64>, rows: usize, cols: usize) -> Result<()> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(NumericsError::Dimension(format!(
            "{name} must be {rows}×{cols}, got {}×{}",
            m.nrows(),
            m.ncols()
        )));
    }
    Ok(())
}

/// Check that every entry of a matrix is finite, naming it in the error.
pub(crate) fn check_finite(name: &str, m: &DMatrix<f64>) -> Result<()> {
    if let Some((k, v)) = m.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        let (i, j) = (k % m.nrows().max(1), k / m.nrows().max(1));
        return Err(NumericsError::NonFinite(format!("{name}[{i}][{j}] = {v}")));
    }
    Ok(())
}

impl<T: TimeDomain> StateSpace<T> {
    /// A system in domain `domain`; shapes and finiteness are validated. `d` fixes the number of
    /// outputs and inputs, so a static gain has `a` 0×0, `b` 0×m, `c` p×0.
    pub fn with_domain(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: DMatrix<f64>,
        d: DMatrix<f64>,
        domain: T,
    ) -> Result<Self> {
        let n = a.nrows();
        let (p, m) = d.shape();
        check_shape("A", &a, n, n)?;
        check_shape("B", &b, n, m)?;
        check_shape("C", &c, p, n)?;
        for (name, mat) in [("A", &a), ("B", &b), ("C", &c), ("D", &d)] {
            check_finite(name, mat)?;
        }
        Ok(Self { a, b, c, d, domain })
    }

    /// A static gain `y = D u` (no states).
    pub fn gain(d: DMatrix<f64>, domain: T) -> Result<Self> {
        let (p, m) = d.shape();
        Self::with_domain(
            DMatrix::zeros(0, 0),
            DMatrix::zeros(0, m),
            DMatrix::zeros(p, 0),
            d,
            domain,
        )
    }

    /// State matrix.
    pub fn a(&self) -> &DMatrix<f64> {
        &self.a
    }
    /// Input matrix.
    pub fn b(&self) -> &DMatrix<f64> {
        &self.b
    }
    /// Output matrix.
    pub fn c(&self) -> &DMatrix<f64> {
        &self.c
    }
    /// Feedthrough matrix.
    pub fn d(&self) -> &DMatrix<f64> {
        &self.d
    }
    /// The time domain.
    pub fn domain(&self) -> T {
        self.domain
    }
    /// Number of states n.
    pub fn nstates(&self) -> usize {
        self.a.nrows()
    }
    /// Number of inputs m.
    pub fn ninputs(&self) -> usize {
        self.d.ncols()
    }
    /// Number of outputs p.
    pub fn noutputs(&self) -> usize {
        self.d.nrows()
    }
    /// The four matrices, consuming the system.
    pub fn into_parts(self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        (self.a, self.b, self.c, self.d)
    }

    /// The subsystem from inputs `inputs` to outputs `outputs` (indices, in the given order).
    pub fn select(&self, outputs: &[usize], inputs: &[usize]) -> Result<Self> {
        let (p, m) = (self.noutputs(), self.ninputs());
        if let Some(&i) = outputs.iter().find(|&&i| i >= p) {
            return Err(NumericsError::Dimension(format!(
                "output index {i} out of range (p = {p})"
            )));
        }
        if let Some(&j) = inputs.iter().find(|&&j| j >= m) {
            return Err(NumericsError::Dimension(format!(
                "input index {j} out of range (m = {m})"
            )));
        }
        let b = self.b.select_columns(inputs);
        let c = self.c.select_rows(outputs);
        let d = self.d.select_rows(outputs).select_columns(inputs);
        Self::with_domain(self.a.clone(), b, c, d, self.domain)
    }

    /// A similarity transform `x = T z`: (T⁻¹AT, T⁻¹B, CT, D).
    pub fn transform(&self, t: &DMatrix<f64>) -> Result<Self> {
        let n = self.nstates();
        check_shape("transform", t, n, n)?;
        let ti = t
            .clone()
            .try_inverse()
            .ok_or_else(|| NumericsError::Singular("similarity transform".into()))?;
        Self::with_domain(
            &ti * &self.a * t,
            &ti * &self.b,
            &self.c * t,
            self.d.clone(),
            self.domain,
        )
    }
}

impl StateSpace<Continuous> {
    /// A continuous-time system; shapes and finiteness are validated.
    pub fn new(a: DMatrix<f64>, b: DMatrix<f64>, c: DMatrix<f64>, d: DMatrix<f64>) -> Result<Self> {
        Self::with_domain(a, b, c, d, Continuous)
    }
}

impl StateSpace<Discrete> {
    /// A discrete-time system with sample time `ts_s` seconds.
    pub fn new_discrete(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: DMatrix<f64>,
        d: DMatrix<f64>,
        ts_s: f64,
    ) -> Result<Self> {
        Self::with_domain(a, b, c, d, Discrete::new(ts_s)?)
    }

    /// Sample time in seconds.
    pub fn ts_s(&self) -> f64 {
        self.domain.ts_s()
    }
}

/// The state of a discrete system being stepped, with the scratch space it needs, so that
/// [`DiscreteState::step`] allocates nothing.
#[derive(Clone, Debug)]
pub struct DiscreteState {
    x: DVector<f64>,
    x_next: DVector<f64>,
}

impl DiscreteState {
    /// A zero state sized for `sys`.
    pub fn new(sys: &StateSpace<Discrete>) -> Self {
        let n = sys.nstates();
        Self {
            x: DVector::zeros(n),
            x_next: DVector::zeros(n),
        }
    }

    /// The current state.
    pub fn x(&self) -> &DVector<f64> {
        &self.x
    }

    /// Set the state to zero.
    pub fn reset(&mut self) {
        self.x.fill(0.0);
    }

    /// One step: `y = C x + D u`, then `x ← A x + B u`. No allocation. `u` and `y` must have the
    /// system's input and output counts, and the state must have been made for this system.
    pub fn step(&mut self, sys: &StateSpace<Discrete>, u: &[f64], y: &mut [f64]) -> Result<()> {
        let (n, m, p) = (sys.nstates(), sys.ninputs(), sys.noutputs());
        if u.len() != m || y.len() != p || self.x.len() != n {
            return Err(NumericsError::Dimension(format!(
                "step: system has n={n}, m={m}, p={p}; got state {}, u {}, y {}",
                self.x.len(),
                u.len(),
                y.len()
            )));
        }
        for (i, yi) in y.iter_mut().enumerate() {
            let mut acc = 0.0;
            for j in 0..n {
                acc += sys.c[(i, j)] * self.x[j];
            }
            for (j, uj) in u.iter().enumerate() {
                acc += sys.d[(i, j)] * uj;
            }
            *yi = acc;
        }
        for i in 0..n {
            let mut acc = 0.0;
            for j in 0..n {
                acc += sys.a[(i, j)] * self.x[j];
            }
            for (j, uj) in u.iter().enumerate() {
                acc += sys.b[(i, j)] * uj;
            }
            self.x_next[i] = acc;
        }
        std::mem::swap(&mut self.x, &mut self.x_next);
        Ok(())
    }
}
