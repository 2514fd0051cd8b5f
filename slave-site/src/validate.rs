//! Validation of incoming commands: the checks of DESIGN.md "Safety", as a plain struct with no
//! I/O — the slave's [`Validate`] for site-common's one receive path ([`teleop_site::receive`]),
//! whose callback runs it on each payload and then applies the sequence rule.
//!
//! In order, a payload is rejected when it
//! 1. does not decode as a `SlaveCommand` (bad CDR, bad names, bad enums): `decode`;
//! 2. names another session: `wrong_session`;
//! 3. has another number of axes than the site's `--axes`: `axis_count`;
//! 4. holds NaN or infinity: `non_finite`;
//! 5. asks for more than the force limit on an axis: `force_limit`;
//! 6. has a sequence number not above the last accepted one: `stale_sequence` (the receive
//!    path's rule, after these checks).
//!
//! The loop adds a seventh check when it takes the newest command: older than the age limit,
//! measured from the local receipt time (`too_old`; the two hosts' clocks are never compared).
//!
//! **Sequence epochs** ([`teleop_site::sequence`], the rule the master applies to states too).
//! Sequence numbers must increase strictly while commands keep coming. After a silence of at
//! least the watchdog time (which has tripped the watchdog, so the slave is in safe mode or
//! idle), the last accepted number is forgotten: a restarted master may begin again from 1.
//! Its commands still cannot move the slave until it engages again (see `safety`).

use teleop_protocol::{CdrMessage, FaultCode, SessionName, SlaveCommand};
use teleop_site::clock::PeerNs;
use teleop_site::events::reason as detail;
use teleop_site::receive::{RejectReason, Validate};

/// Why a command was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Rejection {
    /// Not a valid `SlaveCommand` encoding.
    Decode,
    /// Another session's command.
    WrongSession,
    /// Another number of axes than the site has.
    AxisCount,
    /// NaN or infinity in `f_sa`.
    NonFinite,
    /// `|f_sa|` above the force limit.
    ForceLimit,
    /// Sequence number not above the last accepted one.
    StaleSequence,
    /// Older than the age limit when the loop took it.
    TooOld,
}

impl Rejection {
    /// Every reason, in the order of the summary.
    pub const ALL: [Rejection; 7] = [
        Rejection::Decode,
        Rejection::WrongSession,
        Rejection::AxisCount,
        Rejection::NonFinite,
        Rejection::ForceLimit,
        Rejection::StaleSequence,
        Rejection::TooOld,
    ];

    /// Name in the summary and the log.
    pub const fn name(self) -> &'static str {
        match self {
            Rejection::Decode => "decode",
            Rejection::WrongSession => "wrong_session",
            Rejection::AxisCount => "axis_count",
            Rejection::NonFinite => "non_finite",
            Rejection::ForceLimit => "force_limit",
            Rejection::StaleSequence => "stale_sequence",
            Rejection::TooOld => "too_old",
        }
    }

    /// The fault code an event and the slave state carry for it.
    pub const fn fault(self) -> FaultCode {
        match self {
            Rejection::Decode | Rejection::AxisCount => FaultCode::InvalidCommand,
            Rejection::WrongSession => FaultCode::WrongSession,
            Rejection::NonFinite => FaultCode::NonFinite,
            Rejection::ForceLimit => FaultCode::ForceLimit,
            Rejection::StaleSequence => FaultCode::StaleSequence,
            Rejection::TooOld => FaultCode::CommandTimeout,
        }
    }
}

impl RejectReason for Rejection {
    const ALL: &'static [Rejection] = &Rejection::ALL;

    fn name(self) -> &'static str {
        Rejection::name(self)
    }

    fn fault(self) -> FaultCode {
        Rejection::fault(self)
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// A rejected command: why, the decoded command if it decoded, and a one-line detail.
pub type Rejected = teleop_site::receive::Rejected<SlaveCommand, Rejection>;

/// What a command is checked against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// The site's session.
    pub session: SessionName,
    /// The site's number of axes.
    pub axes: usize,
    /// Largest |f_sa| accepted on any axis, N.
    pub force_limit_n: f64,
    /// Silence after which the sequence baseline is forgotten, ns (the watchdog time).
    pub sequence_reset_ns: u64,
}

