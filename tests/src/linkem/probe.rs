//! Measurement tools for the tests and the bench: loopback echo servers and a paced UDP probe
//! that timestamps each datagram's round trip with the probe's own monotonic clock.
//!
//! Added delay is measured outside the emulator: the echo server records when each datagram
//! reached it (kernel receive timestamp, see [`super::rxstamp`]), so the one-way time probe → (linkem →) echo is known on one clock; added delay
//! = one-way time through linkem − median one-way time straight to the echo server, so the
//! emulator's own forwarding cost counts as error. Round trips are recorded too.
//!
//! The probe's and the echo's threads take the same real-time priority as the emulator's
//! (`rt_priority`, see [`super::realtime`]): on a loaded machine an ordinary measuring thread
//! would add its own milliseconds of wake-up latency to what it measures.

use std::io::{self, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use super::clock::sleep_until;
use super::error::{LinkemError, Result};
use super::realtime::promote_current_thread;
use super::rxstamp;

const POLL: Duration = Duration::from_millis(5);
/// Most arrivals an echo server remembers.
const MAX_ARRIVALS: usize = 1 << 20;

/// (sequence number, arrival instant) pairs.
pub type Arrivals = Vec<(u64, Instant)>;

fn promote(rt_priority: u8) {
    // At normal priority the measurement is only noisier; the caller checks the numbers.
    let _ = promote_current_thread(rt_priority);
}

fn sequence_number(datagram: &[u8]) -> Option<u64> {
    let head: [u8; 8] = datagram.get(..8)?.try_into().ok()?;
    Some(u64::from_le_bytes(head))
}

/// A UDP echo server on `127.0.0.1` that records when each probe datagram arrived; stopped
/// when dropped.
#[derive(Debug)]
pub struct UdpEcho {
    addr: SocketAddr,
    arrivals: Arc<Mutex<Arrivals>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl UdpEcho {
    /// Starts the server on a free loopback port, its thread at SCHED_FIFO `rt_priority`
    /// (0: normal).
    pub fn start(rt_priority: u8) -> Result<Self> {
        let socket = UdpSocket::bind("127.0.0.1:0").map_err(|e| LinkemError::io("bind echo", e))?;
        socket
            .set_read_timeout(Some(POLL))
            .map_err(|e| LinkemError::io("echo timeout", e))?;
        rxstamp::enable(&socket).map_err(|e| LinkemError::io("echo timestamps", e))?;
        let addr = socket
            .local_addr()
            .map_err(|e| LinkemError::io("echo address", e))?;
        let stop = Arc::new(AtomicBool::new(false));
        let arrivals = Arc::new(Mutex::new(Vec::new()));
        let (flag, log) = (Arc::clone(&stop), Arc::clone(&arrivals));
        let thread = thread::Builder::new()
            .name("udp echo".into())
            .spawn(move || {
                promote(rt_priority);
                echo_datagrams(&socket, &flag, &log);
            })
            .map_err(|e| LinkemError::io("spawn echo", e))?;
        Ok(Self {
            addr,
            arrivals,
            stop,
            thread: Some(thread),
        })
    }

    /// Its address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Takes the arrivals recorded so far.
    pub fn take_arrivals(&self) -> Arrivals {
        self.arrivals
            .lock()
            .map(|mut a| std::mem::take(&mut *a))
            .unwrap_or_default()
    }
}

fn echo_datagrams(socket: &UdpSocket, stop: &AtomicBool, log: &Mutex<Arrivals>) {
    let mut buf = vec![0u8; 65_536];
    while !stop.load(Ordering::Relaxed) {
        let Ok((n, from, at)) = rxstamp::recv_from(socket, &mut buf) else {
            continue;
        };
        // Logged before the reply goes out, so that a prober that has its reply finds the
        // arrival in the log.
        if let (Some(seq), Ok(mut log)) = (sequence_number(&buf[..n]), log.lock()) {
            if log.len() < MAX_ARRIVALS {
                log.push((seq, at));
            }
        }
        // An echo that cannot be sent is a lost reply, which the probe sees.
        let _ = socket.send_to(&buf[..n], from);
    }
}

impl Drop for UdpEcho {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join(); // a panicked echo thread has reported itself
        }
    }
}

