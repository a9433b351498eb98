//! Symbolic expressions: a hash-consed DAG with simplifying constructors,
//! exact differentiation, substitution, evaluation, and emission of
//! straight-line Rust with common subexpressions shared ([`emit`]).
//!
//! Every node lives in a [`Pool`] and is named by an [`Id`]. Structurally
//! equal nodes are stored once, and the operands of `+` and `*` are put in a
//! canonical order, so `a * b` and `b * a` have the same id. A node's
//! operands always have smaller ids than the node itself.
//!
//! The constructors simplify as they build:
//!
//! - constants are folded only when the `f64` operation is exact (`2 * 3`,
//!   `1 / 4`, not `1 / 3`), so the emitted code rounds exactly as the
//!   declaration is written;
//! - identities: `x + 0`, `x - 0`, `0 - x = -x`, `x - x = 0`, `x * 1`,
//!   `x / 1`, `x / x = 1`, `0 / x = 0`, `--x = x`, `x^0 = 1`, `x^1 = x`,
//!   `(x^a)^b = x^(ab)`, `x * x = x^2`, `x^a * x^b = x^(a+b)`, and
//!   `x * 0 = 0` — which is wrong for an infinite or NaN `x`, harmless for
//!   models whose values are finite;
//! - signs move outwards: `(-a) * b = -(a b)`, `a / (-b) = -(a / b)`,
//!   `a + (-b) = a - b`, `a - (-b) = a + b`, `-(a - b) = b - a`,
//!   `sin(-x) = -sin(x)`, `cos(-x) = cos(x)`, `(-x)^2 = x^2`; a negative
//!   constant factor stays a coefficient (`-2 * x`); all of these are exact
//!   in IEEE arithmetic;
//! - numeric coefficients and offsets are collected where cheap and exact:
//!   `2 (3 x) = 6 x`, `x + x = 2 x`, `c x + d x = (c + d) x`,
//!   `(x - 1) - 0.5 = x - 1.5` (these round slightly differently from the
//!   written form; everything else rounds exactly as written).
//!
//! Sums and products are kept binary, in the order they are written: there is
//! no reassociation, so the emitted code evaluates like hand-written maths.

use std::collections::{BTreeSet, HashMap};

mod code;
#[cfg(test)]
mod tests;

pub use code::{emit, to_infix, Code, OUTPUT_MARGIN};

/// The name of a node in a [`Pool`]. Ids grow with creation: a node's
/// operands have smaller ids than the node.
#[derive(Copy, Clone, Eq, PartialEq, Hash, Ord, PartialOrd, Debug)]
pub struct Id(u32);

impl Id {
    /// The position of the node in its pool.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// An elementary function of one argument.
#[derive(Copy, Clone, Eq, PartialEq, Hash, Ord, PartialOrd, Debug)]
pub enum Func {
    /// Sine (radians).
    Sin,
    /// Cosine (radians).
    Cos,
    /// Tangent (radians).
    Tan,
    /// Square root.
    Sqrt,
    /// Exponential.
    Exp,
}

impl Func {
    /// The function's name, as in the DSL and in the generated `math` module.
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Sqrt => "sqrt",
            Func::Exp => "exp",
        }
    }

    /// Looks a function up by its DSL name.
    pub fn from_name(name: &str) -> Option<Func> {
        Some(match name {
            "sin" => Func::Sin,
            "cos" => Func::Cos,
            "tan" => Func::Tan,
            "sqrt" => Func::Sqrt,
            "exp" => Func::Exp,
            _ => return None,
        })
    }

    /// The function applied to a number, with `std`.
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Func::Sin => x.sin(),
            Func::Cos => x.cos(),
            Func::Tan => x.tan(),
            Func::Sqrt => x.sqrt(),
            Func::Exp => x.exp(),
        }
    }
}