/// The command checks (the sequence rule is the receive path's, see the module documentation).
#[derive(Clone, Debug)]
pub struct CommandValidator {
    limits: Limits,
}

impl CommandValidator {
    /// A validator for `limits`.
    pub fn new(limits: Limits) -> Self {
        Self { limits }
    }

    /// The limits.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }
}

impl Validate for CommandValidator {
    type Msg = SlaveCommand;
    type Reason = Rejection;
    const STALE_SEQUENCE: Rejection = Rejection::StaleSequence;
    const NOUN: &'static str = "command";
    const RECORD_REJECTED: bool = true;

    // `Rejected` is inline by design (the command and a 200-byte reason): rejecting a flood of
    // bad input allocates nothing.
    #[allow(clippy::result_large_err)]
    fn check(&self, bytes: &[u8]) -> Result<SlaveCommand, Rejected> {
        let reject = |reason, message, detail| Rejected {
            reason,
            message,
            detail,
        };
        let cmd = SlaveCommand::decode_allow_non_finite(bytes)
            .map_err(|e| reject(Rejection::Decode, None, detail(format_args!("{e}"))))?;
        let c = Some(cmd);
        if cmd.session != self.limits.session {
            return Err(reject(
                Rejection::WrongSession,
                c,
                detail(format_args!(
                    "session {:?}, expected {:?}",
                    cmd.session.as_str(),
                    self.limits.session.as_str()
                )),
            ));
        }
        if cmd.f_sa.len() != self.limits.axes {
            return Err(reject(
                Rejection::AxisCount,
                c,
                detail(format_args!(
                    "{} axes, the site has {}",
                    cmd.f_sa.len(),
                    self.limits.axes
                )),
            ));
        }
        if let Some(axis) = cmd.f_sa.first_non_finite() {
            return Err(reject(
                Rejection::NonFinite,
                c,
                detail(format_args!("f_sa[{axis}] is not finite")),
            ));
        }
        let limit = self.limits.force_limit_n;
        if let Some((axis, f)) = cmd
            .f_sa
            .as_slice()
            .iter()
            .enumerate()
            .find(|(_, f)| f.abs() > limit)
        {
            return Err(reject(
                Rejection::ForceLimit,
                c,
                detail(format_args!("|f_sa[{axis}]| = {} N > {limit} N", f.abs())),
            ));
        }
        Ok(cmd)
    }

    fn seq(msg: &SlaveCommand) -> u64 {
        msg.seq
    }

