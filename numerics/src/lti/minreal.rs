//! Minimal realization by orthogonal staircase reduction.
//!
//! Follows SLICOT `TB01PD` (JOB = 'M', no balancing): first the controllability staircase of
//! `(A, B)` (SLICOT `TB01UD`/`AB01ND`; P. Van Dooren, "The generalized eigenstructure problem in
//! linear system theory", IEEE TAC 26, 1981, Algorithm 1; A. Varga, "Numerically stable algorithm
//! for standard controllability form determination", Electronics Letters 17, 1981) separates the
//! controllable part; the same reduction on the dual `(Aᵀ, Cᵀ)` of that part then separates the
//! observable part. Only orthogonal similarity transformations are used, so the reduction is
//! backward stable.
//!
//! The rank of each staircase block is decided, as in SLICOT (`MB03OY`), by a Householder QR with
//! column pivoting; SLICOT also estimates the condition of the leading triangle incrementally,
//! here a block's rank is the number of pivots taken before the largest remaining column norm
//! falls to the threshold. The tolerance is relative, as SLICOT's (see [`minreal`]). Subspaces
//! come from that QR and not from an SVD: nalgebra 0.35 returns inaccurate singular *vectors* for
//! rank-deficient matrices (`U Σ Vᵀ ≠ W`, dimforge/nalgebra issues #1072 and #1172), which is
//! exactly the case rank decisions meet (the crate's SVD, [`crate::linalg::svd`], checks and
//! refuses such factorizations rather than repairing them).

use nalgebra::DMatrix;

use crate::error::{NumericsError, Result};
use crate::types::state_space::check_finite;
use crate::types::{StateSpace, TimeDomain};

/// The controllability staircase form of `(A, B)`: `Ã = ZᵀAZ`, `B̃ = ZᵀB` with `Z` orthogonal and
///
/// ```text
///        ┌ Ac  *  ┐        ┌ Bc ┐
///   Ã =  │        │,  B̃ =  │    │,   (Ac, Bc) controllable, Ac is ncont×ncont.
///        └ 0   Au ┘        └ 0  ┘
/// ```
///
/// `Ac` is block upper Hessenberg with sub-diagonal blocks of full row rank, of sizes `blocks`.
#[derive(Clone, Debug)]
pub struct Staircase {
    /// `ZᵀAZ`.
    pub a: DMatrix<f64>,
    /// `ZᵀB`.
    pub b: DMatrix<f64>,
    /// The orthogonal transformation (state `x = Z x̃`).
    pub z: DMatrix<f64>,
    /// Order of the controllable part.
    pub ncont: usize,
    /// Sizes of the staircase blocks (their sum is `ncont`).
    pub blocks: Vec<usize>,
}

/// The default relative rank tolerance, `n²·ε` as SLICOT `TB01UD` (`TOLDEF = N*N*EPS`).
pub fn default_tolerance(n: usize) -> f64 {
    let n = n.max(1) as f64;
    n * n * f64::EPSILON
}

/// Householder QR with column pivoting (Businger & Golub 1965) of `w` (r×c): an orthogonal r×r
/// `Q` whose first `rank` columns span the numerical range of `w`, where `rank` is the number of
/// pivots taken before the largest remaining column norm falls to `threshold` or below. The
/// remaining columns span the numerical null space of `wᵀ`.
pub(crate) fn range_basis(w: &DMatrix<f64>, threshold: f64) -> (DMatrix<f64>, usize) {
    let (r, c) = w.shape();
    let mut w = w.clone();
    let mut q = DMatrix::identity(r, r);
    let mut rank = 0;
    for j in 0..r.min(c) {
        let (p, norm) =
            (j..c)
                .map(|k| (k, w.view((j, k), (r - j, 1)).norm()))
                .fold(
                    (j, -1.0),
                    |best, cand| if cand.1 > best.1 { cand } else { best },
                );
        if norm <= threshold {
            break;
        }
        w.swap_columns(j, p);
        // Reflector H = I − 2vvᵀ/(vᵀv) mapping w[j.., j] to ∓‖·‖e₁; the sign avoids cancellation.
        let mut v = w.view((j, j), (r - j, 1)).into_owned();
        let sign = if v[0] < 0.0 { -1.0 } else { 1.0 };
        v[0] += sign * norm;
        let scale = 2.0 / v.norm_squared();
        let mut tail = w.view_mut((j, j), (r - j, c - j));
        let vt_tail = v.transpose() * &tail;
        tail -= &v * vt_tail * scale;
        let mut q_cols = q.columns_mut(j, r - j);
        let q_v = &q_cols * &v;
        q_cols -= q_v * v.transpose() * scale;
        rank = j + 1;
    }
    (q, rank)
}

/// Apply `diag(I_k, U)` as a similarity from row/column `k` on: `A ← QᵀAQ`, `B ← QᵀB`, `Z ← ZQ`.
fn apply_rotation(
    a: &mut DMatrix<f64>,
    b: &mut DMatrix<f64>,
    z: &mut DMatrix<f64>,
    k: usize,
    u: &DMatrix<f64>,
) {
    let len = a.nrows() - k;
    let ut = u.transpose();
    let rows = &ut * a.rows(k, len);
    a.rows_mut(k, len).copy_from(&rows);
    let cols = a.columns(k, len) * u;
    a.columns_mut(k, len).copy_from(&cols);
    let b_rows = &ut * b.rows(k, len);
    b.rows_mut(k, len).copy_from(&b_rows);
    let z_cols = z.columns(k, len) * u;
    z.columns_mut(k, len).copy_from(&z_cols);
}

