//! The slave's mode machine: watchdog, safe mode, the ramp to zero force and re-engaging.
//! A plain struct stepped by the loop (no I/O, no allocation), so each rule is unit-tested.
//!
//! ```text
//!            valid Engage                      watchdog, invalid input, device fault
//!   Idle ───────────────────▶ Engaged ──────────────────────────────────────────▶ Safe
//!    ▲  ◀───────────────────    │                                                   │
//!    │     valid Disengage      │ invalid input (also from Idle)                    │
//!    │                          ▼                                                   │
//!    └─────────────────────── valid Disengage ◀────────────────────────────────────┘
//! ```
//!
//! - **Engaged**: the actuator applies the newest valid command's `f_sa`.
//! - **Watchdog**: engaged, and no valid command received for `watchdog_ns` (receipt times,
//!   site clock) → Safe, fault `CommandTimeout`. Checked every tick, so it trips within the
//!   watchdog time plus one period.
//! - **Invalid input** (any rejected command) → Safe with the rejection's fault, from Idle or
//!   Engaged.
//! - **Ramp**: on leaving Engaged (to Safe or Idle) the actuator force goes linearly from what
//!   was applied to zero in `ramp_ns` (default 20 ms), then stays zero: the device holds on its
//!   local PD loop. With `ramp_ns = 0` it drops to zero at once.
//! - **Leaving Safe**: only through the master engaging again, which takes two steps: a valid
//!   *Disengage* command (Safe → Idle; the fault is cleared), then a valid *Engage* command
//!   (Idle → Engaged). Engage commands received in Safe are ignored (not applied, not echoed),
//!   so a master that kept sending Engage through an outage cannot resume by itself.
//! - **Echo**: `applied_seq` is the sequence number of the last command acted upon: each Engage
//!   applied in Idle/Engaged and each Disengage. The master sees its Disengage got through when
//!   the state echoes it with mode Idle, and may then engage.

use teleop_protocol::{Axes, CommandMode, FaultCode, SlaveCommand, SlaveMode, MAX_AXES};

/// Timing of the machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SafetyConfig {
    /// Longest silence while engaged, ns.
    pub watchdog_ns: u64,
    /// Length of the ramp to zero, ns.
    pub ramp_ns: u64,
}

/// A mode change, for the event log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Transition {
    /// Mode before.
    pub from: SlaveMode,
    /// Mode after.
    pub to: SlaveMode,
    /// Cause (None for a commanded change).
    pub fault: FaultCode,
}

/// The mode machine. See the module documentation.
#[derive(Clone, Debug)]
pub struct Safety {
    config: SafetyConfig,
    axes: usize,
    mode: SlaveMode,
    fault: FaultCode,
    /// Receipt time of the last valid command (any mode), ns.
    last_valid_ns: Option<u64>,
    target: [f64; MAX_AXES],
    /// Last output, per axis.
    output: [f64; MAX_AXES],
    ramp_from: [f64; MAX_AXES],
    ramp_start_ns: u64,
    applied_seq: u64,
    watchdog_trips: u64,
    safe_entries: u64,
    commands_applied: u64,
}

impl Safety {
    /// Idle, zero force, for `axes` axes (1 to 6).
    pub fn new(config: SafetyConfig, axes: usize) -> Self {
        Self {
            config,
            axes: axes.clamp(1, MAX_AXES),
            mode: SlaveMode::Idle,
            fault: FaultCode::None,
            last_valid_ns: None,
            target: [0.0; MAX_AXES],
            output: [0.0; MAX_AXES],
            ramp_from: [0.0; MAX_AXES],
            ramp_start_ns: 0,
            applied_seq: 0,
            watchdog_trips: 0,
            safe_entries: 0,
            commands_applied: 0,
        }
    }

    /// Current mode.
    pub fn mode(&self) -> SlaveMode {
        self.mode
    }

    /// Current fault (`None` unless in Safe).
    pub fn fault(&self) -> FaultCode {
        self.fault
    }

    /// Sequence number of the last command acted upon (0: none).
    pub fn applied_seq(&self) -> u64 {
        self.applied_seq
    }

