//! Kernel receive timestamps for UDP (`SO_TIMESTAMPNS`): the instant a datagram reached the
//! socket's queue, not the instant the reading thread got round to it.
//!
//! A reader thread that is held up (its CPU stalled, see [`super::releaser`]) would otherwise
//! stamp a burst of datagrams late by the length of the stall, and their releases with them.
//! The kernel stamps with the real-time clock; it is moved onto the monotonic clock by the
//! datagram's age (`now_realtime − stamp`), read right after the datagram. An age that is
//! negative or over [`MAX_AGE`] (the real-time clock was stepped) falls back to "now".
//!
//! Used by linkem (its release instants) and by the device link (a reading's age, the loop
//! draining the socket at its tick, [`crate::device_udp`]): nothing here allocates — the
//! control-message space is an aligned array on the stack — so the loop may call it.

use std::io::{self, IoSliceMut};
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use nix::sys::socket::{
    recvmsg, setsockopt, sockopt, ControlMessageOwned, MsgFlags, SockaddrStorage,
};
use nix::sys::time::TimeSpec;

/// Oldest believable age of a kernel timestamp.
pub const MAX_AGE: Duration = Duration::from_secs(1);

/// Asks the kernel to stamp every datagram received on `socket`.
pub fn enable(socket: &UdpSocket) -> io::Result<()> {
    setsockopt(socket, sockopt::ReceiveTimestampns, &true).map_err(io::Error::from)
}

/// Room for one `SCM_TIMESTAMPNS` control message (CMSG_SPACE of a 16-byte timespec is 32),
/// aligned as a `cmsghdr` must be.
#[repr(C, align(8))]
struct ControlSpace([u8; 64]);

/// Receives one datagram with its arrival instant (kernel stamp if present, else now) and
/// its source address. On a non-blocking socket with nothing queued: `WouldBlock`.
pub fn recv_from(socket: &UdpSocket, buf: &mut [u8]) -> io::Result<(usize, SocketAddr, Instant)> {
    let mut iov = [IoSliceMut::new(buf)];
    let mut space = ControlSpace([0; 64]);
    let msg = recvmsg::<SockaddrStorage>(
        socket.as_raw_fd(),
        &mut iov,
        Some(&mut space.0[..]),
        MsgFlags::empty(),
    )
    .map_err(io::Error::from)?;
    let (now_mono, now_real) = (Instant::now(), SystemTime::now());
    let mut arrival = now_mono;
    if let Ok(cmsgs) = msg.cmsgs() {
        for cmsg in cmsgs {
            if let ControlMessageOwned::ScmTimestampns(ts) = cmsg {
                arrival = to_instant(&ts, now_mono, now_real);
            }
        }
    }
    let from = msg
        .address
        .as_ref()
        .and_then(to_socket_addr)
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidData, "datagram without source"))?;
    Ok((msg.bytes, from, arrival))
}

fn to_instant(ts: &TimeSpec, now_mono: Instant, now_real: SystemTime) -> Instant {
    let (Ok(secs), Ok(nanos)) = (u64::try_from(ts.tv_sec()), u32::try_from(ts.tv_nsec())) else {
        return now_mono;
    };
    let stamp = UNIX_EPOCH + Duration::new(secs, nanos);
    match now_real.duration_since(stamp) {
        Ok(age) if age <= MAX_AGE => now_mono.checked_sub(age).unwrap_or(now_mono),
        _ => now_mono,
    }
}

fn to_socket_addr(addr: &SockaddrStorage) -> Option<SocketAddr> {
    if let Some(v4) = addr.as_sockaddr_in() {
        return Some(SocketAddr::from((v4.ip(), v4.port())));
    }
    let v6 = addr.as_sockaddr_in6()?;
    Some(SocketAddr::from((v6.ip(), v6.port())))
}
