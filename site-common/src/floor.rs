//! The machine's floor, measured beside a run (issue 16 §5): an idle loop on the sites' own
//! [`Ticker`] at the loop's period and real-time setup, doing nothing else, for as long as the
//! loop runs. Its deadline misses and period error are what this host gives a loop with no
//! work at this moment — on this VM 0.1 % misses when the host is quiet, 5–20 % when it
//! throttles — so a site's own figures can be stated as a ratio to it, which holds on any host.
//! What it measured is a [`LoopTiming`], the schema of the sites' own `loop_timing`.
//!
//! The probe costs a wake-up a period (a few µs of one CPU at 1 kHz) and competes with the
//! loops only for those microseconds; it is on in `master-site demo` and with `run
//! --floor-probe`.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use crate::error::{Result, SiteError};
use crate::realtime::{RtConfig, RtGuard};
use crate::ticker::{LoopTiming, Ticker};

/// An idle loop running beside a site's; see the module documentation.
#[derive(Debug)]
pub struct FloorProbe {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<LoopTiming>>,
}

impl FloorProbe {
    /// Starts the idle loop at `period` with the loop's real-time setup `realtime`.
    pub fn start(period: Duration, realtime: RtConfig) -> Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("floor-probe".into())
            .spawn(move || {
                let _rt = RtGuard::enter("floor probe", realtime);
                let mut ticker = Ticker::new(period);
                while !flag.load(Ordering::Relaxed) {
                    ticker.wait();
                }
                ticker.timing()
            })
            .map_err(|e| SiteError::config("--floor-probe", format!("starting its thread: {e}")))?;
        Ok(Self {
            stop,
            thread: Some(thread),
        })
    }

    /// Stops the idle loop and returns what it measured (`None` if its thread panicked).
    pub fn stop(mut self) -> Option<LoopTiming> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take()?.join().ok()
    }
}

impl Drop for FloorProbe {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join(); // dropped without a stop(): its figures are not wanted
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_idle_loop_ticks_until_stopped() {
        let started = std::time::Instant::now();
        let probe = FloorProbe::start(Duration::from_millis(1), RtConfig::NONE)
            .unwrap_or_else(|e| panic!("{e}"));
        std::thread::sleep(Duration::from_millis(200));
        let s = probe
            .stop()
            .unwrap_or_else(|| panic!("the probe's thread panicked"));
        let elapsed_ms = started.elapsed().as_millis() as u64;
        // A tick a period while it ran, none after the stop (a stalled host only lowers it).
        assert!(
            s.ticks >= 1 && s.ticks <= elapsed_ms + 1,
            "{} ticks in {elapsed_ms} ms",
            s.ticks
        );
        assert!(
            s.period_error_us.p99.is_finite() && s.nominal_period_us == 1000.0,
            "{s:?}"
        );
    }
}
