//! The messages the sites exchange and record.
//!
//! Every message is `Copy` and holds no heap data: axis arrays are [`Axes`] (1 to 6 values
//! inline), names are [`SessionName`]/[`SiteName`], an event's reason is an inline [`Reason`].
//! So a message can be built, encoded, decoded and queued for recording in the control loop
//! without allocating. Field order here is the field order on the wire (see [`crate::schema`]).
//!
//! Sequence numbers start at 1; 0 means "none" (for example a slave state before any command).
//! Times are nanoseconds on the sender's clock unless the name says otherwise.

use serde::{Deserialize, Serialize};

use crate::error::{ProtocolError, Result};
use crate::keys::{SessionName, SiteName, Topic};
use crate::text::InlineStr;

/// Most axes a message carries.
pub const MAX_AXES: usize = 6;
/// Capacity of an event's reason, in bytes.
pub const REASON_CAPACITY: usize = 200;

/// An event's reason: at most [`REASON_CAPACITY`] bytes of UTF-8, stored inline.
pub type Reason = InlineStr<REASON_CAPACITY>;

/// One value per axis, 1 to [`MAX_AXES`] axes, stored inline.
#[derive(Clone, Copy, Serialize, Deserialize)]
#[serde(try_from = "Vec<f64>", into = "Vec<f64>")]
pub struct Axes {
    len: u8,
    v: [f64; MAX_AXES],
}

impl Axes {
    /// Copies `values`; an error unless it has 1 to 6 elements.
    pub fn from_slice(values: &[f64]) -> Result<Self> {
        if values.is_empty() || values.len() > MAX_AXES {
            return Err(ProtocolError::AxisCount {
                field: "axes",
                count: values.len() as u64,
            });
        }
        let mut v = [0.0; MAX_AXES];
        v[..values.len()].copy_from_slice(values);
        Ok(Self {
            len: values.len() as u8,
            v,
        })
    }

    /// `n` zeros; an error unless `n` is 1 to 6.
    pub fn zeros(n: usize) -> Result<Self> {
        if n == 0 || n > MAX_AXES {
            return Err(ProtocolError::AxisCount {
                field: "axes",
                count: n as u64,
            });
        }
        Ok(Self {
            len: n as u8,
            v: [0.0; MAX_AXES],
        })
    }

    /// The values.
    pub fn as_slice(&self) -> &[f64] {
        &self.v[..usize::from(self.len)]
    }

    /// The values, mutable (the number of axes is fixed).
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.v[..usize::from(self.len)]
    }

    /// Number of axes (1 to 6).
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    /// Always false: an `Axes` has at least one axis.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Index of the first NaN or infinite value.
    pub fn first_non_finite(&self) -> Option<usize> {
        self.as_slice().iter().position(|x| !x.is_finite())
    }
}

impl PartialEq for Axes {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl std::fmt::Debug for Axes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.as_slice()).finish()
    }
}

impl TryFrom<Vec<f64>> for Axes {
    type Error = ProtocolError;
    fn try_from(v: Vec<f64>) -> Result<Self> {
        Self::from_slice(&v)
    }
}

impl From<Axes> for Vec<f64> {
    fn from(a: Axes) -> Vec<f64> {
        a.as_slice().to_vec()
    }
}

