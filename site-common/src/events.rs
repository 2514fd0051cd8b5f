//! Site events (transitions, warnings, faults) out of the control loop without blocking it.
//!
//! [`EventSink::emit`] formats the reason into the event's inline string (no allocation),
//! pushes the event to the recorder (every event is recorded) and onto a bounded lock-free
//! queue. An [`EventLogger`] thread drains the queue: it prints each transition and fault to
//! stderr and publishes it on `teleop/<session>/events`; warnings are printed and published at
//! most once per second per fault code, with a count of those suppressed. So a flood of bad
//! input costs the loop one queue push per event and cannot flood the log or the network.

use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_queue::ArrayQueue;
use teleop_protocol::recorder::RecorderHandle;
use teleop_protocol::{Event, EventKind, FaultCode, Reason, SessionName, SiteName};

use crate::error::{Result, SiteError};
use crate::qos::TopicPublisher;
use crate::ratelog::RateLimitedLog;

/// Events the queue holds before new ones are dropped from the log (never from the recording).
pub const QUEUE_CAPACITY: usize = 4096;

/// `args` formatted into an inline [`Reason`], cut to its capacity: a rejection's or an
/// event's detail built on a Zenoh or loop thread without allocating.
pub fn reason(args: std::fmt::Arguments<'_>) -> Reason {
    let mut text = Reason::default();
    // A full inline string stops the formatting; what fits is kept.
    let _ = text.write_fmt(args);
    text
}

/// Cloneable handle that emits events from any thread, the loop included.
#[derive(Clone, Debug)]
pub struct EventSink {
    session: SessionName,
    site: SiteName,
    queue: Arc<ArrayQueue<Event>>,
    recorder: Option<RecorderHandle>,
    dropped: Arc<AtomicU64>,
}

impl EventSink {
    /// A sink for `site` in `session`, recording to `recorder` if given.
    pub fn new(session: SessionName, site: SiteName, recorder: Option<RecorderHandle>) -> Self {
        Self {
            session,
            site,
            queue: Arc::new(ArrayQueue::new(QUEUE_CAPACITY)),
            recorder,
            dropped: Arc::new(AtomicU64::new(0)),
        }
    }

    /// Emits an event stamped `time_ns`; the reason is cut to the event's capacity. Never
    /// blocks or allocates.
    pub fn emit(
        &self,
        time_ns: u64,
        kind: EventKind,
        fault: FaultCode,
        reason: std::fmt::Arguments<'_>,
    ) -> Event {
        let text = self::reason(reason);
        let event = Event {
            session: self.session,
            site: self.site,
            time_ns,
            kind,
            fault,
            reason: text,
        };
        if let Some(r) = &self.recorder {
            r.push(time_ns, event);
        }
        if self.queue.push(event).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        event
    }

    /// Events dropped from the log because its queue was full (they are still recorded).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// The thread that prints and publishes events. See the module documentation.
#[derive(Debug)]
pub struct EventLogger {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<u64>>,
}

impl EventLogger {
    /// Starts draining `sink`'s queue; publishes with `publisher` if given.
    pub fn start(sink: &EventSink, publisher: Option<TopicPublisher>) -> Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let queue = Arc::clone(&sink.queue);
        let thread_stop = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("teleop-events".into())
            .spawn(move || drain(&queue, publisher, &thread_stop))
            .map_err(|source| SiteError::Io {
                context: "spawning the event logger".into(),
                error: source,
            })?;
        Ok(Self {
            stop,
            thread: Some(thread),
        })
    }

    /// Drains what is queued, stops the thread and returns the number of publish failures.
    pub fn finish(mut self) -> u64 {
        self.stop_and_join()
    }

    fn stop_and_join(&mut self) -> u64 {
        self.stop.store(true, Ordering::Release);
        self.thread.take().map_or(0, |t| t.join().unwrap_or(0))
    }
}

impl Drop for EventLogger {
    fn drop(&mut self) {
        let _ = self.stop_and_join(); // errors went to stderr; a drop has nowhere else
    }
}

fn drain(
    queue: &ArrayQueue<Event>,
    mut publisher: Option<TopicPublisher>,
    stop: &AtomicBool,
) -> u64 {
    let log = RateLimitedLog::<16>::new(1_000_000_000);
    let mut publish_failures = 0;
    loop {
        let stopping = stop.load(Ordering::Acquire);
        while let Some(e) = queue.pop() {
            let shown = match e.kind {
                EventKind::Transition | EventKind::Fault => Some(0),
                EventKind::Warning => log.allow(usize::from(e.fault.to_u8())),
            };
            let Some(suppressed) = shown else { continue };
            let more = if suppressed > 0 {
                format!(" (+{suppressed} similar suppressed)")
            } else {
                String::new()
            };
            let kind = match e.kind {
                EventKind::Transition => "transition",
                EventKind::Warning => "warning",
                EventKind::Fault => "fault",
            };
            if e.fault == FaultCode::None {
                eprintln!("[{}] {kind}: {}{more}", e.site, e.reason);
            } else {
                eprintln!("[{}] {kind} ({:?}): {}{more}", e.site, e.fault, e.reason);
            }
            if let Some(p) = publisher.as_mut() {
                if p.put(&e).is_err() {
                    publish_failures += 1;
                }
            }
        }
        if stopping {
            return publish_failures;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}
