//! `teleop-site`: what the master and slave sites share (issue 5, DESIGN.md "Runtime").
//!
//! - [`args::CommonArgs`]: the flattened common flags of both sites' command lines;
//! - [`session::open`]: the one Zenoh session of a site, from a json5 config (default: the
//!   embedded `deploy/peer-loopback.json5`: peer mode, multicast scouting off, explicit endpoints);
//! - [`qos`]: the only place Zenoh's QoS types appear (declares publishers and subscribers);
//! - [`device_udp::UdpDeviceLink`]: a site's end of the UDP device link (`--device udp:ADDR`);
//! - [`slot::LatestSlot`]: latest-value slot written by a Zenoh callback, read by the loop;
//! - [`playout::Playout`]: the playout (de-jitter) buffer of `--playout-ms`;
//! - [`ticker::Ticker`]: absolute-deadline periodic timer with miss counting and period stats
//!   ([`ticker::LoopTiming`], the loop-timing part of both sites' summaries);
//! - [`histogram::Histogram`]: the allocation-free log-linear histogram of durations;
//! - [`peer::PeerWatch`]: this site's liveliness token and a watch on the peer's;
//! - [`clock`]: the site clock ([`clock::now_ns`]) and wall time;
//! - [`exit`]: exit codes, Ctrl-C/SIGTERM handling, the error report of `main`;
//! - [`logging::init_from_env`]: Zenoh's log on stderr when `RUST_LOG` is set;
//! - [`floor::FloorProbe`]: the machine's floor, an idle loop beside a site's;
//! - [`ratelog::RateLimitedLog`]: at most one log line per interval and reason;
//! - [`realtime::RtGuard`]: the loop thread at SCHED_FIFO while it runs (best effort);
//! - [`cpu_latency`]: idle CPUs kept polling while the loop runs (PM QoS, best effort);
//! - [`rxstamp`]: UDP datagrams with the kernel's arrival stamp (the device link, linkem);
//! - [`ros2_mirror::Ros2Mirror`]: a session's topics published to ROS 2 (`--ros2`);
//! - [`router`]: the `teleop-router` binary's Zenoh router (routed multi-site operation).
//! - [`tdpa::PassivityPort`]: time-domain passivity, the observer and controller of one device
//!   port (`--controller tdpa`).
//!
//! The loops of both sites follow one rule: after start-up they never allocate, lock or block
//! on I/O. Zenoh callbacks run on Zenoh's threads and write into [`slot::LatestSlot`]s; the loop
//! reads them, and records through the protocol crate's lock-free recorder.

pub mod args;
pub mod clock;
pub mod cpu_latency;
pub mod device_args;
pub mod device_map;
pub mod device_port;
pub mod device_udp;
pub mod error;
pub mod events;
pub mod exit;
pub mod floor;
pub mod histogram;
pub mod live;
pub mod live_plot;
pub mod logging;
pub mod peer;
pub mod playout;
pub mod qos;
pub mod ratelog;
pub mod realtime;
pub mod receive;
pub mod ros2_mirror;
pub mod ros2_robot;
pub mod ros2_robot_config;
pub mod router;
pub mod rxstamp;
pub mod sequence;
pub mod session;
pub mod slot;
pub mod stations;
pub mod tap_thread;
pub mod tdpa;
pub mod ticker;

pub use args::CommonArgs;
pub use error::{Result, SiteError};
pub use exit::Shutdown;
pub use peer::PeerWatch;
pub use realtime::{RtConfig, RtGuard, Scheduling};
pub use slot::LatestSlot;
pub use ticker::{LoopTiming, Tick, Ticker};

/// Re-export of the Zenoh crate the sites are built against, so binaries need no direct
/// dependency (and cannot drift to another version).
pub use zenoh;
