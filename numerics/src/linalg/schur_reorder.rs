//! Ordered real Schur form: `A = Z T Zᵀ` with selected eigenvalues leading `T`.
//!
//! Reordering by adjacent block swaps, after Bai & Demmel, "On swapping diagonal blocks in real
//! Schur form", Linear Algebra Appl. 186 (1993) 73–95, as implemented by LAPACK `dlaexc`
//! (one swap), `dtrexc` (moving one block) and `dtrsen` (the selection loop):
//!
//! - two 1×1 blocks are swapped by one Givens rotation (`dlartg`);
//! - a swap involving a 2×2 block solves the small Sylvester equation `T₁₁ X − X T₂₂ = T₁₂`
//!   (`dlasy2`), takes the orthogonal factor `V` of a QR factorization of `[−X; I]`, and applies
//!   `Vᵀ T V`. The swap is accepted only if the would-be-zero block of `Vᵀ D V` is below
//!   `10 ε ‖D‖_max` (the weak test of `dlaexc`) and `V D̃ Vᵀ` reproduces `D` to
//!   `20 ε ‖D‖_F` (the strong test of Bai & Demmel, with the threshold LAPACK `dtgex2`
//!   uses); otherwise the eigenvalues are too close to be separated and
//!   [`NumericsError::Singular`] is returned;
//! - every new 2×2 block is re-standardized (`dlanv2`: equal diagonal, off-diagonal entries of
//!   opposite sign, or split into two 1×1 blocks if its eigenvalues became real).
//!
//! The Schur form itself comes from [`crate::linalg::eig::real_schur`], our port of LAPACK's
//! `dgehrd` + `dlahqr` with its exceptional shifts (capped iterations). It replaced nalgebra's
//! QR iteration, which has no exceptional shifts and stalled on about one balanced Hamiltonian
//! in 5000; the retries on orthogonally similar matrices that worked around it are gone, since
//! the port hits its cap on none of the 3000 random CARE Hamiltonians of synth/tests/hqr.rs
//! (nor on 40,000 balanced ones in an exploratory run).

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::error::{NumericsError, Result};
use crate::linalg::eig::{real_schur, RealSchur};
use crate::linalg::hqr::lanv2;
use crate::linalg::sylvester::{get_block, solve_block};

/// LAPACK `dlamch('P')`.
const EPS: f64 = f64::EPSILON;
/// LAPACK `dlamch('S') / dlamch('P')`.
const SMLNUM: f64 = f64::MIN_POSITIVE / f64::EPSILON;

/// Fortran `SIGN(x, y)`: `|x|` with the sign of `y`.
fn sign(x: f64, y: f64) -> f64 {
    x.abs().copysign(y)
}

/// BLAS `drot` on rows `i`, `j` of `m`, columns `from..`: `(x, y) ← (c x + s y, c y − s x)`.
fn rot_rows(m: &mut DMatrix<f64>, i: usize, j: usize, from: usize, c: f64, s: f64) {
    for k in from..m.ncols() {
        let (x, y) = (m[(i, k)], m[(j, k)]);
        m[(i, k)] = c * x + s * y;
        m[(j, k)] = c * y - s * x;
    }
}

/// BLAS `drot` on columns `i`, `j` of `m`, rows `0..to`.
fn rot_cols(m: &mut DMatrix<f64>, i: usize, j: usize, to: usize, c: f64, s: f64) {
    for k in 0..to {
        let (x, y) = (m[(k, i)], m[(k, j)]);
        m[(k, i)] = c * x + s * y;
        m[(k, j)] = c * y - s * x;
    }
}

