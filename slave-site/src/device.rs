//! The slave device behind a trait a hardware driver can implement, and its simulation.
//!
//! The loop calls, each tick, [`SlaveDevice::sample`] (read the sensors: position, velocity,
//! contact force) and then [`SlaveDevice::actuate`] (command the actuator force, held until the
//! next call: a zero-order hold). Neither may allocate, lock or block for long: a driver talks
//! to its hardware through memory-mapped registers or a lock-free queue to an I/O thread.
//!
//! [`SimSlave`] is `P_s` with its local PD loop, `m ẍ + b ẋ + k x = f_e + f_sa` per axis, in
//! the environment of a scenario (free space, or a unilateral spring–damper wall, the same on
//! every axis), integrated by `teleop_synth::sim::dynamics` (classical RK4, `substeps` steps per
//! period, the force held): the same integrator, scenario and device as the offline simulator,
//! so a networked run can be compared with `synth::sim`. An optional actuator saturation
//! (`force_limit_n` of the scenario) clamps the applied force.

use teleop_protocol::{Axes, MAX_AXES};
use teleop_synth::sim::dynamics::{environment_force, Twin, TwinState};
use teleop_synth::sim::{Device, Environment, Operator, Scenario};

/// A device failure (the loop goes to safe mode with `FaultCode::Device`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeviceError {
    /// What failed (static: reporting allocates nothing).
    pub message: &'static str,
}

impl std::fmt::Display for DeviceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.message)
    }
}

/// One sensor reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlaveReading {
    /// Position per axis, m.
    pub x_s: Axes,
    /// Velocity per axis, m/s.
    pub v_s: Axes,
    /// Contact force on the slave per axis, N (the environment's force on it).
    pub f_e: Axes,
}

/// A slave device: the simulator or a hardware driver.
pub trait SlaveDevice: Send {
    /// Number of axes.
    fn axes(&self) -> usize;
    /// Reads the sensors at site time `t_s` (seconds since the loop started, on the tick grid).
    fn sample(&mut self, t_s: f64) -> Result<SlaveReading, DeviceError>;
    /// Commands the actuator forces (held until the next call); returns what is applied after
    /// the device's own saturation.
    fn actuate(&mut self, f_sa: &Axes) -> Result<Axes, DeviceError>;
    /// The device link's counts, for a device in another process (`--device udp`).
    fn link_counts(&self) -> Option<teleop_site::device_udp::DeviceLinkCounts> {
        None
    }
    /// The ROS 2 robot link's counts (`--device ros2`).
    fn robot_counts(&self) -> Option<teleop_site::ros2_robot::RobotLinkCounts> {
        None
    }
}

/// The simulated slave. See the module documentation.
#[derive(Clone, Debug)]
pub struct SimSlave {
    device: Device,
    environment: Environment,
    /// The twin integrator needs an operator for its master half; the slave has none.
    no_operator: Operator,
    saturation_n: Option<f64>,
    axes: usize,
    ts_s: f64,
    substeps: usize,
    t_s: f64,
    state: [TwinState; MAX_AXES],
    force: [f64; MAX_AXES],
}

impl SimSlave {
    /// A slave at rest at x = 0 with `axes` axes (1 to 6), period `ts_s`, `substeps` RK4 steps
    /// per period.
    pub fn new(
        device: Device,
        environment: Environment,
        saturation_n: Option<f64>,
        axes: usize,
        ts_s: f64,
        substeps: usize,
    ) -> Self {
        Self {
            device,
            environment,
            no_operator: Operator::Force {
                force: vec![[0.0, 0.0]],
            },
            saturation_n,
            axes: axes.clamp(1, MAX_AXES),
            ts_s,
            substeps: substeps.max(1),
            t_s: 0.0,
            state: [TwinState::default(); MAX_AXES],
            force: [0.0; MAX_AXES],
        }
    }

    /// The slave of `scenario` (its device, environment and actuator limit), as `slave-site
    /// --device sim` and the offline twin build it.
    pub fn for_scenario(scenario: &Scenario, axes: usize, ts_s: f64, substeps: usize) -> Self {
        Self::new(
            scenario.slave,
            scenario.environment.clone(),
            scenario.force_limit_n,
            axes,
            ts_s,
            substeps,
        )
    }

