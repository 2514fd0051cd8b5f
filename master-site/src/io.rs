//! The master's Zenoh side: publishers of commands, master states and events; the subscriber
//! of slave states — site-common's one receive path ([`teleop_site::receive`]) with the
//! master's checks, whose callback validates each state, records it and queues it with its
//! receipt time for the loop; the liveliness token and the watch on the slave's. Everything
//! the loop touches per tick is a lock-free queue, an atomic read or a publisher put. The
//! callback allocates nothing: a rejection's detail is an inline
//! [`Reason`](teleop_protocol::Reason), and the sequence rule is the slave's
//! ([`teleop_site::sequence`]).

use std::sync::Arc;

use anyhow::{Context, Result};
use teleop_protocol::recorder::RecorderHandle;
use teleop_protocol::{
    CdrMessage, FaultCode, ProtocolError, SessionName, SiteName, SlaveState, Topic,
};
use teleop_site::clock::PeerNs;
use teleop_site::events::{reason, EventSink};
use teleop_site::qos::TopicPublisher;
use teleop_site::receive::{self, Inbox, Receiver, RejectReason, Rejected, Validate};
use teleop_site::zenoh::pubsub::Subscriber;
use teleop_site::zenoh::Session;
use teleop_site::PeerWatch;

/// A slave state with the master-clock time it was received: the tick core's input (the
/// receive path's sample without its arrival number, which only orders rejections).
#[derive(Clone, Copy, Debug)]
pub struct Received {
    /// The state.
    pub state: SlaveState,
    /// Receipt time, ns (master clock).
    pub recv_ns: u64,
}

/// Why a slave state was rejected (index into [`RejectCounts`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StateReject {
    /// Malformed bytes, bad axis count or enum value.
    Invalid = 0,
    /// NaN or infinity.
    NonFinite = 1,
    /// Another session's state.
    WrongSession = 2,
    /// Axis count differs from `--axes`.
    AxisCount = 3,
    /// Sequence number not newer than the last accepted.
    StaleSequence = 4,
}

impl StateReject {
    /// Every reason, in the order of the summary.
    pub const ALL: [StateReject; 5] = [
        Self::Invalid,
        Self::NonFinite,
        Self::WrongSession,
        Self::AxisCount,
        Self::StaleSequence,
    ];

    /// Name used in summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::Invalid => "invalid",
            Self::NonFinite => "non_finite",
            Self::WrongSession => "wrong_session",
            Self::AxisCount => "axis_count",
            Self::StaleSequence => "stale_sequence",
        }
    }

    fn fault(self) -> FaultCode {
        match self {
            Self::Invalid | Self::AxisCount => FaultCode::InvalidCommand,
            Self::NonFinite => FaultCode::NonFinite,
            Self::WrongSession => FaultCode::WrongSession,
            Self::StaleSequence => FaultCode::StaleSequence,
        }
    }
}

impl RejectReason for StateReject {
    const ALL: &'static [StateReject] = &StateReject::ALL;

    fn name(self) -> &'static str {
        StateReject::name(self)
    }

    fn fault(self) -> FaultCode {
        StateReject::fault(self)
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// What the state subscriber shares with the loop (site-common's one receive path).
pub type StateInbox = Inbox<SlaveState, StateReject>;

/// The master's checks of a slave state (the sequence rule is the receive path's).
#[derive(Clone, Copy, Debug)]
struct StateValidator {
    session: SessionName,
    axes: usize,
}

impl Validate for StateValidator {
    type Msg = SlaveState;
    type Reason = StateReject;
    const STALE_SEQUENCE: StateReject = StateReject::StaleSequence;
    const NOUN: &'static str = "state";
    // The recording holds the states the loop could use: the report's round trips and
    // tracking read them.
    const RECORD_REJECTED: bool = false;

    // The error is inline by design (a 200-byte reason): rejecting a flood of bad states
    // allocates nothing, as the slave's validator does.
    #[allow(clippy::result_large_err)]
    fn check(
        &self,
        bytes: &[u8],
    ) -> std::result::Result<SlaveState, Rejected<SlaveState, StateReject>> {
        let reject = |reason, message, detail| Rejected {
            reason,
            message,
            detail,
        };
        let state = SlaveState::decode(bytes).map_err(|e| {
            let why = match e {
                ProtocolError::NonFinite { .. } => StateReject::NonFinite,
                _ => StateReject::Invalid,
            };
            reject(why, None, reason(format_args!("{e}")))
        })?;
        if state.session != self.session {
            let why = reason(format_args!(
                "session {} (expected {})",
                state.session, self.session
            ));
            return Err(reject(StateReject::WrongSession, Some(state), why));
        }
        if state.x_s.len() != self.axes {
            let why = reason(format_args!(
                "{} axes (expected {})",
                state.x_s.len(),
                self.axes
            ));
            return Err(reject(StateReject::AxisCount, Some(state), why));
        }
        Ok(state)
    }

    fn seq(msg: &SlaveState) -> u64 {
        msg.seq
    }

    fn sent_ns(msg: &SlaveState) -> PeerNs {
        PeerNs(msg.slave_time_ns)
    }
}

/// The master's Zenoh endpoints. Dropping it undeclares them and withdraws the token.
#[derive(Debug)]
pub struct MasterIo {
    /// Commands to the slave.
    pub cmd: TopicPublisher,
    /// Master states, for observers.
    pub master: TopicPublisher,
    /// Every valid slave state for the loop's playout buffer (latest-value without
    /// `--playout-ms`), the newest rejection and the counts.
    pub states: Arc<StateInbox>,
    /// The slave's presence.
    pub peer: PeerWatch,
    _state_sub: Subscriber<()>,
}

impl MasterIo {
    /// Site name of the master.
    pub const SITE: &'static str = "master";
    /// Site name of the slave.
    pub const PEER: &'static str = "slave";

    /// Declares everything on `zsession` for `session` with `axes` axes; received states are
    /// also pushed to `recorder` and queued on [`MasterIo::states`]. A state's sequence number
    /// must rise until the slave has been silent for `sequence_reset_ns` (the stale-state
    /// limit; [`teleop_site::sequence`]).
    pub fn declare(
        zsession: &Session,
        session: &SessionName,
        axes: usize,
        recorder: Option<RecorderHandle>,
        events: EventSink,
        sequence_reset_ns: u64,
    ) -> Result<Self> {
        let site = SiteName::new(Self::SITE)?;
        let peer_name = SiteName::new(Self::PEER)?;
        let states = Arc::new(StateInbox::default());
        let validator = StateValidator {
            session: *session,
            axes,
        };
        let receiver = Receiver::new(
            validator,
            sequence_reset_ns,
            Arc::clone(&states),
            recorder,
            events,
        );
        let state_sub = receive::subscribe(zsession, session, Topic::State, receiver)
            .context("subscribing to slave states")?;
        Ok(Self {
            cmd: TopicPublisher::declare(zsession, session, Topic::Cmd)?,
            master: TopicPublisher::declare(zsession, session, Topic::Master)?,
            states,
            peer: PeerWatch::start(zsession, session, &site, &peer_name)?,
            _state_sub: state_sub,
        })
    }
}
