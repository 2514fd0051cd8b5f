//! The physical twin: master and slave devices with their local PD loops, the operator's hand
//! and the environment, integrated by classical fourth-order Runge–Kutta with the actuator
//! forces held over each control period (zero-order hold, as the sites apply them).
//!
//! Master: `m_m ẍ_m + b_m ẋ_m + k_m x_m = f_h + f_ma`; slave: `m_s ẍ_s + b_s ẋ_s + k_s x_s =
//! f_e + f_sa` (DESIGN.md signs: `f_h` is the hand's force on the master, `f_e` the
//! environment's on the slave). The wall makes the slave side non-linear (unilateral contact),
//! which is why this integrates rather than using the exact ZOH map.

use super::scenario::{interpolate, Device, Environment, Operator};

/// Positions and velocities of both devices.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TwinState {
    /// Master position in m.
    pub x_m: f64,
    /// Master velocity in m/s.
    pub v_m: f64,
    /// Slave position in m.
    pub x_s: f64,
    /// Slave velocity in m/s.
    pub v_s: f64,
}

/// The hand force on the master at time `t_s`.
pub fn hand_force(op: &Operator, t_s: f64, x_m: f64, v_m: f64) -> f64 {
    match op {
        Operator::Impedance {
            stiffness_n_per_m,
            damping_n_s_per_m,
            reference,
        } => {
            let (x_ref, v_ref) = interpolate(reference, t_s);
            stiffness_n_per_m * (x_ref - x_m) + damping_n_s_per_m * (v_ref - v_m)
        }
        Operator::Force { force } => interpolate(force, t_s).0,
    }
}

/// The environment's force on the slave (never pulling on it).
pub fn environment_force(env: &Environment, x_s: f64, v_s: f64) -> f64 {
    match env {
        Environment::Free => 0.0,
        Environment::Wall {
            position_m,
            stiffness_n_per_m,
            damping_n_s_per_m,
        } => {
            let depth = x_s - position_m;
            if depth <= 0.0 {
                0.0
            } else {
                (-(stiffness_n_per_m * depth + damping_n_s_per_m * v_s)).min(0.0)
            }
        }
    }
}

/// Everything the integrator needs besides the state.
#[derive(Clone, Copy, Debug)]
pub struct Twin<'a> {
    /// Master device.
    pub master: Device,
    /// Slave device.
    pub slave: Device,
    /// Operator.
    pub operator: &'a Operator,
    /// Environment.
    pub environment: &'a Environment,
}

impl Twin<'_> {
    fn derivative(&self, t_s: f64, s: &TwinState, f_ma: f64, f_sa: f64) -> TwinState {
        let f_h = hand_force(self.operator, t_s, s.x_m, s.v_m);
        let f_e = environment_force(self.environment, s.x_s, s.v_s);
        let (m, sl) = (self.master, self.slave);
        TwinState {
            x_m: s.v_m,
            v_m: (f_h + f_ma - m.damping_n_s_per_m * s.v_m - m.stiffness_n_per_m * s.x_m)
                / m.mass_kg,
            x_s: s.v_s,
            v_s: (f_e + f_sa - sl.damping_n_s_per_m * s.v_s - sl.stiffness_n_per_m * s.x_s)
                / sl.mass_kg,
        }
    }

    /// Advance `state` from `t_s` by `dt_s` in `substeps` RK4 steps with the actuator forces held.
    pub fn advance(
        &self,
        state: &mut TwinState,
        t_s: f64,
        dt_s: f64,
        substeps: usize,
        f_ma: f64,
        f_sa: f64,
    ) {
        let n = substeps.max(1);
        let h = dt_s / n as f64;
        for i in 0..n {
            let t = t_s + i as f64 * h;
            let add = |s: &TwinState, k: &TwinState, c: f64| TwinState {
                x_m: s.x_m + c * k.x_m,
                v_m: s.v_m + c * k.v_m,
                x_s: s.x_s + c * k.x_s,
                v_s: s.v_s + c * k.v_s,
            };
            let k1 = self.derivative(t, state, f_ma, f_sa);
            let k2 = self.derivative(t + 0.5 * h, &add(state, &k1, 0.5 * h), f_ma, f_sa);
            let k3 = self.derivative(t + 0.5 * h, &add(state, &k2, 0.5 * h), f_ma, f_sa);
            let k4 = self.derivative(t + h, &add(state, &k3, h), f_ma, f_sa);
            let w = h / 6.0;
            state.x_m += w * (k1.x_m + 2.0 * k2.x_m + 2.0 * k3.x_m + k4.x_m);
            state.v_m += w * (k1.v_m + 2.0 * k2.v_m + 2.0 * k3.v_m + k4.v_m);
            state.x_s += w * (k1.x_s + 2.0 * k2.x_s + 2.0 * k3.x_s + k4.x_s);
            state.v_s += w * (k1.v_s + 2.0 * k2.v_s + 2.0 * k3.v_s + k4.v_s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Free slave under a constant force settles at f / k (its local P loop), and the
    /// integrated free response matches the closed form of a damped oscillator.
    #[test]
    fn matches_closed_form_of_a_mass_spring_damper() {
        let op = Operator::Force {
            force: vec![[0.0, 0.0]],
        };
        let env = Environment::Free;
        let twin = Twin {
            master: Device::PAPER_MASTER,
            slave: Device::PAPER_SLAVE,
            operator: &op,
            environment: &env,
        };
        let mut s = TwinState::default();
        let f = 1.8;
        for k in 0..2000 {
            twin.advance(&mut s, k as f64 * 1e-3, 1e-3, 4, 0.0, f);
        }
        assert!((s.x_s - f / 180.0).abs() < 1e-9, "x_s = {}", s.x_s);
        // Free decay from x0 = 1 mm: m = 0.2, b = 8.4, k = 180: ζ = 0.7, ωn = 30.
        let mut s = TwinState {
            x_s: 1e-3,
            ..Default::default()
        };
        for k in 0..100 {
            twin.advance(&mut s, k as f64 * 1e-3, 1e-3, 4, 0.0, 0.0);
        }
        let (wn, z, t): (f64, f64, f64) = (30.0, 0.7, 0.1);
        let wd = wn * (1.0 - z * z).sqrt();
        let exact = 1e-3 * (-z * wn * t).exp() * ((wd * t).cos() + z * wn / wd * (wd * t).sin());
        assert!((s.x_s - exact).abs() < 1e-10, "{} vs {exact}", s.x_s);
    }

    #[test]
    fn wall_pushes_but_never_pulls() {
        let env = Environment::Wall {
            position_m: 0.0,
            stiffness_n_per_m: 1000.0,
            damping_n_s_per_m: 10.0,
        };
        assert_eq!(environment_force(&env, -0.01, 0.0), 0.0);
        assert!((environment_force(&env, 0.01, 0.0) + 10.0).abs() < 1e-12);
        assert_eq!(environment_force(&env, 0.001, -10.0), 0.0);
    }
}
