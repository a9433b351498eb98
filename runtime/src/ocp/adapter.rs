//! The generated solvers behind one object-safe interface.
//!
//! Each generated solver has its own fixed sizes; [`OcpSolver`] hides them
//! behind flat slices so that the runtime (the `ocp solve` command, the
//! benchmark) can hold any of them, through one generic [`Generated`]. Set-up
//! allocates (the boxed solver); solving does not: the adapter copies the
//! slices into fixed arrays it owns.

use std::marker::PhantomData;

use dnmpc_generated as g;
use dnmpc_solver::Ocp;

use super::clarabel_qp::DenseQp;

/// Sizes and names of a generated problem.
#[derive(Clone, Copy, Debug)]
pub struct ModelInfo {
    /// The declared name (`ZAgent`).
    pub name: &'static str,
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Outputs.
    pub ny: usize,
    /// Horizon.
    pub n: usize,
    /// Per-stage parameters.
    pub nsp: usize,
    /// Bounded state components.
    pub nsb: usize,
    /// State names.
    pub states: &'static [&'static str],
    /// Input names.
    pub inputs: &'static [&'static str],
    /// Set-up parameter names.
    pub params: &'static [&'static str],
    /// Stage parameter names.
    pub stage_params: &'static [&'static str],
    /// Output state indices.
    pub outputs: &'static [usize],
    /// Bounded state indices.
    pub bounded: &'static [usize],
    /// First stage of the state bounds by default.
    pub first_bounded_stage: usize,
    /// The solver's memory in bytes (all of its workspace).
    pub bytes: usize,
}

/// Weights and bounds as flat vectors (the generated `OcpData`).
#[derive(Clone, Debug, PartialEq)]
pub struct Data {
    /// Diagonal of Q (one per output).
    pub q: Vec<f64>,
    /// Diagonal of P (one per output).
    pub p_term: Vec<f64>,
    /// Diagonal of R (one per input).
    pub r: Vec<f64>,
    /// Input reference.
    pub u_ref: Vec<f64>,
    /// Input lower bounds.
    pub u_lb: Vec<f64>,
    /// Input upper bounds.
    pub u_ub: Vec<f64>,
    /// State lower bounds (one per bounded component).
    pub x_lb: Vec<f64>,
    /// State upper bounds.
    pub x_ub: Vec<f64>,
    /// Soft or hard, per bounded component.
    pub soft: Vec<bool>,
    /// Linear slack penalty.
    pub soft_l1: Vec<f64>,
    /// Quadratic slack penalty.
    pub soft_l2: Vec<f64>,
    /// First stage of the state bounds.
    pub first_bounded_stage: usize,
    /// Lower bounds of the general linear input constraints (one per declared
    /// constraint; both bounds infinite: the row is off).
    pub ic_lb: Vec<f64>,
    /// Upper bounds of the input constraints.
    pub ic_ub: Vec<f64>,
}

/// Outcome of a solve, model-independent.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// KKT residuals below the tolerances.
    Converged,
    /// Iteration limit (always in real-time mode).
    MaxIterations,
    /// No feasible point.
    Infeasible,
    /// Non-finite data or a failed factorisation.
    NumericalFailure,
}

/// What a solve reports, model-independent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report {
    /// Outcome.
    pub status: Status,
    /// SQP iterations.
    pub sqp_iterations: usize,
    /// Active-set iterations over all QPs.
    pub qp_iterations: usize,
    /// Objective (tracking cost plus slack penalties).
    pub cost: f64,
    /// Stationarity residual.
    pub stationarity: f64,
    /// Primal feasibility residual.
    pub primal_feasibility: f64,
    /// Complementarity residual.
    pub complementarity: f64,
}

/// Converged or real-time iteration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Iterate to KKT residuals below 1e-8.
    Converged,
    /// One SQP iteration per solve (RTI).
    RealTime,
}