/// A TCP echo server on `127.0.0.1` (one thread per connection), stopped when dropped.
///
/// Started with [`TcpEcho::start_framed`] it also logs when each fixed-size frame (its first 8
/// bytes the little-endian sequence number) reached it, by the kernel's receive stamp of the
/// read that completed the frame: the one-way time into the echo over TCP, as [`UdpEcho`]
/// logs it over UDP.
#[derive(Debug)]
pub struct TcpEcho {
    addr: SocketAddr,
    arrivals: Arc<Mutex<Arrivals>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// How an echo connection logs: frame size (0: not at all) and its threads' priority.
#[derive(Debug, Clone, Copy)]
struct EchoLog {
    frame_bytes: usize,
    rt_priority: u8,
}

impl TcpEcho {
    /// Starts the server on a free loopback port.
    pub fn start() -> Result<Self> {
        Self::spawn(EchoLog {
            frame_bytes: 0,
            rt_priority: 0,
        })
    }

    /// Starts a server that logs each `frame_bytes`-byte frame's arrival (`frame_bytes` ≥ 8),
    /// its connection threads at SCHED_FIFO `rt_priority` (0: normal).
    pub fn start_framed(frame_bytes: usize, rt_priority: u8) -> Result<Self> {
        Self::spawn(EchoLog {
            frame_bytes: frame_bytes.max(8),
            rt_priority,
        })
    }

    fn spawn(log: EchoLog) -> Result<Self> {
        let listener =
            TcpListener::bind("127.0.0.1:0").map_err(|e| LinkemError::io("bind echo", e))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| LinkemError::io("echo non-blocking", e))?;
        let addr = listener
            .local_addr()
            .map_err(|e| LinkemError::io("echo address", e))?;
        let stop = Arc::new(AtomicBool::new(false));
        let arrivals = Arc::new(Mutex::new(Vec::new()));
        let (flag, logged) = (Arc::clone(&stop), Arc::clone(&arrivals));
        let thread = thread::Builder::new()
            .name("tcp echo".into())
            .spawn(move || {
                while !flag.load(Ordering::Relaxed) {
                    match listener.accept() {
                        Ok((stream, _)) => {
                            let (f, l) = (Arc::clone(&flag), Arc::clone(&logged));
                            thread::spawn(move || {
                                promote(log.rt_priority);
                                echo_stream(stream, &f, log, &l);
                            });
                        }
                        Err(_) => thread::sleep(Duration::from_millis(1)),
                    }
                }
            })
            .map_err(|e| LinkemError::io("spawn echo", e))?;
        Ok(Self {
            addr,
            arrivals,
            stop,
            thread: Some(thread),
        })
    }

    /// Its address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Takes the frame arrivals logged so far (none unless started framed).
    pub fn take_arrivals(&self) -> Arrivals {
        self.arrivals
            .lock()
            .map(|mut a| std::mem::take(&mut *a))
            .unwrap_or_default()
    }
}

fn echo_stream(mut stream: TcpStream, stop: &AtomicBool, log: EchoLog, logged: &Mutex<Arrivals>) {
    if stream.set_nonblocking(false).is_err() || stream.set_read_timeout(Some(POLL)).is_err() {
        return;
    }
    let _ = stream.set_nodelay(true); // Nagle only adds latency to the probe
    if log.frame_bytes > 0 && rxstamp::enable(&stream).is_err() {
        return;
    }
    let mut buf = vec![0u8; 65_536];
    let mut frames = Framer::new(log.frame_bytes);
    while !stop.load(Ordering::Relaxed) {
        match rxstamp::recv_stream(&stream, &mut buf) {
            Ok((0, _)) => return,
            Ok((n, at)) => {
                // Logged before the echo goes out, as the UDP echo does.
                if log.frame_bytes > 0 {
                    if let Ok(mut l) = logged.lock() {
                        frames.push(&buf[..n], at, &mut l);
                    }
                }
                if stream.write_all(&buf[..n]).is_err() {
                    return;
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) => {}
            Err(_) => return,
        }
    }
}

/// Cuts a byte stream into fixed-size frames and logs each frame's sequence number with the
/// arrival of the read that completed it.
#[derive(Debug)]
pub struct Framer {
    frame_bytes: usize,
    head: Vec<u8>,
    filled: usize,
}

impl Framer {
    /// A framer for `frame_bytes`-byte frames (0: logs nothing).
    pub fn new(frame_bytes: usize) -> Self {
        Self {
            frame_bytes,
            head: Vec::with_capacity(8),
            filled: 0,
        }
    }

    /// Takes `bytes` that arrived at `at`, logging every frame they complete.
    pub fn push(&mut self, bytes: &[u8], at: Instant, log: &mut Arrivals) {
        if self.frame_bytes == 0 {
            return;
        }
        for &b in bytes {
            if self.head.len() < 8 {
                self.head.push(b);
            }
            self.filled += 1;
            if self.filled == self.frame_bytes {
                if let (Some(seq), true) = (sequence_number(&self.head), log.len() < MAX_ARRIVALS) {
                    log.push((seq, at));
                }
                self.head.clear();
                self.filled = 0;
            }
        }
    }
}

impl Drop for TcpEcho {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join(); // a panicked echo thread has reported itself
        }
    }
}

