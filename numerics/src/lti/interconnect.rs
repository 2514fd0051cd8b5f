//! Elementary interconnections of state-space systems: series, parallel, feedback, block
//! diagonal (append), horizontal and vertical stacking, negation and input/output scaling.
//!
//! The formulas are the standard state-space ones (Zhou, Doyle & Glover, *Robust and Optimal
//! Control*, 1996, §3.6 "State Space Operations"); the sign convention of [`feedback`] is MATLAB's
//! `feedback(G, K, sign)`. Every function takes both systems in the same time domain `T` and
//! checks `check_compatible` (equal sample times) before combining them.

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::linalg::svd::{self, singular_values};
use crate::types::{StateSpace, TimeDomain};

/// An algebraic loop `I − X` whose reciprocal condition number (σ_min/σ_max) is below this is
/// treated as not well posed: the closed loop would need a feedthrough of order 1/rcond.
pub const WELL_POSED_RCOND: f64 = 1e-12;

/// Block-diagonal matrix `[x 0; 0 y]` (either block may be empty).
pub(crate) fn block_diag(x: &DMatrix<f64>, y: &DMatrix<f64>) -> DMatrix<f64> {
    let (r1, c1) = x.shape();
    let (r2, c2) = y.shape();
    let mut out = DMatrix::zeros(r1 + r2, c1 + c2);
    out.view_mut((0, 0), (r1, c1)).copy_from(x);
    out.view_mut((r1, c1), (r2, c2)).copy_from(y);
    out
}

/// `[x y]`; the row counts must agree (checked by the callers).
pub(crate) fn hcat(x: &DMatrix<f64>, y: &DMatrix<f64>) -> DMatrix<f64> {
    let r = x.nrows();
    let mut out = DMatrix::zeros(r, x.ncols() + y.ncols());
    out.columns_mut(0, x.ncols()).copy_from(x);
    out.columns_mut(x.ncols(), y.ncols()).copy_from(y);
    out
}

/// `[x; y]`; the column counts must agree (checked by the callers).
pub(crate) fn vcat(x: &DMatrix<f64>, y: &DMatrix<f64>) -> DMatrix<f64> {
    let c = x.ncols();
    let mut out = DMatrix::zeros(x.nrows() + y.nrows(), c);
    out.rows_mut(0, x.nrows()).copy_from(x);
    out.rows_mut(x.nrows(), y.nrows()).copy_from(y);
    out
}

/// Reciprocal condition number σ_min/σ_max of a square matrix (1 for 0×0, 0 for a zero matrix).
pub(crate) fn rcond(m: &DMatrix<f64>, what: &str) -> Result<f64> {
    if m.is_empty() {
        return Ok(1.0);
    }
    Ok(svd::rcond(singular_values(m, what)?.as_slice()))
}

/// The inverse of the loop matrix `m` (`I − D₁D₂` or similar), or [`NumericsError::Singular`]
/// naming `what` when its reciprocal condition is below [`WELL_POSED_RCOND`].
pub(crate) fn well_posed_inverse(m: &DMatrix<f64>, what: &str) -> Result<DMatrix<f64>> {
    let rc = rcond(m, what)?;
    if rc < WELL_POSED_RCOND {
        return Err(NumericsError::Singular(format!(
            "{what} is singular or too ill-conditioned (reciprocal condition {rc:e}): \
             the interconnection is not well posed"
        )));
    }
    m.clone()
        .try_inverse()
        .ok_or_else(|| NumericsError::Singular(format!("{what} could not be inverted")))
}

/// Rebuild a system from parts in the domain `domain` (validates shapes and finiteness).
fn build<T: TimeDomain>(
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    domain: T,
) -> Result<StateSpace<T>> {
    StateSpace::with_domain(a, b, c, d, domain)
}

