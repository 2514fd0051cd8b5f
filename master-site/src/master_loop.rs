//! The master's real-time loop (DESIGN.md, "Runtime", master tick). Each tick, on an absolute
//! deadline ([`Ticker`]):
//!
//! 1. sample the master device (position, velocity, hand force) — after deadlines the host
//!    made the loop skip, the device first `elapse`s them with its force held;
//! 2. take the newest slave state from its slot; a new echo closes a round trip ([`RttRing`]);
//! 3. let the [`Supervisor`] decide the mode (stale state, peer gone, the master device not
//!    ready — its enable released, silent, faulted — → fade; re-arm → reset and engage);
//! 4. step the controller of each axis (or fade the held feedback; after k skipped deadlines
//!    it first catches up k steps on its held inputs, see `MasterLoop::catch_up`), limit both actuator forces
//!    in magnitude and rate ([`ForceLimiter`]), and watch the engaged loop for divergence
//!    ([`DivergenceDetector`]: a trip fades out, disengages the slave and stops the run);
//! 5. publish the `SlaveCommand` (sequence number = tick number + 1, send time), then apply
//!    `f_ma` to the device for the period;
//! 6. publish and record the `MasterState`.
//!
//! After start-up nothing here allocates, locks or blocks on I/O: the slot, the peer flag and
//! the recorder are lock-free, and publishers use `CongestionControl::Drop`.
//!
//! The scenario (the operator's script) starts at the first engage, so the run's first seconds
//! spent waiting for the slave do not eat into it; the run ends `duration_s` of scenario time
//! later, or on a stop request. Stopping is clean: feedback fades out while Disengage commands
//! go to the slave, then a closing event carries the loop's counts into the recording.

use std::time::Duration;

use anyhow::{bail, Result};
use serde::Serialize;
use teleop_protocol::recorder::RecorderHandle;
use teleop_protocol::{
    Axes, CommandMode, EventKind, FaultCode, MasterMode, MasterState, SessionName, SlaveCommand,
    MAX_AXES,
};
use teleop_site::device_port::DeviceCondition;
use teleop_site::events::EventSink;
use teleop_site::playout::{Playout, PlayoutSummary};
use teleop_site::{clock, Shutdown, Ticker};

use crate::controller::ControllerBank;
use crate::device::{MasterDevice, MasterSample};
use crate::divergence::{Divergence, DivergenceConfig, DivergenceDetector};
use crate::io::MasterIo;
use crate::rtt::RttRing;
use crate::safety::{ForceLimiter, Health, LimitHits, SafetyConfig, Supervisor, Transition};
use crate::stats::{Histogram, Quantiles};
use crate::status::Status;

/// Settings of the loop.
#[derive(Clone, Debug)]
pub struct LoopConfig {
    /// Session name (in every message).
    pub session: SessionName,
    /// Control period.
    pub period: Duration,
    /// Safety settings.
    pub safety: SafetyConfig,
    /// Magnitude limit of both actuator forces, N.
    pub force_limit_n: f64,
    /// Rate limit of both actuator forces, N/s.
    pub rate_limit_n_per_s: f64,
    /// Scenario time to run after the first engage, s (`None`: until stopped).
    pub duration_s: Option<f64>,
    /// Longest wait for the first engage; then the run fails.
    pub engage_wait: Duration,
    /// Ticks of Disengage sent after the fade when stopping.
    pub stop_ticks: u32,
    /// Thresholds of the divergence detector.
    pub divergence: DivergenceConfig,
    /// `--playout-ms` as ns (None: the newest slave state each tick).
    pub playout_margin_ns: Option<u64>,
    /// Catch-up stepping (see the module documentation); off with `--no-catch-up`.
    pub catch_up: bool,
}

/// Counts of limit hits per actuator.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct LimitCounts {
    /// Ticks where f_ma hit its force limit.
    pub f_ma_force: u64,
    /// Ticks where f_ma hit its rate limit.
    pub f_ma_rate: u64,
    /// Ticks where f_sa hit its force limit.
    pub f_sa_force: u64,
    /// Ticks where f_sa hit its rate limit.
    pub f_sa_rate: u64,
}

