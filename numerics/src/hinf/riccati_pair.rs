//! The two H∞ Riccati equations at one γ and the feasibility tests of the general
//! (D11 ≠ 0) output-feedback problem: Glover & Doyle (1988), Thm 3; Zhou, Doyle & Glover (1996),
//! Thm 17.1 (i)–(iv); the computation follows SLICOT SB10QD.
//!
//! For the normalized plant (D12 = [0; I], D21 = [0 I]) write `D1* = [D11 D12]`,
//! `D*1 = [D11; D21]`, `B = [B1 B2]`, `C = [C1; C2]` and
//!
//! ```text
//!   R  = D1*ᵀ D1* − diag(γ² I_m1, 0)        R̃ = D*1 D*1ᵀ − diag(γ² I_p1, 0)
//! ```
//!
//! X∞ is the stabilizing solution of `ĀᵀX + XĀ − X G X + Q = 0` with
//! `Ā = A − B R⁻¹ D1*ᵀ C1`, `G = B R⁻¹ Bᵀ`, `Q = C1ᵀ C1 − C1ᵀ D1* R⁻¹ D1*ᵀ C1`, and Y∞ the
//! stabilizing solution of the dual equation with `A − B1 D*1ᵀ R̃⁻¹ C`, `Cᵀ R̃⁻¹ C`,
//! `B1 B1ᵀ − B1 D*1ᵀ R̃⁻¹ D*1 B1ᵀ`. Then
//!
//! ```text
//!   F∞ = −R⁻¹ (D1*ᵀ C1 + Bᵀ X∞)          L∞ = −(B1 D*1ᵀ + Y∞ Cᵀ) R̃⁻¹
//! ```
//!
//! A controller with ‖F_l(P, K)‖∞ < γ exists iff γ exceeds the D11 bound, both Hamiltonians
//! have no imaginary-axis eigenvalues and their stable subspaces are graphs (X∞, Y∞ exist),
//! X∞ ≥ 0, Y∞ ≥ 0 and ρ(X∞ Y∞) < γ². Each of these is tested explicitly here, in that order,
//! stopping at the first that fails (a γ-bisection only needs the verdict).
//!
//! Everything that does not depend on γ is formed once in [`RiccatiData::new`], so a γ test
//! costs two small inverses, a few n×n products and the two Hamiltonian solves.

use std::fmt;

use nalgebra::{DMatrix, SymmetricEigen};

use super::normalize::{D11Blocks, Normalized};
use super::plant::{hcat, vcat};
use crate::error::{NumericsError, Result};
use crate::linalg::care::{riccati_hamiltonian, riccati_residual_rel, CareSolution};
use crate::linalg::lyapunov::lyap;

/// Iteration cap of the symmetric eigensolver (QR sweeps in total).
const SYM_MAX_ITER: usize = 10_000;

/// The γ-independent matrices of both Riccati equations, for one normalized plant.
#[derive(Clone, Debug)]
pub(crate) struct RiccatiData {
    a: DMatrix<f64>,
    /// `[B1 B2]`, n×m.
    b: DMatrix<f64>,
    /// `[C1; C2]`, p×n.
    c: DMatrix<f64>,
    /// `D1*ᵀ D1*`, m×m.
    s_x: DMatrix<f64>,
    /// `D1*ᵀ C1`, m×n.
    dc_x: DMatrix<f64>,
    /// `C1ᵀ C1`, n×n.
    q0_x: DMatrix<f64>,
    /// `D*1 D*1ᵀ`, p×p.
    s_y: DMatrix<f64>,
    /// `B1 D*1ᵀ`, n×p.
    bd_y: DMatrix<f64>,
    /// `B1 B1ᵀ`, n×n.
    q0_y: DMatrix<f64>,
    m1: usize,
    p1: usize,
    /// The Glover–Doyle D11 bound.
    pub gamma_lower_bound: f64,
}

/// Tolerances of the feasibility tests.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PairTolerances {
    /// X, Y count as ≥ 0 when λ_min ≥ −psd_tol·max|λ|.
    pub psd_tol: f64,
    /// The coupling test is ρ(XY) < γ²(1 − coupling_margin).
    pub coupling_margin: f64,
}

/// Which Riccati equation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Which {
    /// The control equation (X∞, Hamiltonian H∞).
    X,
    /// The filter equation (Y∞, Hamiltonian J∞).
    Y,
}

