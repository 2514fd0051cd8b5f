//! Real Schur form by Householder Hessenberg reduction and the Francis double-shift QR
//! iteration: a port of LAPACK's small-matrix path (Anderson et al., *LAPACK Users' Guide*,
//! 3rd ed., SIAM 1999).
//!
//! 1. `dgehd2`: `A = Q H Qᵀ` with `H` upper Hessenberg, by n − 2 Householder reflectors
//!    (Golub & Van Loan, *Matrix Computations*, §7.4.3); `dorghr` (`dorg2r`) then accumulates
//!    `Q = H₁ H₂ ⋯ H_{n−2}` backwards, touching only the trailing block each reflector acts on.
//! 2. `dlahqr`: the implicit double-shift QR iteration of Francis ("The QR transformation",
//!    Computer J. 4 (1961/62) 265–271 and 332–345; Golub & Van Loan §7.5), with
//!    - the deflation criterion of Ahues & Tisseur (LAPACK Working Note 122, 1997): a subdiagonal
//!      `h(k,k−1)` is set to zero when it is negligible against the 2×2 window it sits in, not
//!      only against `|h(k−1,k−1)| + |h(k,k)|`;
//!    - the search for two consecutive small subdiagonals, to start the bulge lower;
//!    - exceptional shifts after `KEXSH = 10` iterations without deflation (from the top of the
//!      active block) and after 2·KEXSH (from its bottom), as in current LAPACK (3.7 used 6);
//!    - 3×3 (and, at the bottom, 2×2) reflectors chasing the bulge, applied inline to `H` and
//!      accumulated into `Z`;
//!    - every 2×2 block that splits off standardized by `dlanv2`: equal diagonal and
//!      off-diagonal entries of opposite sign for a complex pair, split into two 1×1 blocks when
//!      its eigenvalues are real;
//!    - at most `ITMAX = 30 · max(10, n)` iterations per deflation, then
//!      [`NumericsError::NoConvergence`].
//!
//! No balancing: callers that want it (the Riccati solver) balance before. The inner loops
//! index the column-major storage directly (`h[i + j·n]`) and allocate nothing.

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::linalg::eig::RealSchur;

/// LAPACK `dlamch('P')` (relative precision, the `ULP` of `dlahqr`).
const ULP: f64 = f64::EPSILON;
/// LAPACK `dlamch('S')`.
const SAFMIN: f64 = f64::MIN_POSITIVE;
/// Iterations without deflation before an exceptional shift (current LAPACK `dlahqr`).
const KEXSH: usize = 10;
/// Exceptional-shift constants of `dlahqr`.
const DAT1: f64 = 0.75;
const DAT2: f64 = -0.4375;

/// Fortran `SIGN(x, y)`: `|x|` with the sign of `y`.
fn sign(x: f64, y: f64) -> f64 {
    x.abs().copysign(y)
}

/// `√(a² + b²)` without the cost of `hypot` when squaring can neither overflow nor underflow.
fn pythag(a: f64, b: f64) -> f64 {
    const LO: f64 = 1e-150;
    const HI: f64 = 1e150;
    let (x, y) = (a.abs(), b.abs());
    let big = x.max(y);
    if big < HI && x.min(y) > LO {
        (x * x + y * y).sqrt()
    } else {
        x.hypot(y)
    }
}

/// BLAS `dnrm2` (plain sum of squares when safe, scaled otherwise).
fn nrm2(x: &[f64]) -> f64 {
    let ss: f64 = x.iter().map(|v| v * v).sum();
    if ss.is_finite() && ss > 1e-280 {
        ss.sqrt()
    } else {
        x.iter().fold(0.0, |acc: f64, v| acc.hypot(*v))
    }
}

