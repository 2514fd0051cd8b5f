//! Balanced truncation by the square-root method, unstable part kept whole.
//!
//! Square-root balanced truncation: Tombs & Sorensen, "Truncated balanced realization of a stable
//! non-minimal state-space system", Int. J. Control 46(4), 1987, 1319–1330; Laub, Heath, Paige &
//! Ward, "Computation of system balancing transformations and other applications of simultaneous
//! diagonalization algorithms", IEEE Trans. Automat. Control 32(2), 1987, 115–122; as in SLICOT
//! `AB09AX`/`AB09AD` (JOB = 'B'). The error bound `‖G − G_r‖∞ ≤ 2 Σ_{i>r} σᵢ` is Glover,
//! "All optimal Hankel-norm approximations of linear multivariable systems and their
//! L∞-error bounds", Int. J. Control 39(6), 1984, 1115–1193.
//!
//! Steps:
//! 1. Ordered real Schur form `A = Z T Zᵀ` with the stable eigenvalues (Re λ < −margin,
//!    `margin = STABILITY_MARGIN_RTOL · ‖A‖_F`) first; the coupling block is removed by the
//!    Sylvester equation `T₁₁ Xₛ − Xₛ T₂₂ = −T₁₂` (Bartels & Stewart 1972), which
//!    block-diagonalizes `A` into a stable part `(T₁₁, B₁, C₁)` and an unstable part kept
//!    as it is (as SLICOT `AB09MD` does with its `ALPHA` boundary).
//! 2. Cholesky factors of the stable part's gramians by Hammarling's method (Hammarling 1982):
//!    `P = L_c L_cᵀ`, `Q = L_o L_oᵀ`. `T₁₁` is already quasi-triangular; for `T₁₁ᵀ` the reversal
//!    permutation gives the Schur form `P T₁₁ᵀ P` at no cost.
//! 3. `L_oᵀ L_c = U Σ Vᵀ` (SVD); `σᵢ` are the Hankel singular values. With the leading r
//!    singular triplets, `T_l = Σ_r^{-1/2} U_rᵀ L_oᵀ`, `T_r = L_c V_r Σ_r^{-1/2}` (`T_l T_r = I`),
//!    and the reduced stable part is `(T_l T₁₁ T_r, T_l B₁, C₁ T_r)`, balanced with gramians Σ_r.
//! 4. The reduced system is the reduced stable part beside the unstable part, with the same D.
//!
//! If the requested order keeps Hankel singular values at or below `k ε σ₁` (k the order of the
//! stable part) the stable part is non-minimal there and those states are dropped as well (SLICOT
//! `AB09AD`'s `NMINR` rule), so `system` may have fewer states than `order`.

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::linalg::eig::real_schur;
use crate::linalg::hammarling::hammarling_quasi_triangular;
use crate::linalg::lyapunov::flip_transpose;
use crate::linalg::schur_reorder::reorder_schur;
use crate::linalg::svd;
use crate::linalg::sylvester::solve_quasi_triangular;
use crate::Ss;

/// Eigenvalues with `Re λ ≥ −STABILITY_MARGIN_RTOL · ‖A‖_F` belong to the unstable part.
pub const STABILITY_MARGIN_RTOL: f64 = 1e-8;

/// A realization `(A, B, C)`.
type Realization = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

/// The result of [`balanced_truncation`].
#[derive(Clone, Debug)]
pub struct BalancedTruncation {
    /// The reduced system (balanced stable part, then the unstable part).
    pub system: Ss,
    /// Hankel singular values of the stable part, descending.
    pub hankel_singular_values: Vec<f64>,
    /// Glover's bound on `‖G − G_r‖∞`: twice the sum of the discarded Hankel singular values.
    pub error_bound: f64,
    /// Number of states of the unstable part, kept whole.
    pub n_unstable: usize,
}

/// A system split into a stable part and an unstable part (both in Schur coordinates).
struct Split {
    t11: DMatrix<f64>,
    b1: DMatrix<f64>,
    c1: DMatrix<f64>,
    t22: DMatrix<f64>,
    b2: DMatrix<f64>,
    c2: DMatrix<f64>,
}

/// Step 1: ordered Schur form and Sylvester block-diagonalization.
fn split_stable(sys: &Ss) -> Result<Split> {
    let a = sys.a();
    let n = a.nrows();
    let margin = STABILITY_MARGIN_RTOL * a.norm();
    let mut rs = real_schur(a)?;
    let k = reorder_schur(&mut rs, |l| l.re < -margin)?;
    let nu = n - k;
    let bh = rs.z.transpose() * sys.b();
    let ch = sys.c() * &rs.z;
    let t11 = rs.t.view((0, 0), (k, k)).into_owned();
    let t22 = rs.t.view((k, k), (nu, nu)).into_owned();
    let (mut b1, b2) = (bh.rows(0, k).into_owned(), bh.rows(k, nu).into_owned());
    let (c1, mut c2) = (
        ch.columns(0, k).into_owned(),
        ch.columns(k, nu).into_owned(),
    );
    if k > 0 && nu > 0 {
        // T₁₁ Xₛ + Xₛ (−T₂₂) = −T₁₂; then x = Z [I Xₛ; 0 I] ξ block-diagonalizes A.
        let mut xs = -rs.t.view((0, k), (k, nu)).into_owned();
        solve_quasi_triangular(&rs.t, k, &(-&t22), &mut xs)?;
        b1 -= &xs * &b2;
        c2 += &c1 * &xs;
    }
    Ok(Split {
        t11,
        b1,
        c1,
        t22,
        b2,
        c2,
    })
}

