//! Frequency response `G(s) = C (sI − A)⁻¹ B + D` at `s = jω` (continuous time) or
//! `z = e^{jωTs}` (discrete time), and its largest singular value σ̄(G).
//!
//! Follows Laub, A. J. (1981), "Efficient multivariable frequency response computations",
//! IEEE Trans. Automatic Control 26(2), 407–408: reduce `A` once to upper Hessenberg form
//! `H = QᵀAQ` by orthogonal similarity (so `G = CQ (sI − H)⁻¹ QᵀB + D`), then solve the shifted
//! Hessenberg system `(sI − H) X = QᵀB` at each frequency by Gaussian elimination with
//! partial pivoting between adjacent rows: O(n²) work per frequency and input instead of the
//! O(n³) of a dense solve.
//!
//! A frequency at (or numerically at) a pole gives [`NumericsError::Singular`], never NaN: a pivot
//! below `n·ε·(‖H‖₁ + |s|)` is treated as zero. With partial pivoting the elimination factor `L`
//! is bidiagonal with entries of modulus ≤ 1, so a small pivot does mean `sI − H` is nearly
//! singular.

use nalgebra::{DMatrix, Hessenberg};
use num_complex::Complex64;

use crate::error::{NumericsError, Result};
use crate::linalg::svd;
use crate::types::{StateSpace, TimeDomain};

/// A system reduced once to Hessenberg form, evaluated at many frequencies without further
/// O(n³) work (Laub 1981). Holds its own scratch space, so evaluation allocates only the
/// returned matrix (and [`ResponseEvaluator::sigma_max`] nothing at all for one or two inputs
/// or outputs).
///
/// Storage is transposed where that makes the inner loops run down contiguous columns: the
/// row operations of the elimination act on columns of `(sI − H)ᵀ`.
#[derive(Clone, Debug)]
pub struct ResponseEvaluator {
    /// `Hᵀ = (QᵀAQ)ᵀ`, lower Hessenberg.
    ht: DMatrix<f64>,
    /// `QᵀB`.
    b: DMatrix<f64>,
    /// `(CQ)ᵀ`.
    ct: DMatrix<f64>,
    /// `D`.
    d: DMatrix<f64>,
    /// Sample time of a discrete system, `None` for continuous time.
    ts_s: Option<f64>,
    /// ‖H‖₁, for the singularity threshold.
    h_norm1: f64,
    /// Scratch: `(sI − H)ᵀ`, overwritten by its factorization.
    w: DMatrix<Complex64>,
    /// Scratch: the solution `(sI − H)⁻¹ QᵀB`.
    x: DMatrix<Complex64>,
    /// Scratch: the response.
    g: DMatrix<Complex64>,
}