/// One node of the expression DAG, as stored in a [`Pool`] (see
/// [`Pool::node`]).
#[derive(Copy, Clone, Eq, PartialEq, Hash, Debug)]
pub enum Node {
    /// A constant, by its bit pattern (`-0.0` is stored as `0.0`); see
    /// [`Pool::as_num`].
    Num(u64),
    /// A named symbol: the index of its name (see [`Pool::symbol_name`]).
    Sym(u32),
    /// `a + b`, operands in canonical order (constants last).
    Add(Id, Id),
    /// `a - b`.
    Sub(Id, Id),
    /// `a * b`, operands in canonical order (constants first).
    Mul(Id, Id),
    /// `a / b`.
    Div(Id, Id),
    /// `-a`.
    Neg(Id),
    /// `a^n` for an integer `n` other than 0 and 1.
    Powi(Id, i32),
    /// `f(a)`.
    Call(Func, Id),
}

impl Node {
    /// The operands of the node, in order.
    pub fn children(&self) -> Vec<Id> {
        match *self {
            Node::Num(_) | Node::Sym(_) => Vec::new(),
            Node::Add(a, b) | Node::Sub(a, b) | Node::Mul(a, b) | Node::Div(a, b) => vec![a, b],
            Node::Neg(a) | Node::Powi(a, _) | Node::Call(_, a) => vec![a],
        }
    }
}

/// The arena of expressions, hash-consed: structurally equal nodes share one
/// [`Id`].
#[derive(Default, Debug, Clone)]
pub struct Pool {
    nodes: Vec<Node>,
    index: HashMap<Node, Id>,
    names: Vec<String>,
    name_index: HashMap<String, u32>,
    /// Derivatives already taken: (node, symbol node) -> derivative.
    derivatives: HashMap<(Id, Id), Id>,
}

/// `a + b` if it is exact (and finite).
fn exact_add(a: f64, b: f64) -> Option<f64> {
    let s = a + b;
    if !s.is_finite() {
        return None;
    }
    let bb = s - a;
    let err = (a - (s - bb)) + (b - bb);
    (err == 0.0).then_some(s)
}

/// Splits `a` into two halves of 26 bits (Veltkamp), for [`exact_mul`].
fn split(a: f64) -> (f64, f64) {
    let c = 134_217_729.0 * a;
    let hi = c - (c - a);
    (hi, a - hi)
}

/// `a * b` if it is exact (and finite, and far from the subnormal range).
fn exact_mul(a: f64, b: f64) -> Option<f64> {
    let p = a * b;
    if p == 0.0 {
        return Some(0.0);
    }
    if !p.is_finite() || p.abs() > 1e300 || p.abs() < 1e-280 || a.abs() > 1e300 || b.abs() > 1e300 {
        return None;
    }
    let (ah, al) = split(a);
    let (bh, bl) = split(b);
    let err = ((ah * bh - p) + ah * bl + al * bh) + al * bl;
    (err == 0.0).then_some(p)
}

/// `a / b` if it is exact.
fn exact_div(a: f64, b: f64) -> Option<f64> {
    if b == 0.0 {
        return None;
    }
    let q = a / b;
    (exact_mul(q, b)? == a).then_some(q)
}

/// `a^n` if every multiplication of the binary powering is exact.
fn exact_powi(a: f64, n: i32) -> Option<f64> {
    let mut base = a;
    let mut m = n.unsigned_abs();
    let mut r = 1.0;
    loop {
        if m & 1 != 0 {
            r = exact_mul(r, base)?;
        }
        m /= 2;
        if m == 0 {
            break;
        }
        base = exact_mul(base, base)?;
    }
    if n < 0 {
        exact_div(1.0, r)
    } else {
        Some(r)
    }
}

/// `x^n` by the binary powering of LLVM's `__powidf2` (the same bits as
/// `f64::powi` and as the generated `math::powi`).
pub(crate) fn powi_f64(x: f64, n: i32) -> f64 {
    let mut a = x;
    let mut b = n;
    let mut r = 1.0;
    loop {
        if b & 1 != 0 {
            r *= a;
        }
        b /= 2;
        if b == 0 {
            break;
        }
        a *= a;
    }
    if n < 0 {
        1.0 / r
    } else {
        r
    }
}

