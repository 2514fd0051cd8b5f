//! MCAP recorder for the real-time loop.
//!
//! The loop calls [`Recorder::push`] (or [`RecorderHandle::push`] from another thread): the
//! message is copied into a bounded lock-free queue (`crossbeam_queue::ArrayQueue`, allocated
//! once at start) and the call returns. It never blocks, never allocates, and never waits for
//! the disk: when the queue is full the record is dropped and counted ([`Recorder::dropped`]).
//!
//! A writer thread drains the queue, encodes each record to CDR into one reused buffer and
//! writes it to MCAP with zstd chunks ([`McapRecordWriter`]). It closes the current chunk and
//! flushes the file at least every [`RecorderConfig::flush_interval`] (default 500 ms), so a
//! killed process loses at most about that much; [`McapReader`](crate::McapReader) reads such a
//! truncated file up to its last complete chunk. [`Recorder::finish`] drains the queue, writes
//! a `teleop.stats` metadata record and the summary section, and joins the thread.
//!
//! **Taps.** A handle can also copy every record into a [`Tap`] (its own bounded lock-free
//! queue, drained by another consumer — the live view's server): [`RecorderHandle::with_tap`],
//! or [`RecorderHandle::tap_only`] for a site that serves a live view without recording. A
//! full tap drops the record for the tap only (counted there); the recording loses nothing.
//!
//! **Plots.** The writer thread can also fold the records into a plot channel
//! ([`Derive`], [`Recorder::create_with_plots`]): the live view's `/live/master` or
//! `/live/slave` ([`crate::plot`]), so that a recording opens in the same Foxglove layout as a
//! running session. The loop never sees it.
//!
//! Topics are the key expressions of the recorder's session (`teleop/<session>/cmd`, …),
//! message encoding `cdr`, schema encoding `ros2msg`. Log time is the local time the site sent
//! or received the message; publish time is the sender's stamp in the message.

mod writer;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_queue::ArrayQueue;

use crate::error::{ProtocolError, Result};
use crate::keys::SessionName;
use crate::messages::Message;

pub use writer::{McapRecordWriter, METADATA_NAME, PROFILE, SCHEMAS, STATS_METADATA_NAME};

/// One queued message with its log time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record {
    /// Local time the message was sent or received, ns.
    pub log_time_ns: u64,
    /// The message; its stamp becomes the MCAP publish time.
    pub message: Message,
}

/// A fold from the records the writer writes to a plot channel's messages (the site's live
/// plot, `teleop_site::live_plot`). Runs on the writer thread, after each record is written.
pub trait Derive: Send {
    /// Takes one record; returns a plot message and its log time when one is due.
    fn fold(&mut self, record: &Record) -> Option<(u64, crate::plot::Plot)>;
}

/// Recorder settings.
#[derive(Clone, Debug)]
pub struct RecorderConfig {
    /// Records the queue holds (allocated once). At 1 kHz with four records a tick, the
    /// default 16 384 covers four seconds of a stalled disk.
    pub queue_capacity: usize,
    /// Longest time between chunk flushes: bounds what a killed process loses.
    pub flush_interval: Duration,
    /// Target uncompressed chunk size, bytes (a chunk also closes at each flush).
    pub chunk_size_bytes: u64,
    /// zstd level (0 means zstd's default, 3). The default, 1, costs a fifth less CPU than 3
    /// for files about 5 % larger (doubles compress poorly at any level).
    pub compression_level: u32,
    /// How long the writer thread sleeps when the queue is empty.
    pub idle_sleep: Duration,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        Self {
            queue_capacity: 16_384,
            flush_interval: Duration::from_millis(500),
            chunk_size_bytes: 512 * 1024,
            compression_level: 1,
            idle_sleep: Duration::from_millis(1),
        }
    }
}

/// What the `teleop` metadata record says about a recording.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RecordingMetadata {
    /// `content_hash` of the controller file in use (empty on the slave site).
    pub controller_hash: String,
    /// The site's configuration, as text (e.g. its TOML or command line).
    pub configuration: String,
    /// Host name.
    pub host: String,
    /// Versions of the programs and crates involved.
    pub versions: String,
    /// Further entries (keys must not clash with the ones above).
    pub extra: BTreeMap<String, String>,
}

