//! A QP solver that keeps the stage structure of the SQP's subproblem: a
//! primal-dual interior-point method whose Newton systems are solved by a
//! Riccati recursion over the stages.
//!
//! The QP ([`StageQp`]), in the states x_k and inputs u_k (the SQP's increments):
//! ```text
//! min  sum_{k<N} 1/2 [x_k;u_k]' [Q_k S_k'; S_k R_k] [x_k;u_k] + q_k' x_k + r_k' u_k
//!      + 1/2 x_N' Q_N x_N + q_N' x_N + sum_{k>=1, i soft} (c1_i s_ki + c2_i s_ki^2)
//! s.t. x_0 = x0,  x_{k+1} = A_k x_k + B_k u_k + c_k                       (costate pi_k)
//!      u_lb_k <= u_k <= u_ub_k                                   (k < N)
//!      d_lb_k <= D u_k <= d_ub_k                                 (k < N)
//!      x_lb_ki - s_ki <= x_k[idx_i] <= x_ub_ki + s_ki,  s_ki >= 0 (k >= 1; s = 0 if hard)
//! ```
//! with the Lagrangian
//! `f + sum_k pi_k'(A_k x_k + B_k u_k + c_k - x_{k+1}) - sum_i lam_i v_i(x, u, s)`,
//! every inequality written one-sided as `v_i >= 0` with multiplier `lam_i >= 0`
//! (the lower and the upper side of a bound are two inequalities). One slack
//! per soft state bound relaxes both sides, as in the condensed QP.
//!
//! Method: Mehrotra's predictor-corrector interior point (as HPIPM). Why an
//! interior point rather than an active set over the Riccati recursion: its
//! Newton system has the same structure at every iteration whatever the
//! constraints do, so one Riccati factorisation per iteration, O(N (NX + NU)^3),
//! solves it, and dependent or degenerate active constraints (a state bound
//! active together with the input box that drives it, duplicated rows) only
//! move the iterate towards the centre of the multiplier set instead of
//! making a working set cycle.
//!
//! Each iteration: with t_i = v_i + (primal residual) the inequalities'
//! slacks, eliminating dt and dlam from the linearised KKT conditions adds
//! the barrier Hessian `sum_i (lam_i / t_i) grad v_i grad v_i'` to the cost
//! Hessian; for boxes it is diagonal and enters Q_k and R_k, a soft bound's
//! slack is eliminated per row (a 2 x 2 block onto one diagonal entry of
//! Q_k), the rows D add D' W D to R_k. The remaining equality-constrained
//! LQ problem in (dx, du) is solved by the Riccati recursion: backward
//! `P_N = Q~_N`; for k = N-1..0 the L D L' factor of
//! `R~_k + B_k' P_{k+1} B_k`, the feedback `K_k` and `P_k`; forward du_k,
//! dx_{k+1} and the costates `dpi_k = P_{k+1} dx_{k+1} + p_{k+1}`. The
//! predictor and the corrector share the factorisation (only the vector
//! pass is repeated). The Riccati pivots R~_k + B_k' P_{k+1} B_k are
//! positive definite exactly when the QP's reduced (condensed) Hessian is,
//! so Q_k may be singular (a Gauss-Newton Hessian of a few outputs).
//!
//! Structure: each solve first lists the nonzeros of every A_k and B_k
//! (exact zeros; O(N NX (NX + NU))) and notes which Q_k, R_k are diagonal
//! and which S_k zero. A stage with at most half of [A_k B_k] nonzero (a
//! quadrotor's Euler Jacobians: about a sixth) forms A'P, B'P, A'PA, B'PA,
//! B'PB and the vector passes' products over its nonzeros only; a denser
//! stage (RK4 Jacobians: about half; random data) keeps the dense loops,
//! whose contiguous axpys are faster there. P_k's feedback term
//! Ge' Re^{-1} Ge is subtracted in the lower triangle only, then mirrored.
//!
//! For the SQP (in the increments about the iterate (x, u)): A_k, B_k the
//! Jacobians of the discrete dynamics, c_k = F(x_k, u_k) - x_{k+1} (zero
//! along a single-shooting trajectory), x0 = 0, the Hessian blocks and the
//! cost gradients in Q, S, R, q, r, the bounds minus the iterate (infinite
//! bounds at the stages before the first bounded one). The signed
//! multipliers follow [`crate::Solver`]'s convention; the costates are the
//! adjoints an exact Hessian needs. All memory is the two structs
//! [`StageQp`] and [`StageQpSolver`], set up in place by their `init_in`.

use crate::linalg::dot;
use core::mem::MaybeUninit;

/// Fraction of the step to the boundary of the positive orthant taken by
/// the interior point (keeps slacks and multipliers strictly positive).
pub const FRACTION_TO_BOUNDARY: f64 = 0.995;
/// The corrector's centring target sigma mu is kept at least this fraction
/// of `StageQpOptions::tol_complementarity`: products far below the
/// tolerance only make the barrier weights lam / t (and the Riccati
/// recursion's conditioning) worse.
pub const MU_FLOOR: f64 = 0.1;
/// Multiplier of every inequality at a cold start (times max(1, the largest
/// |linear cost term q_k, r_k|), the multipliers' scale), and the least
/// starting slack (a slack starts at its inequality's value if larger).
pub const IPM_START: f64 = 1.0;
/// Least slack and multiplier of a warm start
/// ([`StageQpSolver::solve_warm`]): the previous solution's active
/// constraints start this far inside the positive orthant.
pub const WARM_START_MIN: f64 = 1e-2;
/// Infeasibility test: a multiplier above this times max(1, the largest
/// |linear cost term q_k, r_k|) while an inequality is still violated (the
/// dual iterates of an infeasible QP diverge along a ray of infeasibility).
pub const INFEASIBLE_MULTIPLIER: f64 = 1e10;

/// The stage-structured QP (see the module doc for its formulation): all
/// data in fixed-size arrays sized by the states `NX`, inputs `NU`, bounded
/// states `NSB`, input rows `NIC`, horizon `N` and `N1 = N + 1`.
/// Matrices are row-major `[row][column]`; Q_k and R_k are symmetric.
#[derive(Clone, Debug, PartialEq)]
pub struct StageQp<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
> {
    /// Dynamics A_k (NX x NX), k < N.
    pub a: [[[f64; NX]; NX]; N],
    /// Dynamics B_k (NX x NU), k < N.
    pub b: [[[f64; NU]; NX]; N],
    /// Dynamics offsets c_k, k < N.
    pub c: [[f64; NX]; N],
    /// State weights Q_k (NX x NX), k <= N (Q_0 does not enter: x_0 is fixed).
    pub q: [[[f64; NX]; NX]; N1],
    /// Cross weights S_k (NU x NX), k < N.
    pub s: [[[f64; NX]; NU]; N],
    /// Input weights R_k (NU x NU), k < N.
    pub r: [[[f64; NU]; NU]; N],
    /// Linear state cost q_k, k <= N (q_0 does not enter).
    pub q_lin: [[f64; NX]; N1],
    /// Linear input cost r_k, k < N.
    pub r_lin: [[f64; NU]; N],
    /// The initial state x_0.
    pub x0: [f64; NX],
    /// Input lower bounds per stage (-infinity: none).
    pub u_lb: [[f64; NU]; N],
    /// Input upper bounds per stage (+infinity: none).
    pub u_ub: [[f64; NU]; N],
    /// The bounded state components (indices into x; repeats allowed).
    pub x_idx: [usize; NSB],
    /// Lower bounds of the bounded states, k <= N (stage 0 is not used).
    pub x_lb: [[f64; NSB]; N1],
    /// Upper bounds of the bounded states, k <= N (stage 0 is not used).
    pub x_ub: [[f64; NSB]; N1],
    /// Soft (slack with penalty c1 s + c2 s^2) or hard, per bounded state.
    pub soft: [bool; NSB],
    /// Linear slack penalty c1 (>= 0) per bounded state.
    pub soft_l1: [f64; NSB],
    /// Quadratic slack penalty c2 (>= 0) per bounded state.
    pub soft_l2: [f64; NSB],
    /// Rows D of the general input constraints (NIC x NU), the same at every stage.
    pub d: [[f64; NU]; NIC],
    /// Lower bounds of D u_k per stage (-infinity: none).
    pub d_lb: [[f64; NIC]; N],
    /// Upper bounds of D u_k per stage (+infinity: none).
    pub d_ub: [[f64; NIC]; N],
}

