//! The master's real-time loop (DESIGN.md, "Runtime", master tick): the I/O around the pure
//! tick core ([`MasterCore`]). Each tick, on an absolute deadline ([`Ticker`]):
//!
//! 1. sample the master device (position, velocity, hand force) — after deadlines the host
//!    made the loop skip, the device first `elapse`s them with its force held;
//! 2. take the newest slave state from its slot (or the one the playout buffer releases); a
//!    new echo closes a round trip ([`RttRing`]);
//! 3. hand the core the samples, the device's condition, that state, the peer flag, the
//!    skipped deadlines and whether the loop is stopping; it decides the mode, steps the
//!    controllers (catching up over skipped deadlines), limits the forces and watches for
//!    divergence (a trip fades out, disengages the slave and stops the run);
//! 4. let the device limit `f_ma` (a device TOML's `force_limit_n`), publish the
//!    `SlaveCommand` (sequence number = tick number + 1, send time), apply `f_ma` to the
//!    device for the period;
//! 5. publish and record the `MasterState` — with every input the core took, so that
//!    `master-site replay` reproduces the run's decisions from the recording;
//! 6. log what the core reported (mode changes, a divergence, a catch-up gap).
//!
//! After start-up nothing here allocates, locks or blocks on I/O: the slot, the peer flag and
//! the recorder are lock-free, and publishers use `CongestionControl::Drop`.
//!
//! The scenario (the operator's script) starts at the first engage, so the run's first seconds
//! spent waiting for the slave do not eat into it; the run ends `duration_s` of scenario time
//! later, or on a stop request. Stopping is clean: from the next tick the core fades the
//! feedback out while Disengage commands go to the slave, then a closing event carries the
//! loop's counts into the recording.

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
use teleop_site::histogram::{Histogram, Quantiles};
use teleop_site::playout::{Playout, PlayoutSummary};
use teleop_site::{clock, LoopTiming, Shutdown, Tick, Ticker};

use crate::controller::ControllerBank;
use crate::device::{MasterDevice, MasterSample};
use crate::divergence::Divergence;
use crate::io::{MasterIo, Received};
use crate::rtt::RttRing;
use crate::safety::{Health, Transition};
use crate::status::Status;
use crate::tick::{CoreConfig, MasterCore, TickInput, TickOutput};
pub use crate::tick::{LimitCounts, MAX_CATCH_UP_STEPS};

/// A slave state as the receive path queues it.
type StateSample = teleop_site::receive::Received<teleop_protocol::SlaveState>;

/// Settings of the loop.
#[derive(Clone, Debug)]
pub struct LoopConfig {
    /// Session name (in every message).
    pub session: SessionName,
    /// The tick core's settings (safety, limits, divergence, catch-up).
    pub core: CoreConfig,
    /// Scenario time to run after the first engage, s (`None`: until stopped).
    pub duration_s: Option<f64>,
    /// Longest wait for the first engage; then the run fails.
    pub engage_wait: Duration,
    /// Ticks of Disengage sent after the fade when stopping.
    pub stop_ticks: u32,
    /// `--playout-ms` as ns (None: the newest slave state each tick).
    pub playout_margin_ns: Option<u64>,
    /// `--floor-probe`: an idle loop beside this one with this real-time setup (the loop's),
    /// the machine's floor (`teleop_site::floor`).
    pub floor_probe: Option<teleop_site::RtConfig>,
}

impl LoopConfig {
    /// The control period (the core's `ts_s`).
    pub fn period(&self) -> Duration {
        Duration::from_secs_f64(self.core.ts_s)
    }
}

/// What a run did: printed as JSON at exit.
#[derive(Clone, Debug, Default, Serialize)]
pub struct LoopSummary {
    /// The loop's timing: periods, their error, deadline misses (the schema the slave's summary
    /// shares; see `teleop_site::ticker`).
    pub loop_timing: LoopTiming,
    /// Commands published.
    pub commands_sent: u64,
    /// Of those, `Engage` commands: what an engaged slave is to apply, one per tick.
    pub engage_commands_sent: u64,
    /// Commands whose publication failed.
    pub commands_failed: u64,
    /// Puts of the observers' copy (`master` topic) Zenoh refused.
    pub master_puts_failed: u64,
    /// Slave states accepted by the subscriber.
    pub states_received: u64,
    /// Slave states rejected, by reason.
    pub states_rejected: std::collections::BTreeMap<String, u64>,
    /// Round-trip times, ms.
    pub rtt_ms: Quantiles,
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
    /// What an idle loop beside this one measured (`--floor-probe`; null when off), in the
    /// schema of `loop_timing`.
    pub floor: Option<LoopTiming>,
}

