//! The model IR: what a declaration says, checked and resolved.
//!
//! [`crate::parse`] turns the macro's tokens into an [`Ocp`]; every name in it
//! has been resolved, so the emitter never meets an unknown symbol.

use proc_macro2::Span;

/// A scalar expression as written in the DSL, before it enters the symbolic
/// pool. Symbols are resolved names (states, inputs, parameters).
#[derive(Clone, Debug)]
pub enum Ast {
    /// A numeric literal.
    Num(f64),
    /// A declared symbol, with where it was written.
    Sym(String, Span),
    /// `a + b`, `a - b`, `a * b`, `a / b`.
    Bin(BinOp, Box<Ast>, Box<Ast>),
    /// `-a`.
    Neg(Box<Ast>),
    /// `sin(a)`, `cos(a)`, `tan(a)`, `sqrt(a)`, `exp(a)`.
    Call(Func, Box<Ast>),
    /// `powi(a, n)`: an integer power.
    Powi(Box<Ast>, i32),
}

/// A binary operator of the DSL.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    /// Addition.
    Add,
    /// Subtraction.
    Sub,
    /// Multiplication.
    Mul,
    /// Division.
    Div,
}

pub use crate::sym::Func;

/// How the continuous dynamics become the prediction model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Discretization {
    /// `x_{k+1} = x_k + h f(x_k, u_k)`, as the paper prints (15) and (16).
    Euler,
    /// One classical Runge–Kutta step of length h with the input held.
    Rk4,
}

/// The default of `exact_hessian_after` when a declaration does not give it.
pub const DEFAULT_EXACT_HESSIAN_AFTER: usize = 10;

/// The Hessian approximation of the generated SQP (acados' `hessian_approx`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Hessian {
    /// Gauss-Newton `2 S' Q S + 2 R` (the cost is least squares); a solve
    /// switches to the exact Hessian after `Options::exact_hessian_after`
    /// iterations if it has not converged by then.
    #[default]
    GaussNewton,
    /// The exact Hessian of the Lagrangian (convexified per stage where it is
    /// not positive definite, `Options::projection`) from the
    /// first iteration, in both solve modes: for large-residual problems,
    /// where Gauss-Newton converges slowly and its real-time iterates drift.
    Exact,
}

/// One equation `d(state)/dt = rhs`.
#[derive(Clone, Debug)]
pub struct Equation {
    /// Index of the state in [`Ocp::states`].
    pub state: usize,
    /// The right-hand side.
    pub rhs: Ast,
    /// The doc comments written above the equation (its equation number, say).
    pub doc: Vec<String>,
}

/// Box bounds on one input.
#[derive(Clone, Debug)]
pub struct InputBound {
    /// Index of the input in [`Ocp::inputs`].
    pub input: usize,
    /// Lower bound, an expression of set-up parameters.
    pub lower: Ast,
    /// Upper bound.
    pub upper: Ast,
}

/// Box bounds on one state component, hard or soft.
#[derive(Clone, Debug)]
pub struct StateBound {
    /// Index of the state in [`Ocp::states`].
    pub state: usize,
    /// Lower bound, an expression of set-up parameters.
    pub lower: Ast,
    /// Upper bound.
    pub upper: Ast,
    /// `Some((c1, c2))` for a soft bound with penalty `c1 s + c2 s^2` on the
    /// slack `s >= 0`; `None` for a hard bound.
    pub soft: Option<(Ast, Ast)>,
}

/// A general linear input constraint `lower <= expr(u; p) <= upper` (one row
/// per stage `k = 0..N-1`), `expr` affine in the inputs with coefficients of
/// set-up parameters, checked by the parser.
#[derive(Clone, Debug)]
pub struct InputConstraint {
    /// Its name (`w1_sq`), for the generated name table.
    pub name: String,
    /// The doc comments written above it (its equation, say).
    pub doc: Vec<String>,
    /// The constrained expression, affine in the inputs.
    pub expr: Ast,
    /// Lower bound, an expression of set-up parameters.
    pub lower: Ast,
    /// Upper bound.
    pub upper: Ast,
    /// Declared `off`: the generated `ocp_data` leaves the row out (infinite
    /// bounds); the declared bounds are in the generated `input_constraints`.
    pub off: bool,
}

