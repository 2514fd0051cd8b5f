//! The slave device as a separate process on the teleop device link (`--device udp:ADDR`;
//! `docs/device-link.md`): a robot's driver or `deploy/devices/example_device.c` streams
//! readings, this site sends it the actuator forces, through the device TOML's axis map and
//! limits (`--device-config`, [`teleop_site::device_map`]).
//!
//! Each tick [`UdpSlave::sample`] judges the newest valid reading
//! ([`teleop_site::device_port`]); anything but ready is a **device fault** (the loop goes to
//! safe mode, `FaultCode::Device`, and ramps the force to zero): no reading yet, one older than
//! `--device-timeout-ms`, the device's fault flag, a position outside the TOML's workspace, or
//! a clear `enable` bit (the robot is not ready: not engageable). [`UdpSlave::actuate`] sends
//! the force as an `apply` command to the source of the reading that tick sampled (and names
//! its seq); the device's own watchdog holds zero force 20 ms after the last command, so a
//! site that dies leaves it safe. The device's saturation is its own business: the site
//! reports the force it commanded (after the TOML's `force_limit_n`).

use std::net::SocketAddr;

use teleop_protocol::device_link::DeviceMode;
use teleop_protocol::Axes;
use teleop_site::clock;
use teleop_site::device_map::DeviceMap;
use teleop_site::device_port::DevicePort;
use teleop_site::device_udp::DeviceLinkCounts;

use crate::device::{DeviceError, SlaveDevice, SlaveReading};

/// The slave device behind the UDP link. See the module documentation.
#[derive(Debug)]
pub struct UdpSlave {
    port: DevicePort,
    /// `axes` zeros, made at start so that a tick builds its readings without a fallible call.
    zeros: Axes,
}

impl UdpSlave {
    /// Listens on `bind` for the device `map` describes; readings older than `timeout_ns`
    /// are a fault (and a restarted device is accepted after that much silence).
    pub fn start(bind: SocketAddr, map: DeviceMap, timeout_ns: u64) -> teleop_site::Result<Self> {
        let zeros = Axes::zeros(map.axes())
            .map_err(|e| teleop_site::SiteError::config("--axes", e.to_string()))?;
        Ok(Self {
            port: DevicePort::start(bind, map, timeout_ns)?,
            zeros,
        })
    }
}

impl SlaveDevice for UdpSlave {
    fn axes(&self) -> usize {
        self.port.axes()
    }

    fn sample(&mut self, _t_s: f64) -> Result<SlaveReading, DeviceError> {
        if let Some(message) = self.port.sample(clock::now_ns()).why() {
            return Err(DeviceError { message });
        }
        let (mut x_s, mut v_s, mut f_e) = (self.zeros, self.zeros, self.zeros);
        for (i, ((x, v), f)) in x_s
            .as_mut_slice()
            .iter_mut()
            .zip(v_s.as_mut_slice())
            .zip(f_e.as_mut_slice())
            .enumerate()
        {
            let a = self.port.axis(i);
            (*x, *v, *f) = (a.x_m, a.v_m_per_s, a.f_n);
        }
        Ok(SlaveReading { x_s, v_s, f_e })
    }

    fn actuate(&mut self, f_sa: &Axes) -> Result<Axes, DeviceError> {
        // Not sent (no device yet, or a full socket buffer): the device's own watchdog holds
        // zero force, and the next tick sends again; a lasting silence shows in `sample`.
        // The force as sent (the TOML's limit) is what the site records.
        let mut sent = *f_sa;
        for (i, f) in sent.as_mut_slice().iter_mut().enumerate() {
            *f = self.port.limit_n(i, *f);
        }
        self.port
            .command(DeviceMode::Apply, sent.as_slice(), clock::now_ns());
        Ok(sent)
    }

    fn link_counts(&self) -> Option<DeviceLinkCounts> {
        Some(self.port.counts())
    }
}
