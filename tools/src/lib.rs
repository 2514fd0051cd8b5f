//! `teleop-tools`: what is around a teleop session but not in its real-time loop (issue 15 §4)
//! — the one-command demo, reports and plots of recordings, the bit-exact replay, and the
//! runtime benchmarks. The real-time `master-site` binary links none of this (no plotting,
//! font or progress-bar crate); its `demo`, `report`, `replay`, `bench` and `pong`
//! subcommands hand their command line to this crate's binary beside it
//! (`master_site::tools`), so the README's commands stay `master-site demo` and the rest.
//!
//! | module | holds |
//! |---|---|
//! | [`cmd`] | one file per subcommand: `demo`, `report`, `replay`, `bench` (and `pong`) |
//! | [`demo`] | the demo's child processes and the two-site pair it runs |
//! | [`report`] | the report and plots of a run from its recordings, streamed |
//! | [`replay`] | a recording's inputs through the master's pure tick core again, compared bit for bit |
//! | [`twin`] | the offline twin: both sites' tick cores and simulated devices over delay lines |

pub mod cli;
pub mod cmd;
pub mod demo;
pub mod replay;
pub mod report;
pub mod twin;
