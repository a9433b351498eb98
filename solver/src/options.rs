//! Options, modes and what a solve reports.

/// Solve mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Iterate until the KKT residuals are below the tolerances.
    Converged,
    /// Exactly one SQP iteration (full step) per solve, as acados' RTI.
    RealTime,
}

/// When the exact Hessian's second-order terms W_k are replaced by their
/// positive parts W_k+ (`psd_part`; acados' `PROJECT` regularisation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Projection {
    /// Always: the condensed Hessian H_GN + sum S~_k' W_k+ S~_k is positive
    /// definite by construction, but it misses the negative curvature, and
    /// the SQP converges only linearly where that matters (CNMPC-F's free yaw).
    Always,
    /// Only when the unprojected condensed Hessian H_GN + sum S~_k' W_k S~_k
    /// is not positive definite (its LDL' factorisation meets a non-positive
    /// pivot): then every stage is projected and the Hessian rebuilt. Where
    /// the exact Hessian is positive definite the step is Newton's (CNMPC-F,
    /// 60 closed-loop solves from hover in `tests/tests/solver_cnmpc_f.rs`:
    /// 746 -> 526 SQP iterations against `Always`, 420 with
    /// `Options::working_set_augmentation` and `Options::damping`).
    /// The unprojected Hessian is tried only near a solution, after an SQP
    /// step of at most `Options::unprojected_step` (see there).
    IfIndefinite,
    /// Never: the unprojected exact Hessian where it is positive definite,
    /// Gauss-Newton where it is not (acados' `NO_REGULARIZE`, with a fallback).
    Never,
}

