//! The solver's workspace: its state on fixed-size arrays, construction
//! and what a caller reads back.

use crate::condensed::CondensedQp;
use crate::model::{InputConstraints, Model, OcpData};
use crate::options::Options;
use crate::qp::Kind;
use crate::state::WarmStart;
use core::marker::PhantomData;
use core::mem::MaybeUninit;

/// The solver of a problem `M` at its sizes (name it with [`crate::solver_type!`]):
/// all workspace in fixed-size arrays, `size_of::<Self>()` bytes, set up
/// in place by [`Self::init_in`] or, with the `alloc` feature, on the heap
/// by `Self::boxed`. `Clone` copies the whole state (warm start, working
/// set, factors): a snapshot to solve one problem two ways from the same start.
/// `#[repr(C)]`, as its parts: its bytes follow from the sizes ([`crate::solver_bytes`]).
#[derive(Clone)]
#[repr(C)]
pub struct Solver<
    M: Model<NX, NU, NY, NSP, NSB, NIC, NZ, NYE>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
    const NZ: usize,
    const NV: usize,
    const NRB: usize,
    const NRI: usize,
    const NR: usize,
    const NCON: usize,
    const NACT: usize,
    const NLDL: usize,
    const HINV_N: usize,
    const NAM: usize,
    const NAP: usize,
    const NYS: usize,
    const NCS: usize,
    const NWS: usize,
    const NYE: usize,
    const NYT: usize,
> {
    pub(crate) model: PhantomData<M>,
    /// The set-up parameters.
    pub(crate) params: M::Params,
    /// Weights, bounds and penalties.
    pub(crate) data: OcpData<NU, NY, NSB, NIC, NYE>,
    /// The options.
    pub(crate) opts: Options,
    /// Per-stage weights (`Model::STAGE_WEIGHTS`, `NWS = N + 1`, else 0):
    /// Q_k (P at k = N), R_k and u_ref,k; and the terminal reference.
    pub(crate) sw: StageWeights<NY, NU, NWS, NYE, NYT>,
    // --- the iterate ---
    /// Inputs u_0 .. u_{N-1}.
    pub(crate) u: [[f64; NU]; N],
    /// States x_0 .. x_N along `u`.
    pub(crate) x: [[f64; NX]; N1],
    /// Slacks of the bounded states.
    pub(crate) slack: [[f64; NSB]; N1],
    /// Signed multipliers of the input bounds.
    pub(crate) lam_u: [[f64; NU]; N],
    /// Signed multipliers of the state bounds.
    pub(crate) lam_x: [[f64; NSB]; N1],
    /// Signed multipliers of the input constraints.
    pub(crate) lam_ic: [[f64; NIC]; N],
    /// The line search's trial inputs and states.
    pub(crate) ut: [[f64; NU]; N],
    /// States along `ut`.
    pub(crate) xt: [[f64; NX]; N1],
    /// The caller's initial guess of the inputs.
    pub(crate) guess: [[f64; NU]; N],
    /// Where the next solve starts: `u` shifted (a solution), `guess` or
    /// the reference inputs.
    pub(crate) start: WarmStart,
    /// Merit of the step the last line search accepted (NaN if it took the
    /// full step without evaluating it).
    pub(crate) ls_merit: f64,
    /// The merits of this solve's last iterates (the nonmonotone line search).
    pub(crate) merits: crate::globalisation::MeritMemory,
    // --- the input constraints: rows D, offsets e (from `params`) ---
    /// Rows, offsets and declared bounds.
    pub(crate) ic: InputConstraints<NU, NIC>,
    /// One of them is on (a finite bound).
    pub(crate) ic_on: bool,
    /// Which are on.
    pub(crate) ic_row_on: [bool; NIC],
    // --- the parts of the method, each with its own state ---
    /// The linearisation: Jacobians, sensitivities, condensed Hessian and gradient.
    pub(crate) lin:
        crate::condensing::Linearisation<NX, NU, NY, NSB, N, N1, NZ, NV, NYS, NCS, NYE, NYT>,
    /// The constant-A path's tables and what its factor was built from.
    pub(crate) acf: crate::condensing::ConstantA<NX, NU, NAM, NAP>,
    /// The factor of the condensed Hessian, and H^{-1} of a linear model.
    pub(crate) hfac: crate::condensing::HessianFactor<NV, HINV_N>,
    /// The exact Hessian's second-order terms and their projection.
    pub(crate) exact: crate::regularisation::ExactHessian<NZ, N>,
    /// The working-set augmentation the factored Hessian carries.
    pub(crate) aug: crate::regularisation::Augmentation<NACT>,
    /// The Levenberg-Marquardt damping.
    pub(crate) lm: crate::regularisation::Damping,
    /// The condensed QP and its solution.
    pub(crate) qp: crate::qp::QpData<NV, NR, NCON>,
    /// The QP's transformed constraint normals.
    pub(crate) normals: crate::qp::NormalCache<NV, NR>,
    /// The QP's working set and its Gram factor.
    pub(crate) ws: crate::qp::WorkingSet<NACT, NCON, NLDL>,
    /// The face hot start's reduced factor and rows.
    pub(crate) face: crate::face::FaceCache<NV, NRB>,
    /// The Anderson acceleration's history.
    pub(crate) aa: crate::anderson::Anderson<NU, N, NV>,
    // --- work vectors ---
    /// Work: one increment vector.
    pub(crate) work_v: [f64; NV],
    /// Work: one value per working-set member.
    pub(crate) work_a: [f64; NACT],
    /// Work: one value per working-set member.
    pub(crate) work_p: [f64; NACT],
}