impl ResponseEvaluator {
    /// Reduce `sys` to Hessenberg form.
    pub fn new<T: TimeDomain>(sys: &StateSpace<T>) -> Result<Self> {
        let (n, m, p) = (sys.nstates(), sys.ninputs(), sys.noutputs());
        let (ht, b, ct) = if n == 0 {
            (DMatrix::zeros(0, 0), sys.b().clone(), DMatrix::zeros(0, p))
        } else {
            let (q, h) = Hessenberg::new(sys.a().clone()).unpack();
            (
                h.transpose(),
                q.transpose() * sys.b(),
                q.transpose() * sys.c().transpose(),
            )
        };
        // ‖H‖₁ = ‖Hᵀ‖_∞, the largest row sum of Hᵀ.
        let h_norm1 = (0..n)
            .map(|i| ht.row(i).iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        Ok(Self {
            ht,
            b,
            ct,
            d: sys.d().clone(),
            ts_s: sys.domain().sample_time_s(),
            h_norm1,
            w: DMatrix::zeros(n, n),
            x: DMatrix::zeros(n, m),
            g: DMatrix::zeros(p, m),
        })
    }

    /// The complex point at which frequency `w_rad_s` is evaluated: `jω`, or `e^{jωTs}`.
    pub fn point(&self, w_rad_s: f64) -> Complex64 {
        match self.ts_s {
            None => Complex64::new(0.0, w_rad_s),
            Some(ts) => Complex64::from_polar(1.0, w_rad_s * ts),
        }
    }

    /// `G` at frequency `w_rad_s` (rad/s).
    pub fn eval(&mut self, w_rad_s: f64) -> Result<DMatrix<Complex64>> {
        self.eval_frequency(w_rad_s)?;
        Ok(self.g.clone())
    }

    /// `G` at an arbitrary complex point (`s` for a continuous system, `z` for a discrete one).
    pub fn eval_at(&mut self, s: Complex64) -> Result<DMatrix<Complex64>> {
        self.eval_point(s)?;
        Ok(self.g.clone())
    }

    /// σ̄(G) at frequency `w_rad_s`.
    pub fn sigma_max(&mut self, w_rad_s: f64) -> Result<f64> {
        self.eval_frequency(w_rad_s)?;
        largest_singular_value(&self.g)
    }

    /// `G(jω)` or `G(e^{jωTs})` into `self.g`.
    fn eval_frequency(&mut self, w_rad_s: f64) -> Result<()> {
        if !w_rad_s.is_finite() {
            return Err(NumericsError::NonFinite(format!(
                "frequency {w_rad_s} rad/s"
            )));
        }
        self.eval_point(self.point(w_rad_s))
    }

    /// `G(s)` into `self.g`.
    fn eval_point(&mut self, s: Complex64) -> Result<()> {
        if !(s.re.is_finite() && s.im.is_finite()) {
            return Err(NumericsError::NonFinite(format!("evaluation point {s}")));
        }
        let n = self.ht.nrows();
        let (p, m) = self.d.shape();
        for (gv, dv) in self.g.iter_mut().zip(self.d.iter()) {
            *gv = Complex64::new(*dv, 0.0);
        }
        if n == 0 {
            return Ok(());
        }
        self.solve_shifted(s)?;
        for j in 0..m {
            let xj = self.x.column(j);
            for i in 0..p {
                let ci = self.ct.column(i);
                let acc: Complex64 = ci.iter().zip(xj.iter()).map(|(c, x)| x * c).sum();
                self.g[(i, j)] += acc;
            }
        }
        if self
            .g
            .iter()
            .any(|v| !(v.re.is_finite() && v.im.is_finite()))
        {
            return Err(NumericsError::Singular(format!(
                "sI − A at s = {s}: response overflows"
            )));
        }
        Ok(())
    }

    /// Solve `(sI − H) X = QᵀB` into `self.x`, by elimination with adjacent-row pivoting,
    /// working on `W = (sI − H)ᵀ` so that each row operation runs down a column.
    fn solve_shifted(&mut self, s: Complex64) -> Result<()> {
        let n = self.ht.nrows();
        let tol = n as f64 * f64::EPSILON * (self.h_norm1 + s.norm());
        let ht = self.ht.as_slice();
        let w = self.w.as_mut_slice();
        // Column i of W is row i of sI − H: entries i−1..n (upper Hessenberg H).
        for i in 0..n {
            let lo = i.saturating_sub(1);
            let col = &mut w[i * n..(i + 1) * n];
            for (wv, hv) in col[lo..].iter_mut().zip(&ht[i * n + lo..(i + 1) * n]) {
                *wv = Complex64::new(-hv, 0.0);
            }
            col[i] += s;
        }
        for (xv, bv) in self.x.iter_mut().zip(self.b.iter()) {
            *xv = Complex64::new(*bv, 0.0);
        }
        let x = self.x.as_mut_slice();
        for k in 0..n - 1 {
            let (left, right) = w.split_at_mut((k + 1) * n);
            let row_k = &mut left[k * n..];
            let row_k1 = &mut right[..n];
            if row_k1[k].norm_sqr() > row_k[k].norm_sqr() {
                row_k[k..].swap_with_slice(&mut row_k1[k..]);
                for xj in x.chunks_exact_mut(n) {
                    xj.swap(k, k + 1);
                }
            }
            let pivot = row_k[k];
            check_pivot(pivot, tol, s)?;
            let l = row_k1[k] / pivot;
            for (a, u) in row_k1[k + 1..].iter_mut().zip(&row_k[k + 1..]) {
                *a -= l * u;
            }
            for xj in x.chunks_exact_mut(n) {
                let u = xj[k];
                xj[k + 1] -= l * u;
            }
        }
        check_pivot(w[n * n - 1], tol, s)?;
        // Back substitution with the upper-triangular factor (row i of U is column i of W).
        for xj in x.chunks_exact_mut(n) {
            for i in (0..n).rev() {
                let row = &w[i * n..(i + 1) * n];
                let (head, tail) = xj.split_at_mut(i + 1);
                let acc: Complex64 = row[i + 1..]
                    .iter()
                    .zip(tail.iter())
                    .map(|(u, x)| u * x)
                    .sum();
                head[i] = (head[i] - acc) / row[i];
            }
        }
        Ok(())
    }
}

/// A pivot at or below the threshold means `s` is (numerically) a pole.
fn check_pivot(pivot: Complex64, tol: f64, s: Complex64) -> Result<()> {
    if pivot.norm() <= tol {
        return Err(NumericsError::Singular(format!(
            "sI − A at s = {s} (a pole of the system)"
        )));
    }
    Ok(())
}

/// The largest singular value of a complex matrix (0 for an empty one). Vectors and matrices
/// with two rows or columns take closed forms (this is the inner loop of the H∞ norm); the
/// rest go through the crate's one SVD, [`crate::linalg::svd::singular_values`].
pub fn largest_singular_value(g: &DMatrix<Complex64>) -> Result<f64> {
    if g.is_empty() {
        return Ok(0.0);
    }
    if g.nrows() == 1 || g.ncols() == 1 {
        // A vector: σ̄ is its Euclidean norm.
        return Ok(g.norm());
    }
    if g.nrows() == 2 || g.ncols() == 2 {
        return Ok(largest_singular_value_rank2(g));
    }
    let s = svd::singular_values(g, "frequency response G(jω)")?;
    Ok(s.iter().copied().fold(0.0, f64::max))
}

/// σ̄ of a matrix with two rows or two columns: the square root of the larger eigenvalue of
/// the 2×2 Hermitian Gram matrix `[[a, b], [b̄, c]]`, `(a + c)/2 + √(((a − c)/2)² + |b|²)`
/// (no cancellation: both terms are ≥ 0).
fn largest_singular_value_rank2(g: &DMatrix<Complex64>) -> f64 {
    let by_columns = g.ncols() == 2;
    let len = if by_columns { g.nrows() } else { g.ncols() };
    let (mut a, mut c, mut b) = (0.0, 0.0, Complex64::new(0.0, 0.0));
    for i in 0..len {
        let (x, y) = if by_columns {
            (g[(i, 0)], g[(i, 1)])
        } else {
            (g[(0, i)], g[(1, i)])
        };
        a += x.norm_sqr();
        c += y.norm_sqr();
        b += x.conj() * y;
    }
    let half_diff = 0.5 * (a - c);
    (0.5 * (a + c) + half_diff.hypot(b.norm())).sqrt()
}

/// `G` at frequency `w_rad_s`: `s = jω` for a continuous system, `z = e^{jωTs}` for a
/// discrete one.
pub fn freqresp<T: TimeDomain>(sys: &StateSpace<T>, w_rad_s: f64) -> Result<DMatrix<Complex64>> {
    ResponseEvaluator::new(sys)?.eval(w_rad_s)
}

/// `G` at each frequency of `w_rad_s`, reducing `A` to Hessenberg form once.
pub fn freqresp_grid<T: TimeDomain>(
    sys: &StateSpace<T>,
    w_rad_s: &[f64],
) -> Result<Vec<DMatrix<Complex64>>> {
    let mut eval = ResponseEvaluator::new(sys)?;
    w_rad_s.iter().map(|&w| eval.eval(w)).collect()
}

/// σ̄(G) at frequency `w_rad_s`.
pub fn sigma_max<T: TimeDomain>(sys: &StateSpace<T>, w_rad_s: f64) -> Result<f64> {
    ResponseEvaluator::new(sys)?.sigma_max(w_rad_s)
}

/// σ̄(G) at each frequency of `w_rad_s`, reducing `A` to Hessenberg form once.
pub fn sigma_grid<T: TimeDomain>(sys: &StateSpace<T>, w_rad_s: &[f64]) -> Result<Vec<f64>> {
    let mut eval = ResponseEvaluator::new(sys)?;
    w_rad_s.iter().map(|&w| eval.sigma_max(w)).collect()
}

/// `n` points spaced evenly in log₁₀ from `10^lo_exp` to `10^hi_exp` inclusive (numpy's
/// `logspace`): empty for `n = 0`, `[10^lo_exp]` for `n = 1`.
pub fn logspace(lo_exp: f64, hi_exp: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![10f64.powf(lo_exp)],
        _ => {
            let step = (hi_exp - lo_exp) / (n - 1) as f64;
            (0..n)
                .map(|k| 10f64.powf(lo_exp + step * k as f64))
                .collect()
        }
    }
}
