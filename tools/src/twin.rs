//! The offline twin of a networked run (issue 15 §1): the master's and the slave's tick cores
//! — the very code the sites run (`master_site::tick::MasterCore`,
//! `slave_site::core::SlaveCore`), with one force limiter, one divergence rule, one safety
//! supervisor per site — and the sites' simulated devices (`SimMaster`, `SimSlave`), joined
//! by two delay lines in place of Zenoh, on one thread, in simulated time. Both cores are
//! built from the same flags `master-site run` and `slave-site` take
//! (`master_site::cmd::run::loop_parts`, `slave_site::cli::SlaveConfig`), so a twin run is the
//! networked run without the network and the host.
//!
//! **Timing.** Each period k (time `(k + 1)·Ts` on both clocks, which the twin shares) the
//! slave ticks first, then the master — so a command sent at master tick k reaches the slave
//! at tick k + 1 + `cmd_delay_ticks`, and a state the slave publishes at tick k reaches the
//! master at tick k + `state_delay_ticks`: a total loop delay of `cmd + state + 1` periods,
//! the one period being the sites' phase. Every message arrives (the network's losses and
//! the host's stalls are the networked run's). Messages are stamped as received when due, so
//! the cores' age checks see the delay as it is.
//!
//! The run ends as the site's loop ends: the scenario's duration after the first engage (or a
//! divergence trip) starts the stop — a fade, then Disengage for the loop's stop ticks.

use std::collections::VecDeque;

use anyhow::{bail, Context, Result};
use master_site::cmd::run::{loop_parts, LoopParts, RunArgs};
use master_site::device::{MasterDevice, MasterSample, SimMaster};
use master_site::io::Received as StateReceived;
use master_site::tick::{CoreCounts, MasterCore, TickInput};
use slave_site::cli::SlaveConfig;
use slave_site::core::{CoreParams, SlaveCore, SlaveInput};
use slave_site::device::{SimSlave, SlaveDevice};
use slave_site::inbox::Received as CommandReceived;
use slave_site::safety::SafetyConfig as SlaveSafety;
use teleop_protocol::{Axes, MasterMode, SlaveCommand, SlaveMode, SlaveState, MAX_AXES};
use teleop_site::device_udp::DeviceChoice;

/// The link between the cores: whole periods of delay each way.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TwinLink {
    /// Master → slave, periods beyond the sites' phase.
    pub cmd_delay_ticks: u64,
    /// Slave → master, periods.
    pub state_delay_ticks: u64,
}

impl TwinLink {
    /// The link whose total loop delay is `periods` (≥ 1: the sites' phase), split as evenly
    /// as whole periods allow.
    pub fn with_loop_delay(periods: u64) -> Result<Self> {
        if periods == 0 {
            bail!("a twin's loop delay is at least one period (the sites' phase)");
        }
        let rest = periods - 1;
        Ok(Self {
            cmd_delay_ticks: rest / 2,
            state_delay_ticks: rest - rest / 2,
        })
    }
}

/// One period of the twin, axis 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwinTick {
    /// The master's scenario time, s (0 until the first engage).
    pub scenario_t_s: f64,
    /// The master's mode after the tick.
    pub master_mode: MasterMode,
    /// Master position, m, and hand force, N, as the master's device sampled them.
    pub x_m: f64,
    /// Hand force on the master, N.
    pub f_h: f64,
    /// Force the master's actuator is sent, N.
    pub f_ma: f64,
    /// Force commanded to the slave, N.
    pub f_sa: f64,
    /// Slave position, m, as the slave's device sampled it this period.
    pub x_s: f64,
    /// Environment force on the slave, N.
    pub f_e: f64,
    /// Force the slave applied, N.
    pub f_sa_applied: f64,
    /// The slave's mode after the tick.
    pub slave_mode: SlaveMode,
}

/// A twin run.
#[derive(Clone, Debug)]
pub struct TwinRun {
    /// Every period.
    pub ticks: Vec<TwinTick>,
    /// The period of the first engage.
    pub engaged_at: Option<usize>,
    /// Why the stop began: `duration` or `divergence`.
    pub stopped_by: &'static str,
    /// The master core's counts (limit hits, divergence trips).
    pub master: CoreCounts,
    /// The slave's watchdog trips.
    pub slave_watchdog_trips: u64,
    /// The controller's position scaling n_p (tracking is x_m − n_p·x_s).
    pub n_p: f64,
    /// Its force scaling n_f.
    pub n_f: f64,
}

