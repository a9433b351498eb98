//! Parsing a declaration with syn, and checking it.
//!
//! The grammar (every field is `key: value`, separated by commas):
//!
//! ```text
//! /// doc comments (optional)
//! name: ZAgent,
//! states: [z, W],
//! inputs: [T],
//! params: [g, m, Az, ts, qz, pz, rt, t_min, t_max],   // set-up values
//! stage_params: [thrust],                             // optional: known sequences
//! dynamics: {
//!     /// (16b)
//!     d(z)/dt = W;
//!     d(W)/dt = -g + (T - Az * W) / m;
//! },
//! discretization: euler(ts),                          // or rk4(ts)
//! horizon: 40,
//! hessian: gauss_newton,                             // optional; or exact
//! exact_hessian_after: 3,                             // optional; default 10
//! cold_start: lifted(30),                             // optional; or single_shooting (default)
//! anderson: 0,                                         // optional; the solver's default otherwise
//! soft_rows_after: 3,                                 // optional, needs a soft row; default 0 (off)
//! outputs: [z],
//! cost: { q: [qz], r: [rt], p: [pz], u_ref: [0.0] },  // u_ref optional
//! bounds: {                                           // optional
//!     T: [t_min, t_max],
//!     phi: soft [-tilt, tilt] penalty(c1, c2) from 2, // soft state bound
//! },
//! constraints: {                                      // optional: input rows, path constraints
//!     /// doc (its equation)
//!     w1_sq: [0.0, w2_max] = T / (4.0 * b) - Mtheta / (2.0 * l * b),
//!     w2_sq: off [0.0, w2_max] = T / (4.0 * b) - Mphi / (2.0 * l * b), // off by default
//! },
//! ```
//!
//! A `constraints` entry `name: [lower, upper] = expr` whose `expr` is
//! affine in the inputs with coefficients of set-up parameters (checked
//! symbolically: its derivatives with respect to the states and stage
//! parameters and its second derivatives with respect to the inputs are
//! zero), without `soft` or `at`, is an input constraint: it holds
//! `lower <= expr <= upper` at every stage `k = 0..N-1` (hard); `off` leaves
//! the row out of the generated `ocp_data` (infinite bounds) until the user
//! sets them. Any other entry is a path constraint `c(x_k, u_k, sp_k)`, hard
//! or `soft [lower, upper] penalty(c1, c2)`, `at K` or `at A..=B`: of the
//! states alone on stages 1..=N, of an input or stage parameter on 0..=N-1.
//!
//! Expressions use `+ - * /`, parentheses, numbers, declared names, the
//! functions `sin cos tan sqrt exp` and integer powers `powi(a, n)` (or
//! `a.powi(n)`). Weights, bounds and the step may use set-up parameters only.

use std::collections::HashMap;

use proc_macro2::{Span, TokenStream};
use syn::parse::{Parse, ParseStream};
use syn::punctuated::Punctuated;
use syn::spanned::Spanned;
use syn::{bracketed, parenthesized, Attribute, Expr, Ident, LitInt, Token};

use crate::model::{
    snake_case, Ast, BinOp, Cost, Discretization, Equation, Func, Hessian, InputBound,
    InputConstraint, Ocp, Output, PathConstraint, StateBound, DEFAULT_EXACT_HESSIAN_AFTER,
};

/// Names the generated code uses itself; a declaration may not take them.
const RESERVED: &[&str] = &[
    "state",
    "input",
    "stage",
    "params",
    "jac_x",
    "jac_u",
    "math",
    "Params",
    "Solver",
    "OcpData",
    "NX",
    "NU",
    "NY",
    "NYE",
    "N",
    "NP",
    "NSP",
    "NSB",
    "d",
    "dt",
    "adjoint",
    "lag_hess",
    "NIC",
    "InputConstraints",
    "jac",
    "weight",
];

/// Names the generated module defines or imports besides [`RESERVED`]; the
/// declaration's `name` (a type of the module) may not take them.
const MODULE_ITEMS: &[&str] = &[
    "NV",
    "NRB",
    "NRI",
    "NR",
    "STATE_NAMES",
    "INPUT_NAMES",
    "PARAM_NAMES",
    "STAGE_PARAM_NAMES",
    "INPUT_CONSTRAINT_NAMES",
    "OUTPUT_INDEX",
    "BOUNDED_STATES",
    "BOUND_STAGES",
    "MIXED_ROWS",
    "FIRST_BOUNDED_STAGE",
    "A_CONSTANT",
    "B_CONSTANT",
    "HESSIAN_EXACT",
    "EXACT_HESSIAN_AFTER",
    "LIFTED_ITERATIONS",
    "ANDERSON_DEPTH",
    "SOFT_ROWS_AFTER",
    "SOLVER_BYTES",
    "CondensedQp",
    "Problem",
    "Mode",
    "Options",
    "Projection",
    "SolveReport",
    "Status",
];

/// Rust's keywords (strict, reserved, and of the 2018 and 2024 editions): a
/// name whose module (its snake case) is one cannot name a module.
const KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "false", "fn", "for", "gen", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut",
    "pub", "ref", "return", "self", "static", "struct", "super", "trait", "true", "try", "type",
    "unsafe", "use", "where", "while", "abstract", "become", "box", "do", "final", "macro",
    "override", "priv", "typeof", "unsized", "virtual", "yield", "union",
];

/// The longest horizon a declaration may have (as `mpc.horizon` of the
/// runtime's settings).
pub const MAX_HORIZON: usize = 10_000;

/// Parses and checks a declaration from the macro's tokens.
pub fn parse_tokens(tokens: TokenStream) -> syn::Result<Ocp> {
    check_size(&tokens, 0)?;
    let raw: RawDecl = syn::parse2(tokens)?;
    raw.check()
}

/// The deepest nesting of brackets a declaration may use.
pub const MAX_NESTING: usize = 32;

/// The largest size of one entry (an equation, a weight, a bound): its
/// tokens at one bracket level plus, recursively, the size of its largest
/// bracketed part. It bounds the depth of the expression trees, so that
/// parsing, lowering and differentiating them stays far from the end of the
/// stack (a 2 MiB thread, also unoptimised as a proc macro runs) and their
/// work bounded.
pub const MAX_ENTRY_SIZE: usize = 300;

/// Rejects declarations nested deeper than [`MAX_NESTING`] or with an entry
/// larger than [`MAX_ENTRY_SIZE`], at the offending token, before syn builds
/// (recursively) the expression trees. Returns the size of the stream.
fn check_size(tokens: &TokenStream, level: usize) -> syn::Result<usize> {
    use proc_macro2::TokenTree;
    let mut worst = 0;
    let (mut run, mut inner) = (0usize, 0usize);
    for tt in tokens.clone() {
        match &tt {
            TokenTree::Punct(p) if matches!(p.as_char(), ',' | ';') => {
                worst = worst.max(run + inner);
                (run, inner) = (0, 0);
                continue;
            }
            TokenTree::Group(g) => {
                if level >= MAX_NESTING {
                    return Err(syn::Error::new(
                        g.span_open(),
                        format!("brackets nested deeper than {MAX_NESTING} levels"),
                    ));
                }
                inner = inner.max(check_size(&g.stream(), level + 1)?);
            }
            _ => {}
        }
        run += 1;
        if run + inner > MAX_ENTRY_SIZE {
            return Err(syn::Error::new(
                tt.span(),
                format!(
                    "this entry is too long ({MAX_ENTRY_SIZE} tokens at most, counting nested \
                     brackets); split the expression"
                ),
            ));
        }
    }
    Ok(worst.max(run + inner))
}

