//! Time-domain passivity (TDPA) at one device port: the passivity observer (PO) and the
//! passivity controller (PC) of Ryu & Hannaford, "Time domain passivity control of haptic
//! interfaces" (IEEE TRA 18(1), 2002), in the network form for delayed teleoperation of Ryu,
//! Artigas & Preusche, "A passive bilateral control scheme for a teleoperator with
//! time-varying communication delay" (Mechatronics 20, 2010) and Artigas et al., "Network
//! representation and passivity of delayed teleoperation systems" (IROS 2011).
//!
//! **The network** is everything between the two devices' actuators: the master's controller
//! and the link both ways. It has two ports, one at each device. At a port, the work the
//! network's actuator force `f` does on the device over one period is `w_k = f_k · Δx_k`
//! (`Δx_k = x_k − x_{k−1}`, summed over the axes: a multi-axis port, one energy per site).
//! This is Ryu & Hannaford's `f(k)·v(k)·ΔT` with `v(k) = Δx_k/ΔT`, the backward-difference
//! velocity: written with the displacement it needs no period (a tick after skipped deadlines
//! counts the whole displacement) and a recording's positions and forces give it back exactly.
//! `w > 0` is energy out of the network into the device, `w < 0` energy in:
//!
//! ```text
//! E_out(k) = Σ max(w, 0)      E_in(k) = Σ max(−w, 0)      (both non-decreasing)
//! ```
//!
//! **The observer** of each site compares its port's output with what the other port has put
//! in, as last received (eq. 9–10 of Ryu, Artigas & Preusche 2010):
//! `E_obs(k) = E_in,remote(k − D) − E_out(k)`. Each site sends its `E_in` with every message
//! (`PortEnergy` in the command and the state). Because `E_in` never decreases, the delayed
//! value is never more than the present one, so keeping `E_obs ≥ 0` at both sites keeps the
//! network's net energy `E_in,m + E_in,s − E_out,m − E_out,s ≥ 0` at every instant, whatever
//! the delay: the network is passive, and so is the teleoperator with a passive operator and
//! environment — the same condition as the paper's ‖S‖∞ ≤ 1, checked in time.
//!
//! **The controller** acts on the port's force before it is applied: when this step's work
//! `w` would take `E_out` above the budget `b = E_in,remote − E_out`, it adds the damping
//! `f' = f − α Δx` with `α = (w − max(b, 0)) / |Δx|²`, so that `f' · Δx = max(b, 0)`
//! (Ryu & Hannaford's `α = −E_obs/(ΔT v²)` with the step included). The cut only shortens the
//! force along the motion; `α ≥ 0` is a damper. Its energy `w − w'` is counted as dissipated.
//!
//! **Scaling.** A motion- and force-scaling teleoperator (`x_s = x_m/n_p`, `f_h = f_e/n_f`)
//! amplifies power by `n_f/n_p`, so it cannot be passive in the devices' own units (the
//! paper's Section II). The master's port is observed in slave-equivalent units: its force
//! divided by `n_f` and its displacement by `n_p` (`scale = 1/(n_f·n_p)`), which is passivity
//! of the scaled network with the operator's impedance scaled by a positive constant — still
//! passive, so the stability argument holds.
//!
//! The PO and PC are per site and pure: no clock, no allocation, no lock.

use teleop_protocol::{PortEnergy, MAX_AXES};

use crate::error::SiteError;

/// One port's passivity observer and controller.
#[derive(Clone, Copy, Debug)]
pub struct PassivityPort {
    scale: f64,
    last_x: Option<[f64; MAX_AXES]>,
    energy: PortEnergy,
    /// The other port's `E_in`, the largest heard (it never decreases; a late or reordered
    /// message cannot lower the budget).
    remote_in_j: f64,
}