/// Shortest time between two events about the master device's condition, ns (100 ms).
pub const DEVICE_EVENT_INTERVAL_NS: u64 = 100_000_000;

/// The loop and its working state.
pub struct MasterLoop<'a> {
    cfg: LoopConfig,
    io: &'a mut MasterIo,
    device: &'a mut dyn MasterDevice,
    core: MasterCore,
    recorder: Option<RecorderHandle>,
    events: EventSink,
    status: std::sync::Arc<Status>,
    n: usize,
    samples: [MasterSample; MAX_AXES],
    /// The tick's master actuator force as the device is sent it (after its own limit).
    f_ma: [f64; MAX_AXES],
    ring: RttRing,
    rtt: Histogram,
    /// Deadlines missed so far (for the status line; the summary's come from the ticker).
    deadline_misses: u64,
    /// The playout buffer (`--playout-ms`), or latest-value without it: one delivery path.
    playout: Playout<StateSample>,
    current: Option<Received>,
    summary: LoopSummary,
    started: bool,
    /// The loop has begun stopping (the core is told from the next tick on).
    stopping: bool,
    /// The master device's condition last logged, and when (see `watch_device`).
    device_condition: DeviceCondition,
    device_event_ns: u64,
    floor: Option<teleop_site::floor::FloorProbe>,
}

impl std::fmt::Debug for MasterLoop<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MasterLoop")
            .field("cfg", &self.cfg)
            .finish_non_exhaustive()
    }
}

fn axes_of(values: &[f64]) -> Result<Axes> {
    Ok(Axes::from_slice(values)?)
}