/// Parses and checks a declaration from source text (a `.ocp` file).
pub fn parse_str(source: &str) -> syn::Result<Ocp> {
    let tokens: TokenStream = source.parse().map_err(|e: proc_macro2::LexError| {
        syn::Error::new(e.span(), format!("cannot read the declaration: {e}"))
    })?;
    parse_tokens(tokens)
}

/// A name list entry with where it was written.
#[derive(Clone)]
struct Name {
    text: String,
    span: Span,
}

impl From<Ident> for Name {
    fn from(id: Ident) -> Self {
        Name {
            text: id.to_string(),
            span: id.span(),
        }
    }
}

struct RawEquation {
    doc: Vec<String>,
    state: Name,
    rhs: Expr,
}

enum RawBound {
    Box {
        target: Name,
        lower: Expr,
        upper: Expr,
        soft: Option<(Expr, Expr)>,
        from: Option<(usize, Span)>,
    },
}

struct RawConstraint {
    doc: Vec<String>,
    name: Name,
    lower: Expr,
    upper: Expr,
    off: bool,
    /// `soft [lower, upper] penalty(c1, c2)`: the penalties.
    soft: Option<(Expr, Expr)>,
    expr: Expr,
    /// `at K` or `at A..=B` (`N` the horizon): the stages, with their spans.
    at: Option<(StageSpec, Span, StageSpec, Span)>,
}

/// A stage in `at`: a number or `N`.
#[derive(Clone, Copy)]
enum StageSpec {
    At(usize),
    Horizon,
}

fn parse_stage(input: ParseStream) -> syn::Result<(StageSpec, Span)> {
    if input.peek(Ident) {
        let id: Ident = input.parse()?;
        if id != "N" {
            return Err(syn::Error::new(
                id.span(),
                "a stage is an integer literal or `N` (the horizon)",
            ));
        }
        Ok((StageSpec::Horizon, id.span()))
    } else {
        let lit: LitInt = input.parse()?;
        Ok((StageSpec::At(lit.base10_parse::<usize>()?), lit.span()))
    }
}

/// One entry of `outputs: [...]`: a state name, or `name = expression`.
struct RawOutput {
    name: Name,
    expr: Option<Expr>,
}

/// `terminal: { outputs: [...], p: [...] }`, each part optional.
#[derive(Default)]
struct RawTerminal {
    outputs: Option<(Vec<RawOutput>, Span)>,
    p: Option<(Vec<Expr>, Span)>,
}

/// The cost entries by key (`q`, `r`, `p`, `u_ref`), each with its span.
type CostEntries = HashMap<String, (Vec<Expr>, Span)>;

#[derive(Default)]
struct RawDecl {
    doc: Vec<String>,
    name: Option<Name>,
    states: Option<Vec<Name>>,
    inputs: Option<Vec<Name>>,
    params: Vec<Name>,
    stage_params: Vec<Name>,
    dynamics: Option<(Vec<RawEquation>, Span)>,
    discretization: Option<(Discretization, Expr)>,
    horizon: Option<(usize, Span)>,
    hessian: Hessian,
    exact_hessian_after: Option<usize>,
    anderson: Option<usize>,
    lifted_iterations: usize,
    soft_rows_after: Option<(usize, Span)>,
    stage_weights: bool,
    outputs: Option<(Vec<RawOutput>, Span)>,
    terminal: Option<RawTerminal>,
    cost: Option<(CostEntries, Span)>,
    bounds: Vec<RawBound>,
    constraints: Vec<RawConstraint>,
}

fn docs_of(attrs: &[Attribute]) -> syn::Result<Vec<String>> {
    let mut out = Vec::new();
    for attr in attrs {
        if !attr.path().is_ident("doc") {
            return Err(syn::Error::new(
                attr.span(),
                "only doc comments (`/// ...`) may stand here",
            ));
        }
        if let syn::Meta::NameValue(nv) = &attr.meta {
            if let Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Str(s),
                ..
            }) = &nv.value
            {
                // One entry per line: a line break (from `/** ... */` or
                // `#[doc = "a\nb"]`) would end the generated `///` comment.
                out.extend(
                    s.value()
                        .split(['\n', '\r'])
                        .map(|line| line.trim().to_string()),
                );
            }
        }
    }
    Ok(out)
}

fn parse_name_list(input: ParseStream) -> syn::Result<Vec<Name>> {
    let content;
    bracketed!(content in input);
    let names = Punctuated::<Ident, Token![,]>::parse_terminated(&content)?;
    Ok(names.into_iter().map(Name::from).collect())
}

/// `[z, tip_x = x + l * sin(theta), ...]`.
fn parse_outputs(input: ParseStream) -> syn::Result<(Vec<RawOutput>, Span)> {
    let content;
    let bracket = bracketed!(content in input);
    let mut out = Vec::new();
    while !content.is_empty() {
        let name: Ident = content.parse()?;
        let expr = if content.peek(Token![=]) {
            content.parse::<Token![=]>()?;
            Some(content.parse::<Expr>()?)
        } else {
            None
        };
        out.push(RawOutput {
            name: name.into(),
            expr,
        });
        if content.is_empty() {
            break;
        }
        content.parse::<Token![,]>()?;
    }
    Ok((out, bracket.span.join()))
}

/// The deepest Anderson acceleration a declaration may ask for (the solver
/// library's `AA_MAX`).
const ANDERSON_DEPTH_MAX: usize = 4;

/// The most QPs a declaration may run with its soft rows off
/// (`soft_rows_after:`), as for the runtime's lifted iterations.
const SOFT_ROWS_AFTER_MAX: usize = 1000;

/// `cold_start: single_shooting` (0) or `lifted(n)`, n >= 1: the lifted
/// Gauss-Newton iterations a cold solve starts with (`Options::lifted_iterations`).
fn parse_cold_start(input: ParseStream) -> syn::Result<usize> {
    let kind: Ident = input.parse()?;
    match kind.to_string().as_str() {
        "single_shooting" => Ok(0),
        "lifted" => {
            let inner;
            parenthesized!(inner in input);
            let lit: LitInt = inner.parse()?;
            let n = lit.base10_parse::<usize>()?;
            if n == 0 {
                return Err(syn::Error::new(
                    lit.span(),
                    "`lifted(n)` takes at least 1 lifted iteration; `single_shooting` has none",
                ));
            }
            Ok(n)
        }
        other => Err(syn::Error::new(
            kind.span(),
            format!("unknown cold start `{other}`; expected `single_shooting` or `lifted(n)`"),
        )),
    }
}

/// `{ outputs: [...], p: [...] }`.
fn parse_terminal(input: ParseStream) -> syn::Result<RawTerminal> {
    let content;
    syn::braced!(content in input);
    let mut t = RawTerminal::default();
    while !content.is_empty() {
        let key: Ident = content.parse()?;
        content.parse::<Token![:]>()?;
        let k = key.to_string();
        let dup = match k.as_str() {
            "outputs" => t.outputs.replace(parse_outputs(&content)?).is_some(),
            "p" => t.p.replace(parse_expr_list(&content)?).is_some(),
            _ => {
                return Err(syn::Error::new(
                    key.span(),
                    format!("unknown terminal entry `{k}`; expected `outputs` or `p`"),
                ))
            }
        };
        if dup {
            return Err(syn::Error::new(
                key.span(),
                format!("duplicate terminal entry `{k}`"),
            ));
        }
        if content.is_empty() {
            break;
        }
        content.parse::<Token![,]>()?;
    }
    Ok(t)
}

