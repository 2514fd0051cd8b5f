//! The TCP proxy: per accepted connection a connection to the target, and per direction one
//! thread that reads the source into the direction's release queue and writes what falls due
//! to the destination.
//!
//! ```text
//!  client ──► io a_to_b (read ─► queue ─► write) ──► target
//!  client ◄── io b_to_a (write ◄─ queue ◄─ read) ◄── target
//! ```
//!
//! **Few wake-ups** (issue 16 §1): at 2 × 1 kHz linkem's CPU was its threads' wake-ups, three
//! per chunk and direction (a reader, a primary releaser, a backup releaser; on this VM the
//! return from a sleep is the costliest thing a thread does, BENCHMARKS.md "linkem's cost").
//! Here one thread per direction waits in `ppoll(2)` for its source to be readable or for its
//! earliest chunk's deadline less the spin margin, spins the margin and writes. Under a constant
//! delay the chunk that falls due and the one arriving are a whole number of periods apart, so
//! they meet within tens of µs; one wake-up serves both: while spinning and after writing the
//! thread reads what has arrived (a `ppoll` that does not sleep, every [`SPIN_READ_EVERY`]),
//! and woken by an arrival it writes a chunk due within [`COALESCE_EARLY`] at once, early by at
//! most that. The two directions' threads, pinned to different CPUs, **back each other up**
//! instead of a backup thread each: awake for its own work, a thread also writes the other
//! direction's chunks that are [`releaser::BACKUP_SLACK`] overdue (its CPU stalled), and wakes
//! for them on its own at most [`BACKUP_POLL`] after their deadline. While a queue has no room
//! its thread stops reading, so back-pressure reaches the sender. Measured against the three
//! threads per direction before: 0.71× the CPU at 2 × 1 kHz, 9.7–10.0 % of a core
//! (BENCHMARKS.md, "linkem: one thread per direction").
//!
//! TCP is a byte stream, so only delay, jitter and outages apply: each chunk as read is
//! released at `arrival + delay + jitter`, never before its predecessor (order preserved).
//! End of stream travels the same way, so the half-close arrives after the delayed data.
//! Chunks are stamped when the reader gets them (a stream has no per-datagram kernel stamp).
//!
//! Outages: `stall` (default) — writers hold their chunks while the link is down and deliver
//! them when it comes up; readers keep reading until the queue is full (`queue_bytes`), then
//! back-pressure reaches the sender as on a real stalled link; a connection accepted while
//! down is connected upstream only when the link comes up. `reset` — when the link goes down
//! every connection is cut (both sockets shut down, queued data discarded) and connections
//! accepted while down are closed at once.

