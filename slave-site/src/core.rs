//! The slave's tick core (DESIGN.md, "Runtime", slave tick; issue 15 §1): one period of the
//! slave as a function of its inputs — the command and the rejection the tick takes (in their
//! order of arrival), whether the master's token went away, the device's reading, the tick's
//! time — to its outputs: the actuator force to apply, then (given what the device applied)
//! the state to publish, and what happened, as values ([`Note`]).
//!
//! **Pure.** No I/O, no clock read, no allocation, no lock: time comes in as the tick's
//! `now_ns` (its deadline), the device's reading and its actuation's result come in as values.
//! The loop ([`crate::tick::SlaveLoop`]) takes the inputs from the receive path, the peer watch
//! and the device, calls [`SlaveCore::step`], actuates, calls [`SlaveCore::finish`], and turns
//! the notes into events. The offline twin (`teleop_tools::twin`) drives this same core with
//! the simulated device and delay lines in place of Zenoh.

use teleop_protocol::{Axes, FaultCode, Passivity, SessionName, SlaveMode, SlaveState};
use teleop_site::tdpa::PassivityPort;

use crate::device::{DeviceError, SlaveReading};
use crate::inbox::{Received, RejectionNote};
use crate::safety::{Safety, SafetyConfig, Transition};
use crate::validate::Rejection;

/// The core's fixed settings.
#[derive(Clone, Copy, Debug)]
pub struct CoreParams {
    /// Session (stamped into each state).
    pub session: SessionName,
    /// Axes.
    pub axes: usize,
    /// Age limit of a command when taken, ns.
    pub max_age_ns: u64,
    /// Safety timing.
    pub safety: SafetyConfig,
}

/// What a tick takes in.
#[derive(Clone, Copy, Debug)]
pub struct SlaveInput {
    /// The tick's time (its deadline), site clock, ns.
    pub now_ns: u64,
    /// The command this tick takes (the newest received, or the one the playout buffer
    /// released), if there is a new one.
    pub command: Option<Received>,
    /// A rejection noted since the last tick, if any.
    pub rejection: Option<RejectionNote>,
    /// The master's liveliness token disappeared since the last tick.
    pub peer_lost: bool,
    /// The device's reading at this tick.
    pub reading: Result<SlaveReading, DeviceError>,
}

/// Why a transition happened.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cause {
    /// No valid command for the watchdog's time, ms.
    Watchdog {
        /// The watchdog's time, ms.
        ms: f64,
    },
    /// The master's liveliness token disappeared.
    PeerLost,
    /// A command was rejected.
    Invalid(Rejection),
    /// A command was applied.
    Command {
        /// Its sequence number.
        seq: u64,
    },
    /// The device failed.
    Device(&'static str),
}

/// What happened in a tick, for the loop to log and count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Note {
    /// A mode change and its cause.
    Transition(Transition, Cause),
    /// A command was too old when taken (rejected here, not on receipt): the loop counts it
    /// with the receive path's rejections.
    TooOld {
        /// Its sequence number.
        seq: u64,
        /// Its age when taken, ns.
        age_ns: u64,
    },
}

/// At most this many notes a tick: a rejection, a command (or its age), the peer, the
/// watchdog, the device's reading and its actuation.
pub const MAX_NOTES: usize = 6;

/// The notes of one tick, in the order they happened.
#[derive(Clone, Copy, Debug, Default)]
pub struct Notes {
    items: [Option<Note>; MAX_NOTES],
    len: usize,
}

impl Notes {
    fn push(&mut self, n: Note) {
        if let Some(slot) = self.items.get_mut(self.len) {
            *slot = Some(n);
            self.len += 1;
        }
    }

    /// The notes in order.
    pub fn iter(&self) -> impl Iterator<Item = Note> + '_ {
        self.items[..self.len].iter().flatten().copied()
    }
}

/// The slave's core: the mode machine, the last reading, the state's counter and the port's
/// passivity observer and controller.
#[derive(Clone, Debug)]
pub struct SlaveCore {
    params: CoreParams,
    safety: Safety,
    reading: SlaveReading,
    force: Axes,
    seq: u64,
    notes: Notes,
    /// The slave port's passivity observer (always) and controller (when the master's
    /// command says `Control`: TDPA, `teleop_site::tdpa`).
    passivity: PassivityPort,
    /// The newest command asked for the passivity controller.
    control: bool,
    /// What the controller took out of this tick's force, J.
    taken_j: f64,
}

impl SlaveCore {
    /// A core in Idle with zero force.
    pub fn new(params: CoreParams) -> Result<Self, teleop_protocol::ProtocolError> {
        let zeros = Axes::zeros(params.axes)?;
        Ok(Self {
            params,
            safety: Safety::new(params.safety, params.axes),
            reading: SlaveReading {
                x_s: zeros,
                v_s: zeros,
                f_e: zeros,
            },
            force: zeros,
            seq: 0,
            notes: Notes::default(),
            passivity: PassivityPort::unscaled(),
            control: false,
            taken_j: 0.0,
        })
    }