/// What a run did: printed as JSON at exit.
#[derive(Clone, Debug, Default, Serialize)]
pub struct LoopSummary {
    /// Ticks run.
    pub ticks: u64,
    /// Commands published.
    pub commands_sent: u64,
    /// Of those, `Engage` commands: what an engaged slave is to apply, one per tick.
    pub engage_commands_sent: u64,
    /// Commands whose publication failed.
    pub commands_failed: u64,
    /// Slave states accepted by the subscriber.
    pub states_received: u64,
    /// Slave states rejected, by reason.
    pub states_rejected: std::collections::BTreeMap<String, u64>,
    /// Round-trip times, ms.
    pub rtt_ms: Quantiles,
    /// Loop periods, µs.
    pub loop_period_us: Quantiles,
    /// |period − Ts|, µs (the jitter).
    pub loop_period_error_us: Quantiles,
    /// Deadlines missed (see `teleop_site::ticker`).
    pub deadline_misses: u64,
    /// Of those, the ones missed while the loop's thread was kept from running (the
    /// machine's, not the loop's work; see `teleop_site::ticker`).
    pub deadline_misses_not_running: u64,
    /// Deadlines that never got a tick (the loop ran late past them).
    pub deadlines_skipped: u64,
    /// Of those, the ones skipped while the loop's thread was kept from running.
    pub deadlines_skipped_not_running: u64,
    /// Extra controller steps taken to catch up with skipped deadlines (per axis).
    pub catch_up_steps: u64,
    /// Ticks after a gap longer than [`MAX_CATCH_UP_STEPS`] periods: caught up only that far.
    pub catch_up_gaps: u64,
    /// Times the loop engaged.
    pub engagements: u64,
    /// Times it left Engaged for a fault.
    pub faults: u64,
    /// Of those, the master device's (silent, faulted, outside its workspace).
    pub device_faults: u64,
    /// Times the operator released the master device's enable while engaged (not faults).
    pub enable_releases: u64,
    /// The device link's counts (`--device udp`; null for the simulated device).
    pub device_link: Option<teleop_site::device_udp::DeviceLinkCounts>,
    /// Times the slave's liveliness token disappeared.
    pub peer_disappearances: u64,
    /// Times the divergence detector tripped (0 or 1: a trip stops the run).
    pub divergence_trips: u64,
    /// What tripped it, if it tripped.
    pub divergence: Option<Divergence>,
    /// Limit hits.
    pub limit_hits: LimitCounts,
    /// Scenario time run, s.
    pub scenario_time_s: f64,
    /// Why the loop ended: `duration`, `stop request`, `divergence`.
    pub stopped_by: String,
    /// The playout buffer's counts (`--playout-ms`; null when off).
    pub playout: Option<PlayoutSummary>,
}

/// Most controller steps one tick takes to catch up with skipped deadlines: 20 periods (20 ms
/// at 1 kHz, 2 µs of stepping at ~100 ns a step). A longer gap is beyond what holding the
/// inputs approximates — the slave's state is then near the master's 50 ms stale limit — so
/// it is caught up only this far, counted (`catch_up_gaps`) and logged.
pub const MAX_CATCH_UP_STEPS: u64 = 20;

/// Shortest time between two events about the master device's condition, ns (100 ms).
pub const DEVICE_EVENT_INTERVAL_NS: u64 = 100_000_000;

/// Per-axis working values, allocated once.
struct AxisState {
    sample: MasterSample,
    /// The controller's inputs at the last tick it stepped (held over skipped deadlines).
    last_inputs: Option<(MasterSample, f64, f64)>,
    f_ma_hold: f64,
    f_ma: f64,
    f_sa: f64,
    lim_ma: ForceLimiter,
    lim_sa: ForceLimiter,
}

