//! The condensed QP, as external QP solvers take it.

/// The condensed QP of the current linearisation point, for testing and for
/// external QP solvers (e.g. Clarabel):
///
/// ```text
///   min 1/2 du' h du + g' du + sum_{r soft, enabled} (slack_l1[r] s_r + slack_l2[r] s_r^2)
///   s.t. du_lb <= du <= du_ub,
///        for enabled rows r: row_lb[r] - s_r <= rows[r] du <= row_ub[r] + s_r,
///        s_r >= 0 for soft rows, s_r = 0 for hard rows.
/// ```
///
/// `h` is the factored Hessian without the Levenberg-Marquardt term
/// (`Options::damping`, zero in `RealTime` mode) and `g` the QP's gradient
/// (with the working-set augmentation's linear term, if `h` carries it).
/// `du`, `slack` hold the solution of the last QP solved, and all the data
/// are that QP's: after a `Converged` solve, the QP of the last SQP
/// iteration, not one at the returned iterate.
#[derive(Clone, Copy, Debug)]
pub struct CondensedQp<'a, const NV: usize, const NR: usize> {
    /// Full symmetric Hessian (factor 1/2 convention), NV x NV.
    pub h: &'a [[f64; NV]; NV],
    /// Linear term.
    pub g: &'a [f64; NV],
    /// Lower bounds of the increments.
    pub du_lb: &'a [f64; NV],
    /// Upper bounds of the increments.
    pub du_ub: &'a [f64; NV],
    /// State-bound rows (row `k * NSB + i`), then the input-constraint rows
    /// (row `NRB + k * NIC + j`: D_j in the columns of u_k).
    pub rows: &'a [[f64; NV]; NR],
    /// Row lower bounds (`x_lb - xbar`; `ic_lb - D u_k - e`).
    pub row_lb: &'a [f64; NR],
    /// Row upper bounds (`x_ub - xbar`; `ic_ub - D u_k - e`).
    pub row_ub: &'a [f64; NR],
    /// Whether a row belongs to the problem (stage >= first_bounded_stage; input
    /// rows: a finite bound).
    pub row_enabled: &'a [bool; NR],
    /// Whether a row has a slack.
    pub row_soft: &'a [bool; NR],
    /// Linear slack penalty c1 per row.
    pub slack_l1: &'a [f64; NR],
    /// Quadratic slack penalty c2 per row (Hessian 2 c2).
    pub slack_l2: &'a [f64; NR],
    /// Solution of the last QP: increments.
    pub du: &'a [f64; NV],
    /// Solution of the last QP: slacks (0 for hard rows).
    pub slack: &'a [f64; NR],
    /// Objective of the last QP at its solution.
    pub objective: f64,
}