/// The cost's run-time data besides `OcpData`: the weights of every stage,
/// for a model with `Model::STAGE_WEIGHTS`, and the terminal reference of
/// a model with `NYE != NY` terminal outputs.
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct StageWeights<
    const NY: usize,
    const NU: usize,
    const NWS: usize,
    const NYE: usize,
    const NYT: usize,
> {
    /// Output weights Q_k (k < N) and P (k = N, when `NYE == NY`).
    pub(crate) q: [[f64; NY]; NWS],
    /// Input weights R_k (k < N; the entry of N unused).
    pub(crate) r: [[f64; NU]; NWS],
    /// Input references u_ref,k.
    pub(crate) u_ref: [[f64; NU]; NWS],
    /// The terminal reference r_N (outputs that are expressions, `NYT = 1`;
    /// used when `NYE != NY`, else row N of the solve's reference).
    pub(crate) tref: [[f64; NYE]; NYT],
}

impl<const NY: usize, const NU: usize, const NWS: usize, const NYE: usize, const NYT: usize>
    StageWeights<NY, NU, NWS, NYE, NYT>
{
    /// Every stage's weights from `data`'s.
    pub(crate) fn fill<const NSB: usize, const NIC: usize>(
        &mut self,
        data: &OcpData<NU, NY, NSB, NIC, NYE>,
    ) {
        for k in 0..NWS {
            self.q[k] = if k + 1 < NWS {
                data.q
            } else {
                core::array::from_fn(|i| if NYE == NY { data.p_term[i] } else { 0.0 })
            };
            self.r[k] = data.r;
            self.u_ref[k] = data.u_ref;
        }
    }

    /// The weight of terminal output `i`: P_i (per stage, `q[N]`, when the
    /// stage weights are kept and `NYE == NY`).
    #[inline]
    pub(crate) fn terminal_weight<const NSB: usize, const NIC: usize>(
        &self,
        data: &OcpData<NU, NY, NSB, NIC, NYE>,
        i: usize,
    ) -> f64 {
        if NWS > 0 && NYE == NY {
            self.q[NWS - 1][i]
        } else {
            data.p_term[i]
        }
    }

    /// Entry `i` of the terminal reference r_N: row N of the solve's
    /// `reference` when `NYE == NY`, else `tref`.
    #[inline]
    pub(crate) fn terminal_reference<const N1: usize>(
        &self,
        reference: &[[f64; NY]; N1],
        i: usize,
    ) -> f64 {
        if NYE == NY {
            reference[N1 - 1][i]
        } else {
            self.tref[0][i]
        }
    }
}

