//! The state-space blocks of Fig. 6 of Yan & Salcudean (1996): devices, devices in contact
//! with an impedance, weights, and Padé models of the delay `W_T`.
//!
//! * Device with its local PD loop, `P = 1/(m s² + b s + k)` (Section II, remark 4): states
//!   `[x, ẋ]`, input the net force, output the position.
//! * Device in contact with an impedance `Z = m_z s² + b_z s + k_z` (eq. 4: `f = f_a − Z x`).
//!   `Z` alone is improper as soon as it has mass or damping, so it cannot be a block of its
//!   own; the device and what it touches move together and form one mechanical system,
//!   `(m + m_z) ẍ = f_act + f_a − (b + b_z) ẋ − (k + k_z) x`. The block has inputs
//!   `[f_act, f_a]` and outputs `[x, f]` with `f = f_a − Z x` the contact force; its transfer
//!   functions are the paper's `x = P_Z (f_act + f_a)` with `P_Z = P/(1 + P Z)` (the `P_mH`,
//!   `P_sE` of eq. 14) and `f = f_a/(1 + P Z) − Z P_Z f_act`.
//! * Weights through [`crate::lti::tf2ss`]; delays through [`crate::delay::pade::pade_ss`]
//!   (eq. 12).

use nalgebra::DMatrix;

use super::config::{Delay, Device, Impedance};
use super::weights::Weight;
use crate::delay::pade::pade_ss;
use crate::error::Result;
use crate::lti::tf2ss::tf2ss;
use crate::Ss;

/// `P = 1/(m s² + b s + k)`: one input (net force, N), one output (position, m).
pub fn device(dev: &Device) -> Result<Ss> {
    contact_free(dev.mass_kg, dev.damping_n_s_per_m, dev.stiffness_n_per_m)
}

/// The mass-spring-damper `1/(m s² + b s + k)` in the states `[x, ẋ]`.
fn contact_free(m: f64, b: f64, k: f64) -> Result<Ss> {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -k / m, -b / m]);
    let bm = DMatrix::from_row_slice(2, 1, &[0.0, 1.0 / m]);
    let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
    Ok(Ss::new(a, bm, c, DMatrix::zeros(1, 1))?)
}

/// A device touching impedance `z`: inputs `[f_act, f_active]`, outputs `[x, f_contact]`, with
/// `f_contact = f_active − Z x` (see the module documentation).
pub fn device_in_contact(dev: &Device, z: &Impedance) -> Result<Ss> {
    let m = dev.mass_kg + z.mass_kg;
    let b = dev.damping_n_s_per_m + z.damping_n_s_per_m;
    let k = dev.stiffness_n_per_m + z.stiffness_n_per_m;
    let free = contact_free(m, b, k)?;
    // Both forces act on the coupled mass at the same point (remark 6: rigid manipulators).
    let bm = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 1.0 / m, 1.0 / m]);
    // f_contact = f_active − (m_z ẍ + b_z ẋ + k_z x), with ẍ from the equation of motion.
    let r = z.mass_kg / m;
    let c = DMatrix::from_row_slice(
        2,
        2,
        &[
            1.0,
            0.0,
            r * k - z.stiffness_n_per_m,
            r * b - z.damping_n_s_per_m,
        ],
    );
    let d = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, -r, 1.0 - r]);
    Ok(Ss::new(free.a().clone(), bm, c, d)?)
}

/// A weight as a block; `field` names it in errors.
///
/// The controllable canonical form of [`tf2ss`] keeps the whole gain in `C` (with `B = e₁`).
/// For a weight like `W_pm = 2.5 µm` that makes `C` tiny next to `A`, and the rank tolerance of
/// [`crate::lti::minreal::minreal`] is relative to `‖A‖`: so the realization is rescaled
/// (`x → t x`) to give `B` and `C` equal norms, which changes no transfer function.
pub fn weight(w: &Weight, field: &str) -> Result<Ss> {
    let sys = tf2ss(&w.transfer_function(field)?)?;
    let (nb, nc) = (sys.b().norm(), sys.c().norm());
    if sys.nstates() == 0 || nb == 0.0 || nc == 0.0 {
        return Ok(sys);
    }
    let t = (nb / nc).sqrt();
    let (a, b, c, d) = sys.into_parts();
    Ok(Ss::new(a, b / t, c * t, d)?)
}

/// The Padé model of a one-way delay, or `None` when the direction has no delay.
pub fn delay(d: &Delay) -> Result<Option<Ss>> {
    if d.is_active() {
        pade_ss(d.delay_s, d.pade_order).map(Some)
    } else {
        Ok(None)
    }
}
