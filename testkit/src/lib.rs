//! The workspace's shared test helpers, a dev-dependency of every crate whose tests or benches
//! need them (issue 15 §4: a crate instead of files included by `#[path]`).
//!
//! - [`procs`]: child processes waited on with deadlines, free loopback ports, unique session
//!   names, fresh directories, polling, JSON summaries, and the repeat rules for runs the
//!   machine spoiled ([`procs::repeat_unstalled`], [`host_steal::retry_if_host_stole`]);
//! - [`host_steal`], [`proc_stat`]: the hypervisor's steal from `/proc/stat`;
//! - [`counting_alloc`]: the per-thread counting allocator of the no-allocation tests, declared
//!   in a test binary with [`counting_allocator!`];
//! - [`c_device`]: the C reference device compiled by `cc`;
//! - [`python`]: the third-party Python readers' interpreter (`TELEOP_PYTHON`);
//! - [`sites`] (feature `sites`): the two sites run as processes, their files and timing.
//!
//! Nothing here names the *including* crate's `env!` values (`CARGO_BIN_EXE_…`,
//! `CARGO_TARGET_TMPDIR` expand where they are written): callers pass their own paths in.

// Test helpers fail the test that called them; that is their job.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

pub mod c_device;
pub mod counting_alloc;
pub mod host_steal;
pub mod proc_stat;
pub mod procs;
pub mod python;
#[cfg(feature = "sites")]
pub mod sites;
