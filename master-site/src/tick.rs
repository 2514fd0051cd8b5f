//! The master's tick core (DESIGN.md, "Runtime", master tick): one period of the master site
//! as a function of its inputs — the device's samples and condition, the slave state the tick
//! uses, the peer flag, the deadlines the host made the loop skip, whether the loop is
//! stopping — to its outputs: the mode, the command for the slave, both actuator forces, and
//! what happened (mode changes, a divergence trip, a catch-up gap).
//!
//! Inside: the [`Supervisor`] decides the mode; each axis's controller steps (after k skipped
//! deadlines it first catches up k steps on its held inputs, see [`MasterCore::catch_up`]) or
//! the held feedback fades; both actuator forces are limited in magnitude and rate
//! ([`ForceLimiter`]); the [`DivergenceDetector`] watches the engaged loop.
//!
//! **Pure.** No I/O, no clock read, no allocation, no lock: time comes in as the tick's
//! `now_ns`. The loop ([`crate::master_loop`]) reads the clock and the device, takes the state
//! from the network, and publishes, applies and records what the core decided — and records
//! every input the core took (the `MasterState` of each tick holds them), so that
//! `master-site replay` can feed a recording through this same core and compare what it
//! decides with what was recorded, bit for bit (`teleop_tools::replay`). The device's own force
//! limit (a device TOML's `force_limit_n`) stays with the device, after the core: it is the
//! device's, and it counts the commands it cut.

use anyhow::Result;
use serde::{Deserialize, Serialize};
use teleop_protocol::{CommandMode, FaultCode, MasterMode, Passivity, PortEnergy, MAX_AXES};
use teleop_site::device_port::DeviceCondition;
use teleop_site::tdpa::PassivityPort;

use crate::controller::{ControllerBank, ControllerKind};
use crate::device::MasterSample;
use crate::divergence::{Divergence, DivergenceConfig, DivergenceDetector};
use crate::io::Received;
use crate::safety::{ForceLimiter, Health, LimitHits, SafetyConfig, Supervisor, Transition};

/// Most controller steps one tick takes to catch up with skipped deadlines: 20 periods (20 ms
/// at 1 kHz, 2 µs of stepping at ~100 ns a step). A longer gap is beyond what holding the
/// inputs approximates — the slave's state is then near the master's 50 ms stale limit — so
/// it is caught up only this far, counted (`catch_up_gaps`) and logged.
pub const MAX_CATCH_UP_STEPS: u64 = 20;

/// The core's fixed settings (recorded in a recording's metadata, so a replay builds the same
/// core).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoreConfig {
    /// Control period, s.
    pub ts_s: f64,
    /// Safety settings.
    pub safety: SafetyConfig,
    /// Magnitude limit of both actuator forces, N.
    pub force_limit_n: f64,
    /// Rate limit of both actuator forces, N/s.
    pub rate_limit_n_per_s: f64,
    /// Thresholds of the divergence detector.
    pub divergence: DivergenceConfig,
    /// Catch-up stepping (off with `--no-catch-up`).
    pub catch_up: bool,
}

/// What a tick takes in.
#[derive(Clone, Copy, Debug)]
pub struct TickInput<'a> {
    /// The tick's time, master clock, ns (its wake-up).
    pub now_ns: u64,
    /// Deadlines that passed without a tick just before this one.
    pub skipped: u64,
    /// The master device's sample, one per axis.
    pub samples: &'a [MasterSample],
    /// What the device's reading says.
    pub device: DeviceCondition,
    /// The slave state this tick uses (the newest, or the one the playout buffer released).
    pub received: Option<Received>,
    /// The slave's liveliness token is present.
    pub peer_alive: bool,
    /// The loop has been asked to stop (the scenario's end, a stop request, a divergence
    /// trip): from the first such tick an engaged loop fades out, and nothing re-engages.
    pub stopping: bool,
}

