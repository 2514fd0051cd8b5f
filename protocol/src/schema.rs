//! ros2msg schema text of every message, as stored in MCAP schema records (encoding
//! `ros2msg`), so that Foxglove, the `mcap` CLI and `mcap-ros2-support` decode recordings.
//!
//! The text follows the ROS 2 `.msg` format; a message with a nested type carries the nested
//! definition after a line of `=` and a `MSG: <package>/<name>` line, as rosbag2 writes it.
//! Enumerations are `uint8` fields with their values as constants. Arrays are unbounded
//! sequences in the schema (`float64[]`); the decoder enforces 1 to 6 axes and the string
//! capacities noted in the comments.

/// ROS package of the messages.
pub const PACKAGE: &str = "teleop_msgs";
/// MCAP message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "cdr";
/// MCAP schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "ros2msg";

/// Schema name of [`SlaveCommand`](crate::SlaveCommand).
pub const SLAVE_COMMAND_NAME: &str = "teleop_msgs/msg/SlaveCommand";
/// Schema name of [`SlaveState`](crate::SlaveState).
pub const SLAVE_STATE_NAME: &str = "teleop_msgs/msg/SlaveState";
/// Schema name of [`MasterState`](crate::MasterState).
pub const MASTER_STATE_NAME: &str = "teleop_msgs/msg/MasterState";
/// Schema name of [`Event`](crate::Event).
pub const EVENT_NAME: &str = "teleop_msgs/msg/Event";

/// Schema text of [`SlaveCommand`](crate::SlaveCommand).
pub const SLAVE_COMMAND: &str = "\
# Slave actuator command, master to slave, on teleop/<session>/cmd.
# Arrays hold one value per axis, 1 to 6 axes.
uint8 MODE_DISENGAGE=0
uint8 MODE_ENGAGE=1
uint8 PASSIVITY_OBSERVE=0
uint8 PASSIVITY_CONTROL=1
string session # at most 64 characters of [A-Za-z0-9_-]
uint64 seq # one per master tick, from 1
uint64 send_time_ns # master clock at send
uint8 mode # MODE_*
float64[] f_sa # slave actuator force, N
uint8 passivity # PASSIVITY_*: whether the slave's passivity controller acts
float64 energy_in_j # master port: energy into the network so far, J (slave-equivalent)
float64 energy_out_j # master port: energy out of the network so far, J
float64 energy_dissipated_j # master port: taken out by its passivity controller, J
";

/// Schema text of [`SlaveState`](crate::SlaveState) (without the header comment it is also the
/// nested definition inside [`MASTER_STATE`]).
pub const SLAVE_STATE: &str = "\
# Slave state, slave to master, on teleop/<session>/state.
# Arrays hold one value per axis, 1 to 6 axes, all of the same length.
uint8 MODE_IDLE=0
uint8 MODE_ENGAGED=1
uint8 MODE_SAFE=2
uint8 FAULT_NONE=0
uint8 FAULT_COMMAND_TIMEOUT=1
uint8 FAULT_INVALID_COMMAND=2
uint8 FAULT_NON_FINITE=3
uint8 FAULT_WRONG_SESSION=4
uint8 FAULT_STALE_SEQUENCE=5
uint8 FAULT_FORCE_LIMIT=6
uint8 FAULT_RATE_LIMIT=7
uint8 FAULT_DEVICE=8
uint8 FAULT_PEER_LOST=9
uint8 FAULT_STATE_TIMEOUT=10
uint8 FAULT_DIVERGENCE=11
string session # at most 64 characters of [A-Za-z0-9_-]
uint64 seq # one per slave tick, from 1
uint64 slave_time_ns # slave clock at sampling
uint64 applied_cmd_seq # seq of the command applied this tick, 0 for none
float64[] x_s # slave position, m
float64[] v_s # slave velocity, m/s
float64[] f_e # measured contact force, N
float64[] f_sa_applied # actuator force applied, N
uint8 mode # MODE_*
uint8 fault # FAULT_*
float64 energy_in_j # slave port: energy into the network so far, J
float64 energy_out_j # slave port: energy out of the network so far, J
float64 energy_dissipated_j # slave port: taken out by its passivity controller, J
";

