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
//! A frequency at (or numerically at) a pole gives [`SynthError::Singular`], never NaN: a pivot
//! below `n·ε·(‖H‖₁ + |s|)` is treated as zero. With partial pivoting the elimination factor `L`
//! is bidiagonal with entries of modulus ≤ 1, so a small pivot does mean `sI − H` is nearly
//! singular.

use nalgebra::{DMatrix, Hessenberg, SVD};
use num_complex::Complex64;

use crate::error::{Result, SynthError};
use crate::types::{StateSpace, TimeDomain};

/// Iteration cap for the SVD of a (small) frequency-response matrix.
const SVD_MAX_ITER: usize = 200;

/// A system reduced once to Hessenberg form, evaluated at many frequencies without further
/// O(n³) work (Laub 1981). Holds its own scratch space, so evaluation allocates only the
/// returned matrix.
#[derive(Clone, Debug)]
pub struct ResponseEvaluator {
    /// `QᵀAQ`, upper Hessenberg.
    h: DMatrix<f64>,
    /// `QᵀB`.
    b: DMatrix<f64>,
    /// `CQ`.
    c: DMatrix<f64>,
    /// `D`.
    d: DMatrix<f64>,
    /// Sample time of a discrete system, `None` for continuous time.
    ts_s: Option<f64>,
    /// ‖H‖₁, for the singularity threshold.
    h_norm1: f64,
    /// Scratch: the factored `sI − H`.
    lu: DMatrix<Complex64>,
    /// Scratch: the solution `(sI − H)⁻¹ QᵀB`.
    x: DMatrix<Complex64>,
}

impl ResponseEvaluator {
    /// Reduce `sys` to Hessenberg form.
    pub fn new<T: TimeDomain>(sys: &StateSpace<T>) -> Result<Self> {
        let (n, m) = (sys.nstates(), sys.ninputs());
        let (h, b, c) = if n == 0 {
            (sys.a().clone(), sys.b().clone(), sys.c().clone())
        } else {
            let (q, h) = Hessenberg::new(sys.a().clone()).unpack();
            (h, q.transpose() * sys.b(), sys.c() * &q)
        };
        let h_norm1 = (0..n)
            .map(|j| h.column(j).iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        Ok(Self {
            h,
            b,
            c,
            d: sys.d().clone(),
            ts_s: sys.domain().sample_time_s(),
            h_norm1,
            lu: DMatrix::zeros(n, n),
            x: DMatrix::zeros(n, m),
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
        if !w_rad_s.is_finite() {
            return Err(SynthError::NonFinite(format!("frequency {w_rad_s} rad/s")));
        }
        let s = self.point(w_rad_s);
        self.eval_at(s)
    }

    /// `G` at an arbitrary complex point (`s` for a continuous system, `z` for a discrete one).
    pub fn eval_at(&mut self, s: Complex64) -> Result<DMatrix<Complex64>> {
        if !(s.re.is_finite() && s.im.is_finite()) {
            return Err(SynthError::NonFinite(format!("evaluation point {s}")));
        }
        let n = self.h.nrows();
        let mut g = self.d.map(|v| Complex64::new(v, 0.0));
        if n == 0 {
            return Ok(g);
        }
        self.solve_shifted(s)?;
        for j in 0..g.ncols() {
            for i in 0..g.nrows() {
                let mut acc = Complex64::new(0.0, 0.0);
                for k in 0..n {
                    acc += self.x[(k, j)] * self.c[(i, k)];
                }
                g[(i, j)] += acc;
            }
        }
        if g.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
            return Err(SynthError::Singular(format!(
                "sI − A at s = {s}: response overflows"
            )));
        }
        Ok(g)
    }

    /// σ̄(G) at frequency `w_rad_s`.
    pub fn sigma_max(&mut self, w_rad_s: f64) -> Result<f64> {
        largest_singular_value(&self.eval(w_rad_s)?)
    }

    /// Solve `(sI − H) X = QᵀB` into `self.x`, by elimination with adjacent-row pivoting.
    fn solve_shifted(&mut self, s: Complex64) -> Result<()> {
        let n = self.h.nrows();
        let m = self.b.ncols();
        let tol = n as f64 * f64::EPSILON * (self.h_norm1 + s.norm());
        // sI − H, upper Hessenberg part only (the rest is never read).
        for j in 0..n {
            for i in 0..=(j + 1).min(n - 1) {
                self.lu[(i, j)] = Complex64::new(-self.h[(i, j)], 0.0);
            }
            self.lu[(j, j)] += s;
        }
        for j in 0..m {
            for i in 0..n {
                self.x[(i, j)] = Complex64::new(self.b[(i, j)], 0.0);
            }
        }
        for k in 0..n - 1 {
            if self.lu[(k + 1, k)].norm() > self.lu[(k, k)].norm() {
                for j in k..n {
                    self.lu.swap((k, j), (k + 1, j));
                }
                for j in 0..m {
                    self.x.swap((k, j), (k + 1, j));
                }
            }
            let pivot = self.lu[(k, k)];
            check_pivot(pivot, tol, s)?;
            let l = self.lu[(k + 1, k)] / pivot;
            for j in k + 1..n {
                let u = self.lu[(k, j)];
                self.lu[(k + 1, j)] -= l * u;
            }
            for j in 0..m {
                let u = self.x[(k, j)];
                self.x[(k + 1, j)] -= l * u;
            }
        }
        check_pivot(self.lu[(n - 1, n - 1)], tol, s)?;
        // Back substitution with the upper-triangular factor.
        for j in 0..m {
            for i in (0..n).rev() {
                let mut acc = self.x[(i, j)];
                for k in i + 1..n {
                    acc -= self.lu[(i, k)] * self.x[(k, j)];
                }
                self.x[(i, j)] = acc / self.lu[(i, i)];
            }
        }
        Ok(())
    }
}

/// A pivot at or below the threshold means `s` is (numerically) a pole.
fn check_pivot(pivot: Complex64, tol: f64, s: Complex64) -> Result<()> {
    if pivot.norm() <= tol {
        return Err(SynthError::Singular(format!(
            "sI − A at s = {s} (a pole of the system)"
        )));
    }
    Ok(())
}

/// The largest singular value of a complex matrix (0 for an empty one).
pub fn largest_singular_value(g: &DMatrix<Complex64>) -> Result<f64> {
    if g.is_empty() {
        return Ok(0.0);
    }
    if g.nrows() == 1 || g.ncols() == 1 {
        // A vector: σ̄ is its Euclidean norm.
        return Ok(g.norm());
    }
    let svd = SVD::try_new(g.clone(), false, false, f64::EPSILON, SVD_MAX_ITER).ok_or(
        SynthError::NoConvergence {
            algorithm: "complex SVD (nalgebra)",
            iterations: SVD_MAX_ITER,
        },
    )?;
    Ok(svd.singular_values.iter().copied().fold(0.0, f64::max))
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
