//! `linkem`, the user-space link emulator (DESIGN.md, "Delay emulation").
//!
//! A UDP or TCP proxy placed between the two sites' Zenoh endpoints: the slave listens on,
//! say, `tcp/127.0.0.1:7447`, linkem listens on `tcp/127.0.0.1:17447` and forwards to it, and
//! the master connects to `17447`. Each direction (`a_to_b` = client → target, `b_to_a` = back)
//! has its own impairment pipeline: fixed delay and jitter on both transports; loss
//! (Bernoulli or Gilbert–Elliott), duplication and optional reordering on UDP; outage windows
//! (scheduled or switched at run time) on both, where TCP either stalls or is cut.
//!
//! Timing: every packet gets an absolute release instant from its arrival instant (the
//! kernel's receive stamp on UDP, [`rxstamp`]); per direction a releaser sleeps on a
//! deadline-ordered queue and spins the last 50 µs (`spin_us`; [`clock`], [`queue`]), with a backup
//! releaser on the other CPU 150 µs behind it for when the first one's CPU stalls; the
//! timing-critical threads run SCHED_FIFO ([`realtime`]). The emulator uses std threads and
//! blocking sockets with timeouts, no async runtime. Measured on the 2-vCPU shared machine at
//! load ≈ 8–14: added-delay |error| p50 ≈ 0.01–0.03 ms, p99 ≈ 0.04–0.06 ms at 5, 20 and 100 ms
//! (`benches/linkem_bench.rs`, `tests/linkem_timing.rs`).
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
pub mod releaser;
pub use teleop_site::rxstamp;
pub mod stats;
mod tcp;
mod udp;

pub use config::{DirectionConfig, LinkConfig, OutageMode, OutageWindow, RawConfig};
pub use control::Command;
pub use endpoint::{Endpoint, Proto};
pub use error::{LinkemError, Result};
pub use link::{Dir, Linkem};
pub use stats::{DirectionSnapshot, LinkSnapshot};