/// The mode changes of one tick, in the order they happened (at most three: a stop, the
/// supervisor's decision, a divergence trip).
#[derive(Clone, Copy, Debug, Default)]
pub struct Transitions {
    items: [Option<Transition>; 3],
}

impl Transitions {
    fn push(&mut self, t: Option<Transition>) {
        if let Some(slot) = self.items.iter_mut().find(|s| s.is_none()) {
            *slot = t;
        }
    }

    /// The changes, in order.
    pub fn iter(&self) -> impl Iterator<Item = &Transition> {
        self.items.iter().flatten()
    }
}

/// What a tick decided.
#[derive(Clone, Copy, Debug)]
pub struct TickOutput {
    /// The mode of this tick (recorded with the tick's state).
    pub mode: MasterMode,
    /// The command mode sent to the slave.
    pub command: CommandMode,
    /// Master actuator force per axis (first `axes` entries), N, after the core's limits.
    pub f_ma: [f64; MAX_AXES],
    /// Slave actuator force per axis, N, after the limits.
    pub f_sa: [f64; MAX_AXES],
    /// Mode changes this tick.
    pub transitions: Transitions,
    /// The divergence detector tripped this tick (once per run: the run then stops).
    pub divergence: Option<Divergence>,
    /// A gap longer than [`MAX_CATCH_UP_STEPS`]: (periods skipped, steps caught up).
    pub catch_up_gap: Option<(u64, u64)>,
    /// What the supervisor saw in the tick's inputs.
    pub health: Health,
    /// Whether the slave's passivity controller acts (the command says so).
    pub passivity: Passivity,
    /// The master port's energy after this tick (`teleop_site::tdpa`).
    pub energy: PortEnergy,
}

impl TickOutput {
    /// The master device applies its force (engaged, or fading the feedback out); otherwise
    /// it holds zero.
    pub fn active(&self) -> bool {
        matches!(self.mode, MasterMode::Engaged | MasterMode::Fading)
    }
}

/// Counts of limit hits per actuator.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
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

/// What the core counted over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CoreCounts {
    /// Limit hits.
    pub limit_hits: LimitCounts,
    /// Extra controller steps taken to catch up with skipped deadlines.
    pub catch_up_steps: u64,
    /// Ticks after a gap longer than [`MAX_CATCH_UP_STEPS`] periods.
    pub catch_up_gaps: u64,
    /// Times the divergence detector tripped (0 or 1).
    pub divergence_trips: u64,
    /// What tripped it.
    pub divergence: Option<Divergence>,
}

/// Per-axis working state.
#[derive(Clone, Copy, Debug)]
struct Axis {
    /// The controller's inputs at its last step (held over skipped deadlines).
    last_inputs: Option<(MasterSample, f64, f64)>,
    f_ma_hold: f64,
    lim_ma: ForceLimiter,
    lim_sa: ForceLimiter,
}

/// The core and its state. See the module documentation.
#[derive(Debug)]
pub struct MasterCore {
    config: CoreConfig,
    bank: ControllerBank,
    supervisor: Supervisor,
    detector: DivergenceDetector,
    n_p: f64,
    axes: [Axis; MAX_AXES],
    n: usize,
    counts: CoreCounts,
    /// The master port's passivity observer (always) and controller (with TDPA).
    passivity: PassivityPort,
    /// `Control` with TDPA: the passivity controllers act (the master's here, the slave's as
    /// its command says).
    mode: Passivity,
}