    /// The mode machine (for the summary).
    pub fn safety(&self) -> &Safety {
        &self.safety
    }

    /// The first half of a tick: takes the inputs and returns the actuator force to apply.
    pub fn step(&mut self, input: &SlaveInput) -> Axes {
        self.notes = Notes::default();
        let now = input.now_ns;
        let rejection_first = match (&input.command, &input.rejection) {
            (Some(c), Some(r)) => r.arrival < c.arrival,
            _ => true,
        };
        if rejection_first {
            self.take_rejection(now, input.rejection);
            self.take_command(now, input.command);
        } else {
            self.take_command(now, input.command);
            self.take_rejection(now, input.rejection);
        }
        if input.peer_lost && self.safety.mode() == SlaveMode::Engaged {
            self.fault(now, FaultCode::PeerLost, Cause::PeerLost);
        }
        if let Some(t) = self.safety.check_watchdog(now) {
            let ms = self.params.safety.watchdog_ns as f64 / 1e6;
            self.notes.push(Note::Transition(t, Cause::Watchdog { ms }));
        }
        match input.reading {
            Ok(r) => self.reading = r,
            Err(e) => self.fault(now, FaultCode::Device, Cause::Device(e.message)),
        }
        self.safety.output(now, &mut self.force);
        self.taken_j = if self.control {
            let x = self.reading.x_s;
            self.passivity
                .control(x.as_slice(), self.force.as_mut_slice())
        } else {
            0.0
        };
        self.force
    }