impl RecordingMetadata {
    /// The metadata map as written: the fields above, `session`, then `extra`.
    pub fn to_map(&self, session: &SessionName) -> BTreeMap<String, String> {
        let mut map = self.extra.clone();
        map.insert("controller_hash".into(), self.controller_hash.clone());
        map.insert("configuration".into(), self.configuration.clone());
        map.insert("host".into(), self.host.clone());
        map.insert("versions".into(), self.versions.clone());
        map.insert("session".into(), session.as_str().to_owned());
        map
    }

    /// The metadata a recording's map holds ([`RecordingMetadata::to_map`] undone; the
    /// session, which the recorder takes apart, is left out; missing fields are empty).
    pub fn from_map(map: &BTreeMap<String, String>) -> Self {
        let mut extra = map.clone();
        let mut take = |k: &str| extra.remove(k).unwrap_or_default();
        let (controller_hash, configuration) = (take("controller_hash"), take("configuration"));
        let (host, versions) = (take("host"), take("versions"));
        extra.remove("session");
        Self {
            controller_hash,
            configuration,
            host,
            versions,
            extra,
        }
    }
}

/// Counts reported by [`Recorder::finish`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecorderStats {
    /// Records written to the file.
    pub written: u64,
    /// Records dropped because the queue was full.
    pub dropped: u64,
}

/// State shared by the pushing side and the writer thread.
#[derive(Debug)]
struct Shared {
    queue: ArrayQueue<Record>,
    dropped: AtomicU64,
    stop: AtomicBool,
    failed: AtomicBool,
}

/// A second consumer's queue of every record a handle pushes (see the module documentation).
#[derive(Debug)]
pub struct Tap {
    queue: ArrayQueue<Record>,
    dropped: AtomicU64,
}

impl Tap {
    /// A tap holding at most `capacity` records (at least 1).
    pub fn new(capacity: usize) -> Arc<Self> {
        Arc::new(Self {
            queue: ArrayQueue::new(capacity.max(1)),
            dropped: AtomicU64::new(0),
        })
    }