/// A generated solver behind slices. Reference and stage slices are
/// row-major: `reference[k * ny + i]`, `stage[k * nsp + i]`.
pub trait OcpSolver: Send {
    /// Sizes and names.
    fn info(&self) -> ModelInfo;
    /// The current weights and bounds.
    fn data(&self) -> Data;
    /// Replaces weights and bounds; `Err` names the field of the wrong length.
    fn set_data(&mut self, data: &Data) -> Result<(), String>;
    /// Chooses converged or real-time iteration.
    fn set_mode(&mut self, mode: Mode);
    /// Sets the SQP iteration limit of converged solves.
    fn set_max_iterations(&mut self, iterations: usize);
    /// Solves from `x0` (`nx`), reference `(n + 1) * ny`, stage `n * nsp`.
    /// Slices of the wrong length are a `NumericalFailure`, not a panic.
    fn solve(&mut self, x0: &[f64], reference: &[f64], stage: &[f64]) -> Report;
    /// Optimal inputs, `n * nu`, row-major.
    fn inputs(&self) -> &[f64];
    /// Predicted states, `(n + 1) * nx`, row-major.
    fn states(&self) -> &[f64];
    /// Sets the initial guess of the next solve (`n * nu`).
    fn set_initial_guess(&mut self, u: &[f64]);
    /// Forgets the previous solution (no warm start).
    fn reset(&mut self);
    /// One forward-Euler (or declared) step of the prediction model.
    fn discrete(&self, x: &[f64], u: &[f64], stage: &[f64], out: &mut [f64]);
    /// The condensed QP of the last linearisation (for Clarabel), with the
    /// generated QP solver's solution `du` and objective.
    fn condensed_qp(&mut self) -> (DenseQp, Vec<f64>, f64);
}

/// Builds a generated module's `Params` from a lookup by parameter name;
/// names the lookup does not know are an error.
pub type ParamLookup<'a> = &'a dyn Fn(&str) -> Option<f64>;

fn copy_into(dst: &mut [f64], src: &[f64]) -> bool {
    if dst.len() != src.len() {
        return false;
    }
    dst.copy_from_slice(src);
    true
}

/// A generated solver `S` behind [`OcpSolver`]: the solver on the heap,
/// its parameters, and fixed arrays for the slices it is handed.
pub struct Generated<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
> {
    solver: Box<S>,
    params: S::Params,
    x0: [f64; NX],
    reference: [[f64; NY]; N1],
    stage: [[f64; NSP]; N],
}

/// The solver `S` (the type fixes the sizes) behind [`OcpSolver`], its
/// parameters from `lookup` by name.
fn generated<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1> + Send + 'static,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    _solver: PhantomData<S>,
    lookup: ParamLookup<'_>,
) -> Result<Box<dyn OcpSolver>, String>
where
    S::Params: Send,
{
    let mut values = Vec::with_capacity(S::PARAM_NAMES.len());
    for name in S::PARAM_NAMES {
        values.push(
            lookup(name).ok_or_else(|| format!("{}: no value for parameter `{name}`", S::NAME))?,
        );
    }
    let params = S::params_from_slice(&values).ok_or_else(|| "parameter count".to_string())?;
    Ok(Box::new(Generated::<S, NX, NU, NY, NSP, NSB, NIC, N, N1> {
        solver: S::boxed_with_data(params, S::ocp_data(&params), S::default_options()),
        params,
        x0: [0.0; NX],
        reference: [[0.0; NY]; N1],
        stage: [[0.0; NSP]; N],
    }))
}

impl<
        S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1> + Send,
        const NX: usize,
        const NU: usize,
        const NY: usize,
        const NSP: usize,
        const NSB: usize,
        const NIC: usize,
        const N: usize,
        const N1: usize,
    > OcpSolver for Generated<S, NX, NU, NY, NSP, NSB, NIC, N, N1>
