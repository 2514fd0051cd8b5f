//! Normalization of D12 and D21 (Glover & Doyle 1988, §2; Zhou, Doyle & Glover 1996, §17.1;
//! SLICOT SB10PD).
//!
//! With the SVDs `D12 = U1 Σ12 Vᵀ` (thin) and `D21 = U2 Σ21 V2ᵀ` (thin), complete U1 to an
//! orthogonal `U12 = [U⊥ U1]` and V2 to `V21 = [V⊥ V2]`, and change variables
//!
//! ```text
//!   z̃ = U12ᵀ z,   w = V21 w̃        (orthogonal: ‖T_z̃w̃‖∞ = ‖T_zw‖∞, γ is unchanged)
//!   u = Tu ũ,     Tu = V Σ12⁻¹      (scaling of the controls)
//!   ỹ = Ty y,     Ty = Σ21⁻¹ U2ᵀ    (scaling of the measurements)
//! ```
//!
//! so that `D̃12 = [0; I]` and `D̃21 = [0 I]`. A controller ũ = K̃ ỹ of the normalized problem is
//! the controller `K = Tu K̃ Ty` of the original one. The rank tests use the reciprocal condition
//! numbers σ_min/σ_max, as SB10PD does (default tolerance √ε), through the crate's one rank
//! rule [`crate::linalg::svd::is_full_rank`].

use nalgebra::{DMatrix, SymmetricEigen};

use super::plant::PartitionedPlant;
use crate::error::{NumericsError, Result};
use crate::linalg::svd;

/// Sweep cap of the symmetric eigensolver of [`complement`] (an orthogonal projector, whose
/// eigenvalues are 0 and 1: it converges in a few sweeps).
const SYM_MAX_ITER: usize = 1000;

/// A plant with `D12 = [0; I]`, `D21 = [0 I]`, and the transformations that got it there.
#[derive(Clone, Debug)]
pub struct Normalized {
    /// The normalized plant. Its `d22` is `Ty D22 Tu` (synthesis treats it as zero and the
    /// caller shifts the loop afterwards).
    pub plant: PartitionedPlant,
    /// `u = Tu ũ`, m2×m2.
    pub tu: DMatrix<f64>,
    /// `ỹ = Ty y`, p2×p2.
    pub ty: DMatrix<f64>,
    /// σ_min/σ_max of D12 (SB10PD's RCOND(1)).
    pub d12_rcond: f64,
    /// σ_min/σ_max of D21 (SB10PD's RCOND(2)).
    pub d21_rcond: f64,
}

/// The largest singular value of `m` (0 for an empty matrix).
fn sigma_max(m: &DMatrix<f64>, context: &str) -> Result<f64> {
    Ok(svd::singular_values(m, context)?
        .iter()
        .copied()
        .fold(0.0, f64::max))
}

/// An orthonormal basis of the orthogonal complement of the orthonormal columns `u` (k×r):
/// the eigenvectors of the projector `I − U Uᵀ` for its eigenvalue 1. The eigenvalue gap is 1,
/// so the basis is computed to working accuracy.
fn complement(u: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let (k, r) = u.shape();
    if r == k {
        return Ok(DMatrix::zeros(k, 0));
    }
    let proj = DMatrix::identity(k, k) - u * u.transpose();
    let eig = SymmetricEigen::try_new(proj, f64::EPSILON, SYM_MAX_ITER).ok_or_else(|| {
        NumericsError::NoConvergence {
            algorithm: "symmetric eigen",
            iterations: SYM_MAX_ITER,
            context: "projector onto an orthogonal complement".into(),
        }
    })?;
    let mut idx: Vec<usize> = (0..k).collect();
    idx.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
    Ok(eig.eigenvectors.select_columns(&idx[..k - r]))
}

