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
//! Entry points: [`hinfsyn`] (γ-optimal synthesis) and [`beta_opt`] (largest β).

pub mod assumptions;
pub mod beta;
pub mod controller;
pub mod gamma_search;
pub mod hinfsyn;
pub mod normalize;
pub mod plant;
pub mod riccati_pair;

pub use beta::{beta_opt, BetaOptions, BetaSolution};
pub use hinfsyn::{hinfsyn, HinfDiagnostics, HinfOptions, HinfSolution};
pub use plant::PartitionedPlant;