/// A delay line of one direction: messages with the period they are due in.
struct Line<M> {
    queue: VecDeque<(u64, M)>,
}

impl<M> Line<M> {
    fn new() -> Self {
        Self {
            queue: VecDeque::new(),
        }
    }

    /// Sends `m`, due in period `due`.
    fn push(&mut self, due: u64, m: M) {
        self.queue.push_back((due, m));
    }

    /// The newest message due by period `k` (older ones due too are superseded, as the sites'
    /// latest-value delivery does).
    fn take(&mut self, k: u64) -> Option<M> {
        let mut newest = None;
        while self.queue.front().is_some_and(|(due, _)| *due <= k) {
            newest = self.queue.pop_front().map(|(_, m)| m);
        }
        newest
    }
}

/// The slave half: its core and simulated device, built as `slave-site` builds them.
struct SlaveHalf {
    core: SlaveCore,
    device: SimSlave,
    ts_s: f64,
    arrivals: u64,
}

impl SlaveHalf {
    fn new(config: &SlaveConfig) -> Result<Self> {
        if config.device.choice != DeviceChoice::Sim {
            bail!("the twin runs the simulated slave (--device sim)");
        }
        let scenario = config
            .scenario
            .as_ref()
            .context("the twin's slave needs a scenario")?;
        let common = &config.cli.common;
        let core = SlaveCore::new(CoreParams {
            session: common.session,
            axes: common.axes,
            max_age_ns: config.max_age_ns,
            safety: SlaveSafety {
                watchdog_ns: config.watchdog_ns,
                ramp_ns: config.ramp_ns,
            },
        })?;
        let device = SimSlave::for_scenario(
            scenario,
            common.axes,
            common.ts_s,
            config.cli.substeps as usize,
        );
        Ok(Self {
            core,
            device,
            ts_s: common.ts_s,
            arrivals: 0,
        })
    }

    /// Slave tick `k` at `now_ns` taking `command`: the state it publishes.
    fn tick(&mut self, k: u64, now_ns: u64, command: Option<SlaveCommand>) -> SlaveState {
        let command = command.map(|msg| {
            self.arrivals += 1;
            CommandReceived {
                msg,
                received_ns: now_ns,
                arrival: self.arrivals,
            }
        });
        let input = SlaveInput {
            now_ns,
            command,
            rejection: None,
            peer_lost: false,
            reading: self.device.sample(k as f64 * self.ts_s),
        };
        let force = self.core.step(&input);
        let applied = self.device.actuate(&force);
        self.core.finish(now_ns, applied)
    }
}

/// The master half: its core and simulated device, built as `master-site run` builds them.
struct MasterHalf {
    core: MasterCore,
    device: SimMaster,
    session: teleop_protocol::SessionName,
    axes: usize,
    samples: [MasterSample; MAX_AXES],
    current: Option<StateReceived>,
    started: bool,
}

/// What a master tick decided, for the trace and the link.
struct MasterStep {
    command: SlaveCommand,
    mode: MasterMode,
    f_ma: f64,
    engaged_now: bool,
}

impl MasterHalf {
    fn new(parts: LoopParts) -> Result<Self> {
        if parts.device_setup.choice != DeviceChoice::Sim {
            bail!("the twin runs the simulated master (--device sim)");
        }
        let axes = parts.bank.axes();
        let device = SimMaster::new(&parts.scenario, axes, parts.config.core.ts_s)?;
        Ok(Self {
            core: MasterCore::new(parts.config.core, parts.bank)?,
            device,
            session: parts.config.session,
            axes,
            samples: [MasterSample::default(); MAX_AXES],
            current: None,
            started: false,
        })
    }