/// Declares a `u8`-coded enumeration with its wire values and a checked conversion.
macro_rules! wire_enum {
    ($(#[$doc:meta])* $name:ident, $field:literal { $($(#[$vdoc:meta])* $var:ident = $val:literal),+ $(,)? }) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
        #[serde(rename_all = "snake_case")]
        #[repr(u8)]
        pub enum $name {
            $($(#[$vdoc])* $var = $val),+
        }

        impl $name {
            /// The wire value.
            pub const fn to_u8(self) -> u8 {
                self as u8
            }

            /// The variant with wire value `value`.
            pub fn from_u8(value: u8) -> Result<Self> {
                match value {
                    $($val => Ok(Self::$var),)+
                    _ => Err(ProtocolError::InvalidEnum { field: $field, value }),
                }
            }
        }
    };
}

wire_enum!(
    /// What the master asks of the slave.
    CommandMode, "mode" {
        /// Stop following: the slave ramps its actuator to zero and holds on its local loop.
        Disengage = 0,
        /// Follow the command.
        Engage = 1,
    }
);

wire_enum!(
    /// The slave site's mode.
    SlaveMode, "mode" {
        /// Not following commands (before the first engage).
        Idle = 0,
        /// Applying the master's commands.
        Engaged = 1,
        /// Fallen back to the safe state after a fault; waits for a new engage.
        Safe = 2,
    }
);

wire_enum!(
    /// The master site's controller mode.
    MasterMode, "mode" {
        /// Controller not running, no command sent.
        Idle = 0,
        /// Controller running with fresh slave states.
        Engaged = 1,
        /// Slave state stale: force feedback fading to zero.
        Fading = 2,
        /// Fallen back to the safe state (no force feedback, slave disengaged).
        Safe = 3,
    }
);

wire_enum!(
    /// Why a site left normal operation (0 = no fault).
    FaultCode, "fault" {
        /// No fault.
        None = 0,
        /// No valid command within the age limit (watchdog).
        CommandTimeout = 1,
        /// A command failed validation (decode error, axis count).
        InvalidCommand = 2,
        /// A command carried NaN or infinity.
        NonFinite = 3,
        /// A message of another session arrived.
        WrongSession = 4,
        /// A command's sequence number was not newer than the last one applied.
        StaleSequence = 5,
        /// A force limit was hit.
        ForceLimit = 6,
        /// A rate limit was hit.
        RateLimit = 7,
        /// The device driver reported an error.
        Device = 8,
        /// The peer's liveliness token disappeared.
        PeerLost = 9,
        /// The slave's state is older than the master accepts.
        StateTimeout = 10,
        /// The closed loop diverged (a position beyond the workspace, or the controller's
        /// output pinned at the force limit): the master faded out and stopped.
        Divergence = 11,
    }
);

wire_enum!(
    /// What a site's device reading said at a tick (the site judges it in this order; see
    /// `teleop_site::device_port`). A simulated device is always `Ready`.
    DeviceStatus, "device" {
        /// A fresh reading, no fault, inside the workspace, enable set.
        Ready = 0,
        /// No valid reading yet.
        NoReading = 1,
        /// The newest reading is older than the device timeout.
        Stale = 2,
        /// The device reports a fault.
        Fault = 3,
        /// An axis is outside its workspace (which one: `device_axis`).
        OutsideWorkspace = 4,
        /// The enable bit is clear (deadman released, robot not ready).
        NotEnabled = 5,
    }
);

wire_enum!(
    /// What an [`Event`] reports.
    EventKind, "kind" {
        /// The site changed mode; the reason says from what to what and why.
        Transition = 0,
        /// Something unusual that did not change the mode.
        Warning = 1,
        /// A fault; [`Event::fault`] says which.
        Fault = 2,
    }
);

wire_enum!(
    /// What the slave's passivity controller does (time-domain passivity, issue 14; see
    /// [`PortEnergy`]).
    Passivity, "passivity" {
        /// The slave observes its port's energy and reports it; its force is not changed.
        Observe = 0,
        /// The slave's passivity controller also dissipates what its port would put out beyond
        /// what the master's port has put in (TDPA; `teleop_site::tdpa`).
        Control = 1,
    }
);

/// The energy one site's device port has exchanged with the network since the site started,
/// as its passivity observer counts it (`teleop_site::tdpa`): the network is everything
/// between the two devices' actuators — the controller and the link. Master-side energies are
/// in slave-equivalent units (the master's force divided by n_f, its displacement by n_p), so
/// the two ports' energies add up. All in J, all non-decreasing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PortEnergy {
    /// Energy that flowed from the device into the network.
    pub in_j: f64,
    /// Energy that flowed from the network into the device.
    pub out_j: f64,
    /// Energy the site's passivity controller took out of what the network would have put
    /// out (0 while it only observes).
    pub dissipated_j: f64,
}

impl PortEnergy {
    /// The fields with their names, for validation.
    pub const fn named(&self) -> [(&'static str, f64); 3] {
        [
            ("energy_in_j", self.in_j),
            ("energy_out_j", self.out_j),
            ("energy_dissipated_j", self.dissipated_j),
        ]
    }
}

/// Master → slave, every master tick, on `teleop/<session>/cmd`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SlaveCommand {
    /// Session the command belongs to; the slave rejects other sessions.
    pub session: SessionName,
    /// Sequence number, one per master tick, from 1.
    pub seq: u64,
    /// Master clock when the command was sent.
    pub send_time_ns: u64,
    /// Engage or disengage.
    pub mode: CommandMode,
    /// Slave actuator force per axis, N.
    pub f_sa: Axes,
    /// Whether the slave's passivity controller acts.
    pub passivity: Passivity,
    /// The master port's energy at this tick (the slave's controller uses `in_j`).
    pub energy: PortEnergy,
}

/// Slave → master, every slave tick, on `teleop/<session>/state`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SlaveState {
    /// Session the state belongs to.
    pub session: SessionName,
    /// Sequence number, one per slave tick, from 1.
    pub seq: u64,
    /// Slave clock when the state was sampled.
    pub slave_time_ns: u64,
    /// Sequence number of the command applied in this tick (0: none yet). The master takes
    /// its own send time of that command to measure the round trip with its clock alone.
    pub applied_cmd_seq: u64,
    /// Slave position per axis, m.
    pub x_s: Axes,
    /// Slave velocity per axis, m/s.
    pub v_s: Axes,
    /// Measured contact force per axis, N.
    pub f_e: Axes,
    /// Actuator force actually applied per axis (after limits and ramps), N.
    pub f_sa_applied: Axes,
    /// Slave mode.
    pub mode: SlaveMode,
    /// Current fault (`None` when healthy).
    pub fault: FaultCode,
    /// The slave port's energy after this tick (the master's controller uses `in_j`).
    pub energy: PortEnergy,
}

/// Master site state, every master tick: recorded, and published on `teleop/<session>/master`
/// for observers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MasterState {
    /// Session.
    pub session: SessionName,
    /// Master tick number, from 1 (the same as the tick's command `seq`).
    pub seq: u64,
    /// Master clock at the tick.
    pub master_time_ns: u64,
    /// Master position per axis, m.
    pub x_m: Axes,
    /// Hand force on the master per axis, N.
    pub f_h: Axes,
    /// Master actuator force per axis, N.
    pub f_ma: Axes,
    /// Controller mode.
    pub mode: MasterMode,
    /// The slave state the controller used this tick (`None` before the first one arrived).
    pub slave_state: Option<SlaveState>,
    /// How long before this tick (master clock) that slave state was received; 0 without one.
    pub slave_state_age_ns: u64,
    // What follows are the rest of the master tick core's inputs, so that a recording can be
    // replayed through the core bit for bit (`master-site replay`).
    /// What the master device's reading said at this tick.
    pub device: DeviceStatus,
    /// The axis a `DeviceStatus::OutsideWorkspace` names (0 otherwise).
    pub device_axis: u8,
    /// The slave's liveliness token was present at this tick.
    pub peer_alive: bool,
    /// Deadlines the host made the loop skip just before this tick (it caught up over them).
    pub deadlines_skipped: u32,
    /// The loop has been asked to stop (the scenario's end, a stop request or a divergence
    /// trip) by this tick: it fades out and disengages.
    pub stopping: bool,
    /// The master port's energy after this tick.
    pub energy: PortEnergy,
}

