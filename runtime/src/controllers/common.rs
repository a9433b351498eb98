//! What the four MPC configurations share: the options of SPEC.md read from
//! [`Settings`] (and the ones the generated solvers cannot honour rejected
//! with a one-line error), and the agent [`MpcAgent`] around a generated
//! solver (the forward-Euler model or its RK4 variant, as
//! `mpc.discretization` asks; timing, status mapping, fallback to the
//! shifted previous plan).

use std::time::Duration;

use dnmpc_solver::{Mode, Ocp, Options, Status};

use crate::controller::SolveStatus;
use crate::error::{Error, Result};
use crate::plant::{Allocation, PerRotorSet};
use crate::settings::{
    CostForm, Derived, Discretization, InputSetKind, Settings, SolverMode, TiltBound,
};

/// Horizon `N` the generated solvers are compiled for (every model of
/// `generated/models` declares `horizon: 40`, Table 4 / SPEC).
pub const N: usize = 40;

/// The options every MPC configuration reads, with SPEC's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcSetup {
    /// Sampling time `Ts` of the prediction models (s).
    pub ts: f64,
    /// Real-time iteration (one SQP iteration per solve) instead of
    /// converged solves.
    pub real_time: bool,
    /// Input reference of the thrust in cost (13): 0 (`paper`) or `m g`
    /// (`deviation`).
    pub t_ref: f64,
    /// The plant's derived constants and the input box of
    /// `constraints.input_set`.
    pub derived: Derived,
    /// Tilt bound (rad).
    pub tilt_max: f64,
    /// Soft tilt bound (slack with penalty `c1 s + c2 s^2`) or hard.
    pub soft: bool,
    /// Linear slack penalty `c1`.
    pub c1: f64,
    /// Quadratic slack penalty `c2`.
    pub c2: f64,
    /// First stage of the state bounds; `None`: the model's generated
    /// `FIRST_BOUNDED_STAGE` (2 for the angle states under forward Euler, 1
    /// under RK4).
    pub first_bounded_stage: Option<usize>,
    /// The prediction models: forward Euler as printed, or one RK4 step
    /// under zero-order hold (the `<model>_rk4` modules).
    pub discretization: Discretization,
    /// `constraints.input_set = "per-rotor"`: the exact set
    /// `0 <= w_i^2 <= w_max^2` on the wrench (the plant's inverse of (5)),
    /// which the centralised configurations hold as input-constraint rows.
    /// The solvers' input box is then what the rows imply (the literal box
    /// of `derived`, the set's bounding box), active together with the rows
    /// at the set's corners (full thrust: every rotor at `w_max`), a
    /// linearly dependent working set that the QP handles
    /// (`tests/tests/solver_clarabel.rs`, the corner cases). A finite box
    /// keeps the SQP's iterates (clamped into it) bounded.
    pub per_rotor: Option<PerRotorSet>,
    /// `mpc.lifted_iterations`: the lifted Gauss-Newton iterations of a
    /// cold solve (`Options::lifted_iterations`; the run's first solve).
    pub lifted_iterations: usize,
    /// `mpc.offset_free`: `1 / mpc.disturbance_time_constant` (1/s), the
    /// rate of the disturbance estimate ([`super::offset_free`]); `None`:
    /// off, the disturbance parameters held at 0.
    pub offset_free: Option<f64>,
}

