//! `cargo bench -p dnmpc-tests --bench cold_start`: cold starts of the
//! cart-pole swing-up (`dnmpc_tests::cart_pole_swing_up`, the two instances
//! of `tests/ocp/cart_pole_swing_up.json`) by single shooting alone and with
//! the lifted phase (`Options::lifted_iterations`). Criterion times each
//! solve; the bench then prints the Markdown table of `docs/benchmarks.md`:
//! status, SQP (QP) and active-set iterations, cost and its gap to Ipopt's
//! (these do not depend on the machine), and the median solve time; and the
//! sweep of horizons and bounds (`SWEEP`, Ipopt's costs from
//! `python3 tests/ocp/make_instances.py --sweep`) by both.

use std::time::{Duration, Instant};

use criterion::{black_box, Criterion};
use dnmpc_tests::cart_pole_swing_up as cp;
use dnmpc_tests::{params, X0};

/// Ipopt's costs of the two instances (`tests/ocp/cart_pole_swing_up.json`).
const IPOPT: [f64; 2] = [71.79211403648547, 185.96778574688784];

/// The instances: (name, parameters).
fn instances() -> [(&'static str, cp::Params); 2] {
    let mut one_second = params();
    one_second.ts = 0.02;
    one_second.F_max = 20.0;
    one_second.s_max = 1.0;
    [("1.5 s, F_max 10", params()), ("1 s, F_max 20", one_second)]
}

/// The variants compared: (name, options).
fn variants() -> Vec<(&'static str, cp::Options)> {
    let base = cp::default_options();
    let with = |f: &dyn Fn(&mut cp::Options)| {
        let mut o = base;
        f(&mut o);
        o
    };
    vec![
        ("single shooting, defaults", base),
        (
            "single shooting, 300 iterations",
            with(&|o| o.max_sqp_iterations = 300),
        ),
        (
            "single shooting, exact Hessian from the start, 300",
            with(&|o| {
                o.max_sqp_iterations = 300;
                o.exact_hessian_after = 0;
            }),
        ),
        (
            "single shooting, exact Hessian from 3, projection never, 300",
            with(&|o| {
                o.max_sqp_iterations = 300;
                o.exact_hessian_after = 3;
                o.projection = cp::Projection::Never;
            }),
        ),
        (
            "lifted 10, then single shooting",
            with(&|o| o.lifted_iterations = 10),
        ),
        (
            "lifted 30, then single shooting",
            with(&|o| o.lifted_iterations = 30),
        ),
        (
            "lifted 100, then single shooting",
            with(&|o| o.lifted_iterations = 100),
        ),
    ]
}

/// The sweep (ts, F_max, s_max, Ipopt's cost from the same initial guess).
const SWEEP: [(f64, f64, f64, f64); 9] = [
    (0.02, 15.0, 1.0, 319.010873766),
    (0.02, 20.0, 1.0, 185.967785747),
    (0.025, 15.0, 0.5, 99.500986921),
    (0.03, 10.0, 0.5, 71.792114037),
    (0.03, 10.0, 1.0, 68.976135470),
    (0.03, 20.0, 0.5, 66.900232540),
    // make_instances.py's Ipopt (SX) reaches another local optimum here,
    // 56.735309380; the lower one is the retired MX script's.
    (0.04, 10.0, 0.5, 56.606726242),
    (0.04, 10.0, 1.0, 47.474344885),
    (0.04, 20.0, 1.0, 46.618916438),
];

/// The sweep's Markdown table: single shooting (300 iterations) against the
/// lifted phase (30), SQP iterations and the cost's gap to Ipopt's.
fn sweep() -> String {
    let mut plain = cp::default_options();
    plain.max_sqp_iterations = 300;
    let mut lifted = cp::default_options();
    lifted.lifted_iterations = 30;
    let mut t = String::from(
        "| ts | F_max | s_max | Ipopt's cost | single shooting: iterations | gap | lifted 30: iterations | gap |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for (ts, f, sm, j) in SWEEP {
        let mut p = params();
        p.ts = ts;
        p.F_max = f;
        p.s_max = sm;
        let mut row = format!("| {ts} | {f} | {sm} | {j:.6} |");
        for o in [plain, lifted] {
            let r = solve(&mut cp::CartPoleSwingUp::boxed(p, o));
            let mark = if r.status == cp::Status::Converged {
                ""
            } else {
                " (not converged)"
            };
            row += &format!(" {}{mark} | {:+.1e} |", r.sqp_iterations, (r.cost - j) / j);
        }
        t += &row;
        t.push('\n');
    }
    t
}

/// A cold solve: `reset` forgets the previous solution and working set.
fn solve(solver: &mut cp::CartPoleSwingUp) -> cp::SolveReport {
    solver.reset();
    solver.solve(&X0, &[[0.0; cp::NY]; cp::N + 1], &[[]; cp::N])
}

fn main() {
    let mut c = Criterion::default()
        .configure_from_args()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    let mut rows = Vec::new();
    for (i, (iname, p)) in instances().into_iter().enumerate() {
        for (vname, opts) in variants() {
            let mut solver = cp::CartPoleSwingUp::boxed(p, opts);
            c.bench_function(&format!("{iname}: {vname}"), |b| {
                b.iter(|| black_box(solve(&mut solver)))
            });
            // The table's iterations from a new solver (a reset one keeps
            // warm data).
            let r = solve(&mut cp::CartPoleSwingUp::boxed(p, opts));
            let mut times: Vec<f64> = (0..21)
                .map(|_| {
                    let t = Instant::now();
                    black_box(solve(&mut solver));
                    t.elapsed().as_secs_f64()
                })
                .collect();
            times.sort_by(f64::total_cmp);
            rows.push(format!(
                "| {iname} | {vname} | {:?} | {} | {} | {:.9} | {:+.1e} | {:.2} |",
                r.status,
                r.sqp_iterations,
                r.qp_iterations,
                r.cost,
                (r.cost - IPOPT[i]) / IPOPT[i],
                times[10] * 1e3
            ));
        }
    }
    println!();
    println!("{}", sweep());
    println!("| instance | variant | status | SQP (QP) iterations | active-set iterations | cost | (J - J_Ipopt) / J_Ipopt | median solve (ms) |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    for r in rows {
        println!("{r}");
    }
}