/// The loop and its working state.
pub struct MasterLoop<'a> {
    cfg: LoopConfig,
    io: &'a mut MasterIo,
    device: &'a mut dyn MasterDevice,
    bank: &'a mut ControllerBank,
    recorder: Option<RecorderHandle>,
    events: EventSink,
    status: std::sync::Arc<Status>,
    axes: Vec<AxisState>,
    f_ma_buf: [f64; MAX_AXES],
    supervisor: Supervisor,
    detector: DivergenceDetector,
    n_p: f64,
    tripped: Option<Divergence>,
    ring: RttRing,
    rtt: Histogram,
    period: Histogram,
    period_error: Histogram,
    last_version: u64,
    playout: Option<Playout<crate::io::Received>>,
    current: Option<crate::io::Received>,
    last_wake_ns: u64,
    summary: LoopSummary,
    started: bool,
    /// The master device's condition last logged, and when (see `watch_device`).
    device_condition: DeviceCondition,
    device_event_ns: u64,
}

impl std::fmt::Debug for MasterLoop<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MasterLoop")
            .field("cfg", &self.cfg)
            .finish_non_exhaustive()
    }
}

fn axes_of(values: impl Iterator<Item = f64>, n: usize) -> Result<Axes> {
    let mut a = Axes::zeros(n)?;
    for (dst, v) in a.as_mut_slice().iter_mut().zip(values) {
        *dst = v;
    }
    Ok(a)
}

impl<'a> MasterLoop<'a> {
    /// Prepares a loop (allocates everything it needs).
    pub fn new(
        cfg: LoopConfig,
        io: &'a mut MasterIo,
        device: &'a mut dyn MasterDevice,
        bank: &'a mut ControllerBank,
        recorder: Option<RecorderHandle>,
        events: EventSink,
        status: std::sync::Arc<Status>,
    ) -> Result<Self> {
        let n = device.axes();
        if n != bank.axes() || n == 0 || n > MAX_AXES {
            bail!(
                "the device has {n} axes but the controller bank {}",
                bank.axes()
            );
        }
        let ts_s = cfg.period.as_secs_f64();
        let axes = (0..n)
            .map(|_| AxisState {
                sample: MasterSample::default(),
                last_inputs: None,
                f_ma_hold: 0.0,
                f_ma: 0.0,
                f_sa: 0.0,
                lim_ma: ForceLimiter::new(cfg.force_limit_n, cfg.rate_limit_n_per_s, ts_s),
                lim_sa: ForceLimiter::new(cfg.force_limit_n, cfg.rate_limit_n_per_s, ts_s),
            })
            .collect();
        let playout = cfg
            .playout_margin_ns
            .map(|m| Playout::for_period(m, cfg.period.as_nanos() as u64));
        Ok(Self {
            supervisor: Supervisor::new(cfg.safety),
            detector: DivergenceDetector::new(cfg.divergence, ts_s),
            n_p: bank.info().n_p,
            tripped: None,
            cfg,
            io,
            device,
            bank,
            recorder,
            events,
            status,
            axes,
            f_ma_buf: [0.0; MAX_AXES],
            ring: RttRing::new(),
            rtt: Histogram::new(),
            period: Histogram::new(),
            period_error: Histogram::new(),
            last_version: 0,
            playout,
            current: None,
            last_wake_ns: 0,
            summary: LoopSummary::default(),
            started: false,
            device_condition: DeviceCondition::Ready,
            device_event_ns: 0,
        })
    }

    fn on_transition(&mut self, t: &Transition) {
        // A transition caused by a fault carries the fault code (see `Event::fault`); the
        // event logger thread prints and publishes it, the recorder records it.
        self.events.emit(
            clock::now_ns(),
            EventKind::Transition,
            t.fault,
            format_args!("{:?} -> {:?}: {}", t.from, t.to, t.reason),
        );
        if t.to == MasterMode::Engaged && !self.started {
            self.started = true;
            self.device.start();
        }
    }

    /// Logs the master device's condition when it changes (the enable pressed or released,
    /// the device gone silent or back): what an operator needs to see when the loop does not
    /// engage. At most one event per [`DEVICE_EVENT_INTERVAL_NS`], so a device flickering at
    /// the timeout cannot flood the log; a change inside that interval is logged at its end if
    /// it still holds.
    fn watch_device(&mut self, now_ns: u64) {
        let c = self.device.condition();
        if c == self.device_condition
            || now_ns.saturating_sub(self.device_event_ns) < DEVICE_EVENT_INTERVAL_NS
        {
            return;
        }
        self.device_condition = c;
        self.device_event_ns = now_ns;
        let (kind, fault) = (EventKind::Warning, FaultCode::None);
        if let Some(why) = c.why() {
            let text = format_args!("master device not ready: {why}");
            self.events.emit(now_ns, kind, fault, text);
        } else {
            let text = format_args!("master device ready");
            self.events.emit(now_ns, kind, fault, text);
        }
    }

