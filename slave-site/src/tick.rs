//! One period of the slave: the I/O around its pure core ([`crate::core::SlaveCore`]) — take
//! the newest rejection and command from the receive path (with `--playout-ms` the command is
//! the newest one the playout buffer releases), the peer's liveliness and the device's reading;
//! the core decides the actuator force; apply it; the core builds the state to publish; log
//! what it noted. [`SlaveLoop::step`] allocates nothing and takes no lock (a test checks it
//! with a counting allocator); `run` owns the timing and the publishing.
//!
//! **Time of a tick.** A tick's time is its deadline on the site clock: the nominal sample
//! instant of the discrete-time loop. The watchdog compares it with the commands' receipt
//! times, the ramp runs on it (so a 20 ms ramp at 1 ms ends exactly 20 ticks after the trip,
//! whatever the wake-up jitter), and the state is stamped with it. The recording's log time of
//! each state is the actual time it was sent, so the jitter stays visible there.

use teleop_protocol::{Axes, EventKind, FaultCode, SessionName, SlaveMode, SlaveState};
use teleop_site::events::EventSink;
use teleop_site::playout::{Playout, PlayoutSummary};
use teleop_site::PeerWatch;

use crate::core::{Cause, CoreParams, Note, SlaveCore, SlaveInput};
use crate::device::SlaveDevice;
use crate::inbox::{Inbox, Received, RejectionNote};
use crate::safety::{Safety, SafetyConfig, Transition};
use crate::validate::Rejection;

/// Name of a mode in the summary and the log.
pub fn mode_name(m: SlaveMode) -> &'static str {
    match m {
        SlaveMode::Idle => "idle",
        SlaveMode::Engaged => "engaged",
        SlaveMode::Safe => "safe",
    }
}

/// The fixed parameters of the loop.
#[derive(Clone, Copy, Debug)]
pub struct LoopParams {
    /// Session (stamped into each state).
    pub session: SessionName,
    /// Axes.
    pub axes: usize,
    /// Control period, s.
    pub ts_s: f64,
    /// Age limit of a command when taken, ns.
    pub max_age_ns: u64,
    /// `--playout-ms` as ns (None: the newest command each tick).
    pub playout_margin_ns: Option<u64>,
    /// Safety timing.
    pub safety: SafetyConfig,
}

/// The loop's state. See the module documentation.
#[derive(Debug)]
pub struct SlaveLoop<'a, D: SlaveDevice> {
    params: LoopParams,
    device: D,
    core: SlaveCore,
    inbox: &'a Inbox,
    events: &'a EventSink,
    peer: Option<&'a PeerWatch>,
    /// The playout buffer (`--playout-ms`), or latest-value without it: one delivery path.
    playout: Playout<Received>,
    rejection_version: u64,
    peer_losses: u64,
}

impl<'a, D: SlaveDevice> SlaveLoop<'a, D> {
    /// A loop in Idle with zero force.
    pub fn new(
        params: LoopParams,
        device: D,
        inbox: &'a Inbox,
        events: &'a EventSink,
        peer: Option<&'a PeerWatch>,
    ) -> Result<Self, teleop_protocol::ProtocolError> {
        let core = SlaveCore::new(CoreParams {
            session: params.session,
            axes: params.axes,
            max_age_ns: params.max_age_ns,
            safety: params.safety,
        })?;
        Ok(Self {
            params,
            device,
            core,
            inbox,
            events,
            peer,
            playout: params.playout_margin_ns.map_or_else(Playout::latest, |m| {
                Playout::for_period(m, (params.ts_s * 1e9).round() as u64)
            }),
            rejection_version: 0,
            peer_losses: peer.map_or(0, PeerWatch::disappearances),
        })
    }

    /// The playout buffer's margin and counts (None without `--playout-ms`).
    pub fn playout(&self) -> Option<PlayoutSummary> {
        self.playout.buffer_summary()
    }

    /// The device (for the summary).
    pub fn device(&self) -> &D {
        &self.device
    }

    /// The mode machine (for the summary).
    pub fn safety(&self) -> &Safety {
        self.core.safety()
    }

    /// One period: tick `index` of the grid, whose deadline is site time `now_ns`. Returns the
    /// state to publish. The I/O around the core: the receive path's command and rejection,
    /// the peer watch, the device's reading and actuation, the events.
    pub fn step(&mut self, index: u64, now_ns: u64) -> SlaveState {
        let input = SlaveInput {
            now_ns,
            command: self.next_command(now_ns),
            rejection: self.new_rejection(),
            peer_lost: self.peer_lost(),
            reading: self.device.sample(index as f64 * self.params.ts_s),
        };
        let force = self.core.step(&input);
        let applied = self.device.actuate(&force);
        let state = self.core.finish(now_ns, applied);
        self.log(now_ns);
        state
    }

    /// The command to take at `now`: the newest one received, or with `--playout-ms` the
    /// newest one the playout buffer releases; None when there is nothing new.
    fn next_command(&mut self, now: u64) -> Option<Received> {
        self.playout.drain(&self.inbox.feed, |_| {});
        self.playout
            .release(teleop_site::clock::LocalNs(now))
            .map(|s| s.value)
    }

    /// The newest rejection, if it is one the loop has not taken.
    fn new_rejection(&mut self) -> Option<RejectionNote> {
        let (r, version) = self
            .inbox
            .rejection
            .load()
            .filter(|(_, v)| *v != self.rejection_version)?;
        self.rejection_version = version;
        Some(r)
    }

    /// Whether the master's token disappeared since the last tick.
    fn peer_lost(&mut self) -> bool {
        let Some(peer) = self.peer else { return false };
        let losses = peer.disappearances();
        let lost = losses != self.peer_losses;
        self.peer_losses = losses;
        lost
    }

    /// The core's notes of this tick as events (and a too-old command counted).
    fn log(&self, now: u64) {
        for note in self.core.notes().iter() {
            match note {
                Note::Transition(t, cause) => self.transition(now, t, cause),
                Note::TooOld { seq, age_ns } => {
                    self.inbox.count(Rejection::TooOld);
                    self.events.emit(
                        now,
                        EventKind::Warning,
                        Rejection::TooOld.fault(),
                        format_args!(
                            "rejected command (seq {seq}): too_old: {:.3} ms since receipt",
                            age_ns as f64 / 1e6
                        ),
                    );
                }
            }
        }
    }

    /// Records a transition as an event.
    fn transition(&self, now: u64, t: Transition, cause: Cause) {
        let kind = if t.fault == FaultCode::None {
            EventKind::Transition
        } else {
            EventKind::Fault
        };
        let (from, to) = (mode_name(t.from), mode_name(t.to));
        let e = |c: std::fmt::Arguments<'_>| {
            self.events
                .emit(now, kind, t.fault, format_args!("{from} -> {to}: {c}"));
        };
        match cause {
            Cause::Watchdog { ms } => e(format_args!("watchdog: no valid command for {ms} ms")),
            Cause::PeerLost => e(format_args!("the master's liveliness token disappeared")),
            Cause::Invalid(r) => e(format_args!("invalid command: {}", r.name())),
            Cause::Command { seq } => e(format_args!("command seq {seq}")),
            Cause::Device(m) => e(format_args!("device: {m}")),
        }
    }

    /// Leaves the actuator at zero force (at the end of a run).
    pub fn stop(&mut self) {
        if let Ok(zeros) = Axes::zeros(self.params.axes) {
            let _ = self.device.actuate(&zeros); // the run is over: a device error here has no one to tell
        }
    }
}