impl fmt::Display for Which {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Which::X => "X (control)",
            Which::Y => "Y (filter)",
        })
    }
}

/// Why a γ is infeasible: the first of the Glover–Doyle conditions that failed.
#[derive(Clone, Debug, PartialEq)]
pub enum Infeasibility {
    /// γ ≤ max(σ̄[D1111 D1112], σ̄[D1111; D1121]).
    BelowD11Bound {
        /// The bound.
        bound: f64,
    },
    /// R or R̃ is singular to working precision (γ too close to the D11 bound).
    RSingular(Which),
    /// The Hamiltonian has eigenvalues on (or within tolerance of) the imaginary axis.
    ImaginaryAxis {
        /// Which equation.
        which: Which,
        /// The smallest |Re λ| seen.
        min_abs_real: f64,
    },
    /// The stable invariant subspace is not a graph: no stabilizing solution exists.
    NoStabilizingSolution(Which),
    /// The stabilizing solution is not positive semidefinite.
    NotPsd {
        /// Which equation.
        which: Which,
        /// λ_min / max|λ|.
        min_eig_rel: f64,
    },
    /// The Hamiltonian's Schur form did not converge at this γ. Counted as infeasible: the
    /// search then only moves γ up, which is the safe direction.
    NoConvergence(Which),
    /// ρ(X∞ Y∞) ≥ γ² (1 − margin).
    Coupling {
        /// ρ(X∞ Y∞) / γ².
        rho_ratio: f64,
    },
}

impl fmt::Display for Infeasibility {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BelowD11Bound { bound } => write!(
                f,
                "γ is not above the D11 bound max(σ̄[D1111 D1112], σ̄[D1111; D1121]) = {bound:e}"
            ),
            Self::RSingular(w) => write!(f, "{w} Riccati: R is singular at this γ"),
            Self::ImaginaryAxis {
                which,
                min_abs_real,
            } => write!(
                f,
                "{which} Hamiltonian has imaginary-axis eigenvalues (min |Re λ| = {min_abs_real:e})"
            ),
            Self::NoStabilizingSolution(w) => {
                write!(f, "{w} Riccati has no stabilizing solution (stable subspace is not a graph)")
            }
            Self::NotPsd { which, min_eig_rel } => write!(
                f,
                "{which} Riccati solution is not positive semidefinite (λ_min/‖·‖ = {min_eig_rel:e})"
            ),
            Self::NoConvergence(w) => {
                write!(f, "{w} Hamiltonian: Schur form did not converge at this γ")
            }
            Self::Coupling { rho_ratio } => {
                write!(f, "coupling condition fails: ρ(XY)/γ² = {rho_ratio}")
            }
        }
    }
}

/// The Riccati pair at a feasible γ, with what the controller formulas need.
#[derive(Clone, Debug)]
pub(crate) struct RiccatiPair {
    /// The γ.
    pub gamma: f64,
    /// X∞ ≥ 0, n×n.
    pub x: DMatrix<f64>,
    /// Y∞ ≥ 0, n×n.
    pub y: DMatrix<f64>,
    /// F∞ = −R⁻¹(D1*ᵀC1 + BᵀX∞), m×n.
    pub f: DMatrix<f64>,
    /// L∞ = −(B1D*1ᵀ + Y∞Cᵀ)R̃⁻¹, n×p.
    pub l: DMatrix<f64>,
    /// Relative residual of the X equation (from the Riccati kernel).
    pub x_residual: f64,
    /// Relative residual of the Y equation.
    pub y_residual: f64,
    /// ρ(X∞Y∞)/γ² (< 1).
    pub rho_ratio: f64,
}

/// The result of one γ test.
#[derive(Clone, Debug)]
pub(crate) enum GammaTest {
    /// All conditions hold.
    Feasible(Box<RiccatiPair>),
    /// The first condition that failed.
    Infeasible(Infeasibility),
}

