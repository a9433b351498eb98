//! What the solver needs of a problem: the [`Model`] a generated module
//! implements, and the problem data ([`OcpData`], [`InputConstraints`]).

/// The binding between a generated module and the solver: the problem's
/// constants and its straight-line functions, sized by the const parameters
/// (states `NX`, inputs `NU`, outputs `NY`, stage parameters `NSP`, bounded
/// states `NSB`, input constraints `NIC`, `NZ = NX + NU`, and terminal
/// outputs `NYE`, by default `NY`).
///
/// Every generated module implements it for its unit struct `Problem` by
/// calling its own free functions (`discrete`, `discrete_jacobians`, ...).
pub trait Model<
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const NZ: usize,
    const NYE: usize = NY,
>
{
    /// Set-up parameters, fixed while the solver runs.
    type Params: Copy;
    /// The declared name (`ZAgent`).
    const NAME: &'static str;
    /// State names, in the order of `x`.
    const STATE_NAMES: [&'static str; NX];
    /// Input names, in the order of `u`.
    const INPUT_NAMES: [&'static str; NU];
    /// Set-up parameter names, in the order of [`Model::params_from_slice`].
    const PARAM_NAMES: &'static [&'static str];
    /// Per-stage parameter names, in the order of `sp_k`.
    const STAGE_PARAM_NAMES: [&'static str; NSP];
    /// Input constraint names, in the order of [`InputConstraints`].
    const INPUT_CONSTRAINT_NAMES: [&'static str; NIC];
    /// The first stage at which the state bounds hold by default.
    const FIRST_BOUNDED_STAGE: usize;
    /// The outputs: `y_i = x[OUTPUT_INDEX[i]]` (with [`Model::STATE_OUTPUTS`];
    /// otherwise `NX` for an output that is not a state).
    const OUTPUT_INDEX: [usize; NY];
    /// The outputs are the states `OUTPUT_INDEX`, at every stage and the
    /// terminal one (`y = C x`); `false`: expressions of the states, inputs
    /// and stage parameters, evaluated by [`Model::output`] and
    /// [`Model::terminal_output`] (the solver then takes neither the linear
    /// nor the constant-A path).
    const STATE_OUTPUTS: bool = true;
    /// The bounded state components, indices into `x`.
    const BOUNDED_STATES: [usize; NSB];
    /// Every bounded row is a state component, `x[BOUNDED_STATES[i]]`;
    /// `false`: some are path constraints `c_i(x, u, sp)`
    /// ([`Model::path_constraints`], `BOUNDED_STATES[i] = NX` for them), each
    /// on its stages [`Model::BOUND_STAGES`] (the solver then takes neither
    /// the linear path nor the second-order correction).
    const PLAIN_BOUNDS: bool = true;
    /// With `PLAIN_BOUNDS` false: row `i` depends on the inputs (a mixed
    /// constraint `c_i(x_k, u_k, sp_k)`, stages `k < N`): its QP row has
    /// `dc_i/du_k` in `u_k`'s columns, and it holds on its `BOUND_STAGES`
    /// from stage 0, regardless of `OcpData::first_bounded_stage`.
    const MIXED_ROWS: [bool; NSB] = [false; NSB];
    /// With `PLAIN_BOUNDS` false: the stages `(first, last)` of each bounded
    /// row, `usize::MAX` for `N`; a row holds at `k` in both this range and
    /// `OcpData::first_bounded_stage ..= N`.
    const BOUND_STAGES: [(usize, usize); NSB] = [(0, usize::MAX); NSB];
    /// The weights may differ per stage: the solver keeps Q_k, R_k,
    /// u_ref,k for every stage (`Solver::set_stage_weights`), set from
    /// `OcpData` by `set_data` (the declaration's `stage_weights: true`).
    const STAGE_WEIGHTS: bool = false;
    /// `A = dF/dx` does not depend on x, u or the stage parameters.
    const A_CONSTANT: bool;
    /// `B = dF/du` does not depend on x, u or the stage parameters.
    const B_CONSTANT: bool;
    /// The declaration asks for the exact Hessian (`hessian: exact`).
    const HESSIAN_EXACT: bool;
    /// The declared Gauss-Newton iteration after which an unconverged solve
    /// switches to the exact Hessian (`exact_hessian_after:`).
    const EXACT_HESSIAN_AFTER: usize;
    /// The declared lifted iterations of a cold solve (`cold_start:
    /// lifted(n)`; 0, single shooting, if not declared).
    const LIFTED_ITERATIONS: usize = 0;
    /// The declared Anderson acceleration depth (`anderson: m`), if any: the
    /// default of `Options::anderson_depth`.
    const ANDERSON_DEPTH: Option<usize> = None;
    /// The declared QPs a cold single-shooting solve runs with the soft
    /// rows' penalties off (`soft_rows_after: n`; 0, off, if not declared).
    const SOFT_ROWS_AFTER: usize = 0;

    /// The discrete dynamics `x_{k+1} = F(x_k, u_k, sp_k)`.
    fn discrete(x: &[f64; NX], u: &[f64; NU], sp: &[f64; NSP], p: &Self::Params) -> [f64; NX];
    /// `F` with its Jacobians `a[i][j] = dF_i/dx_j`, `b[i][j] = dF_i/du_j`.
    fn discrete_jacobians(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Self::Params,
        a: &mut [[f64; NX]; NX],
        b: &mut [[f64; NU]; NX],
    ) -> [f64; NX];
    /// The second-order term `sum_i adjoint_i d^2 F_i / dz^2`, `z = (x, u)`.
    fn discrete_hessian(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Self::Params,
        adjoint: &[f64; NX],
        lag_hess: &mut [[f64; NZ]; NZ],
    );
    /// The stage outputs `y_k = h(x_k, u_k, sp_k)` with their Jacobian
    /// `jac[i][j] = dh_i/dz_j`, `z = (x, u)`; by default `x[OUTPUT_INDEX]`.
    fn output(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Self::Params,
        jac: &mut [[f64; NZ]; NY],
    ) -> [f64; NY] {
        let _ = (u, sp, p);
        state_outputs::<NX, NY, NZ>(&Self::OUTPUT_INDEX, x, jac)
    }
    /// Adds the outputs' second-order term `sum_i weight_i d^2 h_i / dz^2`
    /// to `lag_hess` (the exact Hessian's); by default nothing (linear outputs).
    fn output_hessian(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Self::Params,
        weight: &[f64; NY],
        lag_hess: &mut [[f64; NZ]; NZ],
    ) {
        let _ = (x, u, sp, p, weight, lag_hess);
    }
    /// The `NYE` terminal outputs `y_N = h_N(x_N)` with their Jacobian
    /// `jac[i][j] = dh_N,i/dx_j` (the columns `NX..NZ` zero); by default
    /// `x[OUTPUT_INDEX]` (there `NYE = NY`; other entries 0).
    fn terminal_output(x: &[f64; NX], p: &Self::Params, jac: &mut [[f64; NZ]; NYE]) -> [f64; NYE] {
        let _ = p;
        let mut y = [0.0; NYE];
        *jac = [[0.0; NZ]; NYE];
        for i in 0..NYE.min(NY) {
            let o = Self::OUTPUT_INDEX[i];
            if o < NX {
                y[i] = x[o];
                jac[i][o] = 1.0;
            }
        }
        y
    }
    /// Adds `sum_i weight_i d^2 h_N,i / dx^2` to the first `NX` rows and
    /// columns of `lag_hess`; by default nothing.
    fn terminal_output_hessian(
        x: &[f64; NX],
        p: &Self::Params,
        weight: &[f64; NYE],
        lag_hess: &mut [[f64; NZ]; NZ],
    ) {
        let _ = (x, p, weight, lag_hess);
    }
    /// The bounded rows' values `c(x, u, sp)` with their Jacobian
    /// `jac[i][j] = dc_i/dz_j`, `z = (x, u)`; by default `x[BOUNDED_STATES]`.
    /// At the terminal stage the solver passes stage `N - 1`'s `u` and `sp`
    /// (a row that holds at `N` depends on neither).
    fn path_constraints(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Self::Params,
        jac: &mut [[f64; NZ]; NSB],
    ) -> [f64; NSB] {
        let _ = (u, sp, p);
        let mut c = [0.0; NSB];
        *jac = [[0.0; NZ]; NSB];
        for i in 0..NSB {
            let b = Self::BOUNDED_STATES[i];
            if b < NX {
                c[i] = x[b];
                jac[i][b] = 1.0;
            }
        }
        c
    }
    /// Adds `sum_i weight_i d^2 c_i / dz^2` to `lag_hess`; by default
    /// nothing (state bounds are linear).
    fn path_constraint_hessian(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Self::Params,
        weight: &[f64; NSB],
        lag_hess: &mut [[f64; NZ]; NZ],
    ) {
        let _ = (x, u, sp, p, weight, lag_hess);
    }
    /// The parameters from values in `PARAM_NAMES` order; `None` unless
    /// `values` holds exactly one value per name.
    fn params_from_slice(values: &[f64]) -> Option<Self::Params>;
    /// The parameters' values into `out` in `PARAM_NAMES` order; `false`
    /// (and `out` untouched) unless `out` has one slot per name.
    fn params_to_slice(p: &Self::Params, out: &mut [f64]) -> bool;
    /// The cost weights and bounds, evaluated from the parameters.
    fn ocp_data(p: &Self::Params) -> OcpData<NU, NY, NSB, NIC, NYE>;
    /// The general linear input constraints' rows, offsets and bounds.
    fn input_constraints(p: &Self::Params) -> InputConstraints<NU, NIC>;
}

/// `y = x[index]` with its Jacobian (the unit rows `e_index`).
fn state_outputs<const NX: usize, const NY: usize, const NZ: usize>(
    index: &[usize; NY],
    x: &[f64; NX],
    jac: &mut [[f64; NZ]; NY],
) -> [f64; NY] {
    let mut y = [0.0; NY];
    *jac = [[0.0; NZ]; NY];
    for i in 0..NY {
        if index[i] < NX {
            y[i] = x[index[i]];
            jac[i][index[i]] = 1.0;
        }
    }
    y
}

/// Weights, bounds and soft-bound penalties of the OCP (diagonal weights;
/// `NYE` terminal outputs, by default `NY`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct OcpData<
    const NU: usize,
    const NY: usize,
    const NSB: usize,
    const NIC: usize,
    const NYE: usize = NY,
> {
    /// Stage output weights, diagonal of Q.
    pub q: [f64; NY],
    /// Terminal output weights, diagonal of P (one per terminal output).
    pub p_term: [f64; NYE],
    /// Input weights, diagonal of R.
    pub r: [f64; NU],
    /// Input reference of the input cost `(u - u_ref)' R (u - u_ref)`.
    pub u_ref: [f64; NU],
    /// Input lower bounds.
    pub u_lb: [f64; NU],
    /// Input upper bounds.
    pub u_ub: [f64; NU],
    /// Lower bounds of the states `Model::BOUNDED_STATES`.
    pub x_lb: [f64; NSB],
    /// Upper bounds of the states `Model::BOUNDED_STATES`.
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
/// (`Model::input_constraints`; the solver takes `rows` and `offset`
/// from it and the bounds from `OcpData<NU, NY, NSB, NIC>::ic_lb`, `ic_ub`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct InputConstraints<const NU: usize, const NIC: usize> {
    /// The constant rows D (NIC x NU).
    pub rows: [[f64; NU]; NIC],
    /// The offsets e.
    pub offset: [f64; NIC],
    /// The declared lower bounds.
    pub lower: [f64; NIC],
    /// The declared upper bounds.
    pub upper: [f64; NIC],
}
