//! Fuzzing the DSL parser and generator (issue 16, "inputs that never
//! crash"): arbitrary text and structure-aware mutations of the paper's
//! declarations (`generated/models/*.ocp`) go through [`dnmpc_dsl::parse_str`],
//! [`dnmpc_dsl::render`] and [`dnmpc_dsl::expand`] (the `ocp!` macro's path).
//!
//! The property of every case: no panic, no hang (each case under a time
//! limit, on a thread with the default 2 MiB stack), and a declaration that
//! is accepted renders to a module that parses as Rust (a mistake is the
//! parser's error at a span, never broken generated code).
//!
//! CI size by default; `DNMPC_FUZZ_CASES=N` sets the cases of each target
//! (see `docs/fuzzing.md`).

use std::sync::mpsc;
use std::time::Duration;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

/// The paper's declarations, the seeds of the mutations.
const SEEDS: &[&str] = &[
    include_str!("../../generated/models/z_agent.ocp"),
    include_str!("../../generated/models/x_agent_rk4.ocp"),
    include_str!("../../generated/models/roll_agent.ocp"),
    include_str!("../../generated/models/mpc_pid.ocp"),
    include_str!("../../generated/models/cnmpc_r.ocp"),
    include_str!("../../generated/models/cnmpc_f.ocp"),
];

/// Time limit of one case (parse, render and re-parse of the rendered module).
const LIMIT: Duration = Duration::from_secs(20);

/// Cases of one target: `DNMPC_FUZZ_CASES` if set, else `ci`.
fn cases(ci: u32) -> u32 {
    std::env::var("DNMPC_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(ci)
}

fn config(ci: u32) -> Config {
    Config {
        cases: cases(ci),
        failure_persistence: None,
        max_shrink_iters: 2_000,
        ..Config::default()
    }
}

/// What one declaration gives: accepted (and rendered) or a parse error.
#[derive(Debug)]
enum Outcome {
    Accepted,
    Rejected(String),
}

/// Runs the whole DSL pipeline on `source` under the time limit: an `Err`
/// is a panic, a hang or broken generated code.
fn check(source: String) -> Result<Outcome, String> {
    let (tx, rx) = mpsc::channel();
    let shown = source.clone();
    let worker = std::thread::Builder::new()
        .name("dsl-fuzz-case".into())
        .spawn(move || {
            let _ = tx.send(pipeline(&source));
        })
        .expect("spawn");
    match rx.recv_timeout(LIMIT) {
        Ok(r) => {
            let _ = worker.join();
            r
        }
        Err(mpsc::RecvTimeoutError::Timeout) => {
            Err(format!("no answer within {LIMIT:?} for:\n{shown}"))
        }
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            let why = match worker.join() {
                Err(p) => p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default(),
                Ok(()) => String::new(),
            };
            Err(format!("panicked ({why}) on:\n{shown}"))
        }
    }
}

fn pipeline(source: &str) -> Result<Outcome, String> {
    // The macro's path: tokens -> parse -> render -> tokens.
    let macro_result = source
        .parse::<proc_macro2::TokenStream>()
        .ok()
        .map(dnmpc_dsl::expand);
    match dnmpc_dsl::parse_str(source) {
        Err(e) => {
            let msg = e.to_string();
            if msg.is_empty() || msg.contains('\n') {
                return Err(format!("not a one-line message: {msg:?}"));
            }
            if let Some(Ok(_)) = macro_result {
                return Err("expand accepts what parse_str rejects".into());
            }
            Ok(Outcome::Rejected(msg))
        }
        Ok(ocp) => {
            let text = dnmpc_dsl::render(&ocp)
                .map_err(|e| format!("accepted but does not render: {e}\n{source}"))?;
            syn::parse_file(&text).map_err(|e| {
                format!("accepted but renders code that does not parse ({e}):\n{source}")
            })?;
            match macro_result {
                Some(Ok(expansion)) => {
                    syn::parse2::<syn::File>(expansion).map_err(|e| {
                        format!("accepted but the macro expands to code that does not parse ({e}):\n{source}")
                    })?;
                    Ok(Outcome::Accepted)
                }
                Some(Err(e)) => Err(format!("parse_str accepts, expand rejects: {e}")),
                None => Err("parse_str accepts text that does not lex".into()),
            }
        }
    }
}