fn parse_expr_list(input: ParseStream) -> syn::Result<(Vec<Expr>, Span)> {
    let content;
    let bracket = bracketed!(content in input);
    let exprs = Punctuated::<Expr, Token![,]>::parse_terminated(&content)?;
    Ok((exprs.into_iter().collect(), bracket.span.join()))
}

fn parse_equations(input: ParseStream) -> syn::Result<(Vec<RawEquation>, Span)> {
    let content;
    let brace = syn::braced!(content in input);
    let mut eqs = Vec::new();
    while !content.is_empty() {
        let doc = docs_of(&content.call(Attribute::parse_outer)?)?;
        let d: Ident = content.parse()?;
        if d != "d" {
            return Err(syn::Error::new(
                d.span(),
                "an equation reads `d(state)/dt = expression;`",
            ));
        }
        let inner;
        parenthesized!(inner in content);
        let state: Ident = inner.parse()?;
        if !inner.is_empty() {
            return Err(inner.error("expected one state name inside `d(...)`"));
        }
        content.parse::<Token![/]>()?;
        let dt: Ident = content.parse()?;
        if dt != "dt" {
            return Err(syn::Error::new(dt.span(), "expected `dt` in `d(state)/dt`"));
        }
        content.parse::<Token![=]>()?;
        let rhs: Expr = content.parse()?;
        content.parse::<Token![;]>()?;
        eqs.push(RawEquation {
            doc,
            state: state.into(),
            rhs,
        });
    }
    Ok((eqs, brace.span.join()))
}

fn parse_cost(input: ParseStream) -> syn::Result<(CostEntries, Span)> {
    let content;
    let brace = syn::braced!(content in input);
    let mut map: CostEntries = HashMap::new();
    while !content.is_empty() {
        let key: Ident = content.parse()?;
        content.parse::<Token![:]>()?;
        let list = parse_expr_list(&content)?;
        let k = key.to_string();
        if !matches!(k.as_str(), "q" | "r" | "p" | "u_ref") {
            return Err(syn::Error::new(
                key.span(),
                format!("unknown cost entry `{k}`; expected `q`, `r`, `p` or `u_ref`"),
            ));
        }
        if map.insert(k.clone(), list).is_some() {
            return Err(syn::Error::new(
                key.span(),
                format!("duplicate cost entry `{k}`"),
            ));
        }
        if content.is_empty() {
            break;
        }
        content.parse::<Token![,]>()?;
    }
    Ok((map, brace.span.join()))
}

fn parse_bounds(input: ParseStream) -> syn::Result<Vec<RawBound>> {
    let content;
    syn::braced!(content in input);
    let mut out = Vec::new();
    while !content.is_empty() {
        let target: Ident = content.parse()?;
        content.parse::<Token![:]>()?;
        let mut soft_kw = false;
        if content.peek(Ident) {
            let kw: Ident = content.parse()?;
            if kw != "soft" {
                return Err(syn::Error::new(
                    kw.span(),
                    "expected `[lower, upper]` or `soft [lower, upper] penalty(c1, c2)`",
                ));
            }
            soft_kw = true;
        }
        let (list, span) = parse_expr_list(&content)?;
        if list.len() != 2 {
            return Err(syn::Error::new(
                span,
                "a bound is `[lower, upper]`: two expressions",
            ));
        }
        let mut it = list.into_iter();
        let (lower, upper) = match (it.next(), it.next()) {
            (Some(l), Some(u)) => (l, u),
            _ => return Err(syn::Error::new(span, "a bound needs two expressions")),
        };
        let mut soft = None;
        if soft_kw {
            let kw: Ident = content.parse()?;
            if kw != "penalty" {
                return Err(syn::Error::new(
                    kw.span(),
                    "a soft bound is followed by `penalty(c1, c2)`: the slack costs c1 s + c2 s^2",
                ));
            }
            let inner;
            let paren = parenthesized!(inner in content);
            let pen = Punctuated::<Expr, Token![,]>::parse_terminated(&inner)?;
            let pen: Vec<Expr> = pen.into_iter().collect();
            if pen.len() != 2 {
                return Err(syn::Error::new(
                    paren.span.join(),
                    "`penalty(c1, c2)` takes two expressions",
                ));
            }
            let mut it = pen.into_iter();
            if let (Some(a), Some(b)) = (it.next(), it.next()) {
                soft = Some((a, b));
            }
        }
        let mut from = None;
        if content.peek(Ident) {
            let kw: Ident = content.parse()?;
            if kw != "from" {
                return Err(syn::Error::new(kw.span(), "expected `from STAGE` or `,`"));
            }
            let lit: LitInt = content.parse()?;
            from = Some((lit.base10_parse::<usize>()?, lit.span()));
        }
        out.push(RawBound::Box {
            target: target.into(),
            lower,
            upper,
            soft,
            from,
        });
        if content.is_empty() {
            break;
        }
        content.parse::<Token![,]>()?;
    }
    Ok(out)
}

/// `constraints: { /// doc \n name: [off] [lower, upper] = expr, ... }`.
fn parse_constraints(input: ParseStream) -> syn::Result<Vec<RawConstraint>> {
    let content;
    syn::braced!(content in input);
    let mut out = Vec::new();
    while !content.is_empty() {
        let doc = docs_of(&content.call(Attribute::parse_outer)?)?;
        let name: Ident = content.parse()?;
        content.parse::<Token![:]>()?;
        let mut off = false;
        let mut soft_kw = false;
        if content.peek(Ident) {
            let kw: Ident = content.parse()?;
            if kw == "off" {
                off = true;
            } else if kw == "soft" {
                soft_kw = true;
            } else {
                return Err(syn::Error::new(
                    kw.span(),
                    "expected `[lower, upper] = expression`, `off [lower, upper] = expression` \
                     or `soft [lower, upper] penalty(c1, c2) = expression`",
                ));
            }
        }
        let (list, span) = parse_expr_list(&content)?;
        let soft = if soft_kw {
            let kw: Ident = content.parse()?;
            if kw != "penalty" {
                return Err(syn::Error::new(
                    kw.span(),
                    "a soft constraint's bounds are followed by `penalty(c1, c2)`: the slack costs c1 s + c2 s^2",
                ));
            }
            let inner;
            let paren = parenthesized!(inner in content);
            let args = Punctuated::<Expr, Token![,]>::parse_terminated(&inner)?;
            let mut it = args.into_iter();
            let (Some(c1), Some(c2), None) = (it.next(), it.next(), it.next()) else {
                return Err(syn::Error::new(
                    paren.span.join(),
                    "`penalty(c1, c2)` takes two expressions",
                ));
            };
            Some((c1, c2))
        } else {
            None
        };
        let mut it = list.into_iter();
        let (Some(lower), Some(upper), None) = (it.next(), it.next(), it.next()) else {
            return Err(syn::Error::new(
                span,
                "a constraint's bounds are `[lower, upper]`: two expressions",
            ));
        };
        content.parse::<Token![=]>()?;
        let expr: Expr = content.parse()?;
        let at = if content.peek(Ident) {
            let kw: Ident = content.parse()?;
            if kw != "at" {
                return Err(syn::Error::new(
                    kw.span(),
                    "expected `at STAGE`, `at FIRST..=LAST` or `,`",
                ));
            }
            let (a, sa) = parse_stage(&content)?;
            if content.peek(Token![..=]) {
                content.parse::<Token![..=]>()?;
                let (b, sb) = parse_stage(&content)?;
                Some((a, sa, b, sb))
            } else {
                Some((a, sa, a, sa))
            }
        } else {
            None
        };
        out.push(RawConstraint {
            doc,
            name: name.into(),
            lower,
            upper,
            off,
            soft,
            expr,
            at,
        });
        if content.is_empty() {
            break;
        }
        content.parse::<Token![,]>()?;
    }
    Ok(out)
}