/// Normalize `plant` (see the module documentation). Fails with an `Assumption` error naming
/// D12 or D21 when it is not of full rank by the relative threshold `rank_tol`
/// ([`svd::is_full_rank`]: some σᵢ ≤ rank_tol·σ_max, i.e. σ_min/σ_max ≤ rank_tol).
pub fn normalize(plant: &PartitionedPlant, rank_tol: f64) -> Result<Normalized> {
    let (m1, m2, p1, p2) = (plant.m1(), plant.m2(), plant.p1(), plant.p2());
    if p1 < m2 {
        return Err(NumericsError::Assumption(format!(
            "D12 ({p1}×{m2}) cannot have full column rank: fewer errors z ({p1}) than controls u ({m2})"
        )));
    }
    if m1 < p2 {
        return Err(NumericsError::Assumption(format!(
            "D21 ({p2}×{m1}) cannot have full row rank: fewer disturbances w ({m1}) than measurements y ({p2})"
        )));
    }
    // D12 = U1 Σ Vᵀ: Tu = V Σ⁻¹, U12 = [U⊥ U1].
    let s12 = svd::svd(&plant.d12, "D12")?;
    let sv12: Vec<f64> = s12.singular_values.iter().copied().collect();
    let d12_rcond = svd::rcond(&sv12);
    if !svd::is_full_rank(&sv12, rank_tol)? {
        return Err(NumericsError::Assumption(format!(
            "D12 ({p1}×{m2}) does not have full column rank: singular values {sv12:?}, \
             σ_min/σ_max = {d12_rcond:e} ≤ {rank_tol:e}"
        )));
    }
    let (u1, vt) = (s12.u, s12.v_t);
    let inv_s12 = DMatrix::from_diagonal(&s12.singular_values.map(|s| 1.0 / s));
    let tu = vt.transpose() * inv_s12;
    let u12 = super::plant::hcat(&complement(&u1)?, &u1);

    // D21 = U2 Σ V2ᵀ: Ty = Σ⁻¹ U2ᵀ, V21 = [V⊥ V2].
    let s21 = svd::svd(&plant.d21, "D21")?;
    let sv21: Vec<f64> = s21.singular_values.iter().copied().collect();
    let d21_rcond = svd::rcond(&sv21);
    if !svd::is_full_rank(&sv21, rank_tol)? {
        return Err(NumericsError::Assumption(format!(
            "D21 ({p2}×{m1}) does not have full row rank: singular values {sv21:?}, \
             σ_min/σ_max = {d21_rcond:e} ≤ {rank_tol:e}"
        )));
    }
    let (u2, v2t) = (s21.u, s21.v_t);
    let inv_s21 = DMatrix::from_diagonal(&s21.singular_values.map(|s| 1.0 / s));
    let ty = inv_s21 * u2.transpose();
    let v2 = v2t.transpose();
    let v21 = super::plant::hcat(&complement(&v2)?, &v2);

    let u12t = u12.transpose();
    let normalized = PartitionedPlant {
        a: plant.a.clone(),
        b1: &plant.b1 * &v21,
        b2: &plant.b2 * &tu,
        c1: &u12t * &plant.c1,
        c2: &ty * &plant.c2,
        d11: &u12t * &plant.d11 * &v21,
        d12: identity_below(p1, m2),
        d21: identity_right(p2, m1),
        d22: &ty * &plant.d22 * &tu,
    };
    Ok(Normalized {
        plant: normalized,
        tu,
        ty,
        d12_rcond,
        d21_rcond,
    })
}

/// `[0; I]`, p×m with p ≥ m.
fn identity_below(p: usize, m: usize) -> DMatrix<f64> {
    let mut d = DMatrix::zeros(p, m);
    d.view_mut((p - m, 0), (m, m)).fill_with_identity();
    d
}

/// `[0 I]`, p×m with m ≥ p.
fn identity_right(p: usize, m: usize) -> DMatrix<f64> {
    let mut d = DMatrix::zeros(p, m);
    d.view_mut((0, m - p), (p, p)).fill_with_identity();
    d
}

/// Blocks of the normalized D11, partitioned as in Zhou, Doyle & Glover (1996), §17.1:
/// rows `[p1 − m2 | m2]`, columns `[m1 − p2 | p2]`.
#[derive(Clone, Debug)]
pub struct D11Blocks {
    /// (p1−m2)×(m1−p2).
    pub d1111: DMatrix<f64>,
    /// (p1−m2)×p2.
    pub d1112: DMatrix<f64>,
    /// m2×(m1−p2).
    pub d1121: DMatrix<f64>,
    /// m2×p2.
    pub d1122: DMatrix<f64>,
}

impl D11Blocks {
    /// Split the normalized D11 of `plant`.
    pub fn new(plant: &PartitionedPlant) -> Self {
        let (m1, m2, p1, p2) = (plant.m1(), plant.m2(), plant.p1(), plant.p2());
        let (r1, c1) = (p1 - m2, m1 - p2);
        let d = &plant.d11;
        Self {
            d1111: d.view((0, 0), (r1, c1)).into_owned(),
            d1112: d.view((0, c1), (r1, p2)).into_owned(),
            d1121: d.view((r1, 0), (m2, c1)).into_owned(),
            d1122: d.view((r1, c1), (m2, p2)).into_owned(),
        }
    }

    /// The Glover–Doyle lower bound on γ: `max(σ̄[D1111 D1112], σ̄[D1111; D1121])`
    /// (Glover & Doyle 1988, Thm 3 (i); Zhou, Doyle & Glover 1996, Thm 17.1 (i)). No controller
    /// reaches a closed-loop norm at or below it, whatever its dynamics.
    pub fn lower_bound(&self) -> Result<f64> {
        let top = super::plant::hcat(&self.d1111, &self.d1112);
        let left = super::plant::vcat(&self.d1111, &self.d1121);
        Ok(sigma_max(&top, "[D1111 D1112]")?.max(sigma_max(&left, "[D1111; D1121]")?))
    }
}