use std::io::{self, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::clock;
use super::config::OutageMode;
use super::error::{LinkemError, Result};
use super::link::{Dir, Shared};
use super::queue::{ReleaseQueue, IDLE_POLL};
use super::releaser;

/// Largest chunk read at once.
const CHUNK_BYTES: usize = 64 * 1024;
/// Longest a direction's chunk waits overdue before the other direction's thread wakes for it
/// (when it is not awake for its own chunks sooner).
const BACKUP_POLL: Duration = Duration::from_millis(1);
/// How early a chunk may go when its thread is awake for an arrival anyway (a chunk's arrival
/// and an earlier one's deadline, a whole number of periods apart under a constant delay, meet
/// within tens of µs): a fifth of the accuracy target's 0.5 ms.
const COALESCE_EARLY: Duration = Duration::from_micros(100);
/// How often a spinning thread looks for a chunk that arrived.
const SPIN_READ_EVERY: Duration = Duration::from_micros(10);
/// Time allowed to connect to the target.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);

/// A piece of one direction's stream.
#[derive(Debug)]
enum Chunk {
    Data(Vec<u8>),
    /// The sender half-closed: shut down the write side after the data before it.
    Eof,
}

/// One proxied connection: both sockets and both directions' queues.
#[derive(Debug)]
struct Conn {
    client: TcpStream,
    upstream: TcpStream,
    queues: [Arc<ReleaseQueue<Chunk>>; 2],
    dead: AtomicBool,
}

impl Conn {
    fn queue(&self, dir: Dir) -> &ReleaseQueue<Chunk> {
        &self.queues[dir as usize]
    }

    /// (source, destination) of a direction.
    fn ends(&self, dir: Dir) -> (&TcpStream, &TcpStream) {
        match dir {
            Dir::AToB => (&self.client, &self.upstream),
            Dir::BToA => (&self.upstream, &self.client),
        }
    }

    /// Cuts the connection: both sockets shut down, queued data discarded.
    fn cut(&self) -> Result<()> {
        self.dead.store(true, Ordering::SeqCst);
        // Already-closed sockets report NotConnected; nothing is left to cut then.
        let _ = self.client.shutdown(Shutdown::Both);
        let _ = self.upstream.shutdown(Shutdown::Both); // as above
        for q in &self.queues {
            q.close()?;
        }
        Ok(())
    }

    fn is_dead(&self) -> bool {
        self.dead.load(Ordering::SeqCst)
    }
}

/// Binds `listen`, starts accepting, and returns the bound address.
pub(crate) fn start(
    shared: &Arc<Shared>,
    listen: SocketAddr,
    target: SocketAddr,
) -> Result<SocketAddr> {
    let listener =
        TcpListener::bind(listen).map_err(|e| LinkemError::io(format!("bind tcp/{listen}"), e))?;
    listener
        .set_nonblocking(true)
        .map_err(|e| LinkemError::io("set non-blocking", e))?;
    let bound = listener
        .local_addr()
        .map_err(|e| LinkemError::io("local address", e))?;
    let s = Arc::clone(shared);
    shared.spawn("tcp accept".into(), move || {
        accept_loop(&s, &listener, target)
    })?;
    Ok(bound)
}

fn accept_loop(shared: &Arc<Shared>, listener: &TcpListener, target: SocketAddr) -> Result<()> {
    while !shared.stopped() {
        match listener.accept() {
            Ok((client, peer)) => {
                shared.sessions.fetch_add(1, Ordering::Relaxed);
                let s = Arc::clone(shared);
                shared.spawn(format!("tcp conn {peer}"), move || {
                    connect(&s, client, target)
                })?;
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => wait_readable(listener)?,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            // Per-connection failures (e.g. the client reset before accept) end only that
            // connection.
            Err(e) if e.kind() == io::ErrorKind::ConnectionAborted => {}
            Err(e) => return Err(LinkemError::io("tcp accept", e)),
        }
    }
    Ok(())
}

/// Waits until a connection is pending on `listener` or [`IDLE_POLL`] passed (the stop check's
/// period). It slept 2 ms between accept attempts before: 500 wake-ups a second with no
/// connection coming, a quarter of a 1 kHz direction's.
fn wait_readable(listener: &TcpListener) -> Result<()> {
    use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
    use std::os::fd::AsFd;
    let mut fds = [PollFd::new(listener.as_fd(), PollFlags::POLLIN)];
    let timeout = PollTimeout::try_from(IDLE_POLL).unwrap_or(PollTimeout::MAX);
    match poll(&mut fds, timeout) {
        Ok(_) | Err(nix::errno::Errno::EINTR) => Ok(()),
        Err(e) => Err(LinkemError::io("tcp accept: poll", e.into())),
    }
}

/// Connects one accepted client to the target and starts its four workers.
fn connect(shared: &Arc<Shared>, client: TcpStream, target: SocketAddr) -> Result<()> {
    let stop = || shared.stopped();
    if shared.outage.is_down(Instant::now()) {
        match shared.outage_mode {
            // Dropping `client` closes it.
            OutageMode::Reset => return Ok(()),
            OutageMode::Stall => {
                if !shared.outage.wait_until_up(&stop) {
                    return Ok(());
                }
            }
        }
    }
    let upstream = TcpStream::connect_timeout(&target, CONNECT_TIMEOUT)
        .map_err(|e| LinkemError::io(format!("connect tcp/{target}"), e))?;
    for s in [&client, &upstream] {
        prepare(s)?;
    }
    let conn = Arc::new(Conn {
        client,
        upstream,
        queues: [
            Arc::new(ReleaseQueue::new(shared.queue_bytes)),
            Arc::new(ReleaseQueue::new(shared.queue_bytes)),
        ],
        dead: AtomicBool::new(false),
    });
    for dir in [Dir::AToB, Dir::BToA] {
        let (s, c) = (Arc::clone(shared), Arc::clone(&conn));
        shared.spawn(format!("tcp {} io", dir.name()), move || io(&s, &c, dir))?;
    }
    Ok(())
}

fn prepare(stream: &TcpStream) -> Result<()> {
    let err = |e| LinkemError::io("configure tcp socket", e);
    stream.set_nonblocking(false).map_err(err)?;
    // Chunks are timed by the emulator; Nagle would add its own delay.
    stream.set_nodelay(true).map_err(err)?;
    stream.set_read_timeout(Some(IDLE_POLL)).map_err(err)?;
    stream.set_write_timeout(Some(IDLE_POLL)).map_err(err)
}

/// One direction's thread (see the module documentation).
fn io(shared: &Shared, conn: &Conn, dir: Dir) -> Result<()> {
    shared.promote();
    if let Some(cpu) = releaser::primary_cpu(shared, dir) {
        shared.pin(cpu);
    }
    let queue = conn.queue(dir);
    let stop = || shared.stopped() || conn.is_dead();
    let mut src = Source {
        floor: None,
        buf: vec![0u8; CHUNK_BYTES],
        open: true,
    };
    while !stop() && !queue.is_closed()? {
        let now = Instant::now();
        if shared.outage.is_down(now) {
            if shared.outage_mode == OutageMode::Reset {
                return conn.cut();
            }
        } else {
            if queue.head_at()?.is_some_and(|at| at <= now) {
                release(shared, conn, dir, Duration::ZERO)?;
                // What arrived while this one was due, without another sleep.
                src.read_if_ready(shared, conn, dir)?;
                continue;
            }
            back_up(shared, conn, dir.other(), now)?;
        }
        let room = if src.open {
            queue.room(CHUNK_BYTES)?
        } else {
            0
        };
        match wait(shared, conn, dir, room > 0, now)? {
            Woke::Readable => {
                src.read(shared, conn, dir, room)?;
                // Awake anyway: a chunk due within COALESCE_EARLY goes now rather than costing a
                // wake-up of its own.
                if !shared.outage.is_down(Instant::now()) {
                    release(shared, conn, dir, COALESCE_EARLY)?;
                }
            }
            Woke::Due(at) => src.spin_reading(shared, conn, dir, at)?,
            Woke::Timeout => {}
        }
    }
    Ok(())
}

/// Writes every chunk of `dir` due within `early` from now; a `false` from the write (end of
/// stream, a cut) closed the queue. Returns how many.
fn release(shared: &Shared, conn: &Conn, dir: Dir, early: Duration) -> Result<usize> {
    conn.queue(dir).drain_due_within(early, &mut |due, chunk| {
        write_chunk(shared, conn, dir, due, chunk)
    })
}

/// The backup's part for the other direction `dir`: its chunks overdue by the backup slack.
fn back_up(shared: &Shared, conn: &Conn, dir: Dir, now: Instant) -> Result<()> {
    let q = conn.queue(dir);
    if q.head_at()?
        .is_some_and(|at| at + releaser::BACKUP_SLACK <= now)
    {
        let n = release(shared, conn, dir, Duration::ZERO)?;
        if n > 0 {
            shared.direction(dir).stats.backup_released(n);
        }
    }
    Ok(())
}

/// The reading half of a direction.
struct Source {
    floor: Option<Instant>,
    buf: Vec<u8>,
    /// Until the end of stream (or a reset) was read.
    open: bool,
}

impl Source {
    /// Reads what is there (at most `room` bytes) into the queue.
    fn read(&mut self, shared: &Shared, conn: &Conn, dir: Dir, room: usize) -> Result<()> {
        let (mut src, _) = conn.ends(dir);
        let (chunk, size) = match src.read(&mut self.buf[..room]) {
            Ok(0) => (Chunk::Eof, 0),
            Ok(n) => (Chunk::Data(self.buf[..n].to_vec()), n),
            Err(e) if is_timeout(&e) => return Ok(()),
            // The sender reset: pass the break on to the other side.
            Err(_) => {
                self.open = false;
                return conn.cut();
            }
        };
        let direction = shared.direction(dir);
        let eof = matches!(chunk, Chunk::Eof);
        if eof {
            self.open = false;
        } else {
            direction.stats.arrived(size);
        }
        let at = direction
            .impairment()?
            .release_at(Instant::now(), &mut self.floor);
        // It fits: `room` was measured before the read, and only this thread pushes.
        if conn.queue(dir).push(at, chunk, size)? && !eof {
            direction.stats.queued();
        }
        Ok(())
    }

    /// Spins to `at`, reading what arrives meanwhile (a poll that does not sleep every
    /// [`SPIN_READ_EVERY`]): the chunk arriving as another falls due costs no wake-up of its own.
    fn spin_reading(&mut self, shared: &Shared, conn: &Conn, dir: Dir, at: Instant) -> Result<()> {
        loop {
            let now = Instant::now();
            if now >= at {
                return Ok(());
            }
            self.read_if_ready(shared, conn, dir)?;
            clock::spin_until(at.min(now + SPIN_READ_EVERY));
        }
    }

    /// Reads a chunk if one is waiting now (a poll that does not sleep).
    fn read_if_ready(&mut self, shared: &Shared, conn: &Conn, dir: Dir) -> Result<()> {
        let room = if self.open {
            conn.queue(dir).room(CHUNK_BYTES)?
        } else {
            0
        };
        if room > 0 && poll_source(conn, dir, true, Duration::ZERO)? {
            self.read(shared, conn, dir, room)?;
        }
        Ok(())
    }
}

/// Why [`wait`] returned.
enum Woke {
    Readable,
    /// The earliest chunk is due at this instant, within the spin margin.
    Due(Instant),
    Timeout,
}

/// Waits for the source to be readable (when `read`), for the earliest chunk's deadline less
/// the spin margin, the other direction's earliest plus [`BACKUP_POLL`] (while the link is
/// up), or [`IDLE_POLL`] (the stop check's period).
fn wait(shared: &Shared, conn: &Conn, dir: Dir, read: bool, now: Instant) -> Result<Woke> {
    let mut until = now + IDLE_POLL;
    if let Some(end) = shared.outage.scheduled_end(now) {
        until = until.min(end);
    } else if !shared.outage.is_down(now) {
        if let Some(at) = conn.queue(dir).head_at()? {
            if at.saturating_duration_since(now) <= shared.spin {
                return Ok(Woke::Due(at));
            }
            until = until.min(at - shared.spin);
        }
        if let Some(at) = conn.queue(dir.other()).head_at()? {
            until = until.min(at + BACKUP_POLL);
        }
    }
    if poll_source(conn, dir, read, until.saturating_duration_since(now))? {
        Ok(Woke::Readable)
    } else {
        Ok(Woke::Timeout)
    }
}

/// Whether `dir`'s source became readable within `timeout` (with `read` false: sleeps it).
fn poll_source(conn: &Conn, dir: Dir, read: bool, timeout: Duration) -> Result<bool> {
    use nix::poll::{ppoll, PollFd, PollFlags};
    use nix::sys::time::TimeSpec;
    use std::os::fd::AsFd;
    let (src, _) = conn.ends(dir);
    let mut fds = [PollFd::new(src.as_fd(), PollFlags::POLLIN)];
    // Not reading: no descriptor at all (a hung-up one would end every wait at once).
    let fds = if read { &mut fds[..] } else { &mut fds[..0] };
    match ppoll(fds, Some(TimeSpec::from_duration(timeout)), None) {
        Ok(n) => Ok(n > 0 && read),
        Err(nix::errno::Errno::EINTR) => Ok(false),
        Err(e) => Err(LinkemError::io("tcp: ppoll", e.into())),
    }
}

/// Writes one chunk that fell due, honouring outages; `false` once the direction is done
/// (end of stream, or the connection was cut).
fn write_chunk(shared: &Shared, conn: &Conn, dir: Dir, due: Instant, chunk: Chunk) -> Result<bool> {
    let (_, dst) = conn.ends(dir);
    let stats = &shared.direction(dir).stats;
    let stop = || shared.stopped() || conn.is_dead();
    let late = Instant::now().saturating_duration_since(due);
    let data = match chunk {
        Chunk::Eof => {
            let _ = dst.shutdown(Shutdown::Write); // the peer may be gone already: nothing to cut
            conn.queue(dir).close()?;
            return Ok(false);
        }
        Chunk::Data(data) => data,
    };
    stats.dequeued();
    if shared.outage.is_down(Instant::now()) {
        match shared.outage_mode {
            OutageMode::Reset => {
                conn.cut()?;
                return Ok(false);
            }
            OutageMode::Stall => {
                if !shared.outage.wait_until_up(&stop) {
                    return Ok(false);
                }
            }
        }
    }
    if write_all(dst, &data, &stop).is_err() {
        conn.cut()?;
        return Ok(false);
    }
    stats.forwarded(data.len(), late);
    Ok(true)
}

/// `write_all` that gives up when `stop()` turns true (the socket has a write timeout).
fn write_all(mut dst: &TcpStream, mut data: &[u8], stop: &dyn Fn() -> bool) -> io::Result<()> {
    while !data.is_empty() {
        match dst.write(data) {
            Ok(0) => return Err(io::ErrorKind::WriteZero.into()),
            Ok(n) => data = &data[n..],
            Err(e) if is_timeout(&e) => {
                if stop() {
                    return Err(io::ErrorKind::Interrupted.into());
                }
            }
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
    )
}
