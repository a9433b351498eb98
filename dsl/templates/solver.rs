// ===========================================================================
// dnmpc condensed SQP solver: the model-independent part of every generated
// module (`dsl/templates/solver.rs`, pasted verbatim after the model code).
//
// It relies on the generated items of the same module: `NX`, `NU`, `NY`, `N`,
// `NSP`, `NSB`, `NIC`, `OUTPUT_INDEX`, `BOUNDED_STATES`, `A_CONSTANT`, `B_CONSTANT`,
// `Params`, `discrete`, `discrete_jacobians`, `discrete_hessian`, `ocp_data`,
// `input_constraints` and `math::sqrt`.
// `core` only, no heap, no `unsafe`, no panics on user data.
//
// Problem (no factor 1/2, the k = 0 stage term included):
//
//   min  J = sum_{k=0}^{N-1} [ (y_k - r_k)' Q (y_k - r_k) + (u_k - u_ref)' R (u_k - u_ref) ]
//            + (y_N - r_N)' P (y_N - r_N) + sum_k sum_i [ c1_i s_ki + c2_i s_ki^2 ]
//   s.t. x_0 = x0,  x_{k+1} = F(x_k, u_k, sp_k),  u_lb <= u_k <= u_ub,
//        x_lb_i - s_ki <= x_k[BOUNDED_STATES[i]] <= x_ub_i + s_ki   (k >= first_bounded_stage),
//        s_ki >= 0 (soft bound) or s_ki = 0 (hard bound),   y_k = x_k[OUTPUT_INDEX],
//        ic_lb_j <= D_j u_k + e_j <= ic_ub_j   (k = 0..N-1, hard; rows with both
//        bounds infinite are off: general linear input constraints, D and e from
//        the generated `input_constraints`).
//
// Method: single-shooting SQP with the Gauss-Newton Hessian. Each iteration
// (1) simulates x(u) and linearises: A_k = dF/dx, B_k = dF/du along (x_k, u_k);
// (2) condenses (only if a QP is solved there): the sensitivities
//     S_{k,j} = dx_k/du_j = A_{k-1} ... A_{j+1} B_j are propagated stage by
//     stage, only their bounded rows (C_k = S_k[BOUNDED_STATES]) stored;
// (3) forms the dense QP in the increments du (NV = N NU variables) and the slacks s
//       min 1/2 du' H du + g' du + sum (c1 s + c2 s^2)
//       s.t. u_lb - u <= du <= u_ub - u,
//            x_lb - xbar_k - s <= C_k du <= x_ub - xbar_k + s,  s >= 0,
//            ic_lb - D u_k - e <= D du_k <= ic_ub - D u_k - e   (input-constraint rows),
//     H = 2 (sum_k G_k' W_k G_k + blockdiag(R)),  g = 2 (sum_k G_k' W_k (ybar_k - r_k) + R (u - u_ref)),
//     W_k = Q (k < N), P (k = N), G_k = S_k[OUTPUT_INDEX]; g is the exact
//     gradient of J, by the adjoint recursion (`gradient_adjoint`);
//     H by a backward recursion over the stages (`stage_hessians`), its rows
//     formed along the sensitivity sweep;
// (4) factors H = U' D U (square-root free) and solves the QP with a dual
//     active-set method in the style of DAQP (least-distance dual, LDL' of the
//     working set's Gram matrix updated by appends and rank-one removals, hot
//     start from the previous working set; soft bounds handled in the dual, see
//     `qp_solve`);
// (5) globalises with a backtracking line search on the exact merit function
//       phi(u) = J(u) + sum_soft [c1 v+ + c2 (v+)^2] + mu sum_hard v+,
//     v+ = bound violation of x(u) (soft slacks eliminated: s = v+ is optimal),
//     mu >= 2 max |lambda_hard| (exact L1 penalty); a rejected full step gets
//     one second-order correction first (`Options::second_order_correction`);
// (6) stops when the KKT residuals at the new iterate, with the exact gradient
//     and the QP multipliers, are below the tolerances.
// Real-time mode: one SQP iteration per solve with a full step (acados RTI).
// What does not change is reused: for linear models (A_CONSTANT && B_CONSTANT)
// the sensitivities, H, its factor and the transformed constraint normals are
// computed once in `new`; the factor is computed only for QPs that are solved
// (the last linearisation of a solve serves only the KKT test) and, in
// Gauss-Newton mode, kept after small steps (`Options::hessian_reuse_step`).
// Models with a constant A and a varying B (`ACF`: the X/Y agents) skip the
// sensitivities in Gauss-Newton mode: H_ab = 2 B_a' M_ab B_b from tables of
// C A^i built once, the gradient by the adjoint recursion, and the line
// search's accepted trial supplies the next Jacobians.
// `Options::exact_hessian` adds the second-order term of the dynamics (needed
// by large-residual problems such as CNMPC-F, see `second_order_terms`),
// projected per stage where the whole is not positive definite
// (`Options::projection`); by default a solve switches to it when
// Gauss-Newton has not converged after `Options::exact_hessian_after`
// iterations.
// Every failure is a `Status`: non-finite inputs, data or model values and a
// failed factorisation are `NumericalFailure`, an infeasible QP `Infeasible`.
// Memory: everything lives in `Solver` (fixed arrays); its size is dominated by
// a few NV x NV matrices (H, its factor, the cached transformed box normals and,
// for the exact Hessian, the second-order term): with N = 40 about 86 KB for a
// 2x1 agent (112 KB with the constant-A tables, 138 KB with a bounded state), 1.1 MB for 10x3 (CNMPC-R) and 1.7 MB
// for 12x4 (CNMPC-F) (`core::mem::size_of::<Solver>()`).
// Construct large ones where the stack allows (a thread with a big stack, a
// `static`, or a `Box` in a hosted program).
// ===========================================================================

/// Number of QP variables besides the slacks: the input increments, `NV = N * NU`.
pub const NV: usize = N * NU;
/// Number of state-bound rows: one per stage `k = 0..=N` and bounded component `i`,
/// row index `k * NSB + i` (rows of stages before `first_bounded_stage` are disabled).
pub const NRB: usize = NSB * (N + 1);
/// Number of input-constraint rows: one per stage `k = 0..N-1` and declared
/// constraint `j`, row index `NRB + k * NIC + j` (after the state-bound rows).
pub const NRI: usize = NIC * N;
/// All QP rows: the state-bound rows, then the input-constraint rows.
pub const NR: usize = NRB + NRI;
/// Output rows of the condensed sensitivities, row index `k * NY + i`.
/// One-sided QP constraints: box upper (NV), box lower (NV), state row upper (NRB),
/// state row lower (NRB), input row upper (NRI), input row lower (NRI); the slacks'
/// nonnegativity is handled in the dual (see `qp_solve`).
const NCON: usize = 2 * NV + 2 * NRB + 2 * NRI;
/// The constraint ids before the input-constraint rows (all of them when none is on).
const NCON_SB: usize = 2 * NV + 2 * NRB;
/// Largest linearly independent working set: the number of QP variables (the
/// input-constraint rows are hard: their normals lie in the NV-space of du).
const NACT: usize = NV + NRB;
/// Packed unit lower triangle of the working set's Gram matrix.
const NLDL: usize = NACT * (NACT + 1) / 2;
/// `Solver::qp_face`'s primal hot start is tried when FACE_COST_RATIO of its
/// steps (the dense reduced factor, |F|^3 / 6 multiply-adds for the free
/// inputs F, and the rows' Schur complement) cost at most the transformed
/// normals, Gram entries and factor of the working set that the dual
/// iterations' hot start computes (a successful hot start mostly takes two
/// steps), and continued while its steps together cost at most
/// FACE_COST_RATIO times that (the estimate leaves out the hot start's
/// per-member work: one append, with its bookkeeping, per member).
const FACE_COST_RATIO: usize = 2;
/// Primal-dual active-set steps of `Solver::qp_face` before it gives up.
const FACE_STEPS: usize = 6;
/// Smallest quadratic slack penalty c2 used by the QP (its Hessian must be positive).
pub const SLACK_C2_MIN: f64 = 1e-8;
/// Rows of the stored H^{-1} (linear models only: their H never changes).
const HINV_N: usize = if A_CONSTANT && B_CONSTANT { NV } else { 0 };
/// Largest depth of the Anderson acceleration (`Options::anderson_depth`).
pub const AA_MAX: usize = 4;
/// Fast Gauss-Newton path of models with a constant A and a varying B (no state
/// bounds, small NX): the output sensitivities are G_k[:, j] = C A^{k-j-1} B_j, so
///   H_ab = 2 B_a' M_ab B_b,  M_ab = sum_{k > a} W_k (C A^{k-a-1})' (C A^{k-b-1})  (a >= b)
/// with the NX x NX tables M_ab computed once per A and weights, and the gradient
/// by the adjoint recursion; no sensitivities are propagated.
const ACF: bool = A_CONSTANT && !B_CONSTANT && NSB == 0 && NX <= 4;
/// Stages with an `M` table (lower triangle of stage pairs, packed), 0 unless `ACF`.
const NAM: usize = if ACF { N * (N + 1) / 2 } else { 0 };
/// Powers C A^i, i < N, while the tables are built (0 unless `ACF`).
const NAP: usize = if ACF { N } else { 0 };

/// Weights, bounds and soft-bound penalties of the OCP (diagonal weights).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OcpData {
    /// Stage output weights, diagonal of Q.
    pub q: [f64; NY],
    /// Terminal output weights, diagonal of P.
    pub p_term: [f64; NY],
    /// Input weights, diagonal of R.
    pub r: [f64; NU],
    /// Input reference of the input cost `(u - u_ref)' R (u - u_ref)`.
    pub u_ref: [f64; NU],
    /// Input lower bounds.
    pub u_lb: [f64; NU],
    /// Input upper bounds.
    pub u_ub: [f64; NU],
    /// Lower bounds of the states `BOUNDED_STATES`.
    pub x_lb: [f64; NSB],
    /// Upper bounds of the states `BOUNDED_STATES`.
    pub x_ub: [f64; NSB],
    /// Soft (slack with penalty) or hard bound, per bounded state.
    pub soft: [bool; NSB],
    /// Linear slack penalty c1 (per stage and component).
    pub soft_l1: [f64; NSB],
    /// Quadratic slack penalty c2 (floored at `SLACK_C2_MIN` in the QP).
    pub soft_l2: [f64; NSB],
    /// State bounds hold for `k = first_bounded_stage ..= N`.
    pub first_bounded_stage: usize,
    /// Lower bounds of the input constraints `D_j u_k + e_j` (`INPUT_CONSTRAINT_NAMES`);
    /// a row whose two bounds are infinite is off.
    pub ic_lb: [f64; NIC],
    /// Upper bounds of the input constraints.
    pub ic_ub: [f64; NIC],
}

/// General linear input constraints `lower_j <= rows[j] . u + offset[j] <= upper_j`
/// (generated `input_constraints(params)`; the solver takes `rows` and `offset`
/// from it and the bounds from `OcpData::ic_lb`, `ic_ub`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputConstraints {
    /// The constant rows D (NIC x NU).
    pub rows: [[f64; NU]; NIC],
    /// The offsets e.
    pub offset: [f64; NIC],
    /// The declared lower bounds.
    pub lower: [f64; NIC],
    /// The declared upper bounds.
    pub upper: [f64; NIC],
}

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
    /// On the constant-A path (`ACF`: the X/Y agents) A constant makes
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
    /// G(u). 0 disables. Default 3, and 0 on the constant-A path (`ACF`):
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

impl Default for Options {
    fn default() -> Self {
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
            exact_hessian: HESSIAN_EXACT,
            exact_hessian_after: EXACT_HESSIAN_AFTER,
            anderson_depth: if ACF { 0 } else { 3 },
            projection: Projection::IfIndefinite,
            unprojected_step: 1e-2,
            second_order_correction: true,
            working_set_augmentation: 1.0,
            damping: if HESSIAN_EXACT { 1e-6 } else { 0.0 },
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
    fn failed(status: Status) -> Self {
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

/// The condensed QP of the current linearisation point, for testing and for
/// external QP solvers (e.g. Clarabel):
///
///   min 1/2 du' h du + g' du + sum_{r soft, enabled} (slack_l1[r] s_r + slack_l2[r] s_r^2)
///   s.t. du_lb <= du <= du_ub,
///        for enabled rows r: row_lb[r] - s_r <= rows[r] du <= row_ub[r] + s_r,
///        s_r >= 0 for soft rows, s_r = 0 for hard rows.
///
/// `h` is the factored Hessian without the Levenberg-Marquardt term
/// (`Options::damping`, zero in `RealTime` mode) and `g` the QP's gradient
/// (with the working-set augmentation's linear term, if `h` carries it).
/// `du`, `slack` hold the solution of the last QP solved, and all the data
/// are that QP's: after a `Converged` solve, the QP of the last SQP
/// iteration, not one at the returned iterate.
#[derive(Clone, Copy, Debug)]
pub struct CondensedQp<'a> {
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

/// Internal QP outcome.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum QpStatus {
    Optimal,
    MaxIterations,
    Infeasible,
    Numerical,
}

/// Constraint kinds of the one-sided QP constraints n' du <= b (+ s).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// du_v <= ub_v - u_v (sigma = +1) or -du_v <= u_v - lb_v (sigma = -1).
    Box,
    /// c_r du - s_r <= ub - xbar (sigma = +1) or -c_r du - s_r <= xbar - lb (sigma = -1);
    /// input-constraint rows (r >= NRB) alike, with D_j in u_k's columns, never soft.
    Row,
}

/// Decode a constraint id into (kind, index, sigma).
#[inline]
#[allow(
    clippy::needless_range_loop,
    clippy::reversed_empty_ranges,
    clippy::absurd_extreme_comparisons,
    clippy::modulo_one,
    clippy::unnecessary_min_or_max,
    clippy::identity_op,
    clippy::erasing_op
)]
fn con_info(id: usize) -> (Kind, usize, f64) {
    if id < NV {
        (Kind::Box, id, 1.0)
    } else if id < 2 * NV {
        (Kind::Box, id - NV, -1.0)
    } else if id < 2 * NV + NRB {
        (Kind::Row, id - 2 * NV, 1.0)
    } else if id < NCON_SB {
        (Kind::Row, id - 2 * NV - NRB, -1.0)
    } else if id < NCON_SB + NRI {
        (Kind::Row, NRB + id - NCON_SB, 1.0)
    } else {
        (Kind::Row, NRB + id - NCON_SB - NRI, -1.0)
    }
}

/// The id of the other side of a row constraint (upper <-> lower).
#[inline]
#[allow(
    clippy::absurd_extreme_comparisons,
    clippy::unnecessary_min_or_max,
    clippy::identity_op,
    clippy::erasing_op
)]
fn other_side(id: usize) -> usize {
    if id < 2 * NV + NRB {
        id + NRB
    } else if id < NCON_SB {
        id - NRB
    } else if id < NCON_SB + NRI {
        id + NRI
    } else {
        id - NRI
    }
}

/// The columns `[start, end)` where row r can be nonzero: a state-bound row of
/// stage k depends on u_0 .. u_{k-1}, an input-constraint row of stage k on u_k.
#[inline]
#[allow(
    clippy::absurd_extreme_comparisons,
    clippy::unnecessary_min_or_max,
    clippy::identity_op,
    clippy::erasing_op
)]
fn row_cols(r: usize) -> (usize, usize) {
    if r < NRB {
        (0, (r / NSB.max(1)) * NU)
    } else {
        let k = (r - NRB) / NIC.max(1);
        (k * NU, (k + 1) * NU)
    }
}

/// Position of (r, c), c <= r, in a packed row-major lower triangle.
#[inline]
fn lidx(r: usize, c: usize) -> usize {
    r * (r + 1) / 2 + c
}

#[inline]
fn fabs(x: f64) -> f64 {
    if x < 0.0 {
        -x
    } else {
        x
    }
}