impl Parse for RawDecl {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let mut decl = RawDecl {
            doc: docs_of(&input.call(Attribute::parse_inner)?)?,
            ..RawDecl::default()
        };
        decl.doc
            .extend(docs_of(&input.call(Attribute::parse_outer)?)?);
        let mut seen: HashMap<String, Span> = HashMap::new();
        while !input.is_empty() {
            let key: Ident = input.parse()?;
            let k = key.to_string();
            if seen.insert(k.clone(), key.span()).is_some() {
                return Err(syn::Error::new(
                    key.span(),
                    format!("duplicate field `{k}`"),
                ));
            }
            input.parse::<Token![:]>()?;
            match k.as_str() {
                "name" => decl.name = Some(input.parse::<Ident>()?.into()),
                "states" => decl.states = Some(parse_name_list(input)?),
                "inputs" => decl.inputs = Some(parse_name_list(input)?),
                "params" => decl.params = parse_name_list(input)?,
                "stage_params" => decl.stage_params = parse_name_list(input)?,
                "dynamics" => decl.dynamics = Some(parse_equations(input)?),
                "discretization" => {
                    let method: Ident = input.parse()?;
                    let disc = match method.to_string().as_str() {
                        "euler" => Discretization::Euler,
                        "rk4" => Discretization::Rk4,
                        other => {
                            return Err(syn::Error::new(
                                method.span(),
                                format!(
                                    "unknown discretization `{other}`; expected `euler(step)` or `rk4(step)`"
                                ),
                            ))
                        }
                    };
                    let inner;
                    parenthesized!(inner in input);
                    let step: Expr = inner.parse()?;
                    decl.discretization = Some((disc, step));
                }
                "horizon" => {
                    let lit: LitInt = input.parse()?;
                    let n = lit.base10_parse::<usize>()?;
                    if n == 0 {
                        return Err(syn::Error::new(
                            lit.span(),
                            "the horizon must be at least 1 stage",
                        ));
                    }
                    if n > MAX_HORIZON {
                        return Err(syn::Error::new(
                            lit.span(),
                            format!("horizon {n}; allowed: 1 to {MAX_HORIZON} stages"),
                        ));
                    }
                    decl.horizon = Some((n, lit.span()));
                }
                "hessian" => {
                    let kind: Ident = input.parse()?;
                    decl.hessian = match kind.to_string().as_str() {
                        "gauss_newton" => Hessian::GaussNewton,
                        "exact" => Hessian::Exact,
                        other => {
                            return Err(syn::Error::new(
                                kind.span(),
                                format!(
                                    "unknown Hessian `{other}`; expected `gauss_newton` or `exact`"
                                ),
                            ))
                        }
                    };
                }
                "stage_weights" => {
                    let lit: syn::LitBool = input.parse()?;
                    decl.stage_weights = lit.value;
                }
                "exact_hessian_after" => {
                    let lit: LitInt = input.parse()?;
                    decl.exact_hessian_after = Some(lit.base10_parse::<usize>()?);
                }
                "cold_start" => decl.lifted_iterations = parse_cold_start(input)?,
                "anderson" => {
                    let lit: LitInt = input.parse()?;
                    let m = lit.base10_parse::<usize>()?;
                    if m > ANDERSON_DEPTH_MAX {
                        return Err(syn::Error::new(
                            lit.span(),
                            format!(
                                "`anderson` takes a depth from 0 (off) to {ANDERSON_DEPTH_MAX}"
                            ),
                        ));
                    }
                    decl.anderson = Some(m);
                }
                "soft_rows_after" => {
                    let lit: LitInt = input.parse()?;
                    let n = lit.base10_parse::<usize>()?;
                    if !(1..=SOFT_ROWS_AFTER_MAX).contains(&n) {
                        return Err(syn::Error::new(
                            lit.span(),
                            format!(
                                "`soft_rows_after` takes 1 to {SOFT_ROWS_AFTER_MAX} QPs; \
                                 leave it out for none"
                            ),
                        ));
                    }
                    decl.soft_rows_after = Some((n, lit.span()));
                }
                "outputs" => decl.outputs = Some(parse_outputs(input)?),
                "terminal" => decl.terminal = Some(parse_terminal(input)?),
                "cost" => decl.cost = Some(parse_cost(input)?),
                "bounds" => decl.bounds = parse_bounds(input)?,
                "constraints" => decl.constraints = parse_constraints(input)?,
                other => {
                    return Err(syn::Error::new(
                        key.span(),
                        format!(
                        "unknown field `{other}`; expected one of name, states, inputs, params, \
                             stage_params, dynamics, discretization, horizon, hessian, \
                             exact_hessian_after, cold_start, anderson, soft_rows_after, outputs, \
                             terminal, cost, \
                             stage_weights, \
                             bounds, constraints"
                    ),
                    ))
                }
            }
            if input.is_empty() {
                break;
            }
            input.parse::<Token![,]>()?;
        }
        Ok(decl)
    }
}

/// What a name was declared as.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Kind {
    State,
    Input,
    Param,
    StageParam,
}

impl Kind {
    fn describe(self) -> &'static str {
        match self {
            Kind::State => "a state",
            Kind::Input => "an input",
            Kind::Param => "a parameter",
            Kind::StageParam => "a stage parameter",
        }
    }
}

/// The symbols an expression may use.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Scope {
    /// Dynamics: everything.
    Dynamics,
    /// Weights, bounds, the step: set-up parameters only.
    SetUp,
}

struct Symbols {
    kinds: HashMap<String, (Kind, usize)>,
}