impl Pool {
    /// An empty pool.
    pub fn new() -> Self {
        Self::default()
    }

    /// The number of nodes in the pool.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the pool holds no node.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The node named `e`.
    pub fn node(&self, e: Id) -> Node {
        self.nodes[e.index()]
    }

    /// The name of the symbol with index `i` (from [`Node::Sym`]).
    pub fn symbol_name(&self, i: u32) -> &str {
        &self.names[i as usize]
    }

    /// Stores `node` unless an equal node exists, and returns its id.
    fn intern(&mut self, node: Node) -> Id {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let id = Id(u32::try_from(self.nodes.len()).expect("too many nodes"));
        self.nodes.push(node);
        self.index.insert(node, id);
        id
    }

    /// The constant `v` (`-0.0` becomes `0.0`).
    pub fn num(&mut self, v: f64) -> Id {
        let v = if v == 0.0 { 0.0 } else { v };
        self.intern(Node::Num(v.to_bits()))
    }

    /// The named symbol `name` (a state, input or parameter).
    pub fn sym(&mut self, name: &str) -> Id {
        let i = match self.name_index.get(name) {
            Some(&i) => i,
            None => {
                let i = u32::try_from(self.names.len()).expect("too many symbols");
                self.names.push(name.to_string());
                self.name_index.insert(name.to_string(), i);
                i
            }
        };
        self.intern(Node::Sym(i))
    }

    /// The value of `e` if it is a constant.
    pub fn as_num(&self, e: Id) -> Option<f64> {
        match self.node(e) {
            Node::Num(b) => Some(f64::from_bits(b)),
            _ => None,
        }
    }

    /// Whether `e` is the constant `v`.
    fn is(&self, e: Id, v: f64) -> bool {
        self.as_num(e) == Some(v)
    }

    /// `-e` if `e` is `-a` (then `a`), a negative constant or a product with
    /// a negative coefficient (`-2 x y`, then `2 x y`).
    fn negated(&mut self, e: Id) -> Option<Id> {
        match self.node(e) {
            Node::Neg(a) => Some(a),
            Node::Num(b) if f64::from_bits(b) < 0.0 => Some(self.num(-f64::from_bits(b))),
            Node::Mul(..) if self.coefficient_sign(e) == Some(true) => Some(self.flip(e)),
            _ => None,
        }
    }

    /// Whether the constant factor leading the product chain `e` (its
    /// leftmost operand, `c` in `c * x * y`) is negative; `None` if it has no
    /// such factor.
    fn coefficient_sign(&self, e: Id) -> Option<bool> {
        match self.node(e) {
            Node::Num(b) => Some(f64::from_bits(b) < 0.0),
            Node::Mul(a, _) => self.coefficient_sign(a),
            _ => None,
        }
    }

    /// `-e` for a product chain with a leading constant, by negating that
    /// constant (exact).
    fn flip(&mut self, e: Id) -> Id {
        match self.node(e) {
            Node::Num(b) => self.num(-f64::from_bits(b)),
            Node::Mul(a, b) => {
                let a = self.flip(a);
                self.mul(a, b)
            }
            _ => unreachable!("flip of a node without a leading constant"),
        }
    }

    /// `(c, x)` with `e = c x` for a constant `c` (1 if `e` has no factor).
    fn coefficient(&self, e: Id) -> (f64, Id) {
        if let Node::Mul(c, x) = self.node(e) {
            if let Some(c) = self.as_num(c) {
                return (c, x);
            }
        }
        (1.0, e)
    }

    /// `(x, k)` with `e = x + k` for a constant `k` (from `x + k` or `x - k`).
    fn offset(&self, e: Id) -> Option<(Id, f64)> {
        match self.node(e) {
            Node::Add(x, k) => self.as_num(k).map(|k| (x, k)),
            Node::Sub(x, k) => self.as_num(k).map(|k| (x, -k)),
            _ => None,
        }
    }