    /// Watchdog trips so far.
    pub fn watchdog_trips(&self) -> u64 {
        self.watchdog_trips
    }

    /// Entries into Safe so far (any cause).
    pub fn safe_entries(&self) -> u64 {
        self.safe_entries
    }

    /// Engage commands applied so far.
    pub fn commands_applied(&self) -> u64 {
        self.commands_applied
    }

    fn start_ramp(&mut self, now_ns: u64) {
        self.ramp_from = self.output;
        self.ramp_start_ns = now_ns;
        self.target = [0.0; MAX_AXES];
    }

    fn go(&mut self, to: SlaveMode, fault: FaultCode, now_ns: u64) -> Option<Transition> {
        let from = self.mode;
        if from == to {
            return None;
        }
        if from == SlaveMode::Engaged {
            self.start_ramp(now_ns);
        }
        if to == SlaveMode::Safe {
            self.safe_entries += 1;
        }
        self.mode = to;
        self.fault = fault;
        Some(Transition { from, to, fault })
    }

    /// A valid command received at `received_ns`, taken by the loop at `now_ns`.
    pub fn on_command(
        &mut self,
        cmd: &SlaveCommand,
        received_ns: u64,
        now_ns: u64,
    ) -> Option<Transition> {
        self.last_valid_ns = Some(received_ns);
        match (self.mode, cmd.mode) {
            (SlaveMode::Safe, CommandMode::Engage) => None,
            (_, CommandMode::Disengage) => {
                self.applied_seq = cmd.seq;
                self.go(SlaveMode::Idle, FaultCode::None, now_ns)
            }
            (SlaveMode::Idle | SlaveMode::Engaged, CommandMode::Engage) => {
                self.applied_seq = cmd.seq;
                self.commands_applied += 1;
                let n = self.axes.min(cmd.f_sa.len());
                self.target = [0.0; MAX_AXES];
                self.target[..n].copy_from_slice(&cmd.f_sa.as_slice()[..n]);
                self.go(SlaveMode::Engaged, FaultCode::None, now_ns)
            }
        }
    }

    /// A fault (rejected command, device error): Safe. In Safe already, the first fault stays.
    pub fn on_fault(&mut self, fault: FaultCode, now_ns: u64) -> Option<Transition> {
        self.go(SlaveMode::Safe, fault, now_ns)
    }

    /// The watchdog check of a tick at `now_ns`.
    pub fn check_watchdog(&mut self, now_ns: u64) -> Option<Transition> {
        if self.mode != SlaveMode::Engaged {
            return None;
        }
        let silent = self
            .last_valid_ns
            .is_none_or(|t| now_ns.saturating_sub(t) > self.config.watchdog_ns);
        if !silent {
            return None;
        }
        self.watchdog_trips += 1;
        self.go(SlaveMode::Safe, FaultCode::CommandTimeout, now_ns)
    }

