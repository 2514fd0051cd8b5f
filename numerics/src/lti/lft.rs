//! Lower linear fractional transformation `F_l(P, K)`.
//!
//! Zhou, Doyle & Glover, *Robust and Optimal Control*, 1996, §10.1 (definition of the LFT and
//! its well-posedness, Lemma 10.1) and §10.3 (state-space realization of an LFT of state-space
//! systems). The controller convention is `u = K y` (positive feedback), as SLICOT `SB10FD` and
//! MATLAB `lft` use, and as this project uses throughout (see DESIGN.md).

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::lti::interconnect::{block_diag, hcat, vcat, well_posed_inverse};
use crate::types::{StateSpace, TimeDomain};

/// The closed loop `w → z` of the generalized plant `P` with the controller `K`, `u = K y`:
///
/// ```text
///             ┌─────────┐
///   w ───────►│         ├───────► z        ┌ z ┐   ┌ P11 P12 ┐ ┌ w ┐
///             │    P    │                  │   │ = │         │ │   │,   u = K y
///        ┌───►│         ├────┐             └ y ┘   └ P21 P22 ┘ └ u ┘
///        │ u  └─────────┘  y │
///        │    ┌─────────┐    │           F_l(P, K) = P11 + P12 K (I − P22 K)⁻¹ P21
///        └────┤    K    │◄───┘
///             └─────────┘
/// ```
///
/// The last `ncon` inputs of `P` are `u` and the last `nmeas` outputs are `y`; `K` must have
/// `nmeas` inputs and `ncon` outputs. The loop is well posed when `I − D22 D_K` is invertible;
/// otherwise (reciprocal condition below
/// [`crate::lti::interconnect::WELL_POSED_RCOND`]) the result is [`NumericsError::Singular`].
/// The states of the result are `[x_P; x_K]`.
pub fn lft_lower<T: TimeDomain>(
    p: &StateSpace<T>,
    k: &StateSpace<T>,
    nmeas: usize,
    ncon: usize,
) -> Result<StateSpace<T>> {
    p.domain().check_compatible(&k.domain())?;
    check_partition(p, k, nmeas, ncon)?;
    let (np, nk) = (p.nstates(), k.nstates());
    let (m1, p1) = (p.ninputs() - ncon, p.noutputs() - nmeas);

    let b1 = p.b().columns(0, m1);
    let b2 = p.b().columns(m1, ncon);
    let c1 = p.c().rows(0, p1);
    let c2 = p.c().rows(p1, nmeas).into_owned();
    let d = p.d();
    let d11 = d.view((0, 0), (p1, m1));
    let d12 = d.view((0, m1), (p1, ncon));
    let d21 = d.view((p1, 0), (nmeas, m1));
    let d22 = d.view((p1, m1), (nmeas, ncon)).into_owned();

    let loop_matrix = DMatrix::identity(nmeas, nmeas) - &d22 * k.d();
    let e = well_posed_inverse(&loop_matrix, "LFT loop I − D22·D_K")?;

    // y = Cy [x; xk] + Dy w, from (I − D22 Dk) y = C2 x + D22 Ck xk + D21 w.
    let cy = &e * hcat(&c2, &(&d22 * k.c()));
    let dy = &e * d21;
    // u = Ck xk + Dk y.
    let mut cu = DMatrix::zeros(ncon, np + nk);
    cu.columns_mut(np, nk).copy_from(k.c());
    cu += k.d() * &cy;
    let du = k.d() * &dy;

    let a = block_diag(p.a(), k.a()) + vcat(&(b2 * &cu), &(k.b() * &cy));
    let b = vcat(&(b1 + b2 * &du), &(k.b() * &dy));
    let mut c = d12 * &cu;
    {
        let mut head = c.columns_mut(0, np);
        head += c1;
    }
    let dcl = d11 + d12 * &du;
    StateSpace::with_domain(a, b, c, dcl, p.domain())
}

/// Check `nmeas`, `ncon` against the sizes of `P` and `K`.
fn check_partition<T: TimeDomain>(
    p: &StateSpace<T>,
    k: &StateSpace<T>,
    nmeas: usize,
    ncon: usize,
) -> Result<()> {
    if nmeas > p.noutputs() || ncon > p.ninputs() {
        return Err(NumericsError::Dimension(format!(
            "lft: P has {} outputs and {} inputs, cannot take nmeas = {nmeas}, ncon = {ncon}",
            p.noutputs(),
            p.ninputs()
        )));
    }
    if k.ninputs() != nmeas || k.noutputs() != ncon {
        return Err(NumericsError::Dimension(format!(
            "lft: K must have nmeas = {nmeas} inputs and ncon = {ncon} outputs, got {} inputs and \
             {} outputs",
            k.ninputs(),
            k.noutputs()
        )));
    }
    Ok(())
}
