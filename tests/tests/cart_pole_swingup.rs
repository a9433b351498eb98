//! A cold start of a swing-up: the cart-pole of `cart_pole.rs` declared
//! with a longer horizon (`tests/ocp/models/cart_pole_swing_up.ocp`,
//! `dnmpc_tests::cart_pole_swing_up`) from hanging (theta = pi, at rest),
//! the force saturated. The schema version 2 test (`ocp_instances_v2.rs`)
//! checks that its cold solve with the lifted phase
//! (`Options::lifted_iterations`) lands on the optimum Ipopt reaches from the
//! same initial guess (`tests/ocp/cart_pole_swing_up.json`, made by
//! `tests/ocp/make_instances.py`); here: that the solve swings the pole up
//! with the force saturated, allocates nothing, and how the lifted phase
//! takes part.
#![allow(clippy::needless_range_loop)]
mod common;

use dnmpc_tests::cart_pole_swing_up as cp;
use dnmpc_tests::{params, X0};
use serde_json::Value;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Counts the allocations of threads that asked for it.
struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Lifted steps of the tests' cold starts.
const LIFTED: usize = 30;

fn instance_file() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/ocp/cart_pole_swing_up.json");
    let text = std::fs::read_to_string(path).expect("the committed instances");
    serde_json::from_str(&text).expect("valid JSON")
}

/// The file's instances: each one's parameters (by the declaration's names)
/// and Ipopt's cost.
fn instances(doc: &Value) -> Vec<(cp::Params, f64)> {
    let list = doc["instances"].as_array().expect("instances");
    assert_eq!(list.len(), 2);
    list.iter()
        .map(|inst| {
            let values: Vec<f64> = cp::PARAM_NAMES
                .iter()
                .map(|n| inst["params"][*n].as_f64().expect("a parameter"))
                .collect();
            let p = cp::Params::from_slice(&values).expect("all parameters");
            let x0: Vec<f64> = inst["x0"]
                .as_array()
                .expect("x0")
                .iter()
                .map(|v| v.as_f64().expect("a number"))
                .collect();
            assert_eq!(x0, X0, "from hanging at rest");
            let sol = &inst["solution"];
            assert_eq!(sol["status"], "Solve_Succeeded");
            (p, sol["cost"].as_f64().expect("cost"))
        })
        .collect()
}

fn options(lifted: usize) -> cp::Options {
    let mut o = cp::default_options();
    o.lifted_iterations = lifted;
    o
}

/// What a cold solve leaves.
struct Solved {
    report: cp::SolveReport,
    /// The forces F_0 .. F_{N-1}.
    u: Vec<f64>,
    /// The states x_0 .. x_N.
    x: Vec<[f64; cp::NX]>,
    /// `common::kkt_check`'s (stationarity, feasibility, complementarity).
    kkt: (f64, f64, f64),
    /// Allocations during the solve.
    allocs: usize,
}

/// A cold solve on a thread of its own (the solver's working arrays are
/// large for the test harness's stack).
fn cold_solve(p: cp::Params, opts: cp::Options) -> Solved {
    std::thread::Builder::new()
        .stack_size(16 << 20)
        .spawn(move || {
            let mut solver = cp::CartPoleSwingUp::boxed(p, opts);
            let reference = [[0.0; cp::NY]; cp::N + 1];
            let stage = [[]; cp::N];
            COUNTING.with(|c| c.set(true));
            let before = ALLOCS.load(Ordering::SeqCst);
            let report = solver.solve(&X0, &reference, &stage);
            let allocs = ALLOCS.load(Ordering::SeqCst) - before;
            COUNTING.with(|c| c.set(false));
            let kkt = common::kkt_check(&*solver, &X0, &reference, &stage, &p);
            let u = solver.inputs().iter().map(|u| u[0]).collect();
            Solved {
                report,
                u,
                x: solver.states().to_vec(),
                kkt,
                allocs,
            }
        })
        .expect("thread")
        .join()
        .expect("no panic")
}

#[test]
fn params_are_instance_0s() {
    // The benches' and these tests' `params()` is the file's instance 0.
    let (p, _) = instances(&instance_file())[0];
    assert_eq!(p.to_array(), params().to_array());
}

#[test]
fn cold_start_swings_up_with_the_force_saturated() {
    for (i, (p, j_ipopt)) in instances(&instance_file()).into_iter().enumerate() {
        let Solved {
            report,
            u,
            x,
            kkt: (st, fe, co),
            allocs,
        } = cold_solve(p, options(LIFTED));
        assert_eq!(report.status, cp::Status::Converged, "{i}: {report:?}");
        assert!(
            report.cost <= j_ipopt * (1.0 + 1e-6),
            "{i}: cost {} against Ipopt's {j_ipopt}",
            report.cost
        );
        assert!(
            st <= 1e-7 && fe <= 1e-9 && co <= 1e-8,
            "{i}: KKT {st:e} {fe:e} {co:e}"
        );
        assert_eq!(allocs, 0, "{i}: allocations during the solve");
        assert!(
            u.iter().all(|f| f.abs() <= p.F_max),
            "{i}: force in its box"
        );
        assert!(
            u.iter().filter(|f| f.abs() >= p.F_max - 1e-9).count() >= 10,
            "{i}: the force saturates"
        );
        // It swings: past hanging the other way first, then up.
        assert!(x.iter().any(|x| x[1] > 3.4), "{i}: swings out first");
        let end = x[cp::N];
        assert!(
            end[1].abs() < 0.05,
            "{i}: ends upright: theta_N = {}",
            end[1]
        );
        assert!(
            end[3].abs() < 0.5,
            "{i}: nearly at rest: omega_N = {}",
            end[3]
        );
    }
}