impl MasterCore {
    /// A core running `bank` (one controller per axis) with `config`.
    pub fn new(config: CoreConfig, bank: ControllerBank) -> Result<Self> {
        let n = bank.axes();
        if n == 0 || n > MAX_AXES {
            anyhow::bail!("the controller bank has {n} axes (1 to {MAX_AXES})");
        }
        let limiter =
            || ForceLimiter::new(config.force_limit_n, config.rate_limit_n_per_s, config.ts_s);
        let axis = Axis {
            last_inputs: None,
            f_ma_hold: 0.0,
            lim_ma: limiter(),
            lim_sa: limiter(),
        };
        let info = bank.info();
        // Slave-equivalent units at the master's port (teleop_site::tdpa, "Scaling").
        let passivity = PassivityPort::new(1.0 / (info.n_f * info.n_p))?;
        let mode = if info.kind == ControllerKind::Tdpa {
            Passivity::Control
        } else {
            Passivity::Observe
        };
        Ok(Self {
            passivity,
            mode,
            supervisor: Supervisor::new(config.safety),
            detector: DivergenceDetector::new(config.divergence, config.ts_s),
            n_p: bank.info().n_p,
            axes: [axis; MAX_AXES],
            n,
            counts: CoreCounts::default(),
            config,
            bank,
        })
    }

    /// Number of axes.
    pub fn axes(&self) -> usize {
        self.n
    }

    /// The mode machine (its mode and counts).
    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    /// What the core counted so far.
    pub fn counts(&self) -> CoreCounts {
        self.counts
    }

    /// What the supervisor sees in `input`.
    fn health(input: &TickInput<'_>) -> Health {
        let received = input.received;
        Health {
            peer_alive: input.peer_alive,
            state_age_ns: received.map(|r| input.now_ns.saturating_sub(r.recv_ns)),
            slave_mode: received.map(|r| r.state.mode),
            slave_fault: received.map_or(FaultCode::None, |r| r.state.fault),
            device: input.device,
        }
    }

    /// One tick. Fails only if `input.samples` does not hold one sample per axis or a
    /// controller fails to step (neither happens in a configured loop).
    pub fn tick(&mut self, input: &TickInput<'_>) -> Result<TickOutput> {
        if input.samples.len() != self.n {
            anyhow::bail!("{} master samples for {} axes", input.samples.len(), self.n);
        }
        let now_ns = input.now_ns;
        let mut transitions = Transitions::default();
        // Once: the supervisor remembers a stop (or a divergence trip, which stops too).
        if input.stopping && !self.supervisor.stopping() {
            transitions.push(self.supervisor.stop(now_ns));
        }
        let health = Self::health(input);
        let decision = self.supervisor.tick(&health, now_ns);
        transitions.push(decision.transition);
        let mut out = TickOutput {
            mode: decision.mode,
            command: decision.command,
            f_ma: [0.0; MAX_AXES],
            f_sa: [0.0; MAX_AXES],
            transitions,
            divergence: None,
            catch_up_gap: None,
            health,
            passivity: self.mode,
            energy: PortEnergy::default(),
        };
        if decision.reset_controller {
            self.bank.reset();
            self.detector.reset();
            for ax in &mut self.axes {
                ax.last_inputs = None;
            }
        }
        let run = decision.run_controller;
        if run && self.config.catch_up && input.skipped > 0 {
            out.catch_up_gap = self.catch_up(input.skipped)?;
        }
        let tripped = self.control(input, run, decision.feedback_gain, &mut out)?;
        self.passivity_step(input, &mut out);
        if let Some(d) = tripped {
            if self.counts.divergence_trips == 0 {
                out.transitions
                    .push(self.supervisor.diverge(now_ns, "the closed loop diverged"));
                self.counts.divergence_trips = 1;
                self.counts.divergence = Some(d);
                out.divergence = Some(d);
            }
        }
        Ok(out)
    }

