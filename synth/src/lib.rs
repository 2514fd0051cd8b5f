//! `teleop-synth`: the plant, H∞ design, analysis, plots and CLI of bilateral teleoperation,
//! in pure Rust on nalgebra (no Fortran, LAPACK or C).
//!
//! The numerics live in `teleop-numerics` (which depends on nalgebra alone) and are re-exported
//! here at their old paths: [`types`] holds the data types (state space, transfer functions);
//! every algorithm lives in a file of its own under [`linalg`], [`lti`], [`norms`], [`reduce`],
//! [`discretize`] and [`hinf`] there, and under [`delay`] here, opening with the paper or report
//! it follows.

pub mod analysis;
pub mod control;
pub mod delay;
pub mod design;
pub mod error;
pub mod io;
pub mod plant;
#[cfg(feature = "tools")]
pub mod plot;
pub mod sim;

pub use error::{Result, SynthError};
pub use teleop_numerics::{discretize, hinf, linalg, lti, norms, reduce, types};
pub use teleop_numerics::{Continuous, Discrete, DiscreteState, StateSpace, TimeDomain};
pub use teleop_numerics::{DSs, NumericsError, Ss, TransferFunction, TransferMatrix};