/// Standardize the 2×2 block at `j` with [`lanv2`] and apply its rotation to the rest of `T`
/// and to `Z` (the tail of `dlaexc`).
fn standardize_block(rs: &mut RealSchur, j: usize) {
    let n = rs.t.nrows();
    let t = &mut rs.t;
    let s = lanv2(t[(j, j)], t[(j, j + 1)], t[(j + 1, j)], t[(j + 1, j + 1)]);
    t[(j, j)] = s.a;
    t[(j, j + 1)] = s.b;
    t[(j + 1, j)] = s.c;
    t[(j + 1, j + 1)] = s.d;
    if j + 2 < n {
        rot_rows(t, j, j + 1, j + 2, s.cs, s.sn);
    }
    rot_cols(t, j, j + 1, j, s.cs, s.sn);
    rot_cols(&mut rs.z, j, j + 1, n, s.cs, s.sn);
}

/// Bring a real Schur form into Schur *canonical* form: exact zeros below the block diagonal
/// and every 2×2 block standardized (a 2×2 block with real eigenvalues is split). A no-op on
/// [`real_schur`]'s output; [`reorder_schur`] takes any quasi-triangular form, so it checks.
pub(crate) fn standardize(rs: &mut RealSchur) -> Result<()> {
    let n = rs.t.nrows();
    for j in 0..n {
        for i in j + 2..n {
            rs.t[(i, j)] = 0.0;
        }
    }
    let mut j = 0;
    while j + 1 < n {
        if rs.t[(j + 1, j)] != 0.0 {
            if j + 2 < n && rs.t[(j + 2, j + 1)] != 0.0 {
                return Err(NumericsError::NoConvergence {
                    algorithm: "real Schur form (not quasi-triangular on exit)",
                    iterations: 0,
                    context: format!("the Schur form to reorder, rows {j}..{}", j + 2),
                });
            }
            standardize_block(rs, j);
            j += 2;
        } else {
            j += 1;
        }
    }
    Ok(())
}

/// Swap two adjacent 1×1 blocks at `j1`, `j1 + 1` by a Givens rotation (always succeeds).
fn swap_1x1(rs: &mut RealSchur, j1: usize) {
    let n = rs.t.nrows();
    let j2 = j1 + 1;
    let (t11, t22) = (rs.t[(j1, j1)], rs.t[(j2, j2)]);
    // dlartg(T12, T22 − T11): the rotation taking (t12, t22 − t11) to (r, 0).
    let (f, g) = (rs.t[(j1, j2)], t22 - t11);
    let (cs, sn) = if g == 0.0 {
        (1.0, 0.0)
    } else if f == 0.0 {
        (0.0, g.signum())
    } else {
        let r = f.hypot(g).copysign(f);
        (f / r, g / r)
    };
    if j1 + 2 < n {
        rot_rows(&mut rs.t, j1, j2, j1 + 2, cs, sn);
    }
    rot_cols(&mut rs.t, j1, j2, j1, cs, sn);
    rs.t[(j1, j1)] = t22;
    rs.t[(j2, j2)] = t11;
    rot_cols(&mut rs.z, j1, j2, n, cs, sn);
}

/// The orthogonal `nd × nd` factor `V` of a Householder QR factorization of the `nd × n2` matrix
/// `m` (columns stored as rows of `m_cols`), so that the first `n2` columns of `V` span `range(m)`.
fn householder_q(m_cols: &mut [[f64; 4]; 2], nd: usize, n2: usize) -> [[f64; 4]; 4] {
    let mut v_acc = [[0.0; 4]; 4];
    for (i, row) in v_acc.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for c in 0..n2 {
        // dlarfg on m[c.., c].
        let alpha = m_cols[c][c];
        let xnorm = (c + 1..nd)
            .map(|i| m_cols[c][i].powi(2))
            .sum::<f64>()
            .sqrt();
        if xnorm == 0.0 {
            continue;
        }
        let beta = -sign(alpha.hypot(xnorm), alpha);
        let tau = (beta - alpha) / beta;
        let mut v = [0.0; 4];
        v[c] = 1.0;
        for i in c + 1..nd {
            v[i] = m_cols[c][i] / (alpha - beta);
        }
        // Apply H = I − τ v vᵀ to the remaining columns of m, and V ← V H.
        for col in m_cols.iter_mut().take(n2).skip(c) {
            let dot: f64 = (c..nd).map(|i| v[i] * col[i]).sum();
            for i in c..nd {
                col[i] -= tau * v[i] * dot;
            }
        }
        for row in v_acc.iter_mut().take(nd) {
            let dot: f64 = (c..nd).map(|i| row[i] * v[i]).sum();
            for i in c..nd {
                row[i] -= tau * dot * v[i];
            }
        }
    }
    v_acc
}

