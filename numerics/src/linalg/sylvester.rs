//! Sylvester equation `A X + X B = C` by the Bartels–Stewart algorithm.
//!
//! Bartels & Stewart, "Solution of the matrix equation AX + XB = C", Comm. ACM 15(9), 1972,
//! 820–826. Both coefficients are reduced to real Schur form, `A = U S Uᵀ`, `B = V T Vᵀ`; the
//! quasi-triangular equation `S Y + Y T = Uᵀ C V` is solved block by block (1×1 and 2×2 diagonal
//! blocks, the order of LAPACK `dtrsyl`), and `X = U Y Vᵀ`.
//!
//! The small systems of at most 4 unknowns are solved as LAPACK `dlasy2` does: Gaussian
//! elimination with complete pivoting, a pivot below `smin = max(ε·max|entry|, tiny)` marking a
//! (numerically) singular equation. This file also holds the quasi-triangular Stein solver used
//! by [`crate::linalg::lyapunov::dlyap`], since it shares those kernels. No overflow scaling is
//! done (the `scale` output of `dtrsyl` is always 1 here): inputs are validated finite and the
//! solvers return [`NumericsError::Singular`] long before overflow could occur.

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::linalg::eig::quasi_triangular_eigenvalues;
use crate::linalg::eig::real_schur;
use crate::types::state_space::{check_finite, check_shape};

/// The equation is declared singular when `min |λᵢ(A) + μⱼ(B)| ≤ SEPARATION_RTOL · scale`, with
/// `scale = max(‖A‖_F, ‖B‖_F)`. Below this the solution would carry no correct digit worth having
/// (its relative error is about ε·scale / separation ≥ 10⁻³).
pub const SEPARATION_RTOL: f64 = 1e3 * f64::EPSILON;

/// A 2×2 array holding a 1×1 or 2×2 block (unused entries are zero).
pub(crate) type Block = [[f64; 2]; 2];

/// Solve the `dim × dim` system `k x = b` (`dim ≤ 4`) in place by Gaussian elimination with
/// complete pivoting. A pivot smaller than `smin` is replaced by `smin` (as `dlasy2` does) and
/// reported by returning `true`. On return `b` holds `x`.
pub(crate) fn solve_small(k: &mut [[f64; 4]; 4], b: &mut [f64; 4], dim: usize, smin: f64) -> bool {
    let mut col_of = [0usize, 1, 2, 3];
    let mut perturbed = false;
    for p in 0..dim {
        let (mut pi, mut pj, mut best) = (p, p, -1.0);
        for (i, row) in k.iter().enumerate().take(dim).skip(p) {
            for (j, v) in row.iter().enumerate().take(dim).skip(p) {
                if v.abs() > best {
                    best = v.abs();
                    pi = i;
                    pj = j;
                }
            }
        }
        k.swap(p, pi);
        b.swap(p, pi);
        if pj != p {
            for row in k.iter_mut() {
                row.swap(p, pj);
            }
            col_of.swap(p, pj);
        }
        if k[p][p].abs() < smin {
            k[p][p] = smin;
            perturbed = true;
        }
        let pivot_row = k[p];
        for i in p + 1..dim {
            let f = k[i][p] / pivot_row[p];
            k[i][p] = 0.0;
            for (kij, kpj) in k[i][p + 1..dim].iter_mut().zip(&pivot_row[p + 1..dim]) {
                *kij -= f * kpj;
            }
            b[i] -= f * b[p];
        }
    }
    let mut x = [0.0; 4];
    for p in (0..dim).rev() {
        let mut s = b[p];
        for j in p + 1..dim {
            s -= k[p][j] * x[j];
        }
        x[p] = s / k[p][p];
    }
    for p in 0..dim {
        b[col_of[p]] = x[p];
    }
    perturbed
}