impl<
        const NX: usize,
        const NU: usize,
        const NSB: usize,
        const NIC: usize,
        const N: usize,
        const N1: usize,
    > StageQp<NX, NU, NSB, NIC, N, N1>
{
    /// The derived size agrees (a compile-time check of `N1 == N + 1`).
    const SIZES: () = assert!(
        N1 == N + 1 && N >= 1,
        "dnmpc-solver: StageQp needs N >= 1 and N1 == N + 1"
    );

    /// Sets up an empty QP (zero data, no bounds, hard bounds on state 0) in
    /// storage the caller owns and returns it there.
    pub fn init_in(slot: &mut MaybeUninit<Self>) -> &mut Self {
        #[allow(clippy::let_unit_value)]
        let () = Self::SIZES;
        let p = slot.as_mut_ptr();
        // SAFETY: every field is plain data (`f64`, `usize`, `bool` and
        // arrays of them) whose all-zero bit pattern is a valid value.
        let qp = unsafe {
            p.write_bytes(0, 1);
            slot.assume_init_mut()
        };
        for v in qp.u_lb.as_flattened_mut() {
            *v = f64::NEG_INFINITY;
        }
        for v in qp.u_ub.as_flattened_mut() {
            *v = f64::INFINITY;
        }
        for v in qp.x_lb.as_flattened_mut() {
            *v = f64::NEG_INFINITY;
        }
        for v in qp.x_ub.as_flattened_mut() {
            *v = f64::INFINITY;
        }
        for v in qp.d_lb.as_flattened_mut() {
            *v = f64::NEG_INFINITY;
        }
        for v in qp.d_ub.as_flattened_mut() {
            *v = f64::INFINITY;
        }
        qp
    }

    /// [`Self::init_in`] on the heap: the memory is allocated once, here.
    #[cfg(feature = "alloc")]
    pub fn boxed() -> alloc::boxed::Box<Self> {
        let mut b = alloc::boxed::Box::<Self>::new_uninit();
        Self::init_in(&mut b);
        // SAFETY: `init_in` initialised every field.
        unsafe { b.assume_init() }
    }

    /// Whether the data can be solved: matrices, vectors and penalties
    /// finite (penalties >= 0), bounds not NaN, state indices below NX.
    pub fn is_valid(&self) -> bool {
        let fin = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let not_nan = |v: &[f64]| v.iter().all(|x| !x.is_nan());
        fin(self.a.as_flattened().as_flattened())
            && fin(self.b.as_flattened().as_flattened())
            && fin(self.c.as_flattened())
            && fin(self.q.as_flattened().as_flattened())
            && fin(self.s.as_flattened().as_flattened())
            && fin(self.r.as_flattened().as_flattened())
            && fin(self.q_lin.as_flattened())
            && fin(self.r_lin.as_flattened())
            && fin(&self.x0)
            && fin(self.d.as_flattened())
            && not_nan(self.u_lb.as_flattened())
            && not_nan(self.u_ub.as_flattened())
            && not_nan(self.x_lb.as_flattened())
            && not_nan(self.x_ub.as_flattened())
            && not_nan(self.d_lb.as_flattened())
            && not_nan(self.d_ub.as_flattened())
            && self.soft_l1.iter().all(|&c| c.is_finite() && c >= 0.0)
            && self.soft_l2.iter().all(|&c| c.is_finite() && c >= 0.0)
            && self.x_idx.iter().all(|&i| i < NX)
    }

    /// Whether a hard bound pair is inconsistent (lower > upper, or an
    /// infinite bound on the wrong side): then no point is feasible.
    fn bounds_inconsistent(&self) -> bool {
        let bad = |lo: f64, hi: f64| lo > hi || lo == f64::INFINITY || hi == f64::NEG_INFINITY;
        for k in 0..N {
            for j in 0..NU {
                if bad(self.u_lb[k][j], self.u_ub[k][j]) {
                    return true;
                }
            }
            for j in 0..NIC {
                if bad(self.d_lb[k][j], self.d_ub[k][j]) {
                    return true;
                }
            }
        }
        for k in 1..N1 {
            for i in 0..NSB {
                let (lo, hi) = (self.x_lb[k][i], self.x_ub[k][i]);
                if self.soft[i] {
                    // A soft pair may cross; only infinite bounds on the
                    // wrong side cannot be relaxed by a finite slack.
                    if lo == f64::INFINITY || hi == f64::NEG_INFINITY {
                        return true;
                    }
                } else if bad(lo, hi) {
                    return true;
                }
            }
        }
        false
    }
}

/// Outcome of [`StageQpSolver::solve`] and [`StageQpSolver::solve_warm`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StageQpStatus {
    /// The KKT residuals are below the tolerances.
    Optimal,
    /// The iteration limit was reached first.
    MaxIterations,
    /// No point satisfies the hard constraints (inconsistent bounds, or the
    /// multipliers diverged while the inequalities stayed violated).
    Infeasible,
    /// A Riccati pivot R~_k + B_k' P_{k+1} B_k was not positive definite
    /// (the reduced Hessian is not) or the iterate became non-finite.
    NumericalFailure,
    /// Non-finite data, a NaN bound, a negative penalty or a state index >= NX.
    InvalidData,
}

/// KKT residuals of an iterate (infinity norms).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KktResiduals {
    /// Gradient of the Lagrangian in x, u and the slacks.
    pub stationarity: f64,
    /// Residual of the dynamics x_{k+1} - A_k x_k - B_k u_k - c_k.
    pub dynamics: f64,
    /// Largest violation of an inequality (bound or row) at x, u, s.
    pub inequality: f64,
    /// Largest product lam_i v_i of a multiplier and its inequality's value.
    pub complementarity: f64,
    /// The barrier parameter: mean of the interior point's products t_i lam_i.
    pub mu: f64,
}

/// What a solve returns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StageQpReport {
    /// Outcome.
    pub status: StageQpStatus,
    /// Interior-point iterations (Riccati factorisations).
    pub iterations: usize,
    /// KKT residuals of the returned iterate.
    pub residuals: KktResiduals,
    /// QP objective at the returned iterate (slack penalties included).
    pub objective: f64,
}

/// Options of the interior point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StageQpOptions {
    /// Iteration limit (Riccati factorisations).
    pub max_iterations: usize,
    /// Tolerance on the gradient of the Lagrangian (infinity norm).
    pub tol_stationarity: f64,
    /// Tolerance on the residuals of the dynamics and of the inequalities.
    pub tol_feasibility: f64,
    /// Tolerance on every complementarity product lam_i v_i.
    pub tol_complementarity: f64,
}

impl StageQpOptions {
    /// The defaults: 50 iterations, all tolerances 1e-9.
    pub const DEFAULT: Self = StageQpOptions {
        max_iterations: 50,
        tol_stationarity: 1e-9,
        tol_feasibility: 1e-9,
        tol_complementarity: 1e-9,
    };
}

impl Default for StageQpOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The interior-point variables of one group of two-sided inequalities,
/// `M` per stage over `K` stages; side 0 is the lower bound
/// (v = g - lo + s), side 1 the upper (v = hi - g + s).
#[derive(Clone, Copy)]
struct Sides<const M: usize, const K: usize> {
    /// The side is a constraint (its bound is finite).
    on: [[[bool; M]; K]; 2],
    /// Slacks t > 0 (1 where off).
    t: [[[f64; M]; K]; 2],
    /// Multipliers lam > 0 (0 where off).
    lam: [[[f64; M]; K]; 2],
    /// Their Newton steps.
    dt: [[[f64; M]; K]; 2],
    dlam: [[[f64; M]; K]; 2],
    /// Primal residual v - t.
    rt: [[[f64; M]; K]; 2],
    /// Complementarity right-hand side (t lam, or Mehrotra's corrected one).
    rc: [[[f64; M]; K]; 2],
    /// 1 / t of the current iterate (0 where off), set by `invert`.
    tinv: [[[f64; M]; K]; 2],
}

impl<const M: usize, const K: usize> Sides<M, K> {
    /// 1 / t of every active side, once per iteration (the predictor and
    /// the corrector then multiply instead of dividing).
    fn invert(&mut self) {
        for side in 0..2 {
            for k in 0..K {
                for j in 0..M {
                    self.tinv[side][k][j] = if self.on[side][k][j] {
                        1.0 / self.t[side][k][j]
                    } else {
                        0.0
                    };
                }
            }
        }
    }

    /// Barrier weight lam / t of one side (0 where off).
    #[inline]
    fn w(&self, side: usize, k: usize, j: usize) -> f64 {
        self.lam[side][k][j] * self.tinv[side][k][j]
    }

    /// Barrier gradient term (rc + lam rt) / t of one side (0 where off).
    #[inline]
    fn g(&self, side: usize, k: usize, j: usize) -> f64 {
        (self.rc[side][k][j] + self.lam[side][k][j] * self.rt[side][k][j]) * self.tinv[side][k][j]
    }