impl PassivityPort {
    /// A port whose work is `scale · f · Δx` (1 at the slave, `1/(n_f·n_p)` at the master).
    pub fn new(scale: f64) -> Result<Self, SiteError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(SiteError::Config {
                field: "passivity scale".into(),
                message: format!("must be a positive number, got {scale}"),
            });
        }
        Ok(Self {
            scale,
            ..Self::unscaled()
        })
    }

    /// A port in the devices' own units (the slave's: scale 1).
    pub const fn unscaled() -> Self {
        Self {
            scale: 1.0,
            last_x: None,
            energy: PortEnergy {
                in_j: 0.0,
                out_j: 0.0,
                dissipated_j: 0.0,
            },
            remote_in_j: 0.0,
        }
    }

    /// Takes the other port's `E_in` from a message (non-finite values are ignored; the
    /// decoders refuse them anyway).
    pub fn heard(&mut self, remote_in_j: f64) {
        self.remote_in_j = self.remote_in_j.max(remote_in_j);
    }

    /// The port's energies so far.
    pub fn energy(&self) -> PortEnergy {
        self.energy
    }

    /// The displacement since the last observed step, per axis (zero before the first).
    fn displacement(&self, x: &[f64]) -> [f64; MAX_AXES] {
        let mut dx = [0.0; MAX_AXES];
        if let Some(last) = &self.last_x {
            for ((d, now), before) in dx.iter_mut().zip(x).zip(last) {
                *d = now - before;
            }
        }
        dx
    }

    /// The controller: cuts `f` (in place) so that this step's output keeps the port's
    /// `E_out` within the other port's `E_in` as last [heard](PassivityPort::heard). Returns
    /// the energy it took out, J (0 when nothing was cut). `x` is the device's position now.
    pub fn control(&self, x: &[f64], f: &mut [f64]) -> f64 {
        let dx = self.displacement(x);
        let n = f.len().min(x.len()).min(MAX_AXES);
        let w = self.scale * dot(&f[..n], &dx[..n]);
        let budget = (self.remote_in_j - self.energy.out_j).max(0.0);
        let dx2 = dot(&dx[..n], &dx[..n]);
        if w <= budget || dx2 <= 0.0 || !w.is_finite() {
            return 0.0;
        }
        let alpha = (w - budget) / (self.scale * dx2);
        for (fi, di) in f[..n].iter_mut().zip(&dx[..n]) {
            *fi -= alpha * di;
        }
        w - budget
    }

    /// The observer: counts the step's work with the force the device applied, and what the
    /// controller took out of it; `x` is the position the step's work was done over (the
    /// same as [`PassivityPort::control`] was given).
    pub fn observe(&mut self, x: &[f64], f_applied: &[f64], dissipated_j: f64) {
        let dx = self.displacement(x);
        let n = f_applied.len().min(x.len()).min(MAX_AXES);
        let w = self.scale * dot(&f_applied[..n], &dx[..n]);
        if w.is_finite() {
            if w > 0.0 {
                self.energy.out_j += w;
            } else {
                self.energy.in_j -= w;
            }
        }
        if dissipated_j.is_finite() {
            self.energy.dissipated_j += dissipated_j;
        }
        let mut last = [0.0; MAX_AXES];
        let m = x.len().min(MAX_AXES);
        last[..m].copy_from_slice(&x[..m]);
        self.last_x = Some(last);
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn work_out_and_in_are_counted_apart() {
        let mut p = PassivityPort::new(1.0).unwrap();
        p.observe(&[0.0], &[0.0], 0.0);
        p.observe(&[0.1], &[2.0], 0.0); // pushes along the motion: 0.2 J out
        p.observe(&[0.05], &[2.0], 0.0); // motion against the force: 0.1 J in
        let e = p.energy();
        assert!(
            (e.out_j - 0.2).abs() < 1e-15 && (e.in_j - 0.1).abs() < 1e-15,
            "{e:?}"
        );
    }

    #[test]
    fn the_controller_holds_the_output_to_the_remote_input() {
        let mut p = PassivityPort::new(1.0).unwrap();
        p.observe(&[0.0, 0.0], &[0.0, 0.0], 0.0);
        let mut f = [4.0, 3.0];
        // Δx = (0.1, 0.1): w = 0.7 J, but only 0.3 J came in at the other port.
        p.heard(0.3);
        p.heard(0.1); // a late message lowers nothing
        let taken = p.control(&[0.1, 0.1], &mut f);
        assert!((taken - 0.4).abs() < 1e-12, "{taken}");
        assert!((0.1 * f[0] + 0.1 * f[1] - 0.3).abs() < 1e-12, "{f:?}");
        assert!(
            f[0] < 4.0 && f[1] < 3.0,
            "a damper only shortens the force: {f:?}"
        );
        p.observe(&[0.1, 0.1], &f, taken);
        let e = p.energy();
        assert!((e.out_j - 0.3).abs() < 1e-12 && (e.dissipated_j - 0.4).abs() < 1e-12);
        // Nothing left: the next push along the motion is cut to zero work.
        let mut g = [1.0, 0.0];
        p.control(&[0.2, 0.1], &mut g);
        assert!(g[0].abs() < 1e-12, "{g:?}");
    }

    #[test]
    fn input_and_standstill_are_left_alone() {
        let mut p = PassivityPort::new(0.5).unwrap();
        p.observe(&[1.0], &[0.0], 0.0);
        let mut f = [-3.0];
        assert_eq!(p.control(&[1.1], &mut f), 0.0); // against the motion: energy in
        assert_eq!(f, [-3.0]);
        let mut g = [5.0];
        assert_eq!(p.control(&[1.0], &mut g), 0.0); // no motion, no work
        assert_eq!(g, [5.0]);
        assert!(PassivityPort::new(0.0).is_err() && PassivityPort::new(f64::NAN).is_err());
    }
}
