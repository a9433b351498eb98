//! Options, modes and what a solve reports.

/// Solve mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Iterate until the KKT residuals are below the tolerances.
    Converged,
    /// Exactly one SQP iteration (full step) per solve, as acados' RTI.
    RealTime,
}

/// The most iterates whose merits the nonmonotone line search remembers
/// (`Options::nonmonotone_memory`).
pub const MERIT_MEMORY_MAX: usize = 8;

/// When the exact Hessian's second-order terms W_k are replaced by their
/// positive parts W_k+ (`psd_part`; acados' `PROJECT` regularisation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Projection {
    /// Always: H_GN + sum S~_k' W_k+ S~_k is positive definite by
    /// construction, but misses the negative curvature.
    Always,
    /// Only when the unprojected H_GN + sum S~_k' W_k S~_k is not positive
    /// definite (a non-positive pivot of its factor), tried only after an SQP
    /// step of at most `Options::unprojected_step`.
    IfIndefinite,
    /// Never: the unprojected exact Hessian where it is positive definite,
    /// Gauss-Newton where it is not (acados' `NO_REGULARIZE`, with a fallback).
    Never,
}

/// Solver options. A generated module's `default_options()` gives the
/// declaration's defaults ([`Options::for_declaration`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Converged or real-time iteration. Default: `Converged`.
    pub mode: Mode,
    /// SQP iteration limit (Converged mode). Default 50.
    pub max_sqp_iterations: usize,
    /// Active-set iteration limit per QP. Default 1000.
    pub max_qp_iterations: usize,
    /// Tolerance on the stationarity residual (infinity norm). Default 1e-8.
    pub tol_stationarity: f64,
    /// Tolerance on the bound violations. Default 1e-8.
    pub tol_feasibility: f64,
    /// Tolerance on the complementarity products. Default 1e-8.
    pub tol_complementarity: f64,
    /// Backtracking steps of the line search before the smallest step is
    /// taken. Default 30.
    pub max_line_search: usize,
    /// Start each solve from the previous solution shifted by one stage, and
    /// the QP from the shifted working set. Default true.
    pub warm_start: bool,
    /// Within a solve, keep the Gauss-Newton Hessian and its factor after an
    /// SQP step max |a du| <= hessian_reuse_step * max(1, max |u|) (gradient,
    /// rows and KKT test stay exact). Not with the exact Hessian. Default
    /// 3e-2; 0 disables.
    pub hessian_reuse_step: f64,
    /// Constant-A models: the first QP of a solve keeps the previous solve's
    /// Hessian factor while every entry of every B_k moved by at most this
    /// fraction of itself since it was factored. Default 3e-4; 0 disables.
    pub factor_reuse_across_solves: f64,
    /// The exact Hessian of the Lagrangian, H_GN + sum_k S~_k' W_k S~_k with
    /// W_k from the generated `discrete_hessian`, regularised as `projection`
    /// says; a solve not warm-started takes its first QP with Gauss-Newton
    /// (unless a lifted phase led it, `lifted_iterations`).
    /// On the constant-A path it is formed only where the factor is rebuilt.
    /// Default: the declaration's `hessian:`.
    pub exact_hessian: bool,
    /// Switch an unconverged Gauss-Newton solve to the exact Hessian from
    /// this SQP iteration on. Default: the declaration's
    /// `exact_hessian_after:` (10); `usize::MAX` disables.
    pub exact_hessian_after: usize,
    /// Depth m <= [`crate::AA_MAX`] of the Anderson acceleration of the
    /// exact-Hessian SQP's iterates (Converged mode), a step taken when its
    /// merit is not above the plain one. Default 3 (0 on the constant-A
    /// path); 0 disables.
    pub anderson_depth: usize,
    /// When the exact Hessian's W_k are projected. Default `IfIndefinite`.
    pub projection: Projection,
    /// `Projection::IfIndefinite` tries the unprojected Hessian only after an
    /// SQP step max |a du| <= unprojected_step * max(1, max |u|). Default 1e-2.
    pub unprojected_step: f64,
    /// When the merit rejects a full step (Converged mode, nonlinear models
    /// with state bounds), re-solve the QP up to this many times with the
    /// rows' bounds shifted by their linearisation error at the trial and,
    /// where the outputs are states and no input-constraint row is on, the
    /// gradient corrected by the outputs' (each grown by the corrected
    /// step's own error) before backtracking. Default 3; 0 disables.
    pub second_order_corrections: usize,
    /// The Armijo test compares a trial's merit with the largest merit of
    /// this many last iterates (1: monotone; at most `MERIT_MEMORY_MAX`),
    /// so that a full step may raise the merit for a few iterations.
    /// Default 3.
    pub nonmonotone_memory: usize,
    /// Where the unprojected exact Hessian is indefinite, first try it
    /// augmented on the last QP's working set W (boxes, hard state rows,
    /// input-constraint rows):
    /// H + sum_W rho_i a_i a_i', rho_i = this * max_v H_vv / |a_i|^2, with
    /// the matching linear term. Default 1; 0 disables.
    pub working_set_augmentation: f64,
    /// Levenberg-Marquardt damping (Converged mode, nonlinear models off the
    /// constant-A path): H + lambda max_v(H_vv) I, lambda raised to at least
    /// this after a shortened step and divided by 8 after a full one.
    /// Default 1e-6 with the exact Hessian, else 0; 0 disables.
    pub damping: f64,
    /// Solve the QP first on the shifted working set's face by primal-dual
    /// active-set steps (`qp_face`), where that costs less than the working
    /// set's Gram factor; the dual iterations take over if it does not
    /// settle. Not with input-constraint rows on. Default true.
    pub face_hot_start: bool,
    /// A cold start (not warm-started, no initial guess given; Converged
    /// mode, models whose A_k vary) first takes up to this many lifted
    /// Gauss-Newton steps: the states carried as iterates of their own, each
    /// QP condensed with the dynamics' defects (multiple shooting, see
    /// `docs/solver.md`), each step's length from a line search on the cost
    /// plus an L1 penalty of the defects; single shooting then goes on from
    /// their inputs, with the exact Hessian from its first QP. A lifted phase
    /// that meets a non-finite value or a failed QP is dropped. Default: the
    /// declaration's `cold_start:` (0, off, unless it says `lifted(n)`).
    pub lifted_iterations: usize,
    /// The lifted phase hands over to single shooting after a step
    /// max |a du| <= lifted_step_tol * max(1, max |u|) whose defects are at
    /// most lifted_step_tol * max(1, max |xl|). Default 1e-3.
    pub lifted_step_tol: f64,
    /// A cold solve in single shooting (no lifted phase; Converged mode)
    /// takes its first this many QPs with the soft rows' penalties at zero,
    /// then puts them back: the cost and the hard constraints set the route
    /// (see `docs/solver.md`). No convergence is declared before; a solve
    /// that fails before reports its cost without the soft penalties.
    /// Models without soft rows ignore it. Default 0, off; a declaration's
    /// default options carry its `soft_rows_after: n`.
    pub soft_rows_after: usize,
}

