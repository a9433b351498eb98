//! Emission: from a checked [`Ocp`] to Rust source text, through the tera
//! templates in `dsl/templates/`.
//!
//! The continuous dynamics enter the symbolic pool, are discretised there
//! (Euler or RK4 by substitution), differentiated exactly, and leave as
//! straight-line code with common subexpressions shared.

use std::collections::{BTreeSet, HashMap};

use crate::model::{infix, Ast, BinOp, Discretization, Ocp};
use crate::sym::{self, Id, Pool};

/// The module template.
const MODULE_TEMPLATE: &str = include_str!("../templates/module.rs.tera");

/// Longest line the emitter aims for (rustfmt's width).
const MAX_LINE: usize = 100;

/// An error of rendering (a template fault: a bug of dnmpc, not of the user).
#[derive(Debug)]
pub struct RenderError(pub String);

impl std::fmt::Display for RenderError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "dnmpc could not render the module: {}", self.0)
    }
}

impl std::error::Error for RenderError {}

/// Enters a DSL expression into the pool.
pub(crate) fn lower(pool: &mut Pool, ast: &Ast) -> Id {
    match ast {
        Ast::Num(v) => pool.num(*v),
        Ast::Sym(name, _) => pool.sym(name),
        Ast::Neg(a) => {
            let a = lower(pool, a);
            pool.neg(a)
        }
        Ast::Bin(op, a, b) => {
            let a = lower(pool, a);
            let b = lower(pool, b);
            match op {
                BinOp::Add => pool.add(a, b),
                BinOp::Sub => pool.sub(a, b),
                BinOp::Mul => pool.mul(a, b),
                BinOp::Div => pool.div(a, b),
            }
        }
        Ast::Call(f, a) => {
            let a = lower(pool, a);
            pool.call(*f, a)
        }
        Ast::Powi(a, n) => {
            let a = lower(pool, a);
            pool.powi(a, *n)
        }
    }
}

/// The symbolic model: continuous and discrete dynamics and Jacobians.
struct Symbolic {
    pool: Pool,
    continuous: Vec<Id>,
    discrete: Vec<Id>,
    /// `jac_x[i][j]`, row-major.
    jac_x: Vec<Vec<Id>>,
    /// `jac_u[i][j]`, row-major.
    jac_u: Vec<Vec<Id>>,
    /// Upper triangle of `d^2 (adj' F) / dz^2`, `z = (x, u)`: `(a, b, entry)`
    /// for the entries that are not identically zero.
    hessian: Vec<(usize, usize, Id)>,
}

/// Name of the adjoint symbol `i` in the second-order term (reserved: the
/// parser refuses user names of this form).
pub fn adjoint_name(i: usize) -> String {
    format!("adj_{i}")
}

