//! The master device as a separate process on the teleop device link (`master-site run
//! --device udp:ADDR`; `docs/device-link.md`): a haptic device's driver (Force Dimension
//! `dhd`, OpenHaptics, libnifalcon, CHAI3D — `deploy/devices/`) streams its handle's position,
//! velocity, the hand force if it senses one, and the operator's `enable` (deadman or clutch);
//! the site sends it `f_ma`, through the device TOML's axis map and limits
//! ([`teleop_site::device_map`]).
//!
//! Each tick [`UdpMaster::read`] judges the newest reading ([`teleop_site::device_port`]):
//! the loop engages only while it is ready, and an engaged loop fades and disengages the
//! slave when it is not — the enable released (a release), or the device silent beyond
//! `--device-timeout-ms`, faulted or outside its workspace (a `Device` fault; see
//! `crate::safety`). A tick that finds no fresh reading keeps the last values it had: the
//! controller does not run on them (the loop is fading), and the recording shows them held.
//!
//! Time: the operator is a person, not a script, so the "scenario time" that `--duration-s`
//! counts is the site's wall time since the first engage.

use std::net::SocketAddr;

use anyhow::Result;
use teleop_protocol::device_link::DeviceMode;
use teleop_site::clock;
use teleop_site::device_map::DeviceMap;
use teleop_site::device_port::{DeviceCondition, DevicePort};
use teleop_site::device_udp::DeviceLinkCounts;

use crate::device::{MasterDevice, MasterSample};

/// The master device behind the UDP link. See the module documentation.
#[derive(Debug)]
pub struct UdpMaster {
    port: DevicePort,
    condition: DeviceCondition,
    started_ns: Option<u64>,
    now_ns: u64,
}

impl UdpMaster {
    /// Listens on `bind` for the device `map` describes; a reading older than `timeout_ns`
    /// at a tick is a device fault.
    pub fn start(bind: SocketAddr, map: DeviceMap, timeout_ns: u64) -> Result<Self> {
        Ok(Self {
            port: DevicePort::start(bind, map, timeout_ns)?,
            condition: DeviceCondition::NoReading,
            started_ns: None,
            now_ns: 0,
        })
    }
}

impl MasterDevice for UdpMaster {
    fn axes(&self) -> usize {
        self.port.axes()
    }

    fn read(&mut self, out: &mut [MasterSample]) -> Result<()> {
        self.now_ns = clock::now_ns();
        self.condition = self.port.sample(self.now_ns);
        if matches!(
            self.condition,
            DeviceCondition::NoReading | DeviceCondition::Stale
        ) {
            return Ok(()); // nothing new: `out` keeps the last values
        }
        for (i, o) in out.iter_mut().enumerate() {
            let a = self.port.axis(i);
            *o = MasterSample {
                x_m: a.x_m,
                v_m: a.v_m_per_s,
                f_h: a.f_n,
            };
        }
        Ok(())
    }

    fn apply(&mut self, f_ma: &[f64], active: bool) -> Result<()> {
        // Not sent (no device yet, a full socket buffer): the device's own watchdog holds
        // zero force; a lasting silence shows in `read`.
        let mode = if active {
            DeviceMode::Apply
        } else {
            DeviceMode::HoldZero
        };
        self.port.command(mode, f_ma, clock::now_ns());
        Ok(())
    }

    fn start(&mut self) {
        self.started_ns = Some(self.now_ns);
    }

    fn scenario_time_s(&self) -> f64 {
        self.started_ns
            .map_or(0.0, |s| self.now_ns.saturating_sub(s) as f64 * 1e-9)
    }

    fn limit_n(&mut self, axis: usize, f_n: f64) -> f64 {
        self.port.limit_n(axis, f_n)
    }

    fn condition(&self) -> DeviceCondition {
        self.condition
    }

    fn link_counts(&self) -> Option<DeviceLinkCounts> {
        Some(self.port.counts())
    }
}