/// Solve the small Sylvester equation `s y + y r = f` for the `p × q` block `y` (`p, q ∈ {1, 2}`)
/// through its Kronecker form `(I ⊗ s + rᵀ ⊗ I) vec y = vec f` (`dlasy2`). Returns `y` and whether
/// a pivot had to be perturbed.
pub(crate) fn solve_block(
    s: &Block,
    p: usize,
    r: &Block,
    q: usize,
    f: &Block,
    smin: f64,
) -> (Block, bool) {
    solve_kronecker(p, q, f, smin, |i, kk, l, j| {
        let mut v = 0.0;
        if j == l {
            v += s[i][kk];
        }
        if i == kk {
            v += r[l][j];
        }
        v
    })
}

/// Solve the small Stein equation `s y r − y = f` for the `p × q` block `y` through
/// `(rᵀ ⊗ s − I) vec y = vec f`.
fn solve_block_stein(
    s: &Block,
    p: usize,
    r: &Block,
    q: usize,
    f: &Block,
    smin: f64,
) -> (Block, bool) {
    solve_kronecker(p, q, f, smin, |i, kk, l, j| {
        s[i][kk] * r[l][j] - if i == kk && j == l { 1.0 } else { 0.0 }
    })
}

/// Solve `K vec y = vec f` for the `p × q` block `y`, where the Kronecker-form matrix `K` has
/// entry `entry(i, kk, l, j)` at row `i + p·j`, column `kk + p·l` (column-major `vec`), with
/// [`solve_small`]. Returns `y` and whether a pivot had to be perturbed.
#[allow(clippy::needless_range_loop)] // Kronecker indices read clearer than iterator chains
fn solve_kronecker(
    p: usize,
    q: usize,
    f: &Block,
    smin: f64,
    entry: impl Fn(usize, usize, usize, usize) -> f64,
) -> (Block, bool) {
    let mut k = [[0.0; 4]; 4];
    let mut b = [0.0; 4];
    for j in 0..q {
        for i in 0..p {
            let row = i + p * j;
            b[row] = f[i][j];
            for l in 0..q {
                for kk in 0..p {
                    k[row][kk + p * l] = entry(i, kk, l, j);
                }
            }
        }
    }
    let perturbed = solve_small(&mut k, &mut b, p * q, smin);
    let mut y = [[0.0; 2]; 2];
    for j in 0..q {
        for i in 0..p {
            y[i][j] = b[i + p * j];
        }
    }
    (y, perturbed)
}

/// The diagonal blocks `(start, size)` of the leading `m × m` part of an upper quasi-triangular
/// matrix; a nonzero subdiagonal entry opens a 2×2 block.
pub(crate) fn diagonal_blocks(t: &DMatrix<f64>, m: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::with_capacity(m);
    let mut i = 0;
    while i < m {
        if i + 1 < m && t[(i + 1, i)] != 0.0 {
            out.push((i, 2));
            i += 2;
        } else {
            out.push((i, 1));
            i += 1;
        }
    }
    out
}

/// Copy the `p × q` block of `t` at `(i, j)` into a [`Block`].
pub(crate) fn get_block(t: &DMatrix<f64>, i: usize, j: usize, p: usize, q: usize) -> Block {
    let mut b = [[0.0; 2]; 2];
    for (a, row) in b.iter_mut().enumerate().take(p) {
        for (c, v) in row.iter_mut().enumerate().take(q) {
            *v = t[(i + a, j + c)];
        }
    }
    b
}

/// Largest absolute entry of the leading `m × m` part of `t`.
fn max_abs(t: &DMatrix<f64>, m: usize) -> f64 {
    let mut mx = 0.0f64;
    for j in 0..m {
        for i in 0..m {
            mx = mx.max(t[(i, j)].abs());
        }
    }
    mx
}

/// Pivot floor of the small systems (`dtrsyl`'s `SMIN`).
fn pivot_floor(s: &DMatrix<f64>, m: usize, r: &DMatrix<f64>) -> f64 {
    (f64::EPSILON * max_abs(s, m).max(max_abs(r, r.nrows()))).max(f64::MIN_POSITIVE / f64::EPSILON)
}