    fn push(&self, record: Record) {
        if self.queue.push(record).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// The oldest record not yet taken.
    pub fn pop(&self) -> Option<Record> {
        self.queue.pop()
    }

    /// Records the tap dropped because its consumer fell behind.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// A cheap, cloneable handle for pushing records from any thread.
#[derive(Clone, Debug)]
pub struct RecorderHandle {
    /// The recorder's queue (`None`: a tap-only handle).
    shared: Option<Arc<Shared>>,
    /// Up to [`MAX_TAPS`] second consumers (the live view, the ROS 2 mirror).
    taps: [Option<Arc<Tap>>; MAX_TAPS],
}

/// Most taps one handle feeds.
pub const MAX_TAPS: usize = 2;

impl RecorderHandle {
    /// This handle, also copying every record into `tap` (beside the taps it has; with
    /// [`MAX_TAPS`] already, `tap` takes the last one's place).
    pub fn with_tap(&self, tap: &Arc<Tap>) -> Self {
        let mut taps = self.taps.clone();
        let free = taps
            .iter()
            .position(Option::is_none)
            .unwrap_or(MAX_TAPS - 1);
        taps[free] = Some(Arc::clone(tap));
        Self {
            shared: self.shared.clone(),
            taps,
        }
    }

    /// A handle that records nothing and copies every record into `tap`.
    pub fn tap_only(tap: &Arc<Tap>) -> Self {
        Self {
            shared: None,
            taps: [Some(Arc::clone(tap)), None],
        }
    }

    /// Queues `message` with `log_time_ns`; never blocks or allocates. Returns `false` if the
    /// queue was full and the record was dropped (and counted).
    /// After [`Recorder::finish`] has begun, every push is dropped (and counted).
    pub fn push(&self, log_time_ns: u64, message: impl Into<Message>) -> bool {
        let record = Record {
            log_time_ns,
            message: message.into(),
        };
        for tap in self.taps.iter().flatten() {
            tap.push(record);
        }
        let Some(shared) = &self.shared else {
            return true;
        };
        let closed = shared.stop.load(Ordering::Relaxed);
        match if closed {
            Err(record)
        } else {
            shared.queue.push(record)
        } {
            Ok(()) => true,
            Err(_) => {
                shared.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Queues a record; `false` if the queue is full (or the recorder finishing), and then it
    /// is not counted as dropped (for callers that retry, like benchmarks).
    pub fn try_push(&self, record: Record) -> bool {
        self.shared
            .as_ref()
            .is_some_and(|s| !s.stop.load(Ordering::Relaxed) && s.queue.push(record).is_ok())
    }

    /// Records the recorder dropped so far (a tap's drops are the tap's).
    pub fn dropped(&self) -> u64 {
        self.shared
            .as_ref()
            .map_or(0, |s| s.dropped.load(Ordering::Relaxed))
    }

    /// Whether the writer thread has stopped on an error (records then only fill the queue).
    pub fn failed(&self) -> bool {
        self.shared
            .as_ref()
            .is_some_and(|s| s.failed.load(Ordering::Relaxed))
    }
}

type WriterResult<W> = Result<(u64, W)>;

/// The recorder: a queue and the writer thread behind it. See the module documentation.
#[derive(Debug)]
pub struct Recorder<W: Write + Seek + Send + 'static = BufWriter<File>> {
    handle: RecorderHandle,
    thread: Option<JoinHandle<WriterResult<W>>>,
}

impl Recorder<BufWriter<File>> {
    /// Creates (truncates) `path` and starts recording `session` there.
    pub fn create(
        path: impl AsRef<Path>,
        session: &SessionName,
        metadata: &RecordingMetadata,
        config: RecorderConfig,
    ) -> Result<Self> {
        Self::new(create_file(path.as_ref())?, session, metadata, config)
    }

    /// [`Recorder::create`], the writer also folding the records into a plot channel.
    pub fn create_with_plots(
        path: impl AsRef<Path>,
        session: &SessionName,
        metadata: &RecordingMetadata,
        config: RecorderConfig,
        plots: Box<dyn Derive>,
    ) -> Result<Self> {
        let out = create_file(path.as_ref())?;
        Self::start(out, session, metadata, config, Some(plots))
    }
}

/// Creates (truncates) a recording's file, the error naming it.
fn create_file(path: &Path) -> Result<BufWriter<File>> {
    let file = File::create(path).map_err(|source| ProtocolError::Io {
        context: format!("creating recording {}", path.display()),
        error: source,
    })?;
    Ok(BufWriter::new(file))
}

impl<W: Write + Seek + Send + 'static> Recorder<W> {
    /// Starts recording `session` into `out` (a file, or an in-memory cursor in tests).
    pub fn new(
        out: W,
        session: &SessionName,
        metadata: &RecordingMetadata,
        config: RecorderConfig,
    ) -> Result<Self> {
        Self::start(out, session, metadata, config, None)
    }

    /// [`Recorder::new`], with the plot channel `plots` folds, if any.
    pub fn start(
        out: W,
        session: &SessionName,
        metadata: &RecordingMetadata,
        config: RecorderConfig,
        plots: Option<Box<dyn Derive>>,
    ) -> Result<Self> {
        if config.queue_capacity == 0 || config.flush_interval.is_zero() {
            return Err(ProtocolError::InvalidArgument(
                "recorder: queue_capacity and flush_interval must be > 0".into(),
            ));
        }
        let mut writer = McapRecordWriter::new(out, session, metadata, &config)?;
        if let Some(p) = plots {
            writer.derive_plots(p);
        }
        let shared = Arc::new(Shared {
            queue: ArrayQueue::new(config.queue_capacity),
            dropped: AtomicU64::new(0),
            stop: AtomicBool::new(false),
            failed: AtomicBool::new(false),
        });
        let thread_shared = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("teleop-recorder".into())
            .spawn(move || run_writer(writer, &thread_shared, &config))
            .map_err(|source| ProtocolError::Io {
                context: "spawning the recorder thread".into(),
                error: source,
            })?;
        Ok(Self {
            handle: RecorderHandle {
                shared: Some(shared),
                taps: [None, None],
            },
            thread: Some(thread),
        })
    }

    /// A handle for pushing from other threads.
    pub fn handle(&self) -> RecorderHandle {
        self.handle.clone()
    }

    /// See [`RecorderHandle::push`].
    pub fn push(&self, log_time_ns: u64, message: impl Into<Message>) -> bool {
        self.handle.push(log_time_ns, message)
    }

    /// See [`RecorderHandle::try_push`].
    pub fn try_push(&self, record: Record) -> bool {
        self.handle.try_push(record)
    }

    /// Records dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.handle.dropped()
    }

    /// See [`RecorderHandle::failed`].
    pub fn failed(&self) -> bool {
        self.handle.failed()
    }

    /// Writes what is queued, the stats metadata and the summary, and stops the thread.
    pub fn finish(self) -> Result<RecorderStats> {
        self.finish_into_inner().map(|(stats, _)| stats)
    }

    /// Like [`Recorder::finish`], also returning the stream (e.g. an in-memory cursor).
    pub fn finish_into_inner(mut self) -> Result<(RecorderStats, W)> {
        let (written, out) = self.stop_and_join()?;
        Ok((
            RecorderStats {
                written,
                dropped: self.dropped(),
            },
            out,
        ))
    }

    fn stop_and_join(&mut self) -> WriterResult<W> {
        let shared = self
            .handle
            .shared
            .as_ref()
            .ok_or_else(|| ProtocolError::RecorderThread("no recorder queue".into()))?;
        shared.stop.store(true, Ordering::Release);
        let thread = self
            .thread
            .take()
            .ok_or_else(|| ProtocolError::RecorderThread("already finished".into()))?;
        let result = thread
            .join()
            .map_err(|_| ProtocolError::RecorderThread("panicked".into()));
        // A push racing with the stop flag can land after the thread's last drain: count it.
        let mut left = 0;
        while shared.queue.pop().is_some() {
            left += 1;
        }
        shared.dropped.fetch_add(left, Ordering::Relaxed);
        result?
    }
}

impl<W: Write + Seek + Send + 'static> Drop for Recorder<W> {
    /// Finishes the file if [`Recorder::finish`] was not called (errors are lost then).
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.stop_and_join(); // a drop cannot report (the doc above says so)
        }
    }
}

