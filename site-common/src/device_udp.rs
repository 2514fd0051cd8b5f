//! A site's end of the teleop device link over UDP (`--device udp:ADDR`; the messages and their
//! validation are `teleop_protocol::device_link`, the contract `docs/device-link.md`).
//!
//! A receive thread owns the socket's reading side: it blocks in `recv_from` (100 ms timeout,
//! to notice a stop), passes each datagram through a [`ReadingGate`] (size, magic, version,
//! axes, finiteness, rising sequence numbers, a quiet restart), stamps the valid ones with the
//! site clock and stores the newest in a [`LatestSlot`]; rejections are counted per reason and
//! logged at most once a second per reason. (The gate also keeps to one source address while
//! the device streams: `other_source` counts a second sender's datagrams.) The loop never
//! waits on any of this: each tick it loads the slot ([`UdpDeviceLink::newest`]) and sends one
//! command ([`UdpDeviceLink::send`]) to the source address of the reading it used — a
//! `send_to` of 80 bytes on a UDP socket, which returns at once unless the kernel's send
//! buffer is full (it drains at the link's rate, 80 kB/s at 1 kHz, against a buffer of
//! ~200 kB), and a full buffer drops the command rather than waiting: the next tick's
//! supersedes it.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use teleop_protocol::device_link::{
    DeviceCommand, DeviceMode, DeviceReading, ReadingGate, Reject, LINK_AXES,
};

use crate::clock;
use crate::error::{Result, SiteError};
use crate::ratelog::RateLimitedLog;
use crate::slot::LatestSlot;

/// Which device a site drives: its simulation, or a device process on the UDP link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeviceChoice {
    /// The built-in simulated device (`--device sim`, the default).
    Sim,
    /// A device process sending readings to this address (`--device udp:127.0.0.1:9100`).
    Udp(SocketAddr),
}

impl std::str::FromStr for DeviceChoice {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim() {
            "sim" => Ok(Self::Sim),
            other => match other.strip_prefix("udp:") {
                Some(addr) => addr.parse().map(Self::Udp).map_err(|e| {
                    format!("{addr:?}: not an IP:PORT to listen on ({e}), e.g. udp:127.0.0.1:9100")
                }),
                None => Err(format!(
                    "{other:?}: the device is `sim` or `udp:IP:PORT` (a device process on the \
                     teleop device link, docs/device-link.md)"
                )),
            },
        }
    }
}

impl std::fmt::Display for DeviceChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Sim => f.write_str("sim"),
            Self::Udp(addr) => write!(f, "udp:{addr}"),
        }
    }
}

/// The newest valid reading, where it came from and when (site clock).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Newest {
    /// The reading.
    pub reading: DeviceReading,
    /// Its source address: where commands go.
    pub from: SocketAddr,
    /// Receipt time, site clock ns.
    pub received_ns: u64,
}

/// What the receive thread counted.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct DeviceLinkCounts {
    /// Valid readings.
    pub readings: u64,
    /// Streams seen (1 after the first reading, +1 per accepted device restart).
    pub device_epochs: u64,
    /// Rejected datagrams by reason (reasons of `teleop_protocol::device_link::Reject`).
    pub rejected: std::collections::BTreeMap<&'static str, u64>,
    /// Commands sent.
    pub commands_sent: u64,
    /// Commands the socket did not take (send buffer full, or an error).
    pub commands_failed: u64,
    /// Commands in which the device TOML's `force_limit_n` cut a force (the site's adapter
    /// counts them).
    pub commands_force_limited: u64,
    /// Ticks whose reading was outside the device TOML's `workspace_m` (a device fault).
    pub outside_workspace: u64,
}

struct Shared {
    newest: LatestSlot<Newest>,
    readings: AtomicU64,
    epochs: AtomicU64,
    rejected: [AtomicU64; Reject::ALL.len()],
    stop: AtomicBool,
}

/// The site's end of the link. See the module documentation.
pub struct UdpDeviceLink {
    socket: UdpSocket,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    axes: u8,
    seq: u32,
    sent: u64,
    failed: u64,
}

impl std::fmt::Debug for UdpDeviceLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UdpDeviceLink")
            .field("local", &self.socket.local_addr().ok())
            .field("axes", &self.axes)
            .finish_non_exhaustive()
    }
}

