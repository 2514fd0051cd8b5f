//! Diagonal balancing: the powers of two `d` that make `diag(d)⁻¹ M diag(d)` have rows and
//! columns of comparable norm — LAPACK `dgebal`'s scaling step (Parlett & Reinsch, "Balancing a
//! matrix for calculation of eigenvalues and eigenvectors", Numer. Math. 13 (1969) 293–304;
//! 2-norms as in LAPACK ≥ 3.5, no permutation). Powers of two make the similarity exact.
//!
//! Used where a result must not depend on the units of the signals: the symplectic scaling of
//! a Hamiltonian in [`crate::linalg::care`], and the well-posedness test of an algebraic loop in
//! [`crate::lti::connect`] (a change of signal units is a diagonal similarity of the loop).

use nalgebra::DMatrix;

/// Sweeps allowed (the iteration converges in a handful).
const BALANCE_SWEEPS: usize = 100;

/// The scaling of a non-negative matrix `m` with zero diagonal (the diagonal is unchanged by a
/// diagonal similarity, so callers zero it): the powers of two `d` with `diag(d)⁻¹ m diag(d)`
/// balanced. A row or column that is all zero is left at 1.
pub fn balance_scaling(m: &DMatrix<f64>) -> Vec<f64> {
    const RADIX: f64 = 2.0;
    let n = m.nrows();
    let mut m = m.clone();
    let mut d = vec![1.0; n];
    for _ in 0..BALANCE_SWEEPS {
        let mut converged = true;
        for (i, di) in d.iter_mut().enumerate() {
            let mut c = m.column(i).norm();
            let mut r = m.row(i).norm();
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut g = r / RADIX;
            while c < g && f < 1e150 {
                f *= RADIX;
                c *= RADIX;
                r /= RADIX;
                g /= RADIX;
            }
            g = c / RADIX;
            while g >= r && f > 1e-150 {
                f /= RADIX;
                c /= RADIX;
                g /= RADIX;
                r *= RADIX;
            }
            if c + r >= 0.95 * s {
                continue;
            }
            *di *= f;
            converged = false;
            m.row_mut(i).scale_mut(1.0 / f);
            m.column_mut(i).scale_mut(f);
        }
        if converged {
            break;
        }
    }
    d
}
