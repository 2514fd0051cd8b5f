//! `master-site`: the master site of a teleop session (DESIGN.md, "Runtime").
//!
//! The binary's `main.rs` only calls [`cli::main`]; each subcommand is a file under [`cmd`]:
//! `run` (the networked loop), `demo` (the one-command demonstration), `report` (metrics and
//! plots from recordings), and the hidden `bench`/`pong` used by the benchmarks.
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
//! | [`replay`] | a recording's inputs through the tick core again, compared bit for bit |
//! | [`report`] | the report and plots of a run from its recordings |

pub mod cli;
pub mod cmd;
pub mod controller;
pub mod demo;
pub mod design_source;
pub mod device;
pub mod device_udp;
pub mod divergence;
pub mod io;
pub mod master_loop;
pub mod progress;
pub mod replay;
pub mod report;
pub mod rtt;
pub mod safety;
pub mod status;
pub mod tick;
