//! H∞ output-feedback synthesis (continuous time) and the β iteration of Yan & Salcudean (1996).
//!
//! References, cited by the files that follow them:
//!
//! - K. Glover and J. C. Doyle, "State-space formulae for all stabilizing controllers that
//!   satisfy an H∞-norm bound and relations to risk sensitivity", *Systems & Control Letters*
//!   11 (1988) 167–172 — the general (D11 ≠ 0) formulas.
//! - J. C. Doyle, K. Glover, P. P. Khargonekar and B. A. Francis, "State-space solutions to
//!   standard H2 and H∞ control problems", *IEEE Trans. Automatic Control* 34(8) (1989) 831–847.
//! - K. Zhou, J. C. Doyle and K. Glover, *Robust and Optimal Control*, Prentice Hall 1996,
//!   ch. 14 (H∞ control, simplified case), ch. 16 (γ iteration), ch. 17 (general case:
//!   Theorem 17.1, loop shifting §17.2).
//! - M. G. Safonov, D. J. N. Limebeer and R. Y. Chiang, "Simplifying the H∞ theory via loop
//!   shifting, matrix pencil and descriptor concepts", *Int. J. Control* 50(6) (1989) 2467–2488.
//! - SLICOT SB10FD (suboptimal controller), SB10AD (γ-optimal), SB10PD (normalization),
//!   SB10QD (the Riccati pair), SB10RD (controller formulas) documentation.
//! - J. Yan and S. E. Salcudean, "Teleoperation controller design using H∞-optimization with
//!   application to motion-scaling", *IEEE Trans. Control Systems Technology* 4(3) (1996),
//!   eq. (11) — the β iteration.
//!
//! Entry points: [`hinfsyn()`] (γ-optimal synthesis) and [`beta_opt`] (largest β). The steps
//! they are built from (the assumption checks, the Riccati pair, the γ search, the controller
//! formulas) are `pub(crate)`; what is public besides the entry points is the partitioned plant,
//! the diagnostics' vocabulary ([`GammaTrial`], [`TrialOutcome`], [`Infeasibility`], [`Which`])
//! and the two steps that `teleop-synth`'s code or tests call (see [`beta`] and [`normalize`]).

mod assumptions;
// Public for `beta::scale_outputs`, besides the β iteration re-exported below: the design
// pipeline of `teleop-synth` builds the β-scaled plant it delivers with it, and that crate's
// tests check the delivered controller on that plant.
pub mod beta;
mod controller;
mod gamma_search;
mod hinfsyn;
// A step, public for `teleop-synth`'s `tests/hinfsyn.rs` only: it checks the normalization (the
// identity blocks, D11's singular values, the D11 bound) on the SLICOT fixtures, which that
// crate's test helpers read (serde_json, which this crate does not depend on).
pub mod normalize;
mod plant;
mod riccati_pair;

pub use beta::{beta_opt, BetaOptions, BetaSolution};
pub use gamma_search::{GammaTrial, TrialOutcome};
pub use hinfsyn::{hinfsyn, HinfDiagnostics, HinfOptions, HinfSolution};
pub use plant::PartitionedPlant;
pub use riccati_pair::{Infeasibility, Which};