    /// The actuator force of a tick at `now_ns`, written into `out` (its length is the axes).
    pub fn output(&mut self, now_ns: u64, out: &mut Axes) {
        let n = self.axes.min(out.len());
        if self.mode == SlaveMode::Engaged {
            self.output[..n].copy_from_slice(&self.target[..n]);
        } else {
            let elapsed = now_ns.saturating_sub(self.ramp_start_ns);
            let k = if self.config.ramp_ns == 0 || elapsed >= self.config.ramp_ns {
                0.0
            } else {
                1.0 - elapsed as f64 / self.config.ramp_ns as f64
            };
            for i in 0..n {
                self.output[i] = self.ramp_from[i] * k;
            }
        }
        out.as_mut_slice()[..n].copy_from_slice(&self.output[..n]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn cfg() -> SafetyConfig {
        SafetyConfig {
            watchdog_ns: 50 * MS,
            ramp_ns: 20 * MS,
        }
    }

    fn cmd(seq: u64, mode: CommandMode, f: f64) -> SlaveCommand {
        SlaveCommand {
            passivity: teleop_protocol::Passivity::Observe,
            energy: teleop_protocol::PortEnergy::default(),
            session: "s".parse().unwrap(),
            seq,
            send_time_ns: 0,
            mode,
            f_sa: Axes::from_slice(&[f]).unwrap(),
        }
    }

    fn out(s: &mut Safety, t: u64) -> f64 {
        let mut a = Axes::zeros(1).unwrap();
        s.output(t, &mut a);
        a.as_slice()[0]
    }

    #[test]
    fn watchdog_trips_and_the_force_ramps_linearly_to_zero() {
        let mut s = Safety::new(cfg(), 1);
        assert_eq!(out(&mut s, 0), 0.0);
        let t = s
            .on_command(&cmd(1, CommandMode::Engage, 8.0), 0, 0)
            .unwrap();
        assert_eq!((t.from, t.to), (SlaveMode::Idle, SlaveMode::Engaged));
        assert_eq!(out(&mut s, MS), 8.0);
        assert_eq!(
            s.check_watchdog(50 * MS),
            None,
            "exactly the watchdog time is not silence"
        );
        let t = s.check_watchdog(51 * MS).unwrap();
        assert_eq!(
            (t.to, t.fault),
            (SlaveMode::Safe, FaultCode::CommandTimeout)
        );
        assert_eq!(s.watchdog_trips(), 1);
        assert_eq!(out(&mut s, 51 * MS), 8.0);
        assert!((out(&mut s, 61 * MS) - 4.0).abs() < 1e-12);
        assert_eq!(out(&mut s, 71 * MS), 0.0);
        assert_eq!(out(&mut s, 500 * MS), 0.0);
    }

    #[test]
    fn safe_is_left_only_through_disengage_then_engage() {
        let mut s = Safety::new(cfg(), 1);
        s.on_command(&cmd(1, CommandMode::Engage, 3.0), 0, 0);
        s.on_fault(FaultCode::NonFinite, MS).unwrap();
        assert_eq!(
            (s.mode(), s.fault()),
            (SlaveMode::Safe, FaultCode::NonFinite)
        );
        // Engage keeps coming: ignored, not echoed, the watchdog does not re-trip.
        assert_eq!(
            s.on_command(&cmd(2, CommandMode::Engage, 3.0), 2 * MS, 2 * MS),
            None
        );
        assert_eq!((s.mode(), s.applied_seq()), (SlaveMode::Safe, 1));
        assert_eq!(s.check_watchdog(500 * MS), None);
        let t = s
            .on_command(&cmd(3, CommandMode::Disengage, 0.0), 3 * MS, 3 * MS)
            .unwrap();
        assert_eq!(
            (t.from, t.to, s.fault()),
            (SlaveMode::Safe, SlaveMode::Idle, FaultCode::None)
        );
        assert_eq!(s.applied_seq(), 3);
        s.on_command(&cmd(4, CommandMode::Engage, -2.0), 4 * MS, 4 * MS)
            .unwrap();
        assert_eq!((s.mode(), out(&mut s, 4 * MS)), (SlaveMode::Engaged, -2.0));
        assert_eq!(s.commands_applied(), 2);
        assert_eq!(s.safe_entries(), 1);
    }

    #[test]
    fn a_zero_ramp_drops_at_once_and_disengage_ramps_too() {
        let mut s = Safety::new(
            SafetyConfig {
                ramp_ns: 0,
                ..cfg()
            },
            1,
        );
        s.on_command(&cmd(1, CommandMode::Engage, 5.0), 0, 0);
        out(&mut s, 0);
        s.on_fault(FaultCode::ForceLimit, MS);
        assert_eq!(out(&mut s, MS), 0.0);
        let mut s = Safety::new(cfg(), 1);
        s.on_command(&cmd(1, CommandMode::Engage, 5.0), 0, 0);
        out(&mut s, 0);
        s.on_command(&cmd(2, CommandMode::Disengage, 0.0), MS, MS)
            .unwrap();
        assert!((out(&mut s, 11 * MS) - 2.5).abs() < 1e-12);
        assert_eq!(s.mode(), SlaveMode::Idle);
    }
}