/// `Vᵀ D V` for `nd × nd` arrays.
fn similarity(v: &[[f64; 4]; 4], d: &[[f64; 4]; 4], nd: usize) -> [[f64; 4]; 4] {
    let mut dv = [[0.0; 4]; 4];
    for i in 0..nd {
        for j in 0..nd {
            dv[i][j] = (0..nd).map(|k| d[i][k] * v[k][j]).sum();
        }
    }
    let mut out = [[0.0; 4]; 4];
    for i in 0..nd {
        for j in 0..nd {
            out[i][j] = (0..nd).map(|k| v[k][i] * dv[k][j]).sum();
        }
    }
    out
}

/// `‖D V − V D̃‖_F` for `nd × nd` arrays.
fn residual_fro(d: &[[f64; 4]; 4], v: &[[f64; 4]; 4], dt: &[[f64; 4]; 4], nd: usize) -> f64 {
    let mut sum = 0.0;
    for i in 0..nd {
        for j in 0..nd {
            let dv: f64 = (0..nd).map(|k| d[i][k] * v[k][j]).sum();
            let vd: f64 = (0..nd).map(|k| v[i][k] * dt[k][j]).sum();
            sum += (dv - vd).powi(2);
        }
    }
    sum.sqrt()
}

/// LAPACK `dlaexc` for blocks of sizes `n1`, `n2` (at least one of them 2) starting at `j1`.
/// Returns `false` (and leaves `T`, `Z` untouched) if the swap fails the stability tests.
fn swap_with_2x2(rs: &mut RealSchur, j1: usize, n1: usize, n2: usize) -> bool {
    let n = rs.t.nrows();
    let nd = n1 + n2;
    let mut d = [[0.0; 4]; 4];
    for (i, row) in d.iter_mut().enumerate().take(nd) {
        for (j, v) in row.iter_mut().enumerate().take(nd) {
            *v = rs.t[(j1 + i, j1 + j)];
        }
    }
    let dnorm = d.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    let thresh = (10.0 * EPS * dnorm).max(SMLNUM);

    // T11 X − X T22 = T12, i.e. T11 X + X (−T22) = T12.
    let t11 = get_block(&rs.t, j1, j1, n1, n1);
    let t12 = get_block(&rs.t, j1, j1 + n1, n1, n2);
    let mut neg_t22 = get_block(&rs.t, j1 + n1, j1 + n1, n2, n2);
    neg_t22.iter_mut().flatten().for_each(|v| *v = -*v);
    let smin = (EPS * dnorm).max(SMLNUM);
    let (x, _) = solve_block(&t11, n1, &neg_t22, n2, &t12, smin);

    // [−X; I] spans the invariant subspace of T22's eigenvalues.
    let mut m_cols = [[0.0; 4]; 2];
    for (c, col) in m_cols.iter_mut().enumerate().take(n2) {
        for (i, v) in col.iter_mut().enumerate().take(n1) {
            *v = -x[i][c];
        }
        col[n1 + c] = 1.0;
    }
    let v = householder_q(&mut m_cols, nd, n2);

    // Provisional swap on the diagonal block and the two stability tests.
    let mut dt = similarity(&v, &d, nd);
    let mut weak = 0.0f64;
    for row in dt.iter_mut().take(nd).skip(n2) {
        for val in row.iter_mut().take(n2) {
            weak = weak.max(val.abs());
            *val = 0.0;
        }
    }
    if n1 == 1 {
        weak = weak.max((dt[nd - 1][nd - 1] - d[0][0]).abs());
        dt[nd - 1][nd - 1] = d[0][0];
    }
    if n2 == 1 {
        weak = weak.max((dt[0][0] - d[nd - 1][nd - 1]).abs());
        dt[0][0] = d[nd - 1][nd - 1];
    }
    if weak > thresh {
        return false;
    }
    // Strong test (Bai & Demmel, with the Frobenius norms and factor 20 of LAPACK `dtgex2`):
    // ‖D V − V D̃‖_F = ‖D − V D̃ Vᵀ‖_F, evaluated with one product on each side.
    let d_fro = d.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    let strong = residual_fro(&d, &v, &dt, nd);
    if strong > (20.0 * EPS * d_fro).max(SMLNUM) {
        return false;
    }

    // Accept: T[J, j1..] ← Vᵀ T[J, j1..], T[0..j1+nd, J] ← T V, Z[:, J] ← Z V.
    apply_left_t(&mut rs.t, &v, j1, nd, j1 + nd);
    apply_right(&mut rs.t, &v, j1, nd, j1);
    apply_right(&mut rs.z, &v, j1, nd, n);
    for (i, row) in dt.iter().enumerate().take(nd) {
        for (j, val) in row.iter().enumerate().take(nd) {
            rs.t[(j1 + i, j1 + j)] = *val;
        }
    }
    if n2 == 2 {
        standardize_block(rs, j1);
    }
    if n1 == 2 {
        standardize_block(rs, j1 + n2);
    }
    true
}

