//! The one error type of `teleop-numerics`.
//!
//! Every fallible function in the crate returns [`Result`]. Variants say *what* failed and
//! carry enough context (which matrix, which shape, which γ) for a user to act on the message.
//! `teleop-synth`'s `SynthError` mirrors these variants one for one (same names, same messages)
//! and converts from this type, so its callers match the same variants whichever crate failed.

use thiserror::Error;

/// Errors of the numerics.
#[derive(Debug, Error)]
pub enum NumericsError {
    /// A matrix or vector has the wrong shape. The message names it and the expected shape.
    #[error("dimension mismatch: {0}")]
    Dimension(String),

    /// A value that must be finite is NaN or infinite.
    #[error("non-finite value in {0}")]
    NonFinite(String),

    /// An argument is outside its valid range (negative delay, zero sample time, order too large…).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),

    /// An iterative algorithm hit its iteration cap.
    #[error("{algorithm} did not converge within {iterations} iterations ({context})")]
    NoConvergence {
        /// The algorithm that stopped (e.g. "real Schur (Francis QR)").
        algorithm: &'static str,
        /// The cap it hit.
        iterations: usize,
        /// What it was applied to, in the caller's words (e.g. "SVD of D12").
        context: String,
    },

    /// A Hamiltonian (or other matrix whose spectrum must be split by the imaginary axis) has
    /// eigenvalues on or near the imaginary axis, so no stabilizing solution exists.
    #[error(
        "{what}: eigenvalue(s) on or near the imaginary axis (closest |Re λ| = {min_abs_real:e})"
    )]
    ImaginaryAxis {
        /// Which matrix.
        what: String,
        /// The smallest |Re λ| found.
        min_abs_real: f64,
    },

    /// A matrix that must be inverted is singular or too ill-conditioned.
    #[error("singular matrix: {0}")]
    Singular(String),

    /// A system that must be stable is not.
    #[error("unstable system: {0}")]
    Unstable(String),

    /// A structural assumption (rank, stabilizability, detectability, zeros) fails.
    #[error("assumption failed: {0}")]
    Assumption(String),

    /// No controller achieves the requested performance.
    #[error("infeasible at gamma = {gamma}: {reason}")]
    Infeasible {
        /// The γ tried.
        gamma: f64,
        /// Which feasibility test failed.
        reason: String,
    },

    /// A named-signal interconnection refers to an unknown or duplicated signal.
    #[error("interconnection: {0}")]
    Interconnection(String),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, NumericsError>;