#[inline]
fn fmax(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

#[inline]
fn fmin(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

/// Dot product a' b with four partial sums (independent lanes the compiler
/// can vectorise; the order of summation differs from a plain loop).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut s = [0.0; 4];
    for (x, y) in ca.zip(cb) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    let mut t = (s[0] + s[2]) + (s[1] + s[3]);
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

/// y <- y + alpha x (over the common length).
#[inline]
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// A' v (the adjoint step), over the nonzero entries of v.
#[inline]
fn mul_transposed(a: &[[f64; NX]; NX], v: &[f64; NX]) -> [f64; NX] {
    let mut out = [0.0; NX];
    for (row, &m) in a.iter().zip(v) {
        if m != 0.0 {
            axpy(m, row, &mut out);
        }
    }
    out
}

/// y += sum_r f_r x_r[..y.len()] over the nonzero f_r: a row combination
/// (a vector-matrix product), four rows per pass over y.
#[inline]
fn comb_rows<const R: usize>(f: &[f64; R], x: &[[f64; NV]; R], y: &mut [f64]) {
    let n = y.len();
    let mut idx = [0usize; R];
    let mut m = 0;
    for (r, &fr) in f.iter().enumerate() {
        if fr != 0.0 {
            idx[m] = r;
            m += 1;
        }
    }
    let mut j = 0;
    while j + 4 <= m {
        let (a0, a1, a2, a3) = (f[idx[j]], f[idx[j + 1]], f[idx[j + 2]], f[idx[j + 3]]);
        let x0 = &x[idx[j]][..n];
        let x1 = &x[idx[j + 1]][..n];
        let x2 = &x[idx[j + 2]][..n];
        let x3 = &x[idx[j + 3]][..n];
        for ((((yi, v0), v1), v2), v3) in y.iter_mut().zip(x0).zip(x1).zip(x2).zip(x3) {
            *yi = (((*yi + a0 * v0) + a1 * v1) + a2 * v2) + a3 * v3;
        }
        j += 4;
    }
    if m - j == 3 {
        let (a0, a1, a2) = (f[idx[j]], f[idx[j + 1]], f[idx[j + 2]]);
        let x0 = &x[idx[j]][..n];
        let x1 = &x[idx[j + 1]][..n];
        let x2 = &x[idx[j + 2]][..n];
        for (((yi, v0), v1), v2) in y.iter_mut().zip(x0).zip(x1).zip(x2) {
            *yi = ((*yi + a0 * v0) + a1 * v1) + a2 * v2;
        }
    } else if m - j == 2 {
        let (a0, a1) = (f[idx[j]], f[idx[j + 1]]);
        let x0 = &x[idx[j]][..n];
        let x1 = &x[idx[j + 1]][..n];
        for ((yi, v0), v1) in y.iter_mut().zip(x0).zip(x1) {
            *yi = (*yi + a0 * v0) + a1 * v1;
        }
    } else if m - j == 1 {
        axpy(f[idx[j]], &x[idx[j]][..n], y);
    }
}

/// Weighted dot product sum_i a_i b_i w_i (four partial sums).
#[inline]
fn dotw(a: &[f64], b: &[f64], w: &[f64]) -> f64 {
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let cw = w.chunks_exact(4);
    let (ra, rb, rw) = (ca.remainder(), cb.remainder(), cw.remainder());
    let mut s = [0.0; 4];
    for ((x, y), z) in ca.zip(cb).zip(cw) {
        s[0] += x[0] * y[0] * z[0];
        s[1] += x[1] * y[1] * z[1];
        s[2] += x[2] * y[2] * z[2];
        s[3] += x[3] * y[3] * z[3];
    }
    let mut t = (s[0] + s[2]) + (s[1] + s[3]);
    for ((x, y), z) in ra.iter().zip(rb).zip(rw) {
        t += x * y * z;
    }
    t
}

/// y <- U^{-T} y for the unit upper triangular U of the leading n x n block
/// (row-major, strict upper part used): forward substitution by axpys with
/// the rows of U, from index `start` (y is zero before it).
#[inline]
fn ut_solve<const M: usize>(u: &[[f64; M]; M], y: &mut [f64; M], start: usize, n: usize) {
    for j in start..n {
        let yj = y[j];
        if yj != 0.0 {
            let (_, tail) = y[..n].split_at_mut(j + 1);
            axpy(-yj, &u[j][j + 1..n], tail);
        }
    }
}

/// z <- U^{-1} z (leading n x n block): back substitution by dot products
/// with the rows of U.
#[inline]
fn u_solve<const M: usize>(u: &[[f64; M]; M], z: &mut [f64; M], n: usize) {
    for j in (0..n).rev() {
        let s = dot(&u[j][j + 1..n], &z[j + 1..n]);
        z[j] -= s;
    }
}

/// Square-root-free factor A = U' D U of the leading n x n block of `a`
/// (upper triangle read; U unit upper, stored in the strict upper part;
/// 1/D in `dinv`), right-looking by rows so that every update is a
/// contiguous axpy:
///   d_j = A_jj,  A_ik -= A_ji A_jk / d_j (k >= i > j),  U_jk = A_jk / d_j.
/// Pivots are taken in blocks of four (j .. j + 3): the block's rows are
/// updated first, then every later row once with all four (the same
/// operations in the same order as one pivot at a time, a quarter of the
/// passes over the trailing rows). False if a pivot is not above `rel`
/// |dref_j| (dref: the unmodified diagonal).
fn udu_factor<const M: usize>(
    a: &mut [[f64; M]; M],
    n: usize,
    dinv: &mut [f64; M],
    dref: &[f64; M],
    rel: f64,
) -> bool {
    let mut j = 0;
    while j < n {
        let nb = if n - j >= 4 { 4 } else { n - j };
        for p in j..j + nb {
            let dp = a[p][p];
            if dp.is_nan() || dp <= rel * fabs(dref[p]) || !dp.is_finite() {
                return false;
            }
            let inv = 1.0 / dp;
            dinv[p] = inv;
            let (top, bottom) = a.split_at_mut(p + 1);
            let rowp = &top[p];
            for (off, rowq) in bottom[..j + nb - p - 1].iter_mut().enumerate() {
                let q = p + 1 + off;
                let f = rowp[q];
                if f != 0.0 {
                    axpy(-f * inv, &rowp[q..n], &mut rowq[q..n]);
                }
            }
        }
        let (top, bottom) = a.split_at_mut(j + nb);
        for (off, rowi) in bottom[..n - j - nb].iter_mut().enumerate() {
            let i = j + nb + off;
            if nb == 4 {
                let (r0, r1, r2, r3) = (&top[j], &top[j + 1], &top[j + 2], &top[j + 3]);
                let a0 = -r0[i] * dinv[j];
                let a1 = -r1[i] * dinv[j + 1];
                let a2 = -r2[i] * dinv[j + 2];
                let a3 = -r3[i] * dinv[j + 3];
                for ((((y, x0), x1), x2), x3) in rowi[i..n]
                    .iter_mut()
                    .zip(&r0[i..n])
                    .zip(&r1[i..n])
                    .zip(&r2[i..n])
                    .zip(&r3[i..n])
                {
                    *y = (((*y + a0 * x0) + a1 * x1) + a2 * x2) + a3 * x3;
                }
            } else {
                for p in j..j + nb {
                    let f = top[p][i];
                    if f != 0.0 {
                        axpy(-f * dinv[p], &top[p][i..n], &mut rowi[i..n]);
                    }
                }
            }
        }
        for p in j..j + nb {
            let inv = dinv[p];
            for v in a[p][p + 1..n].iter_mut() {
                *v *= inv;
            }
        }
        j += nb;
    }
    true
}

/// Dimension of a stage's (x, u).
const NZ: usize = NX + NU;

/// The positive part of the symmetric matrix `w`,
///   w+ = V max(L, 0) V'  (L, V its eigenvalues and eigenvectors),
/// into `out`. `w` is split into the blocks its sparsity couples (the
/// second derivatives of a model couple few of its variables: for a
/// quadrotor the attitude-thrust block and the body-rate block) and each
/// block is taken on its own: as it is when it is positive definite (an
/// LDL' factor with positive pivots exists), otherwise by its
/// eigen-decomposition (cyclic Jacobi rotations:
/// theta = (a_qq - a_pp) / (2 a_pq), t = sgn(theta) / (|theta| + sqrt(theta^2 + 1)),
/// c = 1 / sqrt(t^2 + 1), s = t c, A <- J' A J, V <- V J; the roots by
/// `math::rsqrt_fast`, orthogonal to a few ulp).
///
/// The rotations start from `basis`, the eigenvectors of the last call
/// with the same blocks (`basis_label`; the same stage one SQP iteration
/// earlier, where W_k moved little): re-orthonormalised (Gram-Schmidt),
/// A <- V0' A V0 is nearly diagonal and one or two sweeps finish it.
/// Both are updated.
#[allow(clippy::needless_range_loop)]
fn psd_part(
    w: &[[f64; NZ]; NZ],
    out: &mut [[f64; NZ]; NZ],
    basis: &mut [[f64; NZ]; NZ],
    basis_label: &mut [usize; NZ],
) {
    *out = [[0.0; NZ]; NZ];
    // Block labels: rows with a nonzero entry, joined when they couple.
    let mut label = [usize::MAX; NZ];
    let mut nblocks = 0;
    for i in 0..NZ {
        if label[i] != usize::MAX || !w[i].iter().any(|&x| x != 0.0) {
            continue;
        }
        // Flood fill from i over the nonzero pattern.
        let mut stack = [0usize; NZ];
        let mut top = 1;
        stack[0] = i;
        label[i] = nblocks;
        while top > 0 {
            top -= 1;
            let r = stack[top];
            for c in 0..NZ {
                if w[r][c] != 0.0 && label[c] == usize::MAX {
                    label[c] = nblocks;
                    stack[top] = c;
                    top += 1;
                }
            }
        }
        nblocks += 1;
    }
    let warm = *basis_label == label;
    *basis_label = label;
    for blk in 0..nblocks {
        let mut idx = [0usize; NZ];
        let mut n = 0;
        for i in 0..NZ {
            if label[i] == blk {
                idx[n] = i;
                n += 1;
            }
        }
        let mut a = [[0.0; NZ]; NZ];
        for p in 0..n {
            for q in 0..n {
                a[p][q] = w[idx[p]][idx[q]];
            }
        }
        // Positive definite (LDL' with positive pivots): block = L D L'.
        let mut f = a;
        let mut pd = true;
        for j in 0..n {
            let d = f[j][j];
            if d.is_nan() || d <= 1e-12 * fabs(a[j][j]) || d <= 0.0 {
                pd = false;
                break;
            }
            for i in (j + 1)..n {
                let l = f[i][j] / d;
                for k in (j + 1)..=i {
                    f[i][k] -= l * f[k][j];
                }
            }
        }
        if pd {
            for p in 0..n {
                for q in 0..n {
                    out[idx[p]][idx[q]] = a[p][q];
                }
            }
            continue;
        }
        let mut v = [[0.0; NZ]; NZ];
        let mut from_basis = warm;
        if warm {
            for p in 0..n {
                for q in 0..n {
                    v[p][q] = basis[idx[p]][idx[q]];
                }
            }
            // Modified Gram-Schmidt on the columns; 1/sqrt(s) near s = 1 by
            // Newton steps from 1 (error e -> 1.5 e^2).
            for e in 0..n {
                for f in 0..e {
                    let mut d = 0.0;
                    for i in 0..n {
                        d += v[i][e] * v[i][f];
                    }
                    for i in 0..n {
                        v[i][e] -= d * v[i][f];
                    }
                }
                let mut s2 = 0.0;
                for i in 0..n {
                    s2 += v[i][e] * v[i][e];
                }
                if !(s2 > 0.5 && s2 < 1.5) {
                    from_basis = false;
                    break;
                }
                let mut y = 1.0;
                for _ in 0..4 {
                    y *= 1.5 - 0.5 * s2 * y * y;
                }
                for i in 0..n {
                    v[i][e] *= y;
                }
            }
        }
        if from_basis {
            // A <- V0' A V0.
            let mut t = [[0.0; NZ]; NZ];
            for p in 0..n {
                for q in 0..n {
                    let mut s = 0.0;
                    for i in 0..n {
                        s += a[p][i] * v[i][q];
                    }
                    t[p][q] = s;
                }
            }
            for p in 0..n {
                for q in 0..n {
                    let mut s = 0.0;
                    for i in 0..n {
                        s += v[i][p] * t[i][q];
                    }
                    a[p][q] = s;
                }
            }
        } else {
            v = [[0.0; NZ]; NZ];
            for i in 0..n {
                v[i][i] = 1.0;
            }
        }
        for _sweep in 0..50 {
            let mut off = 0.0;
            let mut diag = 0.0;
            for p in 0..n {
                diag += a[p][p] * a[p][p];
                for q in (p + 1)..n {
                    off += a[p][q] * a[p][q];
                }
            }
            // Off-diagonal part below 1e-12 of the diagonal (in norm).
            if off <= 1e-24 * diag || off == 0.0 {
                break;
            }
            for p in 0..n {
                for q in (p + 1)..n {
                    let apq = a[p][q];
                    if apq == 0.0 {
                        continue;
                    }
                    let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                    // sqrt(r) = r / sqrt(r) with the fast reciprocal root.
                    let at = fabs(theta);
                    let t = if at > 1e150 {
                        0.5 / theta
                    } else {
                        let r = at * at + 1.0;
                        let tt = 1.0 / (at + r * math::rsqrt_fast(r));
                        if theta >= 0.0 {
                            tt
                        } else {
                            -tt
                        }
                    };
                    let c = math::rsqrt_fast(t * t + 1.0);
                    let sn = t * c;
                    for k in 0..n {
                        let (akp, akq) = (a[k][p], a[k][q]);
                        a[k][p] = c * akp - sn * akq;
                        a[k][q] = sn * akp + c * akq;
                    }
                    for k in 0..n {
                        let (apk, aqk) = (a[p][k], a[q][k]);
                        a[p][k] = c * apk - sn * aqk;
                        a[q][k] = sn * apk + c * aqk;
                    }
                    for k in 0..n {
                        let (vkp, vkq) = (v[k][p], v[k][q]);
                        v[k][p] = c * vkp - sn * vkq;
                        v[k][q] = sn * vkp + c * vkq;
                    }
                }
            }
        }
        for p in 0..n {
            for q in 0..n {
                basis[idx[p]][idx[q]] = v[p][q];
            }
        }
        for e in 0..n {
            let l = a[e][e];
            if l > 0.0 {
                for p in 0..n {
                    let lv = l * v[p][e];
                    for q in 0..n {
                        out[idx[p]][idx[q]] += lv * v[q][e];
                    }
                }
            }
        }
    }
}

/// x_{k+1} = F(x_k, u_k, sp_k) from x0; false if a state is not finite.
#[allow(
    clippy::needless_range_loop,
    clippy::reversed_empty_ranges,
    clippy::absurd_extreme_comparisons,
    clippy::modulo_one,
    clippy::unnecessary_min_or_max,
    clippy::identity_op,
    clippy::erasing_op
)]
fn rollout(
    p: &Params,
    x0: &[f64; NX],
    u: &[[f64; NU]; N],
    stage: &[[f64; NSP]; N],
    xs: &mut [[f64; NX]; N + 1],
) -> bool {
    xs[0] = *x0;
    for k in 0..N {
        xs[k + 1] = discrete(&xs[k], &u[k], &stage[k], p);
    }
    xs.iter().all(|x| x.iter().all(|v| v.is_finite()))
}

/// Violation v+ = max(0, x - ub, lb - x) of a bounded state.
#[inline]
fn violation(x: f64, lb: f64, ub: f64) -> f64 {
    fmax(0.0, fmax(x - ub, lb - x))
}

/// Objective parts along a trajectory: (J, soft penalty sum c1 v+ + c2 v+^2,
/// hard violation sum v+, largest hard violation); `ic`: the input constraints
/// when one is on (their violations count as hard).
#[allow(
    clippy::needless_range_loop,
    clippy::reversed_empty_ranges,
    clippy::absurd_extreme_comparisons,
    clippy::modulo_one,
    clippy::unnecessary_min_or_max,
    clippy::identity_op,
    clippy::erasing_op
)]
fn trajectory_cost(
    d: &OcpData,
    xs: &[[f64; NX]; N + 1],
    us: &[[f64; NU]; N],
    reference: &[[f64; NY]; N + 1],
    ic: Option<&InputConstraints>,
) -> (f64, f64, f64, f64) {
    let mut j = 0.0;
    for k in 0..=N {
        for i in 0..NY {
            let e = xs[k][OUTPUT_INDEX[i]] - reference[k][i];
            let w = if k < N { d.q[i] } else { d.p_term[i] };
            j += w * e * e;
        }
        if k < N {
            for i in 0..NU {
                let e = us[k][i] - d.u_ref[i];
                j += d.r[i] * e * e;
            }
        }
    }
    let mut soft = 0.0;
    let mut hard = 0.0;
    let mut hard_max: f64 = 0.0;
    for k in d.first_bounded_stage..=N {
        for i in 0..NSB {
            let v = violation(xs[k][BOUNDED_STATES[i]], d.x_lb[i], d.x_ub[i]);
            if d.soft[i] {
                soft += d.soft_l1[i] * v + d.soft_l2[i] * v * v;
            } else {
                hard += v;
                hard_max = fmax(hard_max, v);
            }
        }
    }
    if let Some(ic) = ic {
        // v+ of ic_lb <= D u_k + e <= ic_ub (infinite bounds give 0).
        for k in 0..N {
            for jc in 0..NIC {
                let c = dot(&ic.rows[jc], &us[k]) + ic.offset[jc];
                let v = violation(c, d.ic_lb[jc], d.ic_ub[jc]);
                hard += v;
                hard_max = fmax(hard_max, v);
            }
        }
    }
    (j, soft, hard, hard_max)
}

/// The solver: all workspace in fixed-size arrays (see `core::mem::size_of::<Solver>()`;
/// for large models construct it on a thread with a large stack or in a `static`).
/// `Clone` copies the whole state (warm start, working set, factors): a
/// snapshot to solve one problem two ways from the same start.
#[derive(Clone)]
pub struct Solver {
    params: Params,
    data: OcpData,
    opts: Options,
    // --- iterate ---
    u: [[f64; NU]; N],
    x: [[f64; NX]; N + 1],
    slack: [[f64; NSB]; N + 1],
    lam_u: [[f64; NU]; N],
    lam_x: [[f64; NSB]; N + 1],
    ut: [[f64; NU]; N],
    xt: [[f64; NX]; N + 1],
    guess: [[f64; NU]; N],
    has_guess: bool,
    has_solution: bool,
    // --- linearisation and condensing ---
    ja: [[[f64; NX]; NX]; N],
    jb: [[[f64; NU]; NX]; N],
    sx: [[[f64; NV]; NX]; 2],
    cb: [[f64; NV]; NR],
    // --- input constraints: rows D, offsets e (from `params`); whether one is on,
    //     and which rows ---
    ic: InputConstraints,
    ic_on: bool,
    ic_row_on: [bool; NIC],
    lam_ic: [[f64; NIC]; N],
    // --- constant-A fast path (`ACF`): tables M_ab, the A they were built from ---
    amat: [[[f64; NX]; NX]; NAM],
    a_ref: [[f64; NX]; NX],
    acf_ready: bool,
    /// H^{-1} of a linear model (`HINV_N` rows), and whether it is current.
    hinv: [[f64; NV]; HINV_N],
    hinv_ok: bool,
    /// The factor in store is the constant-A path's for `jb_factored`.
    acf_factored: bool,
    jb_factored: [[[f64; NU]; NX]; NAP],
    /// The Gauss-Newton diagonal blocks H_kk of the constant-A path's last
    /// Hessian, which the exact Hessian's W_uu,k are added to.
    acf_gn_diag: [[[f64; NU]; NU]; NAP],
    /// The factor in store carries the exact Hessian's W_uu,k (W_uu,k+), so
    /// a Gauss-Newton QP does not reuse it (`acf_factor_current`).
    acf_w_factored: bool,
    acf_lin: bool,
    /// The sensitivities and Hessian of the current linearisation are formed.
    condensed: bool,
    /// The factored Hessian carries `Options::working_set_augmentation` on
    /// the working-set members `aug_id` with weights `aug_rho`.
    aug_on: bool,
    aug_len: usize,
    aug_id: [usize; NACT],
    aug_rho: [f64; NACT],
    /// The QP's gradient: `grad`, minus the augmentation's linear term.
    qgrad: [f64; NV],
    /// The next `qp_solve` re-solves the last QP with moved bounds only.
    qp_resolve: bool,
    /// The Gram factor in `ldl_l`, `ldl_d` is that of the working set (not
    /// after `qp_face`, which finds the solution without it).
    gram_ok: bool,
    /// `qp_face`'s reduced factor U' D U = H_FF + l I (`face_c`: unit upper
    /// U, 1 / D in `face_dinv`) on the free inputs `face_free` (descending
    /// order) of the box face `face_side` (0 free, +1 upper, -1 lower bound)
    /// and damping `face_l`; valid while `face_valid` (cleared when H is
    /// factored again).
    face_valid: bool,
    face_side: [i8; NV],
    face_l: f64,
    face_nf: usize,
    face_free: [usize; NV],
    face_c: [[f64; NV]; NV],
    face_dinv: [f64; NV],
    /// y_r = U^{-T} c_r,F of state-bound row r (sigma = +1) in the face's
    /// order, zero before `face_y_st[r]`; cached while `face_y_ok[r]`.
    face_y: [[f64; NV]; NRB],
    face_y_st: [usize; NRB],
    face_y_ok: [bool; NRB],
    /// The rows' Schur complement S = Y' D^{-1} Y + Gamma (upper triangle),
    /// then its factor U_S (`udu_factor`).
    face_s: [[f64; NRB]; NRB],
    /// The unprojected exact Hessian was indefinite at an iterate of this solve.
    exact_indefinite: bool,
    /// Levenberg-Marquardt damping (`Options::damping`): relative, and the
    /// absolute value added to the diagonal of the factored Hessian.
    lm: f64,
    lm_now: f64,
    trial_lin: bool,
    hess: [[f64; NV]; NV],
    /// The cost's adjoint dJ/dx_k of the current linearisation
    /// (`gradient_adjoint`, k >= 1).
    adj: [[f64; NX]; N + 1],
    /// Second-order terms W_k of the exact Hessian and their positive parts
    /// W_k+ (if `w_projected`), per stage.
    wsec: [[[f64; NZ]; NZ]; N],
    wpos: [[[f64; NZ]; NZ]; N],
    w_projected: bool,
    /// The last SQP step was small enough to try the unprojected Hessian.
    try_unprojected: bool,
    /// Eigenvectors of the last W_k and its block labels (`psd_part`).
    wbasis: [[[f64; NZ]; NZ]; N],
    wlabel: [[usize; NZ]; N],
    /// Stage blocks of the condensed Hessian (`stage_hessians`): K_k, D_k.
    hk: [[[f64; NU]; NX]; N],
    hd: [[[f64; NU]; NU]; N],
    fac: [[f64; NV]; NV],
    dinv: [f64; NV],
    grad: [f64; NV],
    lin_ready: bool,
    exact_now: bool,
    reuse_factor: bool,
    // --- Anderson acceleration: the last steps' differences ---
    aa_from: [[f64; NU]; N],
    aa_du: [[f64; NV]; AA_MAX],
    aa_df: [[f64; NV]; AA_MAX],
    aa_len: usize,
    aa_last_u: [f64; NV],
    aa_last_f: [f64; NV],
    aa_have_last: bool,
    /// Merit of the step the last line search accepted (NaN if it took the
    /// full step without evaluating it).
    ls_merit: f64,
    factor_stale: bool,
    factor_ok: bool,
    // --- transformed constraint normals y = U^{-T} n (lazily computed) ---
    rinv: [[f64; NV]; NV],
    /// D^{-1} y of the cached `rinv` rows (Gram entries y_a' D^{-1} y_b as plain dots).
    rinvz: [[f64; NV]; NV],
    rinv_ok: [bool; NV],
    mrow: [[f64; NV]; NR],
    /// D^{-1} y of the cached `mrow` rows.
    mrowz: [[f64; NV]; NR],
    mrow_ok: [bool; NR],
    // --- QP data ---
    du_lb: [f64; NV],
    du_ub: [f64; NV],
    row_lb: [f64; NR],
    row_ub: [f64; NR],
    row_on: [bool; NR],
    row_soft: [bool; NR],
    c1r: [f64; NR],
    c2r: [f64; NR],
    zu_unc: [f64; NV],
    dz: [f64; NV],
    ds: [f64; NR],
    lam_con: [f64; NCON],
    lam_slack: [f64; NR],
    qp_obj: f64,
    qp_quad: f64,
    // --- working set and LDL' of its Gram matrix ---
    w_id: [usize; NACT],
    w_soft: [bool; NACT],
    w_d: [f64; NACT],
    w_lam: [f64; NACT],
    w_lst: [f64; NACT],
    w_len: usize,
    in_w: [bool; NCON],
    ldl_l: [f64; NLDL],
    ldl_d: [f64; NACT],
    // --- work vectors ---
    work_v: [f64; NV],
    work_a: [f64; NACT],
    work_p: [f64; NACT],
}