// ---- generators ----------------------------------------------------------

/// Splits text into tokens (identifiers/numbers, punctuation, white space,
/// comments to the end of the line), so that mutations act on the grammar's
/// pieces.
fn tokens(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let cs: Vec<char> = text.chars().collect();
    let mut i = 0;
    while i < cs.len() {
        let c = cs[i];
        let start = i;
        if c.is_alphanumeric()
            || c == '_'
            || c == '.' && cs.get(i + 1).is_some_and(char::is_ascii_digit)
        {
            while i < cs.len() && (cs[i].is_alphanumeric() || cs[i] == '_' || cs[i] == '.') {
                i += 1;
            }
        } else if c == '/' && cs.get(i + 1) == Some(&'/') {
            while i < cs.len() && cs[i] != '\n' {
                i += 1;
            }
        } else if c.is_whitespace() {
            while i < cs.len() && cs[i].is_whitespace() {
                i += 1;
            }
        } else {
            i += 1;
        }
        out.push(cs[start..i].iter().collect());
    }
    out
}

/// Tokens the mutations insert: numbers at the edges of `f64` and of the
/// integer types, keywords, reserved and raw names, odd literals and
/// punctuation.
const DICTIONARY: &[&str] = &[
    "0",
    "1",
    "-1",
    "0.0",
    "1e999",
    "-1e999",
    "1e-999",
    "NaN",
    "nan",
    "inf",
    "f64::NAN",
    "18446744073709551616",
    "4294967296",
    "2147483647",
    "2147483648",
    "-2147483648",
    "99999999999999999999999999999",
    "0x10",
    "1u8",
    "1.5f32",
    "1_000",
    "'c'",
    "\"s\"",
    "b\"x\"",
    "true",
    "r#type",
    "r#x",
    "self",
    "Self",
    "super",
    "crate",
    "_",
    "type",
    "Type",
    "Match",
    "Impl",
    "Struct",
    "Crate",
    "Status",
    "Params",
    "Solver",
    "Problem",
    "Options",
    "OcpData",
    "NX",
    "Fn",
    "Loop",
    "Mod",
    "state",
    "d",
    "dt",
    "tmp1",
    "adj_x",
    "N",
    "powi",
    "sqrt",
    "sin",
    "exp",
    "tan",
    "cos",
    "log",
    "euler",
    "rk4",
    "soft",
    "penalty",
    "from",
    "off",
    "exact",
    "gauss_newton",
    "horizon",
    "states",
    "inputs",
    "params",
    "stage_params",
    "outputs",
    "cost",
    "bounds",
    "constraints",
    "dynamics",
    "discretization",
    "name",
    "exact_hessian_after",
    "hessian",
    "q",
    "r",
    "p",
    "u_ref",
    "#",
    "!",
    "?",
    "%",
    "^",
    "&",
    "|",
    "<<",
    "==",
    "..",
    "::",
    "=>",
    "->",
    "@",
    "$",
    "~",
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ",",
    ";",
    ":",
    "=",
    "+",
    "-",
    "*",
    "/",
    "/// doc",
    "#[doc = \"x\"]",
    "#![doc = \"x\"]",
    "#[cfg(x)]",
    "é",
    "\u{0}",
    "\t",
    "\n",
];

