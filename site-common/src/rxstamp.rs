//! Kernel receive timestamps (`SO_TIMESTAMPNS`): the instant a datagram reached the socket's
//! queue, not the instant the reading thread got round to it. On a TCP stream the kernel
//! stamps each read with the arrival of the newest segment it returns (`tcp_recv_timestamp`
//! in Linux's `net/ipv4/tcp.c`), which [`recv_stream`] reads for linkem's one-way TCP probe.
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
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::os::fd::{AsFd, AsRawFd};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use nix::sys::socket::{
    recvmsg, setsockopt, sockopt, ControlMessageOwned, MsgFlags, SockaddrStorage,
};
use nix::sys::time::TimeSpec;

/// Oldest believable age of a kernel timestamp.
pub const MAX_AGE: Duration = Duration::from_secs(1);

/// Asks the kernel to stamp every datagram (or stream read) received on `socket`.
pub fn enable<S: AsFd>(socket: &S) -> io::Result<()> {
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
    let arrival = arrival_of(&msg);
    let from = msg
        .address
        .as_ref()
        .and_then(to_socket_addr)
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidData, "datagram without source"))?;
    Ok((msg.bytes, from, arrival))
}

/// Reads from a TCP stream with the arrival instant of the newest segment the read returns
/// (kernel stamp if present, else now). `Ok((0, _))` is the peer's end of stream.
pub fn recv_stream(stream: &TcpStream, buf: &mut [u8]) -> io::Result<(usize, Instant)> {
    let mut iov = [IoSliceMut::new(buf)];
    let mut space = ControlSpace([0; 64]);
    let msg = recvmsg::<()>(
        stream.as_raw_fd(),
        &mut iov,
        Some(&mut space.0[..]),
        MsgFlags::empty(),
    )
    .map_err(io::Error::from)?;
    let arrival = arrival_of(&msg);
    Ok((msg.bytes, arrival))
}

/// The kernel's stamp among a received message's control messages on the monotonic clock,
/// or now when it has none.
fn arrival_of<S>(msg: &nix::sys::socket::RecvMsg<'_, '_, S>) -> Instant {
    let (now_mono, now_real) = (Instant::now(), SystemTime::now());
    let mut arrival = now_mono;
    if let Ok(cmsgs) = msg.cmsgs() {
        for cmsg in cmsgs {
            if let ControlMessageOwned::ScmTimestampns(ts) = cmsg {
                arrival = to_instant(&ts, now_mono, now_real);
            }
        }
    }
    arrival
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use std::io::Write;
    use std::net::TcpListener;

    /// How long a segment waits in the receive queue before the read.
    const WAIT: Duration = Duration::from_millis(30);

    /// The age at the read of a segment that waited [`WAIT`] in the queue, or `None` when the
    /// host held loopback's delivery itself (the stamp came > 5 ms after the write: then no
    /// stamp can be told from a read).
    fn waited_age() -> Option<Duration> {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let mut tx = TcpStream::connect(listener.local_addr().unwrap()).unwrap();
        let (rx, _) = listener.accept().unwrap();
        enable(&rx).unwrap();
        let written = Instant::now();
        tx.write_all(b"stamped").unwrap();
        std::thread::sleep(WAIT);
        let mut buf = [0u8; 16];
        let (n, arrival) = recv_stream(&rx, &mut buf).unwrap();
        let read = Instant::now();
        assert_eq!(&buf[..n], b"stamped");
        (arrival.saturating_duration_since(written) < Duration::from_millis(5))
            .then(|| read.saturating_duration_since(arrival))
    }

    #[test]
    fn a_stream_read_is_stamped_with_its_segment_arrival_not_the_read() {
        // A stamp taken at the read would be younger than 1 ms in every run.
        let age = (0..5)
            .find_map(|_| waited_age())
            .expect("the host held loopback's delivery in five runs of five");
        assert!(
            age >= WAIT - Duration::from_millis(2),
            "a segment that waited {WAIT:?} was stamped {age:?} before its read"
        );
    }
}
