//! Dense kernels: real Schur form (capped) and its reordering, Sylvester, Lyapunov
//! (Bartels–Stewart and Hammarling), and the continuous algebraic Riccati equation (Laub).

pub mod balance;
pub mod care;
pub mod eig;
pub mod hammarling;
pub mod hqr;
pub mod lyapunov;
pub mod schur_reorder;
pub mod sylvester;
