//! Dense kernels: real Schur form (capped) and its reordering, Sylvester, Lyapunov
//! (Bartels–Stewart and Hammarling), the continuous algebraic Riccati equation (Laub), and the
//! crate's one SVD boundary, [`svd`]: every singular value decomposition and every SVD-based rank
//! decision of the crate goes through it (one iteration cap, one convergence error, one rank
//! rule, and a backward-error check on every factorization).

pub mod balance;
pub mod care;
pub mod eig;
pub mod hammarling;
pub mod hqr;
pub mod jacobi_svd;
pub mod lyapunov;
pub mod schur_reorder;
pub mod svd;
pub mod sylvester;