impl Symbols {
    fn lower(&self, expr: &Expr, scope: Scope) -> syn::Result<Ast> {
        Ok(match expr {
            Expr::Lit(lit) => match &lit.lit {
                syn::Lit::Int(i) => Ast::Num(i.base10_parse::<f64>()?),
                syn::Lit::Float(f) => Ast::Num(f.base10_parse::<f64>()?),
                other => {
                    return Err(syn::Error::new(
                        other.span(),
                        "expected a number, a name or an arithmetic expression",
                    ))
                }
            },
            Expr::Path(path) => {
                let Some(id) = path.path.get_ident() else {
                    return Err(syn::Error::new(path.span(), "expected a declared name"));
                };
                let name = id.to_string();
                match self.kinds.get(&name) {
                    None => {
                        return Err(syn::Error::new(
                            id.span(),
                            format!(
                                "undeclared symbol `{name}`: declare it in `states`, `inputs`, \
                                 `params` or `stage_params`"
                            ),
                        ))
                    }
                    Some((kind, _)) if scope == Scope::SetUp && *kind != Kind::Param => {
                        return Err(syn::Error::new(
                            id.span(),
                            format!(
                                "`{name}` is {}: weights, bounds and the step may use only \
                                 set-up parameters (`params`) and numbers",
                                kind.describe()
                            ),
                        ))
                    }
                    Some(_) => Ast::Sym(name, id.span()),
                }
            }
            Expr::Paren(p) => self.lower(&p.expr, scope)?,
            Expr::Group(g) => self.lower(&g.expr, scope)?,
            Expr::Unary(u) => match u.op {
                syn::UnOp::Neg(_) => Ast::Neg(Box::new(self.lower(&u.expr, scope)?)),
                _ => return Err(syn::Error::new(u.span(), "only `-` is a unary operator here")),
            },
            Expr::Binary(b) => {
                let op = match b.op {
                    syn::BinOp::Add(_) => BinOp::Add,
                    syn::BinOp::Sub(_) => BinOp::Sub,
                    syn::BinOp::Mul(_) => BinOp::Mul,
                    syn::BinOp::Div(_) => BinOp::Div,
                    _ => {
                        return Err(syn::Error::new(
                            b.op.span(),
                            "unsupported operator: the DSL has `+ - * /`; write integer powers as `powi(a, n)`",
                        ))
                    }
                };
                Ast::Bin(
                    op,
                    Box::new(self.lower(&b.left, scope)?),
                    Box::new(self.lower(&b.right, scope)?),
                )
            }
            Expr::Call(call) => {
                let Expr::Path(fpath) = &*call.func else {
                    return Err(syn::Error::new(call.func.span(), "expected a function name"));
                };
                let Some(fid) = fpath.path.get_ident() else {
                    return Err(syn::Error::new(fpath.span(), "expected a function name"));
                };
                let fname = fid.to_string();
                let args: Vec<&Expr> = call.args.iter().collect();
                if fname == "powi" {
                    if args.len() != 2 {
                        return Err(syn::Error::new(call.span(), "`powi(a, n)` takes two arguments"));
                    }
                    let n = integer_exponent(args[1])?;
                    Ast::Powi(Box::new(self.lower(args[0], scope)?), n)
                } else if let Some(f) = Func::from_name(&fname) {
                    if args.len() != 1 {
                        return Err(syn::Error::new(
                            call.span(),
                            format!("`{fname}` takes one argument"),
                        ));
                    }
                    Ast::Call(f, Box::new(self.lower(args[0], scope)?))
                } else {
                    return Err(syn::Error::new(
                        fid.span(),
                        format!("unknown function `{fname}`; the DSL has sin, cos, tan, sqrt, exp and powi"),
                    ));
                }
            }
            Expr::MethodCall(mc) => {
                let fname = mc.method.to_string();
                let recv = self.lower(&mc.receiver, scope)?;
                if fname == "powi" {
                    if mc.args.len() != 1 {
                        return Err(syn::Error::new(mc.span(), "`a.powi(n)` takes one argument"));
                    }
                    let n = integer_exponent(&mc.args[0])?;
                    Ast::Powi(Box::new(recv), n)
                } else if let Some(f) = Func::from_name(&fname) {
                    if !mc.args.is_empty() {
                        return Err(syn::Error::new(mc.span(), format!("`a.{fname}()` takes no argument")));
                    }
                    Ast::Call(f, Box::new(recv))
                } else {
                    return Err(syn::Error::new(
                        mc.method.span(),
                        format!("unknown function `{fname}`; the DSL has sin, cos, tan, sqrt, exp and powi"),
                    ));
                }
            }
            other => {
                return Err(syn::Error::new(
                    other.span(),
                    "unsupported expression: the DSL has numbers, names, `+ - * /`, parentheses and functions",
                ))
            }
        })
    }
}

fn integer_exponent(expr: &Expr) -> syn::Result<i32> {
    match expr {
        Expr::Lit(syn::ExprLit {
            lit: syn::Lit::Int(i),
            ..
        }) => i.base10_parse::<i32>(),
        Expr::Unary(u) if matches!(u.op, syn::UnOp::Neg(_)) => Ok(-integer_exponent(&u.expr)?),
        Expr::Paren(p) => integer_exponent(&p.expr),
        other => Err(syn::Error::new(
            other.span(),
            "the exponent of `powi` must be an integer literal",
        )),
    }
}

fn required<T>(value: Option<T>, field: &str) -> syn::Result<T> {
    value.ok_or_else(|| {
        syn::Error::new(
            Span::call_site(),
            format!("missing field `{field}` in the declaration"),
        )
    })
}

