//! `teleop-protocol`: the contract between the sites and with the tools that read recordings.
//!
//! It holds no control math and opens no Zenoh session:
//!
//! - [`messages`]: [`SlaveCommand`], [`SlaveState`], [`MasterState`], [`Event`], all `Copy`
//!   with inline axis arrays (1 to 6 axes) and inline strings;
//! - [`cdr`]: their CDR little-endian encoding as ROS 2 writes it, and validating decoders;
//! - [`schema`]: the ros2msg schema text of each (`teleop_msgs/msg/...`);
//! - [`keys`]: every key expression, and validated session and site names;
//! - [`qos`]: the publisher settings of each stream;
//! - [`controller_file`]: the TOML controller file with its content hash;
//! - [`device_link`]: the UDP datagrams between a site and its device process (issue 10);
//! - `recorder` and `reader` (feature `recorder`, on by default): the MCAP recorder for the
//!   real-time loop and a reader of typed messages.

pub mod cdr;
pub mod controller_file;
pub mod device_link;
pub mod error;
pub mod keys;
pub mod messages;
pub mod plot;
pub mod qos;
#[cfg(feature = "recorder")]
pub mod reader;
#[cfg(feature = "recorder")]
pub mod recorder;
pub mod ros2;
pub mod schema;
pub mod text;

pub use cdr::{CdrMessage, NonFiniteField, MAX_ENCODED_LEN};
pub use controller_file::{ControllerFile, Provenance, StateSpaceMatrices};
pub use error::{ProtocolError, Result};
pub use keys::{SessionName, SiteName, Topic};
pub use messages::{
    Axes, CommandMode, DeviceStatus, Event, EventKind, FaultCode, MasterMode, MasterState, Message,
    Passivity, PortEnergy, Reason, SlaveCommand, SlaveMode, SlaveState, MAX_AXES,
};
pub use plot::{MasterPlot, Plot, SlavePlot};
pub use qos::{CongestionControl, Priority, QosProfile};
#[cfg(feature = "recorder")]
pub use reader::{McapReader, RecordedMessage};
#[cfg(feature = "recorder")]
pub use recorder::{Recorder, RecorderConfig, RecorderStats, RecordingMetadata};
pub use text::InlineStr;