fn symbolic(ocp: &Ocp) -> Symbolic {
    let mut pool = Pool::new();
    let continuous: Vec<Id> = ocp
        .dynamics
        .iter()
        .map(|eq| lower(&mut pool, &eq.rhs))
        .collect();
    let h = lower(&mut pool, &ocp.step);
    let x: Vec<Id> = ocp.states.iter().map(|s| pool.sym(s)).collect();
    let discrete: Vec<Id> = match ocp.discretization {
        // x+ = x + h f(x, u)   (forward Euler)
        Discretization::Euler => x
            .iter()
            .zip(&continuous)
            .map(|(&xi, &fi)| {
                let step = pool.mul(h, fi);
                pool.add(xi, step)
            })
            .collect(),
        // k1 = f(x), k2 = f(x + h/2 k1), k3 = f(x + h/2 k2), k4 = f(x + h k3),
        // x+ = x + h/6 (k1 + 2 k2 + 2 k3 + k4)   (classical RK4, input held)
        Discretization::Rk4 => {
            let two = pool.num(2.0);
            let half_h = pool.div(h, two);
            let at = |pool: &mut Pool, scale: Id, k: &[Id]| -> Vec<Id> {
                let map: HashMap<String, Id> = ocp
                    .states
                    .iter()
                    .zip(x.iter().zip(k))
                    .map(|(name, (&xi, &ki))| {
                        let d = pool.mul(scale, ki);
                        (name.clone(), pool.add(xi, d))
                    })
                    .collect();
                continuous.iter().map(|&f| pool.subst(f, &map)).collect()
            };
            let k1 = continuous.clone();
            let k2 = at(&mut pool, half_h, &k1);
            let k3 = at(&mut pool, half_h, &k2);
            let k4 = at(&mut pool, h, &k3);
            let six = pool.num(6.0);
            let h6 = pool.div(h, six);
            (0..x.len())
                .map(|i| {
                    let a = pool.mul(two, k2[i]);
                    let b = pool.mul(two, k3[i]);
                    let s = pool.add(k1[i], a);
                    let s = pool.add(s, b);
                    let s = pool.add(s, k4[i]);
                    let d = pool.mul(h6, s);
                    pool.add(x[i], d)
                })
                .collect()
        }
    };
    let jac_x = discrete
        .iter()
        .map(|&f| ocp.states.iter().map(|s| pool.diff(f, s)).collect())
        .collect();
    let jac_u = discrete
        .iter()
        .map(|&f| ocp.inputs.iter().map(|s| pool.diff(f, s)).collect())
        .collect();
    // The second-order term of the Lagrangian: L = sum_i adj_i F_i,
    // W_ab = d^2 L / dz_a dz_b over z = (x, u), exact.
    let mut lagrangian = pool.num(0.0);
    for (i, &f) in discrete.iter().enumerate() {
        let adj = pool.sym(&adjoint_name(i));
        let term = pool.mul(adj, f);
        lagrangian = pool.add(lagrangian, term);
    }
    let vars: Vec<&String> = ocp.states.iter().chain(&ocp.inputs).collect();
    let mut hessian = Vec::new();
    for (a, va) in vars.iter().enumerate() {
        let da = pool.diff(lagrangian, va);
        for (b, vb) in vars.iter().enumerate().skip(a) {
            let e = pool.diff(da, vb);
            if pool.as_num(e) != Some(0.0) {
                hessian.push((a, b, e));
            }
        }
    }
    Symbolic {
        pool,
        continuous,
        discrete,
        jac_x,
        jac_u,
        hessian,
    }
}

/// Whether every entry depends on set-up parameters only.
fn constant(pool: &Pool, entries: &[Vec<Id>], params: &[String]) -> bool {
    entries.iter().flatten().all(|&e| {
        pool.symbols(e)
            .iter()
            .all(|s| params.iter().any(|p| p == s))
    })
}

/// The first stage `k` at which every bounded state of `x_k` depends on an
/// input, from the structure of the Jacobians.
fn relative_stage(ocp: &Ocp, s: &Symbolic) -> usize {
    let nz = |e: Id| s.pool.as_num(e) != Some(0.0);
    let nx = ocp.states.len();
    // reach[i]: x_k[i] depends on u_0.
    let mut reach: Vec<bool> = (0..nx).map(|i| s.jac_u[i].iter().any(|&e| nz(e))).collect();
    let mut first = vec![None; nx];
    for k in 1..=ocp.horizon {
        for i in 0..nx {
            if reach[i] && first[i].is_none() {
                first[i] = Some(k);
            }
        }
        reach = (0..nx)
            .map(|i| (0..nx).any(|j| reach[j] && nz(s.jac_x[i][j])))
            .collect();
    }
    ocp.state_bounds
        .iter()
        .map(|b| first[b.state].unwrap_or(1))
        .max()
        .unwrap_or(1)
}