/// Series connection `u → G1 → G2 → y`, i.e. `y = G2 G1 u`.
///
/// With `x = [x1; x2]`: `A = [A1 0; B2C1 A2]`, `B = [B1; B2D1]`, `C = [D2C1 C2]`, `D = D2D1`.
pub fn series<T: TimeDomain>(g1: &StateSpace<T>, g2: &StateSpace<T>) -> Result<StateSpace<T>> {
    g1.domain().check_compatible(&g2.domain())?;
    if g1.noutputs() != g2.ninputs() {
        return Err(NumericsError::Dimension(format!(
            "series: G1 has {} outputs but G2 has {} inputs",
            g1.noutputs(),
            g2.ninputs()
        )));
    }
    let (n1, n2) = (g1.nstates(), g2.nstates());
    let mut a = block_diag(g1.a(), g2.a());
    a.view_mut((n1, 0), (n2, n1)).copy_from(&(g2.b() * g1.c()));
    let b = vcat(g1.b(), &(g2.b() * g1.d()));
    let c = hcat(&(g2.d() * g1.c()), g2.c());
    build(a, b, c, g2.d() * g1.d(), g1.domain())
}

/// Parallel connection `y = G1 u + G2 u` (same inputs, outputs summed).
pub fn parallel<T: TimeDomain>(g1: &StateSpace<T>, g2: &StateSpace<T>) -> Result<StateSpace<T>> {
    g1.domain().check_compatible(&g2.domain())?;
    if g1.ninputs() != g2.ninputs() || g1.noutputs() != g2.noutputs() {
        return Err(NumericsError::Dimension(format!(
            "parallel: G1 is {}×{} (outputs×inputs) but G2 is {}×{}",
            g1.noutputs(),
            g1.ninputs(),
            g2.noutputs(),
            g2.ninputs()
        )));
    }
    build(
        block_diag(g1.a(), g2.a()),
        vcat(g1.b(), g2.b()),
        hcat(g1.c(), g2.c()),
        g1.d() + g2.d(),
        g1.domain(),
    )
}

/// Feedback connection as MATLAB `feedback(G, K, sign)`: `y = G u'`, `u' = r + sign·K y`;
/// the result maps `r → y`. `sign = −1.0` is negative feedback.
///
/// ```text
///   r ──►(+)──u'──► G ──┬──► y
///         ▲ sign        │
///         └───── K ◄────┘
/// ```
///
/// Eliminating the algebraic loop needs `E = (I − sign·D_G D_K)⁻¹`; if that matrix is singular
/// (reciprocal condition below [`WELL_POSED_RCOND`]) the loop is not well posed and the result is
/// [`NumericsError::Singular`].
pub fn feedback<T: TimeDomain>(
    g: &StateSpace<T>,
    k: &StateSpace<T>,
    sign: f64,
) -> Result<StateSpace<T>> {
    g.domain().check_compatible(&k.domain())?;
    if !sign.is_finite() {
        return Err(NumericsError::NonFinite(format!("feedback sign {sign}")));
    }
    if k.ninputs() != g.noutputs() || k.noutputs() != g.ninputs() {
        return Err(NumericsError::Dimension(format!(
            "feedback: G is {}×{} (outputs×inputs), so K must be {}×{}, got {}×{}",
            g.noutputs(),
            g.ninputs(),
            g.ninputs(),
            g.noutputs(),
            k.noutputs(),
            k.ninputs()
        )));
    }
    let (p, m) = (g.noutputs(), g.ninputs());
    let (ng, nk) = (g.nstates(), k.nstates());
    let loop_matrix = DMatrix::identity(p, p) - g.d() * k.d() * sign;
    let e = well_posed_inverse(&loop_matrix, "feedback loop I − sign·D_G·D_K")?;

    // y = Cy [xg; xk] + Dy r, from (I − s Dg Dk) y = Cg xg + s Dg Ck xk + Dg r.
    let cy = &e * hcat(g.c(), &(g.d() * k.c() * sign));
    let dy = &e * g.d();
    // u' = r + s (Ck xk + Dk y).
    let mut cu = DMatrix::zeros(m, ng + nk);
    cu.columns_mut(ng, nk).copy_from(&(k.c() * sign));
    cu += k.d() * &cy * sign;
    let du = DMatrix::identity(m, m) + k.d() * &dy * sign;

    let a = block_diag(g.a(), k.a()) + vcat(&(g.b() * &cu), &(k.b() * &cy));
    let b = vcat(&(g.b() * &du), &(k.b() * &dy));
    build(a, b, cy, dy, g.domain())
}

