//! What the four MPC configurations share: the options of SPEC.md read from
//! [`Settings`] (and the ones the generated solvers cannot honour rejected
//! with a one-line error), the wrapper [`mpc_agent!`] around a generated
//! solver (timing, status mapping, fallback to the shifted previous plan),
//! and construction on a large stack.

use std::time::Duration;

use crate::controller::SolveStatus;
use crate::error::{Error, Result};
use crate::plant::{Allocation, PerRotorSet};
use crate::settings::{
    CostForm, Derived, Discretization, InputSetKind, Settings, SolverMode, TiltBound,
};

/// Horizon `N` the generated solvers are compiled for (every model of
/// `generated/models` declares `horizon: 40`, Table 4 / SPEC).
pub const N: usize = 40;

/// With the per-rotor input set, the solvers' input box is the set's bounding
/// box widened by this fraction of its width on each side (see
/// [`MpcSetup::per_rotor`]).
pub const PER_ROTOR_BOX_MARGIN: f64 = 0.05;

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
    /// `FIRST_BOUNDED_STAGE`.
    pub first_bounded_stage: Option<usize>,
    /// `constraints.input_set = "per-rotor"`: the exact set
    /// `0 <= w_i^2 <= w_max^2` on the wrench (the plant's inverse of (5)),
    /// which the centralised configurations hold as input-constraint rows.
    /// The solvers' input box is then widened to what the rows imply (the
    /// literal box of `derived`, the set's bounding box) plus
    /// [`PER_ROTOR_BOX_MARGIN`] of its width: the rows alone are the input
    /// set, and the box can never be active. At exactly the bounding box it
    /// would be active together with the rows at the set's corners (full
    /// thrust: `T_max = b sum w_max^2` with every rotor at `w_max`), a
    /// linearly dependent working set on which the active-set QP cycles.
    /// A finite box still keeps the SQP's iterates (clamped into it)
    /// bounded. The output is clamped to `derived`'s box, as always.
    pub per_rotor: Option<PerRotorSet>,
}