impl Options {
    /// The defaults for a declaration: Converged mode, 50 SQP and 1000 QP
    /// iterations, tolerances 1e-8, warm start, the declaration's Hessian
    /// (`hessian_exact`, `exact_hessian_after`), Anderson depth 3 (0 on the
    /// constant-A path, `constant_a_path`), damping 1e-6 with the exact
    /// Hessian (else 0). A generated module's `default_options()` calls it
    /// with its declaration's values.
    pub const fn for_declaration(
        hessian_exact: bool,
        exact_hessian_after: usize,
        constant_a_path: bool,
    ) -> Self {
        Options {
            mode: Mode::Converged,
            max_sqp_iterations: 50,
            max_qp_iterations: 1000,
            tol_stationarity: 1e-8,
            tol_feasibility: 1e-8,
            tol_complementarity: 1e-8,
            max_line_search: 30,
            warm_start: true,
            hessian_reuse_step: 3e-2,
            factor_reuse_across_solves: 3e-4,
            exact_hessian: hessian_exact,
            exact_hessian_after,
            anderson_depth: if constant_a_path { 0 } else { 3 },
            projection: Projection::IfIndefinite,
            unprojected_step: 1e-2,
            second_order_corrections: 3,
            nonmonotone_memory: 3,
            working_set_augmentation: 1.0,
            damping: if hessian_exact { 1e-6 } else { 0.0 },
            face_hot_start: true,
            lifted_iterations: 0,
            lifted_step_tol: 1e-3,
            soft_rows_after: 0,
        }
    }
}

/// Outcome of a solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// KKT residuals below the tolerances.
    Converged,
    /// SQP or QP iteration limit reached (always, unless converged, in RealTime mode).
    MaxIterations,
    /// A QP with hard bounds has no feasible point (or the bounds are inconsistent).
    Infeasible,
    /// Non-finite input or data, or a failed factorisation.
    NumericalFailure,
}

/// What a solve returns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    /// Outcome.
    pub status: Status,
    /// Number of QPs solved.
    pub sqp_iterations: usize,
    /// Active-set iterations, summed over the QPs.
    pub qp_iterations: usize,
    /// Objective at the returned iterate: tracking cost J plus slack penalties.
    pub cost: f64,
    /// The slack penalty part of `cost`.
    pub slack_penalty: f64,
    /// max |dJ/du + sum lambda dc/du| (and of the slack rows).
    pub stationarity: f64,
    /// Largest violation of an input bound or a hard state bound.
    pub primal_feasibility: f64,
    /// Largest negative multiplier (0 for the active-set QP).
    pub dual_feasibility: f64,
    /// Largest |multiplier x constraint slack|.
    pub complementarity: f64,
}

impl SolveReport {
    /// A report of a solve that did not start (`status`), without iterates.
    pub(crate) fn failed(status: Status) -> Self {
        SolveReport {
            status,
            sqp_iterations: 0,
            qp_iterations: 0,
            cost: f64::NAN,
            slack_penalty: f64::NAN,
            stationarity: f64::NAN,
            primal_feasibility: f64::NAN,
            dual_feasibility: f64::NAN,
            complementarity: f64::NAN,
        }
    }
}
