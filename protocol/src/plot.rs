//! The plot channels' messages, `/live/master` and `/live/slave`: a site's values downsampled
//! for Foxglove's Plot and State panels (the fold that makes them is `teleop_site::live_plot`).
//! The live view serves them as JSON (with the JSON schemas below); the recordings hold them
//! too, as CDR with ros2msg schemas, so the layout `deploy/foxglove/teleop-layout.json`
//! plots a recording as it plots a running session — the same topics and field names, and
//! every ROS 2 reader (`mcap_ros2`) decodes them like the recordings' other channels.
//!
//! They are not wire messages: no site sends them, and the recordings' readers in this crate
//! pass over them ([`is_plot_schema`]).

use serde::Serialize;

use crate::cdr::Writer;

/// Topic of the master's plot channel.
pub const MASTER_TOPIC: &str = "/live/master";
/// Topic of the slave's plot channel.
pub const SLAVE_TOPIC: &str = "/live/slave";

/// ros2msg schema name of [`MasterPlot`].
pub const MASTER_SCHEMA_NAME: &str = "teleop_msgs/msg/LiveMaster";
/// ros2msg schema name of [`SlavePlot`].
pub const SLAVE_SCHEMA_NAME: &str = "teleop_msgs/msg/LiveSlave";

/// ros2msg schema text of [`MasterPlot`], field for field in [`MasterPlot::encode_into`]'s order.
pub const MASTER_ROS2MSG: &str = "\
# The master's plot channel, /live/master: its values downsampled (not a wire message).
# Arrays hold one value per axis. NaN: not known yet; an empty string: no slave state yet.
float64 t_s # master clock since the first tick, s
uint64 seq
float64[] x_m # master position, m
float64[] np_x_s # n_p times the slave position the controller used, m
float64[] f_ma # master actuator force, N
float64[] nf_f_e # n_f times the environment force the controller used, N
float64[] f_h # hand force, N
float64 rtt_ms # round trip of the state used: its command sent to its receipt, ms
float64 period_max_us # longest loop period since the last message, us
float64 state_age_ms # age of the slave state used, ms
string mode
string slave_mode
string slave_fault
string device
uint64 deadlines_skipped # deadlines skipped since the last message
float64 energy_in_j # master port: energy into the network so far, J (slave-equivalent)
float64 energy_out_j # master port: energy out of the network so far, J
float64 energy_dissipated_j # master port: taken out by its passivity controller, J
float64 network_energy_j # both ports' in less out, the slave's as last received, J (NaN before)
";

/// ros2msg schema text of [`SlavePlot`], field for field in [`SlavePlot::encode_into`]'s order.
pub const SLAVE_ROS2MSG: &str = "\
# The slave's plot channel, /live/slave: its values downsampled (not a wire message).
# Arrays hold one value per axis. NaN: not known yet.
float64 t_s # slave clock since the first state, s
uint64 seq
float64[] x_s # slave position, m
float64[] f_e # environment force, N
float64[] f_sa_applied # actuator force applied, N
float64 command_age_ms # age of the command the state applied, from its receipt, ms
string mode
string fault
float64 energy_in_j # slave port: energy into the network so far, J
float64 energy_out_j # slave port: energy out of the network so far, J
float64 energy_dissipated_j # slave port: taken out by its passivity controller, J
";

/// JSON schema of the master's plot messages as the live view serves them (what Foxglove lists
/// for the channel).
pub const MASTER_JSON_SCHEMA: &str = r#"{
  "title": "teleop live master",
  "type": "object",
  "properties": {
    "t_s": {"type": "number", "description": "master clock since the first tick, s"},
    "seq": {"type": "integer"},
    "x_m": {"type": "array", "items": {"type": "number"}, "description": "master position, m"},
    "np_x_s": {"type": "array", "items": {"type": "number"}, "description": "n_p times the slave position the controller used, m"},
    "f_ma": {"type": "array", "items": {"type": "number"}, "description": "master actuator force, N"},
    "nf_f_e": {"type": "array", "items": {"type": "number"}, "description": "n_f times the environment force the controller used, N"},
    "f_h": {"type": "array", "items": {"type": "number"}, "description": "hand force, N"},
    "rtt_ms": {"type": "number", "description": "round trip of the state used: its command sent to its receipt, ms"},
    "period_max_us": {"type": "number", "description": "longest loop period since the last message, us"},
    "state_age_ms": {"type": "number", "description": "age of the slave state used, ms"},
    "mode": {"type": "string"},
    "slave_mode": {"type": "string"},
    "slave_fault": {"type": "string"},
    "device": {"type": "string"},
    "deadlines_skipped": {"type": "integer", "description": "deadlines skipped since the last message"},
    "energy_in_j": {"type": "number", "description": "master port: energy into the network so far, J (slave-equivalent)"},
    "energy_out_j": {"type": "number", "description": "master port: energy out of the network so far, J"},
    "energy_dissipated_j": {"type": "number", "description": "master port: taken out by its passivity controller, J"},
    "network_energy_j": {"type": "number", "description": "both ports' in less out, the slave's as last received, J"}
  }
}"#;