/// LAPACK `dlarfg`: the reflector `I − τ v vᵀ`, `v = [1; x']`, taking `[α; x]` to `[β; 0]`.
/// Overwrites `alpha` with β and `x` with `x'`; returns τ (0 when `x` is already zero).
fn larfg(alpha: &mut f64, x: &mut [f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let mut xnorm = nrm2(x);
    if xnorm == 0.0 {
        return 0.0;
    }
    let mut beta = -sign(pythag(*alpha, xnorm), *alpha);
    // dlamch('S') / dlamch('E'): rescale when β would lose accuracy to underflow.
    let safmin = SAFMIN / (0.5 * f64::EPSILON);
    let mut knt = 0;
    if beta.abs() < safmin {
        let rsafmn = 1.0 / safmin;
        while beta.abs() < safmin && knt < 20 {
            knt += 1;
            x.iter_mut().for_each(|v| *v *= rsafmn);
            beta *= rsafmn;
            *alpha *= rsafmn;
        }
        xnorm = nrm2(x);
        beta = -sign(pythag(*alpha, xnorm), *alpha);
    }
    let tau = (beta - *alpha) / beta;
    let scal = 1.0 / (*alpha - beta);
    x.iter_mut().for_each(|v| *v *= scal);
    for _ in 0..knt {
        beta *= safmin;
    }
    *alpha = beta;
    tau
}

/// [`larfg`] for the bulge chase's `[α; x]` of length `nr` ≤ 3 held in `v`, without the
/// scaled norm when no square can overflow or underflow (entries of magnitude 1e±140).
#[inline]
fn larfg_small(v: &mut [f64; 3], nr: usize) -> f64 {
    const LO: f64 = 1e-140;
    const HI: f64 = 1e140;
    let x2 = if nr == 3 { v[2] } else { 0.0 };
    let (alpha, x1) = (v[0], v[1]);
    if x1 == 0.0 && x2 == 0.0 {
        return 0.0;
    }
    let big = alpha.abs().max(x1.abs()).max(x2.abs());
    if !(LO..=HI).contains(&big) {
        let (head, tail) = v.split_at_mut(1);
        return larfg(&mut head[0], &mut tail[..nr - 1]);
    }
    let beta = -sign((alpha * alpha + x1 * x1 + x2 * x2).sqrt(), alpha);
    let scal = 1.0 / (alpha - beta);
    v[0] = beta;
    v[1] = x1 * scal;
    v[2] = x2 * scal;
    (beta - alpha) / beta
}

/// Check that `a` is square and finite; returns its order.
fn check_input(a: &DMatrix<f64>, what: &str) -> Result<usize> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(NumericsError::Dimension(format!(
            "{what} needs a square matrix, got {}×{}",
            n,
            a.ncols()
        )));
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(NumericsError::NonFinite(format!(
            "matrix passed to the {what}"
        )));
    }
    Ok(n)
}

/// LAPACK `dgehd2` on the column-major `h` (order `n`): on return the upper Hessenberg part
/// holds `H`, and column `i` below the subdiagonal holds the tail of reflector `i`, whose τ is
/// `tau[i]`. `w` is workspace of length `n`.
fn gehd2(h: &mut [f64], n: usize, tau: &mut [f64], w: &mut [f64]) {
    for i in 0..n.saturating_sub(2) {
        // Reflector annihilating h(i+2.., i).
        let col = i * n;
        let (head, tail) = h[col + i + 1..col + n].split_at_mut(1);
        let t = larfg(&mut head[0], tail);
        tau[i] = t;
        if t == 0.0 {
            continue;
        }
        let beta = h[col + i + 1];
        h[col + i + 1] = 1.0;
        // From the right on h(0..n, i+1..n): w = h(:, i+1..) v, then h(:, i+1+k) −= τ v_k w.
        let (left, right) = h.split_at_mut(col + n);
        let v = &left[col + i + 1..col + n];
        w.iter_mut().for_each(|x| *x = 0.0);
        for (k, &vk) in v.iter().enumerate() {
            let c = &right[k * n..(k + 1) * n];
            w.iter_mut().zip(c).for_each(|(x, &y)| *x += vk * y);
        }
        for (k, &vk) in v.iter().enumerate() {
            let c = &mut right[k * n..(k + 1) * n];
            let f = t * vk;
            c.iter_mut().zip(w.iter()).for_each(|(y, &x)| *y -= f * x);
        }
        // From the left on h(i+1..n, i+1..n): each column c −= τ (vᵀ c) v.
        for j in i + 1..n {
            let c = &mut right[(j - i - 1) * n + i + 1..(j - i) * n];
            let dot: f64 = v.iter().zip(c.iter()).map(|(a, b)| a * b).sum();
            let f = t * dot;
            c.iter_mut().zip(v).for_each(|(y, &x)| *y -= f * x);
        }
        h[col + i + 1] = beta;
    }
}