impl MpcSetup {
    /// Reads the MPC options of `s`; rejects what the generated solvers do
    /// not support (a horizon other than [`N`]) with a one-line error naming
    /// the field. The `per-rotor` input set is read into
    /// [`MpcSetup::per_rotor`]; the configurations with decoupled inputs
    /// reject it with [`MpcSetup::reject_per_rotor`].
    pub fn new(s: &Settings) -> Result<MpcSetup> {
        if s.mpc.horizon as usize != N {
            return Err(Error::invalid(
                "mpc.horizon",
                format!(
                    "got {}; allowed for the MPC controllers: {N} (the generated solvers are compiled for N = {N}; change `horizon` in generated/models/*.ocp and run `dnmpc codegen`)",
                    s.mpc.horizon
                ),
            ));
        }
        let derived = s.derived();
        let per_rotor = (s.constraints.input_set == InputSetKind::PerRotor).then(|| {
            Allocation::new(derived.b, derived.d, s.quadrotor.l)
                .per_rotor_constraints(derived.w_max)
        });
        Ok(MpcSetup {
            ts: s.mpc.ts,
            real_time: s.mpc.solver_mode == SolverMode::RealTime,
            t_ref: match s.mpc.cost {
                CostForm::Paper => 0.0,
                CostForm::Deviation => derived.hover_thrust,
            },
            derived,
            tilt_max: s.constraints.max_tilt,
            soft: s.constraints.tilt_bound == TiltBound::Soft,
            c1: s.constraints.slack_c1,
            c2: s.constraints.slack_c2,
            first_bounded_stage: match s.mpc.tilt_first_stage {
                0 => None,
                k => Some(k as usize),
            },
            discretization: s.mpc.discretization,
            per_rotor,
            lifted_iterations: s.mpc.lifted_iterations as usize,
            offset_free: s
                .mpc
                .offset_free
                .then(|| 1.0 / s.mpc.disturbance_time_constant),
        })
    }

    /// The one-line error of a configuration whose agents have decoupled
    /// inputs (DNMPC, MPC-PID) for `constraints.input_set = "per-rotor"`:
    /// every rotor speed mixes all four inputs, so no agent can hold it.
    pub fn reject_per_rotor(s: &Settings, controller: &str) -> Result<()> {
        if s.constraints.input_set == InputSetKind::PerRotor {
            return Err(Error::invalid(
                "constraints.input_set",
                format!("got \"per-rotor\"; allowed for {controller}: \"rotor-feasible\" or \"literal\" (the per-rotor set couples all four inputs, which {controller}'s decoupled agents cannot hold; cnmpc-f and cnmpc-r can)"),
            ));
        }
        Ok(())
    }

    /// Thrust bounds `[T_min, T_max]` (N) of the solvers' input box.
    pub fn thrust_bounds(&self) -> (f64, f64) {
        (self.derived.input_min[0], self.derived.input_max[0])
    }

    /// Bound of `|Mphi|` and `|Mtheta|` (N m) of the solvers' input box.
    pub fn moment_max(&self) -> f64 {
        self.derived.input_max[1]
    }

    /// Bound of `|Mpsi|` (N m) of the solvers' input box.
    pub fn yaw_moment_max(&self) -> f64 {
        self.derived.input_max[3]
    }
}

/// Wall time, iterations and status of one agent's solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AgentSolve {
    /// Wall time of the optimisation alone.
    pub time: Duration,
    /// SQP iterations.
    pub iterations: u32,
    /// Outcome; anything but `Solved` is counted as a failure in health.
    pub status: SolveStatus,
}

/// Rank of a status, worst highest.
fn severity(s: SolveStatus) -> u8 {
    match s {
        SolveStatus::Solved | SolveStatus::ClosedForm => 0,
        SolveStatus::MaxIterations => 1,
        SolveStatus::Infeasible => 2,
        SolveStatus::NumericalError => 3,
    }
}

/// The worse of two statuses.
pub fn worst(a: SolveStatus, b: SolveStatus) -> SolveStatus {
    if severity(b) > severity(a) {
        b
    } else {
        a
    }
}

/// The generated solver of an agent: on the forward-Euler model or on its
/// RK4 variant (the same declaration, `discretization: rk4(ts)`).
pub enum Discretised<E, R> {
    /// `<model>`: forward Euler, as (15)/(16) are printed.
    Euler(Box<E>),
    /// `<model>_rk4`: one RK4 step under zero-order hold.
    Rk4(Box<R>),
}

/// Whether two name tables are equal (a model and its RK4 variant declare
/// the same states, inputs and parameters in the same order).
pub const fn same_names(a: &[&str], b: &[&str]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        let (x, y) = (a[i].as_bytes(), b[i].as_bytes());
        if x.len() != y.len() {
            return false;
        }
        let mut j = 0;
        while j < x.len() {
            if x[j] != y[j] {
                return false;
            }
            j += 1;
        }
        i += 1;
    }
    true
}

/// A generated solver with the runtime's horizon [`N`]: what an agent needs
/// of it (the library's [`Ocp`] with `N` fixed).
pub trait AgentOcp<
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
>: Ocp<NX, NU, NY, NSP, NSB, NIC, N, { N + 1 }>
{
}

