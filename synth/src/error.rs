//! The one error type of `teleop-synth`.
//!
//! Every fallible function in the crate returns [`Result`]. Variants say *what* failed and
//! carry enough context (which matrix, which shape, which γ) for a user to act on the message.
//!
//! **Mirror, not wrapper.** The numerics (`teleop-numerics`) fail with their own
//! [`NumericsError`]; `SynthError` repeats its variants one for one, with the same names and
//! messages, plus [`SynthError::Parse`] for the files only this crate reads, and converts with
//! `From` (`?`) variant to variant. A `Numerics(#[from] NumericsError)` wrapper would keep the
//! messages too, but a caller matching `SynthError::Infeasible { .. }` or
//! `SynthError::Assumption(_)` on a design's result (the analysis and design tests do) would
//! then silently stop matching: the error would arrive as `SynthError::Numerics(..)`. The
//! conversion's `match` has no wildcard, so a variant added to `NumericsError` fails to compile
//! here until it is mirrored.

use teleop_numerics::NumericsError;
use thiserror::Error;

/// Errors of the synthesis library.
#[derive(Debug, Error)]
pub enum SynthError {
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

    /// A file or document could not be parsed; the message names the field.
    #[error("{0}")]
    Parse(String),
}

impl From<NumericsError> for SynthError {
    fn from(e: NumericsError) -> Self {
        match e {
            NumericsError::Dimension(s) => Self::Dimension(s),
            NumericsError::NonFinite(s) => Self::NonFinite(s),
            NumericsError::InvalidArgument(s) => Self::InvalidArgument(s),
            NumericsError::NoConvergence {
                algorithm,
                iterations,
                context,
            } => Self::NoConvergence {
                algorithm,
                iterations,
                context,
            },
            NumericsError::ImaginaryAxis { what, min_abs_real } => {
                Self::ImaginaryAxis { what, min_abs_real }
            }
            NumericsError::Singular(s) => Self::Singular(s),
            NumericsError::Unstable(s) => Self::Unstable(s),
            NumericsError::Assumption(s) => Self::Assumption(s),
            NumericsError::Infeasible { gamma, reason } => Self::Infeasible { gamma, reason },
            NumericsError::Interconnection(s) => Self::Interconnection(s),
        }
    }
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, SynthError>;

#[cfg(test)]
mod tests {
    use super::*;

    /// The mirror keeps every message, so a user reads the same text whichever crate failed.
    #[test]
    fn a_numerics_error_converts_with_its_message() {
        let s = || String::from("what");
        let all = [
            NumericsError::Dimension(s()),
            NumericsError::NonFinite(s()),
            NumericsError::InvalidArgument(s()),
            NumericsError::NoConvergence {
                algorithm: "QR",
                iterations: 3,
                context: s(),
            },
            NumericsError::ImaginaryAxis {
                what: s(),
                min_abs_real: 1e-9,
            },
            NumericsError::Singular(s()),
            NumericsError::Unstable(s()),
            NumericsError::Assumption(s()),
            NumericsError::Infeasible {
                gamma: 2.5,
                reason: s(),
            },
            NumericsError::Interconnection(s()),
        ];
        for e in all {
            let (text, debug) = (e.to_string(), format!("{e:?}"));
            let converted = SynthError::from(e);
            assert_eq!(converted.to_string(), text);
            // Debug shows the variant and its fields, not the enum: the same variant, same fields.
            assert_eq!(format!("{converted:?}"), debug);
        }
    }
}
