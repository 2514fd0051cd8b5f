//! The slave device as a separate process on the teleop device link (`--device udp:ADDR`;
//! `docs/device-link.md`): a robot's driver or `deploy/devices/example_device.c` streams
//! readings, this site sends it the actuator forces.
//!
//! Each tick [`UdpSlave::sample`] takes the newest valid reading; it is a **device fault** (the
//! loop goes to safe mode, `FaultCode::Device`, and ramps the force to zero) when there is none
//! yet, when it is older than `--device-timeout-ms`, when the device reports a fault, or when
//! its `enable` bit is clear (the robot is not ready: not engageable). [`UdpSlave::actuate`]
//! sends the force as an `apply` command to the source of the reading that tick sampled (and
//! names its seq); the device's own
//! watchdog holds zero force 20 ms after the last command, so a site that dies leaves it safe.
//! The device's saturation is its own business: the site reports the force it commanded.

use std::net::SocketAddr;

use teleop_protocol::device_link::DeviceMode;
use teleop_protocol::Axes;
use teleop_site::clock;
use teleop_site::device_udp::{DeviceLinkCounts, Newest, UdpDeviceLink};

use crate::device::{DeviceError, SlaveDevice, SlaveReading};

/// The slave device behind the UDP link. See the module documentation.
#[derive(Debug)]
pub struct UdpSlave {
    link: UdpDeviceLink,
    axes: usize,
    /// `axes` zeros, made at start so that a tick builds its readings without a fallible call.
    zeros: Axes,
    timeout_ns: u64,
    /// The reading the last `sample` took (fresh or not): the command goes back to its source
    /// and names its seq.
    used: Option<Newest>,
}

const NO_READING: DeviceError = DeviceError {
    message: "no reading from the device yet (is it running and sending to --device?)",
};
const TOO_OLD: DeviceError = DeviceError {
    message: "no reading from the device within --device-timeout-ms",
};
const DEVICE_FAULT: DeviceError = DeviceError {
    message: "the device reports a fault",
};
const NOT_READY: DeviceError = DeviceError {
    message: "the device's enable bit is clear (robot not ready)",
};

impl UdpSlave {
    /// Listens on `bind` for a device of `axes` axes; readings older than `timeout_ns` are a
    /// fault (and a restarted device is accepted after that much silence).
    pub fn start(bind: SocketAddr, axes: usize, timeout_ns: u64) -> teleop_site::Result<Self> {
        let link = UdpDeviceLink::start(bind, axes, timeout_ns)?;
        let zeros = Axes::zeros(axes)
            .map_err(|e| teleop_site::SiteError::config("--axes", e.to_string()))?;
        Ok(Self {
            link,
            axes,
            zeros,
            timeout_ns,
            used: None,
        })
    }
}

fn axes_from(zeros: Axes, v: &[f64]) -> Axes {
    let mut a = zeros;
    for (dst, src) in a.as_mut_slice().iter_mut().zip(v) {
        *dst = *src;
    }
    a
}

impl SlaveDevice for UdpSlave {
    fn axes(&self) -> usize {
        self.axes
    }

    fn sample(&mut self, _t_s: f64) -> Result<SlaveReading, DeviceError> {
        let n = self.link.newest().ok_or(NO_READING)?;
        self.used = Some(n);
        if clock::now_ns().saturating_sub(n.received_ns) > self.timeout_ns {
            return Err(TOO_OLD);
        }
        let r = &n.reading;
        if r.fault {
            return Err(DEVICE_FAULT);
        }
        if !r.enable {
            return Err(NOT_READY);
        }
        Ok(SlaveReading {
            x_s: axes_from(self.zeros, &r.position_m),
            v_s: axes_from(self.zeros, &r.velocity_m_per_s),
            f_e: axes_from(self.zeros, &r.force_n),
        })
    }

    fn actuate(&mut self, f_sa: &Axes) -> Result<Axes, DeviceError> {
        // Not sent (no device yet, or a full socket buffer): the device's own watchdog holds
        // zero force, and the next tick sends again; a lasting silence shows in `sample`.
        if let Some(used) = &self.used {
            self.link
                .send(used, DeviceMode::Apply, f_sa.as_slice(), clock::now_ns());
        }
        Ok(*f_sa)
    }

    fn link_counts(&self) -> Option<DeviceLinkCounts> {
        Some(self.link.counts())
    }
}