impl_solver! {
    /// The problem takes the constant-A path (see [`crate::constant_a_tables`]).
    pub(crate) const ACF: bool = crate::constant_a_tables(
        M::A_CONSTANT,
        M::B_CONSTANT,
        M::STATE_OUTPUTS,
        M::STAGE_WEIGHTS,
        NSB,
        NX,
    );

    /// A linear model: A and B constant and the outputs states, so that the
    /// condensed Hessian does not depend on the iterate.
    pub(crate) const LINEAR: bool =
        crate::linear_path(M::A_CONSTANT, M::B_CONSTANT, M::STATE_OUTPUTS, M::PLAIN_BOUNDS);

    /// The constraint ids before the input-constraint rows (all of them when none is on).
    pub(crate) const NCON_SB: usize = 2 * NV + 2 * NRB;

    /// The output weight of output `i` at stage `k` (Q, P at `k = N`; per
    /// stage with `Model::STAGE_WEIGHTS`).
    #[inline]
    pub(crate) fn wq(&self, k: usize, i: usize) -> f64 {
        if M::STAGE_WEIGHTS {
            self.sw.q[k][i]
        } else if k < N {
            self.data.q[i]
        } else {
            self.data.p_term[i]
        }
    }

    /// The input weight of input `i` at stage `k`.
    #[inline]
    pub(crate) fn wr(&self, k: usize, i: usize) -> f64 {
        if M::STAGE_WEIGHTS {
            self.sw.r[k][i]
        } else {
            self.data.r[i]
        }
    }

    /// The input reference of input `i` at stage `k`.
    #[inline]
    pub(crate) fn wu(&self, k: usize, i: usize) -> f64 {
        if M::STAGE_WEIGHTS {
            self.sw.u_ref[k][i]
        } else {
            self.data.u_ref[i]
        }
    }

    /// The value of bounded row `i` at stage `k` of the current iterate:
    /// `x_k[BOUNDED_STATES[i]]`, or the path constraint's `c_i(x_k)`.
    #[inline]
    pub(crate) fn bound_value(&self, k: usize, i: usize) -> f64 {
        if M::PLAIN_BOUNDS {
            self.x[k][M::BOUNDED_STATES[i]]
        } else {
            self.lin.cv[k][i]
        }
    }

    /// Whether bounded row `i` holds at stage `k` (`first` the data's
    /// `first_bounded_stage`; path constraints also by `BOUND_STAGES`, a
    /// mixed row, `Model::MIXED_ROWS`, by them alone).
    #[inline]
    pub(crate) fn bound_on(k: usize, i: usize, first: usize) -> bool {
        if M::PLAIN_BOUNDS {
            return k >= first;
        }
        let (a, b) = M::BOUND_STAGES[i];
        (k >= first || M::MIXED_ROWS[i]) && k >= a.min(N) && k <= b.min(N)
    }

    /// Some bounded row depends on the inputs (`Model::MIXED_ROWS`): rows
    /// of stage k reach u_k's columns, and hold from stage 0.
    pub(crate) const MIXED: bool = {
        let mut any = false;
        let mut i = 0;
        while i < NSB {
            any |= M::MIXED_ROWS[i];
            i += 1;
        }
        any && !M::PLAIN_BOUNDS
    };

    /// The first stage at which a bounded row can hold: 0 with mixed rows,
    /// else the data's `first_bounded_stage`.
    #[inline]
    pub(crate) fn first_row_stage(first: usize) -> usize {
        if Self::MIXED {
            0
        } else {
            first
        }
    }

    /// The derived sizes agree with the problem's (a compile-time check of
    /// the const parameters; [`crate::solver_type!`] computes them so).
    const SIZES: () = assert!(
        N1 == N + 1
            && NZ == NX + NU
            && NV == N * NU
            && NRB == NSB * (N + 1)
            && NRI == NIC * N
            && NR == NRB + NRI
            && NCON == 2 * NV + 2 * NRB + 2 * NRI
            && NACT == NV + NRB
            && NLDL == NACT * (NACT + 1) / 2
            && HINV_N == if Self::LINEAR { NV } else { 0 }
            && NAM == if Self::ACF { N * (N + 1) / 2 } else { 0 }
            && NAP == if Self::ACF { N } else { 0 }
            && NYS == if M::STATE_OUTPUTS { 0 } else { N }
            && NCS == if M::PLAIN_BOUNDS { 0 } else { N + 1 }
            && NWS == if M::STAGE_WEIGHTS { N + 1 } else { 0 }
            && NYT == if M::STATE_OUTPUTS { 0 } else { 1 }
            && (NYE == NY || !M::STATE_OUTPUTS),
        "dnmpc-solver: the derived sizes do not match the problem (use solver_type!)"
    );

    /// The declaration's default options ([`Options::for_declaration`]).
    pub const fn default_options() -> Options {
        let mut o = Options::for_declaration(M::HESSIAN_EXACT, M::EXACT_HESSIAN_AFTER, Self::ACF);
        o.lifted_iterations = M::LIFTED_ITERATIONS;
        o.soft_rows_after = M::SOFT_ROWS_AFTER;
        if let Some(m) = M::ANDERSON_DEPTH {
            o.anderson_depth = m;
        }
        o
    }

    /// A solver for the OCP data generated from `params` (`ocp_data(&params)`).
    pub fn new(params: M::Params, options: Options) -> Self {
        let data = M::ocp_data(&params);
        Self::with_data(params, data, options)
    }

    /// A solver with user-supplied OCP data (e.g. soft bounds made hard),
    /// returned by value: for a large problem see [`Self::init_in`] and,
    /// with the `alloc` feature, `Self::boxed_with_data`.
    pub fn with_data(params: M::Params, data: OcpData<NU, NY, NSB, NIC, NYE>, options: Options) -> Self {
        let mut slot = MaybeUninit::uninit();
        Self::init_in(&mut slot, params, data, options);
        // SAFETY: `init_in` initialised every field.
        unsafe { slot.assume_init() }
    }

    /// Sets up a solver in storage the caller owns (a `static`, see
    /// [`crate::Storage`], a stack slot or a heap block of
    /// `size_of::<Self>()` bytes) and returns it there; nothing is copied
    /// through the stack.
    pub fn init_in(
        slot: &mut MaybeUninit<Self>,
        params: M::Params,
        data: OcpData<NU, NY, NSB, NIC, NYE>,
        options: Options,
    ) -> &mut Self {
        #[allow(clippy::let_unit_value)]
        let () = Self::SIZES;
        let p = slot.as_mut_ptr();
        // SAFETY: every field other than the four written here is plain data
        // (`f64`, `usize`, `bool`, `i8`, the `#[repr(u8)]` states of `state`
        // with a variant at 0, arrays of them, `PhantomData`) whose all-zero
        // bit pattern is a valid value, so after the zero fill and the writes
        // the whole value is initialised.
        let s = unsafe {
            p.write_bytes(0, 1);
            (&raw mut (*p).params).write(params);
            (&raw mut (*p).data).write(data);
            (&raw mut (*p).opts).write(options);
            (&raw mut (*p).ic).write(M::input_constraints(&params));
            slot.assume_init_mut()
        };
        s.ls_merit = f64::NAN;
        s.hfac.state.hessian_changed();
        s.sw.fill(&data);
        s.write_input_rows();
        s.prepare_constant();
        s
    }

    /// [`Self::new`] on the heap: the memory is allocated once, here.
    #[cfg(feature = "alloc")]
    pub fn boxed(params: M::Params, options: Options) -> alloc::boxed::Box<Self> {
        Self::boxed_with_data(params, M::ocp_data(&params), options)
    }

    /// [`Self::with_data`] on the heap: the memory is allocated once, here.
    #[cfg(feature = "alloc")]
    pub fn boxed_with_data(
        params: M::Params,
        data: OcpData<NU, NY, NSB, NIC, NYE>,
        options: Options,
    ) -> alloc::boxed::Box<Self> {
        let mut b = alloc::boxed::Box::<Self>::new_uninit();
        Self::init_in(&mut b, params, data, options);
        // SAFETY: `init_in` initialised every field.
        unsafe { b.assume_init() }
    }

    /// A copy of the whole state (warm start, working set, factors) on the
    /// heap, without a temporary on the stack.
    #[cfg(feature = "alloc")]
    pub fn clone_boxed(&self) -> alloc::boxed::Box<Self> {
        let mut b = alloc::boxed::Box::<Self>::new_uninit();
        // SAFETY: every field is `Copy` plain data (`M::Params: Copy`), so a
        // bitwise copy is a valid clone.
        unsafe {
            core::ptr::copy_nonoverlapping(self as *const Self, b.as_mut_ptr(), 1);
            b.assume_init()
        }
    }

    /// Replace the OCP data (weights, bounds); recomputes what depends on them.
    pub fn set_data(&mut self, data: OcpData<NU, NY, NSB, NIC, NYE>) {
        self.data = data;
        self.sw.fill(&data);
        self.prepare_constant();
    }

    /// Sets the input reference `u_ref` of every stage (as [`Self::set_data`]
    /// with only `u_ref` changed, per-stage references included), from the
    /// next solve on. `u_ref` enters the gradient only, which each solve forms
    /// afresh, so the Hessian's factor and the constant-A tables are kept:
    /// no set-up is redone (offset-free tracking's per-step update).
    pub fn set_input_reference(&mut self, u_ref: [f64; NU]) {
        self.data.u_ref = u_ref;
        for r in self.sw.u_ref.iter_mut() {
            *r = u_ref;
        }
    }

    /// Sets the weights of stage `k` (`Model::STAGE_WEIGHTS` only; the
    /// declaration's `stage_weights: true`): the output weights `q` (at
    /// `k = N` the terminal weight P), and for `k < N` the input weights `r`
    /// and reference `u_ref`. Takes effect at the next solve, without
    /// re-creating the solver; `set_data` resets every stage to its data.
    /// `false` (nothing changed) for `k > N`, a weight that is negative or
    /// not finite, or a model without per-stage weights.
    /// With `NYE != NY` terminal outputs, P is `OcpData::p_term` only
    /// (`set_data`) and `k = N` is `false`.
    pub fn set_stage_weights(&mut self, k: usize, q: &[f64; NY], r: &[f64; NU], u_ref: &[f64; NU]) -> bool {
        let ok = |v: &[f64]| v.iter().all(|w| w.is_finite() && *w >= 0.0);
        if !M::STAGE_WEIGHTS
            || k > N
            || (k == N && NYE != NY)
            || !ok(q)
            || !ok(r)
            || !u_ref.iter().all(|v| v.is_finite())
        {
            return false;
        }
        self.sw.q[k] = *q;
        if k < N {
            self.sw.r[k] = *r;
            self.sw.u_ref[k] = *u_ref;
        }
        self.prepare_constant();
        true
    }

    /// The weights of stage `k` (`q`, `r`, `u_ref`; at `k = N` the terminal
    /// weight and the data's `r`, `u_ref`); `None` for `k > N`, and for
    /// `k = N` with `NYE != NY` terminal outputs (P is `data().p_term`).
    pub fn stage_weights(&self, k: usize) -> Option<([f64; NY], [f64; NU], [f64; NU])> {
        if k > N || (k == N && NYE != NY) {
            return None;
        }
        let kr = if k < N { k } else { N - 1 };
        Some((
            core::array::from_fn(|i| self.wq(k, i)),
            core::array::from_fn(|i| if k < N { self.wr(kr, i) } else { self.data.r[i] }),
            core::array::from_fn(|i| if k < N { self.wu(kr, i) } else { self.data.u_ref[i] }),
        ))
    }

    /// Sets the terminal reference `r_N` of a model with `NYE != NY`
    /// terminal outputs (acados' `set(N, "yref", ..)`): it holds for every
    /// solve until set again (zero at set-up), and row `N` of the solve's
    /// `reference` is unused. `false` (nothing changed) for a model with
    /// `NYE == NY`, whose `r_N` is that row, or an entry that is not finite.
    pub fn set_terminal_reference(&mut self, reference: &[f64; NYE]) -> bool {
        if NYE == NY || NYT == 0 || !reference.iter().all(|v| v.is_finite()) {
            return false;
        }
        self.sw.tref[0] = *reference;
        true
    }

    /// The terminal reference of a model with `NYE != NY` terminal outputs
    /// ([`Self::set_terminal_reference`]); `None` when `NYE == NY`.
    pub fn terminal_reference(&self) -> Option<&[f64; NYE]> {
        if NYE == NY {
            None
        } else {
            self.sw.tref.first()
        }
    }

    /// Replace the options.
    pub fn set_options(&mut self, options: Options) {
        self.opts = options;
    }

    /// The OCP data in use.
    pub fn data(&self) -> &OcpData<NU, NY, NSB, NIC, NYE> {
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
    pub fn states(&self) -> &[[f64; NX]; N1] {
        &self.x
    }

    /// Slacks s_k of the bounded states (0 for hard bounds and unbounded stages).
    pub fn slacks(&self) -> &[[f64; NSB]; N1] {
        &self.slack
    }

    /// Signed multipliers of the input bounds (positive: upper bound active,
    /// negative: lower bound active; CasADi's convention).
    pub fn input_multipliers(&self) -> &[[f64; NU]; N] {
        &self.lam_u
    }

    /// Signed multipliers of the state bounds (positive: upper, negative: lower).
    pub fn state_bound_multipliers(&self) -> &[[f64; NSB]; N1] {
        &self.lam_x
    }

    /// Signed multipliers of the input constraints per stage (positive: upper
    /// bound active, negative: lower).
    pub fn input_constraint_multipliers(&self) -> &[[f64; NIC]; N] {
        &self.lam_ic
    }

    /// The input constraints' rows, offsets and declared bounds (from `params`).
    pub fn input_constraints(&self) -> &InputConstraints<NU, NIC> {
        &self.ic
    }

    /// Initial guess of the inputs for the next solve (replaces the warm start once).
    pub fn set_initial_guess(&mut self, u: &[[f64; NU]; N]) {
        self.guess = *u;
        self.start = WarmStart::Guess;
    }

    /// Forget the previous solution, the working set and any initial guess.
    pub fn reset(&mut self) {
        self.start = WarmStart::Cold;
        self.clear_working_set();
    }

    /// Number of constraints in the QP working set (for tests and diagnostics).
    pub fn working_set_size(&self) -> usize {
        self.ws.len
    }

    /// The condensed QP (see `CondensedQp`). The general path does not form
    /// the Hessian to solve it: it is formed here from the factor in store,
    /// H = L' D L - damping I, in O(NV^3).
    pub fn condensed_qp(&mut self) -> CondensedQp<'_, NV, NR> {
        if !self.lin.h_formed && self.hfac.state.is_usable() {
            self.hessian_from_factor();
        }
        CondensedQp {
            h: &self.lin.h,
            g: &self.qp.g,
            du_lb: &self.qp.du_lb,
            du_ub: &self.qp.du_ub,
            rows: &self.qp.rows,
            row_lb: &self.qp.row_lb,
            row_ub: &self.qp.row_ub,
            row_enabled: &self.qp.row_on,
            row_soft: &self.qp.row_soft,
            slack_l1: &self.qp.c1,
            slack_l2: &self.qp.c2,
            du: &self.qp.du,
            slack: &self.qp.slack,
            objective: self.qp.obj,
        }
    }

    pub(crate) fn clear_working_set(&mut self) {
        for p in 0..self.ws.len {
            let id = self.ws.id[p];
            if id < NCON {
                self.ws.member[id] = false;
            }
        }
        self.ws.len = 0;
    }

    pub(crate) fn data_is_valid(&self) -> bool {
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
    pub(crate) fn shift(&mut self) {
        for k in 0..N - 1 {
            self.u[k] = self.u[k + 1];
        }
        let first = self.data.first_bounded_stage;
        // Clear all flags first: a shifted id may equal an old one not yet visited.
        for p in 0..self.ws.len {
            let id = self.ws.id[p];
            if id < NCON {
                self.ws.member[id] = false;
            }
        }
        let mut n = 0;
        for p in 0..self.ws.len {
            let id = self.ws.id[p];
            let (kind, idx, _) = Self::con_info(id);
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
                if nid < NCON && !self.ws.member[nid] {
                    self.ws.id[n] = nid;
                    self.ws.soft[n] = self.ws.soft[p];
                    self.ws.member[nid] = true;
                    n += 1;
                }
            }
        }
        self.ws.len = n;
    }
}
