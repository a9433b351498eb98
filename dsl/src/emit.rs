//! Emission: from a checked [`Ocp`] to Rust source text, through the tera
//! templates in `dsl/templates/`.
//!
//! The continuous dynamics enter the symbolic pool, are discretised there
//! (Euler or RK4 by substitution), differentiated exactly, and leave as
//! straight-line code with common subexpressions shared.

use std::collections::{BTreeSet, HashMap};

use crate::model::{infix, Ast, BinOp, Discretization, Ocp, Output};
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

/// The bodies of `path_constraints` and `path_constraint_hessian`: every
/// bounded row, the state bounds (`c = x_b`) then the path constraints.
fn path_constraint_bodies(ocp: &Ocp) -> [String; 2] {
    let rows: Vec<Ast> = ocp
        .state_bounds
        .iter()
        .map(|b| Ast::Sym(ocp.states[b.state].clone(), proc_macro2::Span::call_site()))
        .chain(ocp.path_constraints.iter().map(|c| c.expr.clone()))
        .collect();
    let refs: Vec<&Ast> = rows.iter().collect();
    let [_, jac, hess] = function_bodies(ocp, &refs, true, "*jac = [[0.0; NX + NU]; NSB];");
    [jac, hess]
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
    // A path constraint's row is nonzero from the first stage at which one
    // of its states depends on an input (a mixed one's from stage 0, apart
    // from this stage).
    let path = ocp.path_constraints.iter().filter(|c| !c.mixed).map(|c| {
        let mut pool = Pool::new();
        let e = lower(&mut pool, &c.expr);
        (0..nx)
            .filter(|&i| {
                let d = pool.diff(e, &ocp.states[i]);
                pool.as_num(d) != Some(0.0)
            })
            .filter_map(|i| first[i])
            .min()
            .unwrap_or(1)
    });
    ocp.state_bounds
        .iter()
        .map(|b| first[b.state].unwrap_or(1))
        .chain(path)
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
    code_with(ocp, pool, outputs, true)
}

/// [`code`], for a function of `state, params` only when `with_inputs` is false.
fn code_with(
    ocp: &Ocp,
    pool: &Pool,
    outputs: &[Id],
    with_inputs: bool,
) -> (Vec<String>, Vec<String>, BTreeSet<String>) {
    let used = used_symbols(pool, outputs);
    let c = sym::emit(pool, outputs, &|s: &str| s.to_string(), "tmp", MAX_LINE);
    let mut lines = bindings(ocp, &used, with_inputs);
    silence_unused(ocp, &mut lines, &used, with_inputs);
    for (name, expr) in &c.temps {
        lines.push(format!("let {name} = {expr};"));
    }
    (lines, c.outputs, used)
}