/// Rows `j1..j1+nd` of `t`, columns `from..`: multiply by `Vᵀ` from the left.
fn apply_left_t(t: &mut DMatrix<f64>, v: &[[f64; 4]; 4], j1: usize, nd: usize, from: usize) {
    let mut tmp = [0.0; 4];
    for k in from..t.ncols() {
        for (i, out) in tmp.iter_mut().enumerate().take(nd) {
            *out = (0..nd).map(|r| v[r][i] * t[(j1 + r, k)]).sum();
        }
        for (i, val) in tmp.iter().enumerate().take(nd) {
            t[(j1 + i, k)] = *val;
        }
    }
}

/// Columns `j1..j1+nd` of `m`, rows `0..to`: multiply by `V` from the right.
fn apply_right(m: &mut DMatrix<f64>, v: &[[f64; 4]; 4], j1: usize, nd: usize, to: usize) {
    let mut tmp = [0.0; 4];
    for k in 0..to {
        for (j, out) in tmp.iter_mut().enumerate().take(nd) {
            *out = (0..nd).map(|c| m[(k, j1 + c)] * v[c][j]).sum();
        }
        for (j, val) in tmp.iter().enumerate().take(nd) {
            m[(k, j1 + j)] = *val;
        }
    }
}

/// Swap the adjacent blocks of sizes `n1`, `n2` at `j1` (`dlaexc`), or report that the
/// eigenvalues are too close to be swapped stably.
fn swap(rs: &mut RealSchur, j1: usize, n1: usize, n2: usize) -> Result<()> {
    if n1 == 1 && n2 == 1 {
        swap_1x1(rs, j1);
        return Ok(());
    }
    if swap_with_2x2(rs, j1, n1, n2) {
        Ok(())
    } else {
        Err(NumericsError::Singular(format!(
            "ordered Schur form: swapping the {n1}×{n1} and {n2}×{n2} blocks at row {j1} failed \
             the stability test of dlaexc (eigenvalues too close to separate)"
        )))
    }
}

/// Is there a 2×2 block starting at row `i`?
fn pair_at(t: &DMatrix<f64>, i: usize) -> bool {
    i + 1 < t.nrows() && t[(i + 1, i)] != 0.0
}

