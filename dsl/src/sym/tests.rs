//! Tests of the symbolic expressions: simplification, hash-consing,
//! derivatives against finite differences, substitution, and emission (exact
//! texts, CSE, line lengths, and a round trip through a small evaluator of
//! the emitted Rust).

use rand::SeedableRng;
use std::collections::HashMap;

use super::code::OUTPUT_MARGIN;
use super::*;

/// rand's `XorShiftRng`, seeded, with the draws the tests take.
struct Rng(rand_xorshift::XorShiftRng);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(rand_xorshift::XorShiftRng::seed_from_u64(seed))
    }

    fn next_u64(&mut self) -> u64 {
        rand::Rng::next_u64(&mut self.0)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

const VARS: [&str; 3] = ["x", "y", "z"];

/// A random expression over x, y, z whose value stays moderate on [-2, 2]^3.
fn random_expr(p: &mut Pool, rng: &mut Rng, depth: u32) -> Id {
    if depth == 0 || rng.below(5) == 0 {
        return match rng.below(4) {
            0 => {
                let c = [0.5, 2.0, 3.0, -1.5, 0.1, 1.0, 0.0, -1.0][rng.below(8) as usize];
                p.num(c)
            }
            _ => p.sym(VARS[rng.below(3) as usize]),
        };
    }
    let a = random_expr(p, rng, depth - 1);
    match rng.below(12) {
        0 | 1 => {
            let b = random_expr(p, rng, depth - 1);
            p.add(a, b)
        }
        2 | 3 => {
            let b = random_expr(p, rng, depth - 1);
            p.sub(a, b)
        }
        4 | 5 => {
            let b = random_expr(p, rng, depth - 1);
            p.mul(a, b)
        }
        6 => {
            // a / (2 + cos b): the divisor stays in [1, 3].
            let b = random_expr(p, rng, depth - 1);
            let two = p.num(2.0);
            let c = p.call(Func::Cos, b);
            let d = p.add(two, c);
            p.div(a, d)
        }
        7 => p.neg(a),
        8 => {
            let s = p.call(Func::Sin, a);
            let f = [Func::Sin, Func::Cos, Func::Exp][rng.below(3) as usize];
            p.call(f, s)
        }
        9 => {
            // tan(sin(a) / 2), sqrt(1 + a^2)
            let s = p.call(Func::Sin, a);
            if rng.below(2) == 0 {
                let half = p.num(0.5);
                let h = p.mul(half, s);
                p.call(Func::Tan, h)
            } else {
                let one = p.num(1.0);
                let a2 = p.powi(a, 2);
                let r = p.add(one, a2);
                p.call(Func::Sqrt, r)
            }
        }
        10 => {
            // (2 + sin a)^n
            let s = p.call(Func::Sin, a);
            let two = p.num(2.0);
            let b = p.add(two, s);
            let n = rng.below(9) as i32 - 4;
            p.powi(b, n)
        }
        _ => {
            let s = p.call(Func::Sin, a);
            p.powi(s, rng.below(4) as i32 + 2)
        }
    }
}

fn env_of(v: [f64; 3]) -> impl Fn(&str) -> f64 {
    move |s: &str| match s {
        "x" => v[0],
        "y" => v[1],
        "z" => v[2],
        _ => panic!("unknown symbol {s}"),
    }
}

#[test]
fn hash_consing_shares_equal_nodes() {
    let mut p = Pool::new();
    let a = p.sym("a");
    let b = p.sym("b");
    assert_eq!(p.sym("a"), a);
    assert_eq!(p.mul(a, b), p.mul(b, a));
    assert_eq!(p.add(a, b), p.add(b, a));
    assert_ne!(p.sub(a, b), p.sub(b, a));
    let s = p.call(Func::Sin, a);
    assert_eq!(p.call(Func::Sin, a), s);
    assert_eq!(p.num(1.5), p.num(1.5));
    assert_eq!(p.num(0.0), p.num(-0.0));
    let n = p.len();
    let ab = p.mul(a, b);
    let _ = p.add(ab, s);
    let _ = p.add(s, ab);
    assert_eq!(p.len(), n + 1, "one new node for a*b + sin(a)");
}

#[test]
fn constructors_simplify() {
    let mut p = Pool::new();
    let x = p.sym("x");
    let y = p.sym("y");
    let zero = p.num(0.0);
    let one = p.num(1.0);
    let two = p.num(2.0);
    let three = p.num(3.0);
    assert_eq!(p.add(x, zero), x);
    assert_eq!(p.add(zero, x), x);
    assert_eq!(p.sub(x, zero), x);
    assert_eq!(p.sub(x, x), zero);
    let nx = p.neg(x);
    assert_eq!(p.sub(zero, x), nx);
    assert_eq!(p.mul(x, one), x);
    assert_eq!(p.mul(one, x), x);
    assert_eq!(p.mul(x, zero), zero);
    assert_eq!(p.div(x, one), x);
    assert_eq!(p.div(zero, x), zero);
    assert_eq!(p.div(x, x), one);
    assert_eq!(p.neg(nx), x);
    assert_eq!(p.powi(x, 0), one);
    assert_eq!(p.powi(x, 1), x);
    let x2 = p.powi(x, 2);
    assert_eq!(p.mul(x, x), x2);
    let x6 = p.powi(x, 6);
    assert_eq!(p.powi(x2, 3), x6);
    let x3 = p.powi(x, 3);
    assert_eq!(p.mul(x2, x), x3);
    assert_eq!(p.powi(nx, 2), x2);
    let nx3 = p.neg(x3);
    assert_eq!(p.powi(nx, 3), nx3);
    // Constant folding, exact only.
    let five = p.add(two, three);
    assert_eq!(p.as_num(five), Some(5.0));
    let six = p.mul(two, three);
    assert_eq!(p.as_num(six), Some(6.0));
    let q = p.div(one, two);
    assert_eq!(p.as_num(q), Some(0.5));
    let third = p.div(one, three);
    assert_eq!(p.as_num(third), None, "1/3 is not exact");
    let tenth = p.num(0.1);
    let t3 = p.mul(tenth, three);
    assert_eq!(p.as_num(t3), None, "0.1 * 3 is not exact");
    let four = p.num(4.0);
    let s = p.call(Func::Sqrt, four);
    assert_eq!(p.as_num(s), Some(2.0));
    let s2 = p.call(Func::Sqrt, two);
    assert_eq!(p.as_num(s2), None);
    let c0 = p.call(Func::Cos, zero);
    assert_eq!(p.as_num(c0), Some(1.0));
    // Signs move outwards.
    let xy = p.mul(x, y);
    let nxy = p.neg(xy);
    assert_eq!(p.mul(nx, y), nxy);
    let ny = p.neg(y);
    assert_eq!(p.mul(nx, ny), xy);
    let x_minus_y = p.sub(x, y);
    assert_eq!(p.add(x, ny), x_minus_y);
    let x_plus_y = p.add(x, y);
    assert_eq!(p.sub(x, ny), x_plus_y);
    let y_minus_x = p.sub(y, x);
    assert_eq!(p.neg(x_minus_y), y_minus_x);
    let dxy = p.div(x, y);
    let ndxy = p.neg(dxy);
    assert_eq!(p.div(x, ny), ndxy);
    assert_eq!(p.div(nx, y), ndxy);
    let sx = p.call(Func::Sin, x);
    let nsx = p.neg(sx);
    assert_eq!(p.call(Func::Sin, nx), nsx);
    let cx = p.call(Func::Cos, x);
    assert_eq!(p.call(Func::Cos, nx), cx);
    // Coefficients.
    let two_x = p.mul(two, x);
    assert_eq!(p.add(x, x), two_x);
    let six_x = p.mul(six, x);
    let three_x = p.mul(three, x);
    assert_eq!(p.mul(two, three_x), six_x);
    let five_x = p.mul(five, x);
    assert_eq!(p.add(two_x, three_x), five_x);
    assert_eq!(p.sub(three_x, two_x), x);
    let m_two = p.num(-2.0);
    let m2x = p.mul(m_two, x);
    assert_eq!(p.neg(two_x), m2x);
    assert_eq!(p.mul(two, nx), m2x);
    assert_eq!(p.node(m2x), Node::Mul(m_two, x));
}

#[test]
fn derivatives_of_elementary_functions_are_exact() {
    let mut p = Pool::new();
    let x = p.sym("x");
    let y = p.sym("y");
    let sx = p.call(Func::Sin, x);
    let cx = p.call(Func::Cos, x);
    assert_eq!(p.diff(sx, "x"), cx);
    let nsx = p.neg(sx);
    assert_eq!(p.diff(cx, "x"), nsx);
    let ex = p.call(Func::Exp, x);
    assert_eq!(p.diff(ex, "x"), ex);
    let dey = p.diff(ex, "y");
    assert_eq!(p.as_num(dey), Some(0.0));
    let x3 = p.powi(x, 3);
    let d = p.diff(x3, "x");
    assert_eq!(to_infix(&p, d), "3*x^2");
    let q = p.div(x, y);
    let dq = p.diff(q, "x");
    assert_eq!(to_infix(&p, dq), "1/y");
    let dqy = p.diff(q, "y");
    assert_eq!(to_infix(&p, dqy), "-(x/y/y)");
    let r = p.call(Func::Sqrt, x);
    let dr = p.diff(r, "x");
    assert_eq!(to_infix(&p, dr), "1/(2*sqrt(x))");
    let t = p.call(Func::Tan, x);
    let dt = p.diff(t, "x");
    assert_eq!(to_infix(&p, dt), "tan(x)^2 + 1");
    let xy = p.mul(x, y);
    assert_eq!(p.diff(xy, "x"), y);
    // Memoised: the same id again, no new nodes.
    let n = p.len();
    assert_eq!(p.diff(x3, "x"), d);
    assert_eq!(p.len(), n);
}

#[test]
fn derivatives_match_central_differences() {
    let mut rng = Rng::new(11);
    let mut checked = 0;
    for _ in 0..400 {
        let mut p = Pool::new();
        let e = random_expr(&mut p, &mut rng, 5);
        let grads: Vec<Id> = VARS.iter().map(|v| p.diff(e, v)).collect();
        for _ in 0..4 {
            let pt = [
                rng.uniform(-2.0, 2.0),
                rng.uniform(-2.0, 2.0),
                rng.uniform(-2.0, 2.0),
            ];
            let f0 = p.eval(e, &env_of(pt));
            if !f0.is_finite() || f0.abs() > 1e6 {
                continue;
            }
            for (k, &g) in grads.iter().enumerate() {
                let h = 1e-5;
                let (mut a, mut b) = (pt, pt);
                a[k] += h;
                b[k] -= h;
                let fd = (p.eval(e, &env_of(a)) - p.eval(e, &env_of(b))) / (2.0 * h);
                let d = p.eval(g, &env_of(pt));
                let scale = 1.0 + d.abs().max(f0.abs());
                assert!(
                    (d - fd).abs() <= 1e-5 * scale,
                    "d/d{} of {} at {pt:?}: {d} vs finite difference {fd}",
                    VARS[k],
                    to_infix(&p, e)
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 3000, "only {checked} checks");
}

#[test]
fn subst_builds_composed_expressions() {
    let mut p = Pool::new();
    let x = p.sym("x");
    let y = p.sym("y");
    let h = p.sym("h");
    // f = x * sin(y); f(x + h y, y + h) evaluated two ways.
    let sy = p.call(Func::Sin, y);
    let f = p.mul(x, sy);
    let hy = p.mul(h, y);
    let xs = p.add(x, hy);
    let ys = p.add(y, h);
    let map: HashMap<String, Id> = [("x".to_string(), xs), ("y".to_string(), ys)].into();
    let g = p.subst(f, &map);
    let env = |s: &str| match s {
        "x" => 0.3,
        "y" => -1.2,
        "h" => 0.01,
        _ => unreachable!(),
    };
    let want = (0.3 + 0.01 * -1.2) * (-1.2f64 + 0.01).sin();
    assert_eq!(p.eval(g, &env), want);
    let symbols: Vec<String> = p.symbols(g).into_iter().collect();
    assert_eq!(symbols, ["h", "x", "y"]);
    // Simultaneous, not recursive: x -> y, y -> x swaps.
    let swap: HashMap<String, Id> = [("x".to_string(), y), ("y".to_string(), x)].into();
    let d = p.sub(x, y);
    let back = p.sub(y, x);
    assert_eq!(p.subst(d, &swap), back);
    // Substituting constants folds.
    let two = p.num(2.0);
    let consts: HashMap<String, Id> = [("x".to_string(), two)].into();
    let x2 = p.powi(x, 2);
    let four = p.subst(x2, &consts);
    assert_eq!(p.as_num(four), Some(4.0));
}

fn plain(s: &str) -> String {
    s.to_string()
}

#[test]
fn emit_exact_texts() {
    let mut p = Pool::new();
    let g = p.sym("g");
    let t = p.sym("T");
    let az = p.sym("Az");
    let w = p.sym("W");
    let m = p.sym("m");
    let ng = p.neg(g);
    let azw = p.mul(az, w);
    let num = p.sub(t, azw);
    let q = p.div(num, m);
    let e = p.add(ng, q);
    let c = emit(&p, &[e], &plain, "t", 100);
    assert!(c.temps.is_empty());
    assert_eq!(c.outputs, ["(T - Az * W) / m - g"]);
    assert_eq!(to_infix(&p, e), "(T - Az*W)/m - g");

    // Places for symbols, numbers, unary minus, calls, order-keeping parentheses.
    let places = |s: &str| match s {
        "g" => "p.g".to_string(),
        "T" => "u[0]".to_string(),
        other => other.to_string(),
    };
    let c = emit(&p, &[e], &places, "t", 100);
    assert_eq!(c.outputs, ["(u[0] - Az * W) / m - p.g"]);
    let half = p.num(0.5);
    let tiny = p.num(1e-15);
    let hw = p.mul(half, w);
    let sum = p.add(hw, tiny);
    let a_minus = p.sub(t, sum);
    let s = p.call(Func::Sin, a_minus);
    let ms = p.mul(m, s);
    let nms = p.neg(ms);
    let mt = p.mul(m, t);
    let over = p.div(az, mt);
    let three = p.num(3.0);
    let threeg = p.mul(three, g);
    let big = p.num(1e20);
    let neg_c = p.num(-2.5);
    let k = p.mul(neg_c, w);
    let wd = p.div(w, three);
    let x2 = p.powi(w, 2);
    let x5 = p.powi(w, 5);
    let xm1 = p.powi(sum, -1);
    let pi = p.num(std::f64::consts::PI);
    let outs = [nms, over, threeg, big, k, wd, x2, x5, xm1, pi];
    let c = emit(&p, &outs, &plain, "t", 100);
    assert_eq!(c.temps, [("t0".to_string(), "0.5 * W + 1e-15".to_string())]);
    assert_eq!(
        c.outputs,
        [
            "-(m * math::sin(T - t0))",
            "Az / (T * m)",
            "3.0 * g",
            "1e20",
            "-2.5 * W",
            "W / 3.0",
            "W * W",
            "math::powi(W, 5)",
            "1.0 / t0",
            "core::f64::consts::PI",
        ]
    );
    // A power of a compound base reuses a temp.
    let base = p.add(w, g);
    let cube = p.powi(base, 3);
    let c = emit(&p, &[cube], &plain, "t", 100);
    assert_eq!(c.temps, [("t0".to_string(), "g + W".to_string())]);
    assert_eq!(c.outputs, ["t0 * t0 * t0"]);
    assert_eq!(to_infix(&p, cube), "(g + W)^3");
    // Sums keep their order: a - (b + c), (a + b) + c.
    let bc = p.add(g, m);
    let a_bc = p.sub(w, bc);
    let ab = p.add(w, g);
    let ab_c = p.add(ab, m);
    let nested = p.add(w, bc);
    let c = emit(&p, &[a_bc, ab_c, nested], &plain, "t", 100);
    assert_eq!(c.temps, [("t0".to_string(), "g + m".to_string())]);
    assert_eq!(c.outputs, ["W - t0", "g + W + m", "t0 + W"]);
}

#[test]
fn emit_shares_common_subexpressions_once() {
    let mut p = Pool::new();
    let x = p.sym("x");
    let y = p.sym("y");
    let xy = p.mul(x, y);
    let s = p.call(Func::Sin, xy);
    let c = p.call(Func::Cos, xy);
    let e1 = p.add(s, c);
    let e2 = p.mul(s, c);
    let code = emit(&p, &[e1, e2, s], &plain, "tmp", 100);
    assert_eq!(
        code.temps,
        [
            ("tmp0".to_string(), "x * y".to_string()),
            ("tmp1".to_string(), "math::sin(tmp0)".to_string()),
            ("tmp2".to_string(), "math::cos(tmp0)".to_string()),
        ]
    );
    assert_eq!(code.outputs, ["tmp1 + tmp2", "tmp1 * tmp2", "tmp1"]);
    // Each shared node is computed once over all outputs.
    let all: String = code
        .temps
        .iter()
        .map(|(_, e)| e.clone())
        .collect::<Vec<_>>()
        .join(";")
        + &code.outputs.join(";");
    assert_eq!(all.matches("x * y").count(), 1);
    assert_eq!(all.matches("math::sin").count(), 1);
    // Jacobian-style outputs share the dynamics' subexpressions.
    let f = p.mul(s, x);
    let dfx = p.diff(f, "x");
    let dfy = p.diff(f, "y");
    let code = emit(&p, &[f, dfx, dfy], &plain, "tmp", 100);
    let text = format!("{code:?}");
    assert_eq!(text.matches("math::sin(").count(), 1, "{text}");
    assert_eq!(text.matches("math::cos(").count(), 1, "{text}");
}

#[test]
fn emit_is_deterministic() {
    let build = || {
        let mut rng = Rng::new(5);
        let mut p = Pool::new();
        let es: Vec<Id> = (0..6).map(|_| random_expr(&mut p, &mut rng, 6)).collect();
        let mut outs = es.clone();
        for &e in &es {
            outs.push(p.diff(e, "x"));
        }
        emit(&p, &outs, &plain, "tmp", 100)
    };
    let a = build();
    assert_eq!(a, build());
    assert!(!a.temps.is_empty());
}

#[test]
fn emitted_lines_stay_short() {
    let mut p = Pool::new();
    let names: Vec<String> = (0..40)
        .map(|i| format!("a_rather_long_state_name_{i}"))
        .collect();
    let mut sum = p.num(0.0);
    let mut prod = p.num(1.0);
    for (i, n) in names.iter().enumerate() {
        let s = p.sym(n);
        let sn = p.call(Func::Sin, s);
        let k = p.num(i as f64 + 0.25);
        let ks = p.mul(k, sn);
        sum = p.add(sum, ks);
        prod = p.mul(prod, sn);
    }
    let outs = [sum, prod];
    for max_line in [70, 80, 100] {
        let code = emit(&p, &outs, &|s: &str| format!("state.{s}"), "tmp", max_line);
        for (name, e) in &code.temps {
            let line = format!("        let {name} = {e};");
            assert!(
                line.len() <= max_line,
                "{} > {max_line}: {line}",
                line.len()
            );
        }
        for e in &code.outputs {
            assert!(e.len() <= max_line - OUTPUT_MARGIN, "{e}");
        }
        if max_line == 100 {
            assert_rustfmt_keeps(&as_function("f", &code));
        }
        check_round_trip(&p, &outs, &code, &|s: &str| {
            s.rsplit('_').next().unwrap().parse::<f64>().unwrap() * 0.1
        });
    }
}

/// A tiny evaluator of the emitted Rust (expressions of numbers, places,
/// temps, `+ - * /`, unary minus, parentheses, `math::f(..)`,
/// `math::powi(.., n)`, `core::f64::consts::NAME`).
struct Eval<'a> {
    s: &'a [u8],
    i: usize,
    vars: &'a HashMap<String, f64>,
    place: &'a dyn Fn(&str) -> f64,
}

impl Eval<'_> {
    fn peek(&mut self) -> Option<u8> {
        while self.s.get(self.i) == Some(&b' ') {
            self.i += 1;
        }
        self.s.get(self.i).copied()
    }

    fn expect(&mut self, c: u8) {
        assert_eq!(self.peek(), Some(c), "at {}", self.i);
        self.i += 1;
    }

    fn expr(&mut self) -> f64 {
        let mut v = self.term();
        loop {
            match self.peek() {
                Some(b'+') => {
                    self.i += 1;
                    v += self.term();
                }
                Some(b'-') => {
                    self.i += 1;
                    v -= self.term();
                }
                _ => return v,
            }
        }
    }

    fn term(&mut self) -> f64 {
        let mut v = self.unary();
        loop {
            match self.peek() {
                Some(b'*') => {
                    self.i += 1;
                    v *= self.unary();
                }
                Some(b'/') => {
                    self.i += 1;
                    v /= self.unary();
                }
                _ => return v,
            }
        }
    }

    fn unary(&mut self) -> f64 {
        if self.peek() == Some(b'-') {
            self.i += 1;
            assert_ne!(self.peek(), Some(b'-'), "`- -` in emitted code");
            return -self.unary();
        }
        self.atom()
    }

    fn atom(&mut self) -> f64 {
        let c = self.peek().expect("unexpected end");
        if c == b'(' {
            self.i += 1;
            let v = self.expr();
            self.expect(b')');
            return v;
        }
        let start = self.i;
        if c.is_ascii_digit() {
            while self.i < self.s.len()
                && (self.s[self.i].is_ascii_digit()
                    || matches!(self.s[self.i], b'.' | b'e')
                    || (self.s[self.i] == b'-' && self.s[self.i - 1] == b'e'))
            {
                self.i += 1;
            }
            let lit = std::str::from_utf8(&self.s[start..self.i]).unwrap();
            assert!(
                lit.contains('.') || lit.contains('e'),
                "not a float literal: {lit}"
            );
            return lit.parse().unwrap();
        }
        while self.i < self.s.len()
            && (self.s[self.i].is_ascii_alphanumeric()
                || matches!(self.s[self.i], b'_' | b':' | b'.' | b'[' | b']'))
        {
            self.i += 1;
        }
        let id = std::str::from_utf8(&self.s[start..self.i])
            .unwrap()
            .to_string();
        if let Some(f) = id.strip_prefix("math::") {
            self.expect(b'(');
            let a = self.expr();
            let v = if f == "powi" {
                self.expect(b',');
                let neg = self.peek() == Some(b'-');
                if neg {
                    self.i += 1;
                }
                let s = self.i;
                while self.s[self.i].is_ascii_digit() {
                    self.i += 1;
                }
                let n: i32 = std::str::from_utf8(&self.s[s..self.i])
                    .unwrap()
                    .parse()
                    .unwrap();
                powi_f64(a, if neg { -n } else { n })
            } else {
                let f = [Func::Sin, Func::Cos, Func::Tan, Func::Sqrt, Func::Exp]
                    .into_iter()
                    .find(|g| g.name() == f)
                    .expect("unknown function");
                f.apply(a)
            };
            self.expect(b')');
            return v;
        }
        if let Some(c) = id.strip_prefix("core::f64::consts::") {
            return match c {
                "PI" => std::f64::consts::PI,
                "E" => std::f64::consts::E,
                other => panic!("constant {other} not in the test evaluator"),
            };
        }
        match self.vars.get(&id) {
            Some(&v) => v,
            None => (self.place)(&id),
        }
    }
}

/// Evaluates the emitted code and checks every output has exactly the bits
/// of `Pool::eval`.
fn check_round_trip(p: &Pool, outs: &[Id], code: &Code, value: &dyn Fn(&str) -> f64) {
    let mut vars = HashMap::new();
    for (name, e) in &code.temps {
        let mut ev = Eval {
            s: e.as_bytes(),
            i: 0,
            vars: &vars,
            place: value,
        };
        let v = ev.expr();
        assert_eq!(ev.peek(), None, "trailing text in {e}");
        assert!(vars.insert(name.clone(), v).is_none(), "temp {name} twice");
    }
    for (&o, e) in outs.iter().zip(&code.outputs) {
        let mut ev = Eval {
            s: e.as_bytes(),
            i: 0,
            vars: &vars,
            place: value,
        };
        let got = ev.expr();
        assert_eq!(ev.peek(), None, "trailing text in {e}");
        let want = p.eval(o, &|s: &str| value(s));
        assert!(
            got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
            "{e} gives {got:e}, the pool {want:e}"
        );
    }
}

#[test]
fn emitted_code_evaluates_like_the_pool() {
    let mut rng = Rng::new(9);
    for round in 0..200 {
        let mut p = Pool::new();
        let es: Vec<Id> = (0..3).map(|_| random_expr(&mut p, &mut rng, 6)).collect();
        let mut outs = es.clone();
        for &e in &es {
            for v in VARS {
                outs.push(p.diff(e, v));
            }
        }
        let max_line = [100, 70][round % 2];
        let code = emit(&p, &outs, &plain, "tmp", max_line);
        for (name, e) in &code.temps {
            let line = format!("        let {name} = {e};");
            assert!(line.len() <= max_line, "{line}");
            assert!(!e.contains("--") && !e.contains("- -"), "{e}");
        }
        let pt = [
            rng.uniform(-2.0, 2.0),
            rng.uniform(-2.0, 2.0),
            rng.uniform(-2.0, 2.0),
        ];
        check_round_trip(&p, &outs, &code, &env_of(pt));
    }
}

#[test]
fn literals_parse_back() {
    for v in [
        1.0,
        0.5,
        1e-15,
        123456.789,
        1e300,
        5e-324,
        0.1,
        9.81,
        1e16,
        12345678901234567.0,
    ] {
        let s = super::code::literal(v);
        assert!(s.contains('.') || s.contains('e'), "{s}");
        assert_eq!(s.parse::<f64>().unwrap(), v);
    }
}

/// The lines of a function body printing `code` (temps at 8 spaces).
fn as_function(name: &str, code: &Code) -> String {
    let mut src = format!("fn {name}() {{\n    {{\n");
    for (t, e) in &code.temps {
        src.push_str(&format!("        let {t} = {e};\n"));
    }
    for (i, e) in code.outputs.iter().enumerate() {
        src.push_str(&format!("        out[{i}] = {e};\n"));
    }
    src.push_str("    }\n}\n");
    src
}

/// Checks that rustfmt (if installed) leaves `src` unchanged.
fn assert_rustfmt_keeps(src: &str) {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let rustfmt = std::env::var("RUSTFMT").unwrap_or_else(|_| "rustfmt".into());
    let child = Command::new(rustfmt)
        .args(["--edition", "2021", "--emit", "stdout", "--quiet"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn();
    let Ok(mut child) = child else {
        eprintln!("rustfmt is not installed: skipped");
        return;
    };
    child
        .stdin
        .take()
        .unwrap()
        .write_all(src.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let formatted = String::from_utf8(out.stdout).unwrap();
    for (a, b) in src.lines().zip(formatted.lines()) {
        assert_eq!(a, b, "rustfmt changes the emitted code");
    }
    assert_eq!(src, formatted);
}

#[test]
fn emitted_code_is_left_unchanged_by_rustfmt() {
    let mut rng = Rng::new(21);
    let mut src = String::new();
    for round in 0..150 {
        let mut p = Pool::new();
        let depth = 5 + (round % 4) as u32;
        let es: Vec<Id> = (0..3)
            .map(|_| random_expr(&mut p, &mut rng, depth))
            .collect();
        let mut outs = es.clone();
        for &e in &es {
            outs.push(p.diff(e, "x"));
        }
        let code = emit(&p, &outs, &|s: &str| format!("state.{s}"), "tmp", 100);
        src.push_str(&as_function(&format!("f{round}"), &code));
    }
    assert_rustfmt_keeps(&src);
}