/// Solve `S Y + Y R = F` in place (`F` is `m × n` on entry, `Y` on exit), `S` the leading
/// `m × m` part of an upper quasi-triangular matrix and `R` (`n × n`) upper quasi-triangular.
///
/// Column blocks of `R` are taken left to right, row blocks of `S` bottom to top (`dtrsyl`,
/// TRANA = TRANB = 'N', ISGN = 1). Returns [`NumericsError::Singular`] if a small system is singular
/// to working precision, i.e. `S` and `−R` share an eigenvalue.
pub(crate) fn solve_quasi_triangular(
    s: &DMatrix<f64>,
    m: usize,
    r: &DMatrix<f64>,
    f: &mut DMatrix<f64>,
) -> Result<()> {
    let n = r.nrows();
    let smin = pivot_floor(s, m, r);
    let s_blocks = diagonal_blocks(s, m);
    for &(l, q) in &diagonal_blocks(r, n) {
        // F[:, L] −= Y[:, 0..l] R[0..l, L]: the columns already solved.
        for jj in l..l + q {
            for j in 0..l {
                let rjl = r[(j, jj)];
                if rjl != 0.0 {
                    for i in 0..m {
                        f[(i, jj)] -= f[(i, j)] * rjl;
                    }
                }
            }
        }
        let r_ll = get_block(r, l, l, q, q);
        for &(k, p) in s_blocks.iter().rev() {
            let mut rhs = [[0.0; 2]; 2];
            for (a, row) in rhs.iter_mut().enumerate().take(p) {
                for (c, v) in row.iter_mut().enumerate().take(q) {
                    let mut acc = f[(k + a, l + c)];
                    for i in k + p..m {
                        acc -= s[(k + a, i)] * f[(i, l + c)];
                    }
                    *v = acc;
                }
            }
            let s_kk = get_block(s, k, k, p, p);
            let (y, perturbed) = solve_block(&s_kk, p, &r_ll, q, &rhs, smin);
            if perturbed {
                return Err(NumericsError::Singular(format!(
                    "Sylvester equation: diagonal blocks at rows {k} and {l} have eigenvalues \
                     λ, μ with λ + μ ≈ 0"
                )));
            }
            for (a, row) in y.iter().enumerate().take(p) {
                for (c, v) in row.iter().enumerate().take(q) {
                    f[(k + a, l + c)] = *v;
                }
            }
        }
    }
    Ok(())
}