/// The writer thread: drain, write, flush on schedule; on stop, drain and finish.
fn run_writer<W: Write + Seek>(
    mut writer: McapRecordWriter<W>,
    shared: &Shared,
    config: &RecorderConfig,
) -> WriterResult<W> {
    let result = drain_until_stopped(&mut writer, shared, config);
    if let Err(e) = result {
        shared.failed.store(true, Ordering::Relaxed);
        return Err(e);
    }
    let written = writer.written();
    let out = writer.finish(shared.dropped.load(Ordering::Relaxed));
    if out.is_err() {
        shared.failed.store(true, Ordering::Relaxed);
    }
    Ok((written, out?))
}

fn drain_until_stopped<W: Write + Seek>(
    writer: &mut McapRecordWriter<W>,
    shared: &Shared,
    config: &RecorderConfig,
) -> Result<()> {
    let mut last_flush = Instant::now();
    loop {
        // Read the flag before draining, so that records pushed before `finish` are written.
        let stopping = shared.stop.load(Ordering::Acquire);
        let mut drained = 0usize;
        while let Some(record) = shared.queue.pop() {
            writer.write(&record)?;
            drained += 1;
            // Under sustained load the queue may never empty: keep the flush schedule anyway.
            if drained.is_multiple_of(1024) && last_flush.elapsed() >= config.flush_interval {
                writer.flush()?;
                last_flush = Instant::now();
            }
        }
        if stopping {
            return Ok(());
        }
        if last_flush.elapsed() >= config.flush_interval {
            writer.flush()?;
            last_flush = Instant::now();
        }
        if drained == 0 {
            std::thread::sleep(config.idle_sleep);
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn metadata_read_back_from_its_map_is_what_was_written() {
        let m = RecordingMetadata {
            controller_hash: "ab12".into(),
            configuration: "master-site run --session s".into(),
            host: "h".into(),
            versions: "v".into(),
            extra: BTreeMap::from([("n_p".to_owned(), "10".to_owned())]),
        };
        let map = m.to_map(&SessionName::new("s").unwrap());
        assert_eq!(map["session"], "s");
        assert_eq!(RecordingMetadata::from_map(&map), m);
    }
}
