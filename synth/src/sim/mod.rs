//! The deterministic closed-loop simulator: the offline twin of the distributed system.
//!
//! Devices with their local PD loops (`m ẍ + b ẋ + k x = f`, DESIGN.md's `P_m`, `P_s`), an
//! operator (a hand impedance pulled toward a reference trajectory, or a scripted force), an
//! environment (free space, or a unilateral spring–damper wall), sample-exact delays in
//! each direction and the discrete controller, all at a fixed step. The same inputs always give
//! the same trace; the sites' integration tests compare against it.

pub mod dynamics;
pub mod jitter;
pub mod layout;
pub mod pattern;
pub mod run;
pub mod scenario;
pub mod trace;

pub use jitter::{jitter_tolerance, JitterTolerance};
pub use layout::SignalLayout;
pub use pattern::TickPattern;
pub use run::{simulate, simulate_observed, SimSetup};
pub use scenario::{Device, Environment, Operator, Scenario};
pub use trace::Trace;
