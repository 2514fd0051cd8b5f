//! Cross-process integration tests and the link emulator (issue 6).
//!
//! [`linkem`] is the user-space link emulator placed between the two sites' Zenoh endpoints
//! (DESIGN.md, "Delay emulation"): the kernel here has no `netem`, so delay, jitter, loss and
//! outages are applied by a proxy that the traffic really crosses. [`flood`] is the hostile
//! publisher of the flood scenario (`teleop-flood`). [`steal`] takes CPU away from
//! everything else at a chosen share (`teleop-steal`), a stealing host on demand. The scenarios themselves are in `tests/`:
//! the real binaries (`master-site`, `slave-site`, `linkem`, `teleop-flood`) across loopback.

pub mod flood;
pub mod linkem;
pub mod steal;