/// A site's state transition, warning or fault, on `teleop/<session>/events`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Session.
    pub session: SessionName,
    /// Site that reports it (`master`, `slave`, …).
    pub site: SiteName,
    /// Site clock at the event.
    pub time_ns: u64,
    /// Transition, warning or fault.
    pub kind: EventKind,
    /// The fault, for `kind == Fault` (and the cause of a transition into a safe state).
    pub fault: FaultCode,
    /// Human-readable reason, at most [`REASON_CAPACITY`] bytes.
    pub reason: Reason,
}

/// Any of the four messages, as queued by the recorder and returned by the reader.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type")]
// Messages are inline by design (no heap, `Copy`, queued by value in the recorder), so the
// variants differ in size; a `MasterState` is under 600 bytes.
#[allow(clippy::large_enum_variant)]
pub enum Message {
    /// A [`SlaveCommand`].
    SlaveCommand(SlaveCommand),
    /// A [`SlaveState`].
    SlaveState(SlaveState),
    /// A [`MasterState`].
    MasterState(MasterState),
    /// An [`Event`].
    Event(Event),
}

impl Message {
    /// The topic this kind of message is published on.
    pub const fn topic(&self) -> Topic {
        match self {
            Message::SlaveCommand(_) => Topic::Cmd,
            Message::SlaveState(_) => Topic::State,
            Message::MasterState(_) => Topic::Master,
            Message::Event(_) => Topic::Events,
        }
    }

    /// The sender's time stamp (MCAP publish time).
    pub const fn stamp_ns(&self) -> u64 {
        match self {
            Message::SlaveCommand(m) => m.send_time_ns,
            Message::SlaveState(m) => m.slave_time_ns,
            Message::MasterState(m) => m.master_time_ns,
            Message::Event(m) => m.time_ns,
        }
    }

    /// The session named in the message.
    pub const fn session(&self) -> &SessionName {
        match self {
            Message::SlaveCommand(m) => &m.session,
            Message::SlaveState(m) => &m.session,
            Message::MasterState(m) => &m.session,
            Message::Event(m) => &m.session,
        }
    }
}

macro_rules! into_message {
    ($($t:ident),+) => {$(
        impl From<$t> for Message {
            fn from(m: $t) -> Message {
                Message::$t(m)
            }
        }
    )+};
}
into_message!(SlaveCommand, SlaveState, MasterState, Event);