    /// Newton steps of one side from the step dv of its value v.
    #[inline]
    fn recover(&mut self, side: usize, k: usize, j: usize, dv: f64) {
        if self.on[side][k][j] {
            let dt = dv + self.rt[side][k][j];
            self.dt[side][k][j] = dt;
            self.dlam[side][k][j] =
                -(self.rc[side][k][j] + self.lam[side][k][j] * dt) * self.tinv[side][k][j];
        } else {
            self.dt[side][k][j] = 0.0;
            self.dlam[side][k][j] = 0.0;
        }
    }
}

/// Largest a in (0, amax] with v + a dv >= 0 for all entries.
fn max_step(v: &[f64], dv: &[f64], mut amax: f64) -> f64 {
    for (&x, &d) in v.iter().zip(dv) {
        // Divide only where the entry limits the step.
        if d < 0.0 && x + amax * d < 0.0 {
            amax = -x / d;
        }
    }
    amax
}

/// sum (v + a dv)(w + a dw) over the entries.
fn product_sum(v: &[f64], dv: &[f64], w: &[f64], dw: &[f64], a: f64) -> f64 {
    let mut s = 0.0;
    for i in 0..v.len() {
        s += (v[i] + a * dv[i]) * (w[i] + a * dw[i]);
    }
    s
}

/// v += a dv.
fn step(v: &mut [f64], dv: &[f64], a: f64) {
    for (x, &d) in v.iter_mut().zip(dv) {
        *x += a * d;
    }
}

