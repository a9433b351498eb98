//! Emission of expressions: straight-line Rust with common subexpressions
//! shared ([`emit`]), and readable infix maths ([`to_infix`]).

use super::{Func, Id, Node, Pool};

/// Straight-line code for several outputs with common-subexpression
/// elimination, from [`emit`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Code {
    /// `(temp name, rust expression)` in dependency order: each expression
    /// uses symbols, constants and earlier temps only. Meant to be printed as
    /// `let {name} = {expr};`.
    pub temps: Vec<(String, String)>,
    /// One Rust expression per requested output, using the temps.
    pub outputs: Vec<String>,
}

/// Characters [`emit`] leaves, beyond the 8 spaces of indentation, for the
/// statement around an output expression (`jac_x[11][11] = …;`): an output
/// expression is at most `max_line - OUTPUT_MARGIN` characters long.
pub const OUTPUT_MARGIN: usize = 28;

/// rustfmt's `fn_call_width`: the widest argument list it keeps on one line
/// for a call with two arguments, or whose argument is a call or a negation.
const CALL_WIDTH: usize = 60;

/// Operator precedence levels, loosest first.
const ADD: u8 = 1;
const MUL: u8 = 2;
const UNARY: u8 = 3;
const POW: u8 = 4;
const ATOM: u8 = 5;

/// The constants of `core::f64::consts`, printed by name (clippy rejects
/// literals that approximate them).
const NAMED: [(f64, &str); 19] = [
    (core::f64::consts::PI, "PI"),
    (core::f64::consts::TAU, "TAU"),
    (core::f64::consts::FRAC_PI_2, "FRAC_PI_2"),
    (core::f64::consts::FRAC_PI_3, "FRAC_PI_3"),
    (core::f64::consts::FRAC_PI_4, "FRAC_PI_4"),
    (core::f64::consts::FRAC_PI_6, "FRAC_PI_6"),
    (core::f64::consts::FRAC_PI_8, "FRAC_PI_8"),
    (core::f64::consts::FRAC_1_PI, "FRAC_1_PI"),
    (core::f64::consts::FRAC_2_PI, "FRAC_2_PI"),
    (core::f64::consts::FRAC_2_SQRT_PI, "FRAC_2_SQRT_PI"),
    (core::f64::consts::SQRT_2, "SQRT_2"),
    (core::f64::consts::FRAC_1_SQRT_2, "FRAC_1_SQRT_2"),
    (core::f64::consts::E, "E"),
    (core::f64::consts::LOG2_E, "LOG2_E"),
    (core::f64::consts::LOG2_10, "LOG2_10"),
    (core::f64::consts::LOG10_E, "LOG10_E"),
    (core::f64::consts::LOG10_2, "LOG10_2"),
    (core::f64::consts::LN_2, "LN_2"),
    (core::f64::consts::LN_10, "LN_10"),
];

/// A non-negative `f64` as a Rust float literal that parses back to the same
/// value (`1.0`, `0.5`, `1e-15`), or a named constant.
pub(super) fn literal(v: f64) -> String {
    if v.is_nan() {
        return "f64::NAN".into();
    }
    if v.is_infinite() {
        return "f64::INFINITY".into();
    }
    if let Some((_, name)) = NAMED.iter().find(|(c, _)| *c == v) {
        return format!("core::f64::consts::{name}");
    }
    // Debug prints the shortest round-trip form, always with `.` or `e`.
    format!("{v:?}")
}

/// A number as Rust: `(text, precedence)`, negative numbers as unary minus.
fn number(v: f64) -> (String, u8) {
    if v < 0.0 {
        (format!("-{}", literal(-v)), UNARY)
    } else {
        (literal(v), ATOM)
    }
}

/// Whether the node is a symbol or a constant (never a temp).
fn trivial(node: Node) -> bool {
    matches!(node, Node::Num(_) | Node::Sym(_))
}

/// Whether `x^n` is emitted as a product repeating the base (which must then
/// be a symbol, a constant or a temp).
fn repeats_base(n: i32) -> bool {
    matches!(n, 2 | 3 | -2 | -3)
}

/// The state of one emission.
struct Emitter<'a> {
    pool: &'a Pool,
    name_of: &'a dyn Fn(&str) -> String,
    /// The temp's name for nodes bound to a temp.
    temp: Vec<Option<String>>,
    /// The inline text and precedence of each rendered node.
    text: Vec<(String, u8)>,
    /// The placeholder name while temps are being chosen.
    placeholder: String,
}

