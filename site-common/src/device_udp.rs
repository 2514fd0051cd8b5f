//! A site's end of the teleop device link over UDP (`--device udp:ADDR`; the messages and their
//! validation are `teleop_protocol::device_link`, the contract `docs/device-link.md`).
//!
//! The loop reads the socket itself, at its tick: [`UdpDeviceLink::poll`] drains what the
//! kernel queued since the last tick with non-blocking `recvmsg` calls (at most
//! [`MAX_DATAGRAMS_PER_TICK`]), passes each datagram through a [`ReadingGate`] (size, magic,
//! version, axes, finiteness, rising sequence numbers, one source while the device streams, a
//! quiet restart) and keeps the newest valid reading, stamped with the kernel's arrival time
//! ([`crate::rxstamp`]) so its age is true however late the tick came. Then it sends one command
//! ([`UdpDeviceLink::send`]) to the source address of the reading it used — a `send_to` of 80
//! bytes, which returns at once unless the kernel's send buffer is full (it drains at the
//! link's rate, 80 kB/s at 1 kHz, against ~200 kB), and a full buffer drops the command rather
//! than waiting: the next tick's supersedes it.
//!
//! Why no receive thread (it had one until the device-link benchmark): a blocked thread woken
//! by each datagram cost a reading 17–25 µs on this VM before the loop could see it, most of it
//! the wake-up of a halted vCPU, and 1–3 % of a core. Read at the tick, a reading waits in the
//! kernel's queue instead, where nothing runs. The price is that the loop does the gate's work
//! (a `recvmsg` and a decode per datagram, no allocation); the per-tick bound keeps a flood
//! from stretching a tick — what it leaves queued is read next tick, and a device drowned in a
//! flood looks stale, which is a device fault (safe mode), the right answer.
//!
//! Rejections are counted per reason in atomics; a helper thread (`device-log`, at normal
//! priority) prints at most one line a second naming the reasons, the counts and the last
//! sender, so the loop never writes to stderr.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_queue::ArrayQueue;

use teleop_protocol::device_link::{
    DeviceCommand, DeviceMode, DeviceReading, ReadingGate, Reject, LINK_AXES, READING_LEN,
};

use crate::clock;
use crate::error::{Result, SiteError};
use crate::rxstamp;

/// Most datagrams one [`UdpDeviceLink::poll`] reads. A device streams one per tick or two; the
/// kernel's default receive buffer (`rmem_default`, 212992 bytes here) holds 256 readings, so
/// one poll after a stall of the loop empties it, while a flood costs a tick at most this many
/// `recvmsg` calls (≈ 1 µs each here).
pub const MAX_DATAGRAMS_PER_TICK: usize = 256;

/// Which device a site drives: its simulation, or a device process on the UDP link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeviceChoice {
    /// The built-in simulated device (`--device sim`, the default).
    Sim,
    /// A device process sending readings to this address (`--device udp:127.0.0.1:9100`).
    Udp(SocketAddr),
    /// A ROS 2 robot under ros2_control, over rmw_zenoh (`--device ros2`, the slave only;
    /// `--device-config` names its topics and joints).
    Ros2,
}

