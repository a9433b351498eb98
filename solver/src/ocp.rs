//! [`Ocp`]: every [`Solver`] seen through the sizes a caller works with
//! (states, inputs, outputs, stage parameters, bounded states, input
//! constraints, horizon), so that code that holds solvers (a controller, a
//! command) is generic over the problem without naming the solver's
//! internal sizes.

use core::mem::MaybeUninit;

use crate::model::{InputConstraints, OcpData};
use crate::options::{Options, SolveReport};
#[cfg(doc)]
use crate::{model::Model, solver::Solver};

/// A solver of an optimal control problem with `NX` states, `NU` inputs,
/// `NY` outputs, `NSP` stage parameters, `NSB` bounded states, `NIC` input
/// constraints, horizon `N` (`N1 = N + 1`) and `NYE` terminal outputs (by
/// default `NY`). Implemented by every [`Solver`]; the methods are
/// [`Solver`]'s, the constants its model's.
pub trait Ocp<
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
    const NYE: usize = NY,
>: Sized
{
    /// Set-up parameters.
    type Params: Copy;
    /// The declared name.
    const NAME: &'static str;
    /// State names.
    const STATE_NAMES: [&'static str; NX];
    /// Input names.
    const INPUT_NAMES: [&'static str; NU];
    /// Set-up parameter names.
    const PARAM_NAMES: &'static [&'static str];
    /// Per-stage parameter names.
    const STAGE_PARAM_NAMES: [&'static str; NSP];
    /// Input constraint names.
    const INPUT_CONSTRAINT_NAMES: [&'static str; NIC];
    /// The outputs: `y_i = x[OUTPUT_INDEX[i]]`.
    const OUTPUT_INDEX: [usize; NY];
    /// The bounded state components.
    const BOUNDED_STATES: [usize; NSB];
    /// The first stage at which the state bounds hold by default.
    const FIRST_BOUNDED_STAGE: usize;
    /// [`Model::STATE_OUTPUTS`].
    const STATE_OUTPUTS: bool;
    /// [`Model::PLAIN_BOUNDS`].
    const PLAIN_BOUNDS: bool;
    /// [`Model::BOUND_STAGES`].
    const BOUND_STAGES: [(usize, usize); NSB];
    /// [`Model::MIXED_ROWS`].
    const MIXED_ROWS: [bool; NSB];
    /// [`Model::STAGE_WEIGHTS`].
    const STAGE_WEIGHTS: bool;
    /// Bytes of the solver's memory.
    const BYTES: usize = core::mem::size_of::<Self>();

    /// The parameters from values in `PARAM_NAMES` order.
    fn params_from_slice(values: &[f64]) -> Option<Self::Params>;
    /// The parameters' values in `PARAM_NAMES` order into `out`.
    fn params_to_slice(p: &Self::Params, out: &mut [f64]) -> bool;
    /// The declaration's weights and bounds for `p`.
    fn ocp_data(p: &Self::Params) -> OcpData<NU, NY, NSB, NIC, NYE>;
    /// The declaration's input constraints for `p`.
    fn input_constraints(p: &Self::Params) -> InputConstraints<NU, NIC>;
    /// The declaration's default options.
    fn default_options() -> Options;
    /// One step of the prediction model.
    fn discrete(x: &[f64; NX], u: &[f64; NU], sp: &[f64; NSP], p: &Self::Params) -> [f64; NX];
    /// One step with its Jacobians ([`Model::discrete_jacobians`]).
    fn discrete_jacobians(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Self::Params,
        a: &mut [[f64; NX]; NX],
        b: &mut [[f64; NU]; NX],
    ) -> [f64; NX];

    /// The stage outputs with their Jacobians in x and u ([`Model::output`]).
    fn output(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Self::Params,
    ) -> ([f64; NY], [[f64; NX]; NY], [[f64; NU]; NY]);
    /// The terminal outputs with their Jacobian ([`Model::terminal_output`]).
    fn terminal_output(x: &[f64; NX], p: &Self::Params) -> ([f64; NYE], [[f64; NX]; NYE]);
    /// The bounded rows' values with their Jacobians in x and u
    /// ([`Model::path_constraints`]).
    #[allow(clippy::type_complexity)]
    fn path_constraints(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Self::Params,
    ) -> ([f64; NSB], [[f64; NX]; NSB], [[f64; NU]; NSB]);

    /// [`Solver::init_in`].
    fn init_in(
        slot: &mut MaybeUninit<Self>,
        params: Self::Params,
        data: OcpData<NU, NY, NSB, NIC, NYE>,
        options: Options,
    ) -> &mut Self;
    /// [`Solver::boxed_with_data`].
    #[cfg(feature = "alloc")]
    fn boxed_with_data(
        params: Self::Params,
        data: OcpData<NU, NY, NSB, NIC, NYE>,
        options: Options,
    ) -> alloc::boxed::Box<Self>;
    /// [`Solver::solve`].
    fn solve(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
    ) -> SolveReport;
    /// [`Solver::inputs`].
    fn inputs(&self) -> &[[f64; NU]; N];
    /// [`Solver::states`].
    fn states(&self) -> &[[f64; NX]; N1];
    /// [`Solver::slacks`].
    fn slacks(&self) -> &[[f64; NSB]; N1];
    /// [`Solver::input_multipliers`].
    fn input_multipliers(&self) -> &[[f64; NU]; N];
    /// [`Solver::state_bound_multipliers`].
    fn state_bound_multipliers(&self) -> &[[f64; NSB]; N1];
    /// [`Solver::input_constraint_multipliers`].
    fn input_constraint_multipliers(&self) -> &[[f64; NIC]; N];
    /// [`Solver::data`].
    fn data(&self) -> &OcpData<NU, NY, NSB, NIC, NYE>;
    /// [`Solver::set_data`].
    fn set_data(&mut self, data: OcpData<NU, NY, NSB, NIC, NYE>);
    /// [`Solver::set_input_reference`].
    fn set_input_reference(&mut self, u_ref: [f64; NU]);
    /// [`Solver::set_stage_weights`].
    fn set_stage_weights(
        &mut self,
        k: usize,
        q: &[f64; NY],
        r: &[f64; NU],
        u_ref: &[f64; NU],
    ) -> bool;
    /// [`Solver::stage_weights`].
    fn stage_weights(&self, k: usize) -> Option<([f64; NY], [f64; NU], [f64; NU])>;
    /// [`Solver::set_terminal_reference`].
    fn set_terminal_reference(&mut self, reference: &[f64; NYE]) -> bool;
    /// [`Solver::terminal_reference`].
    fn terminal_reference(&self) -> Option<&[f64; NYE]>;
    /// [`Solver::options`].
    fn options(&self) -> &Options;
    /// [`Solver::set_options`].
    fn set_options(&mut self, options: Options);
    /// [`Solver::set_initial_guess`].
    fn set_initial_guess(&mut self, u: &[[f64; NU]; N]);
    /// [`Solver::reset`].
    fn reset(&mut self);
    /// [`Solver::working_set_size`].
    fn working_set_size(&self) -> usize;
    /// [`Solver::condensed_qp`], its arrays flattened row-major (`nv`
    /// variables, `nr` rows).
    fn condensed_qp_flat(&mut self) -> FlatQp<'_>;
}

/// The condensed QP of [`Solver::condensed_qp`] with its matrices as
/// row-major slices: `h` is `nv x nv`, `rows` is `nr x nv`.
#[derive(Clone, Copy, Debug)]
pub struct FlatQp<'a> {
    /// Variables.
    pub nv: usize,
    /// Rows.
    pub nr: usize,
    /// Hessian.
    pub h: &'a [f64],
    /// Linear term.
    pub g: &'a [f64],
    /// Lower bounds of the increments.
    pub du_lb: &'a [f64],
    /// Upper bounds of the increments.
    pub du_ub: &'a [f64],
    /// Rows.
    pub rows: &'a [f64],
    /// Row lower bounds.
    pub row_lb: &'a [f64],
    /// Row upper bounds.
    pub row_ub: &'a [f64],
    /// Whether a row belongs to the problem.
    pub row_enabled: &'a [bool],
    /// Whether a row has a slack.
    pub row_soft: &'a [bool],
    /// Linear slack penalty per row.
    pub slack_l1: &'a [f64],
    /// Quadratic slack penalty per row.
    pub slack_l2: &'a [f64],
    /// Solution of the last QP: increments.
    pub du: &'a [f64],
    /// Solution of the last QP: slacks.
    pub slack: &'a [f64],
    /// Objective of the last QP at its solution.
    pub objective: f64,
}

impl_solver! {
    trait Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1, NYE>;

    type Params = M::Params;
    const NAME: &'static str = M::NAME;
    const STATE_NAMES: [&'static str; NX] = M::STATE_NAMES;
    const INPUT_NAMES: [&'static str; NU] = M::INPUT_NAMES;
    const PARAM_NAMES: &'static [&'static str] = M::PARAM_NAMES;
    const STAGE_PARAM_NAMES: [&'static str; NSP] = M::STAGE_PARAM_NAMES;
    const INPUT_CONSTRAINT_NAMES: [&'static str; NIC] = M::INPUT_CONSTRAINT_NAMES;
    const OUTPUT_INDEX: [usize; NY] = M::OUTPUT_INDEX;
    const BOUNDED_STATES: [usize; NSB] = M::BOUNDED_STATES;
    const FIRST_BOUNDED_STAGE: usize = M::FIRST_BOUNDED_STAGE;
    const STATE_OUTPUTS: bool = M::STATE_OUTPUTS;
    const PLAIN_BOUNDS: bool = M::PLAIN_BOUNDS;
    const BOUND_STAGES: [(usize, usize); NSB] = M::BOUND_STAGES;
    const MIXED_ROWS: [bool; NSB] = M::MIXED_ROWS;
    const STAGE_WEIGHTS: bool = M::STAGE_WEIGHTS;

    fn params_from_slice(values: &[f64]) -> Option<M::Params> {
        M::params_from_slice(values)
    }

    fn params_to_slice(p: &M::Params, out: &mut [f64]) -> bool {
        M::params_to_slice(p, out)
    }

    fn ocp_data(p: &M::Params) -> OcpData<NU, NY, NSB, NIC, NYE> {
        M::ocp_data(p)
    }

    fn input_constraints(p: &M::Params) -> InputConstraints<NU, NIC> {
        M::input_constraints(p)
    }

    fn default_options() -> Options {
        Self::default_options()
    }

    fn discrete(x: &[f64; NX], u: &[f64; NU], sp: &[f64; NSP], p: &M::Params) -> [f64; NX] {
        M::discrete(x, u, sp, p)
    }

    fn discrete_jacobians(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &M::Params,
        a: &mut [[f64; NX]; NX],
        b: &mut [[f64; NU]; NX],
    ) -> [f64; NX] {
        M::discrete_jacobians(x, u, sp, p, a, b)
    }

    fn output(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &M::Params,
    ) -> ([f64; NY], [[f64; NX]; NY], [[f64; NU]; NY]) {
        let mut jac = [[0.0; NZ]; NY];
        let y = M::output(x, u, sp, p, &mut jac);
        let jx = core::array::from_fn(|i| core::array::from_fn(|c| jac[i][c]));
        let ju = core::array::from_fn(|i| core::array::from_fn(|c| jac[i][NX + c]));
        (y, jx, ju)
    }

    fn terminal_output(x: &[f64; NX], p: &M::Params) -> ([f64; NYE], [[f64; NX]; NYE]) {
        let mut jac = [[0.0; NZ]; NYE];
        let y = M::terminal_output(x, p, &mut jac);
        (y, core::array::from_fn(|i| core::array::from_fn(|c| jac[i][c])))
    }

    fn path_constraints(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &M::Params,
    ) -> ([f64; NSB], [[f64; NX]; NSB], [[f64; NU]; NSB]) {
        let mut jac = [[0.0; NZ]; NSB];
        let c = M::path_constraints(x, u, sp, p, &mut jac);
        let jx = core::array::from_fn(|i| core::array::from_fn(|c| jac[i][c]));
        let ju = core::array::from_fn(|i| core::array::from_fn(|c| jac[i][NX + c]));
        (c, jx, ju)
    }

    fn init_in(
        slot: &mut MaybeUninit<Self>,
        params: M::Params,
        data: OcpData<NU, NY, NSB, NIC, NYE>,
        options: Options,
    ) -> &mut Self {
        Self::init_in(slot, params, data, options)
    }

    #[cfg(feature = "alloc")]
    fn boxed_with_data(
        params: M::Params,
        data: OcpData<NU, NY, NSB, NIC, NYE>,
        options: Options,
    ) -> alloc::boxed::Box<Self> {
        Self::boxed_with_data(params, data, options)
    }

    #[inline]
    fn solve(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
    ) -> SolveReport {
        Self::solve(self, x0, reference, stage)
    }

    fn inputs(&self) -> &[[f64; NU]; N] {
        Self::inputs(self)
    }

    fn states(&self) -> &[[f64; NX]; N1] {
        Self::states(self)
    }

    fn slacks(&self) -> &[[f64; NSB]; N1] {
        Self::slacks(self)
    }

    fn input_multipliers(&self) -> &[[f64; NU]; N] {
        Self::input_multipliers(self)
    }

    fn state_bound_multipliers(&self) -> &[[f64; NSB]; N1] {
        Self::state_bound_multipliers(self)
    }

    fn input_constraint_multipliers(&self) -> &[[f64; NIC]; N] {
        Self::input_constraint_multipliers(self)
    }

    fn data(&self) -> &OcpData<NU, NY, NSB, NIC, NYE> {
        Self::data(self)
    }

    fn set_data(&mut self, data: OcpData<NU, NY, NSB, NIC, NYE>) {
        Self::set_data(self, data)
    }

    fn set_input_reference(&mut self, u_ref: [f64; NU]) {
        Self::set_input_reference(self, u_ref)
    }

    fn set_stage_weights(&mut self, k: usize, q: &[f64; NY], r: &[f64; NU], u_ref: &[f64; NU]) -> bool {
        Self::set_stage_weights(self, k, q, r, u_ref)
    }

    fn stage_weights(&self, k: usize) -> Option<([f64; NY], [f64; NU], [f64; NU])> {
        Self::stage_weights(self, k)
    }

    fn set_terminal_reference(&mut self, reference: &[f64; NYE]) -> bool {
        Self::set_terminal_reference(self, reference)
    }

    fn terminal_reference(&self) -> Option<&[f64; NYE]> {
        Self::terminal_reference(self)
    }

    fn options(&self) -> &Options {
        Self::options(self)
    }

    fn set_options(&mut self, options: Options) {
        Self::set_options(self, options)
    }

    fn set_initial_guess(&mut self, u: &[[f64; NU]; N]) {
        Self::set_initial_guess(self, u)
    }

    fn reset(&mut self) {
        Self::reset(self)
    }

    fn working_set_size(&self) -> usize {
        Self::working_set_size(self)
    }

    fn condensed_qp_flat(&mut self) -> FlatQp<'_> {
        let q = self.condensed_qp();
        FlatQp {
            nv: NV,
            nr: NR,
            h: q.h.as_flattened(),
            g: q.g,
            du_lb: q.du_lb,
            du_ub: q.du_ub,
            rows: q.rows.as_flattened(),
            row_lb: q.row_lb,
            row_ub: q.row_ub,
            row_enabled: q.row_enabled,
            row_soft: q.row_soft,
            slack_l1: q.slack_l1,
            slack_l2: q.slack_l2,
            du: q.du,
            slack: q.slack,
            objective: q.objective,
        }
    }
}
