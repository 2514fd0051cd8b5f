//! The release queue: items ordered by absolute release instant (a min-heap behind a mutex),
//! and the waits that hand each item out at its deadline.
//!
//! One or more threads push (socket readers); two releasers pop (see [`super::releaser`]). A
//! releaser waits on a condvar with a timeout that ends before the earliest deadline, so that
//! an item pushed meanwhile with an earlier deadline wakes it; the primary then spins the last
//! spin margin (`spin_us`) without the lock (see [`super::clock`]). Popping
//! and sending happen under a separate send lock, so two releasers never reorder items. Ties
//! keep push order (a sequence number breaks them), so a queue fed non-decreasing deadlines
//! is FIFO.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use super::clock::{os_sleep_part, spin_until};
use super::error::{LinkemError, Result};

/// Longest a waiting thread goes without re-checking its stop condition.
pub const IDLE_POLL: Duration = Duration::from_millis(20);

struct Entry<T> {
    at: Instant,
    seq: u64,
    size: usize,
    item: T,
}

impl<T> PartialEq for Entry<T> {
    fn eq(&self, other: &Self) -> bool {
        (self.at, self.seq) == (other.at, other.seq)
    }
}
impl<T> Eq for Entry<T> {}
impl<T> PartialOrd for Entry<T> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl<T> Ord for Entry<T> {
    // Reversed: `BinaryHeap` is a max-heap and the earliest deadline must come out first.
    fn cmp(&self, other: &Self) -> Ordering {
        (other.at, other.seq).cmp(&(self.at, self.seq))
    }
}

struct Inner<T> {
    heap: BinaryHeap<Entry<T>>,
    bytes: usize,
    next_seq: u64,
    closed: bool,
}

/// How a releaser waits for a deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// At the deadline: OS wait to the spin margin given, then spin.
    Spin(Duration),
    /// At the deadline plus a slack, OS wait only (the backup releaser).
    After(Duration),
}

/// A deadline-ordered queue with a byte limit.
pub struct ReleaseQueue<T> {
    inner: Mutex<Inner<T>>,
    sending: Mutex<()>,
    ready: Condvar,
    room: Condvar,
    limit_bytes: usize,
}

impl<T> std::fmt::Debug for ReleaseQueue<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReleaseQueue")
            .field("limit_bytes", &self.limit_bytes)
            .finish_non_exhaustive()
    }
}

fn poisoned<E>(_: E) -> LinkemError {
    LinkemError::Poisoned("release queue")
}

impl<T> ReleaseQueue<T> {
    /// An empty queue holding at most `limit_bytes` of payload.
    pub fn new(limit_bytes: usize) -> Self {
        Self {
            inner: Mutex::new(Inner {
                heap: BinaryHeap::new(),
                bytes: 0,
                next_seq: 0,
                closed: false,
            }),
            sending: Mutex::new(()),
            ready: Condvar::new(),
            room: Condvar::new(),
            limit_bytes,
        }
    }

