//! Tustin (bilinear) discretization, optionally prewarped.
//!
//! The map `s = (1/α)(z − 1)/(z + 1)` with `α = T_w/2` (Franklin, Powell & Workman, *Digital
//! Control of Dynamic Systems*, 3rd ed., ch. 6, Tustin's method with prewarping). Without
//! prewarp `T_w = Ts`; with a prewarp frequency ω₀ it is `T_w = 2 tan(ω₀Ts/2)/ω₀`, so that
//! `G_d(e^{jω₀Ts}) = G_c(jω₀)` exactly. This is python-control's `c2d(method='tustin',
//! prewarp_frequency=ω₀)`, which passes `T_w` to scipy's `cont2discrete(method='bilinear')`
//! and labels the result with `Ts`.
//!
//! With `F = I − αA` (one LU factorization, no explicit inverse):
//!
//! ```text
//! A_d = F⁻¹(I + αA),   B_d = √T_w F⁻¹B,   C_d = √T_w C F⁻¹ = √T_w C (A_d + I)/2,
//! D_d = D + α C F⁻¹ B,
//! ```
//!
//! using `F⁻¹ = (A_d + I)/2`. The transfer function equals scipy's (which puts the whole `T_w`
//! on `B_d`); splitting `√T_w` between `B_d` and `C_d` keeps them equally scaled.

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::types::Discrete;
use crate::{DSs, Ss, StateSpace};

/// The Tustin discretization of `sys` at sample time `ts_s`, prewarped at `prewarp_rad_s` if
/// given (which must be positive and below the Nyquist frequency π/Ts). Errors:
/// [`NumericsError::Singular`] if `I − A·T_w/2` is singular (a pole at `s = 2/T_w`).
pub fn tustin(sys: &Ss, ts_s: f64, prewarp_rad_s: Option<f64>) -> Result<DSs> {
    let domain = Discrete::new(ts_s)?;
    let t_w = warped_period(ts_s, prewarp_rad_s)?;
    let alpha = 0.5 * t_w;
    let (a, b, c, d) = (sys.a(), sys.b(), sys.c(), sys.d());
    let (n, m) = (sys.nstates(), sys.ninputs());
    if n == 0 {
        return StateSpace::gain(d.clone(), domain);
    }
    let eye = DMatrix::<f64>::identity(n, n);
    let f = &eye - a * alpha;
    let lu = f.clone().lu();
    check_nonsingular(&lu.u(), &f, t_w)?;
    let mut rhs = DMatrix::zeros(n, n + m);
    rhs.columns_mut(0, n).copy_from(&(&eye + a * alpha));
    rhs.columns_mut(n, m).copy_from(b);
    let x = lu.solve(&rhs).ok_or_else(|| singular_message(t_w))?;
    let a_d = x.columns(0, n).into_owned();
    let f_inv_b = x.columns(n, m).into_owned();
    let sqrt_tw = t_w.sqrt();
    let c_d = c * (&a_d + &eye) * (0.5 * sqrt_tw);
    let d_d = d + c * &f_inv_b * alpha;
    StateSpace::with_domain(a_d, f_inv_b * sqrt_tw, c_d, d_d, domain)
}

/// `T_w`: `Ts`, or `2 tan(ω₀Ts/2)/ω₀` with prewarp.
fn warped_period(ts_s: f64, prewarp_rad_s: Option<f64>) -> Result<f64> {
    let Some(w0) = prewarp_rad_s else {
        return Ok(ts_s);
    };
    let nyquist = std::f64::consts::PI / ts_s;
    if !(w0.is_finite() && w0 > 0.0 && w0 < nyquist) {
        return Err(NumericsError::InvalidArgument(format!(
            "Tustin prewarp frequency must be in (0, π/Ts = {nyquist}) rad/s, got {w0}"
        )));
    }
    Ok(2.0 * (0.5 * w0 * ts_s).tan() / w0)
}

/// Reject an (almost) singular `F`: a pivot of its LU factor below `n·ε·‖F‖₁`.
fn check_nonsingular(u: &DMatrix<f64>, f: &DMatrix<f64>, t_w: f64) -> Result<()> {
    let n = f.nrows();
    let norm1 = (0..n)
        .map(|j| f.column(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let tol = n as f64 * f64::EPSILON * norm1;
    if (0..n).any(|i| u[(i, i)].abs() <= tol) {
        return Err(singular_message(t_w));
    }
    Ok(())
}

fn singular_message(t_w: f64) -> NumericsError {
    NumericsError::Singular(format!(
        "I − A·T_w/2 with T_w = {t_w} s (a pole at s = 2/T_w = {} rad/s)",
        2.0 / t_w
    ))
}