impl std::str::FromStr for DeviceChoice {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim() {
            "sim" => Ok(Self::Sim),
            "ros2" => Ok(Self::Ros2),
            other => match other.strip_prefix("udp:") {
                Some(addr) => addr.parse().map(Self::Udp).map_err(|e| {
                    format!("{addr:?}: not an IP:PORT to listen on ({e}), e.g. udp:127.0.0.1:9100")
                }),
                None => Err(format!(
                    "{other:?}: the device is `sim`, `udp:IP:PORT` (a device process on the \
                     teleop device link, docs/device-link.md) or `ros2` (a ros2_control robot; \
                     the slave only)"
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
            Self::Ros2 => f.write_str("ros2"),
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

/// What the link counted.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct DeviceLinkCounts {
    /// Valid readings.
    pub readings: u64,
    /// Streams seen (1 after the first reading, +1 per accepted device restart).
    pub device_epochs: u64,
    /// Rejected datagrams by reason (reasons of `teleop_protocol::device_link::Reject`).
    pub rejected: std::collections::BTreeMap<&'static str, u64>,
    /// Reads of the socket that failed other than "nothing queued" (EINTR, an ICMP error).
    pub receive_errors: u64,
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

/// What the loop shares with the log thread: rejections by reason and the last one.
struct Shared {
    rejected: [AtomicU64; Reject::ALL.len()],
    /// The latest rejections with their senders (lock-free; the loop overwrites the oldest).
    last_rejected: ArrayQueue<(Reject, SocketAddr)>,
    stop: AtomicBool,
}

/// The site's end of the link. See the module documentation.
pub struct UdpDeviceLink {
    socket: UdpSocket,
    gate: ReadingGate,
    newest: Option<Newest>,
    shared: Arc<Shared>,
    log: Option<JoinHandle<()>>,
    axes: u8,
    seq: u32,
    sent: u64,
    failed: u64,
    receive_errors: u64,
    // One byte more than a reading, so a longer datagram shows as the wrong size.
    buf: [u8; READING_LEN + 1],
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
    /// Binds `bind` (non-blocking, kernel receive stamps on) and starts the log thread, for a
    /// device of `axes` axes; a restarted device is accepted once its old stream was silent
    /// `restart_quiet_ns`.
    pub fn start(bind: SocketAddr, axes: usize, restart_quiet_ns: u64) -> Result<Self> {
        let axes = u8::try_from(axes)
            .ok()
            .filter(|a| (1..=LINK_AXES as u8).contains(a))
            .ok_or_else(|| SiteError::config("--axes", "the device link carries 1 to 6 axes"))?;
        let bind_err =
            |e: std::io::Error| SiteError::config("--device", format!("udp:{bind}: {e}"));
        let socket = UdpSocket::bind(bind).map_err(bind_err)?;
        socket.set_nonblocking(true).map_err(bind_err)?;
        rxstamp::enable(&socket).map_err(bind_err)?;
        let shared = Arc::new(Shared {
            rejected: std::array::from_fn(|_| AtomicU64::new(0)),
            last_rejected: ArrayQueue::new(4),
            stop: AtomicBool::new(false),
        });
        let for_thread = Arc::clone(&shared);
        let log = std::thread::Builder::new()
            .name("device-log".into())
            .spawn(move || log_rejections(&for_thread))
            .map_err(|e| SiteError::config("--device", format!("starting its thread: {e}")))?;
        Ok(Self {
            socket,
            gate: ReadingGate::new(axes, restart_quiet_ns),
            newest: None,
            shared,
            log: Some(log),
            axes,
            seq: 0,
            sent: 0,
            failed: 0,
            receive_errors: 0,
            buf: [0; READING_LEN + 1],
        })
    }

    /// The address the link listens on.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// Reads what the kernel queued (see the module documentation) and returns the newest
    /// valid reading so far. Never waits, never allocates.
    pub fn poll(&mut self) -> Option<Newest> {
        for _ in 0..MAX_DATAGRAMS_PER_TICK {
            let (n, from, arrival) = match rxstamp::recv_from(&self.socket, &mut self.buf) {
                Ok(got) => got,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(_) => {
                    // e.g. EINTR, or an ICMP error reported on the socket: nothing to read now
                    self.receive_errors += 1;
                    break;
                }
            };
            let received_ns = clock::instant_ns(arrival);
            let Some(bytes) = self.buf.get(..n) else {
                continue;
            };
            match self.gate.admit(bytes, from, received_ns) {
                Ok(reading) => {
                    self.newest = Some(Newest {
                        reading,
                        from,
                        received_ns,
                    });
                }
                Err(why) => {
                    self.shared.rejected[why.index()].fetch_add(1, Ordering::Relaxed);
                    let _ = self.shared.last_rejected.force_push((why, from)); // the oldest goes
                }
            }
        }
        self.newest
    }

    /// The newest valid reading the last [`UdpDeviceLink::poll`] had (reads nothing).
    pub fn newest(&self) -> Option<Newest> {
        self.newest
    }

    /// Sends one command computed from `used` (a reading [`UdpDeviceLink::poll`] gave) to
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
            readings: self.gate.accepted(),
            device_epochs: self.gate.epochs(),
            rejected: Reject::ALL
                .iter()
                .map(|r| (r.reason(), s.rejected[r.index()].load(Ordering::Relaxed)))
                .filter(|(_, n)| *n > 0)
                .collect(),
            receive_errors: self.receive_errors,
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
        if let Some(t) = self.log.take() {
            let _ = t.join(); // a panicked log thread has nothing left to report
        }
    }
}

/// The log thread: once a second, one line for the datagrams rejected since the last, by
/// reason, with the last one's sender and cause; a last line at the stop.
fn log_rejections(shared: &Shared) {
    let mut logged = [0u64; Reject::ALL.len()];
    let mut ticks = 0u32;
    loop {
        let stopping = shared.stop.load(Ordering::Relaxed);
        if stopping || ticks.is_multiple_of(10) {
            log_new_rejections(shared, &mut logged);
        }
        if stopping {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
        ticks = ticks.wrapping_add(1);
    }
}

fn log_new_rejections(shared: &Shared, logged: &mut [u64; Reject::ALL.len()]) {
    let mut parts = Vec::new();
    for r in Reject::ALL {
        let now = shared.rejected[r.index()].load(Ordering::Relaxed);
        if now > logged[r.index()] {
            parts.push(format!("{} {}", now - logged[r.index()], r.reason()));
            logged[r.index()] = now;
        }
    }
    if parts.is_empty() {
        return;
    }
    let mut last = None;
    while let Some(r) = shared.last_rejected.pop() {
        last = Some(r);
    }
    let last = last
        .map(|(why, from)| format!("; the last from {from}: {why}"))
        .unwrap_or_default();
    eprintln!(
        "warning: device link: rejected datagrams ({}){last}",
        parts.join(", ")
    );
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

    fn wait_for(link: &mut UdpDeviceLink, readings: u64) {
        for _ in 0..500 {
            link.poll();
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
        assert!(link.poll().is_none(), "no device yet");
        let device = UdpSocket::bind("127.0.0.1:0").unwrap();
        device
            .set_read_timeout(Some(Duration::from_secs(2)))
            .unwrap();
        device.send_to(&reading(1), site).unwrap();
        wait_for(&mut link, 1);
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
        wait_for(&mut link, 2);
        let counts = link.counts();
        assert_eq!(counts.rejected.get("wrong_size"), Some(&1));
        assert_eq!(counts.rejected.get("stale_seq"), Some(&1));
        assert_eq!((counts.commands_sent, counts.device_epochs), (1, 1));
        assert_eq!(link.newest().unwrap().reading.seq, 2);
    }

    #[test]
    fn a_second_sender_cannot_take_a_live_device_over() {
        clock::init();
        let mut link = UdpDeviceLink::start("127.0.0.1:0".parse().unwrap(), 1, 20_000_000).unwrap();
        let site = link.local_addr().unwrap();
        let (device, stranger) = (
            UdpSocket::bind("127.0.0.1:0").unwrap(),
            UdpSocket::bind("127.0.0.1:0").unwrap(),
        );
        device.send_to(&reading(1), site).unwrap();
        wait_for(&mut link, 1);
        stranger.send_to(&reading(1000), site).unwrap();
        device.send_to(&reading(2), site).unwrap();
        wait_for(&mut link, 2);
        let n = link.newest().unwrap();
        assert_eq!((n.reading.seq, n.from), (2, device.local_addr().unwrap()));
        assert_eq!(link.counts().rejected.get("other_source"), Some(&1));
        // After the device's silence (20 ms), another address may take over.
        std::thread::sleep(Duration::from_millis(40));
        stranger.send_to(&reading(1000), site).unwrap();
        wait_for(&mut link, 3);
        assert_eq!(link.newest().unwrap().from, stranger.local_addr().unwrap());
    }

    #[test]
    fn a_reading_is_as_old_as_its_arrival_not_its_read() {
        clock::init();
        // A loaded host may hold loopback's delivery itself (the receive softirq deferred to
        // ksoftirqd: measured once under the CI, stamped 30.1 ms after the send): then the
        // datagram did arrive late, and that run cannot tell the stamp from the read. Such a
        // run is repeated, up to five; the bound is the same in every run.
        const HELD_NS: u64 = 5_000_000;
        let mut runs = Vec::new();
        for _ in 0..5 {
            let mut link =
                UdpDeviceLink::start("127.0.0.1:0".parse().unwrap(), 1, 20_000_000).unwrap();
            let device = UdpSocket::bind("127.0.0.1:0").unwrap();
            let sent_ns = clock::now_ns();
            device
                .send_to(&reading(1), link.local_addr().unwrap())
                .unwrap();
            // The loop away for 30 ms: the reading waits in the kernel's queue.
            std::thread::sleep(Duration::from_millis(30));
            let read_ns = clock::now_ns();
            let n = link.poll().expect("the queued reading");
            let (stamped_ms, read_ms) = (
                (n.received_ns as f64 - sent_ns as f64) * 1e-6,
                (read_ns - sent_ns) as f64 * 1e-6,
            );
            assert!(
                n.received_ns >= sent_ns,
                "stamped {stamped_ms} ms before the send"
            );
            if n.received_ns - sent_ns > HELD_NS {
                runs.push((stamped_ms, read_ms));
                continue;
            }
            assert!(
                n.received_ns + 25_000_000 < read_ns,
                "stamped {stamped_ms} ms after the send, read {read_ms} ms after it"
            );
            return;
        }
        panic!("the host held every delivery (stamped, read ms after the send): {runs:?}");
    }

    #[test]
    fn one_poll_reads_at_most_its_bound_and_the_next_the_rest() {
        clock::init();
        let mut link = UdpDeviceLink::start("127.0.0.1:0".parse().unwrap(), 1, 20_000_000).unwrap();
        let site = link.local_addr().unwrap();
        // The default buffer keeps 256 such datagrams here (rmem_default 212992): room for more
        // (RcvBufForce needs CAP_NET_ADMIN; without it the buffer may drop, checked below).
        use nix::sys::socket::{setsockopt, sockopt};
        if setsockopt(&link.socket, sockopt::RcvBufForce, &(1 << 20)).is_err() {
            // Without CAP_NET_ADMIN the forced size is refused; the plain one is capped by
            // rmem_max, and the default buffer still holds a device's few datagrams a tick.
            let _ = setsockopt(&link.socket, sockopt::RcvBuf, &(1 << 20));
        }
        let device = UdpSocket::bind("127.0.0.1:0").unwrap();
        let extra = 20;
        let total = MAX_DATAGRAMS_PER_TICK as u32 + extra;
        for seq in 1..=total {
            device.send_to(&reading(seq), site).unwrap();
        }
        // Loopback delivers at once, but give a loaded host a moment.
        std::thread::sleep(Duration::from_millis(50));
        let first = link.poll().unwrap().reading.seq;
        let queued = u64::from(total);
        let read = link.counts().readings;
        if read < MAX_DATAGRAMS_PER_TICK as u64 {
            // The kernel's receive buffer dropped some (it holds ~200 of these): nothing left.
            assert_eq!(u64::from(first), read, "then the poll read all it kept");
            return;
        }
        assert_eq!(read, MAX_DATAGRAMS_PER_TICK as u64, "one poll is bounded");
        assert_eq!(first, MAX_DATAGRAMS_PER_TICK as u32);
        let second = link.poll().unwrap().reading.seq;
        assert!(second > first && u64::from(second) <= queued);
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
