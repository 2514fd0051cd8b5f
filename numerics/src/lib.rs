//! `teleop-numerics`: LTI systems, dense numerics and H∞ synthesis in pure Rust on nalgebra
//! (no Fortran, LAPACK or C), with no dependency beyond nalgebra, its complex type and
//! `thiserror` (issue 15 §4).
//!
//! Layout: [`types`] holds the data types (state space, transfer functions); every algorithm
//! lives in a file of its own under [`linalg`], [`lti`], [`norms`], [`reduce`], [`discretize`]
//! and [`hinf`], opening with the paper or report it follows. Every singular value decomposition
//! and SVD-based rank decision goes through one boundary, [`linalg::svd`] (one iteration cap, one
//! convergence error naming the caller's context, one rank rule, a backward-error check on every
//! factorization); no other file calls nalgebra's SVD. `teleop-synth` builds the
//! teleoperation plant, the design pipeline, the analysis and the CLI on top, and re-exports
//! these modules at their old paths (`teleop_synth::lti`, …).

pub mod discretize;
pub mod error;
pub mod hinf;
pub mod linalg;
pub mod lti;
pub mod norms;
pub mod reduce;
pub mod types;

pub use error::{NumericsError, Result};
pub use types::{Continuous, Discrete, DiscreteState, StateSpace, TimeDomain};
pub use types::{TransferFunction, TransferMatrix};

/// A continuous-time state-space system.
pub type Ss = StateSpace<Continuous>;
/// A discrete-time state-space system.
pub type DSs = StateSpace<Discrete>;