#[inline]
fn amax(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

#[inline]
fn aabs(a: f64) -> f64 {
    if a < 0.0 {
        -a
    } else {
        a
    }
}

/// In-place square-root-free factor A = L D L' of a symmetric positive
/// definite matrix: unit lower L in the strict lower triangle, 1 / D on the
/// diagonal, upper triangle zeroed (the lower triangle of A is read); false
/// if a pivot is not positive and finite.
fn ldl<const M: usize>(a: &mut [[f64; M]; M]) -> bool {
    let mut dv = [0.0; M];
    for j in 0..M {
        let mut dj = a[j][j];
        for l in 0..j {
            dj -= a[j][l] * a[j][l] * dv[l];
        }
        if !(dj > 0.0 && dj.is_finite()) {
            return false;
        }
        dv[j] = dj;
        let inv = 1.0 / dj;
        for i in j + 1..M {
            let mut v = a[i][j];
            for l in 0..j {
                v -= a[i][l] * a[j][l] * dv[l];
            }
            a[i][j] = v * inv;
        }
    }
    for j in 0..M {
        a[j][j] = 1.0 / dv[j];
        for i in 0..j {
            a[i][j] = 0.0;
        }
    }
    true
}

/// y <- L^{-1} y for the unit lower factor of `ldl`.
fn l_solve<const M: usize>(l: &[[f64; M]; M], y: &mut [f64; M]) {
    for i in 0..M {
        let mut v = y[i];
        for j in 0..i {
            v -= l[i][j] * y[j];
        }
        y[i] = v;
    }
}

/// y <- L^{-T} y for the unit lower factor of `ldl`.
fn lt_solve<const M: usize>(l: &[[f64; M]; M], y: &mut [f64; M]) {
    for i in (0..M).rev() {
        let mut v = y[i];
        for j in i + 1..M {
            v -= l[j][i] * y[j];
        }
        y[i] = v;
    }
}

/// y <- R^{-1} y with R = L D L' factored by `ldl`.
fn ldl_solve<const M: usize>(l: &[[f64; M]; M], y: &mut [f64; M]) {
    l_solve(l, y);
    for i in 0..M {
        y[i] *= l[i][i];
    }
    lt_solve(l, y);
}

/// The first `n` of a stage's nonzeros, (row, column) pairs (`detect_structure`).
#[inline]
fn pairs<const R: usize, const C: usize>(nz: &[[[u16; 2]; C]; R], n: usize) -> &[[u16; 2]] {
    &nz.as_flattened()[..n]
}

/// out += M' w over the nonzeros `nz` of M ((row, column) pairs).
#[inline]
fn sparse_t_mul_add<const R: usize, const C: usize>(
    m: &[[f64; C]; R],
    nz: &[[u16; 2]],
    w: &[f64; R],
    out: &mut [f64; C],
) {
    for &[l, j] in nz {
        let (l, j) = (l as usize, j as usize);
        out[j] += m[l][j] * w[l];
    }
}

/// out += M x over the nonzeros `nz` of M ((row, column) pairs sorted by
/// row, `end[i]` of them in rows <= i).
#[inline]
fn sparse_mul_add<const R: usize, const C: usize>(
    m: &[[f64; C]; R],
    nz: &[[u16; 2]],
    end: &[usize; R],
    x: &[f64; C],
    out: &mut [f64; R],
) {
    let mut start = 0;
    for i in 0..R {
        let mut v = out[i];
        for &[_, j] in &nz[start..end[i]] {
            let j = j as usize;
            v += m[i][j] * x[j];
        }
        out[i] = v;
        start = end[i];
    }
}

/// Whether every entry off the diagonal of a square matrix is zero.
fn off_diagonal_zero<const M: usize>(a: &[[f64; M]; M]) -> bool {
    (0..M).all(|i| (0..M).all(|j| i == j || a[i][j] == 0.0))
}

/// A stage takes the index lists when at most 1 / `SPARSE_FILL_DEN` of
/// [A_k B_k] is nonzero (denser, the dense loops' contiguous axpys win).
const SPARSE_FILL_DEN: usize = 2;

/// Re += B' P B, Ge += B' P A and (if `with_m`) m += A' P A by dense row
/// combinations (every inner loop a contiguous axpy), P symmetric.
#[allow(clippy::too_many_arguments)]
fn products_dense<const NX: usize, const NU: usize>(
    p: &[[f64; NX]; NX],
    a: &[[f64; NX]; NX],
    b: &[[f64; NU]; NX],
    re: &mut [[f64; NU]; NU],
    ge: &mut [[f64; NX]; NU],
    with_m: bool,
    m: &mut [[f64; NX]; NX],
) {
    let mut pa = [[0.0; NX]; NX];
    let mut pb = [[0.0; NU]; NX];
    for i in 0..NX {
        for l in 0..NX {
            let pil = p[i][l];
            for j in 0..NX {
                pa[i][j] += pil * a[l][j];
            }
            for j in 0..NU {
                pb[i][j] += pil * b[l][j];
            }
        }
    }
    // (Output row outermost: its accumulators stay in registers.)
    for i in 0..NU {
        for l in 0..NX {
            let bli = b[l][i];
            for j in 0..NU {
                re[i][j] += bli * pb[l][j];
            }
            for j in 0..NX {
                ge[i][j] += bli * pa[l][j];
            }
        }
    }
    if with_m {
        for i in 0..NX {
            let row = &mut m[i];
            for l in 0..NX {
                let ali = a[l][i];
                for j in 0..NX {
                    row[j] += ali * pa[l][j];
                }
            }
        }
    }
}

/// The products of `products_dense` over the structural nonzeros only
/// (`a_nz`, `b_nz`: (row, column) pairs sorted by row, so that consecutive
/// updates go to different entries): A'P and B'P as combinations of P's
/// rows, then Re, Ge and m entry by entry.
#[allow(clippy::too_many_arguments)]
fn products_sparse<const NX: usize, const NU: usize>(
    p: &[[f64; NX]; NX],
    a: &[[f64; NX]; NX],
    b: &[[f64; NU]; NX],
    a_nz: &[[u16; 2]],
    b_nz: &[[u16; 2]],
    re: &mut [[f64; NU]; NU],
    ge: &mut [[f64; NX]; NU],
    with_m: bool,
    m: &mut [[f64; NX]; NX],
) {
    // btp = B' P: row j gathers B[l][j] P[l][:] (P symmetric).
    let mut btp = [[0.0; NX]; NU];
    for &[l, j] in b_nz {
        let (l, j) = (l as usize, j as usize);
        let f = b[l][j];
        for (r, &v) in btp[j].iter_mut().zip(&p[l]) {
            *r += f * v;
        }
    }
    for i in 0..NU {
        let (bi, ri, gi) = (&btp[i], &mut re[i], &mut ge[i]);
        for &[l, j] in b_nz {
            let (l, j) = (l as usize, j as usize);
            ri[j] += bi[l] * b[l][j];
        }
        for &[l, j] in a_nz {
            let (l, j) = (l as usize, j as usize);
            gi[j] += bi[l] * a[l][j];
        }
    }
    if with_m {
        let mut atp = [[0.0; NX]; NX];
        for &[l, j] in a_nz {
            let (l, j) = (l as usize, j as usize);
            let f = a[l][j];
            for (r, &v) in atp[j].iter_mut().zip(&p[l]) {
                *r += f * v;
            }
        }
        for i in 0..NX {
            let (ai, mi) = (&atp[i], &mut m[i]);
            for &[l, j] in a_nz {
                let (l, j) = (l as usize, j as usize);
                mi[j] += ai[l] * a[l][j];
            }
        }
    }
}

/// The interior-point workspace for [`StageQp`]s of one size: iterate,
/// Newton step, residuals and the Riccati factors, in fixed-size arrays.
#[derive(Clone)]
pub struct StageQpSolver<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
> {
    opts: StageQpOptions,
    // --- iterate: states (x_0 = x0), inputs, costates, slacks of soft bounds ---
    x: [[f64; NX]; N1],
    u: [[f64; NU]; N],
    pi: [[f64; NX]; N],
    sl: [[f64; NSB]; N1],
    /// Multiplier of s >= 0.
    lam_sl: [[f64; NSB]; N1],
    /// The state bound has a slack (soft, k >= 1, a finite side).
    sl_on: [[bool; NSB]; N1],
    // --- inequalities: input box, state bounds, input rows ---
    ub: Sides<NU, N>,
    xb: Sides<NSB, N1>,
    rb: Sides<NIC, N>,
    // --- Newton step ---
    dx: [[f64; NX]; N1],
    du: [[f64; NU]; N],
    dpi: [[f64; NX]; N],
    dsl: [[f64; NSB]; N1],
    dlam_sl: [[f64; NSB]; N1],
    /// Complementarity right-hand side of s >= 0.
    rc_sl: [[f64; NSB]; N1],
    /// 1 / s of the current iterate (soft bounds with a slack), set by `factor`.
    sl_inv: [[f64; NSB]; N1],
    // --- residuals: gradient of the Lagrangian in x, u, s; dynamics ---
    rs_x: [[f64; NX]; N1],
    rs_u: [[f64; NU]; N],
    rs_s: [[f64; NSB]; N1],
    rd: [[f64; NX]; N],
    // --- slack elimination of the soft bounds: the 2 x 2 block's
    //     off-diagonal wl - wu, slack diagonal, and the slack's gradient ---
    se_b: [[f64; NSB]; N1],
    se_d: [[f64; NSB]; N1],
    se_g: [[f64; NSB]; N1],
    // --- Riccati factors: P_k, p_k, feedback K_k, LDL' factor of
    //     R~_k + B_k' P_{k+1} B_k (unit L, 1 / D on the diagonal), feedforward k_k ---
    rp: [[[f64; NX]; NX]; N1],
    rpv: [[f64; NX]; N1],
    rk: [[[f64; NX]; NU]; N],
    rl: [[[f64; NU]; NU]; N],
    rkv: [[f64; NU]; N],
    // --- structural nonzeros of A_k, B_k (found once per solve by
    //     `detect_structure`) as (row, column) pairs sorted by row ---
    /// A_k's: `a_nz[k].as_flattened()[..a_end[k][NX - 1]]`, `a_end[k][i]` of them in rows <= i.
    a_nz: [[[[u16; 2]; NX]; NX]; N],
    a_end: [[usize; NX]; N],
    /// B_k's, as A_k's.
    b_nz: [[[[u16; 2]; NU]; NX]; N],
    b_end: [[usize; NX]; N],
    /// Q_k, R_k are diagonal (the residuals' products take the diagonal only).
    q_diag: [bool; N1],
    r_diag: [bool; N],
    /// S_k is zero.
    s_zero: [bool; N],
    /// Stage k's products use the index lists (else the dense loops).
    sparse: [bool; N],
    /// Always the dense loops (`set_exploit_sparsity(false)`; zero: exploit).
    dense_only: bool,
    /// Number of active one-sided inequalities (bound sides and s >= 0).
    n_ineq: usize,
    /// The iterate in store can start a warm solve (the last solve ended
    /// optimal or at its iteration limit).
    warm_ok: bool,
}

impl<
        const NX: usize,
        const NU: usize,
        const NSB: usize,
        const NIC: usize,
        const N: usize,
        const N1: usize,
    > StageQpSolver<NX, NU, NSB, NIC, N, N1>
{
    /// The derived size agrees (a compile-time check of `N1 == N + 1`).
    const SIZES: () = assert!(
        N1 == N + 1 && N >= 1 && NX <= u16::MAX as usize,
        "dnmpc-solver: StageQpSolver needs N >= 1, N1 == N + 1 and NX <= 65535"
    );

    /// Sets up a solver in storage the caller owns (a `static`, a stack slot
    /// or a heap block) and returns it there; nothing is copied through the stack.
    pub fn init_in(slot: &mut MaybeUninit<Self>, options: StageQpOptions) -> &mut Self {
        #[allow(clippy::let_unit_value)]
        let () = Self::SIZES;
        let p = slot.as_mut_ptr();
        // SAFETY: every field other than `opts` is plain data (`f64`,
        // `usize`, `bool` and arrays of them) whose all-zero bit pattern is a
        // valid value; `opts` is written after the zero fill.
        unsafe {
            p.write_bytes(0, 1);
            (&raw mut (*p).opts).write(options);
            slot.assume_init_mut()
        }
    }

    /// [`Self::init_in`] on the heap: the memory is allocated once, here.
    #[cfg(feature = "alloc")]
    pub fn boxed(options: StageQpOptions) -> alloc::boxed::Box<Self> {
        let mut b = alloc::boxed::Box::<Self>::new_uninit();
        Self::init_in(&mut b, options);
        // SAFETY: `init_in` initialised every field.
        unsafe { b.assume_init() }
    }

    /// Replace the options.
    pub fn set_options(&mut self, options: StageQpOptions) {
        self.opts = options;
    }

    /// The options in use.
    pub fn options(&self) -> &StageQpOptions {
        &self.opts
    }

    /// Whether the Riccati products and the vector passes skip the
    /// structural zeros of A_k and B_k (the default) or always run the dense
    /// loops (a reference for tests and benches; the solution agrees to rounding).
    pub fn set_exploit_sparsity(&mut self, on: bool) {
        self.dense_only = !on;
    }

    /// Stages whose products took the index lists of their structural
    /// nonzeros in the last solve (the others the dense loops).
    pub fn sparse_stages(&self) -> usize {
        self.sparse.iter().filter(|&&s| s).count()
    }

    /// States x_0 .. x_N of the last solve.
    pub fn states(&self) -> &[[f64; NX]; N1] {
        &self.x
    }

    /// Inputs u_0 .. u_{N-1} of the last solve.
    pub fn inputs(&self) -> &[[f64; NU]; N] {
        &self.u
    }

    /// Slacks s_k of the soft state bounds (0 for hard bounds and at stage 0).
    pub fn slacks(&self) -> &[[f64; NSB]; N1] {
        &self.sl
    }

    /// Costates pi_k, the multipliers of x_{k+1} = A_k x_k + B_k u_k + c_k.
    pub fn costates(&self) -> &[[f64; NX]; N] {
        &self.pi
    }

    /// Multipliers (>= 0) of the lower and the upper input bounds.
    pub fn input_bound_multipliers(&self) -> (&[[f64; NU]; N], &[[f64; NU]; N]) {
        (&self.ub.lam[0], &self.ub.lam[1])
    }

    /// Multipliers (>= 0) of the lower and the upper state bounds.
    pub fn state_bound_multipliers(&self) -> (&[[f64; NSB]; N1], &[[f64; NSB]; N1]) {
        (&self.xb.lam[0], &self.xb.lam[1])
    }

    /// Multipliers (>= 0) of the soft bounds' slacks s >= 0.
    pub fn slack_multipliers(&self) -> &[[f64; NSB]; N1] {
        &self.lam_sl
    }

    /// Multipliers (>= 0) of the lower and the upper input rows D u_k.
    pub fn row_multipliers(&self) -> (&[[f64; NIC]; N], &[[f64; NIC]; N]) {
        (&self.rb.lam[0], &self.rb.lam[1])
    }

    /// Signed input-bound multipliers, upper minus lower (positive: the
    /// upper bound is active; the convention of [`crate::Solver`]).
    pub fn signed_input_multipliers(&self) -> [[f64; NU]; N] {
        signed(&self.ub)
    }

    /// Signed state-bound multipliers, upper minus lower.
    pub fn signed_state_bound_multipliers(&self) -> [[f64; NSB]; N1] {
        signed(&self.xb)
    }

    /// Signed input-row multipliers, upper minus lower.
    pub fn signed_row_multipliers(&self) -> [[f64; NIC]; N] {
        signed(&self.rb)
    }

    /// Solves the QP from a cold start; the solution and the multipliers
    /// stay in the workspace (see the accessors).
    pub fn solve(&mut self, qp: &StageQp<NX, NU, NSB, NIC, N, N1>) -> StageQpReport {
        self.solve_from(qp, false)
    }

    /// Solves the QP from the primal-dual iterate in store (the last
    /// solve's, e.g. of the previous SQP iteration's QP), slacks and
    /// multipliers moved to at least `WARM_START_MIN`; cold if that solve
    /// was not optimal or at its iteration limit, or there was none.
    pub fn solve_warm(&mut self, qp: &StageQp<NX, NU, NSB, NIC, N, N1>) -> StageQpReport {
        let warm = self.warm_ok;
        self.solve_from(qp, warm)
    }

    fn solve_from(&mut self, qp: &StageQp<NX, NU, NSB, NIC, N, N1>, warm: bool) -> StageQpReport {
        #[allow(clippy::let_unit_value)]
        let () = Self::SIZES;
        let mut report = StageQpReport {
            status: StageQpStatus::InvalidData,
            iterations: 0,
            residuals: KktResiduals::default(),
            objective: f64::NAN,
        };
        self.warm_ok = false;
        if !qp.is_valid() {
            return report;
        }
        self.detect_structure(qp);
        // The scale of the multipliers: the largest linear cost term.
        let mut cost_scale: f64 = 1.0;
        for v in qp
            .q_lin
            .as_flattened()
            .iter()
            .chain(qp.r_lin.as_flattened())
        {
            cost_scale = amax(cost_scale, aabs(*v));
        }
        self.start(qp, warm, cost_scale);
        if qp.bounds_inconsistent() {
            report.status = StageQpStatus::Infeasible;
            report.residuals = self.residuals(qp);
            report.objective = self.objective(qp);
            return report;
        }
        let o = self.opts;
        report.status = StageQpStatus::MaxIterations;
        loop {
            let res = self.residuals(qp);
            report.residuals = res;
            let fin = res.stationarity.is_finite()
                && res.dynamics.is_finite()
                && res.inequality.is_finite()
                && res.mu.is_finite();
            if !fin {
                report.status = StageQpStatus::NumericalFailure;
                break;
            }
            if res.stationarity <= o.tol_stationarity
                && res.dynamics <= o.tol_feasibility
                && res.inequality <= o.tol_feasibility
                && res.complementarity <= o.tol_complementarity
            {
                report.status = StageQpStatus::Optimal;
                break;
            }
            if res.inequality > o.tol_feasibility
                && self.largest_multiplier() > INFEASIBLE_MULTIPLIER * cost_scale
            {
                report.status = StageQpStatus::Infeasible;
                break;
            }
            if report.iterations >= o.max_iterations {
                break;
            }
            report.iterations += 1;
            if !self.factor(qp) {
                report.status = StageQpStatus::NumericalFailure;
                break;
            }
            // Predictor (affine scaling): rc = t lam.
            self.set_rc_affine();
            self.newton_step(qp);
            if self.n_ineq > 0 {
                let a_aff = self.step_to_boundary();
                let a_aff = if a_aff > 1.0 { 1.0 } else { a_aff };
                let mu = res.mu;
                let mu_aff = self.products(a_aff) / self.n_ineq as f64;
                let mut sigma = mu_aff / mu;
                sigma = if sigma > 1.0 {
                    1.0
                } else {
                    sigma * sigma * sigma
                };
                // Corrector: rc = t lam + dt_aff dlam_aff - sigma mu, the
                // centring target kept above MU_FLOOR tol_complementarity.
                self.set_rc_corrector(amax(sigma * mu, MU_FLOOR * o.tol_complementarity));
                self.newton_step(qp);
            }
            let amax_ = self.step_to_boundary();
            let alpha = if FRACTION_TO_BOUNDARY * amax_ > 1.0 {
                1.0
            } else {
                FRACTION_TO_BOUNDARY * amax_
            };
            self.take_step(alpha);
        }
        report.objective = self.objective(qp);
        self.warm_ok = matches!(
            report.status,
            StageQpStatus::Optimal | StageQpStatus::MaxIterations
        );
        report
    }

    /// The starting iterate. Cold: x_0 = x0, other states and the costates
    /// 0, inputs 0 clipped into their box; every active multiplier
    /// `IPM_START` times `cost_scale` (the multipliers' scale), every slack
    /// at least `IPM_START`. Warm: states, inputs and costates kept
    /// (x_0 = x0), slacks and multipliers at least `WARM_START_MIN`.
    fn start(&mut self, qp: &StageQp<NX, NU, NSB, NIC, N, N1>, warm: bool, cost_scale: f64) {
        let floor = if warm { WARM_START_MIN } else { IPM_START };
        let lam_floor = if warm {
            WARM_START_MIN
        } else {
            IPM_START * cost_scale
        };
        if !warm {
            self.x = [[0.0; NX]; N1];
            self.pi = [[0.0; NX]; N];
            self.sl = [[0.0; NSB]; N1];
            self.lam_sl = [[0.0; NSB]; N1];
            self.ub.lam = [[[0.0; NU]; N]; 2];
            self.rb.lam = [[[0.0; NIC]; N]; 2];
            self.xb.lam = [[[0.0; NSB]; N1]; 2];
        }
        self.x[0] = qp.x0;
        self.sl_on = [[false; NSB]; N1];
        let mut n = 0;
        for k in 0..N {
            for j in 0..NU {
                let (lo, hi) = (qp.u_lb[k][j], qp.u_ub[k][j]);
                if !warm {
                    let mut v = 0.0;
                    if v < lo {
                        v = lo;
                    }
                    if v > hi {
                        v = hi;
                    }
                    if !v.is_finite() {
                        v = 0.0;
                    }
                    self.u[k][j] = v;
                }
                self.ub.on[0][k][j] = lo > f64::NEG_INFINITY;
                self.ub.on[1][k][j] = hi < f64::INFINITY;
            }
            for j in 0..NIC {
                self.rb.on[0][k][j] = qp.d_lb[k][j] > f64::NEG_INFINITY;
                self.rb.on[1][k][j] = qp.d_ub[k][j] < f64::INFINITY;
            }
        }
        for i in 0..NSB {
            self.xb.on[0][0][i] = false;
            self.xb.on[1][0][i] = false;
        }
        for k in 1..N1 {
            for i in 0..NSB {
                let lo_on = qp.x_lb[k][i] > f64::NEG_INFINITY;
                let hi_on = qp.x_ub[k][i] < f64::INFINITY;
                self.xb.on[0][k][i] = lo_on;
                self.xb.on[1][k][i] = hi_on;
                if qp.soft[i] && (lo_on || hi_on) {
                    self.sl_on[k][i] = true;
                    self.sl[k][i] = amax(self.sl[k][i], floor);
                    self.lam_sl[k][i] = amax(self.lam_sl[k][i], lam_floor);
                    n += 1;
                } else {
                    self.sl[k][i] = 0.0;
                    self.lam_sl[k][i] = 0.0;
                }
            }
        }
        let u = self.u;
        let x = self.x;
        let sl = self.sl;
        init_sides(
            &mut self.ub,
            |k, j| (u[k][j], qp.u_lb[k][j], qp.u_ub[k][j], 0.0),
            floor,
            lam_floor,
            &mut n,
        );
        init_sides(
            &mut self.rb,
            |k, j| {
                let mut g = 0.0;
                for l in 0..NU {
                    g += qp.d[j][l] * u[k][l];
                }
                (g, qp.d_lb[k][j], qp.d_ub[k][j], 0.0)
            },
            floor,
            lam_floor,
            &mut n,
        );
        init_sides(
            &mut self.xb,
            |k, i| (x[k][qp.x_idx[i]], qp.x_lb[k][i], qp.x_ub[k][i], sl[k][i]),
            floor,
            lam_floor,
            &mut n,
        );
        self.n_ineq = n;
    }

    /// The residuals of the KKT conditions at the iterate into `rs_*`, `rd`
    /// and the sides' `rt`, and their norms.
    fn residuals(&mut self, qp: &StageQp<NX, NU, NSB, NIC, N, N1>) -> KktResiduals {
        let mut res = KktResiduals::default();
        // Gradient of the Lagrangian in u_k and x_k.
        for k in 0..N1 {
            // Q_k and R_k symmetric: Q_k x_k, R_k u_k as combinations of rows.
            let mut gx = qp.q_lin[k];
            if k > 0 {
                if self.q_diag[k] {
                    for i in 0..NX {
                        gx[i] += qp.q[k][i][i] * self.x[k][i];
                    }
                } else {
                    for j in 0..NX {
                        let f = self.x[k][j];
                        for i in 0..NX {
                            gx[i] += qp.q[k][j][i] * f;
                        }
                    }
                }
                for i in 0..NX {
                    gx[i] -= self.pi[k - 1][i];
                }
            }
            if k < N {
                let mut gu = qp.r_lin[k];
                if self.r_diag[k] {
                    for i in 0..NU {
                        gu[i] += qp.r[k][i][i] * self.u[k][i];
                    }
                } else {
                    for j in 0..NU {
                        let f = self.u[k][j];
                        for i in 0..NU {
                            gu[i] += qp.r[k][j][i] * f;
                        }
                    }
                }
                if !self.s_zero[k] {
                    for i in 0..NU {
                        gu[i] += dot(&qp.s[k][i], &self.x[k]);
                    }
                }
                if self.sparse[k] {
                    let pi = &self.pi[k];
                    sparse_t_mul_add(
                        &qp.a[k],
                        pairs(&self.a_nz[k], self.a_end[k][NX - 1]),
                        pi,
                        &mut gx,
                    );
                    sparse_t_mul_add(
                        &qp.b[k],
                        pairs(&self.b_nz[k], self.b_end[k][NX - 1]),
                        pi,
                        &mut gu,
                    );
                } else {
                    for l in 0..NX {
                        let p = self.pi[k][l];
                        for i in 0..NX {
                            gx[i] += qp.a[k][l][i] * p;
                        }
                        for i in 0..NU {
                            gu[i] += qp.b[k][l][i] * p;
                        }
                    }
                }
                if !self.s_zero[k] {
                    for i in 0..NU {
                        for j in 0..NX {
                            gx[j] += qp.s[k][i][j] * self.u[k][i];
                        }
                    }
                }
                for j in 0..NU {
                    gu[j] -= self.ub.lam[0][k][j] - self.ub.lam[1][k][j];
                }
                for j in 0..NIC {
                    let l = self.rb.lam[0][k][j] - self.rb.lam[1][k][j];
                    for i in 0..NU {
                        gu[i] -= qp.d[j][i] * l;
                    }
                }
                // Dynamics.
                if self.sparse[k] {
                    let mut v = qp.c[k];
                    sparse_mul_add(
                        &qp.a[k],
                        pairs(&self.a_nz[k], self.a_end[k][NX - 1]),
                        &self.a_end[k],
                        &self.x[k],
                        &mut v,
                    );
                    sparse_mul_add(
                        &qp.b[k],
                        pairs(&self.b_nz[k], self.b_end[k][NX - 1]),
                        &self.b_end[k],
                        &self.u[k],
                        &mut v,
                    );
                    for i in 0..NX {
                        v[i] -= self.x[k + 1][i];
                        res.dynamics = amax(res.dynamics, aabs(v[i]));
                    }
                    self.rd[k] = v;
                } else {
                    for i in 0..NX {
                        let v = qp.c[k][i] - self.x[k + 1][i]
                            + dot(&qp.a[k][i], &self.x[k])
                            + dot(&qp.b[k][i], &self.u[k]);
                        self.rd[k][i] = v;
                        res.dynamics = amax(res.dynamics, aabs(v));
                    }
                }
                for i in 0..NU {
                    res.stationarity = amax(res.stationarity, aabs(gu[i]));
                }
                self.rs_u[k] = gu;
            }
            for i in 0..NSB {
                gx[qp.x_idx[i]] -= self.xb.lam[0][k][i] - self.xb.lam[1][k][i];
                self.rs_s[k][i] = if self.sl_on[k][i] {
                    let g = qp.soft_l1[i] + 2.0 * qp.soft_l2[i] * self.sl[k][i]
                        - self.xb.lam[0][k][i]
                        - self.xb.lam[1][k][i]
                        - self.lam_sl[k][i];
                    res.stationarity = amax(res.stationarity, aabs(g));
                    let c = self.lam_sl[k][i] * self.sl[k][i];
                    res.complementarity = amax(res.complementarity, aabs(c));
                    res.mu += c;
                    res.inequality = amax(res.inequality, -self.sl[k][i]);
                    g
                } else {
                    0.0
                };
            }
            if k > 0 {
                for i in 0..NX {
                    res.stationarity = amax(res.stationarity, aabs(gx[i]));
                }
            }
            self.rs_x[k] = gx;
        }
        // Inequalities: value v, residual v - t, products.
        let (u, x, sl) = (&self.u, &self.x, &self.sl);
        side_residuals(
            &mut self.ub,
            |k, j| (u[k][j], qp.u_lb[k][j], qp.u_ub[k][j], 0.0),
            &mut res,
        );
        side_residuals(
            &mut self.rb,
            |k, j| {
                let mut g = 0.0;
                for l in 0..NU {
                    g += qp.d[j][l] * u[k][l];
                }
                (g, qp.d_lb[k][j], qp.d_ub[k][j], 0.0)
            },
            &mut res,
        );
        side_residuals(
            &mut self.xb,
            |k, i| (x[k][qp.x_idx[i]], qp.x_lb[k][i], qp.x_ub[k][i], sl[k][i]),
            &mut res,
        );
        res.mu = if self.n_ineq > 0 {
            res.mu / self.n_ineq as f64
        } else {
            0.0
        };
        res
    }

    /// Largest multiplier of an inequality.
    fn largest_multiplier(&self) -> f64 {
        let mut m: f64 = 0.0;
        for v in self.ub.lam.as_flattened().as_flattened() {
            m = amax(m, *v);
        }
        for v in self.rb.lam.as_flattened().as_flattened() {
            m = amax(m, *v);
        }
        for v in self.xb.lam.as_flattened().as_flattened() {
            m = amax(m, *v);
        }
        for v in self.lam_sl.as_flattened() {
            m = amax(m, *v);
        }
        m
    }

    /// The QP objective at the iterate.
    fn objective(&self, qp: &StageQp<NX, NU, NSB, NIC, N, N1>) -> f64 {
        let mut f = 0.0;
        for k in 0..N1 {
            for i in 0..NX {
                let mut qx = 0.0;
                for j in 0..NX {
                    qx += qp.q[k][i][j] * self.x[k][j];
                }
                f += self.x[k][i] * (0.5 * qx + qp.q_lin[k][i]);
            }
            if k < N {
                for i in 0..NU {
                    let mut v = qp.r_lin[k][i];
                    for j in 0..NU {
                        v += 0.5 * qp.r[k][i][j] * self.u[k][j];
                    }
                    for j in 0..NX {
                        v += qp.s[k][i][j] * self.x[k][j];
                    }
                    f += self.u[k][i] * v;
                }
            }
            for i in 0..NSB {
                if self.sl_on[k][i] {
                    let s = self.sl[k][i];
                    f += qp.soft_l1[i] * s + qp.soft_l2[i] * s * s;
                }
            }
        }
        f
    }

    /// The backward Riccati factorisation of the Newton system at the
    /// iterate: barrier weights into Q~_k, R~_k, then P_k, K_k and the
    /// L D L' factors of R~_k + B_k' P_{k+1} B_k. False if one is not positive definite.
    fn factor(&mut self, qp: &StageQp<NX, NU, NSB, NIC, N, N1>) -> bool {
        self.ub.invert();
        self.rb.invert();
        self.xb.invert();
        self.rp[N] = self.barrier_q(qp, N);
        for k in (0..N).rev() {
            let (a, b) = (&qp.a[k], &qp.b[k]);
            // Re = R~_k + B' P B, Ge = S_k + B' P A, m = Q~_k + A' P A (P_k's
            // first terms, only for k > 0), Re and m in their lower triangles.
            let mut re = qp.r[k];
            for j in 0..NU {
                re[j][j] += self.ub.w(0, k, j) + self.ub.w(1, k, j);
            }
            for r in 0..NIC {
                let w = self.rb.w(0, k, r) + self.rb.w(1, k, r);
                if w != 0.0 {
                    for i in 0..NU {
                        for j in 0..=i {
                            re[i][j] += w * qp.d[r][i] * qp.d[r][j];
                        }
                    }
                }
            }
            let mut ge = qp.s[k];
            if k > 0 {
                self.rp[k] = self.barrier_q(qp, k);
            }
            // P_{k+1} read, P_k written in place.
            let (lo, hi) = self.rp.split_at_mut(k + 1);
            let (p, m) = (&hi[0], &mut lo[k]);
            if self.sparse[k] {
                products_sparse(
                    p,
                    a,
                    b,
                    pairs(&self.a_nz[k], self.a_end[k][NX - 1]),
                    pairs(&self.b_nz[k], self.b_end[k][NX - 1]),
                    &mut re,
                    &mut ge,
                    k > 0,
                    m,
                );
            } else {
                products_dense(p, a, b, &mut re, &mut ge, k > 0, m);
            }
            if !ldl(&mut re) {
                return false;
            }
            // Re = L D L': Y = L^{-1} Ge, Z = D^{-1} Y, K = -L^{-T} Z (by rows).
            let mut y = ge;
            for i in 0..NU {
                for l in 0..i {
                    let f = re[i][l];
                    for j in 0..NX {
                        y[i][j] -= f * y[l][j];
                    }
                }
            }
            let mut z = y;
            for i in 0..NU {
                let dinv = re[i][i];
                for j in 0..NX {
                    z[i][j] *= dinv;
                }
            }
            let mut kk = z;
            for i in (0..NU).rev() {
                for l in i + 1..NU {
                    let f = re[l][i];
                    for j in 0..NX {
                        kk[i][j] -= f * kk[l][j];
                    }
                }
            }
            for v in kk.as_flattened_mut() {
                *v = -*v;
            }
            self.rl[k] = re;
            self.rk[k] = kk;
            if k > 0 {
                // P_k = m - Y' Z: its lower triangle by row axpys, mirrored.
                for i in 0..NX {
                    let row = &mut m[i][..=i];
                    for l in 0..NU {
                        let f = y[l][i];
                        for (r, &v) in row.iter_mut().zip(&z[l]) {
                            *r -= f * v;
                        }
                    }
                }
                for i in 0..NX {
                    for j in 0..i {
                        m[j][i] = m[i][j];
                    }
                }
            }
        }
        true
    }

    /// Finds the structural nonzeros of every A_k, B_k (exact zeros: the
    /// products skip them) and of Q_k, R_k off their diagonals, and picks
    /// per stage the index lists or the dense loops.
    fn detect_structure(&mut self, qp: &StageQp<NX, NU, NSB, NIC, N, N1>) {
        for k in 0..N {
            let nz = self.a_nz[k].as_flattened_mut();
            let mut n = 0;
            for l in 0..NX {
                for j in 0..NX {
                    if qp.a[k][l][j] != 0.0 {
                        nz[n] = [l as u16, j as u16];
                        n += 1;
                    }
                }
                self.a_end[k][l] = n;
            }
            let nz = self.b_nz[k].as_flattened_mut();
            let mut nb = 0;
            for l in 0..NX {
                for j in 0..NU {
                    if qp.b[k][l][j] != 0.0 {
                        nz[nb] = [l as u16, j as u16];
                        nb += 1;
                    }
                }
                self.b_end[k][l] = nb;
            }
            self.sparse[k] = !self.dense_only && (n + nb) * SPARSE_FILL_DEN <= NX * (NX + NU);
            self.r_diag[k] = !self.dense_only && off_diagonal_zero(&qp.r[k]);
            self.s_zero[k] = !self.dense_only && qp.s[k].as_flattened().iter().all(|&v| v == 0.0);
        }
        for k in 0..N1 {
            self.q_diag[k] = !self.dense_only && off_diagonal_zero(&qp.q[k]);
        }
    }

    /// Q~_k = Q_k + the state bounds' barrier weights on the diagonal (a
    /// soft bound's slack eliminated); stores the elimination's b and d.
    fn barrier_q(&mut self, qp: &StageQp<NX, NU, NSB, NIC, N, N1>, k: usize) -> [[f64; NX]; NX] {
        let mut q = qp.q[k];
        for i in 0..NSB {
            let wl = self.xb.w(0, k, i);
            let wu = self.xb.w(1, k, i);
            let mut w = wl + wu;
            if self.sl_on[k][i] {
                // Block [wl + wu, wl - wu; wl - wu, wl + wu + ws + 2 c2] in
                // (x[idx], s): the slack's Schur complement onto x[idx].
                let b = wl - wu;
                let sinv = 1.0 / self.sl[k][i];
                self.sl_inv[k][i] = sinv;
                let d = wl + wu + self.lam_sl[k][i] * sinv + 2.0 * qp.soft_l2[i];
                self.se_b[k][i] = b;
                self.se_d[k][i] = d;
                w -= b * b / d;
            }
            let j = qp.x_idx[i];
            q[j][j] += w;
        }
        q
    }

    /// rc = t lam (the affine-scaling predictor).
    fn set_rc_affine(&mut self) {
        fn sides<const M: usize, const K: usize>(s: &mut Sides<M, K>) {
            for side in 0..2 {
                for k in 0..K {
                    for j in 0..M {
                        s.rc[side][k][j] = s.t[side][k][j] * s.lam[side][k][j];
                    }
                }
            }
        }
        sides(&mut self.ub);
        sides(&mut self.rb);
        sides(&mut self.xb);
        for k in 0..N1 {
            for i in 0..NSB {
                self.rc_sl[k][i] = self.sl[k][i] * self.lam_sl[k][i];
            }
        }
    }

    /// rc = t lam + dt_aff dlam_aff - sigma mu (Mehrotra's corrector) on
    /// the active inequalities, from the predictor's step in store.
    fn set_rc_corrector(&mut self, sigma_mu: f64) {
        fn sides<const M: usize, const K: usize>(s: &mut Sides<M, K>, sm: f64) {
            for side in 0..2 {
                for k in 0..K {
                    for j in 0..M {
                        if s.on[side][k][j] {
                            s.rc[side][k][j] = s.t[side][k][j] * s.lam[side][k][j]
                                + s.dt[side][k][j] * s.dlam[side][k][j]
                                - sm;
                        }
                    }
                }
            }
        }
        sides(&mut self.ub, sigma_mu);
        sides(&mut self.rb, sigma_mu);
        sides(&mut self.xb, sigma_mu);
        for k in 0..N1 {
            for i in 0..NSB {
                if self.sl_on[k][i] {
                    self.rc_sl[k][i] = self.sl[k][i] * self.lam_sl[k][i]
                        + self.dsl[k][i] * self.dlam_sl[k][i]
                        - sigma_mu;
                }
            }
        }
    }

    /// The Newton step for the current `rc`, on the factorisation in store:
    /// the barrier gradients, the Riccati vector pass backward, the forward
    /// pass for (dx, du, dpi), then the steps of the slacks and multipliers.
    fn newton_step(&mut self, qp: &StageQp<NX, NU, NSB, NIC, N, N1>) {
        // Linear terms of the LQ step problem.
        let mut gx = self.rs_x;
        let mut gu = self.rs_u;
        for k in 1..N1 {
            for i in 0..NSB {
                let gl = self.xb.g(0, k, i);
                let gh = self.xb.g(1, k, i);
                let mut gz = gl - gh;
                if self.sl_on[k][i] {
                    let gs = self.rs_s[k][i] + gl + gh + self.rc_sl[k][i] * self.sl_inv[k][i];
                    self.se_g[k][i] = gs;
                    gz -= self.se_b[k][i] * gs / self.se_d[k][i];
                }
                gx[k][qp.x_idx[i]] += gz;
            }
        }
        for k in 0..N {
            for j in 0..NU {
                gu[k][j] += self.ub.g(0, k, j) - self.ub.g(1, k, j);
            }
            for r in 0..NIC {
                let g = self.rb.g(0, k, r) - self.rb.g(1, k, r);
                if g != 0.0 {
                    for i in 0..NU {
                        gu[k][i] += qp.d[r][i] * g;
                    }
                }
            }
        }
        // Backward vector pass: p_N = g_N; w = P_{k+1} b_k + p_{k+1},
        // ge = gu_k + B' w, k_k = -Re^{-1} ge, p_k = gx_k + A' w + K_k' ge.
        self.rpv[N] = gx[N];
        for k in (0..N).rev() {
            let p = &self.rp[k + 1];
            let mut w = self.rpv[k + 1];
            // P symmetric: P rd as a combination of its rows (contiguous axpys;
            // none where the dynamics hold, as after a full step).
            for j in 0..NX {
                let f = self.rd[k][j];
                if f != 0.0 {
                    for i in 0..NX {
                        w[i] += p[j][i] * f;
                    }
                }
            }
            let mut ge = gu[k];
            if self.sparse[k] {
                sparse_t_mul_add(
                    &qp.b[k],
                    pairs(&self.b_nz[k], self.b_end[k][NX - 1]),
                    &w,
                    &mut ge,
                );
            } else {
                for l in 0..NX {
                    for i in 0..NU {
                        ge[i] += qp.b[k][l][i] * w[l];
                    }
                }
            }
            let mut kv = ge;
            ldl_solve(&self.rl[k], &mut kv);
            for v in kv.iter_mut() {
                *v = -*v;
            }
            self.rkv[k] = kv;
            if k > 0 {
                let mut pv = gx[k];
                if self.sparse[k] {
                    sparse_t_mul_add(
                        &qp.a[k],
                        pairs(&self.a_nz[k], self.a_end[k][NX - 1]),
                        &w,
                        &mut pv,
                    );
                } else {
                    for l in 0..NX {
                        for i in 0..NX {
                            pv[i] += qp.a[k][l][i] * w[l];
                        }
                    }
                }
                for m in 0..NU {
                    for i in 0..NX {
                        pv[i] += self.rk[k][m][i] * ge[m];
                    }
                }
                self.rpv[k] = pv;
            }
        }
        // Forward pass: dx_0 = 0, du_k = K_k dx_k + k_k,
        // dx_{k+1} = A dx_k + B du_k + rd_k, dpi_k = P_{k+1} dx_{k+1} + p_{k+1}.
        self.dx[0] = [0.0; NX];
        for k in 0..N {
            let mut du = self.rkv[k];
            for i in 0..NU {
                du[i] += dot(&self.rk[k][i], &self.dx[k]);
            }
            let mut dxn = self.rd[k];
            if self.sparse[k] {
                sparse_mul_add(
                    &qp.a[k],
                    pairs(&self.a_nz[k], self.a_end[k][NX - 1]),
                    &self.a_end[k],
                    &self.dx[k],
                    &mut dxn,
                );
                sparse_mul_add(
                    &qp.b[k],
                    pairs(&self.b_nz[k], self.b_end[k][NX - 1]),
                    &self.b_end[k],
                    &du,
                    &mut dxn,
                );
            } else {
                for i in 0..NX {
                    dxn[i] += dot(&qp.a[k][i], &self.dx[k]) + dot(&qp.b[k][i], &du);
                }
            }
            let mut dpi = self.rpv[k + 1];
            for j in 0..NX {
                let f = dxn[j];
                for i in 0..NX {
                    dpi[i] += self.rp[k + 1][j][i] * f;
                }
            }
            self.du[k] = du;
            self.dx[k + 1] = dxn;
            self.dpi[k] = dpi;
        }
        // Slacks and multipliers.
        for k in 0..N {
            for j in 0..NU {
                let d = self.du[k][j];
                self.ub.recover(0, k, j, d);
                self.ub.recover(1, k, j, -d);
            }
            for r in 0..NIC {
                let mut d = 0.0;
                for i in 0..NU {
                    d += qp.d[r][i] * self.du[k][i];
                }
                self.rb.recover(0, k, r, d);
                self.rb.recover(1, k, r, -d);
            }
        }
        for k in 0..N1 {
            for i in 0..NSB {
                let dz = self.dx[k][qp.x_idx[i]];
                let ds = if self.sl_on[k][i] {
                    let ds = -(self.se_g[k][i] + self.se_b[k][i] * dz) / self.se_d[k][i];
                    self.dsl[k][i] = ds;
                    self.dlam_sl[k][i] =
                        -(self.rc_sl[k][i] + self.lam_sl[k][i] * ds) * self.sl_inv[k][i];
                    ds
                } else {
                    self.dsl[k][i] = 0.0;
                    self.dlam_sl[k][i] = 0.0;
                    0.0
                };
                self.xb.recover(0, k, i, dz + ds);
                self.xb.recover(1, k, i, -dz + ds);
            }
        }
    }

    /// Largest step keeping every slack and multiplier nonnegative (not capped at 1).
    fn step_to_boundary(&self) -> f64 {
        fn sides<const M: usize, const K: usize>(s: &Sides<M, K>, a: f64) -> f64 {
            let a = max_step(
                s.t.as_flattened().as_flattened(),
                s.dt.as_flattened().as_flattened(),
                a,
            );
            max_step(
                s.lam.as_flattened().as_flattened(),
                s.dlam.as_flattened().as_flattened(),
                a,
            )
        }
        let mut a = f64::INFINITY;
        a = sides(&self.ub, a);
        a = sides(&self.rb, a);
        a = sides(&self.xb, a);
        a = max_step(self.sl.as_flattened(), self.dsl.as_flattened(), a);
        a = max_step(self.lam_sl.as_flattened(), self.dlam_sl.as_flattened(), a);
        a
    }

    /// Sum of the complementarity products after a step a.
    fn products(&self, a: f64) -> f64 {
        fn sides<const M: usize, const K: usize>(s: &Sides<M, K>, a: f64) -> f64 {
            product_sum(
                s.t.as_flattened().as_flattened(),
                s.dt.as_flattened().as_flattened(),
                s.lam.as_flattened().as_flattened(),
                s.dlam.as_flattened().as_flattened(),
                a,
            )
        }
        sides(&self.ub, a)
            + sides(&self.rb, a)
            + sides(&self.xb, a)
            + product_sum(
                self.sl.as_flattened(),
                self.dsl.as_flattened(),
                self.lam_sl.as_flattened(),
                self.dlam_sl.as_flattened(),
                a,
            )
    }

    /// Moves the iterate by a times the Newton step.
    fn take_step(&mut self, a: f64) {
        fn sides<const M: usize, const K: usize>(s: &mut Sides<M, K>, a: f64) {
            step(
                s.t.as_flattened_mut().as_flattened_mut(),
                s.dt.as_flattened().as_flattened(),
                a,
            );
            step(
                s.lam.as_flattened_mut().as_flattened_mut(),
                s.dlam.as_flattened().as_flattened(),
                a,
            );
        }
        step(self.x.as_flattened_mut(), self.dx.as_flattened(), a);
        step(self.u.as_flattened_mut(), self.du.as_flattened(), a);
        step(self.pi.as_flattened_mut(), self.dpi.as_flattened(), a);
        step(self.sl.as_flattened_mut(), self.dsl.as_flattened(), a);
        step(
            self.lam_sl.as_flattened_mut(),
            self.dlam_sl.as_flattened(),
            a,
        );
        sides(&mut self.ub, a);
        sides(&mut self.rb, a);
        sides(&mut self.xb, a);
    }
}

/// Upper minus lower multipliers of one group.
fn signed<const M: usize, const K: usize>(s: &Sides<M, K>) -> [[f64; M]; K] {
    let mut out = s.lam[1];
    for k in 0..K {
        for j in 0..M {
            out[k][j] -= s.lam[0][k][j];
        }
    }
    out
}

/// Starting slacks and multipliers of one group: `val(k, j)` gives the
/// constrained quantity g, its bounds and the soft slack s; on the active
/// sides t = max(v, floor) and lam = max(lam, lam_floor) (t = 1, lam = 0 off);
/// counts the active sides into `n`.
fn init_sides<const M: usize, const K: usize>(
    s: &mut Sides<M, K>,
    val: impl Fn(usize, usize) -> (f64, f64, f64, f64),
    floor: f64,
    lam_floor: f64,
    n: &mut usize,
) {
    for k in 0..K {
        for j in 0..M {
            let (g, lo, hi, sl) = val(k, j);
            let v = [g - lo + sl, hi - g + sl];
            for side in 0..2 {
                s.dt[side][k][j] = 0.0;
                s.dlam[side][k][j] = 0.0;
                s.rc[side][k][j] = 0.0;
                s.rt[side][k][j] = 0.0;
                if s.on[side][k][j] {
                    s.t[side][k][j] = amax(v[side], floor);
                    s.lam[side][k][j] = amax(s.lam[side][k][j], lam_floor);
                    *n += 1;
                } else {
                    s.t[side][k][j] = 1.0;
                    s.lam[side][k][j] = 0.0;
                }
            }
        }
    }
}

/// The residuals v - t of one group into `rt`, its violations and products
/// into `res` (`mu` summed, not yet divided).
fn side_residuals<const M: usize, const K: usize>(
    s: &mut Sides<M, K>,
    val: impl Fn(usize, usize) -> (f64, f64, f64, f64),
    res: &mut KktResiduals,
) {
    for k in 0..K {
        for j in 0..M {
            if !(s.on[0][k][j] || s.on[1][k][j]) {
                continue;
            }
            let (g, lo, hi, sl) = val(k, j);
            let v = [g - lo + sl, hi - g + sl];
            for side in 0..2 {
                if s.on[side][k][j] {
                    s.rt[side][k][j] = v[side] - s.t[side][k][j];
                    res.inequality = amax(res.inequality, -v[side]);
                    let lam = s.lam[side][k][j];
                    res.complementarity = amax(res.complementarity, aabs(lam * v[side]));
                    res.mu += lam * s.t[side][k][j];
                }
            }
        }
    }
}
