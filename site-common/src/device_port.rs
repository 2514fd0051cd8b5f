//! A site's device on the teleop device link, as its loop sees it each tick: the newest reading
//! judged (fresh, not faulted, inside its workspace, enabled) and read in teleop units through
//! the device TOML ([`DeviceMap`]); the tick's forces mapped, clamped and sent back to the
//! reading's source. Both sites' device adapters (`slave-site`'s `UdpSlave`, `master-site`'s
//! `UdpMaster`) are this plus what their site does with a device that is not ready — so the
//! two sites judge a device by one rule.
//!
//! Nothing here allocates, locks or blocks: the readings are the link's non-blocking reads of
//! its socket at the tick, the command is one non-blocking `send_to` (see [`crate::device_udp`]).

use std::net::SocketAddr;

use teleop_protocol::device_link::DeviceMode;
use teleop_protocol::DeviceStatus;

use crate::device_map::{DeviceMap, SiteAxis};
use crate::device_udp::{DeviceLinkCounts, Newest, UdpDeviceLink};
use crate::error::Result;

/// What the reading a tick sampled says about the device, in the order it is judged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeviceCondition {
    /// A fresh reading, no fault, inside the workspace, enable set.
    Ready,
    /// No valid reading yet.
    NoReading,
    /// The newest reading is older than the device timeout.
    Stale,
    /// The device reports a fault (its flag).
    Fault,
    /// Teleop axis `.0` is outside its `workspace_m`.
    OutsideWorkspace(usize),
    /// The enable bit is clear (the operator's deadman released; the robot not ready).
    NotEnabled,
}

impl DeviceCondition {
    /// Why the device is not ready, for events and errors (`None` when ready).
    pub fn why(self) -> Option<&'static str> {
        Some(match self {
            Self::Ready => return None,
            Self::NoReading => "no reading from the device yet (is it sending to --device?)",
            Self::Stale => "no reading from the device within --device-timeout-ms",
            Self::Fault => "the device reports a fault",
            Self::OutsideWorkspace(_) => "the device is outside its workspace_m (--device-config)",
            Self::NotEnabled => "the device's enable bit is clear",
        })
    }
}

impl DeviceCondition {
    /// As the recorded `MasterState` carries it: the status and the axis it names (0 but for
    /// `OutsideWorkspace`).
    pub fn to_status(self) -> (DeviceStatus, u8) {
        match self {
            Self::Ready => (DeviceStatus::Ready, 0),
            Self::NoReading => (DeviceStatus::NoReading, 0),
            Self::Stale => (DeviceStatus::Stale, 0),
            Self::Fault => (DeviceStatus::Fault, 0),
            Self::OutsideWorkspace(axis) => (
                DeviceStatus::OutsideWorkspace,
                u8::try_from(axis).unwrap_or(u8::MAX),
            ),
            Self::NotEnabled => (DeviceStatus::NotEnabled, 0),
        }
    }

    /// From a recorded status and axis ([`DeviceCondition::to_status`] undone).
    pub fn from_status(status: DeviceStatus, axis: u8) -> Self {
        match status {
            DeviceStatus::Ready => Self::Ready,
            DeviceStatus::NoReading => Self::NoReading,
            DeviceStatus::Stale => Self::Stale,
            DeviceStatus::Fault => Self::Fault,
            DeviceStatus::OutsideWorkspace => Self::OutsideWorkspace(usize::from(axis)),
            DeviceStatus::NotEnabled => Self::NotEnabled,
        }
    }
}

/// The device behind the link, judged and mapped. See the module documentation.
#[derive(Debug)]
pub struct DevicePort {
    link: UdpDeviceLink,
    map: DeviceMap,
    timeout_ns: u64,
    used: Option<Newest>,
    /// [`DevicePort::limit_n`] cut a force of the coming command.
    cut: bool,
    force_limited: u64,
    outside_workspace: u64,
}

impl DevicePort {
    /// Listens on `bind` for the device `map` describes; a reading older than `timeout_ns` at
    /// a tick is stale (and a restarted device is accepted after that much silence).
    pub fn start(bind: SocketAddr, map: DeviceMap, timeout_ns: u64) -> Result<Self> {
        let link = UdpDeviceLink::start(bind, usize::from(map.device_axes()), timeout_ns)?;
        Ok(Self {
            link,
            map,
            timeout_ns,
            used: None,
            cut: false,
            force_limited: 0,
            outside_workspace: 0,
        })
    }

    /// Teleop axes.
    pub fn axes(&self) -> usize {
        self.map.axes()
    }