impl RiccatiData {
    /// Form the γ-independent matrices for the normalized plant.
    pub(crate) fn new(norm: &Normalized) -> Result<Self> {
        let p = &norm.plant;
        let d1s = hcat(&p.d11, &p.d12);
        let ds1 = vcat(&p.d11, &p.d21);
        let c = p.c();
        let gamma_lower_bound = D11Blocks::new(p).lower_bound()?;
        Ok(Self {
            a: p.a.clone(),
            b: p.b(),
            s_x: d1s.transpose() * &d1s,
            dc_x: d1s.transpose() * &p.c1,
            q0_x: p.c1.transpose() * &p.c1,
            s_y: &ds1 * ds1.transpose(),
            bd_y: &p.b1 * ds1.transpose(),
            q0_y: &p.b1 * p.b1.transpose(),
            c,
            m1: p.m1(),
            p1: p.p1(),
            gamma_lower_bound,
        })
    }

    /// Test every condition at `gamma` and return the pair, or the first condition that fails.
    /// Numerical failures that say nothing about γ (non-convergence, bad shapes) are errors.
    pub(crate) fn test(&self, gamma: f64, tol: PairTolerances) -> Result<GammaTest> {
        if gamma.is_nan() || gamma <= self.gamma_lower_bound {
            return Ok(GammaTest::Infeasible(Infeasibility::BelowD11Bound {
                bound: self.gamma_lower_bound,
            }));
        }
        let g2 = gamma * gamma;
        let x = match self.solve_x(g2, tol)? {
            Ok(v) => v,
            Err(why) => return Ok(GammaTest::Infeasible(why)),
        };
        let y = match self.solve_y(g2, tol)? {
            Ok(v) => v,
            Err(why) => return Ok(GammaTest::Infeasible(why)),
        };
        let rho_ratio = spectral_radius_product(&x.root, &y.sol)? / g2;
        // NaN (a broken pair) fails the test too.
        if rho_ratio.is_nan() || rho_ratio >= 1.0 - tol.coupling_margin {
            return Ok(GammaTest::Infeasible(Infeasibility::Coupling { rho_ratio }));
        }
        Ok(GammaTest::Feasible(Box::new(RiccatiPair {
            gamma,
            x: x.sol,
            y: y.sol,
            f: x.gain,
            l: y.gain,
            x_residual: x.residual,
            y_residual: y.residual,
            rho_ratio,
        })))
    }

    /// The X equation at γ² (`None` when R is singular).
    fn x_equation(&self, g2: f64) -> Option<Equation> {
        let mut r = self.s_x.clone();
        for i in 0..self.m1 {
            r[(i, i)] -= g2;
        }
        let rinv = invert(r)?;
        let rinv_dc = &rinv * &self.dc_x; // R⁻¹ D1*ᵀ C1
        Some(Equation {
            a: &self.a - &self.b * &rinv_dc,
            g: symmetrize(&self.b * &rinv * self.b.transpose()),
            q: symmetrize(&self.q0_x - self.dc_x.transpose() * &rinv_dc),
            rinv,
        })
    }

    /// The Y equation at γ², in the form `ĀᵀY + YĀ − YGY + Q = 0` (`None` when R̃ is singular).
    fn y_equation(&self, g2: f64) -> Option<Equation> {
        let mut r = self.s_y.clone();
        for i in 0..self.p1 {
            r[(i, i)] -= g2;
        }
        let rinv = invert(r)?;
        let bd_rinv = &self.bd_y * &rinv; // B1 D*1ᵀ R̃⁻¹
        Some(Equation {
            a: (&self.a - &bd_rinv * &self.c).transpose(),
            g: symmetrize(self.c.transpose() * &rinv * &self.c),
            q: symmetrize(&self.q0_y - &bd_rinv * self.bd_y.transpose()),
            rinv,
        })
    }

    /// F∞ = −R⁻¹(D1*ᵀC1 + BᵀX).
    fn f_gain(&self, eq: &Equation, x: &DMatrix<f64>) -> DMatrix<f64> {
        -(&eq.rinv * (&self.dc_x + self.b.transpose() * x))
    }

    /// L∞ = −(B1D*1ᵀ + YCᵀ)R̃⁻¹.
    fn l_gain(&self, eq: &Equation, y: &DMatrix<f64>) -> DMatrix<f64> {
        -((&self.bd_y + y * self.c.transpose()) * &eq.rinv)
    }