/// LAPACK `dorghr`: the orthogonal `Q = H₀ H₁ ⋯ H_{n−3}` from the reflectors `gehd2` left in
/// `h`, accumulated backwards (`dorg2r`) into the column-major `q`.
fn orghr(h: &[f64], n: usize, tau: &[f64], q: &mut [f64]) {
    q.iter_mut().for_each(|x| *x = 0.0);
    for i in 0..n {
        q[i + i * n] = 1.0;
    }
    for i in (0..n.saturating_sub(2)).rev() {
        let t = tau[i];
        if t == 0.0 {
            continue;
        }
        // v = [1; h(i+2.., i)] acts on rows i+1..n; Q(:, ..=i) is untouched (e_j there).
        let v_tail = &h[i * n + i + 2..(i + 1) * n];
        for j in i + 1..n {
            let c = &mut q[j * n + i + 1..(j + 1) * n];
            let dot = c[0] + v_tail.iter().zip(&c[1..]).map(|(a, b)| a * b).sum::<f64>();
            let f = t * dot;
            c[0] -= f;
            c[1..]
                .iter_mut()
                .zip(v_tail)
                .for_each(|(y, &x)| *y -= f * x);
        }
    }
}

/// Hessenberg reduction `A = Q H Qᵀ` (`dgehd2` + `dorghr`): `H` upper Hessenberg (exact zeros
/// below the subdiagonal), `Q` orthogonal.
///
/// Errors: [`NumericsError::Dimension`] if `a` is not square, [`NumericsError::NonFinite`] if it has
/// a NaN or infinite entry.
pub fn hessenberg(a: &DMatrix<f64>) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    let n = check_input(a, "Hessenberg reduction")?;
    let (h, q) = hessenberg_unchecked(a, n);
    Ok((h, q))
}

fn hessenberg_unchecked(a: &DMatrix<f64>, n: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut h = a.clone();
    let mut q = DMatrix::<f64>::zeros(n, n);
    let mut tau = vec![0.0; n];
    let mut w = vec![0.0; n];
    gehd2(h.as_mut_slice(), n, &mut tau, &mut w);
    orghr(h.as_slice(), n, &tau, q.as_mut_slice());
    let hs = h.as_mut_slice();
    for j in 0..n {
        for i in j + 2..n {
            hs[i + j * n] = 0.0;
        }
    }
    (h, q)
}

/// Result of [`lanv2`]: the standardized block and the rotation that produced it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Lanv2 {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub d: f64,
    pub cs: f64,
    pub sn: f64,
}

/// LAPACK `dlanv2`: the Schur factorization of a real 2×2 matrix in standardized form,
/// `[a b; c d] = [cs −sn; sn cs] [aa bb; cc dd] [cs sn; −sn cs]` with either `cc = 0` (real
/// eigenvalues) or `aa = dd` and `bb cc < 0` (a complex pair).
pub(crate) fn lanv2(a: f64, b: f64, c: f64, d: f64) -> Lanv2 {
    const MULTPL: f64 = 4.0;
    if c == 0.0 {
        return Lanv2 {
            a,
            b,
            c,
            d,
            cs: 1.0,
            sn: 0.0,
        };
    }
    if b == 0.0 {
        // Swap rows and columns.
        return Lanv2 {
            a: d,
            b: -c,
            c: 0.0,
            d: a,
            cs: 0.0,
            sn: 1.0,
        };
    }
    if a - d == 0.0 && b.signum() != c.signum() {
        return Lanv2 {
            a,
            b,
            c,
            d,
            cs: 1.0,
            sn: 0.0,
        };
    }
    let p = 0.5 * (a - d);
    let bcmax = b.abs().max(c.abs());
    let bcmis = b.abs().min(c.abs()) * b.signum() * c.signum();
    let scale = p.abs().max(bcmax);
    let z = (p / scale) * p + (bcmax / scale) * bcmis;
    if z >= MULTPL * ULP {
        // Real eigenvalues: compute a and d, then b and the rotation.
        let z = p + sign(scale.sqrt() * z.sqrt(), p);
        let tau = c.hypot(z);
        return Lanv2 {
            a: d + z,
            b: b - c,
            c: 0.0,
            d: d - (bcmax / z) * bcmis,
            cs: z / tau,
            sn: c / tau,
        };
    }
    lanv2_equalize(a, b, c, d)
}