    /// The address it listens on.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.link.local_addr()
    }

    /// Takes the newest reading for this tick at `now_ns` (site clock) and judges it.
    pub fn sample(&mut self, now_ns: u64) -> DeviceCondition {
        let Some(n) = self.link.poll() else {
            return DeviceCondition::NoReading;
        };
        self.used = Some(n);
        let r = &n.reading;
        if now_ns.saturating_sub(n.received_ns) > self.timeout_ns {
            return DeviceCondition::Stale;
        }
        if r.fault {
            return DeviceCondition::Fault;
        }
        if let Some(axis) = self.map.outside_workspace(r) {
            self.outside_workspace += 1;
            return DeviceCondition::OutsideWorkspace(axis);
        }
        if !r.enable {
            return DeviceCondition::NotEnabled;
        }
        DeviceCondition::Ready
    }

    /// Teleop axis `i` of the reading the last [`DevicePort::sample`] took (zeros before any).
    pub fn axis(&self, i: usize) -> SiteAxis {
        self.used
            .map_or(SiteAxis::default(), |n| self.map.site_axis(i, &n.reading))
    }

    /// The reading the last [`DevicePort::sample`] took, with its source and receipt time.
    pub fn last(&self) -> Option<Newest> {
        self.used
    }

    /// The map the port reads and sends through.
    pub fn map(&self) -> &DeviceMap {
        &self.map
    }

    /// Teleop axis `axis`'s force `f_n` as the coming command will carry it (the TOML's
    /// `force_limit_n`; 0 when not finite): for a site that records what it sends before it
    /// sends it. A cut here counts for the coming command as one the clamp in
    /// [`DevicePort::command`] makes.
    pub fn limit_n(&mut self, axis: usize, f_n: f64) -> f64 {
        let limited = self.map.limit_n(axis, f_n);
        self.cut |= limited != f_n && f_n.is_finite();
        limited
    }

    /// Sends the tick's teleop forces (one per axis) in `mode`, mapped and clamped, to the
    /// source of the reading the tick sampled, naming its seq; a command whose force was cut
    /// (here or by [`DevicePort::limit_n`] before) is counted. Before any reading there is
    /// nowhere to send: nothing is sent (the device holds zero force on its own timeout).
    pub fn command(&mut self, mode: DeviceMode, f_n: &[f64], now_ns: u64) {
        let cut = std::mem::take(&mut self.cut);
        let Some(used) = self.used else {
            return;
        };
        let (forces, clamped) = self.map.device_forces(f_n);
        self.force_limited += u64::from(clamped || cut);
        self.link.send(&used, mode, &forces, now_ns);
    }

    /// The link's counts and this port's.
    pub fn counts(&self) -> DeviceLinkCounts {
        DeviceLinkCounts {
            commands_force_limited: self.force_limited,
            outside_workspace: self.outside_workspace,
            ..self.link.counts()
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
    use super::*;
    use std::net::UdpSocket;
    use std::time::Duration;
    use teleop_protocol::device_link::{DeviceCommand, DeviceReading};

    fn reading(seq: u32, x: f64, enable: bool, fault: bool) -> [u8; 176] {
        DeviceReading {
            seq,
            axes: 2,
            enable,
            fault,
            position_m: [0.0, x, 0.0, 0.0, 0.0, 0.0],
            ..Default::default()
        }
        .encode()
    }

    #[test]
    fn a_condition_survives_its_recorded_status() {
        use DeviceCondition as C;
        let all = [
            C::Ready,
            C::NoReading,
            C::Stale,
            C::Fault,
            C::OutsideWorkspace(0),
            C::OutsideWorkspace(5),
            C::NotEnabled,
        ];
        for c in all {
            let (status, axis) = c.to_status();
            assert_eq!(C::from_status(status, axis), c);
        }
    }

    fn next(port: &mut DevicePort, device: &UdpSocket, bytes: &[u8], seq: u32) -> DeviceCondition {
        device.send_to(bytes, port.local_addr().unwrap()).unwrap();
        for _ in 0..500 {
            if port.link.poll().is_some_and(|n| n.reading.seq == seq) {
                return port.sample(crate::clock::now_ns());
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        panic!("reading {seq} did not arrive");
    }

    /// One teleop axis on the device's axis 1, reversed, limited to 2 N, inside ±10 mm.
    #[test]
    fn judges_each_reading_and_maps_both_ways() {
        crate::clock::init();
        let toml = "device_axes = 2\n[[axis]]\nindex = 1\nsign = -1\nforce_limit_n = 2.0\n\
                    workspace_m = [-0.01, 0.01]";
        let map = DeviceMap::from_toml_str(toml, 1).unwrap();
        let mut port = DevicePort::start("127.0.0.1:0".parse().unwrap(), map, 50_000_000).unwrap();
        assert_eq!(
            port.sample(crate::clock::now_ns()),
            DeviceCondition::NoReading
        );
        let device = UdpSocket::bind("127.0.0.1:0").unwrap();
        device
            .set_read_timeout(Some(Duration::from_secs(2)))
            .unwrap();
        let c = next(&mut port, &device, &reading(1, 0.004, true, false), 1);
        assert_eq!(c, DeviceCondition::Ready);
        assert_eq!(port.axis(0).x_m, -0.004);
        port.command(DeviceMode::Apply, &[5.0], 1);
        let mut buf = [0u8; 128];
        let (len, _) = device.recv_from(&mut buf).unwrap();
        let cmd = DeviceCommand::decode(&buf[..len]).unwrap();
        assert_eq!((cmd.axes, cmd.force_n[..2].to_vec()), (2, vec![0.0, -2.0]));
        assert_eq!(cmd.reading_seq, 1);
        let c = next(&mut port, &device, &reading(2, 0.0, false, false), 2);
        assert_eq!(c, DeviceCondition::NotEnabled);
        let c = next(&mut port, &device, &reading(3, 0.02, true, false), 3);
        assert_eq!(c, DeviceCondition::OutsideWorkspace(0));
        let c = next(&mut port, &device, &reading(4, 0.02, true, true), 4);
        assert_eq!(
            c,
            DeviceCondition::Fault,
            "a fault is judged before the workspace"
        );
        // Limited before the command (a site that records what it sends): counted all the same.
        assert_eq!(port.limit_n(0, -7.0), -2.0);
        port.command(DeviceMode::Apply, &[-2.0], 2);
        port.command(DeviceMode::Apply, &[-2.0], 3);
        let later = crate::clock::now_ns() + 60_000_000;
        assert_eq!(port.sample(later), DeviceCondition::Stale);
        let counts = port.counts();
        assert_eq!(
            (counts.commands_force_limited, counts.outside_workspace),
            (2, 1)
        );
        assert!(DeviceCondition::Stale
            .why()
            .unwrap()
            .contains("--device-timeout-ms"));
        assert_eq!(DeviceCondition::Ready.why(), None);
    }
}
