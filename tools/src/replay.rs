//! Replay: a master recording's inputs fed through the tick core ([`master_site::tick`]) again,
//! and what the core decides compared with what was recorded — bit for bit.
//!
//! **What makes it exact.** The recording holds, per tick, every input the core took (the
//! `MasterState`: samples, device condition, the slave state used and its age, peer flag,
//! skipped deadlines, stopping) and what it decided (mode and `f_ma` there, the command's
//! mode and `f_sa` in the `SlaveCommand` of the same sequence number); its metadata holds the
//! core's settings and the controller ([`ReplaySetup`], the controller file's TOML, the
//! scenario and the device TOML). The core is deterministic — no clock, no I/O, IEEE
//! arithmetic in a fixed order — so the same inputs through the same core and controller give
//! the same bits. The one reconstruction: a state's receipt time is the tick's time less the
//! recorded age, which gives the core the same age it saw (the only use it makes of it).
//!
//! With another controller (`--controller`), the same inputs make a what-if run: the
//! recorded positions and forces are those of the original loop (open loop: the devices do
//! not answer the new commands), so it shows what the new controller would have commanded
//! at each moment of the old run, not how the new loop would have evolved.

use std::collections::HashMap;

use anyhow::{bail, Result};
use master_site::device::MasterSample;
use master_site::io::Received;
use master_site::tick::{MasterCore, TickInput};
use serde::Serialize;
use teleop_protocol::{
    CommandMode, MasterMode, MasterState, Passivity, PortEnergy, SlaveCommand, MAX_AXES,
};
use teleop_site::device_map::DeviceMap;
use teleop_site::device_port::DeviceCondition;

pub use master_site::replay_setup::{
    ReplaySetup, CONTROLLER_FILE_KEY, DEVICE_CONFIG_KEY, SETUP_KEY,
};

use crate::report::{Logged, MasterData};

/// What the core decided at one tick, replayed.
#[derive(Clone, Copy, Debug)]
pub struct Replayed {
    /// The recorded tick it replays, with its log time.
    pub state: Logged<MasterState>,
    /// The command recorded with the tick's sequence number (`None`: the recorder dropped it).
    pub recorded_command: Option<Logged<SlaveCommand>>,
    /// The mode decided.
    pub mode: MasterMode,
    /// The command mode decided.
    pub command: CommandMode,
    /// `f_ma` as the device is sent it.
    pub f_ma: [f64; MAX_AXES],
    /// `f_sa`.
    pub f_sa: [f64; MAX_AXES],
    /// Whether the slave's passivity controller was asked to act.
    pub passivity: Passivity,
    /// The master port's energy decided.
    pub energy: PortEnergy,
}

/// How the replay compares with the recording.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Comparison {
    /// Ticks replayed.
    pub ticks: u64,
    /// Commands compared (recorded with the same sequence number as a tick).
    pub commands: u64,
    /// Ticks without a recorded command (the recorder dropped it).
    pub commands_missing: u64,
    /// Ticks whose mode or `f_ma` differs in any bit.
    pub ticks_differing: u64,
    /// Commands whose mode or `f_sa` differs in any bit.
    pub commands_differing: u64,
    /// The first difference, in words.
    pub first_difference: Option<String>,
    /// Largest |replayed − recorded| of `f_ma`, N.
    pub max_f_ma_diff_n: f64,
    /// Largest |replayed − recorded| of `f_sa`, N.
    pub max_f_sa_diff_n: f64,
}

impl Comparison {
    /// Every tick and command reproduced bit for bit.
    pub fn exact(&self) -> bool {
        self.ticks_differing == 0 && self.commands_differing == 0
    }
}

