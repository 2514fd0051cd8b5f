//! The UDP proxy: one listen socket facing the clients; per client address an upstream socket
//! connected to the target; per direction one release queue and its releaser pair (see
//! [`super::releaser`]). Arrival instants are the kernel's receive stamps ([`super::rxstamp`]).
//!
//! ```text
//!  client ──► listen socket ──ingress a_to_b──► queue ──releaser──► upstream[client] ──► target
//!  client ◄── listen socket ◄──releaser── queue ◄──ingress b_to_a── upstream[client] ◄── target
//! ```
//!
//! A datagram arriving while the link is down is dropped, and so is one that falls due while
//! it is down (nothing crosses a link that is down). Client sessions are never expired.

use std::collections::HashMap;
use std::io;
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr, UdpSocket};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use super::error::{LinkemError, Result};
use super::impairment::Verdict;
use super::link::{Dir, Direction, Shared};
use super::queue::{ReleaseQueue, IDLE_POLL};
use super::releaser::{self, Releasers};
use super::rxstamp;
use super::stats::{DirectionStats, DropReason};

/// Largest datagram handled (the UDP maximum).
const MAX_DATAGRAM: usize = 65_536;

/// A datagram on its way out.
#[derive(Debug)]
struct Outgoing {
    data: Vec<u8>,
    via: Arc<UdpSocket>,
    /// `None`: `via` is connected (upstream); `Some`: reply to this client.
    to: Option<SocketAddr>,
}

/// One direction's queue with the order-preserving floor of its release instants.
#[derive(Debug)]
struct Lane {
    queue: Arc<ReleaseQueue<Outgoing>>,
    floor: Mutex<Option<Instant>>,
}

impl Lane {
    fn new(limit_bytes: usize) -> Arc<Self> {
        Arc::new(Self {
            queue: Arc::new(ReleaseQueue::new(limit_bytes)),
            floor: Mutex::new(None),
        })
    }
}

/// Binds `listen`, starts the threads, and returns the bound address.
pub(crate) fn start(
    shared: &Arc<Shared>,
    listen: SocketAddr,
    target: SocketAddr,
) -> Result<SocketAddr> {
    let socket =
        UdpSocket::bind(listen).map_err(|e| LinkemError::io(format!("bind udp/{listen}"), e))?;
    socket
        .set_read_timeout(Some(IDLE_POLL))
        .map_err(|e| LinkemError::io("set read timeout", e))?;
    rxstamp::enable(&socket).map_err(|e| LinkemError::io("enable receive timestamps", e))?;
    let bound = socket
        .local_addr()
        .map_err(|e| LinkemError::io("local address", e))?;
    let socket = Arc::new(socket);
    let lanes = [Lane::new(shared.queue_bytes), Lane::new(shared.queue_bytes)];
    for (dir, lane) in [Dir::AToB, Dir::BToA].into_iter().zip(&lanes) {
        let (s, t) = (Arc::clone(shared), Arc::clone(shared));
        releaser::spawn(
            shared,
            Releasers {
                name: format!("udp {} release", dir.name()),
                dir,
                queue: Arc::clone(&lane.queue),
                stop: Arc::new(move || s.stopped()),
                send: Arc::new(move |due, out| Ok(release(&t, dir, due, &out))),
            },
        )?;
    }
    let s = Arc::clone(shared);
    let [a_to_b, b_to_a] = lanes;
    shared.spawn("udp a_to_b ingress".into(), move || {
        listen_ingress(&s, &socket, target, &a_to_b, &b_to_a)
    })?;
    Ok(bound)
}

/// Reads datagrams from clients, opening a session per new client address.
fn listen_ingress(
    shared: &Arc<Shared>,
    socket: &Arc<UdpSocket>,
    target: SocketAddr,
    a_to_b: &Arc<Lane>,
    b_to_a: &Arc<Lane>,
) -> Result<()> {
    shared.promote();
    let mut sessions: HashMap<SocketAddr, Arc<UdpSocket>> = HashMap::new();
    let mut buf = vec![0u8; MAX_DATAGRAM];
    while !shared.stopped() {
        let (n, client, arrival) = match rxstamp::recv_from(socket, &mut buf) {
            Ok(got) => got,
            Err(e) if is_transient(&e) => continue,
            Err(e) => return Err(LinkemError::io("udp recv from clients", e)),
        };
        let upstream = match sessions.get(&client) {
            Some(up) => Arc::clone(up),
            None => match open_session(shared, socket, client, target, b_to_a) {
                Ok(up) => {
                    sessions.insert(client, Arc::clone(&up));
                    up
                }
                // No session, no forwarding: this datagram is lost; the next one from the
                // client tries again.
                Err(e) => {
                    eprintln!("linkem: udp session for {client}: {e}");
                    shared.a_to_b.stats.arrived(n);
                    shared.a_to_b.stats.dropped(DropReason::Error);
                    continue;
                }
            },
        };
        let packet = Packet {
            data: &buf[..n],
            arrival,
        };
        admit(shared, &shared.a_to_b, a_to_b, packet, upstream, None)?;
    }
    Ok(())
}