impl RawDecl {
    fn check(self) -> syn::Result<Ocp> {
        let name = required(self.name, "name")?;
        let states = required(self.states, "states")?;
        let inputs = required(self.inputs, "inputs")?;
        let (equations, _) = required(self.dynamics, "dynamics")?;
        let (discretization, step) = required(self.discretization, "discretization")?;
        let (horizon, _) = required(self.horizon, "horizon")?;
        let outputs = required(self.outputs, "outputs")?;
        let (cost, cost_span) = required(self.cost, "cost")?;

        if !name.text.starts_with(|c: char| c.is_ascii_uppercase()) {
            return Err(syn::Error::new(
                name.span,
                "the name is a Rust type name in UpperCamelCase, e.g. `ZAgent`",
            ));
        }
        if RESERVED.contains(&name.text.as_str()) || MODULE_ITEMS.contains(&name.text.as_str()) {
            return Err(syn::Error::new(
                name.span,
                format!(
                    "`{}` is a name of the generated module; choose another name",
                    name.text
                ),
            ));
        }
        let module = snake_case(&name.text);
        if KEYWORDS.contains(&module.as_str()) {
            return Err(syn::Error::new(
                name.span,
                format!(
                    "`{}` would name its module `{module}`, a Rust keyword; choose another name",
                    name.text
                ),
            ));
        }
        if states.is_empty() {
            return Err(syn::Error::new(
                Span::call_site(),
                "declare at least one state",
            ));
        }
        if inputs.is_empty() {
            return Err(syn::Error::new(
                Span::call_site(),
                "declare at least one input",
            ));
        }

        // Every name once, none reserved.
        let mut kinds: HashMap<String, (Kind, usize)> = HashMap::new();
        for (kind, list) in [
            (Kind::State, &states),
            (Kind::Input, &inputs),
            (Kind::Param, &self.params),
            (Kind::StageParam, &self.stage_params),
        ] {
            for (i, n) in list.iter().enumerate() {
                if RESERVED.contains(&n.text.as_str())
                    || is_temp_name(&n.text)
                    || n.text.starts_with("adj_")
                {
                    return Err(syn::Error::new(
                        n.span,
                        format!(
                            "`{}` is reserved by the generated code; choose another name",
                            n.text
                        ),
                    ));
                }
                if let Some((prev, _)) = kinds.get(&n.text) {
                    return Err(syn::Error::new(
                        n.span,
                        format!(
                            "duplicate name `{}`: already declared as {}",
                            n.text,
                            prev.describe()
                        ),
                    ));
                }
                kinds.insert(n.text.clone(), (kind, i));
            }
        }
        let symbols = Symbols { kinds };

        // One derivative per state.
        let mut rhs: Vec<Option<Equation>> = vec![None; states.len()];
        for eq in &equations {
            match symbols.kinds.get(&eq.state.text) {
                Some((Kind::State, i)) => {
                    if rhs[*i].is_some() {
                        return Err(syn::Error::new(
                            eq.state.span,
                            format!("second derivative given for state `{}`", eq.state.text),
                        ));
                    }
                    rhs[*i] = Some(Equation {
                        state: *i,
                        rhs: symbols.lower(&eq.rhs, Scope::Dynamics)?,
                        doc: eq.doc.clone(),
                    });
                }
                Some((kind, _)) => {
                    return Err(syn::Error::new(
                        eq.state.span,
                        format!(
                            "`{}` is {}, not a state: only states have derivatives",
                            eq.state.text,
                            kind.describe()
                        ),
                    ))
                }
                None => {
                    return Err(syn::Error::new(
                        eq.state.span,
                        format!("undeclared symbol `{}`: it is not a state", eq.state.text),
                    ))
                }
            }
        }
        let mut dynamics = Vec::new();
        for (i, eq) in rhs.into_iter().enumerate() {
            match eq {
                Some(eq) => dynamics.push(eq),
                None => {
                    let span = states[i].span;
                    return Err(syn::Error::new(
                        span,
                        format!(
                            "state `{0}` has no derivative: add `d({0})/dt = ...;` to `dynamics`",
                            states[i].text
                        ),
                    ));
                }
            }
        }

        let step = symbols.lower(&step, Scope::SetUp)?;

        let (outputs, _) = outputs;
        let mut output_index = Vec::new();
        let mut output_exprs = Vec::new();
        let mut expression_outputs = false;
        for o in &outputs {
            match &o.expr {
                None => {
                    let i = state_output(&symbols, &o.name)?;
                    if output_index.contains(&i) {
                        return Err(syn::Error::new(
                            o.name.span,
                            format!("output `{}` listed twice", o.name.text),
                        ));
                    }
                    output_index.push(i);
                    output_exprs.push(Output {
                        name: o.name.text.clone(),
                        expr: Ast::Sym(o.name.text.clone(), o.name.span),
                        state: Some(i),
                    });
                }
                Some(e) => {
                    expression_outputs = true;
                    output_name(&symbols, &output_exprs, &o.name)?;
                    output_index.push(states.len());
                    output_exprs.push(Output {
                        name: o.name.text.clone(),
                        expr: symbols.lower(e, Scope::Dynamics)?,
                        state: None,
                    });
                }
            }
        }
        if output_index.is_empty() {
            return Err(syn::Error::new(
                Span::call_site(),
                "declare at least one output",
            ));
        }
        let ny = output_index.len();
        let terminal = self.terminal.unwrap_or_default();
        let terminal_outputs = match &terminal.outputs {
            None => {
                // The stage outputs at k = N, where there is no input.
                for o in &output_exprs {
                    if let Some((name, span, kind)) =
                        dependence(&symbols, &o.expr, &[Kind::Input, Kind::StageParam])
                    {
                        return Err(syn::Error::new(
                            span,
                            format!(
                                "output `{}` depends on `{name}`, which is {}: the terminal \
                                 outputs depend on states and parameters only; declare them \
                                 (`terminal: {{ outputs: [...] }}`)",
                                o.name,
                                kind.describe()
                            ),
                        ));
                    }
                }
                output_exprs.clone()
            }
            Some((list, _)) => {
                expression_outputs = true;
                let mut t: Vec<Output> = Vec::new();
                for o in list {
                    let out = match &o.expr {
                        None => {
                            let i = state_output(&symbols, &o.name)?;
                            Output {
                                name: o.name.text.clone(),
                                expr: Ast::Sym(o.name.text.clone(), o.name.span),
                                state: Some(i),
                            }
                        }
                        Some(e) => {
                            output_name(&symbols, &t, &o.name)?;
                            let expr = symbols.lower(e, Scope::Dynamics)?;
                            if let Some((name, span, kind)) =
                                dependence(&symbols, &expr, &[Kind::Input, Kind::StageParam])
                            {
                                return Err(syn::Error::new(
                                    span,
                                    format!(
                                        "terminal output `{}` depends on `{name}`, which is {}: \
                                         terminal outputs depend on states and parameters only",
                                        o.name.text,
                                        kind.describe()
                                    ),
                                ));
                            }
                            Output {
                                name: o.name.text.clone(),
                                expr,
                                state: None,
                            }
                        }
                    };
                    t.push(out);
                }
                t
            }
        };

        let lower_list = |key: &str, len: usize, what: &str| -> syn::Result<Option<Vec<Ast>>> {
            match cost.get(key) {
                None => Ok(None),
                Some((exprs, span)) => {
                    if exprs.len() != len {
                        return Err(syn::Error::new(
                            *span,
                            format!(
                                "`{key}` has {} entries; it needs one per {what} ({len})",
                                exprs.len()
                            ),
                        ));
                    }
                    exprs
                        .iter()
                        .map(|e| symbols.lower(e, Scope::SetUp))
                        .collect::<syn::Result<Vec<_>>>()
                        .map(Some)
                }
            }
        };
        let missing =
            |key: &str| syn::Error::new(cost_span, format!("the cost needs `{key}: [...]`"));
        let nu = inputs.len();
        // P has one entry per terminal output (declared apart or the stage ones).
        let nye = terminal_outputs.len();
        let per = if terminal.outputs.is_some() {
            "terminal output"
        } else {
            "output"
        };
        let p = match (&terminal.p, cost.get("p")) {
            (Some(_), Some((_, span))) => {
                return Err(syn::Error::new(
                    *span,
                    "the terminal weight is given twice: in `terminal: { p: [...] }` and here",
                ))
            }
            (Some((exprs, span)), None) => {
                if exprs.len() != nye {
                    return Err(syn::Error::new(
                        *span,
                        format!(
                            "`p` has {} entries; it needs one per {per} ({nye})",
                            exprs.len()
                        ),
                    ));
                }
                exprs
                    .iter()
                    .map(|e| symbols.lower(e, Scope::SetUp))
                    .collect::<syn::Result<Vec<_>>>()?
            }
            // No terminal outputs, no terminal cost: `p` may be left out.
            (None, None) if nye == 0 => Vec::new(),
            (None, _) => lower_list("p", nye, per)?.ok_or_else(|| missing("p"))?,
        };
        let cost = Cost {
            q: lower_list("q", ny, "output")?.ok_or_else(|| missing("q"))?,
            r: lower_list("r", nu, "input")?.ok_or_else(|| missing("r"))?,
            p,
            u_ref: lower_list("u_ref", nu, "input")?.unwrap_or_else(|| vec![Ast::Num(0.0); nu]),
        };

        let mut input_bounds: Vec<InputBound> = Vec::new();
        let mut state_bounds: Vec<StateBound> = Vec::new();
        let mut bounded_from: Option<usize> = None;
        for RawBound::Box {
            target,
            lower,
            upper,
            soft,
            from,
        } in &self.bounds
        {
            let lower = symbols.lower(lower, Scope::SetUp)?;
            let upper = symbols.lower(upper, Scope::SetUp)?;
            match symbols.kinds.get(&target.text) {
                Some((Kind::Input, i)) => {
                    if soft.is_some() || from.is_some() {
                        return Err(syn::Error::new(
                            target.span,
                            "input bounds are hard boxes: `soft` and `from` apply to state bounds",
                        ));
                    }
                    if input_bounds.iter().any(|b| b.input == *i) {
                        return Err(syn::Error::new(
                            target.span,
                            format!("second bound on `{}`", target.text),
                        ));
                    }
                    input_bounds.push(InputBound {
                        input: *i,
                        lower,
                        upper,
                    });
                }
                Some((Kind::State, i)) => {
                    if state_bounds.iter().any(|b| b.state == *i) {
                        return Err(syn::Error::new(
                            target.span,
                            format!("second bound on `{}`", target.text),
                        ));
                    }
                    if let Some((k, span)) = from {
                        if *k == 0 || *k > horizon {
                            return Err(syn::Error::new(
                                *span,
                                format!("`from` takes a stage in 1..={horizon} (x_0 is measured)"),
                            ));
                        }
                        if bounded_from.is_some_and(|b| b != *k) {
                            return Err(syn::Error::new(
                                *span,
                                "all state bounds start at the same stage",
                            ));
                        }
                        bounded_from = Some(*k);
                    }
                    let soft = match soft {
                        None => None,
                        Some((a, b)) => Some((
                            symbols.lower(a, Scope::SetUp)?,
                            symbols.lower(b, Scope::SetUp)?,
                        )),
                    };
                    state_bounds.push(StateBound {
                        state: *i,
                        lower,
                        upper,
                        soft,
                    });
                }
                Some((kind, _)) => {
                    return Err(syn::Error::new(
                        target.span,
                        format!(
                            "bound on `{}`, which is {}: bounds apply to states and inputs",
                            target.text,
                            kind.describe()
                        ),
                    ))
                }
                None => {
                    return Err(syn::Error::new(
                        target.span,
                        format!(
                            "bound on unknown variable `{}`: bounds apply to declared states and inputs",
                            target.text
                        ),
                    ))
                }
            }
        }
        input_bounds.sort_by_key(|b| b.input);

        let (input_constraints, path_constraints) = check_constraints(
            &self.constraints,
            &symbols,
            &states,
            &inputs,
            &self.stage_params,
            horizon,
        )?;

        // The solver ignores the field without a soft row; say so instead.
        let any_soft = state_bounds.iter().any(|b| b.soft.is_some())
            || path_constraints.iter().any(|c| c.soft.is_some());
        if let (Some((_, span)), false) = (self.soft_rows_after, any_soft) {
            return Err(syn::Error::new(
                span,
                "`soft_rows_after` needs a soft bound or soft constraint to switch off",
            ));
        }

        let texts = |v: &[Name]| v.iter().map(|n| n.text.clone()).collect::<Vec<_>>();
        Ok(Ocp {
            module: snake_case(&name.text),
            name: name.text,
            doc: self.doc,
            states: texts(&states),
            inputs: texts(&inputs),
            params: texts(&self.params),
            stage_params: texts(&self.stage_params),
            dynamics,
            discretization,
            step,
            horizon,
            hessian: self.hessian,
            exact_hessian_after: self
                .exact_hessian_after
                .unwrap_or(DEFAULT_EXACT_HESSIAN_AFTER),
            lifted_iterations: self.lifted_iterations,
            anderson_depth: self.anderson,
            soft_rows_after: self.soft_rows_after.map_or(0, |(n, _)| n),
            outputs: output_index,
            stage_weights: self.stage_weights,
            state_outputs: !expression_outputs,
            output_exprs,
            terminal_outputs,
            cost,
            input_bounds,
            state_bounds,
            bounded_from,
            input_constraints,
            path_constraints,
        })
    }
}