#[allow(
    clippy::needless_range_loop,
    clippy::reversed_empty_ranges,
    clippy::absurd_extreme_comparisons,
    clippy::modulo_one,
    clippy::unnecessary_min_or_max,
    clippy::identity_op,
    clippy::erasing_op
)]
impl Solver {
    /// A solver for the OCP data generated from `params` (`ocp_data(&params)`).
    pub fn new(params: Params, options: Options) -> Self {
        let data = ocp_data(&params);
        Self::with_data(params, data, options)
    }

    /// A solver with user-supplied OCP data (e.g. soft bounds made hard).
    pub fn with_data(params: Params, data: OcpData, options: Options) -> Self {
        let mut s = Solver {
            params,
            data,
            opts: options,
            u: [[0.0; NU]; N],
            x: [[0.0; NX]; N + 1],
            slack: [[0.0; NSB]; N + 1],
            lam_u: [[0.0; NU]; N],
            lam_x: [[0.0; NSB]; N + 1],
            ut: [[0.0; NU]; N],
            xt: [[0.0; NX]; N + 1],
            guess: [[0.0; NU]; N],
            has_guess: false,
            has_solution: false,
            ja: [[[0.0; NX]; NX]; N],
            jb: [[[0.0; NU]; NX]; N],
            sx: [[[0.0; NV]; NX]; 2],
            cb: [[0.0; NV]; NR],
            ic: input_constraints(&params),
            ic_on: false,
            ic_row_on: [false; NIC],
            lam_ic: [[0.0; NIC]; N],
            amat: [[[0.0; NX]; NX]; NAM],
            a_ref: [[0.0; NX]; NX],
            acf_ready: false,
            hinv: [[0.0; NV]; HINV_N],
            hinv_ok: false,
            acf_factored: false,
            jb_factored: [[[0.0; NU]; NX]; NAP],
            acf_gn_diag: [[[0.0; NU]; NU]; NAP],
            acf_w_factored: false,
            acf_lin: false,
            condensed: false,
            aug_on: false,
            aug_len: 0,
            aug_id: [0; NACT],
            aug_rho: [0.0; NACT],
            qgrad: [0.0; NV],
            qp_resolve: false,
            gram_ok: false,
            face_valid: false,
            face_side: [0; NV],
            face_l: 0.0,
            face_nf: 0,
            face_free: [0; NV],
            face_c: [[0.0; NV]; NV],
            face_dinv: [0.0; NV],
            face_y: [[0.0; NV]; NRB],
            face_y_st: [0; NRB],
            face_y_ok: [false; NRB],
            face_s: [[0.0; NRB]; NRB],
            exact_indefinite: false,
            lm: 0.0,
            lm_now: 0.0,
            trial_lin: false,
            hess: [[0.0; NV]; NV],
            adj: [[0.0; NX]; N + 1],
            wsec: [[[0.0; NZ]; NZ]; N],
            wpos: [[[0.0; NZ]; NZ]; N],
            w_projected: false,
            try_unprojected: false,
            wbasis: [[[0.0; NZ]; NZ]; N],
            wlabel: [[usize::MAX - 1; NZ]; N],
            hk: [[[0.0; NU]; NX]; N],
            hd: [[[0.0; NU]; NU]; N],
            fac: [[0.0; NV]; NV],
            dinv: [0.0; NV],
            grad: [0.0; NV],
            lin_ready: false,
            exact_now: false,
            reuse_factor: false,
            aa_from: [[0.0; NU]; N],
            aa_du: [[0.0; NV]; AA_MAX],
            aa_df: [[0.0; NV]; AA_MAX],
            aa_len: 0,
            aa_last_u: [0.0; NV],
            aa_last_f: [0.0; NV],
            aa_have_last: false,
            ls_merit: f64::NAN,
            factor_stale: true,
            factor_ok: false,
            rinv: [[0.0; NV]; NV],
            rinvz: [[0.0; NV]; NV],
            rinv_ok: [false; NV],
            mrow: [[0.0; NV]; NR],
            mrowz: [[0.0; NV]; NR],
            mrow_ok: [false; NR],
            du_lb: [0.0; NV],
            du_ub: [0.0; NV],
            row_lb: [0.0; NR],
            row_ub: [0.0; NR],
            row_on: [false; NR],
            row_soft: [false; NR],
            c1r: [0.0; NR],
            c2r: [0.0; NR],
            zu_unc: [0.0; NV],
            dz: [0.0; NV],
            ds: [0.0; NR],
            lam_con: [0.0; NCON],
            lam_slack: [0.0; NR],
            qp_obj: 0.0,
            qp_quad: 0.0,
            w_id: [0; NACT],
            w_soft: [false; NACT],
            w_d: [0.0; NACT],
            w_lam: [0.0; NACT],
            w_lst: [0.0; NACT],
            w_len: 0,
            in_w: [false; NCON],
            ldl_l: [0.0; NLDL],
            ldl_d: [0.0; NACT],
            work_v: [0.0; NV],
            work_a: [0.0; NACT],
            work_p: [0.0; NACT],
        };
        s.write_input_rows();
        s.prepare_constant();
        s
    }

    /// The input-constraint rows of the condensed QP are constant: row
    /// `NRB + k * NIC + j` is D_j in the columns of u_k (zero elsewhere).
    fn write_input_rows(&mut self) {
        for k in 0..N {
            for j in 0..NIC {
                let row = &mut self.cb[NRB + k * NIC + j];
                row[k * NU..(k + 1) * NU].copy_from_slice(&self.ic.rows[j]);
            }
        }
    }

    /// Which input-constraint rows are on (a finite bound) from the data; the
    /// rows of stages that are off leave the QP.
    fn refresh_input_rows(&mut self) {
        let was_on = self.ic_on;
        self.ic_on = false;
        for j in 0..NIC {
            let on = self.data.ic_lb[j] > f64::NEG_INFINITY || self.data.ic_ub[j] < f64::INFINITY;
            self.ic_row_on[j] = on;
            self.ic_on |= on;
        }
        if was_on && !self.ic_on {
            for r in NRB..NR {
                self.row_on[r] = false;
            }
            for l in self.lam_con[NCON_SB..].iter_mut() {
                *l = 0.0;
            }
            self.lam_ic = [[0.0; NIC]; N];
        }
    }

    /// For a linear model (A_CONSTANT && B_CONSTANT) the sensitivities, the
    /// condensed Hessian and its Cholesky factor do not depend on the iterate:
    /// compute them once here (Jacobians at x = 0, u = 0, sp = 0).
    fn prepare_constant(&mut self) {
        self.lin_ready = false;
        self.factor_ok = false;
        self.acf_ready = false;
        self.acf_factored = false;
        self.acf_lin = false;
        if A_CONSTANT && B_CONSTANT {
            let x0 = [0.0; NX];
            let u0 = [0.0; NU];
            let sp0 = [0.0; NSP];
            for k in 0..N {
                let _ = discrete_jacobians(
                    &x0,
                    &u0,
                    &sp0,
                    &self.params,
                    &mut self.ja[k],
                    &mut self.jb[k],
                );
            }
            self.condense(false);
            self.factor();
            self.lin_ready = self.factor_ok;
            // The box-box Gram entries e_a' H^{-1} e_b, once: a hot start
            // with most inputs at their bounds (the Z agent's climb) builds
            // the working set's Gram matrix from lookups.
            self.hinv_ok = false;
            if self.factor_ok {
                for v in 0..NV {
                    self.ensure_m(v);
                }
                for a in 0..HINV_N {
                    for b in 0..=a {
                        let g = dotw(&self.rinv[a][a..], &self.rinv[b][a..], &self.dinv[a..]);
                        self.hinv[a][b] = g;
                        self.hinv[b][a] = g;
                    }
                }
                self.hinv_ok = HINV_N == NV;
            }
        }
    }

    /// Replace the OCP data (weights, bounds); recomputes what depends on them.
    pub fn set_data(&mut self, data: OcpData) {
        self.data = data;
        self.prepare_constant();
    }

    /// Replace the options.
    pub fn set_options(&mut self, options: Options) {
        self.opts = options;
    }

    /// The OCP data in use.
    pub fn data(&self) -> &OcpData {
        &self.data
    }

    /// The options in use.
    pub fn options(&self) -> &Options {
        &self.opts
    }

    /// Optimal inputs u_0 .. u_{N-1} of the last solve.
    pub fn inputs(&self) -> &[[f64; NU]; N] {
        &self.u
    }

    /// Predicted states x_0 .. x_N of the last solve.
    pub fn states(&self) -> &[[f64; NX]; N + 1] {
        &self.x
    }

    /// Slacks s_k of the bounded states (0 for hard bounds and unbounded stages).
    pub fn slacks(&self) -> &[[f64; NSB]; N + 1] {
        &self.slack
    }

    /// Signed multipliers of the input bounds (positive: upper bound active,
    /// negative: lower bound active; CasADi's convention).
    pub fn input_multipliers(&self) -> &[[f64; NU]; N] {
        &self.lam_u
    }

    /// Signed multipliers of the state bounds (positive: upper, negative: lower).
    pub fn state_bound_multipliers(&self) -> &[[f64; NSB]; N + 1] {
        &self.lam_x
    }

    /// Signed multipliers of the input constraints per stage (positive: upper
    /// bound active, negative: lower).
    pub fn input_constraint_multipliers(&self) -> &[[f64; NIC]; N] {
        &self.lam_ic
    }

    /// The input constraints' rows, offsets and declared bounds (from `params`).
    pub fn input_constraints(&self) -> &InputConstraints {
        &self.ic
    }

    /// Initial guess of the inputs for the next solve (replaces the warm start once).
    pub fn set_initial_guess(&mut self, u: &[[f64; NU]; N]) {
        self.guess = *u;
        self.has_guess = true;
        self.has_solution = false;
    }

    /// Forget the previous solution, the working set and any initial guess.
    pub fn reset(&mut self) {
        self.has_guess = false;
        self.has_solution = false;
        self.clear_working_set();
    }

    /// Number of constraints in the QP working set (for tests and diagnostics).
    pub fn working_set_size(&self) -> usize {
        self.w_len
    }

