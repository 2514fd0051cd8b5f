//! Zero-order-hold discretization and the matrix exponential it rests on.
//!
//! With the input held constant over each sample, `x⁺ = e^{ATs} x + (∫₀^{Ts} e^{Aτ} dτ) B u`;
//! both blocks come from one exponential of the augmented matrix (Van Loan 1978, "Computing
//! integrals involving the matrix exponential", IEEE TAC 23(3); Golub & Van Loan, *Matrix
//! Computations*, §11.3):
//!
//! ```text
//! exp([[A, B], [0, 0]]·Ts) = [[A_d, B_d], [0, I]].
//! ```
//!
//! The exponential is the scaling-and-squaring Padé method of Higham, N. J. (2005), "The
//! scaling and squaring method for the matrix exponential revisited", SIAM J. Matrix Anal.
//! Appl. 26(4), 1179–1193, and Golub & Van Loan §11.3: the diagonal Padé degree
//! m ∈ {3, 5, 7, 9, 13} is the smallest with ‖A‖₁ ≤ θ_m (Higham's θ values); otherwise `A` is
//! scaled by 2⁻ˢ so that ‖A/2ˢ‖₁ ≤ θ₁₃, `r₁₃` is evaluated with Higham's split into odd part U
//! and even part V (six matrix products) and squared s times. Written here
//! rather than calling nalgebra's `exp` so that a singular Padé denominator or an overflow is
//! an error, not a panic.

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::types::Discrete;
use crate::{DSs, Ss, StateSpace};

/// The ZOH discretization of `sys` at sample time `ts_s`.
pub fn zoh(sys: &Ss, ts_s: f64) -> Result<DSs> {
    let domain = Discrete::new(ts_s)?;
    let (n, m) = (sys.nstates(), sys.ninputs());
    if n == 0 {
        return StateSpace::gain(sys.d().clone(), domain);
    }
    let mut aug = DMatrix::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(sys.a() * ts_s));
    aug.view_mut((0, n), (n, m)).copy_from(&(sys.b() * ts_s));
    let e = expm(&aug)?;
    StateSpace::with_domain(
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
        sys.c().clone(),
        sys.d().clone(),
        domain,
    )
}

/// θ_m of Higham (2005): the largest ‖A‖₁ for which the degree-m Padé approximant
/// is accurate to unit roundoff.
const THETA: [(usize, f64); 5] = [
    (3, 1.495_585_217_958_292e-2),
    (5, 2.539_398_330_063_23e-1),
    (7, 9.504_178_996_162_932e-1),
    (9, 2.097_847_961_257_068e0),
    (13, 5.371_920_351_148_152e0),
];

/// Padé coefficients b₀…b_m of Higham (2005) for m = 3, 5, 7, 9, 13.
fn pade_coefficients(m: usize) -> &'static [f64] {
    match m {
        3 => &[120.0, 60.0, 12.0, 1.0],
        5 => &[30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0],
        7 => &[
            17_297_280.0,
            8_648_640.0,
            1_995_840.0,
            277_200.0,
            25_200.0,
            1_512.0,
            56.0,
            1.0,
        ],
        9 => &[
            17_643_225_600.0,
            8_821_612_800.0,
            2_075_673_600.0,
            302_702_400.0,
            30_270_240.0,
            2_162_160.0,
            110_880.0,
            3_960.0,
            90.0,
            1.0,
        ],
        _ => &[
            64_764_752_532_480_000.0,
            32_382_376_266_240_000.0,
            7_771_770_303_897_600.0,
            1_187_353_796_428_800.0,
            129_060_195_264_000.0,
            10_559_470_521_600.0,
            670_442_572_800.0,
            33_522_128_640.0,
            1_323_241_920.0,
            40_840_800.0,
            960_960.0,
            16_380.0,
            182.0,
            1.0,
        ],
    }
}

/// More squarings than this would mean ‖A‖₁ > θ₁₃·2¹⁰²⁴, beyond f64 anyway.
const MAX_SQUARINGS: i32 = 1100;

/// The matrix exponential `e^A` of a square, finite matrix (Higham 2005, see module notes).
pub fn expm(a: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(NumericsError::Dimension(format!(
            "matrix exponential needs a square matrix, got {}×{}",
            n,
            a.ncols()
        )));
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(NumericsError::NonFinite("matrix passed to expm".into()));
    }
    if n == 0 {
        return Ok(DMatrix::zeros(0, 0));
    }
    let norm1 = one_norm(a);
    for &(m, theta) in &THETA[..4] {
        if norm1 <= theta {
            return pade_solve(a, m);
        }
    }
    let theta13 = THETA[4].1;
    let s = (norm1 / theta13).log2().ceil().max(0.0);
    if s > f64::from(MAX_SQUARINGS) {
        return Err(NumericsError::InvalidArgument(format!(
            "matrix exponential: ‖A‖₁ = {norm1:e} is too large"
        )));
    }
    // Scaling by a power of two is exact.
    let scaled = a * 2f64.powi(-(s as i32));
    let mut x = pade_solve(&scaled, 13)?;
    for _ in 0..s as i32 {
        x = &x * &x;
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(NumericsError::NonFinite(format!(
            "matrix exponential overflows (‖A‖₁ = {norm1:e})"
        )));
    }
    Ok(x)
}

/// ‖A‖₁, the largest absolute column sum.
fn one_norm(a: &DMatrix<f64>) -> f64 {
    (0..a.ncols())
        .map(|j| a.column(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// r_m(A) = (V − U)⁻¹(V + U), with U the odd and V the even part of the Padé numerator.
fn pade_solve(a: &DMatrix<f64>, m: usize) -> Result<DMatrix<f64>> {
    let (u, v) = if m == 13 {
        pade13_parts(a)
    } else {
        pade_parts(a, m)
    };
    (&v - &u)
        .lu()
        .solve(&(&v + &u))
        .ok_or_else(|| NumericsError::Singular(format!("Padé denominator of degree {m} in expm")))
}

/// U and V for m ≤ 9 from the even powers I, A², A⁴, … (Higham 2005).
fn pade_parts(a: &DMatrix<f64>, m: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let b = pade_coefficients(m);
    let n = a.nrows();
    let a2 = a * a;
    let mut power = DMatrix::identity(n, n);
    let mut odd = DMatrix::zeros(n, n);
    let mut v = DMatrix::zeros(n, n);
    for k in 0..=m / 2 {
        odd += &power * b[2 * k + 1];
        v += &power * b[2 * k];
        if k < m / 2 {
            power = &power * &a2;
        }
    }
    (a * odd, v)
}

/// U and V for m = 13 with six products (Higham 2005).
fn pade13_parts(a: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let b = pade_coefficients(13);
    let n = a.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    let a2 = a * a;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let u_inner = &a6 * (&a6 * b[13] + &a4 * b[11] + &a2 * b[9])
        + &a6 * b[7]
        + &a4 * b[5]
        + &a2 * b[3]
        + &eye * b[1];
    let u = a * u_inner;
    let v = &a6 * (&a6 * b[12] + &a4 * b[10] + &a2 * b[8])
        + &a6 * b[6]
        + &a4 * b[4]
        + &a2 * b[2]
        + &eye * b[0];
    (u, v)
}
