//! The master device and the operator behind a trait a hardware driver can implement, and the
//! simulated one: `P_m` with its local PD (`m ẍ + b ẋ + k x = f_h + f_ma`) and an operator from
//! the scenario (hand impedance following waypoints, or a scripted force), integrated with the
//! simulator's own RK4 twin ([`teleop_synth::sim::dynamics::Twin`]) so the networked run and
//! `teleop_synth::sim::simulate` integrate the master identically.

use anyhow::{bail, Result};
use teleop_site::device_port::DeviceCondition;
use teleop_site::device_udp::DeviceLinkCounts;
use teleop_synth::sim::dynamics::{hand_force, Twin, TwinState};
use teleop_synth::sim::{Environment, Scenario};

/// One sample of the master device, per axis.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MasterSample {
    /// Position in m.
    pub x_m: f64,
    /// Velocity in m/s.
    pub v_m: f64,
    /// Hand force on the master in N.
    pub f_h: f64,
}

/// A master device (with its operator). Calls come from the real-time loop: they must not
/// block for long or allocate.
pub trait MasterDevice: Send {
    /// Number of axes.
    fn axes(&self) -> usize;
    /// Sample every axis into `out` (one entry per axis).
    fn read(&mut self, out: &mut [MasterSample]) -> Result<()>;
    /// Apply `f_ma` (one per axis), held until the next call, for the coming period.
    /// `active`: the loop is engaged or fading its feedback out; otherwise `f_ma` is zero and
    /// a device on the link is told to hold zero force (`hold` mode).
    fn apply(&mut self, f_ma: &[f64], active: bool) -> Result<()>;
    /// `periods` control periods passed with no tick (the host held the loop): the actuator
    /// held its last force through them, as a zero-order hold does. A hardware device has
    /// nothing to do (its physics ran on); the simulated one integrates them, so that the
    /// next [`MasterDevice::read`] samples the device at the present, not where it was when
    /// the loop stopped.
    fn elapse(&mut self, _periods: u32) -> Result<()> {
        Ok(())
    }
    /// The scenario (the operator's script) starts now: called once, at the first engage. A
    /// hardware device with a human operator ignores it.
    fn start(&mut self) {}
    /// Scenario time in s (0 before [`MasterDevice::start`]).
    fn scenario_time_s(&self) -> f64 {
        0.0
    }
    /// What the last [`MasterDevice::read`] says about the device: anything but ready keeps
    /// the loop from engaging and fades an engaged one (`crate::safety`). The simulated
    /// device is always ready (its operator's enable always pressed).
    fn condition(&self) -> DeviceCondition {
        DeviceCondition::Ready
    }
    /// Axis `axis`'s force `f_n` as the device will be sent it (a device TOML's
    /// `force_limit_n`; a device on the link counts the commands it cut); the simulated device
    /// takes any force.
    fn limit_n(&mut self, _axis: usize, f_n: f64) -> f64 {
        f_n
    }
    /// The device link's counts, for a device on it.
    fn link_counts(&self) -> Option<DeviceLinkCounts> {
        None
    }
}

/// The simulated master: every axis runs the same scenario.
#[derive(Debug)]
pub struct SimMaster {
    scenario: Scenario,
    states: Vec<TwinState>,
    /// The actuator forces held since the last `apply`, N.
    held: Vec<f64>,
    ts_s: f64,
    substeps: usize,
    started: bool,
    ticks: u64,
}

impl SimMaster {
    /// RK4 substeps per period, as `teleop_synth::sim::SimSetup` uses by default.
    pub const SUBSTEPS: usize = 4;

    /// `axes` axes of `scenario`'s master and operator at period `ts_s`.
    pub fn new(scenario: &Scenario, axes: usize, ts_s: f64) -> Result<Self> {
        if axes == 0 || axes > teleop_protocol::MAX_AXES {
            bail!(
                "axes must be 1 to {}, got {axes}",
                teleop_protocol::MAX_AXES
            );
        }
        Ok(Self {
            scenario: scenario.clone(),
            states: vec![TwinState::default(); axes],
            held: vec![0.0; axes],
            ts_s,
            substeps: Self::SUBSTEPS,
            started: false,
            ticks: 0,
        })
    }