/// The core's input recorded in `s`.
fn input<'a>(s: &MasterState, samples: &'a mut [MasterSample; MAX_AXES]) -> TickInput<'a> {
    let n = s.x_m.len();
    for (i, out) in samples.iter_mut().enumerate().take(n) {
        *out = MasterSample {
            x_m: s.x_m.as_slice()[i],
            // Not an input of any controller (nor recorded): see `master_site::controller`.
            v_m: 0.0,
            f_h: s.f_h.as_slice()[i],
        };
    }
    let now_ns = s.master_time_ns;
    TickInput {
        now_ns,
        skipped: u64::from(s.deadlines_skipped),
        samples: &samples[..n],
        device: DeviceCondition::from_status(s.device, s.device_axis),
        received: s.slave_state.map(|state| Received {
            state,
            recv_ns: now_ns.saturating_sub(s.slave_state_age_ns),
        }),
        peer_alive: s.peer_alive,
        stopping: s.stopping,
    }
}

/// Feeds every recorded tick of `m` through `core` (with the device's own limit from
/// `device`), in order, each beside the command recorded with its sequence number.
pub fn replay(m: &MasterData, mut core: MasterCore, device: &DeviceMap) -> Result<Vec<Replayed>> {
    let n = core.axes();
    let commands: HashMap<u64, Logged<SlaveCommand>> =
        m.commands.iter().map(|c| (c.msg.seq, *c)).collect();
    let mut out = Vec::with_capacity(m.ticks.len());
    let mut samples = [MasterSample::default(); MAX_AXES];
    for t in &m.ticks {
        let s = &t.msg;
        if s.x_m.len() != n {
            bail!(
                "tick {} has {} axes, the controller {n}",
                s.seq,
                s.x_m.len()
            );
        }
        let decided = core.tick(&input(s, &mut samples))?;
        let mut f_ma = decided.f_ma;
        for (i, f) in f_ma[..n].iter_mut().enumerate() {
            *f = device.limit_n(i, *f);
        }
        out.push(Replayed {
            state: *t,
            recorded_command: commands.get(&s.seq).copied(),
            mode: decided.mode,
            command: decided.command,
            f_ma,
            f_sa: decided.f_sa,
            passivity: decided.passivity,
            energy: decided.energy,
        });
    }
    Ok(out)
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

fn same_energy(a: &PortEnergy, b: &PortEnergy) -> bool {
    let bits = |e: &PortEnergy| e.named().map(|(_, v)| v.to_bits());
    bits(a) == bits(b)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Compares the replay with the recording's ticks and commands.
pub fn compare(replayed: &[Replayed]) -> Comparison {
    let mut c = Comparison::default();
    for r in replayed {
        let (state, recorded) = (&r.state.msg, r.recorded_command.map(|c| c.msg));
        let n = state.x_m.len();
        let seq = state.seq;
        c.ticks += 1;
        let f_ma = &r.f_ma[..n];
        c.max_f_ma_diff_n = c.max_f_ma_diff_n.max(max_diff(f_ma, state.f_ma.as_slice()));
        if r.mode != state.mode
            || !same_bits(f_ma, state.f_ma.as_slice())
            || !same_energy(&r.energy, &state.energy)
        {
            c.ticks_differing += 1;
            c.first_difference.get_or_insert_with(|| {
                format!(
                    "tick {seq}: recorded mode {:?}, f_ma {:?}, {:?}; replayed {:?}, {:?}, {:?}",
                    state.mode,
                    state.f_ma.as_slice(),
                    state.energy,
                    r.mode,
                    f_ma,
                    r.energy
                )
            });
        }
        let Some(cmd) = recorded else {
            c.commands_missing += 1;
            continue;
        };
        c.commands += 1;
        let f_sa = &r.f_sa[..n];
        c.max_f_sa_diff_n = c.max_f_sa_diff_n.max(max_diff(f_sa, cmd.f_sa.as_slice()));
        if r.command != cmd.mode
            || r.passivity != cmd.passivity
            || !same_bits(f_sa, cmd.f_sa.as_slice())
        {
            c.commands_differing += 1;
            c.first_difference.get_or_insert_with(|| {
                format!(
                    "command {seq}: recorded {:?} f_sa {:?}; replayed {:?} {:?}",
                    cmd.mode,
                    cmd.f_sa.as_slice(),
                    r.command,
                    f_sa
                )
            });
        }
    }
    c
}