impl<'a> MasterLoop<'a> {
    /// Prepares a loop (allocates everything it needs).
    pub fn new(
        cfg: LoopConfig,
        io: &'a mut MasterIo,
        device: &'a mut dyn MasterDevice,
        bank: ControllerBank,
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
        let playout = cfg.playout_margin_ns.map_or_else(Playout::latest, |m| {
            Playout::for_period(m, cfg.period().as_nanos() as u64)
        });
        Ok(Self {
            core: MasterCore::new(cfg.core, bank)?,
            cfg,
            io,
            device,
            recorder,
            events,
            status,
            n,
            samples: [MasterSample::default(); MAX_AXES],
            f_ma: [0.0; MAX_AXES],
            ring: RttRing::new(),
            rtt: Histogram::new(),
            deadline_misses: 0,
            playout,
            current: None,
            summary: LoopSummary::default(),
            started: false,
            stopping: false,
            device_condition: DeviceCondition::Ready,
            device_event_ns: 0,
            floor: None,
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

    /// Logs what the core reported this tick: its mode changes, a divergence trip (loudly),
    /// a gap too long to catch up.
    fn report(&mut self, out: &TickOutput, now_ns: u64) {
        for t in out.transitions.iter() {
            self.on_transition(t);
        }
        if let Some(d) = out.divergence {
            self.events.emit(
                now_ns,
                EventKind::Fault,
                FaultCode::Divergence,
                format_args!(
                    "DIVERGENCE: {d}; fading out, disengaging the slave and stopping (no \
                     re-engage)"
                ),
            );
        }
        if let Some((skipped, steps)) = out.catch_up_gap {
            self.events.emit(
                now_ns,
                EventKind::Warning,
                FaultCode::None,
                format_args!(
                    "the loop did not run for {skipped} periods: caught up {steps} controller \
                     steps (the limit); the controller's time is {} periods behind",
                    skipped - steps
                ),
            );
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

    /// The slave state this tick uses, and the round trip the newest arrival closed (ms):
    /// the newest state that arrived (with `--playout-ms`, the newest the playout buffer
    /// released), held until a newer one; the round trip is closed at each state's arrival.
    fn take_state(&mut self, now_ns: u64) -> (Option<Received>, Option<f64>) {
        let mut rtt_ms = None;
        let (ring, rtt) = (&mut self.ring, &mut self.rtt);
        self.playout.drain(&self.io.states.feed, |s| {
            let closed = close_round_trip(ring, rtt, &core_input(&s.value));
            rtt_ms = closed.or(rtt_ms);
        });
        if let Some(s) = self.playout.release(teleop_site::clock::LocalNs(now_ns)) {
            self.current = Some(core_input(&s.value));
        }
        (self.current, rtt_ms)
    }

    fn share_status(&self, rtt_ms: Option<f64>) {
        self.status.update(
            self.core.supervisor().mode(),
            self.device.scenario_time_s(),
            self.samples[0].x_m,
            self.f_ma[0],
            rtt_ms,
            self.io
                .states
                .accepted
                .load(std::sync::atomic::Ordering::Relaxed),
            self.deadline_misses,
        );
    }

    /// Publishes and records the tick's command and state: the state carries the core's
    /// inputs (`input`) beside its decisions.
    fn publish(&mut self, seq: u64, input: &TickInput<'_>, out: &TickOutput) -> Result<()> {
        let n = self.n;
        let send_ns = clock::now_ns();
        let cmd = SlaveCommand {
            passivity: out.passivity,
            energy: out.energy,
            session: self.cfg.session,
            seq,
            send_time_ns: send_ns,
            mode: out.command,
            f_sa: axes_of(&out.f_sa[..n])?,
        };
        self.ring.sent(seq, send_ns);
        match self.io.cmd.put(&cmd) {
            Ok(()) => {
                self.summary.commands_sent += 1;
                self.summary.engage_commands_sent += u64::from(out.command == CommandMode::Engage);
            }
            Err(_) => self.summary.commands_failed += 1,
        }
        if let Some(r) = &self.recorder {
            r.push(send_ns, cmd);
        }
        let state = master_state(self.cfg.session, seq, input, out, &self.f_ma[..n])?;
        // An observer's copy: a failed put is the observer's loss, not the loop's — counted.
        if self.io.master.put(&state).is_err() {
            self.summary.master_puts_failed += 1;
        }
        if let Some(r) = &self.recorder {
            r.push(input.now_ns, state);
        }
        Ok(())
    }

    /// One tick of I/O around the core: returns the health the core saw (for the engage
    /// wait).
    fn tick(&mut self, tick: &Tick, wake_ns: u64) -> Result<Health> {
        let seq = tick.index + 1;
        // Deadlines that got no tick: the device held its force through them.
        let skipped = tick.missed.saturating_sub(1);
        if skipped > 0 {
            self.device
                .elapse(u32::try_from(skipped).unwrap_or(u32::MAX))?;
        }
        self.device.read(&mut self.samples[..self.n])?;
        self.watch_device(wake_ns);
        let (received, rtt_ms) = self.take_state(wake_ns);
        let samples = self.samples;
        let input = TickInput {
            now_ns: wake_ns,
            skipped,
            samples: &samples[..self.n],
            device: self.device.condition(),
            received,
            peer_alive: self.io.peer.peer_alive(),
            stopping: self.stopping,
        };
        let out = self.core.tick(&input)?;
        // Logged (and the scenario started at the first engage) before the tick's force is
        // applied, so that the simulated operator's script starts with this tick.
        self.report(&out, wake_ns);
        // The device's own limit (a device TOML's force_limit_n), so that what is recorded
        // and published is what the device is sent.
        for (i, f) in self.f_ma[..self.n].iter_mut().enumerate() {
            *f = self.device.limit_n(i, out.f_ma[i]);
        }
        self.publish(seq, &input, &out)?;
        self.device.apply(&self.f_ma[..self.n], out.active())?;
        self.share_status(rtt_ms);
        Ok(out.health)
    }

    /// Runs until the scenario's duration, a stop request, or a failure.
    pub fn run(mut self, shutdown: &Shutdown) -> Result<LoopSummary> {
        clock::init();
        if let Some(rt) = self.cfg.floor_probe {
            self.floor = Some(teleop_site::floor::FloorProbe::start(
                self.cfg.period(),
                rt,
            )?);
        }
        let mut ticker = Ticker::new(self.cfg.period());
        let started_at = clock::now_ns();
        let mut stop_tick: Option<u64> = None;
        loop {
            // The ticker measures the periods and counts the misses (`finish` reports them).
            let tick = ticker.wait();
            let wake_ns = clock::instant_ns(tick.woke_at);
            self.deadline_misses += tick.missed;
            let health = self.tick(&tick, wake_ns)?;
            // Stopping: fade out, then a few Disengage ticks, then leave.
            if stop_tick.is_none() {
                let done = self.started
                    && self
                        .cfg
                        .duration_s
                        .is_some_and(|d| self.device.scenario_time_s() >= d);
                let requested = shutdown.requested();
                if self.begin_stop(done, requested) {
                    stop_tick = Some(tick.index);
                }
                let waited = Duration::from_nanos(wake_ns.saturating_sub(started_at));
                if !self.started && !requested && waited > self.cfg.engage_wait {
                    self.check_engage_wait(&health)?;
                }
            } else if matches!(
                self.core.supervisor().mode(),
                MasterMode::Safe | MasterMode::Idle
            ) && stop_tick
                .is_some_and(|s| tick.index >= s + u64::from(self.cfg.stop_ticks))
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
        let slave_usable = self.core.supervisor().slave_healthy(health);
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
    /// diverged: the reason goes into the summary, and from the next tick the core is told
    /// (an engaged loop fades out). Whether it started.
    fn begin_stop(&mut self, done: bool, requested: bool) -> bool {
        let diverged = self.core.counts().divergence_trips > 0;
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
        self.stopping = true;
        true
    }

    fn finish(mut self, ticker: &Ticker) -> LoopSummary {
        let c = &self.io.states;
        self.summary.states_received = c.accepted.load(std::sync::atomic::Ordering::Relaxed);
        self.summary.states_rejected = c
            .rejected_by_reason()
            .into_iter()
            .map(|(k, v)| (k.to_owned(), v))
            .collect();
        self.summary.rtt_ms = self.rtt.quantiles_ms();
        self.summary.loop_timing = ticker.timing();
        let counts = self.core.counts();
        self.summary.catch_up_steps = counts.catch_up_steps;
        self.summary.catch_up_gaps = counts.catch_up_gaps;
        self.summary.divergence_trips = counts.divergence_trips;
        self.summary.divergence = counts.divergence;
        self.summary.limit_hits = counts.limit_hits;
        let supervisor = self.core.supervisor();
        self.summary.engagements = supervisor.engagements();
        self.summary.faults = supervisor.faults();
        self.summary.device_faults = supervisor.device_faults();
        self.summary.enable_releases = supervisor.releases();
        self.summary.device_link = self.device.link_counts();
        self.summary.peer_disappearances = self.io.peer.disappearances();
        self.summary.scenario_time_s = self.device.scenario_time_s();
        self.summary.playout = self.playout.buffer_summary();
        self.summary.floor = self
            .floor
            .take()
            .and_then(teleop_site::floor::FloorProbe::stop);
        let t = self.summary.loop_timing;
        if let Some(f) = self.summary.floor {
            // Keys apart from the closing line's (the report reads both, by key).
            self.events.emit(
                clock::now_ns(),
                EventKind::Transition,
                FaultCode::None,
                format_args!(
                    "floor (an idle loop beside the loop): floor_ticks={} \
                     floor_deadline_misses={} floor_period_error_p99_ns={} \
                     loop_period_error_p99_ns={}",
                    f.ticks,
                    f.deadline_misses,
                    (f.period_error_us.p99 * 1e3).round() as u64,
                    (t.period_error_us.p99 * 1e3).round() as u64,
                ),
            );
        }
        self.events.emit(
            clock::now_ns(),
            EventKind::Transition,
            FaultCode::None,
            format_args!(
                "stopped ({}): ticks={} commands_sent={} states_received={} deadline_misses={} \
                 deadline_misses_not_running={} divergence_trips={}",
                self.summary.stopped_by,
                t.ticks,
                self.summary.commands_sent,
                self.summary.states_received,
                t.deadline_misses,
                t.deadline_misses_not_running,
                self.summary.divergence_trips
            ),
        );
        self.summary
    }
}

/// The recorded state of tick `seq`: what the core took in (`input`) and what it decided
/// (`out`: its mode and the port's energy; `f_ma` as the device is sent it).
pub fn master_state(
    session: SessionName,
    seq: u64,
    input: &TickInput<'_>,
    out: &TickOutput,
    f_ma: &[f64],
) -> Result<MasterState> {
    let n = f_ma.len();
    let mut x_m = [0.0; MAX_AXES];
    let mut f_h = [0.0; MAX_AXES];
    for (i, s) in input.samples.iter().enumerate().take(n) {
        x_m[i] = s.x_m;
        f_h[i] = s.f_h;
    }
    let now_ns = input.now_ns;
    let (device, device_axis) = input.device.to_status();
    Ok(MasterState {
        energy: out.energy,
        session,
        seq,
        master_time_ns: now_ns,
        x_m: axes_of(&x_m[..n])?,
        f_h: axes_of(&f_h[..n])?,
        f_ma: axes_of(f_ma)?,
        mode: out.mode,
        slave_state: input.received.map(|r| r.state),
        slave_state_age_ns: input
            .received
            .map_or(0, |r| now_ns.saturating_sub(r.recv_ns)),
        device,
        device_axis,
        peer_alive: input.peer_alive,
        deadlines_skipped: u32::try_from(input.skipped).unwrap_or(u32::MAX),
        stopping: input.stopping,
    })
}

/// A sample of the receive path as the tick core takes it.
fn core_input(r: &StateSample) -> Received {
    Received {
        state: r.msg,
        recv_ns: r.received_ns,
    }
}

/// A state arrived: the round trip it closes (the first echo of a command), recorded, in ms.
fn close_round_trip(ring: &mut RttRing, rtt: &mut Histogram, r: &Received) -> Option<f64> {
    let rtt_ns = ring.echoed(r.state.applied_cmd_seq, r.recv_ns)?;
    rtt.record_ns(rtt_ns);
    Some(rtt_ns as f64 * 1e-6)
}