    /// The newest slave state and the health the supervisor needs.
    /// With `--playout-ms`, the state is the newest the playout buffer released (held
    /// between releases); the round trip is still closed at each state's arrival.
    fn take_state(&mut self, now_ns: u64) -> (Option<crate::io::Received>, Health, Option<f64>) {
        let mut rtt_ms = None;
        let received = match (&mut self.playout, &self.io.state_feed) {
            (Some(buffer), Some(feed)) => {
                let (ring, rtt) = (&mut self.ring, &mut self.rtt);
                buffer.drain(feed, |s| {
                    let closed = close_round_trip(ring, rtt, &s.value);
                    rtt_ms = closed.or(rtt_ms);
                });
                if let Some(s) = buffer.release(now_ns) {
                    self.current = Some(s.value);
                }
                self.current
            }
            _ => {
                let newest = self.io.state_slot.load();
                if let Some((r, version)) = newest {
                    if version != self.last_version {
                        self.last_version = version;
                        rtt_ms = close_round_trip(&mut self.ring, &mut self.rtt, &r);
                    }
                }
                newest.map(|(r, _)| r)
            }
        };
        let health = Health {
            peer_alive: self.io.peer.peer_alive(),
            state_age_ns: received.map(|r| now_ns.saturating_sub(r.recv_ns)),
            slave_mode: received.map(|r| r.state.mode),
            slave_fault: received.map_or(FaultCode::None, |r| r.state.fault),
            device: self.device.condition(),
        };
        (received, health, rtt_ms)
    }

    fn share_status(&self, rtt_ms: Option<f64>) {
        let first = self.axes.first();
        self.status.update(
            self.supervisor.mode(),
            self.device.scenario_time_s(),
            first.map_or(0.0, |a| a.sample.x_m),
            first.map_or(0.0, |a| a.f_ma),
            rtt_ms,
            self.io
                .state_counters
                .accepted
                .load(std::sync::atomic::Ordering::Relaxed),
            self.summary.deadline_misses,
        );
    }

    fn control(
        &mut self,
        run: bool,
        reset: bool,
        gain: f64,
        received: Option<crate::io::Received>,
        skipped: u64,
    ) -> Result<()> {
        if reset {
            self.bank.reset();
            self.detector.reset();
            for ax in &mut self.axes {
                ax.last_inputs = None;
            }
        }
        if run && self.cfg.catch_up && skipped > 0 {
            self.catch_up(skipped)?;
        }
        // The slew limits are rates: a tick after skipped deadlines comes that much later.
        let periods = skipped + 1;
        for (i, ax) in self.axes.iter_mut().enumerate() {
            let (x_s, f_e) = received.map_or((0.0, 0.0), |r| {
                (
                    r.state.x_s.as_slice().get(i).copied().unwrap_or(0.0),
                    r.state.f_e.as_slice().get(i).copied().unwrap_or(0.0),
                )
            });
            let (f_ma_want, f_sa_want) = if run {
                let (f_ma, f_sa) = self.bank.step(i, &ax.sample, x_s, f_e)?;
                ax.f_ma_hold = f_ma;
                ax.last_inputs = Some((ax.sample, x_s, f_e));
                (f_ma, f_sa)
            } else {
                ax.last_inputs = None;
                (ax.f_ma_hold * gain, 0.0)
            };
            let (f_ma, h_ma) = ax.lim_ma.apply_after(f_ma_want, periods);
            let (f_sa, h_sa) = ax.lim_sa.apply_after(f_sa_want, periods);
            count_hits(&mut self.summary.limit_hits, h_ma, h_sa);
            // The device's own limit (a device TOML's force_limit_n), so that what is recorded
            // and published is what the device is sent.
            ax.f_ma = self.device.limit_n(i, f_ma);
            ax.f_sa = f_sa;
            if run {
                let saturated = h_ma.force || h_sa.force;
                let trip = self
                    .detector
                    .axis(i, ax.sample.x_m, self.n_p * x_s, saturated);
                if self.tripped.is_none() {
                    self.tripped = trip;
                }
            }
        }
        if run && self.tripped.is_none() {
            self.tripped = self.detector.end_tick();
        }
        Ok(())
    }