    fn twin(&self) -> Twin<'_> {
        Twin {
            master: self.device,
            slave: self.device,
            operator: &self.no_operator,
            environment: &self.environment,
        }
    }

    /// Integrates whole periods from the device's time up to `t_s` with the held forces.
    fn advance_to(&mut self, t_s: f64) {
        let periods = ((t_s - self.t_s) / self.ts_s).round();
        if periods.is_nan() || periods < 1.0 {
            return;
        }
        let n = periods.min(1e6) as u64;
        let (ts, sub) = (self.ts_s, self.substeps);
        for _ in 0..n {
            let t0 = self.t_s;
            for axis in 0..self.axes {
                let mut s = self.state[axis];
                self.twin()
                    .advance(&mut s, t0, ts, sub, 0.0, self.force[axis]);
                self.state[axis] = s;
            }
            self.t_s = t0 + ts;
        }
    }
}

impl SlaveDevice for SimSlave {
    fn axes(&self) -> usize {
        self.axes
    }

    fn sample(&mut self, t_s: f64) -> Result<SlaveReading, DeviceError> {
        self.advance_to(t_s);
        let mut r = SlaveReading {
            x_s: zeros(self.axes)?,
            v_s: zeros(self.axes)?,
            f_e: zeros(self.axes)?,
        };
        for axis in 0..self.axes {
            let s = self.state[axis];
            if !(s.x_s.is_finite() && s.v_s.is_finite()) {
                return Err(DeviceError {
                    message: "simulated slave diverged (non-finite state)",
                });
            }
            r.x_s.as_mut_slice()[axis] = s.x_s;
            r.v_s.as_mut_slice()[axis] = s.v_s;
            r.f_e.as_mut_slice()[axis] = environment_force(&self.environment, s.x_s, s.v_s);
        }
        Ok(r)
    }

    fn actuate(&mut self, f_sa: &Axes) -> Result<Axes, DeviceError> {
        let mut applied = zeros(self.axes)?;
        for (axis, (out, &f)) in applied
            .as_mut_slice()
            .iter_mut()
            .zip(f_sa.as_slice())
            .enumerate()
        {
            let f = if f.is_finite() { f } else { 0.0 };
            let f = self.saturation_n.map_or(f, |l| f.clamp(-l, l));
            self.force[axis] = f;
            *out = f;
        }
        Ok(applied)
    }
}

fn zeros(axes: usize) -> Result<Axes, DeviceError> {
    Axes::zeros(axes).map_err(|_| DeviceError {
        message: "axis count out of range",
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settles_at_force_over_stiffness_and_the_wall_pushes_back() {
        let ts = 1e-3;
        let mut free = SimSlave::new(Device::PAPER_SLAVE, Environment::Free, None, 2, ts, 4);
        free.actuate(&Axes::from_slice(&[1.8, -0.9]).unwrap())
            .unwrap();
        let mut r = free.sample(0.0).unwrap();
        for k in 1..=3000 {
            r = free.sample(k as f64 * ts).unwrap();
        }
        assert!((r.x_s.as_slice()[0] - 1.8 / 180.0).abs() < 1e-9);
        assert!((r.x_s.as_slice()[1] + 0.9 / 180.0).abs() < 1e-9);
        assert_eq!(r.f_e.as_slice(), &[0.0, 0.0]);

        let wall = Environment::Wall {
            position_m: 0.002,
            stiffness_n_per_m: 3000.0,
            damping_n_s_per_m: 2.0,
        };
        let mut s = SimSlave::new(Device::PAPER_SLAVE, wall, Some(5.0), 1, ts, 4);
        let applied = s.actuate(&Axes::from_slice(&[9.0]).unwrap()).unwrap();
        assert_eq!(
            applied.as_slice(),
            &[5.0],
            "saturated at the scenario's limit"
        );
        for k in 1..=3000 {
            r = s.sample(k as f64 * ts).unwrap();
        }
        // Static balance: 5 = 180 x + 3000 (x − 0.002).
        let x = (5.0 + 3000.0 * 0.002) / 3180.0;
        assert!((r.x_s.as_slice()[0] - x).abs() < 1e-9);
        assert!((r.f_e.as_slice()[0] + 3000.0 * (x - 0.002)).abs() < 1e-6);
    }

    #[test]
    fn skipped_ticks_are_integrated_as_whole_periods() {
        let ts = 1e-3;
        let f = Axes::from_slice(&[1.0]).unwrap();
        let mut a = SimSlave::new(Device::PAPER_SLAVE, Environment::Free, None, 1, ts, 4);
        let mut b = a.clone();
        a.actuate(&f).unwrap();
        b.actuate(&f).unwrap();
        for k in 1..=10 {
            a.sample(k as f64 * ts).unwrap();
        }
        let ra = a.sample(10.0 * ts).unwrap();
        let rb = b.sample(10.0 * ts).unwrap();
        assert_eq!(ra, rb);
    }
}