impl Emitter<'_> {
    /// How node `c` reads as an operand: its temp or its inline text.
    fn operand(&self, c: Id) -> (&str, u8) {
        match &self.temp[c.index()] {
            Some(name) => (name, ATOM),
            None => {
                let (s, p) = &self.text[c.index()];
                (s, *p)
            }
        }
    }

    /// The operand `c`, parenthesised if it binds looser than `min`.
    fn wrap(&self, c: Id, min: u8) -> String {
        let (s, p) = self.operand(c);
        if p < min {
            format!("({s})")
        } else {
            s.to_string()
        }
    }

    /// The Rust text of node `n` from the texts of its operands.
    fn render(&self, n: Id) -> (String, u8) {
        match self.pool.node(n) {
            Node::Num(b) => number(f64::from_bits(b)),
            Node::Sym(i) => ((self.name_of)(self.pool.symbol_name(i)), ATOM),
            Node::Add(a, b) => (
                format!("{} + {}", self.wrap(a, ADD), self.wrap(b, MUL)),
                ADD,
            ),
            Node::Sub(a, b) => (
                format!("{} - {}", self.wrap(a, ADD), self.wrap(b, MUL)),
                ADD,
            ),
            Node::Mul(a, b) => (
                format!("{} * {}", self.wrap(a, MUL), self.wrap(b, UNARY)),
                MUL,
            ),
            Node::Div(a, b) => (
                format!("{} / {}", self.wrap(a, MUL), self.wrap(b, UNARY)),
                MUL,
            ),
            Node::Neg(a) => (format!("-{}", self.wrap(a, UNARY)), UNARY),
            Node::Powi(a, k) => {
                let base = self.wrap(a, UNARY);
                match k {
                    2 => (format!("{base} * {base}"), MUL),
                    3 => (format!("{base} * {base} * {base}"), MUL),
                    -1 => (format!("1.0 / {base}"), MUL),
                    -2 => (format!("1.0 / ({base} * {base})"), MUL),
                    -3 => (format!("1.0 / ({base} * {base} * {base})"), MUL),
                    _ => (format!("math::powi({}, {k})", self.operand(a).0), ATOM),
                }
            }
            Node::Call(f, a) => (format!("math::{}({})", f.name(), self.operand(a).0), ATOM),
        }
    }

    /// Whether `n` is a call whose arguments rustfmt would put on lines of
    /// their own: its heuristic `fn_call_width` (60) applies to calls with
    /// two arguments (`math::powi`) and to calls whose one argument is a call
    /// or a unary minus; other arguments may run to the line's end.
    fn call_too_wide(&self, n: Id) -> bool {
        let (arg, extra) = match self.pool.node(n) {
            Node::Call(_, a) => (a, 0),
            Node::Powi(a, k) if !repeats_base(k) && k != -1 => (a, 2 + k.to_string().len()),
            _ => return false,
        };
        let (text, _) = self.operand(arg);
        let nested = self.temp[arg.index()].is_none()
            && match self.pool.node(arg) {
                Node::Call(..) | Node::Neg(_) => true,
                Node::Powi(_, k) => !repeats_base(k) && k != -1,
                _ => false,
            };
        (extra > 0 || nested) && text.len() + extra > CALL_WIDTH
    }

    /// Renders `n` and, while its text is longer than `budget` (or it is a
    /// call rustfmt would break), binds its longest inlined operand to a
    /// temp (fitting that one in turn).
    fn fit(&mut self, n: Id, budget: usize, temp_budget: usize) {
        loop {
            self.text[n.index()] = self.render(n);
            if self.text[n.index()].0.len() <= budget && !self.call_too_wide(n) {
                return;
            }
            let longest = self
                .pool
                .node(n)
                .children()
                .into_iter()
                .filter(|&c| !trivial(self.pool.node(c)) && self.temp[c.index()].is_none())
                .max_by_key(|&c| (self.text[c.index()].0.len(), std::cmp::Reverse(c)));
            let Some(c) = longest else { return };
            self.temp[c.index()] = Some(self.placeholder.clone());
            self.fit(c, temp_budget, temp_budget);
        }
    }
}

