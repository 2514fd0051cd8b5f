//! Dense kernels: real Schur form (capped) and its reordering, Sylvester, Lyapunov
//! (Bartels–Stewart and Hammarling), and the continuous algebraic Riccati equation (Laub).

pub mod eig;