impl UdpDeviceLink {
    /// Binds `bind` and starts the receive thread, for a device of `axes` axes; a restarted
    /// device is accepted once its old stream was silent `restart_quiet_ns`.
    pub fn start(bind: SocketAddr, axes: usize, restart_quiet_ns: u64) -> Result<Self> {
        let axes = u8::try_from(axes)
            .ok()
            .filter(|a| (1..=LINK_AXES as u8).contains(a))
            .ok_or_else(|| SiteError::config("--axes", "the device link carries 1 to 6 axes"))?;
        let bind_err =
            |e: std::io::Error| SiteError::config("--device", format!("udp:{bind}: {e}"));
        let socket = UdpSocket::bind(bind).map_err(bind_err)?;
        let rx = socket.try_clone().map_err(bind_err)?;
        rx.set_read_timeout(Some(Duration::from_millis(100)))
            .map_err(bind_err)?;
        let shared = Arc::new(Shared {
            newest: LatestSlot::new(),
            readings: AtomicU64::new(0),
            epochs: AtomicU64::new(0),
            rejected: std::array::from_fn(|_| AtomicU64::new(0)),
            stop: AtomicBool::new(false),
        });
        let gate = ReadingGate::new(axes, restart_quiet_ns);
        let for_thread = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("device-rx".into())
            .spawn(move || receive(&rx, gate, &for_thread))
            .map_err(|e| SiteError::config("--device", format!("starting its thread: {e}")))?;
        Ok(Self {
            socket,
            shared,
            thread: Some(thread),
            axes,
            seq: 0,
            sent: 0,
            failed: 0,
        })
    }

    /// The address the link listens on.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// The newest valid reading (never waits, never allocates).
    pub fn newest(&self) -> Option<Newest> {
        self.shared.newest.load().map(|(n, _)| n)
    }

    /// Sends one command computed from `used` (a reading [`UdpDeviceLink::newest`] gave) to
    /// its source; `false` when the socket did not take it (counted).
    pub fn send(&mut self, used: &Newest, mode: DeviceMode, force_n: &[f64], now_ns: u64) -> bool {
        self.seq = self.seq.wrapping_add(1).max(1);
        let mut f = [0.0; LINK_AXES];
        for (dst, src) in f
            .iter_mut()
            .zip(force_n.iter().take(usize::from(self.axes)))
        {
            *dst = *src;
        }
        let c = DeviceCommand {
            seq: self.seq,
            site_time_ns: now_ns,
            axes: self.axes,
            mode,
            force_n: f,
            reading_seq: u64::from(used.reading.seq),
        };
        let ok = matches!(self.socket.send_to(&c.encode(), used.from), Ok(80));
        if ok {
            self.sent += 1;
        } else {
            self.failed += 1;
        }
        ok
    }

    /// The counts so far.
    pub fn counts(&self) -> DeviceLinkCounts {
        let s = &self.shared;
        DeviceLinkCounts {
            readings: s.readings.load(Ordering::Relaxed),
            device_epochs: s.epochs.load(Ordering::Relaxed),
            rejected: Reject::ALL
                .iter()
                .map(|r| (r.reason(), s.rejected[r.index()].load(Ordering::Relaxed)))
                .filter(|(_, n)| *n > 0)
                .collect(),
            commands_sent: self.sent,
            commands_failed: self.failed,
            commands_force_limited: 0,
            outside_workspace: 0,
        }
    }
}

impl Drop for UdpDeviceLink {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join(); // a panicked receive thread has nothing left to report
        }
    }
}

