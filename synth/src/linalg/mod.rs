//! Dense kernels: ordered real Schur form, Sylvester, Lyapunov (Bartels–Stewart and
//! Hammarling), and the continuous algebraic Riccati equation (Laub).