where
    S::Params: Send,
{
    fn info(&self) -> ModelInfo {
        ModelInfo {
            name: S::NAME,
            nx: NX,
            nu: NU,
            ny: NY,
            n: N,
            nsp: NSP,
            nsb: NSB,
            states: &S::STATE_NAMES,
            inputs: &S::INPUT_NAMES,
            params: S::PARAM_NAMES,
            stage_params: &S::STAGE_PARAM_NAMES,
            outputs: &S::OUTPUT_INDEX,
            bounded: &S::BOUNDED_STATES,
            first_bounded_stage: S::FIRST_BOUNDED_STAGE,
            bytes: S::BYTES,
        }
    }

    fn data(&self) -> Data {
        let d = self.solver.data();
        Data {
            q: d.q.to_vec(),
            p_term: d.p_term.to_vec(),
            r: d.r.to_vec(),
            u_ref: d.u_ref.to_vec(),
            u_lb: d.u_lb.to_vec(),
            u_ub: d.u_ub.to_vec(),
            x_lb: d.x_lb.to_vec(),
            x_ub: d.x_ub.to_vec(),
            soft: d.soft.to_vec(),
            soft_l1: d.soft_l1.to_vec(),
            soft_l2: d.soft_l2.to_vec(),
            first_bounded_stage: d.first_bounded_stage,
            ic_lb: d.ic_lb.to_vec(),
            ic_ub: d.ic_ub.to_vec(),
        }
    }

    fn set_data(&mut self, data: &Data) -> Result<(), String> {
        let mut d = *self.solver.data();
        let fields: [(&str, &mut [f64], &[f64]); 12] = [
            ("q", &mut d.q, &data.q),
            ("p_term", &mut d.p_term, &data.p_term),
            ("r", &mut d.r, &data.r),
            ("u_ref", &mut d.u_ref, &data.u_ref),
            ("u_lb", &mut d.u_lb, &data.u_lb),
            ("u_ub", &mut d.u_ub, &data.u_ub),
            ("x_lb", &mut d.x_lb, &data.x_lb),
            ("x_ub", &mut d.x_ub, &data.x_ub),
            ("soft_l1", &mut d.soft_l1, &data.soft_l1),
            ("soft_l2", &mut d.soft_l2, &data.soft_l2),
            ("ic_lb", &mut d.ic_lb, &data.ic_lb),
            ("ic_ub", &mut d.ic_ub, &data.ic_ub),
        ];
        for (name, dst, src) in fields {
            if !copy_into(dst, src) {
                return Err(format!(
                    "{}: `{name}` has {} entries, expected {}",
                    S::NAME,
                    src.len(),
                    dst.len()
                ));
            }
        }
        if data.soft.len() != d.soft.len() {
            return Err(format!("{}: `soft` has the wrong length", S::NAME));
        }
        d.soft.copy_from_slice(&data.soft);
        d.first_bounded_stage = data.first_bounded_stage;
        self.solver.set_data(d);
        Ok(())
    }

    fn set_mode(&mut self, mode: Mode) {
        let mut o = *self.solver.options();
        o.mode = match mode {
            Mode::Converged => dnmpc_solver::Mode::Converged,
            Mode::RealTime => dnmpc_solver::Mode::RealTime,
        };
        self.solver.set_options(o);
    }

    fn set_max_iterations(&mut self, iterations: usize) {
        let mut o = *self.solver.options();
        o.max_sqp_iterations = iterations;
        self.solver.set_options(o);
    }

    fn solve(&mut self, x0: &[f64], reference: &[f64], stage: &[f64]) -> Report {
        let ok = copy_into(&mut self.x0, x0)
            && copy_into(self.reference.as_flattened_mut(), reference)
            && copy_into(self.stage.as_flattened_mut(), stage);
        if !ok {
            return Report {
                status: Status::NumericalFailure,
                sqp_iterations: 0,
                qp_iterations: 0,
                cost: f64::NAN,
                stationarity: f64::NAN,
                primal_feasibility: f64::NAN,
                complementarity: f64::NAN,
            };
        }
        let r = self.solver.solve(&self.x0, &self.reference, &self.stage);
        Report {
            status: match r.status {
                dnmpc_solver::Status::Converged => Status::Converged,
                dnmpc_solver::Status::MaxIterations => Status::MaxIterations,
                dnmpc_solver::Status::Infeasible => Status::Infeasible,
                dnmpc_solver::Status::NumericalFailure => Status::NumericalFailure,
            },
            sqp_iterations: r.sqp_iterations,
            qp_iterations: r.qp_iterations,
            cost: r.cost,
            stationarity: r.stationarity,
            primal_feasibility: r.primal_feasibility,
            complementarity: r.complementarity,
        }
    }

    fn inputs(&self) -> &[f64] {
        self.solver.inputs().as_flattened()
    }

    fn states(&self) -> &[f64] {
        self.solver.states().as_flattened()
    }

    fn set_initial_guess(&mut self, u: &[f64]) {
        let mut guess = [[0.0; NU]; N];
        if copy_into(guess.as_flattened_mut(), u) {
            self.solver.set_initial_guess(&guess);
        }
    }

    fn reset(&mut self) {
        self.solver.reset();
    }

    fn discrete(&self, x: &[f64], u: &[f64], stage: &[f64], out: &mut [f64]) {
        let (Ok(x), Ok(u), Ok(s)) = (
            <&[f64; NX]>::try_from(x),
            <&[f64; NU]>::try_from(u),
            <&[f64; NSP]>::try_from(stage),
        ) else {
            out.fill(f64::NAN);
            return;
        };
        let next = S::discrete(x, u, s, &self.params);
        for (o, v) in out.iter_mut().zip(next) {
            *o = v;
        }
    }

    fn condensed_qp(&mut self) -> (DenseQp, Vec<f64>, f64) {
        let q = self.solver.condensed_qp_flat();
        let qp = DenseQp {
            h: q.h.to_vec(),
            g: q.g.to_vec(),
            du_lb: q.du_lb.to_vec(),
            du_ub: q.du_ub.to_vec(),
            rows: q
                .rows
                .chunks(q.nv.max(1))
                .take(q.nr)
                .map(|r| r.to_vec())
                .collect(),
            row_lb: q.row_lb.to_vec(),
            row_ub: q.row_ub.to_vec(),
            row_enabled: q.row_enabled.to_vec(),
            row_soft: q.row_soft.to_vec(),
            slack_l1: q.slack_l1.to_vec(),
            slack_l2: q.slack_l2.to_vec(),
        };
        (qp, q.du.to_vec(), q.objective)
    }
}