/// The receive thread: validate, stamp, store the newest; count and log the rest.
fn receive(socket: &UdpSocket, mut gate: ReadingGate, shared: &Shared) {
    let log = RateLimitedLog::<{ Reject::ALL.len() }>::new(1_000_000_000);
    // One byte more than a reading, so a longer datagram shows as the wrong size.
    let mut buf = [0u8; teleop_protocol::device_link::READING_LEN + 1];
    while !shared.stop.load(Ordering::Relaxed) {
        let Ok((n, from)) = socket.recv_from(&mut buf) else {
            continue; // the read timeout: look at the stop flag
        };
        let now = clock::now_ns();
        match gate.admit(&buf[..n], from, now) {
            Ok(reading) => {
                shared.newest.store(Newest {
                    reading,
                    from,
                    received_ns: now,
                });
                shared.readings.store(gate.accepted(), Ordering::Relaxed);
                shared.epochs.store(gate.epochs(), Ordering::Relaxed);
            }
            Err(why) => {
                shared.rejected[why.index()].fetch_add(1, Ordering::Relaxed);
                log.warn(
                    why.index(),
                    format_args!("device link: rejected a datagram from {from}: {why}"),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn reading(seq: u32) -> [u8; 176] {
        DeviceReading {
            seq,
            axes: 1,
            enable: true,
            position_m: [0.25, 0.0, 0.0, 0.0, 0.0, 0.0],
            ..Default::default()
        }
        .encode()
    }

    fn wait_for(link: &UdpDeviceLink, readings: u64) {
        for _ in 0..500 {
            if link.counts().readings >= readings {
                return;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        panic!("{readings} readings did not arrive: {:?}", link.counts());
    }

    #[test]
    fn readings_in_commands_out_to_their_source_garbage_counted() {
        clock::init();
        let mut link = UdpDeviceLink::start("127.0.0.1:0".parse().unwrap(), 1, 20_000_000).unwrap();
        let site = link.local_addr().unwrap();
        assert!(link.newest().is_none(), "no device yet");
        let device = UdpSocket::bind("127.0.0.1:0").unwrap();
        device
            .set_read_timeout(Some(Duration::from_secs(2)))
            .unwrap();
        device.send_to(&reading(1), site).unwrap();
        wait_for(&link, 1);
        let n = link.newest().unwrap();
        assert_eq!((n.reading.seq, n.from), (1, device.local_addr().unwrap()));
        assert!(link.send(&n, DeviceMode::Apply, &[1.5], 7));
        let mut buf = [0u8; 128];
        let (len, from) = device.recv_from(&mut buf).unwrap();
        assert_eq!(from, site);
        let c = DeviceCommand::decode(&buf[..len]).unwrap();
        assert_eq!(
            (c.seq, c.axes, c.mode, c.force_n[0], c.reading_seq),
            (1, 1, DeviceMode::Apply, 1.5, 1)
        );
        // Garbage and a replay: counted, never the newest.
        device.send_to(b"hello", site).unwrap();
        device.send_to(&reading(1), site).unwrap();
        device.send_to(&reading(2), site).unwrap();
        wait_for(&link, 2);
        let counts = link.counts();
        assert_eq!(counts.rejected.get("wrong_size"), Some(&1));
        assert_eq!(counts.rejected.get("stale_seq"), Some(&1));
        assert_eq!((counts.commands_sent, counts.device_epochs), (1, 1));
        assert_eq!(link.newest().unwrap().reading.seq, 2);
    }

    #[test]
    fn a_second_sender_cannot_take_a_live_device_over() {
        clock::init();
        let link = UdpDeviceLink::start("127.0.0.1:0".parse().unwrap(), 1, 20_000_000).unwrap();
        let site = link.local_addr().unwrap();
        let (device, stranger) = (
            UdpSocket::bind("127.0.0.1:0").unwrap(),
            UdpSocket::bind("127.0.0.1:0").unwrap(),
        );
        device.send_to(&reading(1), site).unwrap();
        wait_for(&link, 1);
        stranger.send_to(&reading(1000), site).unwrap();
        device.send_to(&reading(2), site).unwrap();
        wait_for(&link, 2);
        let n = link.newest().unwrap();
        assert_eq!((n.reading.seq, n.from), (2, device.local_addr().unwrap()));
        assert_eq!(link.counts().rejected.get("other_source"), Some(&1));
        // After the device's silence (20 ms), another address may take over.
        std::thread::sleep(Duration::from_millis(40));
        stranger.send_to(&reading(1000), site).unwrap();
        wait_for(&link, 3);
        assert_eq!(link.newest().unwrap().from, stranger.local_addr().unwrap());
    }

    #[test]
    fn a_bad_bind_address_names_the_flag() {
        let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
        let e = UdpDeviceLink::start(taken.local_addr().unwrap(), 1, 0).unwrap_err();
        assert!(e.to_string().contains("--device"), "{e}");
        let e = UdpDeviceLink::start("127.0.0.1:0".parse().unwrap(), 7, 0).unwrap_err();
        assert!(e.to_string().contains("--axes"), "{e}");
    }
}