    /// Steps (or fades) every axis and limits both forces into `out`; the divergence trip, if
    /// the engaged loop tripped the detector.
    fn control(
        &mut self,
        input: &TickInput<'_>,
        run: bool,
        gain: f64,
        out: &mut TickOutput,
    ) -> Result<Option<Divergence>> {
        // The slew limits are rates: a tick after skipped deadlines comes that much later.
        let periods = input.skipped + 1;
        let mut tripped = None;
        for (i, (ax, sample)) in self.axes.iter_mut().zip(input.samples).enumerate() {
            let (x_s, f_e) = input.received.map_or((0.0, 0.0), |r| {
                (
                    r.state.x_s.as_slice().get(i).copied().unwrap_or(0.0),
                    r.state.f_e.as_slice().get(i).copied().unwrap_or(0.0),
                )
            });
            let (f_ma_want, f_sa_want) = if run {
                let (f_ma, f_sa) = self.bank.step(i, sample, x_s, f_e)?;
                ax.f_ma_hold = f_ma;
                ax.last_inputs = Some((*sample, x_s, f_e));
                (f_ma, f_sa)
            } else {
                ax.last_inputs = None;
                (ax.f_ma_hold * gain, 0.0)
            };
            let (f_ma, h_ma) = ax.lim_ma.apply_after(f_ma_want, periods);
            let (f_sa, h_sa) = ax.lim_sa.apply_after(f_sa_want, periods);
            count_hits(&mut self.counts.limit_hits, h_ma, h_sa);
            out.f_ma[i] = f_ma;
            out.f_sa[i] = f_sa;
            if run {
                let saturated = h_ma.force || h_sa.force;
                let trip = self.detector.axis(i, sample.x_m, self.n_p * x_s, saturated);
                tripped = tripped.or(trip);
            }
        }
        if run && tripped.is_none() {
            tripped = self.detector.end_tick();
        }
        Ok(tripped)
    }

    /// The master port's passivity observer, and with TDPA its controller, on the limited
    /// `f_ma`: the controller comes last, since a limit after it could undo its cut (a rate
    /// limit holds a force it dropped). The device's own force limit, after the core, only
    /// shortens the force: it can lower the port's output, never raise it.
    fn passivity_step(&mut self, input: &TickInput<'_>, out: &mut TickOutput) {
        if let Some(r) = input.received {
            self.passivity.heard(r.state.energy.in_j);
        }
        let n = self.n;
        let mut x = [0.0; MAX_AXES];
        for (xi, s) in x.iter_mut().zip(input.samples) {
            *xi = s.x_m;
        }
        let taken = if self.mode == Passivity::Control {
            self.passivity.control(&x[..n], &mut out.f_ma[..n])
        } else {
            0.0
        };
        self.passivity.observe(&x[..n], &out.f_ma[..n], taken);
        out.energy = self.passivity.energy();
    }

    /// Catch-up: `skipped` deadlines passed without a tick, so the controller — a difference
    /// equation at `Ts` — steps once for each of them before this tick's step, with the inputs
    /// of its last step held (a zero-order hold of the measurements: the only causal choice,
    /// and the one the actuators make too; extrapolating would amplify the sensors' noise).
    /// The outputs of these steps are discarded: the actuators held their force through the
    /// gap. Without it the controller's time falls behind wall time by every skipped period,
    /// a time-varying delay its design does not cover (issue 18). Returns the gap when it was
    /// longer than [`MAX_CATCH_UP_STEPS`].
    fn catch_up(&mut self, skipped: u64) -> Result<Option<(u64, u64)>> {
        let steps = skipped.min(MAX_CATCH_UP_STEPS);
        let mut stepped = false;
        for (i, ax) in self.axes[..self.n].iter().enumerate() {
            let Some((sample, x_s, f_e)) = ax.last_inputs else {
                continue;
            };
            for _ in 0..steps {
                self.bank.step(i, &sample, x_s, f_e)?;
            }
            stepped = true;
        }
        if stepped {
            self.counts.catch_up_steps += steps;
        }
        if skipped > MAX_CATCH_UP_STEPS {
            self.counts.catch_up_gaps += 1;
            return Ok(Some((skipped, steps)));
        }
        Ok(None)
    }
}

fn count_hits(c: &mut LimitCounts, ma: LimitHits, sa: LimitHits) {
    c.f_ma_force += u64::from(ma.force);
    c.f_ma_rate += u64::from(ma.rate);
    c.f_sa_force += u64::from(sa.force);
    c.f_sa_rate += u64::from(sa.rate);
}