    fn t_s(&self) -> f64 {
        self.ticks as f64 * self.ts_s
    }
}

impl MasterDevice for SimMaster {
    fn axes(&self) -> usize {
        self.states.len()
    }

    fn read(&mut self, out: &mut [MasterSample]) -> Result<()> {
        let t = self.t_s();
        for (o, s) in out.iter_mut().zip(&self.states) {
            // Before the scenario starts the hand holds still (zero force at rest).
            let f_h = if self.started {
                hand_force(&self.scenario.operator, t, s.x_m, s.v_m)
            } else {
                0.0
            };
            *o = MasterSample {
                x_m: s.x_m,
                v_m: s.v_m,
                f_h,
            };
        }
        Ok(())
    }

    fn apply(&mut self, f_ma: &[f64], _active: bool) -> Result<()> {
        for (held, f) in self.held.iter_mut().zip(f_ma) {
            *held = *f;
        }
        self.integrate(1);
        Ok(())
    }

    fn elapse(&mut self, periods: u32) -> Result<()> {
        self.integrate(periods);
        Ok(())
    }

    fn start(&mut self) {
        self.started = true;
    }

    fn scenario_time_s(&self) -> f64 {
        self.t_s()
    }
}

impl SimMaster {
    /// Integrates `periods` periods with the held forces (nothing before the scenario starts).
    fn integrate(&mut self, periods: u32) {
        if !self.started {
            return;
        }
        // The slave half of the twin is unused here: free space, no actuator, it stays at rest.
        let twin = Twin {
            master: self.scenario.master,
            slave: self.scenario.slave,
            operator: &self.scenario.operator,
            environment: &Environment::Free,
        };
        for _ in 0..periods {
            let t = self.t_s();
            for (s, f) in self.states.iter_mut().zip(&self.held) {
                twin.advance(s, t, self.ts_s, self.substeps, *f, 0.0);
            }
            self.ticks += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_still_until_started_then_follows_the_hand() {
        let scenario = Scenario::free_then_wall();
        let mut m = SimMaster::new(&scenario, 2, 1e-3).unwrap();
        let mut out = [MasterSample::default(); 2];
        for _ in 0..100 {
            m.apply(&[0.0, 0.0], true).unwrap();
        }
        m.read(&mut out).unwrap();
        assert_eq!(out[0], MasterSample::default());
        m.start();
        for _ in 0..400 {
            m.apply(&[0.0, 0.0], true).unwrap();
        }
        m.read(&mut out).unwrap();
        // The reference reaches 8 mm at 0.4 s; the hand pulls the master towards it.
        assert!(out[0].x_m > 1e-4, "{:?}", out[0]);
        assert_eq!(out[0], out[1]);
        assert!((m.scenario_time_s() - 0.4).abs() < 1e-12);
        assert!(SimMaster::new(&scenario, 7, 1e-3).is_err());
    }

    /// Periods the loop did not tick are integrated with the force last applied (a
    /// zero-order hold): the same trajectory as ticking through them with that force.
    #[test]
    fn elapsed_periods_hold_the_last_force() {
        let scenario = Scenario::free_then_wall();
        // Holding through elapsed periods is the same as applying the same force each period.
        let (mut a, mut b) = (
            SimMaster::new(&scenario, 1, 1e-3).unwrap(),
            SimMaster::new(&scenario, 1, 1e-3).unwrap(),
        );
        a.start();
        b.start();
        for _ in 0..5 {
            a.apply(&[0.3], true).unwrap();
        }
        b.apply(&[0.3], true).unwrap();
        b.elapse(4).unwrap();
        let (mut ra, mut rb) = ([MasterSample::default()], [MasterSample::default()]);
        a.read(&mut ra).unwrap();
        b.read(&mut rb).unwrap();
        assert_eq!(ra, rb);
    }
}
