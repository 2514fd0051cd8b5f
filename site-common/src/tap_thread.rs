//! A thread of its own draining a recorder [`Tap`]: the shape the live view and the ROS 2
//! mirror share. The site hands its recorder handle to [`TapThread::feed`] (the records then
//! also go to the tap, lock-free, never blocking the loop); the thread's body pops them until
//! the stop flag is set; [`TapThread::finish`] sets it, joins, and returns what the body
//! counted with the records the tap dropped because the thread fell behind.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use teleop_protocol::recorder::{RecorderHandle, Tap};

/// See the module documentation.
#[derive(Debug)]
pub struct TapThread<C> {
    tap: Arc<Tap>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<C>>,
}

impl<C: Default + Send + 'static> TapThread<C> {
    /// Starts `body` on a thread called `name` with a tap of `capacity` records; `body` gets
    /// the tap and the stop flag (it drains once more after the flag and returns its counts).
    pub fn spawn(
        name: &str,
        capacity: usize,
        body: impl FnOnce(&Tap, &AtomicBool) -> C + Send + 'static,
    ) -> std::io::Result<Self> {
        let tap = Tap::new(capacity);
        let stop = Arc::new(AtomicBool::new(false));
        let (t, s) = (Arc::clone(&tap), Arc::clone(&stop));
        let thread = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || body(&t, &s))?;
        Ok(Self {
            tap,
            stop,
            thread: Some(thread),
        })
    }

    /// `handle` (the recorder's, or one already feeding another tap) also feeding this tap,
    /// or a tap-only handle without one.
    pub fn feed(&self, handle: Option<RecorderHandle>) -> RecorderHandle {
        match handle {
            Some(h) => h.with_tap(&self.tap),
            None => RecorderHandle::tap_only(&self.tap),
        }
    }

    /// [`TapThread::feed`] when there is a thread, else `handle` as it is.
    pub fn feed_opt(t: Option<&Self>, handle: Option<RecorderHandle>) -> Option<RecorderHandle> {
        match t {
            Some(t) => Some(t.feed(handle)),
            None => handle,
        }
    }

    /// Stops the thread (it drains what is left first) and returns its counts and the
    /// records the tap dropped.
    pub fn finish(mut self) -> (C, u64) {
        self.stop.store(true, Ordering::Release);
        let counts = self
            .thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default();
        (counts, self.tap.dropped())
    }
}

impl<C> Drop for TapThread<C> {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join(); // its counts are only reported through `finish`
        }
    }
}