/// Steps 2–3 on the stable part: Hankel singular values (descending) and the reduced part of
/// order at most `r`.
fn reduce_stable(
    t11: &DMatrix<f64>,
    b1: &DMatrix<f64>,
    c1: &DMatrix<f64>,
    r: usize,
) -> Result<(Vec<f64>, Realization)> {
    let k = t11.nrows();
    let lc = hammarling_quasi_triangular(t11, b1)?;
    // Observability: T₁₁ᵀ Q + Q T₁₁ + C₁ᵀ C₁ = 0. With P the reversal, P T₁₁ᵀ P is upper
    // quasi-triangular; its factor Ũ gives Q = (P Ũ)(P Ũ)ᵀ.
    let c1t_flipped = DMatrix::from_fn(k, c1.nrows(), |i, j| c1[(j, k - 1 - i)]);
    let uo = hammarling_quasi_triangular(&flip_transpose(t11), &c1t_flipped)?;
    let lo = DMatrix::from_fn(k, k, |i, j| uo[(k - 1 - i, j)]);
    // The crate's SVD checks its backward error and retries on the transpose (nalgebra can
    // return a wrong factorization on these structured products).
    let f = svd::svd(&(lo.transpose() * &lc), "the gramian factors L_oᵀ L_c")?;
    let (u, vt) = (f.u, f.v_t);
    let hsv: Vec<f64> = f.singular_values.iter().copied().collect();
    // AB09AD's NMINR rule `σᵢ > k·ε·σ₁` is the crate's default rank rule for this k×k product.
    let n_min = svd::numerical_rank(&hsv, svd::default_rank_rtol(k, k))?;
    let r = r.min(n_min);
    let mut tl = u.columns(0, r).transpose() * lo.transpose();
    let mut tr = &lc * vt.rows(0, r).transpose();
    for (i, s) in hsv.iter().take(r).enumerate() {
        let w = 1.0 / s.sqrt();
        tl.row_mut(i).scale_mut(w);
        tr.column_mut(i).scale_mut(w);
    }
    let ar = &tl * t11 * &tr;
    let br = &tl * b1;
    let cr = c1 * &tr;
    Ok((hsv, (ar, br, cr)))
}

/// Stack the reduced stable part and the unstable part into one system with feedthrough `d`.
fn assemble((ar, br, cr): Realization, split: &Split, d: &DMatrix<f64>) -> Result<Ss> {
    let (r, nu) = (ar.nrows(), split.t22.nrows());
    let (p, m) = d.shape();
    let mut a = DMatrix::<f64>::zeros(r + nu, r + nu);
    a.view_mut((0, 0), (r, r)).copy_from(&ar);
    a.view_mut((r, r), (nu, nu)).copy_from(&split.t22);
    let mut b = DMatrix::<f64>::zeros(r + nu, m);
    b.rows_mut(0, r).copy_from(&br);
    b.rows_mut(r, nu).copy_from(&split.b2);
    let mut c = DMatrix::<f64>::zeros(p, r + nu);
    c.columns_mut(0, r).copy_from(&cr);
    c.columns_mut(r, nu).copy_from(&split.c2);
    Ss::new(a, b, c, d.clone())
}

/// Balanced truncation of a continuous system to total order `order`.
///
/// The unstable part (eigenvalues with `Re λ ≥ −STABILITY_MARGIN_RTOL · ‖A‖_F`) is kept whole;
/// the stable part is reduced to `order − n_unstable` states by square-root balanced
/// truncation (fewer if it is non-minimal there, see the module notes). For the stable part,
/// `‖G − G_r‖∞ ≤ error_bound`.
///
/// Errors: [`NumericsError::InvalidArgument`] if `order > n` or `order < n_unstable`;
/// [`NumericsError::Singular`] if the stable/unstable split fails (eigenvalues on both sides of
/// the margin too close); [`NumericsError::NoConvergence`] from a Schur form or the SVD.
pub fn balanced_truncation(sys: &Ss, order: usize) -> Result<BalancedTruncation> {
    let n = sys.nstates();
    if order > n {
        return Err(NumericsError::InvalidArgument(format!(
            "balanced truncation: order {order} exceeds the system order {n}"
        )));
    }
    let split = split_stable(sys)?;
    let n_unstable = split.t22.nrows();
    if order < n_unstable {
        return Err(NumericsError::InvalidArgument(format!(
            "balanced truncation: order {order} is below the number of unstable states \
             {n_unstable} (Re λ ≥ −{STABILITY_MARGIN_RTOL:e}·‖A‖_F), which are kept whole"
        )));
    }
    let k = split.t11.nrows();
    let (hsv, reduced) = if k == 0 {
        let m = split.b1.ncols();
        let p = split.c1.nrows();
        (
            Vec::new(),
            (
                DMatrix::zeros(0, 0),
                DMatrix::zeros(0, m),
                DMatrix::zeros(p, 0),
            ),
        )
    } else {
        reduce_stable(&split.t11, &split.b1, &split.c1, order - n_unstable)?
    };
    let kept = reduced.0.nrows();
    let error_bound = 2.0 * hsv.iter().skip(kept).sum::<f64>();
    let system = assemble(reduced, &split, sys.d())?;
    Ok(BalancedTruncation {
        system,
        hankel_singular_values: hsv,
        error_bound,
        n_unstable,
    })
}