/// The branch of `dlanv2` for complex or (almost) equal real eigenvalues: a rotation making the
/// diagonal equal, then, if the eigenvalues turn out real, a second one making it triangular.
fn lanv2_equalize(a: f64, b: f64, c: f64, d: f64) -> Lanv2 {
    // dlamch('B')^int(log(safmin/eps)/log(2)/2) = 2^−485.
    let safmn2 = 2f64.powi(-485);
    let safmx2 = 1.0 / safmn2;
    let (mut temp, mut sigma) = (a - d, b + c);
    for _ in 0..=20 {
        let scale = temp.abs().max(sigma.abs());
        if scale >= safmx2 {
            sigma *= safmn2;
            temp *= safmn2;
        } else if scale <= safmn2 {
            sigma *= safmx2;
            temp *= safmx2;
        } else {
            break;
        }
    }
    let p = 0.5 * temp;
    let tau = sigma.hypot(temp);
    let mut cs = (0.5 * (1.0 + sigma.abs() / tau)).sqrt();
    let mut sn = -(p / (tau * cs)) * sign(1.0, sigma);
    // [aa bb; cc dd] = [a b; c d] [cs −sn; sn cs], then [a b; c d] = [cs sn; −sn cs] [aa bb; cc dd].
    let (aa, bb) = (a * cs + b * sn, -a * sn + b * cs);
    let (cc, dd) = (c * cs + d * sn, -c * sn + d * cs);
    let mut b = bb * cs + dd * sn;
    let mut c = -aa * sn + cc * cs;
    let mean = 0.5 * ((aa * cs + cc * sn) + (-bb * sn + dd * cs));
    let (mut a, mut d) = (mean, mean);
    if c != 0.0 {
        if b == 0.0 {
            b = -c;
            c = 0.0;
            let t = cs;
            cs = -sn;
            sn = t;
        } else if b.signum() == c.signum() {
            // Real eigenvalues: reduce to upper triangular form.
            let (sab, sac) = (b.abs().sqrt(), c.abs().sqrt());
            let p = sign(sab * sac, c);
            let tau = 1.0 / (b + c).abs().sqrt();
            a = mean + p;
            d = mean - p;
            b -= c;
            c = 0.0;
            let (cs1, sn1) = (sab * tau, sac * tau);
            let t = cs * cs1 - sn * sn1;
            sn = cs * sn1 + sn * cs1;
            cs = t;
        }
    }
    Lanv2 { a, b, c, d, cs, sn }
}

/// Three adjacent columns `k, k+1, k+2` of a column-major matrix with `n` rows, as slices.
fn three_cols(m: &mut [f64], n: usize, k: usize) -> (&mut [f64], &mut [f64], &mut [f64]) {
    let (c0, rest) = m[k * n..(k + 3) * n].split_at_mut(n);
    let (c1, c2) = rest.split_at_mut(n);
    (c0, c1, c2)
}

/// Two adjacent columns `k, k+1` of a column-major matrix with `n` rows, as slices.
fn two_cols(m: &mut [f64], n: usize, k: usize) -> (&mut [f64], &mut [f64]) {
    m[k * n..(k + 2) * n].split_at_mut(n)
}

/// `(x, y) ← (x, y) − s (1, v2, v3)` with `s = τ (x₀ + v2 y + v3 z)` on the first `rows` rows of
/// three columns: the 3×3 reflector of the bulge chase applied from the right.
// Not inlined: as a function of its own the loop is vectorized (measured: inlined into the
// sweep it stayed scalar).
#[inline(never)]
fn reflect3_cols(cols: (&mut [f64], &mut [f64], &mut [f64]), rows: usize, v: [f64; 3]) {
    let [t1, v2, v3] = v;
    let (t2, t3) = (t1 * v2, t1 * v3);
    // Re-sliced to `rows` so the indexed loop has no bounds checks and vectorizes.
    let (c0, c1, c2) = (
        &mut cols.0[..rows],
        &mut cols.1[..rows],
        &mut cols.2[..rows],
    );
    for r in 0..rows {
        let sum = c0[r] + v2 * c1[r] + v3 * c2[r];
        c0[r] -= sum * t1;
        c1[r] -= sum * t2;
        c2[r] -= sum * t3;
    }
}

