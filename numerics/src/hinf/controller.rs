//! The central H∞ controller of the general problem (Glover & Doyle 1988, Thm 3; Zhou, Doyle &
//! Glover 1996, Thm 17.1 (b) with Q = 0; SLICOT SB10RD), then the two steps back to the
//! original plant: undoing the D12/D21 scalings and the loop shift that removes D22
//! (Safonov, Limebeer & Chiang 1989; Zhou, Doyle & Glover 1996, §17.2).
//!
//! With F∞ split by rows `[F11; F12; F2]` (m1−p2, p2, m2) and L∞ by columns `[L11 L12 L2]`
//! (p1−m2, m2, p2), and `Z∞ = (I − γ⁻² Y∞ X∞)⁻¹`, Theorem 17.1 gives the controller
//! parametrization `K = F_l(M∞, Q)`. For Q = 0 the factors D̂12, D̂21 cancel and
//!
//! ```text
//!   D̂11 = −D1121 D1111ᵀ (γ² I − D1111 D1111ᵀ)⁻¹ D1112 − D1122
//!   B̂1  = Z∞ (−L2 + (B2 + L12) D̂11)
//!   Ĉ1  = F2 − D̂11 (C2 + F12)
//!   Â   = A + B F∞ − B̂1 (C2 + F12)
//! ```
//!
//! with `u = K y` (positive feedback, Zhou's lower LFT). For D11 = 0, D12ᵀC1 = 0, B1D21ᵀ = 0
//! this is the familiar `Â = A + γ⁻²B1B1ᵀX + B2F + Z L C2`, `B̂1 = −Z L`, `Ĉ1 = F`
//! (Doyle et al. 1989, eq. (13)).

use nalgebra::DMatrix;

use super::normalize::{D11Blocks, Normalized};
use super::riccati_pair::RiccatiPair;
use crate::error::{NumericsError, Result};
use crate::Ss;

/// The central controller of the normalized problem and how well conditioned it was to form.
#[derive(Clone, Debug)]
pub(crate) struct CentralController {
    /// `ũ = K̃ ỹ` for the normalized plant (with D22 taken as zero).
    pub k: Ss,
    /// `‖I − γ⁻²YX‖₁ ‖Z∞‖₁`: large at the edge of feasibility, where ρ(XY) → γ².
    pub z_condition: f64,
}

/// D̂11 of Theorem 17.1, m2×p2.
fn d_hat_11(blocks: &D11Blocks, gamma: f64) -> Result<DMatrix<f64>> {
    let r1 = blocks.d1111.nrows();
    let mut d = -blocks.d1122.clone();
    if r1 > 0 && blocks.d1111.ncols() > 0 {
        let mut w = -(&blocks.d1111 * blocks.d1111.transpose());
        for i in 0..r1 {
            w[(i, i)] += gamma * gamma;
        }
        let winv = w.try_inverse().ok_or_else(|| {
            NumericsError::Singular("γ²I − D1111 D1111ᵀ in the controller's D̂11".into())
        })?;
        d -= &blocks.d1121 * blocks.d1111.transpose() * winv * &blocks.d1112;
    }
    Ok(d)
}

/// The 1-norm (largest absolute column sum).
fn norm1(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// The central controller for the normalized plant at the pair's γ.
pub(crate) fn central_controller(
    norm: &Normalized,
    pair: &RiccatiPair,
) -> Result<CentralController> {
    let p = &norm.plant;
    let (n, m1, m2, p1, p2) = (p.n(), p.m1(), p.m2(), p.p1(), p.p2());
    let gamma = pair.gamma;
    let blocks = D11Blocks::new(p);
    let dk = d_hat_11(&blocks, gamma)?;

    let f12 = pair.f.rows(m1 - p2, p2);
    let f2 = pair.f.rows(m1, m2);
    let l12 = pair.l.columns(p1 - m2, m2);
    let l2 = pair.l.columns(p1, p2);

    // Z∞ = (I − γ⁻² Y X)⁻¹; its conditioning is the price of designing close to γ_opt.
    let e = DMatrix::identity(n, n) - (&pair.y * &pair.x) / (gamma * gamma);
    let z = e.clone().try_inverse().ok_or_else(|| {
        NumericsError::Singular(format!(
            "I − γ⁻²Y∞X∞ at γ = {gamma} (ρ(XY)/γ² = {})",
            pair.rho_ratio
        ))
    })?;
    let z_condition = norm1(&e) * norm1(&z);

    let c2f = &p.c2 + f12; // C2 + F12
    let bk = &z * (-l2 + (&p.b2 + l12) * &dk);
    let ck = f2 - &dk * &c2f;
    let ak = &p.a + p.b() * &pair.f - &bk * &c2f;
    let k = Ss::new(ak, bk, ck, dk)?;
    Ok(CentralController { k, z_condition })
}

/// Undo the normalization: `u = Tu ũ`, `ỹ = Ty y`, so `K̂ = Tu K̃ Ty` (Zhou et al. §17.1).
pub(crate) fn denormalize(k: &Ss, norm: &Normalized) -> Result<Ss> {
    Ss::new(
        k.a().clone(),
        k.b() * &norm.ty,
        &norm.tu * k.c(),
        &norm.tu * k.d() * &norm.ty,
    )
}

/// Loop shifting for D22 ≠ 0 (Safonov, Limebeer & Chiang 1989; Zhou et al. §17.2).
///
/// `K̂` was designed for the plant with D22 = 0, whose measurement is `ŷ = y − D22 u`. With
/// `u = K̂ ŷ = K̂ (y − D22 u)` the controller of the true plant is
/// `K = (I + K̂ D22)⁻¹ K̂ = K̂ (I + D22 K̂)⁻¹`, in state space (M = (I + D̂k D22)⁻¹,
/// N = (I + D22 D̂k)⁻¹):
///
/// ```text
///   A_K = Â − B̂ D22 M Ĉ,   B_K = B̂ N,   C_K = M Ĉ,   D_K = M D̂
/// ```
pub(crate) fn shift_d22(k_hat: &Ss, d22: &DMatrix<f64>) -> Result<Ss> {
    if d22.iter().all(|v| *v == 0.0) {
        return Ok(k_hat.clone());
    }
    let (a, b, c, d) = (k_hat.a(), k_hat.b(), k_hat.c(), k_hat.d());
    let (m2, p2) = d.shape();
    let m = (DMatrix::identity(m2, m2) + d * d22)
        .try_inverse()
        .ok_or_else(|| NumericsError::Singular("I + D_K D22 (loop shift is ill-posed)".into()))?;
    let nn = (DMatrix::identity(p2, p2) + d22 * d)
        .try_inverse()
        .ok_or_else(|| NumericsError::Singular("I + D22 D_K (loop shift is ill-posed)".into()))?;
    let mc = &m * c;
    Ss::new(a - b * d22 * &mc, b * nn, mc, m * d)
}