    /// X∞, its square root, residual and F∞.
    fn solve_x(&self, g2: f64, tol: PairTolerances) -> Result<Step<OneSolution>> {
        let Some(eq) = self.x_equation(g2) else {
            return Ok(Err(Infeasibility::RSingular(Which::X)));
        };
        let sol = match solve(&eq, Which::X)? {
            Ok(s) => s,
            Err(why) => return Ok(Err(why)),
        };
        let x = symmetrize(sol.x);
        let root = match psd_eigen(&x, tol.psd_tol, Which::X)? {
            Ok(eig) => psd_root(&eig),
            Err(why) => return Ok(Err(why)),
        };
        let gain = self.f_gain(&eq, &x);
        Ok(Ok(OneSolution {
            sol: x,
            root,
            residual: sol.residual_rel,
            gain,
        }))
    }

    /// Y∞, residual and L∞ (the coupling test needs only X's square root).
    fn solve_y(&self, g2: f64, tol: PairTolerances) -> Result<Step<OneSolution>> {
        let Some(eq) = self.y_equation(g2) else {
            return Ok(Err(Infeasibility::RSingular(Which::Y)));
        };
        let sol = match solve(&eq, Which::Y)? {
            Ok(s) => s,
            Err(why) => return Ok(Err(why)),
        };
        let y = symmetrize(sol.x);
        if let Err(why) = psd_eigen(&y, tol.psd_tol, Which::Y)? {
            return Ok(Err(why));
        }
        let gain = self.l_gain(&eq, &y);
        Ok(Ok(OneSolution {
            sol: y,
            root: DMatrix::zeros(0, 0),
            residual: sol.residual_rel,
            gain,
        }))
    }

    /// Polish a feasible pair by Newton's method (Kleinman 1968; Benner & Byers 1998) before the
    /// controller is formed from it: at most [`NEWTON_STEPS`] steps per equation, each kept only
    /// if it lowers the relative residual. The Schur method is backward stable for the
    /// Hamiltonian, but when an equation is ill-conditioned (Y∞ singular, say) its X can be off
    /// in the 4th digit with a residual of 1e-13; the central controller, formed near the edge
    /// of feasibility, magnifies that into a closed-loop norm above γ. Each Newton step is one
    /// n×n Lyapunov solve, cheap beside the Hamiltonian, and done once per design, not per γ.
    pub(crate) fn refine(&self, pair: &RiccatiPair) -> Result<RiccatiPair> {
        let g2 = pair.gamma * pair.gamma;
        let (Some(ex), Some(ey)) = (self.x_equation(g2), self.y_equation(g2)) else {
            return Ok(pair.clone());
        };
        let (x, x_residual) = newton(&ex, &pair.x, pair.x_residual)?;
        let (y, y_residual) = newton(&ey, &pair.y, pair.y_residual)?;
        let root = match psd_eigen(&x, f64::INFINITY, Which::X)? {
            Ok(eig) => psd_root(&eig),
            Err(_) => return Ok(pair.clone()),
        };
        Ok(RiccatiPair {
            gamma: pair.gamma,
            f: self.f_gain(&ex, &x),
            l: self.l_gain(&ey, &y),
            rho_ratio: spectral_radius_product(&root, &y)? / g2,
            x,
            y,
            x_residual,
            y_residual,
        })
    }
}

/// Newton steps allowed per equation in [`RiccatiData::refine`].
pub(crate) const NEWTON_STEPS: usize = 2;

/// Up to [`NEWTON_STEPS`] Newton steps on `ĀᵀX + XĀ − XGX + Q = 0` from `x`: with
/// `A_c = Ā − G X` and residual `R(X)`, solve `A_cᵀ ΔX + ΔX A_c + R(X) = 0`; keep a step only if
/// the residual drops.
fn newton(eq: &Equation, x: &DMatrix<f64>, residual: f64) -> Result<(DMatrix<f64>, f64)> {
    let (mut x, mut residual) = (x.clone(), residual);
    for _ in 0..NEWTON_STEPS {
        let ac = &eq.a - &eq.g * &x;
        let xa = &x * &eq.a;
        let res = symmetrize(xa.transpose() + &xa - &x * &eq.g * &x + &eq.q);
        let dx = match lyap(&ac.transpose(), &res) {
            Ok(d) => d,
            Err(NumericsError::Singular(_) | NumericsError::NoConvergence { .. }) => break,
            Err(e) => return Err(e),
        };
        let cand = symmetrize(&x + dx);
        let r = riccati_residual_rel(&eq.a, &eq.g, &eq.q, &cand);
        if r.is_nan() || r >= residual {
            break;
        }
        (x, residual) = (cand, r);
    }
    Ok((x, residual))
}