/// The 3×3 reflector of the bulge chase applied from the left to rows `k..k+3` of every column
/// of `cols` (whole columns of `n` entries, column-major).
fn reflect3_rows(cols: &mut [f64], n: usize, k: usize, v: [f64; 3]) {
    let [t1, v2, v3] = v;
    let (t2, t3) = (t1 * v2, t1 * v3);
    for col in cols.chunks_exact_mut(n) {
        let c = &mut col[k..k + 3];
        let sum = c[0] + v2 * c[1] + v3 * c[2];
        c[0] -= sum * t1;
        c[1] -= sum * t2;
        c[2] -= sum * t3;
    }
}

/// The 2×2 reflector `I − τ [1; v2][1 v2]` applied from the right to the first `rows` rows.
fn reflect2_cols(cols: (&mut [f64], &mut [f64]), rows: usize, t1: f64, v2: f64) {
    let t2 = t1 * v2;
    let (c0, c1) = (&mut cols.0[..rows], &mut cols.1[..rows]);
    for r in 0..rows {
        let sum = c0[r] + v2 * c1[r];
        c0[r] -= sum * t1;
        c1[r] -= sum * t2;
    }
}

/// BLAS `drot` on two columns, first `rows` rows: `(x, y) ← (c x + s y, c y − s x)`.
fn rot_cols(cols: (&mut [f64], &mut [f64]), rows: usize, c: f64, s: f64) {
    let (c0, c1) = cols;
    for (x, y) in c0[..rows].iter_mut().zip(c1[..rows].iter_mut()) {
        let (a, b) = (*x, *y);
        *x = c * a + s * b;
        *y = c * b - s * a;
    }
}

/// Is the subdiagonal `h(k, k−1)` negligible (`dlahqr`'s test, Ahues & Tisseur)?
fn negligible(h: &[f64], n: usize, k: usize, smlnum: f64) -> bool {
    let at = |i: usize, j: usize| h[i + j * n];
    let hkk1 = at(k, k - 1).abs();
    if hkk1 <= smlnum {
        return true;
    }
    let (hk1k1, hkk) = (at(k - 1, k - 1), at(k, k));
    let mut tst = hk1k1.abs() + hkk.abs();
    if tst == 0.0 {
        if k >= 2 {
            tst += at(k - 1, k - 2).abs();
        }
        if k + 1 < n {
            tst += at(k + 1, k).abs();
        }
    }
    if hkk1 > ULP * tst {
        return false;
    }
    let hk1k = at(k - 1, k).abs();
    let (ab, ba) = (hkk1.max(hk1k), hkk1.min(hk1k));
    let diff = (hk1k1 - hkk).abs();
    let (aa, bb) = (hkk.abs().max(diff), hkk.abs().min(diff));
    let s = aa + ab;
    ba * (ab / s) <= smlnum.max(ULP * (bb * (aa / s)))
}

/// The two shifts `(rt1r, rt1i, rt2r, rt2i)` of one double-shift step on the active block
/// `l..=i`: Francis' (the eigenvalues of the trailing 2×2), or an exceptional pair after
/// `KEXSH` / `2 KEXSH` steps without deflation. Two real shifts are replaced by the one closer
/// to `h(i,i)`, taken twice.
fn shifts(h: &[f64], n: usize, l: usize, i: usize, kdefl: usize) -> [f64; 4] {
    let at = |r: usize, c: usize| h[r + c * n];
    let (mut h11, mut h12, mut h21, mut h22);
    if kdefl.is_multiple_of(2 * KEXSH) {
        let s = at(i, i - 1).abs() + at(i - 1, i - 2).abs();
        h11 = DAT1 * s + at(i, i);
        h12 = DAT2 * s;
        h21 = s;
        h22 = h11;
    } else if kdefl.is_multiple_of(KEXSH) {
        let s = at(l + 1, l).abs() + at(l + 2, l + 1).abs();
        h11 = DAT1 * s + at(l, l);
        h12 = DAT2 * s;
        h21 = s;
        h22 = h11;
    } else {
        h11 = at(i - 1, i - 1);
        h21 = at(i, i - 1);
        h12 = at(i - 1, i);
        h22 = at(i, i);
    }
    let s = h11.abs() + h12.abs() + h21.abs() + h22.abs();
    if s == 0.0 {
        return [0.0; 4];
    }
    h11 /= s;
    h21 /= s;
    h12 /= s;
    h22 /= s;
    let tr = 0.5 * (h11 + h22);
    let det = (h11 - tr) * (h22 - tr) - h12 * h21;
    let rtdisc = det.abs().sqrt();
    if det >= 0.0 {
        // Complex conjugate shifts.
        [tr * s, rtdisc * s, tr * s, -rtdisc * s]
    } else {
        // Real shifts: use only the one closer to h22.
        let (r1, r2) = (tr + rtdisc, tr - rtdisc);
        let r = if (r1 - h22).abs() <= (r2 - h22).abs() {
            r1 * s
        } else {
            r2 * s
        };
        [r, 0.0, r, 0.0]
    }
}