impl MpcSetup {
    /// Reads the MPC options of `s`; rejects what the generated solvers do
    /// not support (a horizon other than [`N`], the `rk4` discretisation)
    /// with a one-line error naming the field. The `per-rotor` input set is
    /// read into [`MpcSetup::per_rotor`]; the configurations with decoupled
    /// inputs reject it with [`MpcSetup::reject_per_rotor`].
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
        if s.mpc.discretization == Discretization::Rk4 {
            return Err(Error::invalid(
                "mpc.discretization",
                "got \"rk4\"; allowed: \"euler\" (the RK4 prediction models are not generated yet: no generated/models/*_rk4.ocp)",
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
            per_rotor,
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

    /// Relative widening of the solvers' input box (see [`Self::per_rotor`]).
    fn box_margin(&self) -> f64 {
        if self.per_rotor.is_some() {
            PER_ROTOR_BOX_MARGIN
        } else {
            0.0
        }
    }

    /// Thrust bounds `[T_min, T_max]` (N) of the solvers' input box.
    pub fn thrust_bounds(&self) -> (f64, f64) {
        let (lo, hi) = (self.derived.input_min[0], self.derived.input_max[0]);
        let w = self.box_margin() * (hi - lo);
        (lo - w, hi + w)
    }

    /// Bound of `|Mphi|` and `|Mtheta|` (N m) of the solvers' input box.
    pub fn moment_max(&self) -> f64 {
        self.derived.input_max[1] * (1.0 + 2.0 * self.box_margin())
    }

    /// Bound of `|Mpsi|` (N m) of the solvers' input box.
    pub fn yaw_moment_max(&self) -> f64 {
        self.derived.input_max[3] * (1.0 + 2.0 * self.box_margin())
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

/// Runs `f` on a short-lived thread with a 64 MiB stack and returns its
/// value: the generated solvers are large (CNMPC-F's about 1.3 MB) and are
/// built by value before they are boxed, which can overflow a 2 MiB thread
/// stack. Set-up only; falls back to the calling thread if no thread can be
/// spawned.
pub fn on_big_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    let f = std::sync::Mutex::new(Some(f));
    let f = std::sync::Arc::new(f);
    let g = std::sync::Arc::clone(&f);
    let spawned = std::thread::Builder::new()
        .name("dnmpc-setup".into())
        .stack_size(64 << 20)
        .spawn(move || {
            let f = g.lock().ok().and_then(|mut o| o.take());
            f.map(|f| f())
        });
    if let Ok(handle) = spawned {
        if let Ok(Some(v)) = handle.join() {
            return v;
        }
    }
    let f = f.lock().ok().and_then(|mut o| o.take());
    match f {
        Some(f) => f(),
        None => panic!("controller set-up panicked"),
    }
}

/// Wraps the generated module `$m` into the boxed agent `$name`: it builds
/// the solver from its `Params` and the [`MpcSetup`] (soft or hard tilt,
/// first bounded stage, solver mode), times each solve (the optimisation
/// only), maps the generated status to [`SolveStatus`] and keeps the plan
/// that is applied: the solution when it is usable (converged, or the last
/// iterate at the iteration limit, finite), otherwise the last usable plan
/// shifted by the number of steps since it was computed (its last input
/// held), or `hover` if there is none; the shifted plan is also the next
/// solve's initial guess.
macro_rules! mpc_agent {
    ($(#[$doc:meta])* $name:ident, $m:ident) => {
        $(#[$doc])*
        pub struct $name {
            solver: dnmpc_generated::$m::Solver,
            plan: [[f64; dnmpc_generated::$m::NU]; dnmpc_generated::$m::N],
            last_good: [[f64; dnmpc_generated::$m::NU]; dnmpc_generated::$m::N],
            has_good: bool,
            age: usize,
            hover: [f64; dnmpc_generated::$m::NU],
            real_time: bool,
        }

        impl $name {
            /// The agent for `params`, with `hover` as the input of last
            /// resort.
            pub fn new(
                params: dnmpc_generated::$m::Params,
                setup: &$crate::controllers::common::MpcSetup,
                hover: [f64; dnmpc_generated::$m::NU],
            ) -> Box<$name> {
                use dnmpc_generated::$m as g;
                let mut data = g::ocp_data(&params);
                for s in data.soft.iter_mut() {
                    *s = setup.soft;
                }
                data.first_bounded_stage = setup
                    .first_bounded_stage
                    .unwrap_or(g::FIRST_BOUNDED_STAGE);
                let options = g::Options {
                    mode: if setup.real_time {
                        g::Mode::RealTime
                    } else {
                        g::Mode::Converged
                    },
                    ..g::Options::default()
                };
                Box::new($name {
                    solver: g::Solver::with_data(params, data, options),
                    plan: [hover; g::N],
                    last_good: [hover; g::N],
                    has_good: false,
                    age: 0,
                    hover,
                    real_time: setup.real_time,
                })
            }

            /// Turns the generated input constraints on with the bounds
            /// `lower <= D u_k + e <= upper` (`INPUT_CONSTRAINT_NAMES` order;
            /// infinite bounds turn a row off).
            pub fn set_input_constraint_bounds(
                &mut self,
                lower: [f64; dnmpc_generated::$m::NIC],
                upper: [f64; dnmpc_generated::$m::NIC],
            ) {
                let mut data = *self.solver.data();
                data.ic_lb = lower;
                data.ic_ub = upper;
                self.solver.set_data(data);
            }

            /// The generated solver (its data, rows and multipliers).
            pub fn solver(&self) -> &dnmpc_generated::$m::Solver {
                &self.solver
            }

            /// Forgets the warm start and the plans.
            pub fn reset(&mut self) {
                self.solver.reset();
                self.plan = [self.hover; dnmpc_generated::$m::N];
                self.last_good = self.plan;
                self.has_good = false;
                self.age = 0;
            }

            /// The plan applied in this step: `u_0 .. u_{N-1}`.
            pub fn plan(&self) -> &[[f64; dnmpc_generated::$m::NU]; dnmpc_generated::$m::N] {
                &self.plan
            }

            /// The last usable plan shifted by `shift` stages, its last
            /// input held (or hover without a usable plan).
            fn shifted(&self, shift: usize) -> [[f64; dnmpc_generated::$m::NU]; dnmpc_generated::$m::N] {
                let n = dnmpc_generated::$m::N;
                let mut out = [self.hover; dnmpc_generated::$m::N];
                if self.has_good && shift < n {
                    for (k, o) in out.iter_mut().enumerate() {
                        *o = self.last_good[(k + shift).min(n - 1)];
                    }
                }
                out
            }

            /// Solves from `x0` with the reference `r_0 .. r_N` and the stage
            /// parameters; updates [`Self::plan`].
            pub fn solve(
                &mut self,
                x0: &[f64; dnmpc_generated::$m::NX],
                reference: &[[f64; dnmpc_generated::$m::NY]; dnmpc_generated::$m::N + 1],
                stage: &[[f64; dnmpc_generated::$m::NSP]; dnmpc_generated::$m::N],
            ) -> $crate::controllers::common::AgentSolve {
                use $crate::controller::SolveStatus;
                use dnmpc_generated::$m as g;
                let start = std::time::Instant::now();
                let report = self.solver.solve(x0, reference, stage);
                let time = start.elapsed();
                let mut status = match report.status {
                    g::Status::Converged => SolveStatus::Solved,
                    // one SQP iteration is what real-time mode asks for
                    g::Status::MaxIterations if self.real_time => SolveStatus::Solved,
                    g::Status::MaxIterations => SolveStatus::MaxIterations,
                    g::Status::Infeasible => SolveStatus::Infeasible,
                    g::Status::NumericalFailure => SolveStatus::NumericalError,
                };
                let u = self.solver.inputs();
                let usable = matches!(status, SolveStatus::Solved | SolveStatus::MaxIterations);
                if usable && u.iter().flatten().all(|v| v.is_finite()) {
                    self.plan = *u;
                    self.last_good = *u;
                    self.has_good = true;
                    self.age = 0;
                } else {
                    if usable {
                        status = SolveStatus::NumericalError;
                    }
                    self.age = self.age.saturating_add(1);
                    self.plan = self.shifted(self.age);
                    let guess = self.shifted(self.age.saturating_add(1));
                    self.solver.set_initial_guess(&guess);
                }
                $crate::controllers::common::AgentSolve {
                    time,
                    iterations: u32::try_from(report.sqp_iterations).unwrap_or(u32::MAX),
                    status,
                }
            }
        }
    };
}

pub(crate) use mpc_agent;

/// Fills `out[k]` with `f(k)` for `k = 0..=N` (references over the horizon).
pub fn fill_reference<const NY: usize>(
    out: &mut [[f64; NY]; N + 1],
    mut f: impl FnMut(usize) -> [f64; NY],
) {
    for (k, o) in out.iter_mut().enumerate() {
        *o = f(k);
    }
}