/// How a UDP probe run sends.
#[derive(Debug, Clone, Copy)]
pub struct ProbeSpec {
    /// Datagrams to send.
    pub count: usize,
    /// Time between sends (absolute schedule).
    pub interval: Duration,
    /// Datagram size (at least 8: the sequence number).
    pub payload_bytes: usize,
    /// How long to wait for missing replies after the last send.
    pub linger: Duration,
    /// SCHED_FIFO priority of the probe's threads (0: normal).
    pub rt_priority: u8,
}

/// What a UDP probe run saw.
#[derive(Debug, Clone)]
pub struct ProbeResult {
    /// Send instant of each sequence number.
    pub sent: Vec<Instant>,
    /// Round-trip time of each sequence number's first reply; `None` if none came.
    pub rtts: Vec<Option<Duration>>,
    /// Sequence numbers in the order their replies arrived (duplicates included).
    pub arrivals: Vec<u64>,
}

impl ProbeResult {
    /// Number of sequence numbers that got a reply.
    pub fn received(&self) -> usize {
        self.rtts.iter().filter(|r| r.is_some()).count()
    }

    /// RTTs of the answered datagrams, in milliseconds.
    pub fn rtts_ms(&self) -> Vec<f64> {
        self.rtts
            .iter()
            .flatten()
            .map(|d| d.as_secs_f64() * 1e3)
            .collect()
    }

    /// One-way times in milliseconds from the probe to a server that logged `arrivals` (the
    /// first arrival of each sequence number), in sequence order, for those that arrived.
    pub fn one_way_ms(&self, arrivals: &[(u64, Instant)]) -> Vec<f64> {
        let mut first: Vec<Option<Instant>> = vec![None; self.sent.len()];
        for &(seq, at) in arrivals {
            if let Some(slot @ None) = usize::try_from(seq).ok().and_then(|i| first.get_mut(i)) {
                *slot = Some(at);
            }
        }
        first
            .iter()
            .zip(&self.sent)
            .filter_map(|(at, sent)| at.map(|a| a.saturating_duration_since(*sent)))
            .map(|d| d.as_secs_f64() * 1e3)
            .collect()
    }
}

/// Sends `spec.count` datagrams to `server` on an absolute schedule and collects the replies
/// until all are in or `spec.linger` after the last send.
pub fn probe_udp(server: SocketAddr, spec: ProbeSpec) -> Result<ProbeResult> {
    let socket = UdpSocket::bind("127.0.0.1:0").map_err(|e| LinkemError::io("bind probe", e))?;
    socket
        .connect(server)
        .map_err(|e| LinkemError::io("connect probe", e))?;
    socket
        .set_read_timeout(Some(POLL))
        .map_err(|e| LinkemError::io("probe timeout", e))?;
    rxstamp::enable(&socket).map_err(|e| LinkemError::io("probe timestamps", e))?;
    let rx = socket
        .try_clone()
        .map_err(|e| LinkemError::io("clone probe socket", e))?;
    let stop = Arc::new(AtomicBool::new(false));
    let got = Arc::new(AtomicUsize::new(0));
    let receiver = {
        let (stop, got) = (Arc::clone(&stop), Arc::clone(&got));
        thread::Builder::new()
            .name("probe rx".into())
            .spawn(move || {
                promote(spec.rt_priority);
                receive(&rx, &stop, &got)
            })
            .map_err(|e| LinkemError::io("spawn probe receiver", e))?
    };
    let sender = thread::Builder::new()
        .name("probe tx".into())
        .spawn(move || {
            promote(spec.rt_priority);
            send_paced(&socket, spec)
        })
        .map_err(|e| LinkemError::io("spawn probe sender", e))?;
    let sent = sender
        .join()
        .map_err(|_| LinkemError::Poisoned("probe sender panicked"))?;
    let deadline = Instant::now() + spec.linger;
    while got.load(Ordering::Relaxed) < spec.count && Instant::now() < deadline {
        thread::sleep(Duration::from_millis(1));
    }
    stop.store(true, Ordering::Relaxed);
    let arrivals = receiver
        .join()
        .map_err(|_| LinkemError::Poisoned("probe receiver panicked"))?;
    Ok(collate(sent?, arrivals))
}

