//! Outage windows: scheduled ones (seconds since start, from the config) and a manual switch
//! (the control port's `outage on` / `outage off`). The link is down while either says so;
//! `outage off` clears only the manual switch.
//!
//! What "down" means is the proxies' business: UDP drops every datagram that arrives, or falls
//! due, while the link is down; TCP holds its data (`stall`) or cuts its connections
//! (`reset`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use super::clock::sleep_until;
use super::config::OutageWindow;
use super::queue::IDLE_POLL;

/// How often a thread held by a manual outage checks whether it has ended.
const MANUAL_POLL: Duration = Duration::from_micros(500);

/// The link's up/down state.
#[derive(Debug)]
pub struct Outage {
    started: Instant,
    windows: Vec<(Instant, Instant)>,
    manual: AtomicBool,
}

impl Outage {
    /// Scheduled windows counted from `started`.
    pub fn new(started: Instant, windows: &[OutageWindow]) -> Self {
        let windows = windows
            .iter()
            .map(|w| (started + w.start, started + w.start + w.duration))
            .collect();
        Self {
            started,
            windows,
            manual: AtomicBool::new(false),
        }
    }

    /// When the emulator started.
    pub fn started(&self) -> Instant {
        self.started
    }

    /// Turns the manual outage on or off.
    pub fn set_manual(&self, down: bool) {
        self.manual.store(down, Ordering::SeqCst);
    }

    /// Whether the manual outage is on.
    pub fn manual(&self) -> bool {
        self.manual.load(Ordering::SeqCst)
    }

    /// Whether the link is down at `now`.
    pub fn is_down(&self, now: Instant) -> bool {
        self.manual() || self.windows.iter().any(|&(a, b)| a <= now && now < b)
    }

    /// The end of the scheduled outage covering `now` (overlapping windows chained), if any.
    pub fn scheduled_end(&self, now: Instant) -> Option<Instant> {
        let mut end = None;
        let mut t = now;
        while let Some(&(_, b)) = self.windows.iter().find(|&&(a, b)| a <= t && t < b) {
            end = Some(b);
            t = b;
        }
        end
    }

    /// Blocks while the link is down; `false` if `stop()` turned true first.
    pub fn wait_until_up(&self, stop: &dyn Fn() -> bool) -> bool {
        loop {
            if stop() {
                return false;
            }
            let now = Instant::now();
            if !self.is_down(now) {
                return true;
            }
            match self.scheduled_end(now) {
                // Sleep precisely to the scheduled end (the hybrid sleep), re-checking the
                // stop condition now and then.
                Some(end) if !self.manual() => sleep_until(end.min(now + IDLE_POLL)),
                _ => thread::sleep(MANUAL_POLL),
            }
        }
    }
}