/// LAPACK `dtrexc` for the upward direction: move the block starting at `ifst` up to start at
/// `ilst < ifst` (both block starts), by successive swaps with the block above. A 2×2 block that
/// splits into two real eigenvalues on the way is carried on as two 1×1 blocks.
fn move_block_up(rs: &mut RealSchur, ifst: usize, ilst: usize) -> Result<()> {
    let mut nbf = if pair_at(&rs.t, ifst) { 2 } else { 1 };
    let mut here = ifst;
    while here > ilst {
        let nbnext = if here >= 2 && rs.t[(here - 1, here - 2)] != 0.0 {
            2
        } else {
            1
        };
        if nbf <= 2 {
            swap(rs, here - nbnext, nbnext, nbf)?;
            here -= nbnext;
            if nbf == 2 && rs.t[(here + 1, here)] == 0.0 {
                nbf = 3;
            }
        } else {
            // Two 1×1 blocks at `here` and `here + 1`, swapped one at a time.
            swap(rs, here - nbnext, nbnext, 1)?;
            if nbnext == 1 {
                swap(rs, here, 1, 1)?;
                here -= 1;
            } else if rs.t[(here, here - 1)] != 0.0 {
                // The 2×2 block above did not split.
                swap(rs, here - 1, 2, 1)?;
                here -= 2;
            } else {
                swap(rs, here, 1, 1)?;
                swap(rs, here - 1, 1, 1)?;
                here -= 2;
            }
        }
    }
    Ok(())
}

/// The eigenvalues of the diagonal block at `k` (`p = 1` or 2), the first with Im ≥ 0.
fn block_eigenvalues(t: &DMatrix<f64>, k: usize, p: usize) -> (Complex64, Complex64) {
    if p == 1 {
        let l = Complex64::new(t[(k, k)], 0.0);
        return (l, l);
    }
    // Standardized: equal diagonal, b c < 0.
    let re = t[(k, k)];
    let im = t[(k, k + 1)].abs().sqrt() * t[(k + 1, k)].abs().sqrt();
    (Complex64::new(re, im), Complex64::new(re, -im))
}

/// Reorder an existing real Schur form in place so the selected eigenvalues lead `T` (LAPACK
/// `dtrsen`'s loop). A complex pair is selected as a whole if `select` holds for either member.
/// Returns the number of selected eigenvalues. The form is first brought to Schur canonical
/// form, so any output of [`real_schur`] is accepted.
pub fn reorder_schur(rs: &mut RealSchur, select: impl Fn(Complex64) -> bool) -> Result<usize> {
    standardize(rs)?;
    let n = rs.t.nrows();
    let (mut ks, mut k) = (0, 0);
    while k < n {
        let p = if pair_at(&rs.t, k) { 2 } else { 1 };
        let (l1, l2) = block_eigenvalues(&rs.t, k, p);
        if select(l1) || (p == 2 && select(l2)) {
            if k != ks {
                move_block_up(rs, k, ks)?;
            }
            ks += p;
        }
        k += p;
    }
    Ok(ks)
}

/// The real Schur form `A = Z T Zᵀ` of a square matrix, reordered so the eigenvalues for which
/// `select` holds come first (a complex pair is selected as a whole, judged by either member);
/// returns the form and the number `k` of selected eigenvalues, so `T[..k, ..k]` carries them and
/// `Z[:, ..k]` spans their invariant subspace.
///
/// Errors: [`NumericsError::Dimension`] / [`NumericsError::NonFinite`] on bad input,
/// [`NumericsError::NoConvergence`] from the Schur form, [`NumericsError::Singular`] if a swap is
/// rejected by the stability test.
pub fn ordered_schur(
    a: &DMatrix<f64>,
    select: impl Fn(Complex64) -> bool,
) -> Result<(RealSchur, usize)> {
    let mut rs = real_schur(a)?;
    let k = reorder_schur(&mut rs, select)?;
    Ok((rs, k))
}

/// Ordered Schur form with the open left half-plane (Re λ < 0) first.
pub fn stable_first(a: &DMatrix<f64>) -> Result<(RealSchur, usize)> {
    ordered_schur(a, |l| l.re < 0.0)
}

/// Ordered Schur form with the open right half-plane (Re λ > 0) first.
pub fn anti_stable_first(a: &DMatrix<f64>) -> Result<(RealSchur, usize)> {
    ordered_schur(a, |l| l.re > 0.0)
}
