//! The typed streams of a recording, by message type, in file order.

use std::collections::BTreeMap;

use teleop_protocol::reader::Recording;
use teleop_protocol::{Event, MasterState, Message, SlaveCommand, SlaveState};

/// A message with the local time the recording site sent or received it.
#[derive(Clone, Copy, Debug)]
pub struct Logged<T> {
    /// Local send/receipt time, ns.
    pub log_ns: u64,
    /// The message.
    pub msg: T,
}

/// The four streams of a recording.
type Streams = (
    Vec<Logged<SlaveCommand>>,
    Vec<Logged<SlaveState>>,
    Vec<Logged<MasterState>>,
    Vec<Logged<Event>>,
);

fn split(rec: &Recording) -> Streams {
    let (mut c, mut s, mut m, mut e) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for r in &rec.messages {
        let log_ns = r.log_time_ns;
        match r.message {
            Message::SlaveCommand(msg) => c.push(Logged { log_ns, msg }),
            Message::SlaveState(msg) => s.push(Logged { log_ns, msg }),
            Message::MasterState(msg) => m.push(Logged { log_ns, msg }),
            Message::Event(msg) => e.push(Logged { log_ns, msg }),
        }
    }
    (c, s, m, e)
}

fn metadata(rec: &Recording) -> BTreeMap<String, String> {
    rec.metadata_named(teleop_protocol::recorder::METADATA_NAME)
        .cloned()
        .unwrap_or_default()
}

/// What the master's recording holds.
#[derive(Clone, Debug, Default)]
pub struct MasterData {
    /// The `teleop` metadata record.
    pub metadata: BTreeMap<String, String>,
    /// Commands sent.
    pub commands: Vec<Logged<SlaveCommand>>,
    /// Slave states received.
    pub states: Vec<Logged<SlaveState>>,
    /// Master states, one per tick.
    pub ticks: Vec<Logged<MasterState>>,
    /// Events of the master site.
    pub events: Vec<Logged<Event>>,
    /// Why reading stopped early, if it did.
    pub truncated: Option<String>,
}

impl MasterData {
    /// Splits a master recording.
    pub fn from_recording(rec: &Recording) -> Self {
        let (commands, states, ticks, events) = split(rec);
        Self {
            metadata: metadata(rec),
            commands,
            states,
            ticks,
            events: events
                .into_iter()
                .filter(|e| e.msg.site.as_str() != "slave")
                .collect(),
            truncated: rec.truncated.clone(),
        }
    }

    /// A metadata value parsed as a number.
    pub fn meta_f64(&self, key: &str) -> Option<f64> {
        self.metadata.get(key).and_then(|v| v.parse().ok())
    }
}

/// What the slave's recording holds.
#[derive(Clone, Debug, Default)]
pub struct SlaveData {
    /// The `teleop` metadata record.
    pub metadata: BTreeMap<String, String>,
    /// Commands received.
    pub commands: Vec<Logged<SlaveCommand>>,
    /// States sent.
    pub states: Vec<Logged<SlaveState>>,
    /// Events of the slave site.
    pub events: Vec<Logged<Event>>,
    /// Why reading stopped early, if it did.
    pub truncated: Option<String>,
}

impl SlaveData {
    /// Splits a slave recording.
    pub fn from_recording(rec: &Recording) -> Self {
        let (commands, states, _, events) = split(rec);
        Self {
            metadata: metadata(rec),
            commands,
            states,
            events: events
                .into_iter()
                .filter(|e| e.msg.site.as_str() != "master")
                .collect(),
            truncated: rec.truncated.clone(),
        }
    }
}