    fn sent_ns(msg: &SlaveCommand) -> PeerNs {
        PeerNs(msg.send_time_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use teleop_protocol::{Axes, CommandMode};
    use teleop_site::clock::LocalNs;
    use teleop_site::events::EventSink;
    use teleop_site::receive::{Inbox, Receiver};

    fn limits() -> Limits {
        Limits {
            session: "s1".parse().unwrap(),
            axes: 2,
            force_limit_n: 10.0,
            sequence_reset_ns: 50_000_000,
        }
    }

    fn cmd(seq: u64, f: [f64; 2]) -> SlaveCommand {
        SlaveCommand {
            passivity: teleop_protocol::Passivity::Observe,
            energy: teleop_protocol::PortEnergy::default(),
            session: "s1".parse().unwrap(),
            seq,
            send_time_ns: 0,
            mode: CommandMode::Engage,
            f_sa: Axes::from_slice(&f).unwrap(),
        }
    }

    fn receiver(l: Limits) -> Receiver<CommandValidator> {
        let events = EventSink::new(l.session, "slave".parse().unwrap(), None);
        Receiver::new(
            CommandValidator::new(l),
            l.sequence_reset_ns,
            Arc::new(Inbox::default()),
            None,
            events,
        )
    }

    fn reason(v: &Receiver<CommandValidator>, c: &SlaveCommand, t: u64) -> Option<Rejection> {
        v.check(&c.encode(), t).err().map(|r| r.reason)
    }

    #[test]
    fn each_check_rejects_with_its_reason() {
        let v = receiver(limits());
        assert_eq!(reason(&v, &cmd(1, [1.0, -1.0]), 0), None);
        assert_eq!(
            v.check(b"garbage", 1).unwrap_err().reason,
            Rejection::Decode
        );
        let mut other = cmd(2, [0.0, 0.0]);
        other.session = "s2".parse().unwrap();
        assert_eq!(reason(&v, &other, 1), Some(Rejection::WrongSession));
        let one_axis = SlaveCommand {
            f_sa: Axes::from_slice(&[0.0]).unwrap(),
            ..cmd(2, [0.0, 0.0])
        };
        assert_eq!(reason(&v, &one_axis, 1), Some(Rejection::AxisCount));
        assert_eq!(
            reason(&v, &cmd(2, [f64::NAN, 0.0]), 1),
            Some(Rejection::NonFinite)
        );
        assert_eq!(
            reason(&v, &cmd(2, [0.0, -10.5]), 1),
            Some(Rejection::ForceLimit)
        );
        assert_eq!(
            reason(&v, &cmd(1, [0.0, 0.0]), 1),
            Some(Rejection::StaleSequence)
        );
        // Rejections did not move the baseline: 2 is still new.
        assert_eq!(reason(&v, &cmd(2, [10.0, -10.0]), 1), None);
        let r = v.check(&cmd(2, [0.0, 0.0]).encode(), 2).unwrap_err();
        assert_eq!(r.detail.as_str(), "seq 2 after 2");
    }

    #[test]
    fn the_sequence_baseline_is_forgotten_after_a_watchdog_of_silence() {
        let v = receiver(limits());
        assert_eq!(reason(&v, &cmd(500, [0.0, 0.0]), 0), None);
        assert_eq!(
            reason(&v, &cmd(1, [0.0, 0.0]), 49_999_999),
            Some(Rejection::StaleSequence)
        );
        assert_eq!(reason(&v, &cmd(1, [0.0, 0.0]), 50_000_000), None);
        assert_eq!(reason(&v, &cmd(2, [0.0, 0.0]), 50_000_001), None);
    }

    #[test]
    fn a_payload_counts_once_by_its_reason_and_a_valid_one_reaches_the_feed() {
        let inbox = Arc::new(Inbox::default());
        let l = limits();
        let events = EventSink::new(l.session, "slave".parse().unwrap(), None);
        let rx = Receiver::new(
            CommandValidator::new(l),
            l.sequence_reset_ns,
            Arc::clone(&inbox),
            None,
            events,
        );
        rx.on_payload(&cmd(1, [1.0, 0.0]).encode(), 10);
        rx.on_payload(&cmd(2, [0.0, 99.0]).encode(), 20);
        rx.on_payload(&cmd(1, [0.0, 0.0]).encode(), 30);
        assert_eq!(inbox.rejected_of(Rejection::ForceLimit), 1);
        assert_eq!(inbox.rejected_of(Rejection::StaleSequence), 1);
        assert_eq!(inbox.rejected_total(), 2);
        let note = inbox.rejection.load().unwrap().0;
        assert_eq!((note.reason, note.arrival), (Rejection::StaleSequence, 3));
        let mut loop_side = teleop_site::playout::Playout::latest();
        loop_side.drain(&inbox.feed, |_| {});
        let got = loop_side.release(LocalNs(40)).unwrap().value;
        assert_eq!((got.msg.seq, got.received_ns, got.arrival), (1, 10, 1));
        assert!(
            loop_side.release(LocalNs(50)).is_none(),
            "one sample, handed over once"
        );
    }
}
