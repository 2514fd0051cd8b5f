//! `linkem`, the user-space link emulator (DESIGN.md, "Delay emulation").
//!
//! A UDP or TCP proxy placed between the two sites' Zenoh endpoints: the slave listens on,
//! say, `tcp/127.0.0.1:7447`, linkem listens on `tcp/127.0.0.1:17447` and forwards to it, and
//! the master connects to `17447`. Each direction (`a_to_b` = client → target, `b_to_a` = back)
//! has its own impairment pipeline: fixed delay and jitter on both transports; loss
//! (Bernoulli or Gilbert–Elliott), duplication and optional reordering on UDP; outage windows
//! (scheduled or switched at run time) on both, where TCP either stalls or is cut.
//!
//! Timing: every packet gets an absolute release instant; a releaser thread per direction
//! sleeps on a deadline-ordered queue and spins the last 200 µs ([`clock`], [`queue`]). The
//! emulator uses std threads and blocking sockets with timeouts, no async runtime.
//!
//! Entry point: [`Linkem::start`] with a [`LinkConfig`] (from [`RawConfig`], the TOML schema,
//! or the CLI in [`cli`]).

pub mod cli;
pub mod clock;
pub mod config;
pub mod control;
pub mod endpoint;
pub mod error;
pub mod impairment;
pub mod jitter;
pub mod link;
pub mod loss;
pub mod outage;
pub mod probe;
pub mod queue;
pub mod realtime;
mod releaser;
pub mod rxstamp;
pub mod stats;
mod tcp;
mod udp;

pub use config::{DirectionConfig, LinkConfig, OutageMode, OutageWindow, RawConfig};
pub use control::Command;
pub use endpoint::{Endpoint, Proto};
pub use error::{LinkemError, Result};
pub use link::{Dir, Linkem};
pub use stats::{DirectionSnapshot, LinkSnapshot};