    /// `x + (k + c)` for `e = x + k`, when `k + c` is exact.
    fn shift(&mut self, e: Id, c: f64) -> Option<Id> {
        let (x, k) = self.offset(e)?;
        let s = exact_add(k, c)?;
        let s = self.num(s);
        Some(self.add(x, s))
    }

    /// `a + b`.
    pub fn add(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_num(a), self.as_num(b)) {
            if let Some(s) = exact_add(x, y) {
                return self.num(s);
            }
        }
        if self.is(a, 0.0) {
            return b;
        }
        if self.is(b, 0.0) {
            return a;
        }
        match (self.negated(a), self.negated(b)) {
            (Some(x), Some(y)) => {
                let s = self.add(x, y);
                return self.neg(s);
            }
            (None, Some(y)) => return self.sub(a, y),
            (Some(x), None) => return self.sub(b, x),
            (None, None) => {}
        }
        if a == b {
            let two = self.num(2.0);
            return self.mul(two, a);
        }
        // (x + k) + c = x + (k + c).
        if let Some(c) = self.as_num(b) {
            if let Some(e) = self.shift(a, c) {
                return e;
            }
        }
        if let Some(c) = self.as_num(a) {
            if let Some(e) = self.shift(b, c) {
                return e;
            }
        }
        let (ca, xa) = self.coefficient(a);
        let (cb, xb) = self.coefficient(b);
        if xa == xb && (ca != 1.0 || cb != 1.0) {
            if let Some(c) = exact_add(ca, cb) {
                let c = self.num(c);
                return self.mul(c, xa);
            }
        }
        // Canonical order: constants last, a sum first (so that chains read
        // `a + b + c`; of two sums the newer, usually the accumulating one),
        // otherwise by id.
        let key = |p: &Pool, e: Id| {
            let is_sum = matches!(p.node(e), Node::Add(..) | Node::Sub(..));
            let rank = if is_sum {
                -i64::from(e.0)
            } else {
                i64::from(e.0)
            };
            (p.as_num(e).is_some(), !is_sum, rank)
        };
        let (a, b) = if key(self, a) <= key(self, b) {
            (a, b)
        } else {
            (b, a)
        };
        self.intern(Node::Add(a, b))
    }

    /// `a - b`.
    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_num(a), self.as_num(b)) {
            if let Some(s) = exact_add(x, -y) {
                return self.num(s);
            }
        }
        if a == b {
            return self.num(0.0);
        }
        if self.is(b, 0.0) {
            return a;
        }
        if self.is(a, 0.0) {
            return self.neg(b);
        }
        match (self.negated(a), self.negated(b)) {
            (Some(x), Some(y)) => return self.sub(y, x),
            (None, Some(y)) => return self.add(a, y),
            (Some(x), None) => {
                let s = self.add(x, b);
                return self.neg(s);
            }
            (None, None) => {}
        }
        // (x + k) - c = x + (k - c).
        if let Some(c) = self.as_num(b) {
            if let Some(e) = self.shift(a, -c) {
                return e;
            }
        }
        let (ca, xa) = self.coefficient(a);
        let (cb, xb) = self.coefficient(b);
        if xa == xb {
            if let Some(c) = exact_add(ca, -cb) {
                let c = self.num(c);
                return self.mul(c, xa);
            }
        }
        self.intern(Node::Sub(a, b))
    }

    /// `a * b`.
    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        let (na, nb) = (self.as_num(a), self.as_num(b));
        if let (Some(x), Some(y)) = (na, nb) {
            if let Some(p) = exact_mul(x, y) {
                return self.num(p);
            }
        }
        if na == Some(0.0) || nb == Some(0.0) {
            return self.num(0.0);
        }
        if na == Some(1.0) {
            return b;
        }
        if nb == Some(1.0) {
            return a;
        }
        if na == Some(-1.0) {
            return self.neg(b);
        }
        if nb == Some(-1.0) {
            return self.neg(a);
        }
        // Constants first.
        if nb.is_some() && na.is_none() {
            return self.mul(b, a);
        }
        if let Some(c) = na {
            // c (-d) = (-c) d for a constant d; c (-x) = (-c) x;
            // c (d x) = (c d) x when exact.
            if let Some(d) = nb.filter(|&d| d < 0.0) {
                let (c, d) = (self.num(-c), self.num(-d));
                return self.mul(c, d);
            }
            if let Node::Neg(x) = self.node(b) {
                let c = self.num(-c);
                return self.mul(c, x);
            }
            let (d, x) = self.coefficient(b);
            if d != 1.0 {
                if let Some(p) = exact_mul(c, d) {
                    let p = self.num(p);
                    return self.mul(p, x);
                }
            }
            return self.intern(Node::Mul(a, b));
        }
        if let Node::Neg(x) = self.node(a) {
            let p = self.mul(x, b);
            return self.neg(p);
        }
        if let Node::Neg(y) = self.node(b) {
            let p = self.mul(a, y);
            return self.neg(p);
        }
        // Powers of one base.
        let (ba, ea) = self.base_exponent(a);
        let (bb, eb) = self.base_exponent(b);
        if ba == bb {
            if let Some(n) = ea.checked_add(eb) {
                return self.powi(ba, n);
            }
        }
        // Canonical order (both operands are not constants here): a product
        // first (so that chains read `a * b * c`; of two products the newer),
        // otherwise by id.
        let key = |p: &Pool, e: Id| {
            let is_product = matches!(p.node(e), Node::Mul(..) | Node::Div(..));
            let rank = if is_product {
                -i64::from(e.0)
            } else {
                i64::from(e.0)
            };
            (!is_product, rank)
        };
        let (a, b) = if key(self, a) <= key(self, b) {
            (a, b)
        } else {
            (b, a)
        };
        self.intern(Node::Mul(a, b))
    }

    /// `(x, n)` with `e = x^n` (`n = 1` if `e` is not a power).
    fn base_exponent(&self, e: Id) -> (Id, i32) {
        match self.node(e) {
            Node::Powi(x, n) => (x, n),
            _ => (e, 1),
        }
    }

    /// `a / b` (division by a constant stays a division).
    pub fn div(&mut self, a: Id, b: Id) -> Id {
        let (na, nb) = (self.as_num(a), self.as_num(b));
        if let (Some(x), Some(y)) = (na, nb) {
            if let Some(q) = exact_div(x, y) {
                return self.num(q);
            }
        }
        if na == Some(0.0) && nb != Some(0.0) {
            return self.num(0.0);
        }
        if nb == Some(1.0) {
            return a;
        }
        if nb == Some(-1.0) {
            return self.neg(a);
        }
        if a == b {
            return self.num(1.0);
        }
        if let Some(y) = self.negated(b) {
            let q = self.div(a, y);
            return self.neg(q);
        }
        if let Some(x) = self.negated(a) {
            let q = self.div(x, b);
            return self.neg(q);
        }
        self.intern(Node::Div(a, b))
    }

    /// `-a`.
    pub fn neg(&mut self, a: Id) -> Id {
        match self.node(a) {
            Node::Num(b) => self.num(-f64::from_bits(b)),
            Node::Neg(x) => x,
            Node::Sub(x, y) => self.sub(y, x),
            Node::Mul(..) if self.coefficient_sign(a).is_some() => self.flip(a),
            _ => self.intern(Node::Neg(a)),
        }
    }

    /// `a^n` for an integer `n`.
    pub fn powi(&mut self, a: Id, n: i32) -> Id {
        if n == 0 {
            return self.num(1.0);
        }
        if n == 1 {
            return a;
        }
        if let Some(x) = self.as_num(a) {
            if let Some(p) = exact_powi(x, n) {
                return self.num(p);
            }
        }
        if let Some(x) = self.negated(a) {
            let p = self.powi(x, n);
            return if n % 2 == 0 { p } else { self.neg(p) };
        }
        if let Node::Powi(x, m) = self.node(a) {
            if let Some(k) = m.checked_mul(n) {
                return self.powi(x, k);
            }
        }
        self.intern(Node::Powi(a, n))
    }

    /// `f(a)`; folded for the arguments where the value is exact (`sin 0`,
    /// `cos 0`, `exp 0`, `sqrt` of a perfect square).
    pub fn call(&mut self, f: Func, a: Id) -> Id {
        if let Some(x) = self.as_num(a) {
            let folded = match f {
                Func::Sin | Func::Tan if x == 0.0 => Some(0.0),
                Func::Cos | Func::Exp if x == 0.0 => Some(1.0),
                Func::Sqrt if x >= 0.0 => {
                    let s = x.sqrt();
                    (exact_mul(s, s) == Some(x)).then_some(s)
                }
                _ => None,
            };
            if let Some(v) = folded {
                return self.num(v);
            }
        }
        if let Node::Neg(x) = self.node(a) {
            match f {
                Func::Sin | Func::Tan => {
                    let y = self.call(f, x);
                    return self.neg(y);
                }
                Func::Cos => return self.call(f, x),
                Func::Sqrt | Func::Exp => {}
            }
        }
        self.intern(Node::Call(f, a))
    }

    /// The nodes reachable from `roots`, in increasing id order (operands
    /// before the nodes that use them).
    pub fn reachable(&self, roots: &[Id]) -> Vec<Id> {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack: Vec<Id> = roots.to_vec();
        while let Some(e) = stack.pop() {
            if seen[e.index()] {
                continue;
            }
            seen[e.index()] = true;
            stack.extend(self.node(e).children());
        }
        (0..self.nodes.len())
            .filter(|&i| seen[i])
            .map(|i| Id(i as u32))
            .collect()
    }

    /// The exact derivative of `e` by the symbol `sym`, simplified;
    /// memoised per (node, symbol), so repeated calls and shared subtrees
    /// cost nothing.
    ///
    /// Rules: `(a b)' = a' b + a b'`, `(a/b)' = (a' - (a/b) b')/b`,
    /// `(a^n)' = n a^(n-1) a'`, `sin' = cos`, `cos' = -sin`,
    /// `tan(a)' = (1 + tan(a)^2) a'`, `sqrt(a)' = a'/(2 sqrt(a))`,
    /// `exp(a)' = exp(a) a'` — the node itself is reused where it appears.
    pub fn diff(&mut self, e: Id, sym: &str) -> Id {
        let s = self.sym(sym);
        let order = self.reachable(&[e]);
        for &n in &order {
            if self.derivatives.contains_key(&(n, s)) {
                continue;
            }
            let d = |p: &Pool, x: Id| p.derivatives[&(x, s)];
            let r = match self.node(n) {
                Node::Num(_) => self.num(0.0),
                Node::Sym(_) => self.num(if n == s { 1.0 } else { 0.0 }),
                Node::Add(a, b) => {
                    let (da, db) = (d(self, a), d(self, b));
                    self.add(da, db)
                }
                Node::Sub(a, b) => {
                    let (da, db) = (d(self, a), d(self, b));
                    self.sub(da, db)
                }
                Node::Mul(a, b) => {
                    let (da, db) = (d(self, a), d(self, b));
                    let l = self.mul(da, b);
                    let r = self.mul(a, db);
                    self.add(l, r)
                }
                Node::Div(a, b) => {
                    let (da, db) = (d(self, a), d(self, b));
                    let t = self.mul(n, db);
                    let num = self.sub(da, t);
                    self.div(num, b)
                }
                Node::Neg(a) => {
                    let da = d(self, a);
                    self.neg(da)
                }
                Node::Powi(a, k) => {
                    let da = d(self, a);
                    let c = self.num(f64::from(k));
                    // a^(k-1), also for k = i32::MIN (as a^k / a)
                    let p = match k.checked_sub(1) {
                        Some(k1) => self.powi(a, k1),
                        None => {
                            let ak = self.powi(a, k);
                            self.div(ak, a)
                        }
                    };
                    let cp = self.mul(c, p);
                    self.mul(cp, da)
                }
                Node::Call(f, a) => {
                    let da = d(self, a);
                    match f {
                        Func::Sin => {
                            let c = self.call(Func::Cos, a);
                            self.mul(c, da)
                        }
                        Func::Cos => {
                            let sn = self.call(Func::Sin, a);
                            let p = self.mul(sn, da);
                            self.neg(p)
                        }
                        Func::Tan => {
                            let one = self.num(1.0);
                            let t2 = self.powi(n, 2);
                            let outer = self.add(one, t2);
                            self.mul(outer, da)
                        }
                        Func::Sqrt => {
                            let two = self.num(2.0);
                            let den = self.mul(two, n);
                            self.div(da, den)
                        }
                        Func::Exp => self.mul(n, da),
                    }
                }
            };
            self.derivatives.insert((n, s), r);
        }
        self.derivatives[&(e, s)]
    }

    /// `e` with the symbols named in `map` replaced by their expressions
    /// (all at once, not recursively), rebuilt through the simplifying
    /// constructors. Used to build the stages of RK4.
    pub fn subst(&mut self, e: Id, map: &HashMap<String, Id>) -> Id {
        let order = self.reachable(&[e]);
        let mut new: HashMap<Id, Id> = HashMap::with_capacity(order.len());
        for &n in &order {
            let m = |x: Id| new[&x];
            let r = match self.node(n) {
                Node::Num(_) => n,
                Node::Sym(i) => map.get(&self.names[i as usize]).copied().unwrap_or(n),
                Node::Add(a, b) => self.add(m(a), m(b)),
                Node::Sub(a, b) => self.sub(m(a), m(b)),
                Node::Mul(a, b) => self.mul(m(a), m(b)),
                Node::Div(a, b) => self.div(m(a), m(b)),
                Node::Neg(a) => self.neg(m(a)),
                Node::Powi(a, k) => self.powi(m(a), k),
                Node::Call(f, a) => self.call(f, m(a)),
            };
            new.insert(n, r);
        }
        new[&e]
    }

    /// The value of `e` with the symbols given by `env`, in `f64` with the
    /// operations in the order the emitted code performs them (`std`'s
    /// elementary functions, `powi` as in `math::powi`). For tests.
    pub fn eval(&self, e: Id, env: &dyn Fn(&str) -> f64) -> f64 {
        let order = self.reachable(&[e]);
        let mut val: HashMap<Id, f64> = HashMap::with_capacity(order.len());
        for &n in &order {
            let v = |x: Id| val[&x];
            let r = match self.node(n) {
                Node::Num(b) => f64::from_bits(b),
                Node::Sym(i) => env(&self.names[i as usize]),
                Node::Add(a, b) => v(a) + v(b),
                Node::Sub(a, b) => v(a) - v(b),
                Node::Mul(a, b) => v(a) * v(b),
                Node::Div(a, b) => v(a) / v(b),
                Node::Neg(a) => -v(a),
                Node::Powi(a, k) => powi_f64(v(a), k),
                Node::Call(f, a) => f.apply(v(a)),
            };
            val.insert(n, r);
        }
        val[&e]
    }

    /// The free symbols of `e` (to detect constant Jacobians).
    pub fn symbols(&self, e: Id) -> BTreeSet<String> {
        self.reachable(&[e])
            .into_iter()
            .filter_map(|n| match self.node(n) {
                Node::Sym(i) => Some(self.names[i as usize].clone()),
                _ => None,
            })
            .collect()
    }
}