/// One output: a state, or `name = expression`.
#[derive(Clone, Debug)]
pub struct Output {
    /// Its name (the state's, or the one declared).
    pub name: String,
    /// Its expression (a state output: the state's symbol).
    pub expr: Ast,
    /// The state it is, for a plain state output.
    pub state: Option<usize>,
}

/// A path constraint `lower <= c(x_k, u_k, sp_k) <= upper` of the states,
/// inputs, stage and set-up parameters, hard or soft, on the stages
/// `stages.0 ..= stages.1`; a row of the solver's bounded rows beside the
/// state bounds.
#[derive(Clone, Debug)]
pub struct PathConstraint {
    /// Its name.
    pub name: String,
    /// The doc comments written above it.
    pub doc: Vec<String>,
    /// The constrained expression.
    pub expr: Ast,
    /// Lower bound, an expression of set-up parameters.
    pub lower: Ast,
    /// Upper bound.
    pub upper: Ast,
    /// `Some((c1, c2))` for a soft constraint with slack penalty `c1 s + c2 s^2`.
    pub soft: Option<(Ast, Ast)>,
    /// The first and last stage (`at`; default all: 1 ..= N for a
    /// constraint of the states, 0 ..= N-1 for one of the inputs or stage
    /// parameters too).
    pub stages: (usize, usize),
    /// It depends on an input (a mixed row: `dc/du_k` in the QP, stage 0 on).
    pub mixed: bool,
}

/// The least-squares cost: `sum_k ||y_k - r_k||_Q^2 + ||u_k - u_ref||_R^2`
/// plus the terminal `||y_N - r_N||_P^2` (the paper's (13)).
#[derive(Clone, Debug)]
pub struct Cost {
    /// Diagonal of Q, one entry per output.
    pub q: Vec<Ast>,
    /// Diagonal of R, one entry per input.
    pub r: Vec<Ast>,
    /// Diagonal of P, one entry per terminal output.
    pub p: Vec<Ast>,
    /// The input reference, one entry per input (0 when not given).
    pub u_ref: Vec<Ast>,
}

