//! `master-site`: the master site of a teleop session (DESIGN.md, "Runtime").
//!
//! The binary's `main.rs` only calls [`cli::main`]. Its own subcommand is `run` (the networked
//! loop, [`cmd::run`]); `demo` (the one-command demonstration), `report` (metrics and plots
//! from recordings), `replay` and the hidden `bench`/`pong` are the `teleop-tools` crate's,
//! which this binary hands them to ([`tools`]) so that it links no plotting, font or
//! progress-bar crate (issue 15 §4).
//!
//! | module | holds |
//! |---|---|
//! | [`tick`] | the pure tick core: mode, controllers, limits, divergence — inputs to outputs |
//! | [`master_loop`] | the real-time loop: the I/O around the core |
//! | [`device`] | the master device trait and the simulated master with its operator |
//! | [`device_udp`] | a master device process on the teleop device link (`--device udp`) |
//! | [`controller`] | the controllers per axis (H∞, ideal law, position–position PD) |
//! | [`safety`] | force and rate limits, the fade, the engage logic |
//! | [`divergence`] | the detector of a closed loop gone unstable (workspace, saturation) |
//! | [`rtt`] | round-trip times from echoed sequence numbers |
//! | [`io`] | the Zenoh publishers, the state subscriber and the peer watch |
//! | [`replay_setup`] | what `run` records for a replay: the core's settings, the control law |
//! | [`scenarios`] | the built-in scenarios and the controller the demo designs for a delay |

pub mod cli;
pub mod cmd;
pub mod controller;
pub mod design_source;
pub mod device;
pub mod device_udp;
pub mod divergence;
pub mod io;
pub mod master_loop;
pub mod progress;
pub mod replay_setup;
pub mod rtt;
pub mod safety;
pub mod scenarios;
pub mod status;
pub mod tick;
pub mod tools;