/// Straight-line Rust for `outputs`, with common subexpressions shared.
///
/// - Every node other than a symbol or a constant that the outputs use more
///   than once becomes a temp `{temp_prefix}{k}` (`k` = 0, 1, … in
///   dependency order); the others are inlined.
/// - Lines stay short: a temp's statement `let {name} = {expr};` indented by
///   8 spaces is at most `max_line` characters, an output expression at most
///   `max_line - OUTPUT_MARGIN`; longer expressions are split by binding their
///   longest operands to temps (an expression with no operand left to split,
///   such as a very long symbol name, may exceed the bound).
/// - Calls are split the same way where rustfmt would break their arguments
///   over several lines (`math::powi(a, n)` with arguments wider than 60
///   characters, `math::sin(math::cos(..))` likewise).
/// - The text is what rustfmt prints for such expressions: spaces around
///   binary operators, unary minus as `-x`, calls as `math::sin(x)`,
///   parentheses only where precedence or the order of evaluation requires
///   them (`a - (b + c)`, `a / (b * c)`; sums and products are never
///   reassociated), float literals that parse back to the same `f64`
///   (`1.0`, `0.5`, `1e-15`; negative constants as unary minus).
/// - `x^2` and `x^3` are emitted as `x * x` and `x * x * x` (the base then is
///   a symbol or a temp), `x^-1`, `x^-2`, `x^-3` as `1.0 / x`, `1.0 / (x * x)`,
///   `1.0 / (x * x * x)`, other powers as `math::powi(x, n)` — the same bits as
///   `math::powi` in every case.
/// - `name_of` maps a symbol to the Rust place it reads (`x[0]`, `p.m`); the
///   place is used as an operand without parentheses, so it must be an atom.
///
/// The output is deterministic: the same pool and arguments give the same
/// text.
pub fn emit(
    pool: &Pool,
    outputs: &[Id],
    name_of: &dyn Fn(&str) -> String,
    temp_prefix: &str,
    max_line: usize,
) -> Code {
    let order = pool.reachable(outputs);
    let mut uses = vec![0usize; pool.len()];
    let mut temp: Vec<Option<String>> = vec![None; pool.len()];
    for &n in &order {
        for c in pool.node(n).children() {
            uses[c.index()] += 1;
        }
    }
    for &o in outputs {
        uses[o.index()] += 1;
    }
    let digits = order.len().max(1).to_string().len();
    let placeholder = format!("{temp_prefix}{}", "0".repeat(digits));
    for &n in &order {
        let node = pool.node(n);
        if !trivial(node) && uses[n.index()] > 1 {
            temp[n.index()] = Some(placeholder.clone());
        }
        if let Node::Powi(a, k) = node {
            if repeats_base(k) && !trivial(pool.node(a)) {
                temp[a.index()] = Some(placeholder.clone());
            }
        }
    }
    let mut em = Emitter {
        pool,
        name_of,
        temp,
        text: vec![(String::new(), ATOM); pool.len()],
        placeholder: placeholder.clone(),
    };
    // Choose the temps: fit every node bottom-up, then the outputs.
    let temp_budget = max_line.saturating_sub(16 + placeholder.len());
    let output_budget = max_line.saturating_sub(OUTPUT_MARGIN);
    for &n in &order {
        if trivial(pool.node(n)) {
            em.text[n.index()] = em.render(n);
        } else {
            em.fit(n, temp_budget, temp_budget);
        }
    }
    for &o in outputs {
        if !trivial(pool.node(o)) && em.temp[o.index()].is_none() {
            em.fit(o, output_budget, temp_budget);
        }
    }
    // Name the temps in dependency order and render for real.
    let mut k = 0;
    for &n in &order {
        if em.temp[n.index()].is_some() {
            em.temp[n.index()] = Some(format!("{temp_prefix}{k}"));
            k += 1;
        }
    }
    let mut temps = Vec::with_capacity(k);
    for &n in &order {
        em.text[n.index()] = em.render(n);
        if let Some(name) = &em.temp[n.index()] {
            temps.push((name.clone(), em.text[n.index()].0.clone()));
        }
    }
    let outputs = outputs
        .iter()
        .map(|&o| em.operand(o).0.to_string())
        .collect();
    Code { temps, outputs }
}

/// A number in readable maths: integers without a fractional part.
fn infix_number(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.0}")
    } else {
        format!("{v:?}")
    }
}

/// `e` as readable maths for documentation, e.g. `-g + (T - Az*W)/m`: `*`
/// and `/` without spaces, `+` and `-` with, powers as `x^2`, calls as
/// `sin(x)`. Shared subexpressions are written out each time they occur.
pub fn to_infix(pool: &Pool, e: Id) -> String {
    let order = pool.reachable(&[e]);
    let mut text: Vec<(String, u8)> = vec![(String::new(), ATOM); pool.len()];
    for &n in &order {
        let w = |c: Id, min: u8| {
            let (s, p) = &text[c.index()];
            if *p < min {
                format!("({s})")
            } else {
                s.clone()
            }
        };
        let r = match pool.node(n) {
            Node::Num(b) => {
                let v = f64::from_bits(b);
                if v < 0.0 {
                    (format!("-{}", infix_number(-v)), UNARY)
                } else {
                    (infix_number(v), ATOM)
                }
            }
            Node::Sym(i) => (pool.symbol_name(i).to_string(), ATOM),
            Node::Add(a, b) => (format!("{} + {}", w(a, ADD), w(b, MUL)), ADD),
            Node::Sub(a, b) => (format!("{} - {}", w(a, ADD), w(b, MUL)), ADD),
            Node::Mul(a, b) => (format!("{}*{}", w(a, MUL), w(b, UNARY)), MUL),
            Node::Div(a, b) => (format!("{}/{}", w(a, MUL), w(b, UNARY)), MUL),
            Node::Neg(a) => (format!("-{}", w(a, UNARY)), UNARY),
            Node::Powi(a, k) => {
                let exp = if k < 0 {
                    format!("({k})")
                } else {
                    k.to_string()
                };
                (format!("{}^{exp}", w(a, ATOM)), POW)
            }
            Node::Call(f, a) => {
                let name = match f {
                    Func::Sin => "sin",
                    Func::Cos => "cos",
                    Func::Tan => "tan",
                    Func::Sqrt => "sqrt",
                    Func::Exp => "exp",
                };
                (format!("{name}({})", text[a.index()].0), ATOM)
            }
        };
        text[n.index()] = r;
    }
    std::mem::take(&mut text[e.index()].0)
}