/// Block-diagonal connection `[y1; y2] = diag(G1, G2) [u1; u2]` (inputs and outputs
/// concatenated).
pub fn append<T: TimeDomain>(g1: &StateSpace<T>, g2: &StateSpace<T>) -> Result<StateSpace<T>> {
    g1.domain().check_compatible(&g2.domain())?;
    build(
        block_diag(g1.a(), g2.a()),
        block_diag(g1.b(), g2.b()),
        block_diag(g1.c(), g2.c()),
        block_diag(g1.d(), g2.d()),
        g1.domain(),
    )
}

/// Horizontal stack `[G1 G2]`: inputs concatenated, outputs summed, `y = G1 u1 + G2 u2`.
pub fn hstack<T: TimeDomain>(g1: &StateSpace<T>, g2: &StateSpace<T>) -> Result<StateSpace<T>> {
    g1.domain().check_compatible(&g2.domain())?;
    if g1.noutputs() != g2.noutputs() {
        return Err(NumericsError::Dimension(format!(
            "hstack: G1 has {} outputs but G2 has {}",
            g1.noutputs(),
            g2.noutputs()
        )));
    }
    build(
        block_diag(g1.a(), g2.a()),
        block_diag(g1.b(), g2.b()),
        hcat(g1.c(), g2.c()),
        hcat(g1.d(), g2.d()),
        g1.domain(),
    )
}

/// Vertical stack `[G1; G2]`: the same input drives both, outputs stacked.
pub fn vstack<T: TimeDomain>(g1: &StateSpace<T>, g2: &StateSpace<T>) -> Result<StateSpace<T>> {
    g1.domain().check_compatible(&g2.domain())?;
    if g1.ninputs() != g2.ninputs() {
        return Err(NumericsError::Dimension(format!(
            "vstack: G1 has {} inputs but G2 has {}",
            g1.ninputs(),
            g2.ninputs()
        )));
    }
    build(
        block_diag(g1.a(), g2.a()),
        vcat(g1.b(), g2.b()),
        block_diag(g1.c(), g2.c()),
        vcat(g1.d(), g2.d()),
        g1.domain(),
    )
}

/// `−G` (output sign flipped).
pub fn negate<T: TimeDomain>(g: &StateSpace<T>) -> Result<StateSpace<T>> {
    build(g.a().clone(), g.b().clone(), -g.c(), -g.d(), g.domain())
}

/// `G S`: inputs transformed by the m×k matrix `s` (`u = S v`, the result has k inputs). For a
/// diagonal scaling pass `DMatrix::from_diagonal(..)`.
pub fn scale_inputs<T: TimeDomain>(g: &StateSpace<T>, s: &DMatrix<f64>) -> Result<StateSpace<T>> {
    if s.nrows() != g.ninputs() {
        return Err(NumericsError::Dimension(format!(
            "scale_inputs: G has {} inputs, so the scaling needs {} rows, got {}×{}",
            g.ninputs(),
            g.ninputs(),
            s.nrows(),
            s.ncols()
        )));
    }
    build(
        g.a().clone(),
        g.b() * s,
        g.c().clone(),
        g.d() * s,
        g.domain(),
    )
}

/// `S G`: outputs transformed by the k×p matrix `s` (the result has k outputs).
pub fn scale_outputs<T: TimeDomain>(g: &StateSpace<T>, s: &DMatrix<f64>) -> Result<StateSpace<T>> {
    if s.ncols() != g.noutputs() {
        return Err(NumericsError::Dimension(format!(
            "scale_outputs: G has {} outputs, so the scaling needs {} columns, got {}×{}",
            g.noutputs(),
            g.noutputs(),
            s.nrows(),
            s.ncols()
        )));
    }
    build(
        g.a().clone(),
        g.b().clone(),
        s * g.c(),
        s * g.d(),
        g.domain(),
    )
}