/// Schema text of [`MasterState`](crate::MasterState), with the nested `SlaveState`.
pub const MASTER_STATE: &str = concat!(
    "\
# Master site state, on teleop/<session>/master and in recordings.
# Arrays hold one value per axis, 1 to 6 axes, all of the same length.
uint8 MODE_IDLE=0
uint8 MODE_ENGAGED=1
uint8 MODE_FADING=2
uint8 MODE_SAFE=3
uint8 DEVICE_READY=0
uint8 DEVICE_NO_READING=1
uint8 DEVICE_STALE=2
uint8 DEVICE_FAULT=3
uint8 DEVICE_OUTSIDE_WORKSPACE=4
uint8 DEVICE_NOT_ENABLED=5
string session # at most 64 characters of [A-Za-z0-9_-]
uint64 seq # master tick, from 1
uint64 master_time_ns # master clock at the tick
float64[] x_m # master position, m
float64[] f_h # hand force, N
float64[] f_ma # master actuator force, N
uint8 mode # MODE_*
teleop_msgs/SlaveState[<=1] slave_state # the slave state used, empty before the first
uint64 slave_state_age_ns # time since that slave state was received, master clock
uint8 device # DEVICE_*: what the master device's reading said at the tick
uint8 device_axis # the axis DEVICE_OUTSIDE_WORKSPACE names, 0 otherwise
bool peer_alive # the slave's liveliness token was present
uint32 deadlines_skipped # deadlines skipped just before this tick (caught up over)
bool stopping # the loop was asked to stop by this tick (it fades out and disengages)
float64 energy_in_j # master port: energy into the network so far, J (slave-equivalent)
float64 energy_out_j # master port: energy out of the network so far, J
float64 energy_dissipated_j # master port: taken out by its passivity controller, J
================================================================================
MSG: teleop_msgs/SlaveState
",
    "\
uint8 MODE_IDLE=0
uint8 MODE_ENGAGED=1
uint8 MODE_SAFE=2
uint8 FAULT_NONE=0
uint8 FAULT_COMMAND_TIMEOUT=1
uint8 FAULT_INVALID_COMMAND=2
uint8 FAULT_NON_FINITE=3
uint8 FAULT_WRONG_SESSION=4
uint8 FAULT_STALE_SEQUENCE=5
uint8 FAULT_FORCE_LIMIT=6
uint8 FAULT_RATE_LIMIT=7
uint8 FAULT_DEVICE=8
uint8 FAULT_PEER_LOST=9
uint8 FAULT_STATE_TIMEOUT=10
uint8 FAULT_DIVERGENCE=11
string session
uint64 seq
uint64 slave_time_ns
uint64 applied_cmd_seq
float64[] x_s
float64[] v_s
float64[] f_e
float64[] f_sa_applied
uint8 mode
uint8 fault
float64 energy_in_j
float64 energy_out_j
float64 energy_dissipated_j
"
);

/// Schema text of [`Event`](crate::Event).
pub const EVENT: &str = "\
# A site's state transition, warning or fault, on teleop/<session>/events.
uint8 KIND_TRANSITION=0
uint8 KIND_WARNING=1
uint8 KIND_FAULT=2
uint8 FAULT_NONE=0
uint8 FAULT_COMMAND_TIMEOUT=1
uint8 FAULT_INVALID_COMMAND=2
uint8 FAULT_NON_FINITE=3
uint8 FAULT_WRONG_SESSION=4
uint8 FAULT_STALE_SEQUENCE=5
uint8 FAULT_FORCE_LIMIT=6
uint8 FAULT_RATE_LIMIT=7
uint8 FAULT_DEVICE=8
uint8 FAULT_PEER_LOST=9
uint8 FAULT_STATE_TIMEOUT=10
uint8 FAULT_DIVERGENCE=11
string session # at most 64 characters of [A-Za-z0-9_-]
string site # reporting site, at most 64 characters of [A-Za-z0-9_-]
uint64 time_ns # site clock at the event
uint8 kind # KIND_*
uint8 fault # FAULT_*, FAULT_NONE unless kind is KIND_FAULT
string reason # at most 200 bytes of UTF-8
";
