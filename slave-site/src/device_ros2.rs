//! The slave device as a ROS 2 robot under ros2_control (`--device ros2 --device-config FILE`,
//! issue 11 §2): its joint states are the readings, an effort command per tick the actuation
//! (`teleop_site::ros2_robot` speaks rmw_zenoh; `teleop_site::ros2_robot_config` reads the
//! file: topics, domain, which joint is each axis and its units).
//!
//! The same device contract as every other (`crate::device`): [`Ros2Slave::sample`] judges the
//! newest joint state, and anything but a fresh one inside the workspace is a **device fault**
//! (safe mode, force ramped to zero, the master fades): no joint state yet, one older than
//! `--device-timeout-ms` (the robot node stopped, its driver hung, the graph split), a mapped
//! joint outside the file's `workspace_m`, and with a wrench topic a wrench that old.
//! [`Ros2Slave::actuate`] publishes the force as efforts on the mapped joints (zero on the
//! controller's others), every tick, also in safe mode (where the loop commands zero); the
//! site's last act is a zero command (`Ros2RobotLink`'s drop). A joint state without
//! velocities gets them from the difference of its positions and the previous one's over
//! their arrival times.
//!
//! **Safety note for a real robot**: ros2_control's forward command controllers hold the last
//! command they received. A slave site that is killed (no last zero) leaves the last effort —
//! a small one, since the loop ramps forces down on every fault, but not zero. Run the robot's
//! effort controller behind a command timeout (a controller chain or a safety controller) when
//! the robot can hurt anyone; the README's "ROS 2" section says so too.

use teleop_protocol::ros2::robot::JointPick;
use teleop_protocol::{Axes, MAX_AXES};
use teleop_site::clock;
use teleop_site::ros2_robot::{Arrived, RobotLinkCounts, Ros2RobotLink};
use teleop_site::ros2_robot_config::Ros2RobotConfig;
use teleop_site::zenoh::Session;

use crate::device::{DeviceError, SlaveDevice, SlaveReading};

/// The robot as the slave device. See the module documentation.
#[derive(Debug)]
pub struct Ros2Slave {
    link: Ros2RobotLink,
    config: Ros2RobotConfig,
    timeout_ns: u64,
    zeros: Axes,
    /// The newest distinct pick's positions (teleop m) and arrival: a pick with another
    /// arrival is new, and without velocities differenced against this one.
    previous: Option<([f64; MAX_AXES], u64)>,
    velocity: [f64; MAX_AXES],
}

const fn fault(message: &'static str) -> DeviceError {
    DeviceError { message }
}

impl Ros2Slave {
    /// Subscribes the robot's topics on `session` (or its own, see the file's `connect`).
    pub fn start(
        config: Ros2RobotConfig,
        session: &Session,
        timeout_ns: u64,
    ) -> teleop_site::Result<Self> {
        let zeros = Axes::zeros(config.axes.len())
            .map_err(|e| teleop_site::SiteError::config("--axes", e.to_string()))?;
        Ok(Self {
            link: Ros2RobotLink::start(&config, session)?,
            config,
            timeout_ns,
            zeros,
            previous: None,
            velocity: [0.0; MAX_AXES],
        })
    }

    fn fresh(&self, received_ns: u64, now_ns: u64) -> bool {
        now_ns.saturating_sub(received_ns) <= self.timeout_ns
    }

    /// Teleop positions of a pick, and its velocities (the robot's, or differenced).
    fn kinematics(&mut self, a: &Arrived<JointPick>) -> ([f64; MAX_AXES], [f64; MAX_AXES]) {
        let mut x = [0.0; MAX_AXES];
        for (i, ax) in self.config.axes.iter().enumerate() {
            x[i] = ax.map.position_m(a.sample.position[i]);
            if let Some(v) = a.sample.velocity {
                self.velocity[i] = ax.map.velocity_m_per_s(v[i]);
            }
        }
        let new = self.previous.is_none_or(|(_, t)| t != a.received_ns);
        if !new {
            return (x, self.velocity);
        }
        if let (None, Some((px, pt))) = (a.sample.velocity, self.previous) {
            let dt_s = a.received_ns.saturating_sub(pt) as f64 * 1e-9;
            if dt_s > 0.0 {
                for i in 0..self.config.axes.len() {
                    self.velocity[i] = (x[i] - px[i]) / dt_s;
                }
            }
        }
        self.previous = Some((x, a.received_ns));
        (x, self.velocity)
    }

    fn contact_forces(&self, now_ns: u64) -> Result<[f64; MAX_AXES], DeviceError> {
        let mut f = [0.0; MAX_AXES];
        if self.config.wrench.is_none() {
            return Ok(f);
        }
        let w = self
            .link
            .newest_wrench()
            .ok_or(fault("no wrench from the robot's force sensor yet"))?;
        if !self.fresh(w.received_ns, now_ns) {
            return Err(fault(
                "the robot's wrench is older than --device-timeout-ms",
            ));
        }
        for (i, ax) in self.config.axes.iter().enumerate() {
            if let Some(c) = ax.wrench_force {
                f[i] = ax.map.force_n(w.sample.force[c]);
            }
        }
        Ok(f)
    }
}

impl SlaveDevice for Ros2Slave {
    fn axes(&self) -> usize {
        self.config.axes.len()
    }

    fn sample(&mut self, _t_s: f64) -> Result<SlaveReading, DeviceError> {
        let now_ns = clock::now_ns();
        let newest = self
            .link
            .newest()
            .ok_or(fault("no joint state from the robot yet"))?;
        if !self.fresh(newest.received_ns, now_ns) {
            return Err(fault(
                "the robot's joint state is older than --device-timeout-ms",
            ));
        }
        let (x, v) = self.kinematics(&newest);
        if self
            .config
            .axes
            .iter()
            .zip(&x)
            .any(|(ax, x)| !ax.map.inside(*x))
        {
            return Err(fault("a joint of the robot is outside the workspace"));
        }
        let f = self.contact_forces(now_ns)?;
        let (mut x_s, mut v_s, mut f_e) = (self.zeros, self.zeros, self.zeros);
        let n = self.config.axes.len();
        x_s.as_mut_slice().copy_from_slice(&x[..n]);
        v_s.as_mut_slice().copy_from_slice(&v[..n]);
        f_e.as_mut_slice().copy_from_slice(&f[..n]);
        Ok(SlaveReading { x_s, v_s, f_e })
    }

    fn actuate(&mut self, f_sa: &Axes) -> Result<Axes, DeviceError> {
        // The force as sent (the file's limit) is what the site records.
        let mut sent = *f_sa;
        for (f, ax) in sent.as_mut_slice().iter_mut().zip(&self.config.axes) {
            *f = ax.map.limit_n(*f);
        }
        let axes = &self.config.axes;
        self.link.command(
            axes.iter()
                .zip(f_sa.as_slice())
                .map(|(ax, f)| (ax.map.index, ax.map.device_force(*f))),
        );
        Ok(sent)
    }

    fn robot_counts(&self) -> Option<RobotLinkCounts> {
        Some(self.link.counts())
    }
}