/// Where to start the bulge: the largest `m` in `l..=i−2` at which two consecutive small
/// subdiagonals make `h(m, m−1)` negligible after the first reflector, and that reflector's
/// vector (scaled against overflow).
fn bulge_start(h: &[f64], n: usize, l: usize, i: usize, sh: [f64; 4]) -> (usize, [f64; 3]) {
    let at = |r: usize, c: usize| h[r + c * n];
    let [rt1r, rt1i, rt2r, rt2i] = sh;
    let mut m = i - 2;
    loop {
        let hmm = at(m, m);
        let h21 = at(m + 1, m);
        let s = (hmm - rt2r).abs() + rt2i.abs() + h21.abs();
        let h21s = h21 / s;
        let mut v = [
            h21s * at(m, m + 1) + (hmm - rt1r) * ((hmm - rt2r) / s) - rt1i * (rt2i / s),
            h21s * (hmm + at(m + 1, m + 1) - rt1r - rt2r),
            h21s * at(m + 2, m + 1),
        ];
        let s = v[0].abs() + v[1].abs() + v[2].abs();
        v.iter_mut().for_each(|x| *x /= s);
        if m == l {
            return (m, v);
        }
        let h01 = at(m, m - 1).abs() * (v[1].abs() + v[2].abs());
        let h00 = ULP * v[0].abs() * (at(m - 1, m - 1).abs() + hmm.abs() + at(m + 1, m + 1).abs());
        if h01 <= h00 {
            return (m, v);
        }
        m -= 1;
    }
}

/// One implicit double-shift QR step (the bulge chase of `dlahqr`) on the active block `l..=i`
/// of `h`, starting at row `m` with the first reflector's vector `v`; transformations are
/// applied to all of `h` (the full Schur form is wanted) and accumulated into `z`.
fn qr_sweep(h: &mut [f64], z: &mut [f64], n: usize, l: usize, i: usize, m: usize, v0: [f64; 3]) {
    let mut v = v0;
    for k in m..i {
        let nr = (i - k + 1).min(3);
        if k > m {
            v[..nr].copy_from_slice(&h[k + (k - 1) * n..k + nr + (k - 1) * n]);
        }
        let t1 = larfg_small(&mut v, nr);
        if k > m {
            h[k + (k - 1) * n] = v[0];
            h[k + 1 + (k - 1) * n] = 0.0;
            if k + 1 < i {
                h[k + 2 + (k - 1) * n] = 0.0;
            }
        } else if m > l {
            // Instead of negating h(k, k−1), which misbehaves when v2 and v3 underflow.
            h[k + (k - 1) * n] *= 1.0 - t1;
        }
        let v2 = v[1];
        if nr == 3 {
            let v3 = v[2];
            // From the left on rows k..k+2, columns k..n.
            reflect3_rows(&mut h[k * n..], n, k, [t1, v2, v3]);
            // From the right on columns k..k+2, rows 0..=min(k+3, i).
            let rows = (k + 3).min(i) + 1;
            reflect3_cols(three_cols(h, n, k), rows, [t1, v2, v3]);
            reflect3_cols(three_cols(z, n, k), n, [t1, v2, v3]);
        } else {
            let t2 = t1 * v2;
            for c in h[k * n..].chunks_exact_mut(n) {
                let sum = c[k] + v2 * c[k + 1];
                c[k] -= sum * t1;
                c[k + 1] -= sum * t2;
            }
            reflect2_cols(two_cols(h, n, k), i + 1, t1, v2);
            reflect2_cols(two_cols(z, n, k), n, t1, v2);
        }
    }
}