/// A plain output entry: the state it names.
fn state_output(symbols: &Symbols, o: &Name) -> syn::Result<usize> {
    match symbols.kinds.get(&o.text) {
        Some((Kind::State, i)) => Ok(*i),
        Some((kind, _)) => Err(syn::Error::new(
            o.span,
            format!(
                "output `{}` is {}; an output is a state or `name = expression`",
                o.text,
                kind.describe()
            ),
        )),
        None => Err(syn::Error::new(
            o.span,
            format!(
                "undeclared symbol `{}`: an output is a declared state or `name = expression`",
                o.text
            ),
        )),
    }
}

/// The name of an output `name = expression`: not a declared name, not
/// reserved, not another output's.
fn output_name(symbols: &Symbols, earlier: &[Output], o: &Name) -> syn::Result<()> {
    if symbols.kinds.contains_key(&o.text) {
        return Err(syn::Error::new(
            o.span,
            format!(
                "output name `{}` is already a declared name; choose another",
                o.text
            ),
        ));
    }
    if earlier.iter().any(|e| e.name == o.text) {
        return Err(syn::Error::new(
            o.span,
            format!("duplicate output `{}`", o.text),
        ));
    }
    Ok(())
}

/// The first symbol of `ast` of one of `kinds`: its name, where it is written
/// and its kind.
fn dependence(symbols: &Symbols, ast: &Ast, kinds: &[Kind]) -> Option<(String, Span, Kind)> {
    match ast {
        Ast::Num(_) => None,
        Ast::Sym(name, span) => match symbols.kinds.get(name) {
            Some((k, _)) if kinds.contains(k) => Some((name.clone(), *span, *k)),
            _ => None,
        },
        Ast::Bin(_, a, b) => {
            dependence(symbols, a, kinds).or_else(|| dependence(symbols, b, kinds))
        }
        Ast::Neg(a) | Ast::Call(_, a) | Ast::Powi(a, _) => dependence(symbols, a, kinds),
    }
}

/// The `constraints` block: names unique and not declared elsewhere,
/// bounds of set-up parameters, each expression affine in the inputs
/// with set-up parameter coefficients (checked with the symbolic engine) is
/// an input constraint, any other a path constraint, whose stages are
/// checked against what it depends on (no input or stage parameter at N).
fn check_constraints(
    constraints: &[RawConstraint],
    symbols: &Symbols,
    states: &[Name],
    inputs: &[Name],
    stage_params: &[Name],
    horizon: usize,
) -> syn::Result<(Vec<InputConstraint>, Vec<PathConstraint>)> {
    let mut out: Vec<InputConstraint> = Vec::new();
    let mut path: Vec<PathConstraint> = Vec::new();
    for c in constraints {
        if symbols.kinds.contains_key(&c.name.text) {
            return Err(syn::Error::new(
                c.name.span,
                format!(
                    "constraint name `{}` is already a declared name; choose another",
                    c.name.text
                ),
            ));
        }
        if out.iter().any(|o| o.name == c.name.text) || path.iter().any(|o| o.name == c.name.text) {
            return Err(syn::Error::new(
                c.name.span,
                format!("duplicate constraint `{}`", c.name.text),
            ));
        }
        let lower = symbols.lower(&c.lower, Scope::SetUp)?;
        let upper = symbols.lower(&c.upper, Scope::SetUp)?;
        let expr = symbols.lower(&c.expr, Scope::Dynamics)?;
        let mut pool = crate::sym::Pool::new();
        let e = crate::emit::lower(&mut pool, &expr);
        let depends = |pool: &mut crate::sym::Pool, n: &Name| {
            let de = pool.diff(e, &n.text);
            pool.as_num(de) != Some(0.0)
        };
        let state_dep = states.iter().find(|n| depends(&mut pool, n)).cloned();
        let input_dep = inputs.iter().find(|n| depends(&mut pool, n)).cloned();
        let stage_dep = stage_params.iter().find(|n| depends(&mut pool, n)).cloned();
        // Affine in the inputs: every second derivative is zero (else the
        // first pair that is not).
        let mut curved = None;
        'pairs: for (i, a) in inputs.iter().enumerate() {
            let da = pool.diff(e, &a.text);
            for b in &inputs[i..] {
                let dab = pool.diff(da, &b.text);
                if pool.as_num(dab) != Some(0.0) {
                    curved = Some((a.text.clone(), b.text.clone()));
                    break 'pairs;
                }
            }
        }
        let input_row = state_dep.is_none()
            && stage_dep.is_none()
            && curved.is_none()
            && c.soft.is_none()
            && c.at.is_none();
        if !input_row {
            // A path constraint c(x_k, u_k, sp_k): of the states (stages
            // 1..=N), or of the inputs or stage parameters too (stages
            // 0..=N-1, there being neither at the terminal stage).
            if c.off {
                return Err(syn::Error::new(
                    c.name.span,
                    "`off` applies to input constraints; a path constraint is on (give infinite \
                     bounds in `OcpData` to drop it)",
                ));
            }
            let data = input_dep
                .as_ref()
                .map(|n| (n, "an input"))
                .or(stage_dep.as_ref().map(|n| (n, "a stage parameter")));
            let stage = |spec: StageSpec| match spec {
                StageSpec::At(k) => k,
                StageSpec::Horizon => horizon,
            };
            let (lo, hi) = if data.is_some() {
                (0, horizon - 1)
            } else {
                (1, horizon)
            };
            let stages = match c.at {
                None => (lo, hi),
                Some((a, sa, b, sb)) => {
                    let (a, b) = (stage(a), stage(b));
                    if let Some((n, what)) = data.filter(|_| b >= horizon && a <= b) {
                        return Err(syn::Error::new(
                            sb,
                            format!(
                                "constraint `{}` depends on `{}`, which is {what}: there is none \
                                 at the terminal stage {horizon}, `at` takes stages in 0..={}",
                                c.name.text,
                                n.text,
                                horizon - 1
                            ),
                        ));
                    }
                    if a < lo || a > b || b > hi {
                        let span = if b > hi { sb } else { sa };
                        let why = if data.is_some() {
                            ""
                        } else {
                            " (x_0 is measured)"
                        };
                        return Err(syn::Error::new(
                            span,
                            format!(
                                "`at` takes stages in {lo}..={hi}, the first at most the last{why}"
                            ),
                        ));
                    }
                    (a, b)
                }
            };
            let soft = match &c.soft {
                None => None,
                Some((a, b)) => Some((
                    symbols.lower(a, Scope::SetUp)?,
                    symbols.lower(b, Scope::SetUp)?,
                )),
            };
            path.push(PathConstraint {
                name: c.name.text.clone(),
                doc: c.doc.clone(),
                expr,
                lower,
                upper,
                soft,
                stages,
                mixed: input_dep.is_some(),
            });
            continue;
        }
        out.push(InputConstraint {
            name: c.name.text.clone(),
            doc: c.doc.clone(),
            expr,
            lower,
            upper,
            off: c.off,
        });
    }
    Ok((out, path))
}