#[test]
fn the_lifted_phase_saves_iterations() {
    // Single shooting alone reaches the same optimum, in more iterations
    // (docs/benchmarks.md); the lifted phase is off by default.
    assert_eq!(cp::default_options().lifted_iterations, 0);
    let mut plain = options(0);
    plain.max_sqp_iterations = 300;
    let a = cold_solve(params(), plain).report;
    let b = cold_solve(params(), options(LIFTED)).report;
    println!("single shooting: {a:?}\nlifted {LIFTED}: {b:?}");
    assert_eq!(a.status, cp::Status::Converged, "{a:?}");
    assert!(
        (a.cost - b.cost).abs() <= 1e-9 * b.cost,
        "{} vs {}",
        a.cost,
        b.cost
    );
    assert!(
        b.sqp_iterations < a.sqp_iterations,
        "lifted {} QPs, single shooting {}",
        b.sqp_iterations,
        a.sqp_iterations
    );
}

#[test]
fn the_lifted_phase_takes_only_cold_converged_solves() {
    std::thread::Builder::new()
        .stack_size(16 << 20)
        .spawn(|| {
            let p = params();
            let reference = [[0.0; cp::NY]; cp::N + 1];
            let stage = [[]; cp::N];
            let run = |opts: cp::Options, guess: bool| {
                let mut solver = cp::CartPoleSwingUp::boxed(p, opts);
                if guess {
                    solver.set_initial_guess(&[[0.0]; cp::N]);
                }
                let r = solver.solve(&X0, &reference, &stage);
                (r, *solver.inputs())
            };
            // A solve given an initial guess, and a real-time iteration, are
            // the same with the option as without.
            let mut rti = cp::default_options();
            rti.mode = cp::Mode::RealTime;
            let mut rti_lifted = rti;
            rti_lifted.lifted_iterations = LIFTED;
            assert_eq!(run(rti, false), run(rti_lifted, false));
            assert_eq!(run(options(0), true), run(options(LIFTED), true));
            // A lifted QP that fails (here at its iteration limit) drops the
            // phase: single shooting from the initial guess, the QP counted.
            let mut tight = options(0);
            tight.max_qp_iterations = 1;
            let mut tight_lifted = tight;
            tight_lifted.lifted_iterations = LIFTED;
            let (a, _) = run(tight, false);
            let (b, _) = run(tight_lifted, false);
            assert_eq!(a.status, cp::Status::MaxIterations, "{a:?}");
            assert_eq!(b.status, a.status, "{b:?}");
            assert_eq!(b.sqp_iterations, a.sqp_iterations + 1, "{a:?} {b:?}");
        })
        .expect("thread")
        .join()
        .expect("no panic");
}

// The swing-up declared with `cold_start: lifted(30)`: its default options
// carry the lifted phase, and its cold solve is the one of the option set by hand.
dnmpc_codegen_macro::ocp! {
    name: CartPoleLifted,
    states: [s, theta, v, omega],
    inputs: [F],
    params: [mc, mp, l, g, ts, q_s, q_theta, q_v, q_omega, p_s, p_theta, p_v, p_omega, r_F, F_max, s_max, c1, c2],
    dynamics: {
        d(s)/dt = v;
        d(theta)/dt = omega;
        d(v)/dt = (F + mp * sin(theta) * (l * powi(omega, 2) - g * cos(theta)))
            / (mc + mp * powi(sin(theta), 2));
        d(omega)/dt = (-F * cos(theta) - mp * l * powi(omega, 2) * cos(theta) * sin(theta)
            + (mc + mp) * g * sin(theta)) / (l * (mc + mp * powi(sin(theta), 2)));
    },
    discretization: rk4(ts),
    horizon: 50,
    cold_start: lifted(30),
    outputs: [s, theta, v, omega],
    cost: { q: [q_s, q_theta, q_v, q_omega], r: [r_F], p: [p_s, p_theta, p_v, p_omega] },
    bounds: {
        F: [-F_max, F_max],
        s: soft [-s_max, s_max] penalty(c1, c2),
    },
}

#[test]
fn a_declared_cold_start_is_the_default() {
    assert_eq!(cart_pole_lifted::LIFTED_ITERATIONS, LIFTED);
    let declared = cart_pole_lifted::default_options();
    assert_eq!(declared.lifted_iterations, LIFTED);
    assert_eq!(declared, options(LIFTED));
    let by_hand = cold_solve(params(), options(LIFTED)).report;
    let r = std::thread::Builder::new()
        .stack_size(16 << 20)
        .spawn(move || {
            let p = cart_pole_lifted::Params::from_slice(&params().to_array())
                .expect("the same parameters");
            let mut solver = cart_pole_lifted::CartPoleLifted::boxed(p, declared);
            solver.solve(&X0, &[[0.0; cp::NY]; cp::N + 1], &[[]; cp::N])
        })
        .expect("thread")
        .join()
        .expect("no panic");
    assert_eq!(r, by_hand);
}