    /// The second half: what the device applied (or its failure, when the force stands for
    /// it) → the state to publish.
    pub fn finish(&mut self, now_ns: u64, applied: Result<Axes, DeviceError>) -> SlaveState {
        let applied = applied.unwrap_or_else(|e| {
            self.fault(now_ns, FaultCode::Device, Cause::Device(e.message));
            self.force
        });
        self.seq += 1;
        self.passivity.observe(
            self.reading.x_s.as_slice(),
            applied.as_slice(),
            self.taken_j,
        );
        SlaveState {
            energy: self.passivity.energy(),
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

    /// What happened in the last tick.
    pub fn notes(&self) -> &Notes {
        &self.notes
    }

    fn fault(&mut self, now: u64, fault: FaultCode, cause: Cause) {
        if let Some(t) = self.safety.on_fault(fault, now) {
            self.notes.push(Note::Transition(t, cause));
        }
    }

    fn take_rejection(&mut self, now: u64, rejection: Option<RejectionNote>) {
        if let Some(r) = rejection {
            self.fault(now, r.reason.fault(), Cause::Invalid(r.reason));
        }
    }

    fn take_command(&mut self, now: u64, command: Option<Received>) {
        let Some(rc) = command else { return };
        let age_ns = now.saturating_sub(rc.received_ns);
        if age_ns > self.params.max_age_ns {
            self.notes.push(Note::TooOld {
                seq: rc.msg.seq,
                age_ns,
            });
            let too_old = Rejection::TooOld;
            self.fault(now, too_old.fault(), Cause::Invalid(too_old));
            return;
        }
        self.control = rc.msg.passivity == Passivity::Control;
        self.passivity.heard(rc.msg.energy.in_j);
        if let Some(t) = self.safety.on_command(&rc.msg, rc.received_ns, now) {
            self.notes
                .push(Note::Transition(t, Cause::Command { seq: rc.msg.seq }));
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use teleop_protocol::{CommandMode, SlaveCommand};

    const MS: u64 = 1_000_000;

    fn core() -> SlaveCore {
        SlaveCore::new(CoreParams {
            session: "s".parse().unwrap(),
            axes: 1,
            max_age_ns: 10 * MS,
            safety: SafetyConfig {
                watchdog_ns: 50 * MS,
                ramp_ns: 20 * MS,
            },
        })
        .unwrap()
    }

    fn reading(x: f64) -> Result<SlaveReading, DeviceError> {
        let a = Axes::from_slice(&[x]).unwrap();
        Ok(SlaveReading {
            x_s: a,
            v_s: a,
            f_e: a,
        })
    }

    fn engage(seq: u64, f: f64, received_ns: u64, arrival: u64) -> Received {
        Received {
            msg: SlaveCommand {
                passivity: teleop_protocol::Passivity::Observe,
                energy: teleop_protocol::PortEnergy::default(),
                session: "s".parse().unwrap(),
                seq,
                send_time_ns: 0,
                mode: CommandMode::Engage,
                f_sa: Axes::from_slice(&[f]).unwrap(),
            },
            received_ns,
            arrival,
        }
    }

    fn input(now_ns: u64, command: Option<Received>) -> SlaveInput {
        SlaveInput {
            now_ns,
            command,
            rejection: None,
            peer_lost: false,
            reading: reading(0.001),
        }
    }

    fn notes(c: &SlaveCore) -> Vec<Note> {
        c.notes().iter().collect()
    }

    #[test]
    fn an_engage_command_is_applied_and_echoed_in_the_state() {
        let mut c = core();
        let f = c.step(&input(MS, Some(engage(7, 2.5, MS, 1))));
        assert_eq!(f.as_slice(), &[2.5]);
        let s = c.finish(MS, Ok(f));
        assert_eq!(
            (s.mode, s.applied_cmd_seq, s.seq),
            (SlaveMode::Engaged, 7, 1)
        );
        assert_eq!(s.x_s.as_slice(), &[0.001]);
        assert!(matches!(
            notes(&c)[..],
            [Note::Transition(_, Cause::Command { seq: 7 })]
        ));
    }

    #[test]
    fn a_command_older_than_the_limit_is_noted_and_not_applied() {
        let mut c = core();
        let f = c.step(&input(20 * MS, Some(engage(1, 2.5, 5 * MS, 1))));
        assert_eq!(f.as_slice(), &[0.0]);
        let n = notes(&c);
        assert_eq!(
            n[0],
            Note::TooOld {
                seq: 1,
                age_ns: 15 * MS
            }
        );
        assert_ne!(c.safety().mode(), SlaveMode::Engaged, "{n:?}");
    }

    #[test]
    fn a_rejection_and_a_command_are_taken_in_their_order_of_arrival() {
        let rejection = RejectionNote {
            reason: Rejection::NonFinite,
            arrival: 2,
        };
        // The command first, then the rejection: engaged, then safe.
        let mut c = core();
        let mut i = input(MS, Some(engage(1, 1.0, MS, 1)));
        i.rejection = Some(rejection);
        c.step(&i);
        assert_eq!(c.safety().mode(), SlaveMode::Safe);
        let n = notes(&c);
        assert!(
            matches!(n[0], Note::Transition(_, Cause::Command { seq: 1 })),
            "{n:?}"
        );
        assert!(matches!(
            n[1],
            Note::Transition(_, Cause::Invalid(Rejection::NonFinite))
        ));
        // The rejection first: safe before the command, which does not engage a safe slave.
        let mut c = core();
        let mut i = input(MS, Some(engage(1, 1.0, MS, 3)));
        i.rejection = Some(rejection);
        c.step(&i);
        assert!(matches!(
            notes(&c)[0],
            Note::Transition(_, Cause::Invalid(Rejection::NonFinite))
        ));
        assert_eq!(c.safety().mode(), SlaveMode::Safe, "{:?}", notes(&c));
    }

    #[test]
    fn a_device_failure_is_a_fault_and_the_state_says_the_force_asked() {
        let mut c = core();
        let f = c.step(&input(MS, Some(engage(1, 1.5, MS, 1))));
        let s = c.finish(MS, Err(DeviceError { message: "bus" }));
        assert_eq!(s.mode, SlaveMode::Safe);
        assert_eq!(s.fault, FaultCode::Device);
        assert_eq!(s.f_sa_applied, f);
        assert!(notes(&c)
            .iter()
            .any(|n| matches!(n, Note::Transition(_, Cause::Device("bus")))));
    }

    #[test]
    fn losing_the_master_while_engaged_goes_safe() {
        let mut c = core();
        c.step(&input(MS, Some(engage(1, 1.0, MS, 1))));
        let mut i = input(2 * MS, None);
        i.peer_lost = true;
        c.step(&i);
        assert_eq!(c.safety().mode(), SlaveMode::Safe);
        assert_eq!(c.safety().fault(), FaultCode::PeerLost);
    }

    /// TDPA at the slave (issue 14): with the command's `Control`, the force that would do more
    /// work on the device than the master's port has put in is cut to that budget, the cut is
    /// counted as dissipated, and the state reports the port's energy; with `Observe` the same
    /// force is applied as asked and only counted.
    #[test]
    fn the_passivity_controller_holds_the_output_to_the_masters_input() {
        let run = |passivity: Passivity| {
            let mut c = core();
            let mut last = None;
            for k in 1..=3u64 {
                let mut cmd = engage(k, 10.0, k * MS, k);
                cmd.msg.passivity = passivity;
                cmd.msg.energy.in_j = 1e-3; // the master's port has put in 1 mJ
                let x = 0.001 * k as f64; // moving along the force: 1 mm a tick
                let f = c.step(&SlaveInput {
                    reading: reading(x),
                    ..input(k * MS, Some(cmd))
                });
                last = Some((f, c.finish(k * MS, Ok(f))));
            }
            last.unwrap()
        };
        let (f, s) = run(Passivity::Control);
        // Ticks 2 and 3 would each do 10 N × 1 mm = 10 mJ on the device; the master's port has
        // put in 1 mJ: tick 2 is cut to it, tick 3 to nothing.
        assert!(s.energy.out_j <= 1e-3 + 1e-15, "{:?}", s.energy);
        assert!(f.as_slice()[0].abs() < 1e-9, "no budget left: {f:?}");
        assert!(
            (s.energy.dissipated_j - (2e-2 - 1e-3)).abs() < 1e-12,
            "{:?}",
            s.energy
        );
        let (g, o) = run(Passivity::Observe);
        assert_eq!(g.as_slice(), &[10.0]);
        assert!((o.energy.out_j - 2e-2).abs() < 1e-12 && o.energy.dissipated_j == 0.0);
    }
}
