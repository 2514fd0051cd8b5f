//! `slave-site`: the slave side of a teleop session (issue 5, DESIGN.md "Runtime").
//!
//! Each period it applies the newest valid command from the master, steps the slave device and
//! publishes the device's state echoing the sequence number of the command it applied; when
//! commands stop or arrive invalid it falls back to a safe state (see [`safety`]).
//!
//! - [`cli`]: the command line and its checked form;
//! - [`validate`]: the checks on each command (pure);
//! - [`safety`]: the mode machine: watchdog, safe mode, ramp, re-engaging (pure);
//! - [`core`]: the tick core: inputs (command, rejection, peer, reading) to force and state (pure);
//! - [`device`]: the device trait and the simulated slave;
//! - [`inbox`]: the command subscriber feeding the loop;
//! - [`tick`]: one period of the loop (allocation-free);
//! - [`run`]: start-up, timing and publishing, the clean stop;
//! - [`summary`]: the JSON summary printed at exit.

pub mod cli;
pub mod core;
pub mod device;
pub mod device_ros2;
pub mod device_udp;
pub mod inbox;
pub mod run;
pub mod safety;
pub mod summary;
pub mod tick;
pub mod validate;

pub use cli::Cli;
pub use run::run;