/// Marks the unused function arguments so that the code compiles warning-free.
fn silence_unused(ocp: &Ocp, lines: &mut Vec<String>, used: &BTreeSet<String>, with_inputs: bool) {
    let any = |names: &[String]| names.iter().any(|n| used.contains(n));
    if !any(&ocp.states) {
        lines.insert(0, "let _ = state;".into());
    }
    if with_inputs && !any(&ocp.inputs) {
        lines.insert(0, "let _ = input;".into());
    }
    if with_inputs && !any(&ocp.stage_params) {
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

/// The bodies of the output functions of outputs that are expressions
/// (`with_inputs`: the stage outputs, of `state, input, stage, params`;
/// else the terminal ones, of `state, params`): the values, the values
/// with the Jacobian `jac[i][j] = dy_i/dz_j` (z = (x, u)), and the
/// second-order term `lag_hess[a][b] += sum_i weight_i d2y_i/dz_a dz_b`.
fn output_bodies(ocp: &Ocp, outputs: &[Output], with_inputs: bool) -> [String; 3] {
    let exprs: Vec<&Ast> = outputs.iter().map(|o| &o.expr).collect();
    let jac_init = if with_inputs {
        "*jac = [[0.0; NX + NU]; NY];"
    } else {
        "*jac = [[0.0; NX + NU]; NYE];"
    };
    function_bodies(ocp, &exprs, with_inputs, jac_init)
}

/// [`output_bodies`] for any expressions, `jac_init` zeroing the Jacobian.
fn function_bodies(ocp: &Ocp, exprs: &[&Ast], with_inputs: bool, jac_init: &str) -> [String; 3] {
    let mut pool = Pool::new();
    let ys: Vec<Id> = exprs.iter().map(|e| lower(&mut pool, e)).collect();
    let vars: Vec<&String> = if with_inputs {
        ocp.states.iter().chain(&ocp.inputs).collect()
    } else {
        ocp.states.iter().collect()
    };
    let jac: Vec<Vec<Id>> = ys
        .iter()
        .map(|&y| vars.iter().map(|v| pool.diff(y, v)).collect())
        .collect();
    let mut weighted = pool.num(0.0);
    for (i, &y) in ys.iter().enumerate() {
        let w = pool.sym(&adjoint_name(i));
        let term = pool.mul(w, y);
        weighted = pool.add(weighted, term);
    }
    let mut hess = Vec::new();
    for (a, va) in vars.iter().enumerate() {
        let da = pool.diff(weighted, va);
        for (b, vb) in vars.iter().enumerate().skip(a) {
            let e = pool.diff(da, vb);
            if pool.as_num(e) != Some(0.0) {
                hess.push((a, b, e));
            }
        }
    }
    // Values.
    let (mut lines, exprs, _) = code_with(ocp, &pool, &ys, with_inputs);
    lines.push(format!("[{}]", exprs.join(", ")));
    let values = indent(&lines.join("\n"), 4);
    // Values and Jacobian.
    let mut ids = ys.clone();
    ids.extend(jac.iter().flatten());
    let (mut lines, exprs, _) = code_with(ocp, &pool, &ids, with_inputs);
    let (y, j) = exprs.split_at(ys.len());
    lines.push(jac_init.into());
    let nv = vars.len();
    for (k, e) in j.iter().enumerate() {
        if pool.as_num(jac[k / nv][k % nv]) != Some(0.0) {
            lines.push(format!("jac[{}][{}] = {e};", k / nv, k % nv));
        }
    }
    lines.push(format!("[{}]", y.join(", ")));
    let jacobian = indent(&lines.join("\n"), 4);
    // Second-order term.
    let ids: Vec<Id> = hess.iter().map(|&(_, _, e)| e).collect();
    let (mut lines, exprs, used) = code_with(ocp, &pool, &ids, with_inputs);
    let w: Vec<String> = (0..ys.len()).map(adjoint_name).collect();
    if w.iter().any(|a| used.contains(a)) {
        let pats: Vec<&str> = w
            .iter()
            .map(|a| if used.contains(a) { a.as_str() } else { "_" })
            .collect();
        lines.insert(0, format!("let [{}] = *weight;", pats.join(", ")));
    } else {
        lines.insert(0, "let _ = weight;".into());
    }
    if hess.is_empty() {
        lines.insert(0, "let _ = lag_hess;".into());
    }
    for (&(a, b, _), e) in hess.iter().zip(&exprs) {
        lines.push(format!("lag_hess[{a}][{b}] += {e};"));
        if a != b {
            lines.push(format!("lag_hess[{b}][{a}] += {e};"));
        }
    }
    let hessian = indent(&lines.join("\n"), 4);
    [values, jacobian, hessian]
}

/// A bounded row's lower and upper bound and soft penalties.
type BoundedRow<'a> = (&'a Ast, &'a Ast, Option<&'a (Ast, Ast)>);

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
    // The bounded rows: the state bounds, then the path constraints.
    let rows: Vec<BoundedRow> = ocp
        .state_bounds
        .iter()
        .map(|b| (&b.lower, &b.upper, b.soft.as_ref()))
        .chain(
            ocp.path_constraints
                .iter()
                .map(|c| (&c.lower, &c.upper, c.soft.as_ref())),
        )
        .collect();
    let xb: Vec<(usize, usize)> = rows
        .iter()
        .map(|b| (push(&mut pool, b.0), push(&mut pool, b.1)))
        .collect();
    let soft: Vec<Option<(usize, usize)>> = rows
        .iter()
        .map(|b| {
            b.2.map(|(c1, c2)| (push(&mut pool, c1), push(&mut pool, c2)))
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
    let describe = |o: &Output| match o.state {
        Some(_) => o.name.clone(),
        None => format!("{} = {}", o.name, infix(&o.expr)),
    };
    let outputs: Vec<String> = ocp.output_exprs.iter().map(describe).collect();
    ctx.insert("outputs", &outputs);
    let terminal: Vec<String> = ocp.terminal_outputs.iter().map(describe).collect();
    ctx.insert("terminal_outputs", &terminal);
    ctx.insert("state_outputs", &ocp.state_outputs);
    ctx.insert("stage_weights", &ocp.stage_weights);
    ctx.insert("horizon", &ocp.horizon);
    ctx.insert("equations", &equations);
    ctx.insert("discretization_doc", &discretization_doc);
    ctx.insert("nx", &ocp.states.len());
    ctx.insert("nu", &ocp.inputs.len());
    ctx.insert("ny", &ocp.outputs.len());
    ctx.insert("nye", &ocp.terminal_outputs.len());
    ctx.insert(
        "terminal_apart",
        &(ocp.terminal_outputs.len() != ocp.outputs.len()),
    );
    ctx.insert("np", &ocp.params.len());
    ctx.insert("nsp", &ocp.stage_params.len());
    let nsb = ocp.state_bounds.len() + ocp.path_constraints.len();
    ctx.insert("nsb", &nsb);
    ctx.insert("plain_bounds", &ocp.path_constraints.is_empty());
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
        &join(
            &mut ocp
                .state_bounds
                .iter()
                .map(|b| b.state.to_string())
                .chain(ocp.path_constraints.iter().map(|_| "NX".to_string())),
        ),
    );
    ctx.insert(
        "bound_stages",
        &join(
            &mut ocp
                .state_bounds
                .iter()
                .map(|_| "(0, usize::MAX)".to_string())
                .chain(
                    ocp.path_constraints
                        .iter()
                        .map(|c| format!("({}, {})", c.stages.0, c.stages.1)),
                ),
        ),
    );
    ctx.insert(
        "mixed_rows",
        &join(
            &mut ocp
                .state_bounds
                .iter()
                .map(|_| false)
                .chain(ocp.path_constraints.iter().map(|c| c.mixed))
                .map(|m| m.to_string()),
        ),
    );
    ctx.insert("mixed", &ocp.path_constraints.iter().any(|c| c.mixed));
    let path_docs: Vec<String> = ocp
        .path_constraints
        .iter()
        .map(|c| {
            let kind = if c.soft.is_some() { "soft" } else { "hard" };
            let text = format!(
                "{} <= {} = {} <= {}  ({kind}, stages {}..={})",
                infix(&c.lower),
                c.name,
                infix(&c.expr),
                infix(&c.upper),
                c.stages.0,
                c.stages.1
            );
            if c.doc.is_empty() {
                text
            } else {
                format!("{text}    {}", c.doc.join(" "))
            }
        })
        .collect();
    ctx.insert("path_constraint_docs", &path_docs);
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
        nye: ocp.terminal_outputs.len(),
        nsp: ocp.stage_params.len(),
        // the state bounds and the path constraints, as `NSB`
        nsb,
        nic: ocp.input_constraints.len(),
        n: ocp.horizon,
        a_constant,
        b_constant,
        state_outputs: ocp.state_outputs,
        plain_bounds: ocp.path_constraints.is_empty(),
        stage_weights: ocp.stage_weights,
        params_bytes,
        params_align,
    };
    ctx.insert("solver_bytes", &dnmpc_solver::solver_bytes(&memory));
    ctx.insert(
        "hessian_exact",
        &(ocp.hessian == crate::model::Hessian::Exact),
    );
    ctx.insert("exact_hessian_after", &ocp.exact_hessian_after);
    ctx.insert("lifted_iterations", &ocp.lifted_iterations);
    ctx.insert("has_anderson", &ocp.anderson_depth.is_some());
    ctx.insert("anderson_depth", &ocp.anderson_depth.unwrap_or(0));
    ctx.insert("soft_rows_after", &ocp.soft_rows_after);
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
    let mut output_fns = Vec::new();
    if !ocp.state_outputs {
        let [v, j, h] = output_bodies(ocp, &ocp.output_exprs, true);
        let [tv, tj, th] = output_bodies(ocp, &ocp.terminal_outputs, false);
        output_fns = vec![
            ("output_value_body", v),
            ("output_jacobian_body", j),
            ("output_hessian_body", h),
            ("terminal_value_body", tv),
            ("terminal_jacobian_body", tj),
            ("terminal_hessian_body", th),
        ];
    }
    if !ocp.path_constraints.is_empty() {
        let [j, h] = path_constraint_bodies(ocp);
        output_fns.push(("path_jacobian_body", j));
        output_fns.push(("path_hessian_body", h));
    }
    let uses_math = bodies
        .iter()
        .chain(&output_fns)
        .any(|(_, b)| b.contains("math::"))
        || ocp_data.contains("math::")
        || input_constraints.contains("math::");
    ctx.insert("uses_math", &uses_math);
    for (key, body) in bodies.iter().chain(&output_fns) {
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