/// Controllability staircase of `(A, B)` (SLICOT `AB01ND`).
///
/// `tol` is a relative rank tolerance: each staircase block (first `B`, then the newest
/// sub-diagonal block of `A`) is compressed by a pivoted Householder QR with threshold
/// `tol·max(‖A‖_F, ‖B‖_F)`; the default is [`default_tolerance`] `= n²·ε`. The staircase stops
/// when a block has rank 0: the remaining states are uncontrollable.
pub fn controllability_staircase(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    tol: Option<f64>,
) -> Result<Staircase> {
    let n = a.nrows();
    if a.ncols() != n || b.nrows() != n {
        return Err(NumericsError::Dimension(format!(
            "staircase: A must be square and B have as many rows; got A {}×{}, B {}×{}",
            a.nrows(),
            a.ncols(),
            b.nrows(),
            b.ncols()
        )));
    }
    check_finite("A", a)?;
    check_finite("B", b)?;
    let tol = check_tol(tol, n)?;
    let threshold = tol * a.norm().max(b.norm());

    let (mut a, mut b) = (a.clone(), b.clone());
    let mut z = DMatrix::identity(n, n);
    let mut blocks = Vec::new();
    let mut k = 0;
    // The columns of the block to compress next: B first, then the last sub-diagonal block of A.
    let mut prev: Option<(usize, usize)> = None;
    while k < n {
        let w = match prev {
            None => b.rows(k, n - k).into_owned(),
            Some((j0, width)) => a.view((k, j0), (n - k, width)).into_owned(),
        };
        if w.ncols() == 0 {
            break;
        }
        let (u, rank) = range_basis(&w, threshold);
        if rank == 0 {
            break;
        }
        apply_rotation(&mut a, &mut b, &mut z, k, &u);
        // Rows below the rank are zero up to the tolerance; make them exactly zero, as SLICOT does.
        let below = n - k - rank;
        match prev {
            None => b.view_mut((k + rank, 0), (below, b.ncols())).fill(0.0),
            Some((j0, width)) => a.view_mut((k + rank, j0), (below, width)).fill(0.0),
        }
        blocks.push(rank);
        prev = Some((k, rank));
        k += rank;
    }
    Ok(Staircase {
        a,
        b,
        z,
        ncont: k,
        blocks,
    })
}

/// Validate a user tolerance or supply the default.
fn check_tol(tol: Option<f64>, n: usize) -> Result<f64> {
    match tol {
        None => Ok(default_tolerance(n)),
        Some(t) if t.is_finite() && (0.0..1.0).contains(&t) => Ok(t),
        Some(t) => Err(NumericsError::InvalidArgument(format!(
            "rank tolerance must be finite and in [0, 1), got {t}"
        ))),
    }
}

/// Remove the uncontrollable part: `(A, B, C) → (Ac, Bc, Cc)`.
fn controllable_part(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    tol: Option<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)> {
    let st = controllability_staircase(a, b, tol)?;
    let r = st.ncont;
    let cz = c * &st.z;
    Ok((
        st.a.view((0, 0), (r, r)).into_owned(),
        st.b.rows(0, r).into_owned(),
        cz.columns(0, r).into_owned(),
    ))
}

/// A minimal realization of `sys` (controllable and observable), with the same transfer function
/// and feedthrough, by the two staircase reductions of SLICOT `TB01PD`.
///
/// `tol` is the relative rank tolerance of each reduction: a staircase block keeps a pivot while
/// its largest remaining column norm exceeds `tol·max(‖A‖_F, ‖B‖_F)` (controllability) or
/// `tol·max(‖A‖_F, ‖C‖_F)` (observability). The default is `n²·ε` (SLICOT `TB01UD`'s
/// `TOLDEF = N*N*EPS`), which removes only what is uncontrollable or unobservable to rounding
/// and never more than that. A system assembled by floating-point operations (a non-orthogonal
/// similarity, a series with a cancelling factor) carries its removable part coupled at the
/// rounding level times the conditioning of the staircase, which can exceed `n²·ε`; pass a larger
/// value (e.g. `1e-10`) to remove such parts and near-cancellations. Too large a value removes
/// weakly but genuinely controllable states (small noise weights): check the frequency response.
/// No balancing is done first: scale a badly scaled system before calling.
pub fn minreal<T: TimeDomain>(sys: &StateSpace<T>, tol: Option<f64>) -> Result<StateSpace<T>> {
    let n = sys.nstates();
    check_tol(tol, n)?;
    if n == 0 {
        return Ok(sys.clone());
    }
    let (ac, bc, cc) = controllable_part(sys.a(), sys.b(), sys.c(), tol)?;
    // Observability of (Ac, Cc) is controllability of the dual (Acᵀ, Ccᵀ).
    let (ao_t, co_t, bo_t) =
        controllable_part(&ac.transpose(), &cc.transpose(), &bc.transpose(), tol)?;
    StateSpace::with_domain(
        ao_t.transpose(),
        bo_t.transpose(),
        co_t.transpose(),
        sys.d().clone(),
        sys.domain(),
    )
}