/// Solve the Stein equation `S W R − W = F` in place (`F` is `m × n`), `S` (`m × m`) and `R`
/// (`n × n`) upper quasi-triangular. Column blocks left to right, row blocks bottom to top; the
/// products with already solved blocks are accumulated once per column block so the cost stays
/// O(m n (m + n)). [`NumericsError::Singular`] if `λᵢ(S) μⱼ(R) ≈ 1`.
pub(crate) fn solve_stein_quasi_triangular(
    s: &DMatrix<f64>,
    r: &DMatrix<f64>,
    f: &mut DMatrix<f64>,
) -> Result<()> {
    let (m, n) = (s.nrows(), r.nrows());
    let smin = pivot_floor(s, m, r).max(f64::EPSILON);
    let s_blocks = diagonal_blocks(s, m);
    let mut v = DMatrix::<f64>::zeros(m, 2);
    let mut sv = DMatrix::<f64>::zeros(m, 2);
    for &(l, q) in &diagonal_blocks(r, n) {
        // V = W[:, 0..l] R[0..l, L] (solved columns), then F[:, L] −= S V.
        v.fill(0.0);
        for c in 0..q {
            for j in 0..l {
                let rjl = r[(j, l + c)];
                if rjl != 0.0 {
                    for i in 0..m {
                        v[(i, c)] += f[(i, j)] * rjl;
                    }
                }
            }
        }
        sv.fill(0.0);
        for c in 0..q {
            for kk in 0..m {
                let vk = v[(kk, c)];
                if vk != 0.0 {
                    for i in 0..=kk.min(m - 1) {
                        sv[(i, c)] += s[(i, kk)] * vk;
                    }
                    if kk + 1 < m {
                        sv[(kk + 1, c)] += s[(kk + 1, kk)] * vk;
                    }
                }
            }
        }
        for c in 0..q {
            for i in 0..m {
                f[(i, l + c)] -= sv[(i, c)];
            }
        }
        let r_ll = get_block(r, l, l, q, q);
        for &(k, p) in s_blocks.iter().rev() {
            // acc = F_KL − (Σ_{i>K} S_Ki W_iL) R_LL
            let mut sw = [[0.0; 2]; 2];
            for (a, row) in sw.iter_mut().enumerate().take(p) {
                for (c, val) in row.iter_mut().enumerate().take(q) {
                    let mut acc = 0.0;
                    for i in k + p..m {
                        acc += s[(k + a, i)] * f[(i, l + c)];
                    }
                    *val = acc;
                }
            }
            let mut rhs = [[0.0; 2]; 2];
            for a in 0..p {
                for c in 0..q {
                    let mut acc = f[(k + a, l + c)];
                    for e in 0..q {
                        acc -= sw[a][e] * r_ll[e][c];
                    }
                    rhs[a][c] = acc;
                }
            }
            let s_kk = get_block(s, k, k, p, p);
            let (y, perturbed) = solve_block_stein(&s_kk, p, &r_ll, q, &rhs, smin);
            if perturbed {
                return Err(NumericsError::Singular(format!(
                    "Stein equation: diagonal blocks at rows {k} and {l} have eigenvalues λ, μ \
                     with λ μ ≈ 1"
                )));
            }
            for (a, row) in y.iter().enumerate().take(p) {
                for (c, val) in row.iter().enumerate().take(q) {
                    f[(k + a, l + c)] = *val;
                }
            }
        }
    }
    Ok(())
}

/// Validate a square coefficient matrix, naming it in the error.
pub(crate) fn check_square(name: &str, m: &DMatrix<f64>) -> Result<usize> {
    let n = m.nrows();
    check_shape(name, m, n, n)?;
    check_finite(name, m)?;
    Ok(n)
}

/// Solve `A X + X B = C` (`A` m×m, `B` n×n, `C` m×n) by Bartels–Stewart.
///
/// Errors: [`NumericsError::Dimension`] / [`NumericsError::NonFinite`] on bad input;
/// [`NumericsError::Singular`] when `A` and `−B` share an eigenvalue to working precision, i.e.
/// `min |λᵢ(A) + μⱼ(B)| ≤ SEPARATION_RTOL · max(‖A‖_F, ‖B‖_F)`;
/// [`NumericsError::NoConvergence`] if a Schur form does not converge.
pub fn sylvester(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let m = check_square("Sylvester A", a)?;
    let n = check_square("Sylvester B", b)?;
    check_shape("Sylvester C", c, m, n)?;
    check_finite("Sylvester C", c)?;
    if m == 0 || n == 0 {
        return Ok(DMatrix::zeros(m, n));
    }
    let sa = real_schur(a)?;
    let sb = real_schur(b)?;
    let ea = quasi_triangular_eigenvalues(&sa.t);
    let eb = quasi_triangular_eigenvalues(&sb.t);
    let sep = ea
        .iter()
        .flat_map(|x| eb.iter().map(move |y| (x + y).norm()))
        .fold(f64::INFINITY, f64::min);
    let scale = a.norm().max(b.norm());
    if sep <= SEPARATION_RTOL * scale {
        return Err(NumericsError::Singular(format!(
            "Sylvester equation: A and −B share an eigenvalue (min |λ(A) + μ(B)| = {sep:e}, \
             tolerance {:e})",
            SEPARATION_RTOL * scale
        )));
    }
    let mut f = sa.z.transpose() * c * &sb.z;
    solve_quasi_triangular(&sa.t, m, &sb.t, &mut f)?;
    Ok(&sa.z * f * sb.z.transpose())
}