    fn lock(&self) -> Result<MutexGuard<'_, Inner<T>>> {
        self.inner.lock().map_err(poisoned)
    }

    /// Number of queued items.
    pub fn len(&self) -> Result<usize> {
        Ok(self.lock()?.heap.len())
    }

    /// Whether the queue is empty.
    pub fn is_empty(&self) -> Result<bool> {
        Ok(self.len()? == 0)
    }

    /// Whether the queue was closed.
    pub fn is_closed(&self) -> Result<bool> {
        Ok(self.lock()?.closed)
    }

    /// The earliest item's release instant, if any.
    pub fn head_at(&self) -> Result<Option<Instant>> {
        Ok(self.lock()?.heap.peek().map(|e| e.at))
    }

    /// Bytes that fit now (an empty queue takes any one item, as [`Self::push_wait`] does).
    pub fn room(&self, largest: usize) -> Result<usize> {
        let inner = self.lock()?;
        Ok(if inner.bytes == 0 {
            largest
        } else {
            self.limit_bytes.saturating_sub(inner.bytes).min(largest)
        })
    }

    /// Queues `item` for release at `at`; `Ok(false)` if it does not fit (tail drop) or the
    /// queue is closed.
    pub fn push(&self, at: Instant, item: T, size: usize) -> Result<bool> {
        let mut inner = self.lock()?;
        if inner.closed || inner.bytes + size > self.limit_bytes {
            return Ok(false);
        }
        let head = Self::insert(&mut inner, at, item, size);
        drop(inner);
        self.wake_if_head(head);
        Ok(true)
    }

    /// Queues `item`, waiting for room (back-pressure); `Ok(false)` if `stop()` turned true
    /// or the queue closed first.
    pub fn push_wait(
        &self,
        at: Instant,
        item: T,
        size: usize,
        stop: &dyn Fn() -> bool,
    ) -> Result<bool> {
        let mut inner = self.lock()?;
        // An item larger than the limit is let into an empty queue rather than blocking
        // forever.
        while !inner.closed && inner.bytes > 0 && inner.bytes + size > self.limit_bytes {
            if stop() {
                return Ok(false);
            }
            inner = self
                .room
                .wait_timeout(inner, IDLE_POLL)
                .map_err(poisoned)?
                .0;
        }
        if inner.closed {
            return Ok(false);
        }
        let head = Self::insert(&mut inner, at, item, size);
        drop(inner);
        self.wake_if_head(head);
        Ok(true)
    }

    /// Inserts an item; `true` if it became the earliest (the deadline the releasers wait for
    /// changed).
    fn insert(inner: &mut Inner<T>, at: Instant, item: T, size: usize) -> bool {
        let seq = inner.next_seq;
        inner.next_seq += 1;
        inner.bytes += size;
        inner.heap.push(Entry {
            at,
            seq,
            size,
            item,
        });
        inner.heap.peek().is_some_and(|e| e.seq == seq)
    }

    /// Wakes both releasers to re-evaluate their deadline, only when a push made a new earliest
    /// item. An item behind the head changes no one's wait (each re-peeks after draining), and
    /// under a constant delay every push lands behind it: notifying on each push woke both
    /// releasers once per packet for nothing, two of the five wake-ups each packet cost
    /// (BENCHMARKS.md, "linkem's cost").
    fn wake_if_head(&self, head: bool) {
        if head {
            self.ready.notify_all();
        }
    }

    /// Closes the queue: pushes fail, waiting threads return, queued items are discarded.
    pub fn close(&self) -> Result<()> {
        let mut inner = self.lock()?;
        inner.closed = true;
        inner.heap.clear();
        inner.bytes = 0;
        drop(inner);
        self.ready.notify_all();
        self.room.notify_all();
        Ok(())
    }

    /// Blocks until the earliest item is due (per `wake`); `Ok(false)` once the queue is
    /// closed or `stop()` is true.
    pub fn wait_due(&self, wake: Wake, stop: &dyn Fn() -> bool) -> Result<bool> {
        let slack = match wake {
            Wake::Spin(_) => Duration::ZERO,
            Wake::After(slack) => slack,
        };
        let mut inner = self.lock()?;
        loop {
            if inner.closed || stop() {
                return Ok(false);
            }
            let Some(due) = inner.heap.peek().map(|e| e.at + slack) else {
                inner = self.wait(inner, IDLE_POLL)?;
                continue;
            };
            let now = Instant::now();
            if due <= now {
                return Ok(true);
            }
            let left = due - now;
            let os_part = match wake {
                Wake::Spin(spin) => os_sleep_part(left, spin),
                Wake::After(_) => Some(left),
            };
            match os_part {
                Some(d) => inner = self.wait(inner, d.min(IDLE_POLL))?,
                None => {
                    drop(inner);
                    spin_until(due);
                    inner = self.lock()?;
                }
            }
        }
    }

    fn wait<'a>(
        &self,
        guard: MutexGuard<'a, Inner<T>>,
        timeout: Duration,
    ) -> Result<MutexGuard<'a, Inner<T>>> {
        Ok(self.ready.wait_timeout(guard, timeout).map_err(poisoned)?.0)
    }

    /// Under the send lock, hands every item due now to `send` (deadline, item) in deadline
    /// order; stops early when `send` returns `false`. Returns the number handed out.
    pub fn drain_due(&self, send: &mut dyn FnMut(Instant, T) -> Result<bool>) -> Result<usize> {
        self.drain_due_within(Duration::ZERO, send)
    }

    /// [`Self::drain_due`], also handing out items due within `early` from now.
    pub fn drain_due_within(
        &self,
        early: Duration,
        send: &mut dyn FnMut(Instant, T) -> Result<bool>,
    ) -> Result<usize> {
        let _sending = self.sending.lock().map_err(poisoned)?;
        let mut count = 0;
        while let Some((at, item)) = self.pop_if_due(Instant::now() + early)? {
            count += 1;
            if !send(at, item)? {
                break;
            }
        }
        Ok(count)
    }

    fn pop_if_due(&self, now: Instant) -> Result<Option<(Instant, T)>> {
        let mut inner = self.lock()?;
        if inner.heap.peek().is_none_or(|e| e.at > now) {
            return Ok(None);
        }
        let Some(entry) = inner.heap.pop() else {
            return Ok(None);
        };
        inner.bytes -= entry.size;
        drop(inner);
        self.room.notify_one();
        Ok(Some((entry.at, entry.item)))
    }
}