impl<
        T: Ocp<NX, NU, NY, NSP, NSB, NIC, N, { N + 1 }>,
        const NX: usize,
        const NU: usize,
        const NY: usize,
        const NSP: usize,
        const NSB: usize,
        const NIC: usize,
    > AgentOcp<NX, NU, NY, NSP, NSB, NIC> for T
{
}

/// The solver of `S` for `params` and `setup`: soft or hard tilt, the first
/// bounded stage (the model's own `FIRST_BOUNDED_STAGE` by default), the
/// solver mode; allocated once, here.
fn agent_solver<
    S: AgentOcp<NX, NU, NY, NSP, NSB, NIC>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
>(
    params: S::Params,
    setup: &MpcSetup,
) -> Box<S> {
    let mut data = S::ocp_data(&params);
    for s in data.soft.iter_mut() {
        *s = setup.soft;
    }
    data.first_bounded_stage = setup.first_bounded_stage.unwrap_or(S::FIRST_BOUNDED_STAGE);
    let options = Options {
        mode: if setup.real_time {
            Mode::RealTime
        } else {
            Mode::Converged
        },
        lifted_iterations: setup.lifted_iterations,
        ..S::default_options()
    };
    S::boxed_with_data(params, data, options)
}

/// One solve of `solver`: its wall time (the optimisation only), its status
/// as a [`SolveStatus`] (an iteration limit is success in real-time mode),
/// its SQP iterations and its inputs.
fn agent_solve<
    S: AgentOcp<NX, NU, NY, NSP, NSB, NIC>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
>(
    solver: &mut S,
    x0: &[f64; NX],
    reference: &[[f64; NY]; N + 1],
    stage: &[[f64; NSP]; N],
    real_time: bool,
) -> (Duration, SolveStatus, usize, [[f64; NU]; N]) {
    let start = std::time::Instant::now();
    let report = solver.solve(x0, reference, stage);
    let time = start.elapsed();
    let status = match report.status {
        Status::Converged => SolveStatus::Solved,
        // one SQP iteration is what real-time mode asks for
        Status::MaxIterations if real_time => SolveStatus::Solved,
        Status::MaxIterations => SolveStatus::MaxIterations,
        Status::Infeasible => SolveStatus::Infeasible,
        Status::NumericalFailure => SolveStatus::NumericalError,
    };
    (time, status, report.sqp_iterations, *solver.inputs())
}

/// The prediction model of an agent, `E`'s or its RK4 variant `R`'s, with
/// its parameters: the one step `x_(k+1) = F(x_k, u_k, s_k)` the solver
/// predicts with (the disturbance estimate's model, [`super::offset_free`]).
pub enum Predictor<
    E: AgentOcp<NX, NU, NY, NSP, NSB, NIC>,
    R: AgentOcp<NX, NU, NY, NSP, NSB, NIC>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
> {
    /// `E`'s forward-Euler step.
    Euler(E::Params),
    /// `R`'s RK4 step.
    Rk4(R::Params),
}

impl<
        E: AgentOcp<NX, NU, NY, NSP, NSB, NIC>,
        R: AgentOcp<NX, NU, NY, NSP, NSB, NIC>,
        const NX: usize,
        const NU: usize,
        const NY: usize,
        const NSP: usize,
        const NSB: usize,
        const NIC: usize,
    > Predictor<E, R, NX, NU, NY, NSP, NSB, NIC>
{
    /// `F(x, u, s)`: the state one sampling interval after `x`.
    pub fn step(&self, x: &[f64; NX], u: &[f64; NU], s: &[f64; NSP]) -> [f64; NX] {
        match self {
            Predictor::Euler(p) => E::discrete(x, u, s, p),
            Predictor::Rk4(p) => R::discrete(x, u, s, p),
        }
    }
}

impl<
        E: AgentOcp<NX, NU, NY, NSP, NSB, NIC>,
        R: AgentOcp<NX, NU, NY, NSP, NSB, NIC>,
        const NX: usize,
        const NU: usize,
        const NY: usize,
        const NSP: usize,
        const NSB: usize,
        const NIC: usize,
    > Clone for Predictor<E, R, NX, NU, NY, NSP, NSB, NIC>
{
    fn clone(&self) -> Self {
        match self {
            Predictor::Euler(p) => Predictor::Euler(*p),
            Predictor::Rk4(p) => Predictor::Rk4(*p),
        }
    }
}