/// Standardize the 2×2 block at rows/columns `i−1, i` that just split off (`dlanv2`) and apply
/// its rotation to the rest of `h` and to `z`.
fn standardize_pair(h: &mut [f64], z: &mut [f64], n: usize, i: usize) {
    let p = i - 1;
    let s = lanv2(h[p + p * n], h[p + i * n], h[i + p * n], h[i + i * n]);
    h[p + p * n] = s.a;
    h[p + i * n] = s.b;
    h[i + p * n] = s.c;
    h[i + i * n] = s.d;
    // Rows p, i in columns i+1..n.
    for j in i + 1..n {
        let (x, y) = (h[p + j * n], h[i + j * n]);
        h[p + j * n] = s.cs * x + s.sn * y;
        h[i + j * n] = s.cs * y - s.sn * x;
    }
    // Columns p, i in rows 0..p.
    rot_cols(two_cols(h, n, p), p, s.cs, s.sn);
    rot_cols(two_cols(z, n, p), n, s.cs, s.sn);
}

/// LAPACK `dlahqr` with `WANTT = WANTZ = true` on the whole of the column-major upper
/// Hessenberg `h`, accumulating into `z`. Returns the iterations used on the block that failed
/// to converge, as an error.
fn lahqr(h: &mut [f64], z: &mut [f64], n: usize) -> Result<()> {
    if n <= 1 {
        return Ok(());
    }
    // Clear out the trash below the subdiagonal.
    for j in 0..n.saturating_sub(3) {
        h[j + 2 + j * n] = 0.0;
        h[j + 3 + j * n] = 0.0;
    }
    if n >= 3 {
        h[n - 1 + (n - 3) * n] = 0.0;
    }
    let smlnum = SAFMIN * (n as f64 / ULP);
    let itmax = 30 * n.max(10);
    let mut kdefl = 0usize;
    // Rows and columns i_end.. have converged; the active block is l..=i with i = i_end − 1.
    let mut i_end = n;
    while i_end > 0 {
        let i = i_end - 1;
        let mut l = 0;
        let mut converged = false;
        for _ in 0..=itmax {
            // Look for a single small subdiagonal element.
            let mut k = i;
            while k > l && !negligible(h, n, k, smlnum) {
                k -= 1;
            }
            l = k;
            if l > 0 {
                h[l + (l - 1) * n] = 0.0;
            }
            if l + 1 >= i {
                converged = true;
                break;
            }
            kdefl += 1;
            let sh = shifts(h, n, l, i, kdefl);
            let (m, v) = bulge_start(h, n, l, i, sh);
            qr_sweep(h, z, n, l, i, m, v);
        }
        if !converged {
            return Err(NumericsError::NoConvergence {
                algorithm: "real Schur (Francis double-shift QR, dlahqr)",
                iterations: itmax,
                context: format!("active block {l}..={i} of a {n}×{n} Hessenberg matrix"),
            });
        }
        if l + 1 == i {
            standardize_pair(h, z, n, i);
        }
        kdefl = 0;
        i_end = l;
    }
    Ok(())
}

/// The real Schur form `A = Z T Zᵀ` of a square matrix: `Z` orthogonal, `T` upper
/// quasi-triangular with exact zeros below its block diagonal, every 2×2 diagonal block a
/// complex-conjugate pair in LAPACK's standard form (equal diagonal entries, off-diagonal
/// entries of opposite sign). Hessenberg reduction (`dgehd2`, `dorghr`) then `dlahqr`.
///
/// Errors: [`NumericsError::Dimension`] if `a` is not square, [`NumericsError::NonFinite`] on a NaN or
/// infinite entry, [`NumericsError::NoConvergence`] if a block needs more than
/// `30 · max(10, n)` QR iterations to deflate.
pub fn hqr_schur(a: &DMatrix<f64>) -> Result<RealSchur> {
    let n = check_input(a, "Schur form")?;
    let (mut t, mut z) = hessenberg_unchecked(a, n);
    lahqr(t.as_mut_slice(), z.as_mut_slice(), n)?;
    Ok(RealSchur { t, z })
}