/// JSON schema of the slave's plot messages.
pub const SLAVE_JSON_SCHEMA: &str = r#"{
  "title": "teleop live slave",
  "type": "object",
  "properties": {
    "t_s": {"type": "number", "description": "slave clock since the first state, s"},
    "seq": {"type": "integer"},
    "x_s": {"type": "array", "items": {"type": "number"}, "description": "slave position, m"},
    "f_e": {"type": "array", "items": {"type": "number"}, "description": "environment force, N"},
    "f_sa_applied": {"type": "array", "items": {"type": "number"}, "description": "actuator force applied, N"},
    "command_age_ms": {"type": "number", "description": "age of the command the state applied, from its receipt, ms"},
    "mode": {"type": "string"},
    "fault": {"type": "string"},
    "energy_in_j": {"type": "number", "description": "slave port: energy into the network so far, J"},
    "energy_out_j": {"type": "number", "description": "slave port: energy out of the network so far, J"},
    "energy_dissipated_j": {"type": "number", "description": "slave port: taken out by its passivity controller, J"}
  }
}"#;

/// Whether `schema_name` is a plot channel's (which the recordings' readers pass over).
pub fn is_plot_schema(schema_name: &str) -> bool {
    schema_name == MASTER_SCHEMA_NAME || schema_name == SLAVE_SCHEMA_NAME
}

/// One message of the master's plot channel. Field meanings: [`MASTER_ROS2MSG`].
#[derive(Clone, Debug, PartialEq, Serialize)]
#[allow(missing_docs)] // each field is documented in the schema text, once
pub struct MasterPlot {
    pub t_s: f64,
    pub seq: u64,
    pub x_m: Vec<f64>,
    pub np_x_s: Vec<f64>,
    pub f_ma: Vec<f64>,
    pub nf_f_e: Vec<f64>,
    pub f_h: Vec<f64>,
    pub rtt_ms: Option<f64>,
    pub period_max_us: f64,
    pub state_age_ms: Option<f64>,
    pub mode: String,
    pub slave_mode: Option<String>,
    pub slave_fault: Option<String>,
    pub device: String,
    pub deadlines_skipped: u64,
    pub energy_in_j: f64,
    pub energy_out_j: f64,
    pub energy_dissipated_j: f64,
    pub network_energy_j: Option<f64>,
}

/// One message of the slave's plot channel. Field meanings: [`SLAVE_ROS2MSG`].
#[derive(Clone, Debug, PartialEq, Serialize)]
#[allow(missing_docs)] // as above
pub struct SlavePlot {
    pub t_s: f64,
    pub seq: u64,
    pub x_s: Vec<f64>,
    pub f_e: Vec<f64>,
    pub f_sa_applied: Vec<f64>,
    pub command_age_ms: Option<f64>,
    pub mode: String,
    pub fault: String,
    pub energy_in_j: f64,
    pub energy_out_j: f64,
    pub energy_dissipated_j: f64,
}

/// A plot message of either site.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Plot {
    /// The master's.
    Master(MasterPlot),
    /// The slave's.
    Slave(SlavePlot),
}

impl Plot {
    /// Its channel's topic.
    pub fn topic(&self) -> &'static str {
        match self {
            Self::Master(_) => MASTER_TOPIC,
            Self::Slave(_) => SLAVE_TOPIC,
        }
    }

    /// Its recorded channel's ros2msg schema: (name, text).
    pub fn ros2msg_schema(&self) -> (&'static str, &'static str) {
        match self {
            Self::Master(_) => (MASTER_SCHEMA_NAME, MASTER_ROS2MSG),
            Self::Slave(_) => (SLAVE_SCHEMA_NAME, SLAVE_ROS2MSG),
        }
    }

    /// Writes its CDR encoding (ros2msg schema [`MASTER_ROS2MSG`] or [`SLAVE_ROS2MSG`]) into
    /// `buf`, replacing its content. A value not known (`None`) is NaN, a missing string empty.
    pub fn encode_into(&self, buf: &mut Vec<u8>) {
        fn unknown(v: Option<f64>) -> f64 {
            v.unwrap_or(f64::NAN)
        }
        fn text(s: &Option<String>) -> &[u8] {
            s.as_deref().unwrap_or("").as_bytes()
        }
        let mut w = Writer::new(buf);
        match self {
            Self::Master(m) => {
                w.f64(m.t_s);
                w.u64(m.seq);
                for a in [&m.x_m, &m.np_x_s, &m.f_ma, &m.nf_f_e, &m.f_h] {
                    w.f64s(a);
                }
                w.f64(unknown(m.rtt_ms));
                w.f64(m.period_max_us);
                w.f64(unknown(m.state_age_ms));
                w.str(m.mode.as_bytes());
                w.str(text(&m.slave_mode));
                w.str(text(&m.slave_fault));
                w.str(m.device.as_bytes());
                w.u64(m.deadlines_skipped);
                w.f64(m.energy_in_j);
                w.f64(m.energy_out_j);
                w.f64(m.energy_dissipated_j);
                w.f64(unknown(m.network_energy_j));
            }
            Self::Slave(s) => {
                w.f64(s.t_s);
                w.u64(s.seq);
                for a in [&s.x_s, &s.f_e, &s.f_sa_applied] {
                    w.f64s(a);
                }
                w.f64(unknown(s.command_age_ms));
                w.str(s.mode.as_bytes());
                w.str(s.fault.as_bytes());
                w.f64(s.energy_in_j);
                w.f64(s.energy_out_j);
                w.f64(s.energy_dissipated_j);
            }
        }
    }
}