    /// The condensed QP (see `CondensedQp`).
    pub fn condensed_qp(&self) -> CondensedQp<'_> {
        CondensedQp {
            h: &self.hess,
            g: &self.qgrad,
            du_lb: &self.du_lb,
            du_ub: &self.du_ub,
            rows: &self.cb,
            row_lb: &self.row_lb,
            row_ub: &self.row_ub,
            row_enabled: &self.row_on,
            row_soft: &self.row_soft,
            slack_l1: &self.c1r,
            slack_l2: &self.c2r,
            du: &self.dz,
            slack: &self.ds,
            objective: self.qp_obj,
        }
    }

    fn clear_working_set(&mut self) {
        for p in 0..self.w_len {
            let id = self.w_id[p];
            if id < NCON {
                self.in_w[id] = false;
            }
        }
        self.w_len = 0;
    }

    fn data_is_valid(&self) -> bool {
        let d = &self.data;
        let fin = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let not_nan = |v: &[f64]| v.iter().all(|x| !x.is_nan());
        fin(&d.q)
            && fin(&d.p_term)
            && fin(&d.r)
            && fin(&d.u_ref)
            && not_nan(&d.u_lb)
            && not_nan(&d.u_ub)
            && not_nan(&d.x_lb)
            && not_nan(&d.x_ub)
            && fin(&d.soft_l1)
            && fin(&d.soft_l2)
            && not_nan(&d.ic_lb)
            && not_nan(&d.ic_ub)
    }

    /// Shift the previous solution by one stage (last input repeated) and the
    /// working set with it: constraint (stage k) -> (stage k - 1), stage-0
    /// constraints and rows that fall before `first_bounded_stage` dropped.
    fn shift(&mut self) {
        for k in 0..N - 1 {
            self.u[k] = self.u[k + 1];
        }
        let first = self.data.first_bounded_stage;
        // Clear all flags first: a shifted id may equal an old one not yet visited.
        for p in 0..self.w_len {
            let id = self.w_id[p];
            if id < NCON {
                self.in_w[id] = false;
            }
        }
        let mut n = 0;
        for p in 0..self.w_len {
            let id = self.w_id[p];
            let (kind, idx, _) = con_info(id);
            let new_id = match kind {
                Kind::Box => {
                    if idx >= NU {
                        Some(id - NU)
                    } else {
                        None
                    }
                }
                Kind::Row if idx < NRB => {
                    if NSB > 0 && idx >= NSB && idx / NSB > first {
                        Some(id - NSB)
                    } else {
                        None
                    }
                }
                // Input-constraint row of stage k >= 1: the same row of stage k - 1.
                Kind::Row => {
                    if idx >= NRB + NIC {
                        Some(id - NIC)
                    } else {
                        None
                    }
                }
            };
            if let Some(nid) = new_id {
                if nid < NCON && !self.in_w[nid] {
                    self.w_id[n] = nid;
                    self.w_soft[n] = self.w_soft[p];
                    self.in_w[nid] = true;
                    n += 1;
                }
            }
        }
        self.w_len = n;
    }

    /// Solve the OCP from `x0` with the output reference `r_0 .. r_N` and the
    /// stage parameters `sp_0 .. sp_{N-1}`.
    pub fn solve(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N + 1],
        stage: &[[f64; NSP]; N],
    ) -> SolveReport {
        // --- 0. validate the inputs and data: any NaN is a numerical failure ---
        let finite_in = x0.iter().all(|v| v.is_finite())
            && reference.iter().all(|r| r.iter().all(|v| v.is_finite()))
            && stage.iter().all(|r| r.iter().all(|v| v.is_finite()));
        if !finite_in || !self.data_is_valid() {
            self.has_solution = false;
            self.clear_working_set();
            return SolveReport::failed(Status::NumericalFailure);
        }
        for i in 0..NU {
            if self.data.u_lb[i] > self.data.u_ub[i] {
                return SolveReport::failed(Status::Infeasible);
            }
        }
        for i in 0..NSB {
            if self.data.x_lb[i] > self.data.x_ub[i] {
                return SolveReport::failed(Status::Infeasible);
            }
        }
        self.refresh_input_rows();
        for j in 0..NIC {
            if self.data.ic_lb[j] > self.data.ic_ub[j] {
                return SolveReport::failed(Status::Infeasible);
            }
            let fin = self.ic.rows[j].iter().all(|v| v.is_finite()) && self.ic.offset[j].is_finite();
            if self.ic_row_on[j] && !fin {
                self.has_solution = false;
                self.clear_working_set();
                return SolveReport::failed(Status::NumericalFailure);
            }
        }
        if A_CONSTANT && B_CONSTANT && !self.lin_ready {
            return SolveReport::failed(Status::NumericalFailure);
        }

        // --- 1. initial guess: shifted solution, user guess, or u_ref ---
        let shifted = !self.has_guess && self.has_solution && self.opts.warm_start;
        if self.has_guess {
            self.u = self.guess;
            self.has_guess = false;
            if !self.opts.warm_start {
                self.clear_working_set();
            }
        } else if self.has_solution && self.opts.warm_start {
            self.shift();
        } else {
            self.clear_working_set();
            for k in 0..N {
                self.u[k] = self.data.u_ref;
            }
        }
        // Project into the input box (the SQP keeps every iterate inside it).
        for k in 0..N {
            for i in 0..NU {
                let v = self.u[k][i];
                let v = if v.is_finite() { v } else { self.data.u_ref[i] };
                self.u[k][i] = fmin(fmax(v, self.data.u_lb[i]), self.data.u_ub[i]);
            }
        }
        self.has_solution = false;

        // --- 2. linearise at the initial iterate ---
        // The exact Hessian from the first QP on a warm start (shifted
        // solution and multipliers); a cold start takes one Gauss-Newton QP
        // first (far from a solution, with no multipliers, the convexified
        // exact Hessian misled CNMPC-F's first solves of a 5 m step).
        self.exact_now = (self.opts.exact_hessian && shifted) || self.opts.exact_hessian_after == 0;
        self.reuse_factor = false;
        self.aug_on = false;
        self.exact_indefinite = false;
        self.lm = 0.0;
        self.try_unprojected = false;
        self.aa_len = 0;
        self.aa_have_last = false;
        self.trial_lin = false;
        if !self.linearize(x0, reference, stage) {
            self.clear_working_set();
            return SolveReport::failed(Status::NumericalFailure);
        }

        let realtime = self.opts.mode == Mode::RealTime;
        let max_it = if realtime {
            1
        } else {
            self.opts.max_sqp_iterations.max(1)
        };
        let mut mu: f64 = 0.0;
        let mut small_step;
        let mut qp_total = 0;
        let mut report = SolveReport::failed(Status::MaxIterations);
        for it in 0..max_it {
            // --- 3. condensed QP at the current iterate and its solution ---
            self.prepare_qp(stage);
            if self.factor_stale && !(it > 0 && self.reuse_factor) {
                if it == 0 && self.acf_factor_current() {
                    self.factor_stale = false;
                } else {
                    // The constant-A path forms the exact Hessian's W_k only
                    // for a factorisation (see `Options::exact_hessian`).
                    if ACF && self.acf_lin && self.exact_now {
                        self.second_order_terms(stage);
                    }
                    self.factor();
                }
            }
            if !self.factor_ok {
                self.clear_working_set();
                let mut r = self.finish_report(Status::NumericalFailure, reference);
                r.sqp_iterations = it;
                r.qp_iterations = qp_total;
                return r;
            }
            self.build_qp_bounds();
            let (qs, qit) = self.qp_solve();
            qp_total += qit;
            match qs {
                QpStatus::Optimal => {}
                QpStatus::Infeasible | QpStatus::MaxIterations | QpStatus::Numerical => {
                    let st = match qs {
                        QpStatus::Infeasible => Status::Infeasible,
                        QpStatus::MaxIterations => Status::MaxIterations,
                        _ => Status::NumericalFailure,
                    };
                    self.clear_working_set();
                    let mut r = self.finish_report(st, reference);
                    r.sqp_iterations = it + 1;
                    r.qp_iterations = qp_total;
                    return r;
                }
            }

            // --- 4. step length ---
            let alpha = if realtime {
                1.0
            } else {
                self.line_search(x0, reference, stage, &mut mu)
            };
            if !realtime && self.opts.damping > 0.0 && !(A_CONSTANT && B_CONSTANT) {
                if alpha < 1.0 {
                    self.lm = fmax(4.0 * self.lm, self.opts.damping);
                } else {
                    self.lm *= 0.125;
                    if self.lm < self.opts.damping / 64.0 {
                        self.lm = 0.0;
                    }
                }
            }
            let mut step: f64 = 0.0;
            let mut umax: f64 = 1.0;
            self.aa_from = self.u;
            for k in 0..N {
                for i in 0..NU {
                    let v = self.u[k][i] + alpha * self.dz[k * NU + i];
                    let v = fmin(fmax(v, self.data.u_lb[i]), self.data.u_ub[i]);
                    step = fmax(step, fabs(v - self.u[k][i]));
                    umax = fmax(umax, fabs(v));
                    self.u[k][i] = v;
                }
            }
            small_step = step <= self.opts.hessian_reuse_step * umax;
            self.try_unprojected = step <= self.opts.unprojected_step * umax;
            if !realtime && self.exact_now && self.opts.anderson_depth > 0 {
                self.anderson(x0, reference, stage, mu);
            }

            // --- 5. new iterate: relinearise (Converged) or just simulate (RealTime) ---
            if realtime {
                if !rollout(&self.params, x0, &self.u, stage, &mut self.x) {
                    self.clear_working_set();
                    return SolveReport::failed(Status::NumericalFailure);
                }
            } else {
                // The linearisation prepares QP it + 1; in Gauss-Newton mode,
                // after a small step, with this QP's Hessian and factor (a
                // frozen exact Hessian stalls CNMPC-F: it moves with the
                // multipliers; the constant-A path's lags by design, see
                // `Options::exact_hessian`).
                self.exact_now = self.opts.exact_hessian || it + 1 >= self.opts.exact_hessian_after;
                self.reuse_factor = small_step && (!self.exact_now || ACF);
                if !self.linearize(x0, reference, stage) {
                    self.clear_working_set();
                    return SolveReport::failed(Status::NumericalFailure);
                }
            }
            let (stat, prim, comp) = self.kkt_residuals(realtime);
            report = self.finish_report(Status::MaxIterations, reference);
            report.sqp_iterations = it + 1;
            report.qp_iterations = qp_total;
            report.stationarity = stat;
            report.primal_feasibility = prim;
            report.dual_feasibility = 0.0;
            report.complementarity = comp;
            if !(stat.is_finite() && report.cost.is_finite()) {
                self.clear_working_set();
                report.status = Status::NumericalFailure;
                return report;
            }
            if stat <= self.opts.tol_stationarity
                && prim <= self.opts.tol_feasibility
                && comp <= self.opts.tol_complementarity
            {
                report.status = Status::Converged;
                break;
            }
        }
        self.has_solution = true;
        report
    }

    /// Cost, slacks and signed multipliers of the current iterate.
    fn finish_report(&mut self, status: Status, reference: &[[f64; NY]; N + 1]) -> SolveReport {
        let ic = self.ic_on.then_some(&self.ic);
        let (j, soft, _, hard_max) = trajectory_cost(&self.data, &self.x, &self.u, reference, ic);
        let first = self.data.first_bounded_stage;
        for k in 0..=N {
            for i in 0..NSB {
                let r = k * NSB + i;
                self.slack[k][i] = if k >= first && self.data.soft[i] {
                    violation(
                        self.x[k][BOUNDED_STATES[i]],
                        self.data.x_lb[i],
                        self.data.x_ub[i],
                    )
                } else {
                    0.0
                };
                self.lam_x[k][i] = self.lam_con[2 * NV + r] - self.lam_con[2 * NV + NRB + r];
            }
        }
        for k in 0..N {
            for i in 0..NU {
                let v = k * NU + i;
                self.lam_u[k][i] = self.lam_con[v] - self.lam_con[NV + v];
            }
        }
        if self.ic_on {
            for k in 0..N {
                for j in 0..NIC {
                    let q = k * NIC + j;
                    self.lam_ic[k][j] = self.lam_con[NCON_SB + q] - self.lam_con[NCON_SB + NRI + q];
                }
            }
        }
        SolveReport {
            status,
            sqp_iterations: 0,
            qp_iterations: 0,
            cost: j + soft,
            slack_penalty: soft,
            stationarity: f64::NAN,
            primal_feasibility: hard_max,
            dual_feasibility: 0.0,
            complementarity: f64::NAN,
        }
    }

    /// KKT residuals of the NLP at the current iterate with the QP multipliers:
    ///   stationarity  || grad J(u) + sum_v (lbu_v - lbl_v) e_v + sum_r (lru_r - lrl_r) c_r ||_inf
    ///                 (r over the state-bound and the input-constraint rows)
    ///                 and, per soft row, | c1 + 2 c2 s_r - lru_r - lrl_r - ls_r |,
    ///   feasibility   input box, hard state-bound and input-constraint violations,
    ///   complementarity  max lambda_i * slack_i(u)  (slack of each one-sided constraint).
    /// In RealTime mode the gradient and rows are those of the linearisation point.
    fn kkt_residuals(&self, _realtime: bool) -> (f64, f64, f64) {
        let d = &self.data;
        let first = d.first_bounded_stage;
        let mut st = [0.0; NV];
        for v in 0..NV {
            st[v] = self.grad[v] + self.lam_con[v] - self.lam_con[NV + v];
        }
        // + sum_r l_r dx_r/du (l the signed state-bound multipliers): the
        // u_j columns get B_j' nu_{j+1} (`bound_adjoint`).
        if NSB > 0 {
            let nu = self.bound_adjoint();
            for j in 0..N {
                let b = &self.jb[j];
                for c in 0..NU {
                    let mut t = 0.0;
                    for r in 0..NX {
                        t += b[r][c] * nu[j + 1][r];
                    }
                    st[j * NU + c] += t;
                }
            }
        }
        if self.ic_on {
            // + sum_{k, j} lambda_kj D_j in the columns of u_k.
            for q in 0..NRI {
                let l = self.lam_con[NCON_SB + q] - self.lam_con[NCON_SB + NRI + q];
                if l != 0.0 {
                    let (a, b) = row_cols(NRB + q);
                    axpy(l, &self.cb[NRB + q][a..b], &mut st[a..b]);
                }
            }
        }
        let mut stat: f64 = 0.0;
        for v in 0..NV {
            stat = fmax(stat, fabs(st[v]));
        }
        let mut prim: f64 = 0.0;
        let mut comp: f64 = 0.0;
        for k in 0..N {
            for i in 0..NU {
                let v = k * NU + i;
                let uu = self.u[k][i];
                prim = fmax(prim, fmax(uu - d.u_ub[i], d.u_lb[i] - uu));
                let lu = self.lam_con[v];
                if lu != 0.0 {
                    comp = fmax(comp, fabs(lu * (d.u_ub[i] - uu)));
                }
                let ll = self.lam_con[NV + v];
                if ll != 0.0 {
                    comp = fmax(comp, fabs(ll * (uu - d.u_lb[i])));
                }
            }
        }
        for k in first..=N {
            for i in 0..NSB {
                let r = k * NSB + i;
                let xv = self.x[k][BOUNDED_STATES[i]];
                let lru = self.lam_con[2 * NV + r];
                let lrl = self.lam_con[2 * NV + NRB + r];
                let s = if d.soft[i] {
                    let s = violation(xv, d.x_lb[i], d.x_ub[i]);
                    let ls = self.lam_slack[r];
                    let c2 = fmax(d.soft_l2[i], SLACK_C2_MIN);
                    stat = fmax(stat, fabs(d.soft_l1[i] + 2.0 * c2 * s - lru - lrl - ls));
                    if ls != 0.0 {
                        comp = fmax(comp, fabs(ls * s));
                    }
                    s
                } else {
                    prim = fmax(prim, violation(xv, d.x_lb[i], d.x_ub[i]));
                    0.0
                };
                if lru != 0.0 {
                    comp = fmax(comp, fabs(lru * (d.x_ub[i] + s - xv)));
                }
                if lrl != 0.0 {
                    comp = fmax(comp, fabs(lrl * (xv - d.x_lb[i] + s)));
                }
            }
        }
        if self.ic_on {
            // ic_lb <= c = D u_k + e <= ic_ub, hard.
            for k in 0..N {
                for j in 0..NIC {
                    if !self.ic_row_on[j] {
                        continue;
                    }
                    let q = k * NIC + j;
                    let c = dot(&self.ic.rows[j], &self.u[k]) + self.ic.offset[j];
                    prim = fmax(prim, violation(c, d.ic_lb[j], d.ic_ub[j]));
                    let lru = self.lam_con[NCON_SB + q];
                    if lru != 0.0 {
                        comp = fmax(comp, fabs(lru * (d.ic_ub[j] - c)));
                    }
                    let lrl = self.lam_con[NCON_SB + NRI + q];
                    if lrl != 0.0 {
                        comp = fmax(comp, fabs(lrl * (c - d.ic_lb[j])));
                    }
                }
            }
        }
        (stat, prim, comp)
    }

    /// Anderson acceleration (see `Options::anderson_depth`) of the step just
    /// taken from `aa_from` to `u`; replaces `u` when the extrapolation's merit
    /// is lower.
    fn anderson(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N + 1],
        stage: &[[f64; NSP]; N],
        mu: f64,
    ) {
        let depth = if self.opts.anderson_depth < AA_MAX {
            self.opts.anderson_depth
        } else {
            AA_MAX
        };
        let mut uf = [0.0; NV];
        let mut f = [0.0; NV];
        uf.copy_from_slice(self.aa_from.as_flattened());
        for v in 0..NV {
            f[v] = self.u[v / NU][v % NU] - uf[v];
        }
        if self.aa_have_last {
            // Newest differences first: shift the history by one.
            let keep = if self.aa_len < depth { self.aa_len } else { depth - 1 };
            for j in (0..keep).rev() {
                self.aa_du[j + 1] = self.aa_du[j];
                self.aa_df[j + 1] = self.aa_df[j];
            }
            for v in 0..NV {
                self.aa_du[0][v] = uf[v] - self.aa_last_u[v];
                self.aa_df[0][v] = f[v] - self.aa_last_f[v];
            }
            self.aa_len = keep + 1;
        }
        self.aa_last_u = uf;
        self.aa_last_f = f;
        self.aa_have_last = true;
        let m = self.aa_len;
        if m == 0 {
            return;
        }
        // Normal equations (dF' dF + eps I) gamma = dF' f, Cholesky.
        let mut a = [[0.0; AA_MAX]; AA_MAX];
        let mut b = [0.0; AA_MAX];
        let mut tr = 0.0;
        for i in 0..m {
            for j in 0..=i {
                a[i][j] = dot(&self.aa_df[i], &self.aa_df[j]);
            }
            b[i] = dot(&self.aa_df[i], &f);
            tr += a[i][i];
        }
        if tr.is_nan() || tr <= 0.0 || !tr.is_finite() {
            self.aa_len = 0;
            return;
        }
        for i in 0..m {
            a[i][i] += 1e-12 * tr;
        }
        for j in 0..m {
            let mut d = a[j][j];
            for k in 0..j {
                d -= a[j][k] * a[j][k];
            }
            if d.is_nan() || d <= 0.0 {
                self.aa_len = 0;
                return;
            }
            let d = math::sqrt(d);
            a[j][j] = d;
            for i in (j + 1)..m {
                let mut s = a[i][j];
                for k in 0..j {
                    s -= a[i][k] * a[j][k];
                }
                a[i][j] = s / d;
            }
        }
        let mut gam = b;
        for i in 0..m {
            let mut s = gam[i];
            for k in 0..i {
                s -= a[i][k] * gam[k];
            }
            gam[i] = s / a[i][i];
        }
        for i in (0..m).rev() {
            let mut s = gam[i];
            for k in (i + 1)..m {
                s -= a[k][i] * gam[k];
            }
            gam[i] = s / a[i][i];
        }
        // Candidate u+ = G(u) - (dU + dF) gamma, clipped to the box, in `ut`.
        let d = self.data;
        for v in 0..NV {
            let mut c = self.u[v / NU][v % NU];
            for j in 0..m {
                c -= gam[j] * (self.aa_du[j][v] + self.aa_df[j][v]);
            }
            let i = v % NU;
            self.ut[v / NU][i] = fmin(fmax(c, d.u_lb[i]), d.u_ub[i]);
        }
        self.trial_lin = false;
        if !rollout(&self.params, x0, &self.ut, stage, &mut self.xt) {
            self.aa_len = 0;
            return;
        }
        let ic_rows = self.ic;
        let ic = self.ic_on.then_some(&ic_rows);
        let (j1, s1, h1, _) = trajectory_cost(&d, &self.xt, &self.ut, reference, ic);
        let phi_aa = j1 + s1 + mu * h1;
        // The merit of G(u): the line search's, when it evaluated the step it took.
        let phi_g = if self.ls_merit.is_finite() {
            self.ls_merit
        } else {
            if !rollout(&self.params, x0, &self.u, stage, &mut self.xt) {
                self.aa_len = 0;
                return;
            }
            let (j0, s0, h0, _) = trajectory_cost(&d, &self.xt, &self.u, reference, ic);
            j0 + s0 + mu * h0
        };
        // The history stays either way (restarting it on a rejection costs
        // iterations: measured on CNMPC-F's closed loop).
        if phi_aa.is_finite() && phi_aa <= phi_g {
            self.u = self.ut;
        }
    }

    /// Backtracking line search on the merit function
    ///   phi(u) = J(u) + sum_soft (c1 v+ + c2 v+^2) + mu sum_hard v+,
    /// Armijo condition phi(u + a du) <= phi(u) - 1e-4 a pred with the model decrease
    ///   pred = -(g' du + 1/2 du' H du) + [soft/hard penalty of the linearised
    ///          violations at du=0] - [the same at du],
    /// which is >= 0 for the QP step once mu >= max lambda_hard.
    fn line_search(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N + 1],
        stage: &[[f64; NSP]; N],
        mu: &mut f64,
    ) -> f64 {
        self.ls_merit = f64::NAN;
        let d = self.data;
        let first = d.first_bounded_stage;
        // Penalty parameter of the hard bounds.
        let mut lmax: f64 = 0.0;
        for k in first..=N {
            for i in 0..NSB {
                if !d.soft[i] {
                    let r = k * NSB + i;
                    lmax = fmax(lmax, self.lam_con[2 * NV + r]);
                    lmax = fmax(lmax, self.lam_con[2 * NV + NRB + r]);
                }
            }
        }
        if self.ic_on {
            for l in &self.lam_con[NCON_SB..] {
                lmax = fmax(lmax, *l);
            }
        }
        *mu = fmax(*mu, 2.0 * lmax);
        // Model decrease: g' du + 1/2 du' H du of the QP just solved.
        let lin = self.qp_quad;
        let mut pen0 = 0.0;
        let mut pen1 = 0.0;
        for k in first..=N {
            for i in 0..NSB {
                let r = k * NSB + i;
                let xv = self.x[k][BOUNDED_STATES[i]];
                let xl = xv + dot(&self.cb[r][..k * NU], &self.dz[..k * NU]);
                let v0 = violation(xv, d.x_lb[i], d.x_ub[i]);
                let v1 = violation(xl, d.x_lb[i], d.x_ub[i]);
                if d.soft[i] {
                    pen0 += d.soft_l1[i] * v0 + d.soft_l2[i] * v0 * v0;
                    pen1 += d.soft_l1[i] * v1 + d.soft_l2[i] * v1 * v1;
                } else {
                    pen0 += *mu * v0;
                    pen1 += *mu * v1;
                }
            }
        }
        if self.ic_on {
            // Hard input-constraint rows: linear, so the linearised violation
            // at du is the exact one, c(u_k + du_k) = D (u_k + du_k) + e.
            for k in 0..N {
                for j in 0..NIC {
                    if !self.ic_row_on[j] {
                        continue;
                    }
                    let c0 = dot(&self.ic.rows[j], &self.u[k]) + self.ic.offset[j];
                    let c1 = c0 + dot(&self.ic.rows[j], &self.dz[k * NU..(k + 1) * NU]);
                    pen0 += *mu * violation(c0, d.ic_lb[j], d.ic_ub[j]);
                    pen1 += *mu * violation(c1, d.ic_lb[j], d.ic_ub[j]);
                }
            }
        }
        let pred = -lin + pen0 - pen1;
        let ic_rows = self.ic;
        let ic = self.ic_on.then_some(&ic_rows);
        let (j0, s0, h0, _) = trajectory_cost(&d, &self.x, &self.u, reference, ic);
        let phi0 = j0 + s0 + *mu * h0;
        // Near a solution the decrease is at round-off level: take the full step.
        if pred.is_nan() || pred <= 1e-12 * (1.0 + fabs(phi0)) {
            return 1.0;
        }
        let mut alpha = 1.0;
        for it in 0..self.opts.max_line_search.max(1) {
            if let Some(phi1) = self.trial_merit(alpha, x0, reference, stage, *mu) {
                if phi1 <= phi0 - 1e-4 * alpha * pred {
                    self.ls_merit = phi1;
                    return alpha;
                }
                if it == 0 && self.second_order_correction(x0, reference, stage, *mu, phi0, pred) {
                    return 1.0;
                }
            }
            alpha *= 0.5;
        }
        alpha
    }

    /// Merit of the trial u + alpha du (clipped to the input box) in `ut`,
    /// `xt`; None if its rollout is not finite.
    fn trial_merit(
        &mut self,
        alpha: f64,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N + 1],
        stage: &[[f64; NSP]; N],
        mu: f64,
    ) -> Option<f64> {
        let d = self.data;
        for k in 0..N {
            for i in 0..NU {
                let v = self.u[k][i] + alpha * self.dz[k * NU + i];
                self.ut[k][i] = fmin(fmax(v, d.u_lb[i]), d.u_ub[i]);
            }
        }
        // Constant-A fast path: the trial's Jacobians too (the next
        // linearisation, at the accepted trial, reuses them).
        let ok = if ACF {
            self.trial_lin = false;
            self.xt[0] = *x0;
            for k in 0..N {
                self.xt[k + 1] = discrete_jacobians(
                    &self.xt[k],
                    &self.ut[k],
                    &stage[k],
                    &self.params,
                    &mut self.ja[k],
                    &mut self.jb[k],
                );
            }
            let f = self.xt.iter().all(|x| x.iter().all(|v| v.is_finite()));
            self.trial_lin = f;
            f
        } else {
            rollout(&self.params, x0, &self.ut, stage, &mut self.xt)
        };
        if !ok {
            return None;
        }
        let ic_rows = self.ic;
        let ic = self.ic_on.then_some(&ic_rows);
        let (j1, s1, h1, _) = trajectory_cost(&d, &self.xt, &self.ut, reference, ic);
        Some(j1 + s1 + mu * h1)
    }

    /// Second-order correction of the rejected full step in `xt` (see
    /// `Options::second_order_correction`): true if the corrected step, left
    /// in `dz` with its QP's multipliers, passes the Armijo test of the
    /// original step's predicted decrease `pred`; otherwise the QP solution is
    /// restored.
    fn second_order_correction(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N + 1],
        stage: &[[f64; NSP]; N],
        mu: f64,
        phi0: f64,
        pred: f64,
    ) -> bool {
        if !self.opts.second_order_correction || NSB == 0 || (A_CONSTANT && B_CONSTANT) {
            return false;
        }
        let first = self.data.first_bounded_stage;
        let mut shift = [0.0; NRB];
        let mut any = false;
        for k in first..=N {
            for i in 0..NSB {
                let r = k * NSB + i;
                let b = BOUNDED_STATES[i];
                let lin = self.x[k][b] + dot(&self.cb[r][..k * NU], &self.dz[..k * NU]);
                let e = self.xt[k][b] - lin;
                shift[r] = e;
                any |= e != 0.0;
            }
        }
        if !any || !shift.iter().all(|v| v.is_finite()) {
            return false;
        }
        // The QP solution and working set, to restore on rejection.
        let (dz, ds, lam_con, lam_slack) = (self.dz, self.ds, self.lam_con, self.lam_slack);
        let (qp_obj, qp_quad) = (self.qp_obj, self.qp_quad);
        let (w_id, w_soft, w_len, in_w) = (self.w_id, self.w_soft, self.w_len, self.in_w);
        for r in 0..NRB {
            self.row_lb[r] -= shift[r];
            self.row_ub[r] -= shift[r];
        }
        // Same Hessian and working set as the QP just solved: its Gram factor holds.
        self.qp_resolve = true;
        let (qs, _) = self.qp_solve();
        for r in 0..NRB {
            self.row_lb[r] += shift[r];
            self.row_ub[r] += shift[r];
        }
        if qs == QpStatus::Optimal {
            if let Some(phi1) = self.trial_merit(1.0, x0, reference, stage, mu) {
                if phi1 <= phi0 - 1e-4 * pred {
                    self.ls_merit = phi1;
                    return true;
                }
            }
        }
        self.dz = dz;
        self.ds = ds;
        self.lam_con = lam_con;
        self.lam_slack = lam_slack;
        self.qp_obj = qp_obj;
        self.qp_quad = qp_quad;
        self.w_id = w_id;
        self.w_soft = w_soft;
        self.w_len = w_len;
        self.in_w = in_w;
        false
    }

    /// Second-order terms of the Lagrangian (see `Options::exact_hessian`):
    /// adjoint mu_N = 2 C' P (y_N - r_N) + nu_N,
    ///         mu_k = 2 C' Q (y_k - r_k) + nu_k + A_k' mu_{k+1},
    /// (nu the signed state-bound multipliers of the last QP; by linearity
    /// the cost's adjoint of `gradient_adjoint` plus `bound_adjoint`), and
    ///   W_k = sum_i mu_{k+1,i} d2F_{k,i}/dz2 (generated `discrete_hessian`),
    /// and (`Projection::Always`) its positive part W_k+ (see `project_stages`).
    fn second_order_terms(&mut self, stage: &[[f64; NSP]; N]) {
        // mu_{k+1} = the cost adjoint (`gradient_adjoint`) + the multipliers'.
        let nu = self.bound_adjoint();
        for k in (0..N).rev() {
            let mut mu = self.adj[k + 1];
            for (m, n) in mu.iter_mut().zip(&nu[k + 1]) {
                *m += n;
            }
            // W_k = sum_i mu_{k+1,i} d2F_{k,i}/dz2, exact, from the generated
            // `discrete_hessian` (symmetric).
            let mut w = [[0.0; NX + NU]; NX + NU];
            discrete_hessian(&self.x[k], &self.u[k], &stage[k], &self.params, &mu, &mut w);
            if !w.iter().all(|r| r.iter().all(|v| v.is_finite())) {
                w = [[0.0; NX + NU]; NX + NU];
            }
            self.wsec[k] = w;
        }
        self.w_projected = false;
        let project = match self.opts.projection {
            Projection::Always => true,
            Projection::IfIndefinite => !self.try_unprojected,
            Projection::Never => false,
        };
        if project {
            self.project_stages();
        }
    }

    /// Convexify per stage: W_k+ the positive part of W_k, so that
    /// H_GN + sum S~_k' W_k+ S~_k is positive definite (acados' `PROJECT`).
    fn project_stages(&mut self) {
        for k in 0..N {
            psd_part(&self.wsec[k], &mut self.wpos[k], &mut self.wbasis[k], &mut self.wlabel[k]);
        }
        self.w_projected = true;
    }

    /// Simulate, linearise and condense at the current inputs. Returns false on
    /// non-finite values or a failed factorisation.
    fn linearize(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N + 1],
        stage: &[[f64; NSP]; N],
    ) -> bool {
        if A_CONSTANT && B_CONSTANT && self.lin_ready {
            if !rollout(&self.params, x0, &self.u, stage, &mut self.x) {
                return false;
            }
        } else if ACF && self.trial_lin && self.u == self.ut {
            // The line search's last trial is the new iterate: its trajectory
            // and Jacobians are already in `xt`, `ja`, `jb`.
            self.x = self.xt;
        } else {
            self.x[0] = *x0;
            for k in 0..N {
                self.x[k + 1] = discrete_jacobians(
                    &self.x[k],
                    &self.u[k],
                    &stage[k],
                    &self.params,
                    &mut self.ja[k],
                    &mut self.jb[k],
                );
            }
        }
        self.trial_lin = false;
        if !(A_CONSTANT && B_CONSTANT && self.lin_ready) {
            let fin = self.x.iter().all(|x| x.iter().all(|v| v.is_finite()))
                && self
                    .ja
                    .iter()
                    .all(|a| a.iter().all(|r| r.iter().all(|v| v.is_finite())))
                && self
                    .jb
                    .iter()
                    .all(|a| a.iter().all(|r| r.iter().all(|v| v.is_finite())));
            if !fin {
                return false;
            }
            // Constant A: the exact Hessian's second-order terms are in the
            // inputs only (W_xx = W_xu = 0), so the fast path serves it too.
            self.acf_lin = ACF && self.ja.iter().all(|a| *a == self.ja[0]);
            if self.acf_lin && (!self.acf_ready || self.a_ref != self.ja[0]) {
                self.build_acf();
            }
            // The sensitivities, the Hessian and its factor only if a QP is
            // solved at this point (`prepare_qp`): the last linearisation of
            // a converged solve serves only the KKT test.
            self.factor_stale = true;
            self.mrow_ok = [false; NR];
            self.face_y_ok = [false; NRB];
            self.condensed = self.acf_lin && !self.exact_now;
        }
        self.gradient_adjoint(reference);
        self.grad.iter().all(|v| v.is_finite())
    }

    /// Before a QP at the current linearisation: the second-order terms (if
    /// exact), the sensitivities and the Hessian (`condense`), once.
    fn prepare_qp(&mut self, stage: &[[f64; NSP]; N]) {
        if (A_CONSTANT && B_CONSTANT) || self.condensed {
            return;
        }
        // The constant-A path has its Hessian from tables and forms W_k only
        // when it factors (`solve`, `factor`).
        if !(ACF && self.acf_lin) {
            if self.exact_now {
                self.second_order_terms(stage);
            }
            self.condense(self.exact_now);
        }
        self.condensed = true;
    }

    /// Tables of the constant-A fast path (`ACF`) for A = `ja[0]` and the current
    /// weights: with P_i = C A^i (i < N), for each stage distance d = a - b,
    ///   M_ab = 2 sum_{i < m} Q P_i' P_{i+d} + 2 P P_m' P_{m+d},  m = N - 1 - a
    /// (the k = N term carries the terminal weight), accumulated over m.
    fn build_acf(&mut self) {
        let a = self.ja[0];
        let mut p = [[[0.0; NX]; NY]; NAP];
        for i in 0..NAP {
            for y in 0..NY {
                if i == 0 {
                    p[i][y][OUTPUT_INDEX[y]] = 1.0;
                } else {
                    for c in 0..NX {
                        let mut s = 0.0;
                        for m in 0..NX {
                            s += p[i - 1][y][m] * a[m][c];
                        }
                        p[i][y][c] = s;
                    }
                }
            }
        }
        for d in 0..NAP {
            let mut acc = [[0.0; NX]; NX];
            for m in 0..NAP - d {
                let ai = NAP - (m + 1);
                let bi = ai - d;
                let mut term = acc;
                for y in 0..NY {
                    let wp = 2.0 * self.data.p_term[y];
                    let wq = 2.0 * self.data.q[y];
                    for r in 0..NX {
                        let pr = p[m][y][r];
                        for c in 0..NX {
                            let pp = pr * p[m + d][y][c];
                            term[r][c] += wp * pp;
                            acc[r][c] += wq * pp;
                        }
                    }
                }
                self.amat[ai * (ai + 1) / 2 + bi] = term;
            }
        }
        self.a_ref = a;
        self.acf_ready = true;
    }

    /// The state-bound multipliers' adjoint: nu_N = l_N,
    /// nu_k = A_k' nu_{k+1} + l_k (l_k the signed multipliers of the last QP
    /// at the bounded states, k >= first_bounded_stage); sum_r l_r dx_r/du_j
    /// = B_j' nu_{j+1}.
    fn bound_adjoint(&self) -> [[f64; NX]; N + 1] {
        let first = self.data.first_bounded_stage;
        let mut nu = [[0.0; NX]; N + 1];
        for k in (1..=N).rev() {
            if k < N {
                nu[k] = mul_transposed(&self.ja[k], &nu[k + 1]);
            }
            if k >= first {
                for i in 0..NSB {
                    let r = k * NSB + i;
                    nu[k][BOUNDED_STATES[i]] +=
                        self.lam_con[2 * NV + r] - self.lam_con[2 * NV + NRB + r];
                }
            }
        }
        nu
    }

    /// Exact gradient of J by the adjoint recursion:
    ///   mu_j = 2 C' W_{j+1} (y_{j+1} - r_{j+1}) + A' mu_{j+1},
    ///   g_j = B_j' mu_j + 2 R (u_j - u_ref);
    /// mu_j (= dJ/dx_{j+1}) is kept in `adj[j + 1]`.
    fn gradient_adjoint(&mut self, reference: &[[f64; NY]; N + 1]) {
        let mut mu = [0.0; NX];
        for j in (0..N).rev() {
            let mut nm = if j + 1 < N {
                mul_transposed(&self.ja[j + 1], &mu)
            } else {
                [0.0; NX]
            };
            let k = j + 1;
            for i in 0..NY {
                let w = if k < N {
                    self.data.q[i]
                } else {
                    self.data.p_term[i]
                };
                let o = OUTPUT_INDEX[i];
                nm[o] += 2.0 * w * (self.x[k][o] - reference[k][i]);
            }
            mu = nm;
            self.adj[k] = mu;
            let b = &self.jb[j];
            for c in 0..NU {
                let mut s = 0.0;
                for r in 0..NX {
                    s += b[r][c] * mu[r];
                }
                self.grad[j * NU + c] =
                    s + 2.0 * self.data.r[c] * (self.u[j][c] - self.data.u_ref[c]);
            }
        }
    }

    /// Stage blocks of the condensed Hessian by a backward recursion over the
    /// stages (Riccati-like condensing, O(N NX^3 + N^2 NX NU^2) in all):
    ///   P_N = 2 C' P C,
    ///   P_k = 2 C' Q C + W_xx,k + A_k' P_{k+1} A_k   (k = N-1 .. 1),
    ///   K_k = A_k' P_{k+1} B_k + W_xu,k,
    ///   D_k = 2 R + W_uu,k + B_k' P_{k+1} B_k,
    /// with W_k the second-order terms (`exact` only: W_k+ if `w_projected`,
    /// else W_k).
    /// The Hessian of the cost in the inputs is then
    ///   H_kk = D_k,  H_ki = K_k' X_k^(i)  (i < k),  X_k^(i) = dx_k/du_i
    /// (`condense` forms it along its forward sweep of the sensitivities).
    fn stage_hessians(&mut self, exact: bool) {
        let d = self.data;
        let mut p = [[0.0; NX]; NX];
        for i in 0..NY {
            let o = OUTPUT_INDEX[i];
            p[o][o] += 2.0 * d.p_term[i];
        }
        for k in (0..N).rev() {
            let a = &self.ja[k];
            let b = &self.jb[k];
            // PA = P_{k+1} A_k, PB = P_{k+1} B_k over the nonzeros of A_k
            // and B_k (P symmetric: column m of P is its row m).
            let mut pa = [[0.0; NX]; NX];
            let mut pb = [[0.0; NU]; NX];
            for m in 0..NX {
                for c in 0..NX {
                    let amc = a[m][c];
                    if amc != 0.0 {
                        for r in 0..NX {
                            pa[r][c] += p[m][r] * amc;
                        }
                    }
                }
                for c in 0..NU {
                    let bmc = b[m][c];
                    if bmc != 0.0 {
                        for r in 0..NX {
                            pb[r][c] += p[m][r] * bmc;
                        }
                    }
                }
            }
            let mut kk = [[0.0; NU]; NX];
            let mut dd = [[0.0; NU]; NU];
            let mut np = [[0.0; NX]; NX];
            for m in 0..NX {
                for r in 0..NX {
                    let amr = a[m][r];
                    if amr != 0.0 {
                        for c in 0..NU {
                            kk[r][c] += amr * pb[m][c];
                        }
                        if k > 0 {
                            for c in 0..NX {
                                np[r][c] += amr * pa[m][c];
                            }
                        }
                    }
                }
                for r in 0..NU {
                    let bmr = b[m][r];
                    if bmr != 0.0 {
                        for c in 0..NU {
                            dd[r][c] += bmr * pb[m][c];
                        }
                    }
                }
            }
            for c in 0..NU {
                dd[c][c] += 2.0 * d.r[c];
            }
            if exact {
                let w = if self.w_projected {
                    &self.wpos[k]
                } else {
                    &self.wsec[k]
                };
                for r in 0..NX {
                    for c in 0..NU {
                        kk[r][c] += w[r][NX + c];
                    }
                    if k > 0 {
                        for c in 0..NX {
                            np[r][c] += w[r][c];
                        }
                    }
                }
                for r in 0..NU {
                    for c in 0..NU {
                        dd[r][c] += w[NX + r][NX + c];
                    }
                }
            }
            if k > 0 {
                for i in 0..NY {
                    let o = OUTPUT_INDEX[i];
                    np[o][o] += 2.0 * d.q[i];
                }
            }
            self.hk[k] = kk;
            self.hd[k] = dd;
            p = np;
        }
    }

    /// Sensitivities from the stored Jacobians and the condensed Hessian: for
    /// each input stage j, S = B_j, then for k = j+1..N
    ///   C_k[:, j] = S[BOUNDED_STATES, :],  S <- A_k S;
    /// along the same sweep the rows of the lower triangle of H (see
    /// `stage_hessians`; `exact` adds the second-order terms), mirrored and
    /// factored by `factor` if another QP is solved.
    fn condense(&mut self, exact: bool) {
        self.stage_hessians(exact);
        // Stage sensitivity X_k = dx_k/du (NX x NV, nonzero in its first k NU
        // columns), double-buffered: X_0 = 0,
        //   X_{k+1}[:, <kNU] = A_k X_k[:, <kNU],  X_{k+1}[:, kNU..(k+1)NU] = B_k,
        // by row combinations over the nonzeros of A_k; only its bounded rows
        // (C) are kept.
        self.sx = [[[0.0; NV]; NX]; 2];
        for i in 0..NSB {
            self.cb[i] = [0.0; NV];
        }
        let mut cur = 0;
        for k in 0..N {
            let ncol = k * NU;
            let (s0, s1) = self.sx.split_at_mut(1);
            let (src, dst) = if cur == 0 {
                (&s0[0], &mut s1[0])
            } else {
                (&s1[0], &mut s0[0])
            };
            // Rows k NU + c of H: (K_k' X_k)[c, <kNU], then D_k[c, <=c].
            for c in 0..NU {
                let row = &mut self.hess[k * NU + c];
                for v in row[..ncol].iter_mut() {
                    *v = 0.0;
                }
                let mut kc = [0.0; NX];
                for r in 0..NX {
                    kc[r] = self.hk[k][r][c];
                }
                comb_rows(&kc, src, &mut row[..ncol]);
                row[ncol..=ncol + c].copy_from_slice(&self.hd[k][c][..=c]);
            }
            let a = &self.ja[k];
            for r in 0..NX {
                let drow = &mut dst[r];
                for c in drow[..ncol].iter_mut() {
                    *c = 0.0;
                }
                comb_rows(&a[r], src, &mut drow[..ncol]);
                drow[ncol..ncol + NU].copy_from_slice(&self.jb[k][r]);
            }
            cur = 1 - cur;
            for i in 0..NSB {
                self.cb[(k + 1) * NSB + i] = self.sx[cur][BOUNDED_STATES[i]];
            }
        }
        self.factor_stale = true;
        self.mrow_ok = [false; NR];
        self.face_y_ok = [false; NRB];
    }

    /// Hessian of the QP and its factor H = U' D U (the lazily transformed
    /// normals are invalidated): on the constant-A fast path from its tables,
    ///   H_ab = 2 B_a' M_ab B_b + 2 blockdiag(R)_ab (+ blockdiag(W_uu,k) if exact),
    /// otherwise `condense`'s lower triangle (see `stage_hessians`), mirrored.
    fn factor(&mut self) {
        self.factor_stale = false;
        self.aug_on = false;
        self.lm_now = 0.0;
        self.acf_factored = false;
        if ACF && self.acf_lin {
            self.jb_factored.copy_from_slice(&self.jb[..NAP]);
            self.acf_factored = true;
            // H_ab = 2 B_a' M_ab B_b (a >= b), the factor 2 and the weights in M.
            // One input and B_k nonzero in one state row r only (all k): scalars.
            let mut r0 = NX;
            let mut single = NU == 1;
            for r in 0..NX {
                if self.jb.iter().any(|b| b[r].iter().any(|&v| v != 0.0)) {
                    single = single && r0 == NX;
                    r0 = r;
                }
            }
            if single && r0 < NX {
                let mut bv = [0.0; N];
                for a in 0..N {
                    bv[a] = self.jb[a][r0][0];
                }
                for a in 0..N {
                    let ba = bv[a];
                    let base = a * (a + 1) / 2;
                    let row = &self.amat[base..base + a + 1];
                    for (b, (m, bb)) in row.iter().zip(&bv[..=a]).enumerate() {
                        let h = ba * (m[r0][r0] * bb);
                        self.hess[a][b] = h;
                        self.hess[b][a] = h;
                    }
                }
            }
            for a in 0..N {
                if single && r0 < NX {
                    break;
                }
                let ba = &self.jb[a];
                for b in 0..=a {
                    let m = &self.amat[a * (a + 1) / 2 + b];
                    let bb = &self.jb[b];
                    for cb in 0..NU {
                        let mut t = [0.0; NX];
                        for r in 0..NX {
                            let mut s = 0.0;
                            for c in 0..NX {
                                s += m[r][c] * bb[c][cb];
                            }
                            t[r] = s;
                        }
                        for ca in 0..NU {
                            let mut h = 0.0;
                            for r in 0..NX {
                                h += ba[r][ca] * t[r];
                            }
                            self.hess[a * NU + ca][b * NU + cb] = h;
                            self.hess[b * NU + cb][a * NU + ca] = h;
                        }
                    }
                }
            }
            for v in 0..NV {
                self.hess[v][v] += 2.0 * self.data.r[v % NU];
            }
            for k in 0..NAP {
                for r in 0..NU {
                    for c in 0..NU {
                        self.acf_gn_diag[k][r][c] = self.hess[k * NU + r][k * NU + c];
                    }
                }
            }
        }
        self.rinv_ok = [false; NV];
        self.mrow_ok = [false; NR];
        self.face_y_ok = [false; NRB];
        if ACF && self.acf_lin && !self.exact_now {
            let _ = self.ldl_factor();
            self.acf_factored &= self.factor_ok;
            self.acf_w_factored = false;
            return;
        }
        if ACF && self.acf_lin {
            self.factor_exact();
            // The factor is reused as that of H_GN + the W in it; not with
            // the augmentation (its gradient term follows the working set)
            // or the damping.
            self.acf_factored &= self.factor_ok && !self.aug_on && self.lm_now == 0.0;
            self.acf_w_factored = true;
            return;
        }
        self.factor_exact();
    }

    /// `factor`'s exact-Hessian part: `hess` holds the Gauss-Newton Hessian
    /// (`condense`'s lower triangle, or the constant-A path's full one).
    fn factor_exact(&mut self) {
        // The exact Hessian where it is positive definite, else with
        // projected W_k (`Projection`), else (far from a solution)
        // Gauss-Newton; `condense`'s lower triangle, mirrored, or the
        // constant-A path's Gauss-Newton Hessian plus W_uu,k (`acf_exact`).
        if ACF && self.acf_lin {
            self.acf_exact(true);
        } else {
            self.mirror_hessian();
        }
        if self.lm > 0.0 {
            self.lm_now = self.lm * self.hess_diag_max();
        }
        let exact = self.exact_now && !(A_CONSTANT && B_CONSTANT);
        // The augmented Hessian dominates the exact one (H + rho A'A >= H):
        // once the exact one was indefinite in this solve, the augmented one
        // is tried first, which saves the factorisation that would fail.
        let augment_first = exact
            && self.exact_indefinite
            && !self.w_projected
            && self.opts.working_set_augmentation > 0.0;
        if !augment_first {
            if self.ldl_factor() || !exact {
                return;
            }
            if !self.w_projected {
                self.exact_indefinite = true;
            }
        }
        if !self.w_projected && self.augment_on_working_set() {
            return;
        }
        if !self.w_projected && self.opts.projection != Projection::Never {
            self.project_stages();
            self.rebuild_hessian(true);
            if self.ldl_factor() {
                return;
            }
        }
        self.rebuild_hessian(false);
        let _ = self.ldl_factor();
    }

    /// `hess` anew at the current linearisation, with the second-order terms
    /// (W_k+ if `w_projected`, else W_k) or without (Gauss-Newton).
    fn rebuild_hessian(&mut self, exact: bool) {
        if ACF && self.acf_lin {
            self.acf_exact(exact);
        } else {
            self.condense(exact);
            self.factor_stale = false;
            self.mirror_hessian();
        }
    }

    /// Constant-A path, exact Hessian: A constant makes d2F/dx2 and d2F/dxdu
    /// vanish, so W_k = [0 0; 0 W_uu,k] and
    ///   H = H_GN + blockdiag(W_uu,k)
    /// (W_k+ if `w_projected`): the diagonal blocks of `hess` are set from
    /// the Gauss-Newton ones (`acf_gn_diag`) plus W_uu,k (if `exact`).
    fn acf_exact(&mut self, exact: bool) {
        for k in 0..NAP {
            let w = if self.w_projected {
                &self.wpos[k]
            } else {
                &self.wsec[k]
            };
            for r in 0..NU {
                for c in 0..NU {
                    let add = if exact { w[NX + r][NX + c] } else { 0.0 };
                    self.hess[k * NU + r][k * NU + c] = self.acf_gn_diag[k][r][c] + add;
                }
            }
        }
    }

    /// Constant-A fast path: whether the factor in store (of an earlier solve)
    /// is that of the Hessian at the current B_k up to
    /// `Options::factor_reuse_across_solves` (see there); one with the exact
    /// Hessian's W_k only for an exact-Hessian QP.
    fn acf_factor_current(&self) -> bool {
        if !(ACF && self.acf_lin && self.acf_factored && self.factor_ok) {
            return false;
        }
        let t = self.opts.factor_reuse_across_solves;
        if t <= 0.0 {
            return false;
        }
        for k in 0..NAP {
            for r in 0..NX {
                for c in 0..NU {
                    let old = self.jb_factored[k][r][c];
                    if fabs(self.jb[k][r][c] - old) > t * fabs(old) {
                        return false;
                    }
                }
            }
        }
        // A Gauss-Newton QP takes only a Gauss-Newton factor; the exact
        // Hessian keeps the factor's W_k, of an earlier iterate (see
        // `Options::exact_hessian`).
        self.exact_now || !self.acf_w_factored
    }

    /// Copies the lower triangle of `hess` into its upper one.
    fn mirror_hessian(&mut self) {
        for a in 0..NV {
            for b in 0..a {
                self.hess[b][a] = self.hess[a][b];
            }
        }
    }

    /// `Options::working_set_augmentation`: adds sum_W rho_i a_i a_i' to the
    /// (indefinite, unprojected) `hess` and factors it; true if positive
    /// definite. On failure `hess` is left augmented: the caller rebuilds it.
    fn augment_on_working_set(&mut self) -> bool {
        let sigma = self.opts.working_set_augmentation;
        if sigma.is_nan() || sigma <= 0.0 {
            return false;
        }
        let hmax = self.hess_diag_max();
        self.aug_len = 0;
        for p in 0..self.w_len {
            let id = self.w_id[p];
            // Soft-mode rows have a free slack: not a face of the QP.
            if id >= NCON || self.w_soft[p] || !self.con_enabled(id) {
                continue;
            }
            let (kind, idx, _) = con_info(id);
            let nn = match kind {
                Kind::Box => 1.0,
                // State-bound rows only: the input-constraint rows (rotor
                // sets) stay out, their feasibility to round-off matters
                // (the plant clips a rotor beyond 1e-9 w_max^2).
                Kind::Row if idx >= NRB => continue,
                Kind::Row => {
                    let (a, b) = row_cols(idx);
                    dot(&self.cb[idx][a..b], &self.cb[idx][a..b])
                }
            };
            if nn.is_nan() || nn <= 0.0 {
                continue;
            }
            self.aug_id[self.aug_len] = id;
            self.aug_rho[self.aug_len] = sigma * hmax / nn;
            self.aug_len += 1;
        }
        if self.aug_len == 0 {
            // Nothing to augment: the exact Hessian itself.
            return self.ldl_factor();
        }
        // hess += rho a a' (lower triangle, then mirrored); a row's a is zero
        // outside `row_cols`.
        for q in 0..self.aug_len {
            let (kind, idx, _) = con_info(self.aug_id[q]);
            let rho = self.aug_rho[q];
            match kind {
                Kind::Box => self.hess[idx][idx] += rho,
                Kind::Row => {
                    let (a, b) = row_cols(idx);
                    for i in a..b {
                        let f = rho * self.cb[idx][i];
                        if f != 0.0 {
                            axpy(f, &self.cb[idx][a..=i], &mut self.hess[i][a..=i]);
                        }
                    }
                }
            }
        }
        self.mirror_hessian();
        self.aug_on = self.ldl_factor();
        self.aug_on
    }

    /// max_v |H_vv| of `hess`: the scale of the augmentation and the damping.
    fn hess_diag_max(&self) -> f64 {
        let mut hmax: f64 = 0.0;
        for v in 0..NV {
            hmax = fmax(hmax, fabs(self.hess[v][v]));
        }
        hmax
    }

    /// The QP's gradient `qgrad`: `grad`, or with the augmentation's linear
    /// term -sum_W rho_i b_i a_i at the current bounds b_i (the side of a_i'
    /// du <= b_i in the working set).
    fn build_qgrad(&mut self) {
        self.qgrad = self.grad;
        if !self.aug_on {
            return;
        }
        for q in 0..self.aug_len {
            let (kind, idx, sigma) = con_info(self.aug_id[q]);
            let rho = self.aug_rho[q];
            match kind {
                Kind::Box => {
                    let b = if sigma > 0.0 { self.du_ub[idx] } else { self.du_lb[idx] };
                    self.qgrad[idx] -= rho * b;
                }
                Kind::Row => {
                    let b = if sigma > 0.0 { self.row_ub[idx] } else { self.row_lb[idx] };
                    let (a, e) = row_cols(idx);
                    axpy(-rho * b, &self.cb[idx][a..e], &mut self.qgrad[a..e]);
                }
            }
        }
    }

    /// Factor the current `hess`; sets and returns `factor_ok`.
    fn ldl_factor(&mut self) -> bool {
        // H = U' D U (`udu_factor`): U unit upper in the strict upper part of
        // `fac`, 1/D in `dinv`.
        self.factor_ok = false;
        self.face_valid = false;
        self.fac = self.hess;
        let mut dref = [0.0; NV];
        for v in 0..NV {
            dref[v] = self.hess[v][v];
            self.fac[v][v] += self.lm_now;
        }
        if !udu_factor(&mut self.fac, NV, &mut self.dinv, &dref, 1e-13) {
            return false;
        }
        self.factor_ok = true;
        true
    }

    /// QP bounds at the current iterate: du in [u_lb - u, u_ub - u]; rows
    /// x_lb - xbar <= C du (+/- s) <= x_ub - xbar for k >= first_bounded_stage;
    /// input-constraint rows when one is on.
    fn build_qp_bounds(&mut self) {
        for k in 0..N {
            for i in 0..NU {
                let v = k * NU + i;
                self.du_lb[v] = self.data.u_lb[i] - self.u[k][i];
                self.du_ub[v] = self.data.u_ub[i] - self.u[k][i];
            }
        }
        for k in 0..=N {
            for i in 0..NSB {
                let r = k * NSB + i;
                let xv = self.x[k][BOUNDED_STATES[i]];
                self.row_on[r] = k >= self.data.first_bounded_stage;
                self.row_soft[r] = self.row_on[r] && self.data.soft[i];
                self.row_lb[r] = self.data.x_lb[i] - xv;
                self.row_ub[r] = self.data.x_ub[i] - xv;
                self.c1r[r] = self.data.soft_l1[i];
                self.c2r[r] = fmax(self.data.soft_l2[i], SLACK_C2_MIN);
            }
        }
        if self.ic_on {
            // Input-constraint rows (hard): c_kj = D_j u_k + e_j,
            //   ic_lb_j - c_kj <= D_j du_k <= ic_ub_j - c_kj.
            for k in 0..N {
                for j in 0..NIC {
                    let r = NRB + k * NIC + j;
                    let c = dot(&self.ic.rows[j], &self.u[k]) + self.ic.offset[j];
                    self.row_on[r] = self.ic_row_on[j];
                    self.row_soft[r] = false;
                    self.row_lb[r] = self.data.ic_lb[j] - c;
                    self.row_ub[r] = self.data.ic_ub[j] - c;
                    self.c1r[r] = 0.0;
                    self.c2r[r] = SLACK_C2_MIN;
                }
            }
        }
    }

    // ----------------------------------------------------------------------
    // Dual active-set QP solver (DAQP style) with soft rows handled in the dual.
    //
    // QP in du: min 1/2 du' H du + g' du + sum_r (c1 s_r + c2 s_r^2) subject to
    // the one-sided constraints n_i' du <= b_i (+ s_r for the soft rows), s >= 0.
    // With H = U' D U = R' R (R = D^(1/2) U), v = R (du - du_unc), du_unc = -H^{-1} g,
    // it becomes the least-distance problem  min 1/2 ||v||^2  s.t.  m_i' v <= d_i,
    //     m_i = R^{-T} n_i = D^(-1/2) y_i,  y_i = U^{-T} n_i,   d_i = b_i - n_i' du_unc,
    // whose dual is  min_{lambda >= 0} 1/2 lambda' M M' lambda + d' lambda
    //                 + sum_soft gamma_r^2 (lambda_r - c1_r)_+^2 / 2 (gamma_r^2 = 1/(2 c2_r))
    // (the slacks eliminated: min_{s >= 0} c1 s + c2 s^2 - lambda s). A soft row in
    // the working set W is in "hard mode" while lambda_r <= c1_r (s_r = 0, the
    // multiplier of s_r >= 0 is c1_r - lambda_r) and in "soft mode" beyond
    // (s_r = gamma_r^2 (lambda_r - c1_r) > 0: Gram diagonal + gamma_r^2, d_r - c1_r gamma_r^2).
    // Every iteration solves (L_W D_W L_W') lambda* = -d_W for the current modes:
    //   * lambda* dual feasible (>= 0, <= c1 in hard mode, >= c1 in soft mode):
    //     lambda = lambda*, primal du = du_unc - U^{-1} D^{-1} sum_W lambda_i y_i; add the
    //     most violated constraint (slack b_i - n_i' du (+ s) most negative) or stop;
    //     a linearly dependent one (zero pivot) gives p = (-L^{-T} l, 1), M_W' p = 0:
    //     lambda += t p until a multiplier reaches zero (removed); no such
    //     component means the QP is infeasible;
    //   * else lambda += a (lambda* - lambda) up to the first breakpoint: a
    //     multiplier reaching 0 (constraint removed) or a soft row's reaching c1
    //     (mode switched: removed and re-appended with the other mode).
    // Normals: box v: y = sigma U^{-T} e_v; row r: y = sigma U^{-T} c_r; Gram entries
    // m_a' m_b = y_a' D^{-1} y_b (no square roots anywhere). The y are computed
    // lazily and cached until the Hessian changes (never, for linear models).
    // The LDL' factor is updated by appending (forward substitution) and by
    // removing (rank-one update of the trailing block), O(|W|^2) each.
    // Hot start: the previous working set (shifted between solves) with its modes,
    // lambda = 0 (hard) or c1 (soft), refactored from scratch, dependent members dropped.
    // ----------------------------------------------------------------------

    /// Compute the cached y = U^{-T} n (sigma = +1) of a constraint.
    fn ensure_m(&mut self, id: usize) {
        if self.m_cached(id) {
            return;
        }
        let mut y = [0.0; NV];
        let start = self.normal_seed(id, &mut y);
        ut_solve(&self.fac, &mut y, start, NV);
        self.store_m(id, &y, start);
    }

    /// The normal n of constraint `id` (sigma = +1) into the zeroed `y`;
    /// returns its first column that can be nonzero: `idx` for a box, the
    /// start of `row_cols` for a row (c_r is zero outside them: before its
    /// stage's inputs for a state row, outside u_k's for an input row).
    fn normal_seed(&self, id: usize, y: &mut [f64; NV]) -> usize {
        let (kind, idx, _) = con_info(id);
        match kind {
            Kind::Box => {
                y[idx] = 1.0;
                idx
            }
            Kind::Row => {
                let (a, b) = row_cols(idx);
                y[a..b].copy_from_slice(&self.cb[idx][a..b]);
                a
            }
        }
    }

    /// Caches y = U^{-T} n of constraint `id` (zero before `start`) and D^{-1} y.
    fn store_m(&mut self, id: usize, y: &[f64; NV], start: usize) {
        let mut z = [0.0; NV];
        for j in start..NV {
            z[j] = y[j] * self.dinv[j];
        }
        let (kind, idx, _) = con_info(id);
        match kind {
            Kind::Box => {
                self.rinv[idx] = *y;
                self.rinvz[idx] = z;
                self.rinv_ok[idx] = true;
            }
            Kind::Row => {
                self.mrow[idx] = *y;
                self.mrowz[idx] = z;
                self.mrow_ok[idx] = true;
            }
        }
    }

    /// Whether the transformed normal of constraint `id` is cached.
    fn m_cached(&self, id: usize) -> bool {
        let (kind, idx, _) = con_info(id);
        match kind {
            Kind::Box => self.rinv_ok[idx],
            Kind::Row => self.mrow_ok[idx],
        }
    }

    /// `ensure_m` for up to four constraints at once: the forward
    /// substitutions y_r -= y_r[j] U[j, j+1..] share each row of U.
    fn ensure_m_block(&mut self, ids: &[usize; 4], n: usize) {
        let mut y = [[0.0; NV]; 4];
        let mut st = [NV; 4];
        for r in 0..n {
            st[r] = self.normal_seed(ids[r], &mut y[r]);
        }
        let s0 = st.iter().copied().min().unwrap_or(NV);
        // y_r[j] is final when row j is reached (zero before y_r's start).
        let [y0, y1, y2, y3] = &mut y;
        for j in s0..NV {
            let urow = &self.fac[j][j + 1..];
            let (a0, a1, a2, a3) = (y0[j], y1[j], y2[j], y3[j]);
            if a0 == 0.0 && a1 == 0.0 && a2 == 0.0 && a3 == 0.0 {
                continue;
            }
            for ((((u, v0), v1), v2), v3) in urow
                .iter()
                .zip(&mut y0[j + 1..])
                .zip(&mut y1[j + 1..])
                .zip(&mut y2[j + 1..])
                .zip(&mut y3[j + 1..])
            {
                *v0 -= a0 * u;
                *v1 -= a1 * u;
                *v2 -= a2 * u;
                *v3 -= a3 * u;
            }
        }
        for r in 0..n {
            self.store_m(ids[r], &y[r], st[r]);
        }
    }

    /// Gram entry m_a' m_b of two different constraints (u-parts cached).
    fn gram(&self, a: usize, b: usize) -> f64 {
        let (ka, ia, sa) = con_info(a);
        let (kb, ib, sb) = con_info(b);
        let g = match (ka, kb) {
            (Kind::Box, Kind::Box) if self.hinv_ok => self.hinv[ia][ib],
            (Kind::Box, Kind::Box) => {
                let st = if ia > ib { ia } else { ib };
                dot(&self.rinv[ia][st..], &self.rinvz[ib][st..])
            }
            (Kind::Box, Kind::Row) | (Kind::Row, Kind::Box) => {
                let (bi, ri) = if ka == Kind::Box { (ia, ib) } else { (ib, ia) };
                dot(&self.rinv[bi][bi..], &self.mrowz[ri][bi..])
            }
            (Kind::Row, Kind::Row) => {
                // y = U^{-T} c is zero before the first column of c.
                let st = row_cols(ia).0.max(row_cols(ib).0);
                dot(&self.mrow[ia][st..], &self.mrowz[ib][st..])
            }
        };
        g * sa * sb
    }

    /// Soft row index of a constraint, if it is a row of a soft bound.
    #[inline]
    fn soft_row(&self, id: usize) -> Option<usize> {
        let (kind, idx, _) = con_info(id);
        if kind == Kind::Row && self.row_soft[idx] {
            Some(idx)
        } else {
            None
        }
    }

    /// Slack b_i - n_i' du (+ s_r for soft rows) of constraint `id`.
    #[inline]
    fn con_slack(&self, id: usize, du: &[f64; NV], s: &[f64; NR]) -> f64 {
        let (kind, idx, sigma) = con_info(id);
        let sr = if kind == Kind::Row && self.row_soft[idx] {
            s[idx]
        } else {
            0.0
        };
        self.slack_of(kind, idx, sigma, du, sr)
    }

    /// Slack b_i - n_i' du (+ `sr` for a soft row) of constraint `id`.
    #[inline]
    fn con_slack_with(&self, id: usize, du: &[f64; NV], sr: f64) -> f64 {
        let (kind, idx, sigma) = con_info(id);
        self.slack_of(kind, idx, sigma, du, sr)
    }

    /// Slack of the decoded constraint (kind, idx, sigma), row slack `sr`.
    #[inline]
    fn slack_of(&self, kind: Kind, idx: usize, sigma: f64, du: &[f64; NV], sr: f64) -> f64 {
        match kind {
            Kind::Box => {
                if sigma > 0.0 {
                    self.du_ub[idx] - du[idx]
                } else {
                    du[idx] - self.du_lb[idx]
                }
            }
            Kind::Row => {
                let (a, b) = row_cols(idx);
                let cz = dot(&self.cb[idx][a..b], &du[a..b]);
                if sigma > 0.0 {
                    self.row_ub[idx] - cz + sr
                } else {
                    cz + sr - self.row_lb[idx]
                }
            }
        }
    }

    /// Least-distance right-hand side d = b - n' du_unc, minus c1 gamma^2 in soft mode.
    fn con_d(&self, id: usize, soft: bool) -> f64 {
        let d = self.con_slack_with(id, &self.zu_unc, 0.0);
        match self.soft_row(id) {
            Some(r) if soft => d - self.c1r[r] / (2.0 * self.c2r[r]),
            _ => d,
        }
    }

    /// Whether constraint `id` is part of the current QP.
    fn con_enabled(&self, id: usize) -> bool {
        let (kind, idx, _) = con_info(id);
        match kind {
            Kind::Box => true,
            Kind::Row => self.row_on[idx],
        }
    }

    /// Append `id` (mode `soft`) to the LDL' factor: l = D^{-1} L^{-1} G_{W,id},
    /// d_new = G_{id,id} - l' D l. Returns false (factor unchanged, l left in
    /// `work_a`) if the pivot is (numerically) zero.
    fn ldl_append(&mut self, id: usize, soft: bool) -> bool {
        self.ensure_m(id);
        let m = self.w_len;
        if m >= NACT {
            return false;
        }
        for p in 0..m {
            self.work_a[p] = self.gram(self.w_id[p], id);
        }
        let (kind, idx, _) = con_info(id);
        let mut gjj = match kind {
            Kind::Box => dot(&self.rinv[idx][idx..], &self.rinvz[idx][idx..]),
            Kind::Row => {
                let st = row_cols(idx).0;
                dot(&self.mrow[idx][st..], &self.mrowz[idx][st..])
            }
        };
        let gu = gjj;
        if let (true, Some(r)) = (soft, self.soft_row(id)) {
            gjj += 1.0 / (2.0 * self.c2r[r]);
        }
        // Forward substitution with the unit lower L, by rows (contiguous in
        // the packed storage): y_p = col_p - L[p, ..p] y[..p]; then
        // l = D^{-1} y, d_new = gjj - sum y_p l_p. The leading zeros of col
        // (constraints it does not couple with) are skipped.
        let mut first = m;
        for p in 0..m {
            if self.work_a[p] != 0.0 {
                first = p;
                break;
            }
        }
        for p in (first + 1)..m {
            let base = lidx(p, 0);
            let s = dot(&self.ldl_l[base + first..base + p], &self.work_a[first..p]);
            self.work_a[p] -= s;
        }
        let mut dnew = gjj;
        for c in first..m {
            let y = self.work_a[c];
            let l = y / self.ldl_d[c];
            dnew -= y * l;
            self.work_a[c] = l;
        }
        if dnew.is_nan() || dnew <= 1e-12 * gu.max(1e-300) || !dnew.is_finite() {
            return false;
        }
        let base = lidx(m, 0);
        for p in 0..m {
            self.ldl_l[base + p] = self.work_a[p];
        }
        self.ldl_l[base + m] = 1.0;
        self.ldl_d[m] = dnew;
        self.w_id[m] = id;
        self.w_soft[m] = soft;
        self.w_lam[m] = 0.0;
        self.w_lst[m] = 0.0;
        self.in_w[id] = true;
        self.w_len = m + 1;
        self.w_d[m] = self.con_d(id, soft);
        true
    }

    /// Remove position q from the working set: rank-one update of the trailing
    /// block (L22 D2 L22' + D_q l l', l = L[q+1.., q]), then compaction.
    fn ldl_remove(&mut self, q: usize) {
        let m = self.w_len;
        if q >= m {
            return;
        }
        for r in (q + 1)..m {
            self.work_p[r] = self.ldl_l[lidx(r, q)];
        }
        let mut alpha = self.ldl_d[q];
        for j in (q + 1)..m {
            let pj = self.work_p[j];
            if pj == 0.0 {
                continue;
            }
            let dj = self.ldl_d[j];
            let dn = dj + alpha * pj * pj;
            let beta = pj * alpha / dn;
            alpha = dj * alpha / dn;
            self.ldl_d[j] = dn;
            for r in (j + 1)..m {
                self.work_p[r] -= pj * self.ldl_l[lidx(r, j)];
                self.ldl_l[lidx(r, j)] += beta * self.work_p[r];
            }
        }
        // Compaction: row r > q becomes row r - 1 without column q.
        for r in (q + 1)..m {
            for c in 0..=r {
                if c == q {
                    continue;
                }
                let nc = if c < q { c } else { c - 1 };
                self.ldl_l[lidx(r - 1, nc)] = self.ldl_l[lidx(r, c)];
            }
        }
        let id = self.w_id[q];
        if id < NCON {
            self.in_w[id] = false;
        }
        for p in q..(m - 1) {
            self.ldl_d[p] = self.ldl_d[p + 1];
            self.w_id[p] = self.w_id[p + 1];
            self.w_soft[p] = self.w_soft[p + 1];
            self.w_d[p] = self.w_d[p + 1];
            self.w_lam[p] = self.w_lam[p + 1];
            self.w_lst[p] = self.w_lst[p + 1];
        }
        self.w_len = m - 1;
    }

    /// Primal point du = du_unc - U^{-1} D^{-1} sum_W lambda sigma y into `dz`; slacks
    /// s_r = gamma_r^2 (lambda_r - c1_r) of soft-mode rows into `ds`.
    fn primal_from_lambda(&mut self) {
        self.work_v = [0.0; NV];
        // Only soft rows (state-bound rows) have slacks; the rest stay 0.
        for v in self.ds[..NRB].iter_mut() {
            *v = 0.0;
        }
        let mut any = false;
        for p in 0..self.w_len {
            let lam = self.w_lam[p];
            let id = self.w_id[p];
            if self.w_soft[p] {
                if let Some(r) = self.soft_row(id) {
                    self.ds[r] = fmax(0.0, (lam - self.c1r[r]) / (2.0 * self.c2r[r]));
                }
            }
            if lam == 0.0 {
                continue;
            }
            let (kind, idx, sigma) = con_info(id);
            let ls = lam * sigma;
            any = true;
            match kind {
                Kind::Box => {
                    let row = &self.rinvz[idx];
                    axpy(-ls, &row[idx..], &mut self.work_v[idx..]);
                }
                Kind::Row => {
                    let st = row_cols(idx).0;
                    let row = &self.mrowz[idx];
                    axpy(-ls, &row[st..], &mut self.work_v[st..]);
                }
            }
        }
        // du = du_unc + U^{-1} D^{-1} w, w = -sum lambda sigma U^{-T} n (in work_v).
        if !any {
            self.dz = self.zu_unc;
            return;
        }
        // (the rows are D^{-1} y already: work_v = D^{-1} w)
        u_solve(&self.fac, &mut self.work_v, NV);
        for j in 0..NV {
            self.dz[j] = self.zu_unc[j] + self.work_v[j];
        }
    }

    /// Solve the condensed QP; returns (status, active-set iterations).
    fn qp_solve(&mut self) -> (QpStatus, usize) {
        // Unconstrained minimiser du_unc = -H^{-1} g (two triangular solves).
        self.build_qgrad();
        for j in 0..NV {
            self.zu_unc[j] = -self.qgrad[j];
        }
        ut_solve(&self.fac, &mut self.zu_unc, 0, NV);
        for j in 0..NV {
            self.zu_unc[j] *= self.dinv[j];
        }
        u_solve(&self.fac, &mut self.zu_unc, NV);
        self.clear_multipliers();

        // Hot start: refactor the previous working set with its modes; the dual
        // start lambda = 0 (hard mode) or c1 (soft mode, on its breakpoint) is
        // dual feasible. A re-solve with the same Hessian and working set (the
        // second-order correction: only the bounds moved) keeps the Gram
        // factor of the last QP and renews only the right-hand sides d.
        // (Not after `qp_face`, which leaves no Gram factor.)
        if core::mem::take(&mut self.qp_resolve) && self.gram_ok {
            for p in 0..self.w_len {
                let id = self.w_id[p];
                let soft = self.w_soft[p];
                self.w_d[p] = self.con_d(id, soft);
                self.w_lam[p] = match self.soft_row(id) {
                    Some(r) if soft => self.c1r[r],
                    _ => 0.0,
                };
                self.w_lst[p] = 0.0;
            }
            return self.qp_iterate();
        }
        let old = self.w_len;
        self.w_len = 0;
        for p in 0..old {
            let id = self.w_id[p];
            if id < NCON {
                self.in_w[id] = false;
            }
        }
        if self.qp_face(old) {
            return (QpStatus::Optimal, 1);
        }
        self.gram_ok = true;
        // The transformed normals of the members, four at a time in one pass
        // over the factor (`ensure_m_block`), in the order of their first
        // nonzero (so that a block's substitutions start together);
        // `ldl_append` then finds them cached.
        let mut pend = [(0usize, 0usize); NACT];
        let mut np = 0;
        for p in 0..old {
            let id = self.w_id[p];
            if id >= NCON || !self.con_enabled(id) || self.m_cached(id) {
                continue;
            }
            let (kind, idx, _) = con_info(id);
            let start = match kind {
                Kind::Box => idx,
                Kind::Row => row_cols(idx).0,
            };
            // insertion by start
            let mut at = np;
            while at > 0 && pend[at - 1].0 > start {
                pend[at] = pend[at - 1];
                at -= 1;
            }
            pend[at] = (start, id);
            np += 1;
        }
        let mut q = 0;
        while q < np {
            let n = (np - q).min(4);
            let mut ids = [0usize; 4];
            for r in 0..n {
                ids[r] = pend[q + r].1;
            }
            self.ensure_m_block(&ids, n);
            q += n;
        }
        for p in 0..old {
            // `w_id[p]`, `w_soft[p]` with p >= w_len are not overwritten before they are read.
            let id = self.w_id[p];
            let was_soft = self.w_soft[p];
            if id >= NCON || self.in_w[id] || !self.con_enabled(id) {
                continue;
            }
            if let (Kind::Row, _, _) = con_info(id) {
                // Never both sides of one row.
                let other = other_side(id);
                if other < NCON && self.in_w[other] {
                    continue;
                }
            }
            match self.soft_row(id) {
                Some(r) if was_soft => {
                    if self.ldl_append(id, true) {
                        let q = self.w_len - 1;
                        self.w_lam[q] = self.c1r[r];
                    }
                }
                _ => {
                    let _ = self.ldl_append(id, false);
                }
            }
        }

        self.qp_iterate()
    }

    /// Hot start on a face: the previous working set (its first `old`
    /// entries of `w_id`: input boxes A, state-bound rows R with their
    /// modes) is taken as the QP's active set and the QP is solved in
    /// primal form on it, each step on the current face:
    ///   du_A at its bounds,
    ///   (H_FF + l I) du_F = r0 - N_F lambda_R,  r0 = -(g_F + H_FA du_A)  (reduced factor U' D U),
    ///   (Y' D^{-1} Y + Gamma) lambda_R = Y' D^{-1} y0 + N_A' du_A - b_R + Gamma c1
    ///     (Y = U^{-T} N_F, y0 = U^{-T} r0),
    ///   lambda_i = -sigma_i ((H + l I) du + g + N_R lambda_R)_i  (i in A),
    /// with H, g and the damping l of the QP, Gamma = 1 / (2 c2) for the
    /// rows in soft mode (their slack is Gamma (lambda - c1)), 0 in hard
    /// mode. Then, as a primal-dual active-set step (Hintermueller, Ito and
    /// Kunisch): members with a negative multiplier leave, a hard-mode soft
    /// row above c1 switches to soft mode and a soft-mode row below c1 back,
    /// free inputs outside their bounds and violated rows join. Where
    /// nothing changes (to the dual iterations' tolerances) the KKT
    /// conditions of the strictly convex QP hold: that is its solution,
    /// found without the Gram factor of the working set (`gram_ok` is
    /// cleared). The free inputs are ordered last to first, so that y_r of a
    /// row of stage k (columns before u_k) is zero on the free inputs of
    /// stages k and later, which come first. The reduced factor and the y_r are kept for the next
    /// call on the same face (the second-order correction's re-solve, which
    /// moves only the bounds). It is tried only where it is cheaper than the
    /// Gram factor (`FACE_COST_RATIO`), and without input-constraint rows;
    /// after `FACE_STEPS` steps nothing is changed and it returns false: the
    /// dual iterations take over.
    fn qp_face(&mut self, old: usize) -> bool {
        if !self.opts.face_hot_start || (NRI > 0 && self.ic_on) || old == 0 {
            return false;
        }
        // side[v]: 0 free, +1 at the upper bound, -1 at the lower; the rows
        // of the face as (id, soft mode), one side per row (`rside`).
        let mut side = [0i8; NV];
        let mut rows = [(0usize, false); NRB];
        let mut rside = [0i8; NRB];
        let mut nr = 0;
        let mut gram_cost = 0;
        for p in 0..old {
            let id = self.w_id[p];
            if id >= NCON_SB || !self.con_enabled(id) {
                return false;
            }
            let (kind, idx, sigma) = con_info(id);
            let sg = if sigma > 0.0 { 1 } else { -1 };
            match kind {
                Kind::Box => {
                    if side[idx] != 0 {
                        return false;
                    }
                    side[idx] = sg;
                    gram_cost += (NV - idx) * (NV - idx) / 2;
                }
                Kind::Row => {
                    if rside[idx] != 0 {
                        return false;
                    }
                    rside[idx] = sg;
                    rows[nr] = (id, self.w_soft[p] && self.row_soft[idx]);
                    nr += 1;
                    gram_cost += NV * NV / 2;
                }
            }
        }
        // The Gram entries (box-box ones are read from H^{-1} where it is
        // stored) and the factor of the working set.
        let pairs = if self.hinv_ok {
            old * old - (old - nr) * (old - nr)
        } else {
            old * old
        };
        gram_cost += pairs * NV / 4 + old * old * old / 6;
        let l = self.lm_now;
        let mut du = [0.0; NV];
        let mut lam = [0.0; NV];
        let mut lam_r = [0.0; NRB];
        // Multiply-adds of a step: the reduced factor and the rows' y_r (on a
        // new face), H du, the substitutions, S and its factor.
        let mut spent = 0;
        for step in 0..FACE_STEPS {
            // y_r of a row of stage k has the length m_r of the free inputs
            // before u_k (free_before).
            let mut free_before = [0usize; NV + 1];
            for v in 0..NV {
                free_before[v + 1] = free_before[v] + usize::from(side[v] == 0);
            }
            let nf = free_before[NV];
            let (mut m1, mut m2) = (0, 0);
            for &(id, _) in &rows[..nr] {
                let m = free_before[row_cols(con_info(id).1).1];
                m1 += m;
                m2 += m * m;
            }
            let refactor = !(self.face_valid && self.face_l == l && self.face_side == side);
            let mut cost = NV * NV + nf * nf + nr * m1 / 2 + nr * nr * nr / 6;
            if refactor {
                cost += nf * nf * nf / 6 + m2 / 2;
            }
            spent += cost;
            // Tried if FACE_COST_RATIO steps cost at most the Gram factor;
            // continued while the steps together cost at most
            // FACE_COST_RATIO times it.
            if (step == 0 && FACE_COST_RATIO * cost > gram_cost)
                || spent > FACE_COST_RATIO * gram_cost
            {
                return false;
            }
            // (The cached factor is for this face: its `face_nf` is nf.)
            if refactor && !self.face_factor(&side, l) {
                return false;
            }
            // du_A at the bounds, zero on F; y0 = U^{-T} r0.
            for v in 0..NV {
                du[v] = match side[v] {
                    0 => 0.0,
                    1 => self.du_ub[v],
                    _ => self.du_lb[v],
                };
            }
            let mut y0 = [0.0; NV];
            for p in 0..nf {
                let v = self.face_free[p];
                y0[p] = -(self.qgrad[v] + dot(&self.hess[v], &du));
            }
            ut_solve(&self.face_c, &mut y0, 0, nf);
            // The rows: y_r, S = Y' D^{-1} Y + Gamma (upper triangle) and its
            // right-hand side.
            let mut rhs = [0.0; NRB];
            let (mut sref, mut sdinv) = ([0.0; NRB], [0.0; NRB]);
            for a in 0..nr {
                let (id, soft) = rows[a];
                let (_, ra, sa) = con_info(id);
                self.ensure_face_y(ra);
                let sta = self.face_y_st[ra];
                let ya = &self.face_y[ra];
                let dv = &self.face_dinv;
                for b in 0..a {
                    let (_, rb, sb) = con_info(rows[b].0);
                    let st = sta.max(self.face_y_st[rb]);
                    self.face_s[b][a] =
                        sa * sb * dotw(&ya[st..nf], &self.face_y[rb][st..nf], &dv[st..nf]);
                }
                let mut saa = dotw(&ya[sta..nf], &ya[sta..nf], &dv[sta..nf]);
                // N_A' du_A - b = -(slack of du_A alone).
                let mut r = sa * dotw(&ya[sta..nf], &y0[sta..nf], &dv[sta..nf])
                    - self.con_slack_with(id, &du, 0.0);
                if soft {
                    let gamma = 1.0 / (2.0 * self.c2r[ra]);
                    saa += gamma;
                    r += gamma * self.c1r[ra];
                }
                self.face_s[a][a] = saa;
                sref[a] = saa;
                rhs[a] = r;
            }
            // U_S' D_S U_S lambda_R = rhs (the Gram factor's pivot tolerance).
            if !udu_factor(&mut self.face_s, nr, &mut sdinv, &sref, 1e-12) {
                return false;
            }
            ut_solve(&self.face_s, &mut rhs, 0, nr);
            for a in 0..nr {
                rhs[a] *= sdinv[a];
            }
            u_solve(&self.face_s, &mut rhs, nr);
            lam_r[..nr].copy_from_slice(&rhs[..nr]);
            // du_F = U^{-1} D^{-1} (y0 - sum sigma_a lambda_a y_a); N_R lambda_R in `nl`.
            let mut nl = [0.0; NV];
            for a in 0..nr {
                let (_, ra, sa) = con_info(rows[a].0);
                let sta = self.face_y_st[ra];
                axpy(-sa * lam_r[a], &self.face_y[ra][sta..nf], &mut y0[sta..nf]);
                let (c0, c1) = row_cols(ra);
                axpy(sa * lam_r[a], &self.cb[ra][c0..c1], &mut nl[c0..c1]);
            }
            for p in 0..nf {
                y0[p] *= self.face_dinv[p];
            }
            u_solve(&self.face_c, &mut y0, nf);
            for p in 0..nf {
                du[self.face_free[p]] = y0[p];
            }
            // Multipliers on A; dual feasibility as `qp_iterate` tests it,
            // primal feasibility as it tests slacks.
            let mut scale: f64 = 1.0;
            for v in 0..NV {
                if side[v] != 0 {
                    let r = self.qgrad[v] + l * du[v] + dot(&self.hess[v], &du) + nl[v];
                    lam[v] = -f64::from(side[v]) * r;
                    scale = fmax(scale, fabs(lam[v]));
                }
            }
            for a in 0..nr {
                scale = fmax(scale, fabs(lam_r[a]));
            }
            if !scale.is_finite() || lam_r[..nr].iter().any(|v| v.is_nan()) {
                return false;
            }
            let eps_d = 1e-14 * scale;
            let mut changed = false;
            for v in 0..NV {
                if side[v] != 0 {
                    if lam[v] < -eps_d {
                        side[v] = 0;
                        changed = true;
                    }
                } else if du[v].is_nan() {
                    return false;
                } else if self.du_ub[v] - du[v] < -1e-11 {
                    side[v] = 1;
                    changed = true;
                } else if du[v] - self.du_lb[v] < -1e-11 {
                    side[v] = -1;
                    changed = true;
                }
            }
            let mut a = 0;
            let mut kept = 0;
            while a < nr {
                let (id, soft) = rows[a];
                let (_, r, _) = con_info(id);
                let lr = lam_r[a];
                let c1 = if self.row_soft[r] {
                    self.c1r[r]
                } else {
                    f64::INFINITY
                };
                if soft && lr < c1 - eps_d {
                    rows[a].1 = false;
                    changed = true;
                } else if !soft && lr > c1 + eps_d {
                    rows[a].1 = true;
                    changed = true;
                } else if !soft && lr < -eps_d {
                    rside[r] = 0;
                    changed = true;
                    a += 1;
                    continue;
                }
                rows[kept] = rows[a];
                lam_r[kept] = lr;
                kept += 1;
                a += 1;
            }
            nr = kept;
            for r in 0..NRB {
                if rside[r] != 0 || !self.row_on[r] {
                    continue;
                }
                for id in [2 * NV + r, 2 * NV + NRB + r] {
                    let sl = self.con_slack_with(id, &du, 0.0);
                    if sl.is_nan() {
                        return false;
                    }
                    if sl < -1e-11 && rside[r] == 0 {
                        rside[r] = if id < 2 * NV + NRB { 1 } else { -1 };
                        rows[nr] = (id, false);
                        nr += 1;
                        changed = true;
                    }
                }
            }
            if changed {
                continue;
            }
            // The solution: the working set is A (in input order), then R.
            for v in self.ds[..NRB].iter_mut() {
                *v = 0.0;
            }
            let mut m = 0;
            for v in 0..NV {
                if side[v] != 0 {
                    let id = if side[v] > 0 { v } else { NV + v };
                    self.face_member(m, id, false, lam[v]);
                    m += 1;
                }
            }
            for a in 0..nr {
                let (id, soft) = rows[a];
                self.face_member(m, id, soft, lam_r[a]);
                if soft {
                    let (_, r, _) = con_info(id);
                    self.ds[r] = fmax(0.0, (lam_r[a] - self.c1r[r]) / (2.0 * self.c2r[r]));
                }
                m += 1;
            }
            self.w_len = m;
            self.dz = du;
            self.gram_ok = false;
            self.store_qp_solution();
            return true;
        }
        false
    }

    /// Working-set entry m of `qp_face`'s solution: constraint `id` in mode
    /// `soft` with multiplier `lam`.
    fn face_member(&mut self, m: usize, id: usize, soft: bool, lam: f64) {
        self.in_w[id] = true;
        self.w_id[m] = id;
        self.w_soft[m] = soft;
        self.w_lam[m] = fmax(lam, 0.0);
        self.w_lst[m] = lam;
        self.w_d[m] = self.con_d(id, soft);
    }

    /// `qp_face`'s reduced factor for the face `side`: the free inputs last
    /// to first, U' D U = H_FF + l I (`udu_factor`). False if H_FF + l I is
    /// not (numerically) positive definite.
    fn face_factor(&mut self, side: &[i8; NV], l: f64) -> bool {
        self.face_valid = false;
        self.face_y_ok = [false; NRB];
        let mut nf = 0;
        for v in (0..NV).rev() {
            if side[v] == 0 {
                self.face_free[nf] = v;
                nf += 1;
            }
        }
        self.face_nf = nf;
        let mut dref = [0.0; NV];
        for p in 0..nf {
            let hrow = &self.hess[self.face_free[p]];
            for q in p..nf {
                self.face_c[p][q] = hrow[self.face_free[q]];
            }
            dref[p] = self.face_c[p][p];
            self.face_c[p][p] += l;
        }
        if !udu_factor(&mut self.face_c, nf, &mut self.face_dinv, &dref, 1e-13) {
            return false;
        }
        self.face_side = *side;
        self.face_l = l;
        self.face_valid = true;
        true
    }

    /// Caches y_r = U^{-T} c_r,F of state-bound row r on the current face:
    /// c_r is zero from the inputs of its stage on, which come first.
    fn ensure_face_y(&mut self, r: usize) {
        if self.face_y_ok[r] {
            return;
        }
        let end = row_cols(r).1;
        let nf = self.face_nf;
        let mut y = [0.0; NV];
        let mut st = nf;
        for p in 0..nf {
            let v = self.face_free[p];
            if v < end {
                if st == nf {
                    st = p;
                }
                y[p] = self.cb[r][v];
            }
        }
        ut_solve(&self.face_c, &mut y, st, nf);
        self.face_y[r] = y;
        self.face_y_st[r] = st;
        self.face_y_ok[r] = true;
    }

    /// The dual active-set iterations of `qp_solve` from the working set and
    /// Gram factor in place.
    fn qp_iterate(&mut self) -> (QpStatus, usize) {
        let max_it = self.opts.max_qp_iterations.max(1);
        let mut it = 0;
        loop {
            it += 1;
            if it > max_it {
                return (QpStatus::MaxIterations, it - 1);
            }
            let m = self.w_len;
            // lambda* from (L D L') lambda* = -d_W.
            for p in 0..m {
                self.w_lst[p] = -self.w_d[p];
            }
            // By rows of the packed L (contiguous): y_p -= L[p, ..p] y[..p],
            // then y /= D, then for r = m-1 .. 0: y[..r] -= y_r L[r, ..r].
            for p in 1..m {
                let base = lidx(p, 0);
                let s = dot(&self.ldl_l[base..base + p], &self.w_lst[..p]);
                self.w_lst[p] -= s;
            }
            for p in 0..m {
                self.w_lst[p] /= self.ldl_d[p];
            }
            for r in (1..m).rev() {
                let y = self.w_lst[r];
                if y != 0.0 {
                    let base = lidx(r, 0);
                    axpy(-y, &self.ldl_l[base..base + r], &mut self.w_lst[..r]);
                }
            }
            let mut scale: f64 = 1.0;
            for p in 0..m {
                scale = fmax(scale, fabs(self.w_lst[p]));
            }
            if !scale.is_finite() {
                return (QpStatus::Numerical, it);
            }
            let eps_d = 1e-14 * scale;
            // Dual feasibility of lambda* and, if violated, the first breakpoint
            // along lambda + a (lambda* - lambda).
            let mut a_min = f64::INFINITY;
            let mut blk = usize::MAX;
            for p in 0..m {
                let ls = self.w_lst[p];
                let l = self.w_lam[p];
                let c1 = match self.soft_row(self.w_id[p]) {
                    Some(r) => Some(self.c1r[r]),
                    None => None,
                };
                let mut consider = |a: f64| {
                    let a = fmin(fmax(a, 0.0), 1.0);
                    if a < a_min {
                        a_min = a;
                        blk = p;
                    }
                };
                match (c1, self.w_soft[p]) {
                    (Some(c1), true) => {
                        // Soft mode needs lambda >= c1.
                        if ls < c1 - eps_d {
                            consider((l - c1) / (l - ls));
                        }
                    }
                    (Some(c1), false) => {
                        if ls < -eps_d {
                            consider(l / (l - ls));
                        } else if ls > c1 + eps_d {
                            consider((c1 - l) / (ls - l));
                        }
                    }
                    (None, _) => {
                        if ls < -eps_d {
                            consider(l / (l - ls));
                        }
                    }
                }
            }
            if blk == usize::MAX {
                for p in 0..m {
                    self.w_lam[p] = fmax(self.w_lst[p], 0.0);
                }
                self.primal_from_lambda();
                // Most violated constraint outside W (the input-constraint
                // rows only when one is on: they are the ids from NCON_SB).
                let mut best = usize::MAX;
                let mut best_val = 0.0;
                let ncand = if self.ic_on { NCON } else { NCON_SB };
                for id in 0..ncand {
                    if self.in_w[id] || !self.con_enabled(id) {
                        continue;
                    }
                    let sl = self.con_slack(id, &self.dz, &self.ds);
                    if sl.is_nan() {
                        return (QpStatus::Numerical, it);
                    }
                    if sl < -1e-11 && sl < best_val {
                        let (kind, _, _) = con_info(id);
                        if kind == Kind::Row {
                            let other = other_side(id);
                            if self.in_w[other] {
                                continue;
                            }
                        }
                        best_val = sl;
                        best = id;
                    }
                }
                if best == usize::MAX {
                    self.store_qp_solution();
                    return (QpStatus::Optimal, it);
                }
                if !self.ldl_append(best, false) {
                    // Dependent: p_W = -L^{-T} l (l in work_a), p_best = 1.
                    for p in (0..m).rev() {
                        let mut s = -self.work_a[p];
                        for r in (p + 1)..m {
                            s -= self.ldl_l[lidx(r, p)] * self.work_p[r];
                        }
                        self.work_p[p] = s;
                    }
                    let mut t = f64::INFINITY;
                    let mut blk = usize::MAX;
                    // Whether `blk` is a soft row of W in hard mode whose growing
                    // multiplier reaches its breakpoint c1 first (it then switches
                    // to soft mode, which removes the dependency).
                    let mut blk_to_soft = false;
                    for p in 0..m {
                        let pp = self.work_p[p];
                        if pp < -1e-14 {
                            let tt = self.w_lam[p] / -pp;
                            if tt < t {
                                t = tt;
                                blk = p;
                                blk_to_soft = false;
                            }
                        } else if pp > 1e-14 && !self.w_soft[p] {
                            if let Some(r) = self.soft_row(self.w_id[p]) {
                                let tt = fmax((self.c1r[r] - self.w_lam[p]) / pp, 0.0);
                                if tt < t {
                                    t = tt;
                                    blk = p;
                                    blk_to_soft = true;
                                }
                            }
                        }
                    }
                    // A soft row's multiplier reaches its breakpoint c1 at t = c1:
                    // there it switches to soft mode, which is never singular.
                    let soft_c1 = match self.soft_row(best) {
                        Some(r) => self.c1r[r],
                        None => f64::INFINITY,
                    };
                    if blk_to_soft && !(soft_c1.is_finite() && soft_c1 <= t) {
                        // Step to the breakpoint of W's soft row `blk`, switch it
                        // to soft mode (lambda = c1), then add `best` with lambda t.
                        for p in 0..m {
                            self.w_lam[p] = fmax(self.w_lam[p] + t * self.work_p[p], 0.0);
                        }
                        let id = self.w_id[blk];
                        let c1 = match self.soft_row(id) {
                            Some(r) => self.c1r[r],
                            None => self.w_lam[blk],
                        };
                        self.ldl_remove(blk);
                        if !self.ldl_append(id, true) {
                            return (QpStatus::Numerical, it);
                        }
                        self.w_lam[self.w_len - 1] = c1;
                        if !self.ldl_append(best, false) {
                            return (QpStatus::Numerical, it);
                        }
                        self.w_lam[self.w_len - 1] = t;
                        continue;
                    }
                    if soft_c1.is_finite() && soft_c1 <= t {
                        for p in 0..m {
                            self.w_lam[p] = fmax(self.w_lam[p] + soft_c1 * self.work_p[p], 0.0);
                        }
                        if !self.ldl_append(best, true) {
                            return (QpStatus::Numerical, it);
                        }
                        self.w_lam[self.w_len - 1] = soft_c1;
                        continue;
                    }
                    if blk == usize::MAX {
                        return (QpStatus::Infeasible, it);
                    }
                    for p in 0..m {
                        self.w_lam[p] = fmax(self.w_lam[p] + t * self.work_p[p], 0.0);
                    }
                    self.w_lam[blk] = 0.0;
                    self.ldl_remove(blk);
                    if !self.ldl_append(best, false) {
                        return (QpStatus::Numerical, it);
                    }
                    self.w_lam[self.w_len - 1] = t;
                }
            } else {
                // Step to the breakpoint, then remove or switch the mode of `blk`.
                let a = a_min;
                for p in 0..m {
                    let l = self.w_lam[p];
                    self.w_lam[p] = fmax(l + a * (self.w_lst[p] - l), 0.0);
                }
                let id = self.w_id[blk];
                let soft = self.w_soft[blk];
                let lam = self.w_lam[blk];
                let to_zero = match self.soft_row(id) {
                    Some(r) => !soft && self.w_lst[blk] < self.c1r[r],
                    None => true,
                };
                self.ldl_remove(blk);
                if !to_zero {
                    // Mode switch at lambda = c1: re-append with the other mode.
                    let c1 = match self.soft_row(id) {
                        Some(r) => self.c1r[r],
                        None => lam,
                    };
                    if self.ldl_append(id, !soft) {
                        let q = self.w_len - 1;
                        self.w_lam[q] = c1;
                    } else if !soft {
                        // Soft mode is never singular.
                        return (QpStatus::Numerical, it);
                    } else {
                        // Back to hard mode, but the row's normal depends on W:
                        // p = (-L^{-T} l, 1) has M' p = 0, and moving along -p
                        // (lambda_row = c1 - t) keeps the primal point. Stop where
                        // a multiplier reaches zero: the row's (it leaves W) or
                        // another's (removed, then the row is appended).
                        let m2 = self.w_len;
                        for p in (0..m2).rev() {
                            let mut s = -self.work_a[p];
                            for r in (p + 1)..m2 {
                                s -= self.ldl_l[lidx(r, p)] * self.work_p[r];
                            }
                            self.work_p[p] = s;
                        }
                        let mut t = c1;
                        let mut blk2 = usize::MAX;
                        for p in 0..m2 {
                            let pp = self.work_p[p];
                            if pp > 1e-14 {
                                let tt = self.w_lam[p] / pp;
                                if tt < t {
                                    t = tt;
                                    blk2 = p;
                                }
                            }
                        }
                        for p in 0..m2 {
                            self.w_lam[p] = fmax(self.w_lam[p] - t * self.work_p[p], 0.0);
                        }
                        if blk2 < m2 {
                            self.w_lam[blk2] = 0.0;
                            self.ldl_remove(blk2);
                            if !self.ldl_append(id, false) {
                                return (QpStatus::Numerical, it);
                            }
                            let q = self.w_len - 1;
                            self.w_lam[q] = fmax(c1 - t, 0.0);
                        }
                    }
                }
            }
        }
    }

    /// Zero the constraint and slack multipliers (the input-constraint part only
    /// when one is on: it stays 0 otherwise, see `refresh_input_rows`).
    fn clear_multipliers(&mut self) {
        let n = if self.ic_on { NCON } else { NCON_SB };
        for l in self.lam_con[..n].iter_mut() {
            *l = 0.0;
        }
        for l in self.lam_slack[..NRB].iter_mut() {
            *l = 0.0;
        }
    }

    /// Multipliers per constraint and the QP objective at (dz, ds).
    fn store_qp_solution(&mut self) {
        self.clear_multipliers();
        // Slack nonnegativity multipliers: c1 for rows outside W, c1 - lambda in
        // hard mode, 0 in soft mode.
        for r in 0..NRB {
            self.lam_slack[r] = if self.row_soft[r] { self.c1r[r] } else { 0.0 };
        }
        for p in 0..self.w_len {
            let id = self.w_id[p];
            if id < NCON {
                self.lam_con[id] = self.w_lam[p];
                if let Some(r) = self.soft_row(id) {
                    self.lam_slack[r] = if self.w_soft[p] {
                        0.0
                    } else {
                        fmax(0.0, self.c1r[r] - self.w_lam[p])
                    };
                }
            }
        }
        // g' du + 1/2 du' H du, du' H du = sum_j d_j (U du)_j^2 with the factor
        // of H (half the work of H du); kept for the line search.
        let mut quad = 0.0;
        for v in 0..NV {
            let w = self.dz[v] + dot(&self.fac[v][v + 1..], &self.dz[v + 1..]);
            quad += self.qgrad[v] * self.dz[v] + 0.5 * w * w / self.dinv[v];
        }
        self.qp_quad = quad;
        let mut obj = quad;
        for r in 0..NRB {
            if self.row_soft[r] {
                obj += self.c1r[r] * self.ds[r] + self.c2r[r] * self.ds[r] * self.ds[r];
            }
        }
        self.qp_obj = obj;
    }
}