    /// Catch-up: `skipped` deadlines passed without a tick, so the controller — a difference
    /// equation at `Ts` — steps once for each of them before this tick's step, with the inputs
    /// of its last step held (a zero-order hold of the measurements: the only causal choice,
    /// and the one the actuators make too; extrapolating would amplify the sensors' noise).
    /// The outputs of these steps are discarded: the actuators held their force through the
    /// gap. Without it the controller's time falls behind wall time by every skipped period,
    /// a time-varying delay its design does not cover (issue 18).
    fn catch_up(&mut self, skipped: u64) -> Result<()> {
        let steps = skipped.min(MAX_CATCH_UP_STEPS);
        if skipped > MAX_CATCH_UP_STEPS {
            self.summary.catch_up_gaps += 1;
            self.events.emit(
                clock::now_ns(),
                EventKind::Warning,
                FaultCode::None,
                format_args!(
                    "the loop did not run for {skipped} periods: caught up {steps} controller \
                     steps (the limit); the controller's time is {} periods behind",
                    skipped - steps
                ),
            );
        }
        let mut stepped = false;
        for (i, ax) in self.axes.iter().enumerate() {
            let Some((sample, x_s, f_e)) = ax.last_inputs else {
                continue;
            };
            for _ in 0..steps {
                self.bank.step(i, &sample, x_s, f_e)?;
            }
            stepped = true;
        }
        if stepped {
            self.summary.catch_up_steps += steps;
        }
        Ok(())
    }

    /// A divergence trip: fade out with fault `Divergence` (the slave is sent Disengage from
    /// the next tick), record it loudly, and never re-engage; the run then stops.
    fn on_divergence(&mut self, d: Divergence, now_ns: u64) {
        if self.summary.divergence_trips > 0 {
            return;
        }
        if let Some(t) = self.supervisor.diverge(now_ns, "the closed loop diverged") {
            self.on_transition(&t);
        }
        self.summary.divergence_trips += 1;
        self.summary.divergence = Some(d);
        self.events.emit(
            now_ns,
            EventKind::Fault,
            FaultCode::Divergence,
            format_args!(
                "DIVERGENCE: {d}; fading out, disengaging the slave and stopping (no re-engage)"
            ),
        );
    }

    fn publish(
        &mut self,
        seq: u64,
        wake_ns: u64,
        mode: MasterMode,
        command: CommandMode,
        received: Option<crate::io::Received>,
    ) -> Result<()> {
        let n = self.axes.len();
        let send_ns = clock::now_ns();
        let cmd = SlaveCommand {
            session: self.cfg.session,
            seq,
            send_time_ns: send_ns,
            mode: command,
            f_sa: axes_of(self.axes.iter().map(|a| a.f_sa), n)?,
        };
        self.ring.sent(seq, send_ns);
        match self.io.cmd.put(&cmd) {
            Ok(()) => {
                self.summary.commands_sent += 1;
                self.summary.engage_commands_sent += u64::from(command == CommandMode::Engage);
            }
            Err(_) => self.summary.commands_failed += 1,
        }
        if let Some(r) = &self.recorder {
            r.push(send_ns, cmd);
        }
        let state = MasterState {
            session: self.cfg.session,
            seq,
            master_time_ns: wake_ns,
            x_m: axes_of(self.axes.iter().map(|a| a.sample.x_m), n)?,
            f_h: axes_of(self.axes.iter().map(|a| a.sample.f_h), n)?,
            f_ma: axes_of(self.axes.iter().map(|a| a.f_ma), n)?,
            mode,
            slave_state: received.map(|r| r.state),
            slave_state_age_ns: received.map_or(0, |r| wake_ns.saturating_sub(r.recv_ns)),
        };
        let _ = self.io.master.put(&state);
        if let Some(r) = &self.recorder {
            r.push(wake_ns, state);
        }
        Ok(())
    }