/// Solver options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Converged or real-time iteration.
    pub mode: Mode,
    /// SQP iteration limit (Converged mode).
    pub max_sqp_iterations: usize,
    /// Active-set iteration limit per QP.
    pub max_qp_iterations: usize,
    /// Tolerance on the stationarity residual (infinity norm).
    pub tol_stationarity: f64,
    /// Tolerance on the bound violations.
    pub tol_feasibility: f64,
    /// Tolerance on the complementarity products.
    pub tol_complementarity: f64,
    /// Backtracking steps of the line search before the smallest step is taken.
    pub max_line_search: usize,
    /// Start each solve from the previous solution shifted by one stage, and the
    /// QP from the shifted working set.
    pub warm_start: bool,
    /// Within a solve, keep the Gauss-Newton Hessian (and its factor) of the
    /// previous SQP iteration when that iteration's step was small:
    /// max |a du| <= hessian_reuse_step * max(1, max |u|). The gradient, the
    /// constraint rows and the KKT test stay exact, so the solution is the same;
    /// only the (already fast) local convergence is slightly slower. 0 disables.
    /// Not applied with the exact Hessian (it moves with the multipliers: a
    /// frozen one stalls CNMPC-F's solves).
    pub hessian_reuse_step: f64,
    /// Constant-A models (the X/Y agents): the first QP of a solve keeps the
    /// Hessian factor in store (of the previous solve) when every entry of
    /// every B_k moved by at most this fraction of its value since that
    /// factorisation. H_ab = 2 B_a' M_ab B_b depends on the iterate only
    /// through the B_k, so each Hessian entry moved by at most (1 + t)^2 - 1:
    /// an inexact Newton step whose gradient, rows and KKT test stay exact,
    /// so the solution is the same. 3e-4 saves most factorisations at the
    /// price of a few more QPs (measured on the X agent's closed loop of the
    /// benchmark: 2.65 -> 2.96 QPs a solve, 10.8 -> 7.6 us; Y: 3.11 QPs
    /// either way, 10.7 -> 7.6 us); 0 disables.
    pub factor_reuse_across_solves: f64,
    /// Use the exact Hessian of the Lagrangian instead of Gauss-Newton's:
    ///   H = H_GN + sum_k S~_k' W_k S~_k,  W_k = sum_i mu_{k+1,i} d2F_{k,i}/dz2,
    /// z = (x_k, u_k), S~_k = dz_k/du, mu the adjoint of the dynamics (output
    /// residuals and state-bound multipliers of the last QP); W_k from the
    /// generated `discrete_hessian`, projected onto its positive part per
    /// stage as `projection` says; where H is still not positive definite the
    /// iteration falls back to Gauss-Newton. For large-residual nonlinear problems
    /// (CNMPC-F), where Gauss-Newton converges only linearly; more work per iteration.
    /// A solve that does not start from the shifted previous solution takes
    /// its first QP with Gauss-Newton. Default: the declaration's `hessian:`
    /// (`HESSIAN_EXACT`).
    ///
    /// On the constant-A path (`Self::ACF`: the X/Y agents) A constant makes
    /// W_k = blockdiag(0, W_uu,k), so H = H_GN + blockdiag(W_uu,k) from the
    /// path's tables. There the W_k are formed only when the Hessian is
    /// factored, and the factor is reused as Gauss-Newton's is: after a small
    /// step within a solve (`hessian_reuse_step`) and across solves while the
    /// B_k move little (`factor_reuse_across_solves`), its W_k those of an
    /// earlier iterate. That is an inexact Newton step with the exact gradient,
    /// rows and KKT test, so the solution is the same; it converges faster
    /// than Gauss-Newton where the residuals are large (the X agent's first
    /// 12 steps from rest, the input saturated: 47 SQP iterations instead of
    /// 69, `tests/tests/solver_kkt.rs`) at the cost of a Gauss-Newton
    /// iteration.
    pub exact_hessian: bool,
    /// Switch a solve to the exact Hessian (as `exact_hessian`) from this SQP
    /// iteration on, when Gauss-Newton has not converged by then: linear models
    /// never get there, small-residual problems rarely; the solves that do
    /// are the slow tail of Gauss-Newton's linear convergence. Default: the
    /// declaration's `exact_hessian_after:` (`EXACT_HESSIAN_AFTER`, 10 if not
    /// given). With 3 instead of 10, MPC-PID's outer loop on the benchmark's
    /// closed loop (its own model) took 4.0 instead of 5.2 SQP iterations a
    /// solve, for 10 % more instructions (the exact iterations are dearer),
    /// but on the quadrotor (`dnmpc compare`, the model mismatched) 43 of
    /// the rectangles' 520 solves reached the iteration limit (0 with 10);
    /// CNMPC-R gained no iterations. So every declaration keeps 10.
    /// `usize::MAX` disables the switch.
    pub exact_hessian_after: usize,
    /// Anderson acceleration of the exact-Hessian SQP (Converged mode), depth
    /// m <= `AA_MAX`: the convexified Hessian misses the negative curvature of
    /// a nearly flat direction (CNMPC-F's free yaw) and the iteration
    /// u+ = G(u) = u + a du converges linearly; with f_j = G(u_j) - u_j and
    /// the last m differences dU, dF, the next iterate is
    ///   u+ = G(u) - (dU + dF) gamma,  gamma = argmin |f - dF gamma|,
    /// clipped to the input box, taken when its merit is not above that of
    /// G(u). 0 disables. Default 3, and 0 on the constant-A path (`Self::ACF`):
    /// its exact Hessian lags by design (see `exact_hessian`), and each
    /// Anderson step costs an extra trajectory and merit evaluation.
    pub anderson_depth: usize,
    /// When the exact Hessian's W_k are projected (see `Projection`).
    pub projection: Projection,
    /// `Projection::IfIndefinite` tries the unprojected Hessian only after an
    /// SQP step max |a du| <= unprojected_step * max(1, max |u|): far from a
    /// solution it is indefinite and the attempt is wasted (counted on
    /// CNMPC-F's benchmark loop with the attempt made at every iteration:
    /// indefinite at every first iteration of a solve, from the shifted
    /// solution, and after 778 of 798 steps above 1e-2; positive definite
    /// after 3,386 of 4,242 smaller ones).
    pub unprojected_step: f64,
    /// Second-order correction of a rejected full step (Converged mode,
    /// nonlinear models with state bounds): when the merit rejects
    /// u + du, the QP is solved once more with the rows' bounds shifted by
    /// their linearisation error at the trial,
    ///   e_r = x_r(u + du) - x_r(u) - C_r du,  x_lb - x_r - e_r <= C_r d <= x_ub - x_r - e_r,
    /// (same Hessian and gradient, hot-started) and u + d is taken when the
    /// merit accepts it; otherwise the backtracking goes on along du. Against
    /// the Maratos effect at curved bounds: CNMPC-F's take-off, where the
    /// tilt bounds are active, otherwise crawls at a = 1/8 and stalls.
    pub second_order_correction: bool,
    /// Where the unprojected exact Hessian H is indefinite (`Projection::
    /// IfIndefinite`, `Never`), first try it augmented on the working set W
    /// of the last QP (its input boxes and hard-mode state-bound rows,
    /// a_i' du = b_i; not the input-constraint rows, whose feasibility to
    /// round-off the plant checks):
    ///   H + sum_W rho_i a_i a_i',  g - sum_W rho_i b_i a_i,
    ///   rho_i = working_set_augmentation * max_v H_vv / |a_i|^2,
    /// before projecting. On the face {a_i' du = b_i, i in W} the QP objective
    /// changes by a constant only, so where the QP's solution keeps W active
    /// it is the exact-Hessian step with the exact multipliers; and the
    /// augmented H is positive definite for large enough rho where the reduced
    /// Hessian Z' H Z on that face is (Debreu's lemma), as near a strict local
    /// minimum, where the full H need not be. As the augmented H dominates H,
    /// once H was indefinite in a solve the augmented one is tried first.
    /// Measured on CNMPC-F's climb from the ground (40 closed-loop solves,
    /// each also solved without it from the same warm start,
    /// `tests/tests/solver_cnmpc_f.rs`): 484 instead of 757 SQP iterations,
    /// the same optima. 0 disables.
    pub working_set_augmentation: f64,
    /// Levenberg-Marquardt damping of the SQP (Converged mode, nonlinear
    /// models other than the constant-A path): the QP's Hessian is factored
    /// as H + lambda max_v(H_vv) I, with lambda = 0 at the start of a solve,
    /// lambda <- max(4 lambda, damping) after a step the line search
    /// shortened, lambda <- lambda / 8 after a full step (0 below
    /// damping / 64). The damping acts most on the directions of little
    /// curvature, where a full step leaves the region in which the QP model
    /// holds: CNMPC-F's free yaw, whose only curvature is its input weight
    /// (2 r_Mpsi = 0.02), makes the reduced Hessian nearly singular at the
    /// take-off. Measured on its first 20 closed-loop solves
    /// from the ground, each also solved without it from the same warm start
    /// (`tests/tests/solver_cnmpc_f.rs`): 3 instead of 6 at the iteration
    /// limit. The KKT test is unchanged (only the steps are damped). Default:
    /// 1e-6 for a declaration with `hessian: exact` (`HESSIAN_EXACT`), else
    /// 0: with 1e-6 for every declaration, MPC-PID's Gauss-Newton SQP took
    /// 1.2 instead of 0.6 ms per solve on the rectangles (`dnmpc compare
    /// --configs mpc-pid --no-baseline`, mean solve). 0 disables.
    pub damping: f64,
    /// A QP whose shifted working set (input boxes and state-bound rows,
    /// with their modes) is cheap to solve on its face is first solved
    /// there in primal form, by primal-dual active-set steps on a dense
    /// reduced system of the free inputs (`Solver::qp_face`), without the
    /// working set's Gram factor; the dual iterations take over if it does
    /// not settle in 6 steps or within twice the cost of that Gram factor. The
    /// solution is the same (the KKT conditions are checked to the dual
    /// iterations' tolerances). It serves the Z agent's climb at full thrust
    /// (`tests/tests/solver_kkt.rs`: 304 against 433 QP iterations over 120
    /// steps) and CNMPC-F's climb, with about 60 boxes and 37 tilt rows
    /// active (`tests/tests/solver_cnmpc_f.rs`: 942 against 1592 over the
    /// first 40 steps). Not with input-constraint rows on. false: the dual
    /// iterations only.
    pub face_hot_start: bool,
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
            second_order_correction: true,
            working_set_augmentation: 1.0,
            damping: if hessian_exact { 1e-6 } else { 0.0 },
            face_hot_start: true,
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
