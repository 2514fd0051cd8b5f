//! One period of the slave: take the newest rejection and command (in arrival order; with
//! `--playout-ms` the command is the newest one the playout buffer releases), check
//! the peer and the watchdog, sample the device, compute and apply the actuator force, and
//! build the state to publish. [`SlaveLoop::step`] allocates nothing, takes no lock and does no
//! I/O (a test checks it with a counting allocator); `run` owns the timing and the publishing.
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

use crate::device::{SlaveDevice, SlaveReading};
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
    safety: Safety,
    inbox: &'a Inbox,
    events: &'a EventSink,
    peer: Option<&'a PeerWatch>,
    /// The playout buffer (`--playout-ms`), or latest-value without it: one delivery path.
    playout: Playout<Received>,
    rejection_version: u64,
    peer_losses: u64,
    seq: u64,
    force: Axes,
    reading: SlaveReading,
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
        let zeros = Axes::zeros(params.axes)?;
        Ok(Self {
            params,
            device,
            safety: Safety::new(params.safety, params.axes),
            inbox,
            events,
            peer,
            playout: params.playout_margin_ns.map_or_else(Playout::latest, |m| {
                Playout::for_period(m, (params.ts_s * 1e9).round() as u64)
            }),
            rejection_version: 0,
            peer_losses: peer.map_or(0, PeerWatch::disappearances),
            seq: 0,
            force: zeros,
            reading: SlaveReading {
                x_s: zeros,
                v_s: zeros,
                f_e: zeros,
            },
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
        &self.safety
    }

    /// One period: tick `index` of the grid, whose deadline is site time `now_ns`. Returns the
    /// state to publish.
    pub fn step(&mut self, index: u64, now_ns: u64) -> SlaveState {
        self.take_inputs(now_ns);
        if let Some(t) = self.safety.check_watchdog(now_ns) {
            let ms = self.params.safety.watchdog_ns as f64 / 1e6;
            self.note(
                now_ns,
                t,
                format_args!("watchdog: no valid command for {ms} ms"),
            );
        }
        let t_s = index as f64 * self.params.ts_s;
        match self.device.sample(t_s) {
            Ok(r) => self.reading = r,
            Err(e) => self.device_fault(now_ns, e.message),
        }
        self.safety.output(now_ns, &mut self.force);
        let applied = match self.device.actuate(&self.force) {
            Ok(a) => a,
            Err(e) => {
                self.device_fault(now_ns, e.message);
                self.force
            }
        };
        self.seq += 1;
        SlaveState {
            session: self.params.session,
            seq: self.seq,
            slave_time_ns: now_ns,
            applied_cmd_seq: self.safety.applied_seq(),
            x_s: self.reading.x_s,
            v_s: self.reading.v_s,
            f_e: self.reading.f_e,
            f_sa_applied: applied,
            mode: self.safety.mode(),
            fault: self.safety.fault(),
        }
    }

    /// The newest rejection and the newest valid command, in their order of arrival; and the
    /// peer's liveliness.
    fn take_inputs(&mut self, now: u64) {
        let cmd = self.next_command(now);
        let rej = self
            .inbox
            .rejection
            .load()
            .filter(|(_, v)| *v != self.rejection_version);
        let rejection_first = match (&cmd, &rej) {
            (Some(c), Some((r, _))) => r.arrival < c.arrival,
            _ => true,
        };
        if rejection_first {
            self.take_rejection(now, rej);
            self.take_command(now, cmd);
        } else {
            self.take_command(now, cmd);
            self.take_rejection(now, rej);
        }
        self.check_peer(now);
    }

    /// The command to take at `now`: the newest one received, or with `--playout-ms` the
    /// newest one the playout buffer releases; None when there is nothing new.
    fn next_command(&mut self, now: u64) -> Option<Received> {
        self.playout.drain(&self.inbox.feed, |_| {});
        self.playout
            .release(teleop_site::clock::LocalNs(now))
            .map(|s| s.value)
    }

    fn check_peer(&mut self, now: u64) {
        let Some(peer) = self.peer else { return };
        let losses = peer.disappearances();
        if losses == self.peer_losses {
            return;
        }
        self.peer_losses = losses;
        if self.safety.mode() == SlaveMode::Engaged {
            if let Some(t) = self.safety.on_fault(FaultCode::PeerLost, now) {
                self.note(
                    now,
                    t,
                    format_args!("the master's liveliness token disappeared"),
                );
            }
        }
    }

    fn take_rejection(&mut self, now: u64, rej: Option<(RejectionNote, u64)>) {
        let Some((r, version)) = rej else { return };
        self.rejection_version = version;
        if let Some(t) = self.safety.on_fault(r.reason.fault(), now) {
            self.note(now, t, format_args!("invalid command: {}", r.reason.name()));
        }
    }

    fn take_command(&mut self, now: u64, cmd: Option<Received>) {
        let Some(rc) = cmd else { return };
        let age_ns = now.saturating_sub(rc.received_ns);
        if age_ns > self.params.max_age_ns {
            self.inbox.count(Rejection::TooOld);
            self.events.emit(
                now,
                EventKind::Warning,
                Rejection::TooOld.fault(),
                format_args!(
                    "rejected command (seq {}): too_old: {:.3} ms since receipt",
                    rc.msg.seq,
                    age_ns as f64 / 1e6
                ),
            );
            if let Some(t) = self.safety.on_fault(Rejection::TooOld.fault(), now) {
                self.note(now, t, format_args!("invalid command: too_old"));
            }
            return;
        }
        if let Some(t) = self.safety.on_command(&rc.msg, rc.received_ns, now) {
            self.note(now, t, format_args!("command seq {}", rc.msg.seq));
        }
    }

    fn device_fault(&mut self, now: u64, message: &'static str) {
        if let Some(t) = self.safety.on_fault(FaultCode::Device, now) {
            self.note(now, t, format_args!("device: {message}"));
        }
    }

    /// Records a transition as an event.
    fn note(&self, now: u64, t: Transition, cause: std::fmt::Arguments<'_>) {
        let kind = if t.fault == FaultCode::None {
            EventKind::Transition
        } else {
            EventKind::Fault
        };
        self.events.emit(
            now,
            kind,
            t.fault,
            format_args!("{} -> {}: {cause}", mode_name(t.from), mode_name(t.to)),
        );
    }

    /// Leaves the actuator at zero force (at the end of a run).
    pub fn stop(&mut self) {
        if let Ok(zeros) = Axes::zeros(self.params.axes) {
            let _ = self.device.actuate(&zeros); // the run is over: a device error here has no one to tell
        }
    }
}