    /// Runs until the scenario's duration, a stop request, or a failure.
    pub fn run(mut self, shutdown: &Shutdown) -> Result<LoopSummary> {
        clock::init();
        let mut ticker = Ticker::new(self.cfg.period);
        let started_at = clock::now_ns();
        let mut stop_tick: Option<u64> = None;
        let period_ns = u64::try_from(self.cfg.period.as_nanos()).unwrap_or(u64::MAX);
        loop {
            let tick = ticker.wait();
            let wake_ns = clock::instant_ns(tick.woke_at);
            if self.last_wake_ns != 0 {
                let p = wake_ns.saturating_sub(self.last_wake_ns);
                self.period.record(p);
                self.period_error.record(p.abs_diff(period_ns));
            }
            self.last_wake_ns = wake_ns;
            self.summary.deadline_misses += tick.missed;
            self.summary.ticks += 1;
            let seq = tick.index + 1;
            // Deadlines that got no tick: the device held its force through them.
            let skipped = tick.missed.saturating_sub(1);
            if skipped > 0 {
                self.device
                    .elapse(u32::try_from(skipped).unwrap_or(u32::MAX))?;
            }

            self.device.read_into(&mut self.axes)?;
            self.watch_device(wake_ns);
            let (received, health, rtt_ms) = self.take_state(wake_ns);
            let decision = self.supervisor.tick(&health, wake_ns);
            if let Some(t) = decision.transition {
                self.on_transition(&t);
            }
            self.control(
                decision.run_controller,
                decision.reset_controller,
                decision.feedback_gain,
                received,
                skipped,
            )?;
            if let Some(d) = self.tripped.take() {
                self.on_divergence(d, wake_ns);
            }
            self.publish(seq, wake_ns, decision.mode, decision.command, received)?;
            for (dst, a) in self.f_ma_buf.iter_mut().zip(&self.axes) {
                *dst = a.f_ma;
            }
            let active = matches!(decision.mode, MasterMode::Engaged | MasterMode::Fading);
            self.device
                .apply(&self.f_ma_buf[..self.axes.len()], active)?;

            self.share_status(rtt_ms);
            // Stopping: fade out, then a few Disengage ticks, then leave.
            if stop_tick.is_none() {
                let done = self.started
                    && self
                        .cfg
                        .duration_s
                        .is_some_and(|d| self.device.scenario_time_s() >= d);
                let requested = shutdown.requested();
                if self.begin_stop(done, requested, wake_ns) {
                    stop_tick = Some(tick.index);
                }
                let waited = Duration::from_nanos(wake_ns.saturating_sub(started_at));
                if !self.started && !requested && waited > self.cfg.engage_wait {
                    self.check_engage_wait(&health)?;
                }
            } else if matches!(self.supervisor.mode(), MasterMode::Safe | MasterMode::Idle)
                && stop_tick.is_some_and(|s| tick.index >= s + u64::from(self.cfg.stop_ticks))
            {
                break;
            }
        }
        Ok(self.finish(&ticker))
    }

    /// The first engage is overdue: an error saying why — unless the slave is usable and the
    /// loop only waits for the operator to press the master device's enable (waiting for a
    /// person is not a failure).
    fn check_engage_wait(&self, health: &Health) -> Result<()> {
        let slave_usable = self.supervisor.slave_healthy(health);
        let device = self.device.condition();
        if slave_usable && device == DeviceCondition::NotEnabled {
            return Ok(());
        }
        let session = self.cfg.session;
        let wait_s = self.cfg.engage_wait.as_secs_f64();
        if let Some(why) = device.why() {
            bail!("the master device is not ready after {wait_s:.1} s: {why}");
        }
        if slave_usable {
            bail!(
                "the slave's states arrive but it did not become engageable within {wait_s:.1} s \
                 (mode {:?}, fault {:?}; see its events on teleop/{session}/events)",
                health.slave_mode,
                health.slave_fault
            );
        }
        bail!(
            "no usable state from the slave on teleop/{session}/state within {wait_s:.1} s \
             (slave liveliness token {}): is slave-site running with --session {session} and \
             are the endpoints right?",
            if health.peer_alive {
                "present"
            } else {
                "absent"
            }
        );
    }