/// Indents every non-empty line by `n` spaces.
fn indent(text: &str, n: usize) -> String {
    let pad = " ".repeat(n);
    text.lines()
        .map(|l| {
            if l.is_empty() {
                String::new()
            } else {
                format!("{pad}{l}")
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Binds the names a block uses: `let [z, W] = *state;`, `let Params { m, .. } = *params;`.
fn bindings(ocp: &Ocp, used: &BTreeSet<String>, with_inputs: bool) -> Vec<String> {
    let mut out = Vec::new();
    let mut destructure = |names: &[String], place: &str| {
        if names.iter().any(|n| used.contains(n)) {
            let pats: Vec<&str> = names
                .iter()
                .map(|n| if used.contains(n) { n.as_str() } else { "_" })
                .collect();
            out.push(format!("let [{}] = *{place};", pats.join(", ")));
        }
    };
    destructure(&ocp.states, "state");
    if with_inputs {
        destructure(&ocp.inputs, "input");
        destructure(&ocp.stage_params, "stage");
    }
    let params: Vec<&str> = ocp
        .params
        .iter()
        .filter(|p| used.contains(*p))
        .map(String::as_str)
        .collect();
    if !params.is_empty() {
        let rest = if params.len() < ocp.params.len() {
            ", .."
        } else {
            ""
        };
        out.push(format!(
            "let Params {{ {}{rest} }} = *params;",
            params.join(", ")
        ));
    }
    out
}

/// Straight-line code for `outputs` of a function with the arguments
/// `state, input, stage, params`: bindings of the names used (unused
/// arguments silenced), temporaries, and one Rust expression per output;
/// also the set of symbols used.
fn code(ocp: &Ocp, pool: &Pool, outputs: &[Id]) -> (Vec<String>, Vec<String>, BTreeSet<String>) {
    let used = used_symbols(pool, outputs);
    let c = sym::emit(pool, outputs, &|s: &str| s.to_string(), "tmp", MAX_LINE);
    let mut lines = bindings(ocp, &used, true);
    silence_unused(ocp, &mut lines, &used);
    for (name, expr) in &c.temps {
        lines.push(format!("let {name} = {expr};"));
    }
    (lines, c.outputs, used)
}

/// Marks the unused function arguments so that the code compiles warning-free.
fn silence_unused(ocp: &Ocp, lines: &mut Vec<String>, used: &BTreeSet<String>) {
    let any = |names: &[String]| names.iter().any(|n| used.contains(n));
    if !any(&ocp.states) {
        lines.insert(0, "let _ = state;".into());
    }
    if !any(&ocp.inputs) {
        lines.insert(0, "let _ = input;".into());
    }
    if !any(&ocp.stage_params) {
        lines.insert(0, "let _ = stage;".into());
    }
    if !any(&ocp.params) {
        lines.insert(0, "let _ = params;".into());
    }
}

fn used_symbols(pool: &Pool, ids: &[Id]) -> BTreeSet<String> {
    let mut used = BTreeSet::new();
    for &o in ids {
        used.extend(pool.symbols(o));
    }
    used
}

fn array_body(ocp: &Ocp, pool: &Pool, ids: &[Id]) -> String {
    let (mut lines, exprs, _) = code(ocp, pool, ids);
    lines.push(format!("[{}]", exprs.join(", ")));
    indent(&lines.join("\n"), 4)
}

fn jacobians_body(ocp: &Ocp, s: &Symbolic) -> String {
    let nx = ocp.states.len();
    let nu = ocp.inputs.len();
    let mut ids = s.discrete.clone();
    ids.extend(s.jac_x.iter().flatten());
    ids.extend(s.jac_u.iter().flatten());
    let (mut lines, exprs, _) = code(ocp, &s.pool, &ids);
    let (f, rest) = exprs.split_at(nx);
    let (ax, au) = rest.split_at(nx * nx);
    lines.push("*jac_x = [[0.0; NX]; NX];".into());
    for (k, e) in ax.iter().enumerate() {
        if s.pool.as_num(s.jac_x[k / nx][k % nx]) != Some(0.0) {
            lines.push(format!("jac_x[{}][{}] = {e};", k / nx, k % nx));
        }
    }
    lines.push("*jac_u = [[0.0; NU]; NX];".into());
    for (k, e) in au.iter().enumerate() {
        if s.pool.as_num(s.jac_u[k / nu][k % nu]) != Some(0.0) {
            lines.push(format!("jac_u[{}][{}] = {e};", k / nu, k % nu));
        }
    }
    lines.push(format!("[{}]", f.join(", ")));
    indent(&lines.join("\n"), 4)
}

fn hessian_body(ocp: &Ocp, s: &Symbolic) -> String {
    let ids: Vec<Id> = s.hessian.iter().map(|&(_, _, e)| e).collect();
    let (mut lines, exprs, used) = code(ocp, &s.pool, &ids);
    let nx = ocp.states.len();
    let adj: Vec<String> = (0..nx).map(adjoint_name).collect();
    if adj.iter().any(|a| used.contains(a)) {
        let pats: Vec<&str> = adj
            .iter()
            .map(|a| if used.contains(a) { a.as_str() } else { "_" })
            .collect();
        lines.insert(0, format!("let [{}] = *adjoint;", pats.join(", ")));
    } else {
        lines.insert(0, "let _ = adjoint;".into());
    }
    lines.push("*lag_hess = [[0.0; NX + NU]; NX + NU];".into());
    for (&(a, b, _), e) in s.hessian.iter().zip(&exprs) {
        lines.push(format!("lag_hess[{a}][{b}] = {e};"));
        if a != b {
            lines.push(format!("lag_hess[{b}][{a}] = lag_hess[{a}][{b}];"));
        }
    }
    indent(&lines.join("\n"), 4)
}

fn ocp_data_body(ocp: &Ocp, first_stage: usize) -> String {
    let mut pool = Pool::new();
    let inf = |lower: bool| {
        if lower {
            "f64::NEG_INFINITY"
        } else {
            "f64::INFINITY"
        }
    };
    // Collect every expression, then emit them together.
    let mut ids = Vec::new();
    let mut push = |pool: &mut Pool, a: &Ast| {
        let id = lower(pool, a);
        ids.push(id);
        ids.len() - 1
    };
    let q: Vec<usize> = ocp.cost.q.iter().map(|a| push(&mut pool, a)).collect();
    let p: Vec<usize> = ocp.cost.p.iter().map(|a| push(&mut pool, a)).collect();
    let r: Vec<usize> = ocp.cost.r.iter().map(|a| push(&mut pool, a)).collect();
    let u_ref: Vec<usize> = ocp.cost.u_ref.iter().map(|a| push(&mut pool, a)).collect();
    let ub: Vec<Option<(usize, usize)>> = (0..ocp.inputs.len())
        .map(|i| {
            ocp.input_bounds
                .iter()
                .find(|b| b.input == i)
                .map(|b| (push(&mut pool, &b.lower), push(&mut pool, &b.upper)))
        })
        .collect();
    let xb: Vec<(usize, usize)> = ocp
        .state_bounds
        .iter()
        .map(|b| (push(&mut pool, &b.lower), push(&mut pool, &b.upper)))
        .collect();
    let soft: Vec<Option<(usize, usize)>> = ocp
        .state_bounds
        .iter()
        .map(|b| {
            b.soft
                .as_ref()
                .map(|(c1, c2)| (push(&mut pool, c1), push(&mut pool, c2)))
        })
        .collect();
    // Input constraints: the declared bounds, or none (infinite) when `off`.
    let icb: Vec<Option<(usize, usize)>> = ocp
        .input_constraints
        .iter()
        .map(|c| (!c.off).then(|| (push(&mut pool, &c.lower), push(&mut pool, &c.upper))))
        .collect();
    let used = used_symbols(&pool, &ids);
    let c = sym::emit(&pool, &ids, &|s: &str| s.to_string(), "tmp", MAX_LINE);
    let mut lines = bindings(ocp, &used, false);
    if used.is_empty() {
        lines.push("let _ = params;".into());
    }
    for (name, expr) in &c.temps {
        lines.push(format!("let {name} = {expr};"));
    }
    let e = |i: usize| c.outputs[i].clone();
    // One side of optional bounds: the bound's expression, or -inf / inf.
    let side = |v: &[Option<(usize, usize)>], lower: bool| -> Vec<String> {
        v.iter()
            .map(|b| match b {
                Some((l, u)) => e(if lower { *l } else { *u }),
                None => inf(lower).into(),
            })
            .collect()
    };
    let ic_lb = side(&icb, true);
    let ic_ub = side(&icb, false);
    let list = |v: &[usize]| v.iter().map(|&i| e(i)).collect::<Vec<_>>().join(", ");
    let u_lb = side(&ub, true);
    let u_ub = side(&ub, false);
    let x_lb: Vec<String> = xb.iter().map(|&(l, _)| e(l)).collect();
    let x_ub: Vec<String> = xb.iter().map(|&(_, u)| e(u)).collect();
    let is_soft: Vec<&str> = soft
        .iter()
        .map(|s| if s.is_some() { "true" } else { "false" })
        .collect();
    let l1: Vec<String> = soft
        .iter()
        .map(|s| s.map(|(a, _)| e(a)).unwrap_or_else(|| "0.0".into()))
        .collect();
    let l2: Vec<String> = soft
        .iter()
        .map(|s| s.map(|(_, b)| e(b)).unwrap_or_else(|| "0.0".into()))
        .collect();
    lines.push("OcpData {".into());
    for (field, value) in [
        ("q", list(&q)),
        ("p_term", list(&p)),
        ("r", list(&r)),
        ("u_ref", list(&u_ref)),
        ("u_lb", u_lb.join(", ")),
        ("u_ub", u_ub.join(", ")),
        ("x_lb", x_lb.join(", ")),
        ("x_ub", x_ub.join(", ")),
        ("soft", is_soft.join(", ")),
        ("soft_l1", l1.join(", ")),
        ("soft_l2", l2.join(", ")),
        ("ic_lb", ic_lb.join(", ")),
        ("ic_ub", ic_ub.join(", ")),
    ] {
        lines.push(format!("    {field}: [{value}],"));
    }
    lines.push(format!("    first_bounded_stage: {first_stage},"));
    lines.push("}".into());
    indent(&lines.join("\n"), 4)
}

/// Body of the generated `input_constraints(params)`: for constraint j,
/// `rows[j][i] = d expr_j / d u_i` and `offset[j] = expr_j(u = 0)` (so that
/// `expr_j = rows[j] . u + offset[j]`, exactly: `expr_j` is affine in `u`,
/// checked by the parser), and the declared bounds.
fn input_constraints_body(ocp: &Ocp) -> String {
    let mut pool = Pool::new();
    let mut ids = Vec::new();
    let zero = pool.num(0.0);
    let at_zero: HashMap<String, Id> = ocp.inputs.iter().map(|u| (u.clone(), zero)).collect();
    for c in &ocp.input_constraints {
        let e = lower(&mut pool, &c.expr);
        for u in &ocp.inputs {
            ids.push(pool.diff(e, u));
        }
        ids.push(pool.subst(e, &at_zero));
        ids.push(lower(&mut pool, &c.lower));
        ids.push(lower(&mut pool, &c.upper));
    }
    let used = used_symbols(&pool, &ids);
    let c = sym::emit(&pool, &ids, &|s: &str| s.to_string(), "tmp", MAX_LINE);
    let mut lines = bindings(ocp, &used, false);
    if used.is_empty() {
        lines.push("let _ = params;".into());
    }
    for (name, expr) in &c.temps {
        lines.push(format!("let {name} = {expr};"));
    }
    let nu = ocp.inputs.len();
    let per = nu + 3;
    let nic = ocp.input_constraints.len();
    let rows: Vec<String> = (0..nic)
        .map(|j| format!("[{}]", c.outputs[j * per..j * per + nu].join(", ")))
        .collect();
    let col = |o: usize| {
        (0..nic)
            .map(|j| c.outputs[j * per + nu + o].clone())
            .collect::<Vec<_>>()
            .join(", ")
    };
    lines.push("InputConstraints {".into());
    lines.push(format!("    rows: [{}],", rows.join(", ")));
    lines.push(format!("    offset: [{}],", col(0)));
    lines.push(format!("    lower: [{}],", col(1)));
    lines.push(format!("    upper: [{}],", col(2)));
    lines.push("}".into());
    indent(&lines.join("\n"), 4)
}

fn quoted(names: &[String]) -> String {
    names
        .iter()
        .map(|n| format!("\"{n}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Renders the module text of a declaration.
pub fn render(ocp: &Ocp) -> Result<String, RenderError> {
    let s = symbolic(ocp);
    let first_stage = ocp.bounded_from.unwrap_or_else(|| relative_stage(ocp, &s));
    let step = infix(&ocp.step);
    let discretization_doc = match ocp.discretization {
        Discretization::Euler => {
            format!("forward Euler, `x_(k+1) = x_k + {step} f(x_k, u_k)`.")
        }
        Discretization::Rk4 => format!(
            "one classical RK4 step of length `{step}` with the input held, \
             `x_(k+1) = x_k + {step}/6 (k1 + 2 k2 + 2 k3 + k4)`."
        ),
    };
    let equations: Vec<String> = ocp
        .dynamics
        .iter()
        .map(|eq| {
            let text = format!("d({})/dt = {}", ocp.states[eq.state], infix(&eq.rhs));
            if eq.doc.is_empty() {
                text
            } else {
                format!("{text}    {}", eq.doc.join(" "))
            }
        })
        .collect();

    let mut ctx = tera::Context::new();
    ctx.insert("version", env!("CARGO_PKG_VERSION"));
    ctx.insert("name", &ocp.name);
    ctx.insert("doc", &ocp.doc);
    ctx.insert("states", &ocp.states);
    ctx.insert("inputs", &ocp.inputs);
    ctx.insert("params", &ocp.params);
    ctx.insert("stage_params", &ocp.stage_params);
    let outputs: Vec<&String> = ocp.outputs.iter().map(|&i| &ocp.states[i]).collect();
    ctx.insert("outputs", &outputs);
    ctx.insert("horizon", &ocp.horizon);
    ctx.insert("equations", &equations);
    ctx.insert("discretization_doc", &discretization_doc);
    ctx.insert("nx", &ocp.states.len());
    ctx.insert("nu", &ocp.inputs.len());
    ctx.insert("ny", &ocp.outputs.len());
    ctx.insert("np", &ocp.params.len());
    ctx.insert("nsp", &ocp.stage_params.len());
    ctx.insert("nsb", &ocp.state_bounds.len());
    ctx.insert("state_names", &quoted(&ocp.states));
    ctx.insert("input_names", &quoted(&ocp.inputs));
    ctx.insert("param_names", &quoted(&ocp.params));
    ctx.insert("stage_param_names", &quoted(&ocp.stage_params));
    let join = |v: &mut dyn Iterator<Item = String>| v.collect::<Vec<_>>().join(", ");
    ctx.insert(
        "output_index",
        &join(&mut ocp.outputs.iter().map(|i| i.to_string())),
    );
    ctx.insert(
        "bounded_states",
        &join(&mut ocp.state_bounds.iter().map(|b| b.state.to_string())),
    );
    ctx.insert("bounded_from_declared", &ocp.bounded_from.is_some());
    ctx.insert("first_bounded_stage", &first_stage);
    let a_constant = constant(&s.pool, &s.jac_x, &ocp.params);
    let b_constant = constant(&s.pool, &s.jac_u, &ocp.params);
    ctx.insert("a_constant", &a_constant);
    ctx.insert("b_constant", &b_constant);
    // The solver's memory, from the library's layout of it (the header
    // states it; the module checks it against `size_of` when compiled).
    let (params_bytes, params_align) = dnmpc_solver::MemorySizes::f64_params(ocp.params.len());
    let memory = dnmpc_solver::MemorySizes {
        nx: ocp.states.len(),
        nu: ocp.inputs.len(),
        ny: ocp.outputs.len(),
        nsp: ocp.stage_params.len(),
        nsb: ocp.state_bounds.len(),
        nic: ocp.input_constraints.len(),
        n: ocp.horizon,
        a_constant,
        b_constant,
        params_bytes,
        params_align,
    };
    ctx.insert("solver_bytes", &dnmpc_solver::solver_bytes(&memory));
    ctx.insert(
        "hessian_exact",
        &(ocp.hessian == crate::model::Hessian::Exact),
    );
    ctx.insert("exact_hessian_after", &ocp.exact_hessian_after);
    ctx.insert(
        "param_fields",
        &join(&mut ocp.params.iter().map(|p| format!("self.{p}"))),
    );
    let bodies = [
        ("continuous_body", array_body(ocp, &s.pool, &s.continuous)),
        ("discrete_body", array_body(ocp, &s.pool, &s.discrete)),
        ("jacobians_body", jacobians_body(ocp, &s)),
        ("hessian_body", hessian_body(ocp, &s)),
    ];
    // The elementary functions are imported only where the model calls one.
    let ocp_data = ocp_data_body(ocp, first_stage);
    let input_constraints = input_constraints_body(ocp);
    let uses_math = bodies.iter().any(|(_, b)| b.contains("math::"))
        || ocp_data.contains("math::")
        || input_constraints.contains("math::");
    ctx.insert("uses_math", &uses_math);
    for (key, body) in &bodies {
        ctx.insert(*key, body);
    }
    ctx.insert("hessian_entries", &s.hessian.len());
    ctx.insert(
        "output_body",
        &join(&mut ocp.outputs.iter().map(|i| format!("state[{i}]"))),
    );
    ctx.insert("ocp_data_body", &ocp_data);
    ctx.insert("nic", &ocp.input_constraints.len());
    let ic_names: Vec<String> = ocp
        .input_constraints
        .iter()
        .map(|c| c.name.clone())
        .collect();
    ctx.insert("input_constraint_names", &quoted(&ic_names));
    let ic_docs: Vec<String> = ocp
        .input_constraints
        .iter()
        .map(|c| {
            let text = format!(
                "{} <= {} = {} <= {}{}",
                infix(&c.lower),
                c.name,
                infix(&c.expr),
                infix(&c.upper),
                if c.off { "  (off by default)" } else { "" }
            );
            if c.doc.is_empty() {
                text
            } else {
                format!("{text}    {}", c.doc.join(" "))
            }
        })
        .collect();
    ctx.insert("input_constraint_docs", &ic_docs);
    ctx.insert("input_constraints_body", &input_constraints);
    let mut text = tera::Tera::one_off(MODULE_TEMPLATE, &ctx, false)
        .map_err(|e| RenderError(format!("{e:?}")))?;
    if !text.ends_with('\n') {
        text.push('\n');
    }
    Ok(text)
}