fn send_paced(socket: &UdpSocket, spec: ProbeSpec) -> Result<Vec<Instant>> {
    let mut buf = vec![0u8; spec.payload_bytes.max(8)];
    let mut sent = Vec::with_capacity(spec.count);
    let start = Instant::now();
    for seq in 0..spec.count {
        sleep_until(start + spec.interval.mul_f64(seq as f64));
        buf[..8].copy_from_slice(&(seq as u64).to_le_bytes());
        sent.push(Instant::now());
        socket
            .send(&buf)
            .map_err(|e| LinkemError::io("probe send", e))?;
    }
    Ok(sent)
}

fn receive(socket: &UdpSocket, stop: &AtomicBool, got: &AtomicUsize) -> Arrivals {
    let mut buf = vec![0u8; 65_536];
    let mut seen = std::collections::HashSet::new();
    let mut arrivals = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        let Ok((n, _, at)) = rxstamp::recv_from(socket, &mut buf) else {
            continue;
        };
        let Some(seq) = sequence_number(&buf[..n]) else {
            continue;
        };
        arrivals.push((seq, at));
        if seen.insert(seq) {
            got.fetch_add(1, Ordering::Relaxed);
        }
    }
    arrivals
}

fn collate(sent: Vec<Instant>, arrivals: Arrivals) -> ProbeResult {
    let mut rtts = vec![None; sent.len()];
    let mut order = Vec::with_capacity(arrivals.len());
    for (seq, at) in arrivals {
        order.push(seq);
        let Some(i) = usize::try_from(seq).ok().filter(|&i| i < sent.len()) else {
            continue;
        };
        if rtts[i].is_none() {
            rtts[i] = Some(at.saturating_duration_since(sent[i]));
        }
    }
    ProbeResult {
        sent,
        rtts,
        arrivals: order,
    }
}

/// The `q`-quantile (0 ≤ q ≤ 1) of `values` by nearest rank; `NaN` for no values.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let rank = (q.clamp(0.0, 1.0) * v.len() as f64).ceil() as usize;
    v[rank.clamp(1, v.len()) - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(seq: u64) -> Vec<u8> {
        let mut f = seq.to_le_bytes().to_vec();
        f.extend_from_slice(&[0xAA; 8]);
        f
    }

    #[test]
    fn frames_split_across_reads_are_logged_at_the_read_that_completes_them() {
        let (t0, t1, t2) = (
            Instant::now(),
            Instant::now() + Duration::from_millis(1),
            Instant::now() + Duration::from_millis(2),
        );
        let stream: Vec<u8> = [frame(7), frame(8), frame(9)].concat();
        let mut framer = Framer::new(16);
        let mut log = Vec::new();
        framer.push(&stream[..5], t0, &mut log); // half of 7's sequence number
        framer.push(&stream[5..20], t1, &mut log); // completes 7, starts 8
        framer.push(&stream[20..], t2, &mut log); // completes 8 and 9
        assert_eq!(log, vec![(7, t1), (8, t2), (9, t2)]);
    }

    #[test]
    fn an_unframed_echo_logs_nothing() {
        let mut log = Vec::new();
        Framer::new(0).push(&frame(1), Instant::now(), &mut log);
        assert!(log.is_empty());
    }
}