/// Names of the form `tmpN` are the generator's temporaries.
fn is_temp_name(name: &str) -> bool {
    name.strip_prefix("tmp")
        .is_some_and(|rest| !rest.is_empty() && rest.bytes().all(|b| b.is_ascii_digit()))
}

#[cfg(test)]
mod tests {
    use super::parse_str;

    const Z: &str = r#"
        /// The Z agent.
        name: ZAgent,
        states: [z, W],
        inputs: [T],
        params: [g, m, Az, ts, qz, pz, rt, t_min, t_max],
        dynamics: {
            d(z)/dt = W;
            /// (16b)
            d(W)/dt = -g + (T - Az * W) / m;
        },
        discretization: euler(ts),
        horizon: 40,
        outputs: [z],
        cost: { q: [qz], r: [rt], p: [pz] },
        bounds: { T: [t_min, t_max] },
    "#;

    #[test]
    fn every_item_of_the_template_is_reserved() {
        let template = include_str!("../templates/module.rs.tera");
        for line in template.lines() {
            let line = line.trim_start();
            for kw in [
                "pub const ",
                "pub type ",
                "pub struct ",
                "pub fn ",
                "pub const fn ",
            ] {
                if let Some(rest) = line.strip_prefix(kw) {
                    let item: String = rest
                        .chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect();
                    if item.starts_with(|c: char| c.is_ascii_uppercase()) {
                        assert!(
                            super::RESERVED.contains(&item.as_str())
                                || super::MODULE_ITEMS.contains(&item.as_str()),
                            "`{item}` of the template is not reserved"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn parses_the_z_agent() {
        let ocp = parse_str(Z).expect("parses");
        assert_eq!(ocp.name, "ZAgent");
        assert_eq!(ocp.module, "z_agent");
        assert_eq!(ocp.states, ["z", "W"]);
        assert_eq!(ocp.dynamics.len(), 2);
        assert_eq!(ocp.dynamics[1].doc, ["(16b)"]);
        assert_eq!(ocp.horizon, 40);
        assert_eq!(ocp.outputs, [0]);
        assert_eq!(ocp.input_bounds.len(), 1);
        assert_eq!(ocp.doc, ["The Z agent."]);
    }

    #[test]
    fn exact_hessian_after_is_optional() {
        let default = parse_str(Z).expect("parses");
        assert_eq!(
            default.exact_hessian_after,
            crate::model::DEFAULT_EXACT_HESSIAN_AFTER
        );
        let three = parse_str(&Z.replace("horizon: 40,", "horizon: 40, exact_hessian_after: 3,"))
            .expect("parses");
        assert_eq!(three.exact_hessian_after, 3);
        let e = error_of(&Z.replace("horizon: 40,", "horizon: 40, exact_hessian_after: soon,"));
        assert!(e.contains("expected integer literal"), "{e}");
    }

    #[test]
    fn anderson_is_optional_and_at_most_aa_max() {
        assert_eq!(parse_str(Z).expect("parses").anderson_depth, None);
        let with = |v: &str| Z.replace("horizon: 40,", &format!("horizon: 40, anderson: {v},"));
        assert_eq!(
            parse_str(&with("0")).expect("parses").anderson_depth,
            Some(0)
        );
        assert_eq!(
            parse_str(&with("4")).expect("parses").anderson_depth,
            Some(4)
        );
        let e = error_of(&with("5"));
        assert!(e.contains("from 0 (off) to 4"), "{e}");
    }

    #[test]
    fn cold_start_is_optional() {
        assert_eq!(parse_str(Z).expect("parses").lifted_iterations, 0);
        let with = |v: &str| Z.replace("horizon: 40,", &format!("horizon: 40, cold_start: {v},"));
        assert_eq!(
            parse_str(&with("lifted(30)"))
                .expect("parses")
                .lifted_iterations,
            30
        );
        assert_eq!(
            parse_str(&with("single_shooting"))
                .expect("parses")
                .lifted_iterations,
            0
        );
        let e = error_of(&with("lifted(0)"));
        assert!(e.contains("at least 1 lifted iteration"), "{e}");
        let e = error_of(&with("homotopy"));
        assert!(e.contains("unknown cold start `homotopy`"), "{e}");
        let e = error_of(&with("lifted"));
        assert!(e.contains("parenthes"), "{e}");
    }

    #[test]
    fn soft_rows_after_is_optional_and_needs_a_soft_row() {
        assert_eq!(parse_str(Z).expect("parses").soft_rows_after, 0);
        let soft = Z.replace(
            "bounds: { T: [t_min, t_max] },",
            "bounds: { T: [t_min, t_max], z: soft [t_min, t_max] penalty(qz, pz) },",
        );
        let with = |src: &str, v: &str| {
            src.replace(
                "horizon: 40,",
                &format!("horizon: 40, soft_rows_after: {v},"),
            )
        };
        assert_eq!(parse_str(&soft).expect("parses").soft_rows_after, 0);
        for n in [1, 3, 1000] {
            let ocp = parse_str(&with(&soft, &n.to_string())).expect("parses");
            assert_eq!(ocp.soft_rows_after, n);
        }
        for v in ["0", "1001"] {
            let e = error_of(&with(&soft, v));
            assert!(e.contains("takes 1 to 1000 QPs"), "{v}: {e}");
        }
        let e = error_of(&with(Z, "3"));
        assert!(e.contains("needs a soft bound or soft constraint"), "{e}");
    }

    fn error_of(src: &str) -> String {
        match parse_str(src) {
            Ok(_) => panic!("expected an error"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn reports_each_mistake() {
        assert!(
            error_of(&Z.replace("(T - Az * W)", "(T - Ay * W)")).contains("undeclared symbol `Ay`")
        );
        assert!(error_of(&Z.replace("d(z)/dt = W;", "")).contains("state `z` has no derivative"));
        assert!(
            error_of(&Z.replace("params: [g,", "params: [g, g,")).contains("duplicate name `g`")
        );
        assert!(error_of(&Z.replace("T: [t_min", "Tx: [t_min"))
            .contains("bound on unknown variable `Tx`"));
        assert!(error_of(&Z.replace("horizon: 40", "horizon: 0")).contains("at least 1"));
        assert!(error_of(&Z.replace("q: [qz]", "q: [W]")).contains("set-up parameters"));
    }
}