#[derive(Debug, Clone)]
enum Mutation {
    Delete(usize),
    Duplicate(usize),
    /// Replace a token by another of the same declaration.
    Copy(usize, usize),
    /// Replace a token by a dictionary entry.
    Replace(usize, usize),
    /// Insert a dictionary entry before a token.
    Insert(usize, usize),
    Swap(usize, usize),
    DeleteLine(usize),
    DuplicateLine(usize),
    /// Wrap a token in `depth` parentheses, or prefix `depth` minus signs.
    Nest(usize, usize, bool),
    /// Replace an identifier (a name, a field, a keyword of the DSL) by a
    /// dictionary entry or by another identifier of the declaration.
    Ident(usize, usize, bool),
    /// Repeat `+ token` after a token `count` times (a long flat sum).
    Chain(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let i = any::<usize>();
    prop_oneof![
        4 => i.prop_map(Mutation::Delete),
        2 => i.prop_map(Mutation::Duplicate),
        3 => (i, i).prop_map(|(a, b)| Mutation::Copy(a, b)),
        6 => (i, i).prop_map(|(a, b)| Mutation::Replace(a, b)),
        3 => (i, i).prop_map(|(a, b)| Mutation::Insert(a, b)),
        2 => (i, i).prop_map(|(a, b)| Mutation::Swap(a, b)),
        2 => i.prop_map(Mutation::DeleteLine),
        1 => i.prop_map(Mutation::DuplicateLine),
        1 => (i, prop_oneof![1..40usize, 100..3000usize], any::<bool>())
            .prop_map(|(a, d, p)| Mutation::Nest(a, d, p)),
        1 => (i, prop_oneof![1..40usize, 100..5000usize]).prop_map(|(a, n)| Mutation::Chain(a, n)),
        4 => (i, i, any::<bool>()).prop_map(|(a, b, d)| Mutation::Ident(a, b, d)),
    ]
}

fn apply(seed: &str, muts: &[Mutation]) -> String {
    let mut t = tokens(seed);
    for m in muts {
        if t.is_empty() {
            t.push(String::new());
        }
        let n = t.len();
        match *m {
            Mutation::Delete(a) => {
                t.remove(a % n);
            }
            Mutation::Duplicate(a) => {
                let x = t[a % n].clone();
                t.insert(a % n, x);
            }
            Mutation::Copy(a, b) => t[a % n] = t[b % n].clone(),
            Mutation::Replace(a, b) => t[a % n] = DICTIONARY[b % DICTIONARY.len()].to_string(),
            Mutation::Insert(a, b) => t.insert(a % n, DICTIONARY[b % DICTIONARY.len()].to_string()),
            Mutation::Swap(a, b) => t.swap(a % n, b % n),
            Mutation::DeleteLine(a) | Mutation::DuplicateLine(a) => {
                let text: String = t.concat();
                let mut lines: Vec<&str> = text.lines().collect();
                if !lines.is_empty() {
                    let k = a % lines.len();
                    if matches!(m, Mutation::DeleteLine(_)) {
                        lines.remove(k);
                    } else {
                        lines.insert(k, lines[k]);
                    }
                }
                t = tokens(&lines.join("\n"));
            }
            Mutation::Nest(a, depth, parens) => {
                let k = a % n;
                t[k] = if parens {
                    format!("{}{}{}", "(".repeat(depth), t[k], ")".repeat(depth))
                } else {
                    format!("{}{}", "-".repeat(depth), t[k])
                };
            }
            Mutation::Ident(a, b, from_dictionary) => {
                let idents: Vec<usize> = (0..n)
                    .filter(|&k| t[k].starts_with(|c: char| c.is_alphabetic() || c == '_'))
                    .collect();
                if !idents.is_empty() {
                    let k = idents[a % idents.len()];
                    t[k] = if from_dictionary {
                        DICTIONARY[b % DICTIONARY.len()].to_string()
                    } else {
                        t[idents[b % idents.len()]].clone()
                    };
                }
            }
            Mutation::Chain(a, count) => {
                let k = a % n;
                let x = t[k].clone();
                t[k] = format!("{x}{}", format!(" + {x}").repeat(count));
            }
        }
    }
    t.concat()
}

fn mutated() -> impl Strategy<Value = String> {
    // mostly one or two mutations: more of them still parse, and reach the checks
    let mutations = prop_oneof![
        3 => proptest::collection::vec(mutation(), 1..3),
        1 => proptest::collection::vec(mutation(), 3..7),
    ];
    (0..SEEDS.len(), mutations).prop_map(|(s, muts)| apply(SEEDS[s], &muts))
}

/// Text from the DSL's alphabet (more of it lexes than of arbitrary text).
fn dsl_alphabet() -> impl Strategy<Value = String> {
    proptest::string::string_regex(
        "([a-zA-Z_][a-zA-Z_0-9]{0,6}|[0-9]{1,4}(\\.[0-9]{0,3})?(e-?[0-9]{1,3})?|[ ,:;=+*/\\-\\[\\](){}\n]|///[ a-z]{0,5}\n){0,120}",
    )
    .expect("regex")
}

// ---- targets -------------------------------------------------------------

fn run(name: &str, ci: u32, strategy: impl Strategy<Value = String>) {
    let mut runner = TestRunner::new(config(ci));
    let (accepted, rejected) = (std::cell::Cell::new(0u32), std::cell::Cell::new(0u32));
    let result = runner.run(&strategy, |src| {
        match check(src) {
            Ok(Outcome::Accepted) => accepted.set(accepted.get() + 1),
            Ok(Outcome::Rejected(_)) => rejected.set(rejected.get() + 1),
            Err(e) => return Err(TestCaseError::fail(e)),
        }
        Ok(())
    });
    eprintln!(
        "{name}: {} accepted, {} rejected",
        accepted.get(),
        rejected.get()
    );
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
}

#[test]
fn fuzz_dsl_arbitrary_bytes() {
    run(
        "dsl bytes",
        3_000,
        proptest::collection::vec(any::<u8>(), 0..400)
            .prop_map(|b| String::from_utf8_lossy(&b).into_owned()),
    );
}

#[test]
fn fuzz_dsl_arbitrary_text() {
    run("dsl text", 3_000, dsl_alphabet());
}

#[test]
fn fuzz_dsl_mutated_declarations() {
    run("dsl mutations", 10_000, mutated());
}

#[test]
fn every_seed_is_accepted() {
    for s in SEEDS {
        assert!(matches!(check(s.to_string()), Ok(Outcome::Accepted)));
    }
}

// ---- regressions: the crashes the fuzzing found ---------------------------

/// The Z agent with the right-hand side of `d(z)/dt` replaced.
fn z_with_rhs(rhs: &str) -> String {
    SEEDS[0].replace("d(z)/dt = W;", &format!("d(z)/dt = {rhs};"))
}

fn rejected_with(source: String, needle: &str) {
    match check(source) {
        Ok(Outcome::Rejected(msg)) => assert!(msg.contains(needle), "{msg}"),
        other => panic!("expected a rejection naming `{needle}`, got {other:?}"),
    }
}

/// Found: deep nesting (`((((W))))`, `- - - W`) and long flat sums overflowed
/// the stack (an abort, not even a panic) in syn's recursive parser, in
/// dropping the expression tree and in lowering it. Now bounded before syn
/// parses, with an error at the offending token; the largest accepted
/// entries go through on a 2 MiB thread, also in a debug build (the `ocp!`
/// macro runs the parser unoptimised).
#[test]
fn deep_or_long_expressions_are_errors_not_stack_overflows() {
    let max = dnmpc_dsl::parse::MAX_ENTRY_SIZE;
    let depth = dnmpc_dsl::parse::MAX_NESTING;
    // deepest brackets allowed: the dynamics block and the equation take 2
    let nested = format!("{}W{}", "(".repeat(depth - 2), ")".repeat(depth - 2));
    assert!(matches!(check(z_with_rhs(&nested)), Ok(Outcome::Accepted)));
    let nested = format!("{}W{}", "(".repeat(depth), ")".repeat(depth));
    rejected_with(z_with_rhs(&nested), "nested deeper");
    rejected_with(z_with_rhs(&format!("{}W", "(".repeat(5000))), "");
    // longest flat entries allowed: less `d ( z ) / dt =` and the enclosing fields
    let minus = format!("{}W", "- ".repeat(max - 20));
    let r = check(z_with_rhs(&minus));
    assert!(matches!(r, Ok(Outcome::Accepted)), "{r:?}");
    rejected_with(z_with_rhs(&format!("{}W", "- ".repeat(5000))), "too long");
    let signs_in_brackets = format!(
        "{}{}W{}",
        "(".repeat(depth - 3),
        "- ".repeat(max - 60),
        ")".repeat(depth - 3)
    );
    assert!(matches!(
        check(z_with_rhs(&signs_in_brackets)),
        Ok(Outcome::Accepted)
    ));
    let mut signed_levels = "W".to_string();
    for _ in 0..depth - 3 {
        signed_levels = format!("(- - - - - - - {signed_levels})");
    }
    assert!(matches!(
        check(z_with_rhs(&signed_levels)),
        Ok(Outcome::Accepted)
    ));
    let sum = format!("W{}", " + W".repeat((max - 20) / 2));
    assert!(matches!(check(z_with_rhs(&sum)), Ok(Outcome::Accepted)));
    rejected_with(z_with_rhs(&format!("W{}", " * W".repeat(5000))), "too long");
    // bracketed pieces count with their contents
    let piece = format!("(W{})", " + W".repeat(300));
    let sum_of_pieces = format!("{piece}{}", format!(" + {piece}").repeat(300));
    rejected_with(z_with_rhs(&sum_of_pieces), "too long");
}

/// Found: a `name` whose module is a Rust keyword (`Type` -> `pub mod type`)
/// or that an item of the generated module already has (`Status`, `Params`)
/// was accepted, and the macro expanded to code that does not compile.
#[test]
fn names_the_generated_module_cannot_take_are_errors() {
    for name in ["Type", "Match", "Fn", "Crate", "Gen"] {
        rejected_with(SEEDS[0].replacen("ZAgent", name, 1), "Rust keyword");
    }
    for name in [
        "Status",
        "Params",
        "Solver",
        "Problem",
        "OcpData",
        "NX",
        "SOLVER_BYTES",
    ] {
        rejected_with(SEEDS[0].replacen("ZAgent", name, 1), "generated module");
    }
}

/// Found: a horizon of `18446744073709551615` hung the generator (a loop
/// over the stages); the horizon is now at most `MAX_HORIZON`, as
/// `mpc.horizon` of the runtime.
#[test]
fn a_huge_horizon_is_an_error_not_a_hang() {
    for n in ["10001", "100000000", "18446744073709551615"] {
        rejected_with(
            SEEDS[0].replacen("horizon: 40", &format!("horizon: {n}"), 1),
            "allowed: 1 to 10000",
        );
    }
    assert!(matches!(
        check(SEEDS[0].replacen("horizon: 40", "horizon: 10000", 1)),
        Ok(Outcome::Accepted)
    ));
}

/// Found: a doc comment with a line break (`/** a\n b */`,
/// `#[doc = "x\n}"]`) was emitted as one `///` line, and the rest of it
/// as code: the rendered module did not parse.
#[test]
fn multi_line_doc_comments_render() {
    for doc in [
        "/** a\n } b */",
        "#[doc = \"x\\n\\n}\"]",
        "#[doc = \"x\\r}\"]",
    ] {
        let src = SEEDS[0].replacen("/// (16b)", doc, 1);
        assert!(matches!(check(src.clone()), Ok(Outcome::Accepted)), "{src}");
        let src = format!("{doc}\n{}", SEEDS[0]);
        assert!(matches!(check(src.clone()), Ok(Outcome::Accepted)), "{src}");
    }
}

/// Found (by review of the differentiation rule the fuzzing exercises): the
/// derivative of `a^k` took `a^(k - 1)`, an overflow (a panic in a debug
/// build) for `k = i32::MIN`, which `powi(W, -2147483647) * powi(W, -1)`
/// folds to. Now `a^k / a`.
#[test]
fn the_most_negative_power_differentiates() {
    for rhs in [
        "powi(W, -2147483647) * powi(W, -1)",
        "powi(W, 2147483647) * W",
        "powi(powi(W, 65536), 32768)",
    ] {
        let src = z_with_rhs(rhs).replacen("horizon: 40,", "horizon: 40, hessian: exact,", 1);
        assert!(matches!(check(src), Ok(Outcome::Accepted)), "{rhs}");
    }
}
