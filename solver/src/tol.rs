//! The algorithm's tolerances besides the options' (`Options::tol_*`), each
//! in one place. Relative ones are scaled as their docs say.

/// Smallest pivot of a Hessian's L'DL (or U'DU) factor, relative to its diagonal
/// entry; below it the matrix counts as not positive definite.
pub const HESSIAN_PIVOT_MIN: f64 = 1e-13;
/// Smallest pivot of the face hot start's row Schur complement, relative.
pub const SCHUR_PIVOT_MIN: f64 = 1e-12;
/// Smallest pivot of the working set's Gram factor, relative to the new
/// member's Gram diagonal entry; below it the member is dependent.
pub const GRAM_PIVOT_MIN: f64 = 1e-12;
/// Violation of a bound or row beyond which it joins the working set (and
/// below which a face's primal point counts as feasible); a row's is this
/// times `max(1, max |c_r|)`.
pub const VIOLATION_TOL: f64 = 1e-11;
/// Multiplier steps below this, relative to the multipliers' scale, count
/// as zero in the ratio tests.
pub const DUAL_STEP_EPS: f64 = 1e-14;
/// Armijo constant of the line search's sufficient decrease.
pub const ARMIJO: f64 = 1e-4;
/// A predicted merit decrease below this, relative to 1 + |merit|, leaves
/// nothing to search along.
pub const MIN_PREDICTED_DECREASE: f64 = 1e-12;
/// Doublings of a full step at most, where the projected exact Hessian
/// missed negative curvature (`expand_step`).
pub const MAX_STEP_EXPANSIONS: usize = 10;
/// Ridge added to Anderson's normal equations, relative to their trace.
pub const ANDERSON_RIDGE: f64 = 1e-12;
/// Smallest pivot with which a block counts as positive definite in the
/// projection onto the positive part, relative to its diagonal entry.
pub const PSD_PIVOT_MIN: f64 = 1e-12;
/// Squared off-diagonal norm, relative to the squared diagonal's, at which
/// the Jacobi rotations stop.
pub const JACOBI_OFFDIAG_TOL: f64 = 1e-24;