/// A checked optimal-control-problem declaration.
#[derive(Clone, Debug)]
pub struct Ocp {
    /// The declared name, a Rust type name (`ZAgent`).
    pub name: String,
    /// The module name derived from it (`z_agent`).
    pub module: String,
    /// Doc comments written above the declaration.
    pub doc: Vec<String>,
    /// State names, in order.
    pub states: Vec<String>,
    /// Input names, in order.
    pub inputs: Vec<String>,
    /// Set-up parameter names (values come from the user's configuration).
    pub params: Vec<String>,
    /// Per-stage parameter names (known sequences over the horizon).
    pub stage_params: Vec<String>,
    /// One equation per state, in state order.
    pub dynamics: Vec<Equation>,
    /// The discretisation.
    pub discretization: Discretization,
    /// Its step, an expression of set-up parameters.
    pub step: Ast,
    /// The horizon N, at least 1.
    pub horizon: usize,
    /// The Hessian approximation (`hessian: gauss_newton | exact`, optional).
    pub hessian: Hessian,
    /// The Gauss-Newton SQP iteration from which a solve that has not
    /// converged switches to the exact Hessian (`exact_hessian_after: n`,
    /// optional, default [`DEFAULT_EXACT_HESSIAN_AFTER`]): the default of
    /// the generated `Options::exact_hessian_after`.
    pub exact_hessian_after: usize,
    /// The lifted Gauss-Newton iterations a cold solve starts with
    /// (`cold_start: lifted(n)`, optional; 0, `single_shooting`, by default):
    /// the default of the generated `Options::lifted_iterations`.
    pub lifted_iterations: usize,
    /// The declared Anderson acceleration depth (`anderson: m`, optional):
    /// the default of the generated `Options::anderson_depth`; `None` keeps
    /// the solver's.
    pub anderson_depth: Option<usize>,
    /// The QPs a cold single-shooting solve runs with the soft rows'
    /// penalties off (`soft_rows_after: n`, optional; 0, off, by default):
    /// the default of the generated `Options::soft_rows_after`.
    pub soft_rows_after: usize,
    /// Indices of the output states (`states.len()` for an output that is
    /// an expression).
    pub outputs: Vec<usize>,
    /// `stage_weights: true`: the solver keeps the weights of every stage,
    /// settable at run time (`Solver::set_stage_weights`).
    pub stage_weights: bool,
    /// Every output is a state and no terminal outputs are declared: the
    /// generated module keeps `y = x[OUTPUT_INDEX]` (and the solver its
    /// linear and constant-A paths).
    pub state_outputs: bool,
    /// The stage outputs `y_k = h(x_k, u_k, s_k)`, in order (a state output
    /// is its symbol).
    pub output_exprs: Vec<Output>,
    /// The terminal outputs `y_N = h_N(x_N)` (`terminal: { outputs: [...] }`,
    /// else the stage outputs), `NYE` of them (any count, 0: no terminal cost).
    pub terminal_outputs: Vec<Output>,
    /// The cost.
    pub cost: Cost,
    /// Input bounds (inputs not listed are unbounded).
    pub input_bounds: Vec<InputBound>,
    /// State bounds, in the order written.
    pub state_bounds: Vec<StateBound>,
    /// General linear input constraints, in the order written.
    pub input_constraints: Vec<InputConstraint>,
    /// Path constraints of the states, in the order written (bounded rows
    /// after the state bounds).
    pub path_constraints: Vec<PathConstraint>,
    /// The first stage at which the state bounds hold, when the declaration
    /// fixes it (`from k`); otherwise the generator takes the first stage at
    /// which the bounded states depend on an input.
    pub bounded_from: Option<usize>,
}

/// Converts a Rust type name (`CnmpcF`, `ZAgent`) to a module name
/// (`cnmpc_f`, `z_agent`).
pub fn snake_case(name: &str) -> String {
    let mut out = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

/// Writes an expression as readable infix maths, for doc comments
/// (`-g + (T - Az*W)/m`).
pub fn infix(ast: &Ast) -> String {
    fn prec(a: &Ast) -> u8 {
        match a {
            Ast::Bin(BinOp::Add | BinOp::Sub, ..) => 1,
            Ast::Bin(BinOp::Mul | BinOp::Div, ..) => 2,
            Ast::Neg(_) => 3,
            Ast::Num(v) if *v < 0.0 => 3,
            _ => 4,
        }
    }
    fn wrap(a: &Ast, min: u8) -> String {
        let s = infix(a);
        if prec(a) < min {
            format!("({s})")
        } else {
            s
        }
    }
    match ast {
        Ast::Num(v) => format!("{v}"),
        Ast::Sym(name, _) => name.clone(),
        Ast::Neg(a) => format!("-{}", wrap(a, 3)),
        Ast::Call(f, a) => format!("{}({})", f.name(), infix(a)),
        Ast::Powi(a, n) => format!("{}^{n}", wrap(a, 4)),
        Ast::Bin(op, a, b) => match op {
            BinOp::Add => format!("{} + {}", wrap(a, 1), wrap(b, 1)),
            BinOp::Sub => format!("{} - {}", wrap(a, 1), wrap(b, 2)),
            BinOp::Mul => format!("{}*{}", wrap(a, 2), wrap(b, 3)),
            BinOp::Div => format!("{}/{}", wrap(a, 2), wrap(b, 3)),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::snake_case;

    #[test]
    fn snake_case_of_type_names() {
        assert_eq!(snake_case("ZAgent"), "z_agent");
        assert_eq!(snake_case("CnmpcF"), "cnmpc_f");
        assert_eq!(snake_case("MpcPid"), "mpc_pid");
        assert_eq!(snake_case("CartPole"), "cart_pole");
    }
}