/// Opens the upstream socket of a new client and starts its reply reader.
fn open_session(
    shared: &Arc<Shared>,
    listen: &Arc<UdpSocket>,
    client: SocketAddr,
    target: SocketAddr,
    b_to_a: &Arc<Lane>,
) -> Result<Arc<UdpSocket>> {
    let upstream = UdpSocket::bind(SocketAddr::new(local_ip_for(target.ip()), 0))
        .map_err(|e| LinkemError::io("bind upstream udp socket", e))?;
    upstream
        .connect(target)
        .map_err(|e| LinkemError::io(format!("connect udp/{target}"), e))?;
    upstream
        .set_read_timeout(Some(IDLE_POLL))
        .map_err(|e| LinkemError::io("set read timeout", e))?;
    rxstamp::enable(&upstream).map_err(|e| LinkemError::io("enable receive timestamps", e))?;
    let upstream = Arc::new(upstream);
    shared
        .sessions
        .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let (s, up, back, lane) = (
        Arc::clone(shared),
        Arc::clone(&upstream),
        Arc::clone(listen),
        Arc::clone(b_to_a),
    );
    shared.spawn(format!("udp b_to_a ingress {client}"), move || {
        upstream_ingress(&s, &up, &back, client, &lane)
    })?;
    Ok(upstream)
}

/// Source address for the upstream socket: loopback for a loopback target, else any.
fn local_ip_for(target: IpAddr) -> IpAddr {
    match (target.is_loopback(), target) {
        (true, IpAddr::V4(_)) => IpAddr::V4(Ipv4Addr::LOCALHOST),
        (true, IpAddr::V6(_)) => IpAddr::V6(Ipv6Addr::LOCALHOST),
        (false, IpAddr::V4(_)) => IpAddr::V4(Ipv4Addr::UNSPECIFIED),
        (false, IpAddr::V6(_)) => IpAddr::V6(Ipv6Addr::UNSPECIFIED),
    }
}

/// Reads the target's replies to one client.
fn upstream_ingress(
    shared: &Arc<Shared>,
    upstream: &UdpSocket,
    listen: &Arc<UdpSocket>,
    client: SocketAddr,
    b_to_a: &Lane,
) -> Result<()> {
    shared.promote();
    let mut buf = vec![0u8; MAX_DATAGRAM];
    while !shared.stopped() {
        let (n, arrival) = match rxstamp::recv_from(upstream, &mut buf) {
            Ok((n, _, arrival)) => (n, arrival),
            Err(e) if is_transient(&e) => continue,
            Err(e) => return Err(LinkemError::io(format!("udp recv for {client}"), e)),
        };
        let packet = Packet {
            data: &buf[..n],
            arrival,
        };
        admit(
            shared,
            &shared.b_to_a,
            b_to_a,
            packet,
            Arc::clone(listen),
            Some(client),
        )?;
    }
    Ok(())
}

/// Errors after which reading just goes on: timeouts (the stop check), interruptions, and
/// the ICMP "port unreachable" a connected socket reports after the target was down.
fn is_transient(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock
            | io::ErrorKind::TimedOut
            | io::ErrorKind::Interrupted
            | io::ErrorKind::ConnectionRefused
    )
}

/// A received datagram and when it reached the socket.
struct Packet<'a> {
    data: &'a [u8],
    arrival: Instant,
}

/// Runs one arrived datagram through the direction's impairments into its queue.
fn admit(
    shared: &Shared,
    direction: &Direction,
    lane: &Lane,
    packet: Packet<'_>,
    via: Arc<UdpSocket>,
    to: Option<SocketAddr>,
) -> Result<()> {
    let Packet { data, arrival: now } = packet;
    let stats = &direction.stats;
    stats.arrived(data.len());
    if shared.outage.is_down(now) {
        stats.dropped(DropReason::Outage);
        return Ok(());
    }
    let verdict = {
        let mut floor = lane
            .floor
            .lock()
            .map_err(|_| LinkemError::Poisoned("udp release floor"))?;
        direction.impairment()?.judge(now, &mut floor)
    };
    let Verdict::Release { at, duplicate } = verdict else {
        stats.dropped(DropReason::Loss);
        return Ok(());
    };
    let out = Outgoing {
        data: data.to_vec(),
        via: Arc::clone(&via),
        to,
    };
    enqueue(lane, stats, at, out)?;
    if let Some(dup_at) = duplicate {
        stats.duplicated();
        let copy = Outgoing {
            data: data.to_vec(),
            via,
            to,
        };
        enqueue(lane, stats, dup_at, copy)?;
    }
    Ok(())
}

fn enqueue(lane: &Lane, stats: &DirectionStats, at: Instant, out: Outgoing) -> Result<()> {
    let size = out.data.len();
    if lane.queue.push(at, out, size)? {
        stats.queued();
    } else {
        stats.dropped(DropReason::Queue);
    }
    Ok(())
}

/// Sends one datagram that fell due (unless the link is down now).
fn release(shared: &Shared, dir: Dir, due: Instant, out: &Outgoing) -> bool {
    let stats = &shared.direction(dir).stats;
    stats.dequeued();
    let now = Instant::now();
    if shared.outage.is_down(now) {
        stats.dropped(DropReason::Outage);
        return true;
    }
    let sent = match out.to {
        Some(client) => out.via.send_to(&out.data, client),
        None => out.via.send(&out.data),
    };
    match sent {
        Ok(_) => stats.forwarded(out.data.len(), now.saturating_duration_since(due)),
        Err(_) => stats.dropped(DropReason::Error),
    }
    true
}