    fn tick(&mut self, k: u64, now_ns: u64, stopping: bool) -> Result<MasterStep> {
        let n = self.axes;
        self.device.read(&mut self.samples[..n])?;
        let samples = self.samples;
        let input = TickInput {
            now_ns,
            skipped: 0,
            samples: &samples[..n],
            device: self.device.condition(),
            received: self.current,
            peer_alive: true,
            stopping,
        };
        let out = self.core.tick(&input)?;
        let engaged_now = !self.started && out.mode == MasterMode::Engaged;
        if engaged_now {
            self.started = true;
            self.device.start();
        }
        let mut f_ma = [0.0; MAX_AXES];
        for (i, f) in f_ma[..n].iter_mut().enumerate() {
            *f = self.device.limit_n(i, out.f_ma[i]);
        }
        let command = SlaveCommand {
            passivity: out.passivity,
            energy: out.energy,
            session: self.session,
            seq: k + 1,
            send_time_ns: now_ns,
            mode: out.command,
            f_sa: Axes::from_slice(&out.f_sa[..n])?,
        };
        self.device.apply(&f_ma[..n], out.active())?;
        Ok(MasterStep {
            command,
            mode: out.mode,
            f_ma: f_ma[0],
            engaged_now,
        })
    }
}

/// Runs the twin of `master-site run <master>` and `slave-site <slave>` over `link`.
pub fn run(master: &RunArgs, slave: &SlaveConfig, link: TwinLink) -> Result<TwinRun> {
    let parts = loop_parts(master)?;
    let ts_s = parts.config.core.ts_s;
    let duration_s = parts.config.duration_s.unwrap_or(parts.scenario.duration_s);
    let stop_ticks = u64::from(parts.config.stop_ticks);
    // Time to engage and to stop on top of the scenario, generously: a twin that never
    // engages ends with an error, not a hang.
    let limit = ((duration_s + 30.0) / ts_s).ceil() as u64;
    let ts_ns = (ts_s * 1e9).round() as u64;
    let (n_p, n_f) = (parts.bank.info().n_p, parts.bank.info().n_f);
    let mut m = MasterHalf::new(parts)?;
    let mut s = SlaveHalf::new(slave)?;
    let (mut cmds, mut states) = (Line::new(), Line::new());
    let mut run = TwinRun {
        ticks: Vec::with_capacity(limit.min(1 << 22) as usize),
        engaged_at: None,
        stopped_by: "",
        master: CoreCounts::default(),
        slave_watchdog_trips: 0,
        n_p,
        n_f,
    };
    let mut stop_tick = None;
    for k in 0..limit {
        let now_ns = (k + 1) * ts_ns;
        let state = s.tick(k, now_ns, cmds.take(k));
        states.push(k + link.state_delay_ticks, state);
        if let Some(st) = states.take(k) {
            m.current = Some(StateReceived {
                state: st,
                recv_ns: now_ns,
            });
        }
        let step = m.tick(k, now_ns, stop_tick.is_some())?;
        if step.engaged_now {
            run.engaged_at = Some(run.ticks.len());
        }
        cmds.push(k + 1 + link.cmd_delay_ticks, step.command);
        run.ticks.push(trace_tick(&m, &step, &state));
        if stop_tick.is_none() {
            let diverged = m.core.counts().divergence_trips > 0;
            if diverged || (m.started && m.device.scenario_time_s() >= duration_s) {
                run.stopped_by = if diverged { "divergence" } else { "duration" };
                stop_tick = Some(k);
            }
        } else if matches!(step.mode, MasterMode::Safe | MasterMode::Idle)
            && stop_tick.is_some_and(|t| k >= t + stop_ticks)
        {
            run.master = m.core.counts();
            run.slave_watchdog_trips = s.core.safety().watchdog_trips();
            return Ok(run);
        }
    }
    bail!(
        "the twin did not finish within {:.1} s of simulated time (engaged: {}; master mode \
         {:?}): the cores never engaged or never stopped",
        limit as f64 * ts_s,
        m.started,
        m.core.supervisor().mode()
    )
}

fn trace_tick(m: &MasterHalf, step: &MasterStep, state: &SlaveState) -> TwinTick {
    let first = |a: &Axes| a.as_slice().first().copied().unwrap_or(0.0);
    TwinTick {
        scenario_t_s: m.device.scenario_time_s(),
        master_mode: step.mode,
        x_m: m.samples[0].x_m,
        f_h: m.samples[0].f_h,
        f_ma: step.f_ma,
        f_sa: first(&step.command.f_sa),
        x_s: first(&state.x_s),
        f_e: first(&state.f_e),
        f_sa_applied: first(&state.f_sa_applied),
        slave_mode: state.mode,
    }
}