    /// Starts stopping when the scenario is `done`, a stop was `requested` or the loop
    /// diverged: the reason goes into the summary, an engaged loop fades out. Whether it
    /// started.
    fn begin_stop(&mut self, done: bool, requested: bool, now_ns: u64) -> bool {
        let diverged = self.summary.divergence_trips > 0;
        if !(done || requested || diverged) {
            return false;
        }
        self.summary.stopped_by = if diverged {
            "divergence"
        } else if done {
            "duration"
        } else {
            "stop request"
        }
        .into();
        if let Some(t) = self.supervisor.stop(now_ns) {
            self.on_transition(&t);
        }
        true
    }

    fn finish(mut self, ticker: &Ticker) -> LoopSummary {
        let c = &self.io.state_counters;
        self.summary.states_received = c.accepted.load(std::sync::atomic::Ordering::Relaxed);
        self.summary.states_rejected = c
            .rejected_by_reason()
            .into_iter()
            .map(|(k, v)| (k.to_owned(), v))
            .collect();
        self.summary.rtt_ms = self.rtt.quantiles().scaled(1e6);
        self.summary.loop_period_us = self.period.quantiles().scaled(1e3);
        self.summary.loop_period_error_us = self.period_error.quantiles().scaled(1e3);
        let stats = ticker.stats();
        self.summary.deadline_misses = stats.missed;
        self.summary.deadline_misses_not_running = stats.missed_not_running;
        self.summary.deadlines_skipped = stats.skipped;
        self.summary.deadlines_skipped_not_running = stats.skipped_not_running;
        self.summary.engagements = self.supervisor.engagements();
        self.summary.faults = self.supervisor.faults();
        self.summary.device_faults = self.supervisor.device_faults();
        self.summary.enable_releases = self.supervisor.releases();
        self.summary.device_link = self.device.link_counts();
        self.summary.peer_disappearances = self.io.peer.disappearances();
        self.summary.scenario_time_s = self.device.scenario_time_s();
        self.summary.playout = self.playout.as_ref().map(Playout::summary);
        self.events.emit(
            clock::now_ns(),
            EventKind::Transition,
            FaultCode::None,
            format_args!(
                "stopped ({}): ticks={} commands_sent={} states_received={} deadline_misses={} \
                 deadline_misses_not_running={} divergence_trips={}",
                self.summary.stopped_by,
                self.summary.ticks,
                self.summary.commands_sent,
                self.summary.states_received,
                self.summary.deadline_misses,
                self.summary.deadline_misses_not_running,
                self.summary.divergence_trips
            ),
        );
        self.summary
    }
}

/// A state arrived: the round trip it closes (the first echo of a command), recorded, in ms.
fn close_round_trip(
    ring: &mut RttRing,
    rtt: &mut Histogram,
    r: &crate::io::Received,
) -> Option<f64> {
    let rtt_ns = ring.echoed(r.state.applied_cmd_seq, r.recv_ns)?;
    rtt.record(rtt_ns);
    Some(rtt_ns as f64 * 1e-6)
}

fn count_hits(c: &mut LimitCounts, ma: LimitHits, sa: LimitHits) {
    c.f_ma_force += u64::from(ma.force);
    c.f_ma_rate += u64::from(ma.rate);
    c.f_sa_force += u64::from(sa.force);
    c.f_sa_rate += u64::from(sa.rate);
}

/// Reads the device into the per-axis states without a scratch allocation.
trait ReadInto {
    fn read_into(&mut self, axes: &mut [AxisState]) -> Result<()>;
}

impl ReadInto for &mut dyn MasterDevice {
    fn read_into(&mut self, axes: &mut [AxisState]) -> Result<()> {
        // Seeded with the last samples: a device with nothing new keeps them.
        let mut buf = [MasterSample::default(); MAX_AXES];
        let n = axes.len().min(MAX_AXES);
        for (b, a) in buf.iter_mut().zip(axes.iter()) {
            *b = a.sample;
        }
        self.read(&mut buf[..n])?;
        for (a, s) in axes.iter_mut().zip(&buf[..n]) {
            a.sample = *s;
        }
        Ok(())
    }
}