/// Builds the generated solver of a problem type by its name in the OCP
/// instance files (`Z`, `X`, `Y`, `roll`, `pitch`, `CNMPC-R`, `CNMPC-F`,
/// `MPC-PID`) or its declared name (`ZAgent`, ...); the RK4 prediction
/// models (`mpc.discretization = rk4`) by the same names suffixed `-rk4`
/// (`Z-rk4`, ...) or by their declared names (`ZAgentRk4`, ...).
pub fn by_name(name: &str, lookup: ParamLookup<'_>) -> Result<Box<dyn OcpSolver>, String> {
    Ok(match name {
        "Z" | "ZAgent" => generated(PhantomData::<g::z_agent::Solver>, lookup)?,
        "X" | "XAgent" => generated(PhantomData::<g::x_agent::Solver>, lookup)?,
        "Y" | "YAgent" => generated(PhantomData::<g::y_agent::Solver>, lookup)?,
        "roll" | "RollAgent" => generated(PhantomData::<g::roll_agent::Solver>, lookup)?,
        "pitch" | "PitchAgent" => generated(PhantomData::<g::pitch_agent::Solver>, lookup)?,
        "CNMPC-R" | "CnmpcR" => generated(PhantomData::<g::cnmpc_r::Solver>, lookup)?,
        "CNMPC-F" | "CnmpcF" => generated(PhantomData::<g::cnmpc_f::Solver>, lookup)?,
        "MPC-PID" | "MpcPid" => generated(PhantomData::<g::mpc_pid::Solver>, lookup)?,
        "Z-rk4" | "ZAgentRk4" => generated(PhantomData::<g::z_agent_rk4::Solver>, lookup)?,
        "X-rk4" | "XAgentRk4" => generated(PhantomData::<g::x_agent_rk4::Solver>, lookup)?,
        "Y-rk4" | "YAgentRk4" => generated(PhantomData::<g::y_agent_rk4::Solver>, lookup)?,
        "roll-rk4" | "RollAgentRk4" => generated(PhantomData::<g::roll_agent_rk4::Solver>, lookup)?,
        "pitch-rk4" | "PitchAgentRk4" => generated(PhantomData::<g::pitch_agent_rk4::Solver>, lookup)?,
        "CNMPC-R-rk4" | "CnmpcRRk4" => generated(PhantomData::<g::cnmpc_r_rk4::Solver>, lookup)?,
        "CNMPC-F-rk4" | "CnmpcFRk4" => generated(PhantomData::<g::cnmpc_f_rk4::Solver>, lookup)?,
        "MPC-PID-rk4" | "MpcPidRk4" => generated(PhantomData::<g::mpc_pid_rk4::Solver>, lookup)?,
        other => {
            return Err(format!(
                "unknown problem type `{other}`; expected Z, X, Y, roll, pitch, CNMPC-R, CNMPC-F or MPC-PID, or one of them suffixed -rk4 (the RK4 prediction models)"
            ))
        }
    })
}