/// One Riccati equation `ĀᵀX + XĀ − XGX + Q = 0` at a given γ, with the inverse of its R.
struct Equation {
    a: DMatrix<f64>,
    g: DMatrix<f64>,
    q: DMatrix<f64>,
    rinv: DMatrix<f64>,
}

/// Either a value or the reason this γ is infeasible.
type Step<T> = std::result::Result<T, Infeasibility>;

/// One Riccati solution with its square root, residual and gain (F∞ or L∞).
struct OneSolution {
    sol: DMatrix<f64>,
    /// `X^{1/2}` (empty for Y, which does not need it).
    root: DMatrix<f64>,
    residual: f64,
    gain: DMatrix<f64>,
}

/// Solve one Hamiltonian Riccati equation, turning "no solution at this γ" into an
/// [`Infeasibility`] and keeping genuine numerical failures as errors.
fn solve(eq: &Equation, which: Which) -> Result<Step<CareSolution>> {
    match riccati_hamiltonian(&eq.a, &eq.g, &eq.q) {
        Ok(sol) if sol.x.iter().all(|v| v.is_finite()) => Ok(Ok(sol)),
        Ok(_) | Err(NumericsError::Singular(_)) => {
            Ok(Err(Infeasibility::NoStabilizingSolution(which)))
        }
        Err(NumericsError::NoConvergence { .. }) => Ok(Err(Infeasibility::NoConvergence(which))),
        Err(NumericsError::ImaginaryAxis { min_abs_real, .. }) => {
            Ok(Err(Infeasibility::ImaginaryAxis {
                which,
                min_abs_real,
            }))
        }
        Err(e) => Err(e),
    }
}

/// `(m + mᵀ)/2`.
pub(crate) fn symmetrize(m: DMatrix<f64>) -> DMatrix<f64> {
    let t = m.transpose();
    (m + t) * 0.5
}

/// LU inverse, `None` when singular or not finite.
fn invert(m: DMatrix<f64>) -> Option<DMatrix<f64>> {
    let inv = m.try_inverse()?;
    inv.iter().all(|v| v.is_finite()).then_some(inv)
}

/// The eigendecomposition of a symmetric `x`, after checking `x ≥ 0` to within `psd_tol`
/// relative to its largest eigenvalue.
fn psd_eigen(
    x: &DMatrix<f64>,
    psd_tol: f64,
    which: Which,
) -> Result<Step<SymmetricEigen<f64, nalgebra::Dyn>>> {
    let eig = sym_eigen(x)?;
    let scale = eig.eigenvalues.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let min = eig
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    if scale > 0.0 && min < -psd_tol * scale {
        return Ok(Err(Infeasibility::NotPsd {
            which,
            min_eig_rel: min / scale,
        }));
    }
    Ok(Ok(eig))
}

/// The symmetric square root `U Λ^{1/2} Uᵀ`; tiny negative eigenvalues (rounding, within the
/// tolerance already checked) are clipped to 0.
fn psd_root(eig: &SymmetricEigen<f64, nalgebra::Dyn>) -> DMatrix<f64> {
    let sqrt = eig.eigenvalues.map(|v| v.max(0.0).sqrt());
    let u = &eig.eigenvectors;
    u * DMatrix::from_diagonal(&sqrt) * u.transpose()
}

/// ρ(X Y) for X = root², Y ≥ 0: the largest eigenvalue of the symmetric `root Y root`, which is
/// similar to XY and computed without a nonsymmetric eigensolver.
fn spectral_radius_product(root: &DMatrix<f64>, y: &DMatrix<f64>) -> Result<f64> {
    if root.is_empty() {
        return Ok(0.0);
    }
    let m = symmetrize(root * y * root);
    let eig = sym_eigen(&m)?;
    Ok(eig.eigenvalues.iter().copied().fold(0.0, f64::max))
}

/// Symmetric eigendecomposition with the iteration cap this crate requires.
fn sym_eigen(m: &DMatrix<f64>) -> Result<SymmetricEigen<f64, nalgebra::Dyn>> {
    SymmetricEigen::try_new(m.clone(), f64::EPSILON, SYM_MAX_ITER).ok_or_else(|| {
        NumericsError::NoConvergence {
            algorithm: "symmetric eigen",
            iterations: SYM_MAX_ITER,
            context: "Riccati solution".into(),
        }
    })
}