/// A generated solver `E` and its RK4 variant `R` as an agent: it builds
/// the solver of the model that `mpc.discretization` asks for
/// ([`MpcSetup::discretization`]) from `E`'s parameters and the
/// [`MpcSetup`] (soft or hard tilt, first bounded stage, solver mode),
/// times each solve (the optimisation only), maps the solver's status to
/// [`SolveStatus`] and keeps the plan that is applied: the solution when it
/// is usable (converged, or the last iterate at the iteration limit,
/// finite), otherwise the last usable plan shifted by the number of steps
/// since it was computed (its last input held), or `hover` if there is
/// none; the shifted plan is also the next solve's initial guess. `R` must
/// declare the same states, inputs, parameters and stage parameters as `E`
/// (checked at compile time).
pub struct MpcAgent<
    E: AgentOcp<NX, NU, NY, NSP, NSB, NIC>,
    R: AgentOcp<NX, NU, NY, NSP, NSB, NIC>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
> {
    solver: Discretised<E, R>,
    predictor: Predictor<E, R, NX, NU, NY, NSP, NSB, NIC>,
    plan: [[f64; NU]; N],
    last_good: [[f64; NU]; N],
    has_good: bool,
    age: usize,
    hover: [f64; NU],
    real_time: bool,
}

impl<
        E: AgentOcp<NX, NU, NY, NSP, NSB, NIC>,
        R: AgentOcp<NX, NU, NY, NSP, NSB, NIC>,
        const NX: usize,
        const NU: usize,
        const NY: usize,
        const NSP: usize,
        const NSB: usize,
        const NIC: usize,
    > MpcAgent<E, R, NX, NU, NY, NSP, NSB, NIC>
{
    /// `R` is `E` but for the discretisation: the same names in the same
    /// order, so `E`'s parameters are `R`'s.
    const SAME_MODEL: () = assert!(
        same_names(&E::STATE_NAMES, &R::STATE_NAMES)
            && same_names(&E::INPUT_NAMES, &R::INPUT_NAMES)
            && same_names(E::PARAM_NAMES, R::PARAM_NAMES)
            && same_names(&E::STAGE_PARAM_NAMES, &R::STAGE_PARAM_NAMES),
        "the RK4 variant is not the same model under another discretisation"
    );

    /// The agent for `params` on the model `setup.discretization` asks for,
    /// with `hover` as the input of last resort.
    pub fn new(params: E::Params, setup: &MpcSetup, hover: [f64; NU]) -> Box<Self> {
        #[allow(clippy::let_unit_value)]
        let () = Self::SAME_MODEL;
        let (solver, predictor) = match setup.discretization {
            Discretization::Euler => (
                Discretised::Euler(agent_solver::<E, NX, NU, NY, NSP, NSB, NIC>(params, setup)),
                Predictor::Euler(params),
            ),
            Discretization::Rk4 => {
                let mut values = vec![0.0; E::PARAM_NAMES.len()];
                let params = if E::params_to_slice(&params, &mut values) {
                    R::params_from_slice(&values)
                } else {
                    None
                };
                let Some(params) = params else {
                    unreachable!("the parameter tables are equal (checked at compile time)")
                };
                (
                    Discretised::Rk4(agent_solver::<R, NX, NU, NY, NSP, NSB, NIC>(params, setup)),
                    Predictor::Rk4(params),
                )
            }
        };
        Box::new(MpcAgent {
            solver,
            predictor,
            plan: [hover; N],
            last_good: [hover; N],
            has_good: false,
            age: 0,
            hover,
            real_time: setup.real_time,
        })
    }

    /// Turns the generated input constraints on with the bounds
    /// `lower <= D u_k + e <= upper` (`INPUT_CONSTRAINT_NAMES` order;
    /// infinite bounds turn a row off).
    pub fn set_input_constraint_bounds(&mut self, lower: [f64; NIC], upper: [f64; NIC]) {
        match &mut self.solver {
            Discretised::Euler(s) => {
                let mut data = *s.data();
                data.ic_lb = lower;
                data.ic_ub = upper;
                s.set_data(data);
            }
            Discretised::Rk4(s) => {
                let mut data = *s.data();
                data.ic_lb = lower;
                data.ic_ub = upper;
                s.set_data(data);
            }
        }
    }

    /// The prediction model the solver predicts with.
    pub fn predictor(&self) -> &Predictor<E, R, NX, NU, NY, NSP, NSB, NIC> {
        &self.predictor
    }

    /// The input reference `u_ref` of the input cost (the declaration's).
    pub fn input_reference(&self) -> [f64; NU] {
        match &self.solver {
            Discretised::Euler(s) => s.data().u_ref,
            Discretised::Rk4(s) => s.data().u_ref,
        }
    }

    /// Sets the input reference `u_ref` of the input cost from the next
    /// solve on (offset-free tracking's steady-state input).
    /// Only the gradient depends on it: the solver keeps its factor.
    pub fn set_input_reference(&mut self, u_ref: [f64; NU]) {
        match &mut self.solver {
            Discretised::Euler(s) => s.set_input_reference(u_ref),
            Discretised::Rk4(s) => s.set_input_reference(u_ref),
        }
    }

    /// Makes each bounded row soft or hard (`BOUNDED_STATES` order, the
    /// path constraints after the state bounds).
    pub fn set_soft(&mut self, soft: [bool; NSB]) {
        match &mut self.solver {
            Discretised::Euler(s) => {
                let mut data = *s.data();
                data.soft = soft;
                s.set_data(data);
            }
            Discretised::Rk4(s) => {
                let mut data = *s.data();
                data.soft = soft;
                s.set_data(data);
            }
        }
    }

    /// Forgets the warm start and the plans.
    pub fn reset(&mut self) {
        match &mut self.solver {
            Discretised::Euler(s) => s.reset(),
            Discretised::Rk4(s) => s.reset(),
        }
        self.plan = [self.hover; N];
        self.last_good = self.plan;
        self.has_good = false;
        self.age = 0;
    }

    /// The plan applied in this step: `u_0 .. u_{N-1}`.
    pub fn plan(&self) -> &[[f64; NU]; N] {
        &self.plan
    }

    /// The last usable plan shifted by `shift` stages, its last input held
    /// (or hover without a usable plan).
    fn shifted(&self, shift: usize) -> [[f64; NU]; N] {
        let mut out = [self.hover; N];
        if self.has_good && shift < N {
            for (k, o) in out.iter_mut().enumerate() {
                *o = self.last_good[(k + shift).min(N - 1)];
            }
        }
        out
    }

    /// Solves from `x0` with the reference `r_0 .. r_N` and the stage
    /// parameters; updates [`Self::plan`].
    pub fn solve(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N + 1],
        stage: &[[f64; NSP]; N],
    ) -> AgentSolve {
        let rt = self.real_time;
        let (time, mut status, iterations, u) = match &mut self.solver {
            Discretised::Euler(s) => agent_solve(&mut **s, x0, reference, stage, rt),
            Discretised::Rk4(s) => agent_solve(&mut **s, x0, reference, stage, rt),
        };
        let usable = matches!(status, SolveStatus::Solved | SolveStatus::MaxIterations);
        if usable && u.iter().flatten().all(|v| v.is_finite()) {
            self.plan = u;
            self.last_good = u;
            self.has_good = true;
            self.age = 0;
        } else {
            if usable {
                status = SolveStatus::NumericalError;
            }
            self.age = self.age.saturating_add(1);
            self.plan = self.shifted(self.age);
            let guess = self.shifted(self.age.saturating_add(1));
            match &mut self.solver {
                Discretised::Euler(s) => s.set_initial_guess(&guess),
                Discretised::Rk4(s) => s.set_initial_guess(&guess),
            }
        }
        AgentSolve {
            time,
            iterations: u32::try_from(iterations).unwrap_or(u32::MAX),
            status,
        }
    }
}

/// Fills `out[k]` with `f(k)` for `k = 0..=N` (references over the horizon).
pub fn fill_reference<const NY: usize>(
    out: &mut [[f64; NY]; N + 1],
    mut f: impl FnMut(usize) -> [f64; NY],
) {
    for (k, o) in out.iter_mut().enumerate() {
        *o = f(k);
    }
}
