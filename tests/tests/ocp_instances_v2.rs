//! The schema version 2 OCP instances (`tests/ocp/README.md`): models with
//! outputs that are expressions, terminal outputs, input boxes, affine input
//! rows and nonlinear path constraints of the states, inputs and stage
//! parameters (hard and soft, on stage ranges), declared once in
//! `tests/ocp/models/*.ocp` (compiled by `tests/build.rs` into the crate's
//! library, read by `tests/ocp/make_instances.py`), solved by CasADi + Ipopt
//! into `tests/ocp/<name>.json`. For every instance the generated solver,
//! from the same cold start, reaches Ipopt's cost within 1e-6 (relative),
//! passes the independent KKT check, lands on Ipopt's states and inputs and
//! has Ipopt's strongly active constraints with its multipliers (`keep_out`
//! with its declared `soft_rows_after: 3`, see `keep_out_soft_rows_after`);
//! the stored costs are recomputed here through the generated model
//! functions, so the script and the declaration agree on the model.
#![allow(clippy::needless_range_loop)]

// The declarations `tests/ocp/models/*.ocp`, each in an `ocp!` call.
use dnmpc_tests::ocp_models as models;

mod common;

use common::Ocp;
use dnmpc_solver::{Options, Status};
use serde_json::Value;

/// The largest relative cost gap to Ipopt's optimum (the check).
const GAP: f64 = 1e-6;

/// An instance file and its declaration's text.
fn files(name: &str) -> (Value, String) {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/ocp");
    let text = std::fs::read_to_string(format!("{dir}/{name}.json")).expect("the committed file");
    let ocp = std::fs::read_to_string(format!("{dir}/models/{name}.ocp")).expect("the declaration");
    (serde_json::from_str(&text).expect("valid JSON"), ocp)
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// A bound: a number, or null for `unbounded` (JSON has no infinity).
fn bound(v: &Value, unbounded: f64) -> f64 {
    if v.is_null() {
        unbounded
    } else {
        v.as_f64().expect("a number or null")
    }
}

fn bounds(v: &Value, unbounded: f64) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| bound(x, unbounded))
        .collect()
}

fn rows<const M: usize>(v: &Value) -> Vec<[f64; M]> {
    v.as_array()
        .expect("an array of rows")
        .iter()
        .map(|r| floats(r).try_into().expect("a row of the model's size"))
        .collect()
}

fn names(v: &Value) -> Vec<String> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_str().expect("a name").to_string())
        .collect()
}

fn max_abs_diff<const M: usize>(a: &[[f64; M]], b: &[[f64; M]]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(a, b)| (a - b).abs()))
        .fold(0.0, f64::max)
}

/// What the checks of a model allow and how its solver runs.
#[derive(Clone, Copy)]
struct Checks {
    /// Largest |u - u*| and |x - x*| to Ipopt's solution.
    trajectory: f64,
    /// Bounds on `common::kkt_check`'s (stationarity, feasibility,
    /// complementarity).
    kkt: (f64, f64, f64),
    /// The SQP's iteration limit (`Options::max_sqp_iterations`).
    max_sqp: usize,
    /// The cold start's lifted steps (`Options::lifted_iterations`).
    lifted: usize,
}

/// A local optimum of Ipopt's: its cost, inputs and states.
type Optimum<const NU: usize, const NX: usize> = (f64, Vec<[f64; NU]>, Vec<[f64; NX]>);

/// Signed multipliers per stage: the bounded rows', the input boxes' and the
/// input rows'.
type Multipliers<const NU: usize, const NSB: usize, const NIC: usize> =
    (Vec<[f64; NSB]>, Vec<[f64; NU]>, Vec<[f64; NIC]>);

/// One instance of a file, read for the model `S`.
struct Instance<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
> {
    id: u64,
    params: S::Params,
    x0: [f64; NX],
    reference: [[f64; NY]; N1],
    stage: [[f64; NSP]; N],
    guess: Vec<[f64; NU]>,
    u: Vec<[f64; NU]>,
    x: Vec<[f64; NX]>,
    rows: Vec<[f64; NSB]>,
    /// The input rows' values `D u_k + e`, per stage.
    input_rows: Vec<[f64; NIC]>,
    cost: f64,
    /// Ipopt's signed multipliers: the bounded rows', the input boxes' and
    /// the input rows' (positive: upper bound active).
    multipliers: Multipliers<NU, NSB, NIC>,
    /// Ipopt's optima from the same initial guess with other options (the
    /// file's `same_start`): (cost, u, x).
    same_start: Vec<Optimum<NU, NX>>,
}

fn instances<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    doc: &Value,
) -> Vec<Instance<S, NX, NU, NY, NSP, NSB, NIC, N, N1>> {
    let list = doc["instances"].as_array().expect("instances");
    assert!(!list.is_empty());
    list.iter()
        .map(|inst| {
            let values: Vec<f64> = S::PARAM_NAMES
                .iter()
                .map(|n| inst["params"][*n].as_f64().expect("every parameter"))
                .collect();
            let sol = &inst["solution"];
            assert_eq!(sol["status"], "Solve_Succeeded");
            let stage: Vec<[f64; NSP]> = rows(&inst["stage"]);
            Instance {
                id: inst["id"].as_u64().expect("id"),
                params: S::params_from_slice(&values).expect("all parameters"),
                x0: floats(&inst["x0"]).try_into().expect("x0 of NX"),
                reference: rows(&inst["ref"]).try_into().expect("N + 1 references"),
                stage: stage.try_into().expect("N stage parameter rows"),
                guess: rows(&inst["initial_guess"]["u"]),
                u: rows(&sol["u"]),
                x: rows(&sol["x"]),
                rows: rows(&sol["rows"]),
                input_rows: rows(&sol["input_rows"]),
                cost: sol["cost"].as_f64().expect("cost"),
                multipliers: (
                    rows(&sol["multipliers"]["rows"]),
                    rows(&sol["multipliers"]["inputs"]),
                    rows(&sol["multipliers"]["input_rows"]),
                ),
                same_start: inst["same_start"]
                    .as_array()
                    .map(|list| {
                        list.iter()
                            .filter(|o| o["status"] == "Solve_Succeeded")
                            .map(|o| {
                                (
                                    o["cost"].as_f64().expect("cost"),
                                    rows(&o["u"]),
                                    rows(&o["x"]),
                                )
                            })
                            .collect()
                    })
                    .unwrap_or_default(),
            }
        })
        .collect()
}

/// The file's model is the declaration's: its text, names, horizon, bounded
/// rows and their stages, and per instance the weights, bounds and penalties
/// of its parameter values.
fn file_matches_the_declaration<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    name: &str,
) {
    let (doc, ocp) = files(name);
    assert_eq!(doc["schema_version"], 2);
    let model = &doc["model"];
    assert_eq!(
        model["declaration_text"].as_str(),
        Some(ocp.as_str()),
        "{name}: the file is stale; run tests/ocp/make_instances.py"
    );
    assert_eq!(model["name"].as_str(), Some(S::NAME));
    assert_eq!(names(&model["states"]), S::STATE_NAMES);
    assert_eq!(names(&model["inputs"]), S::INPUT_NAMES);
    assert_eq!(names(&model["params"]), S::PARAM_NAMES);
    assert_eq!(names(&model["stage_params"]), S::STAGE_PARAM_NAMES);
    let input_rows: Vec<String> = model["input_constraints"]
        .as_array()
        .expect("input_constraints")
        .iter()
        .map(|r| r["name"].as_str().expect("a name").to_string())
        .collect();
    assert_eq!(
        input_rows,
        S::INPUT_CONSTRAINT_NAMES,
        "the affine input rows"
    );
    assert_eq!(model["N"].as_u64(), Some(N as u64));
    assert_eq!(
        model["first_bounded_stage"].as_u64(),
        Some(S::FIRST_BOUNDED_STAGE as u64)
    );
    assert_eq!(model["outputs"].as_array().map(Vec::len), Some(NY));
    assert_eq!(model["terminal_outputs"].as_array().map(Vec::len), Some(NY));
    for (inst, read) in doc["instances"]
        .as_array()
        .expect("instances")
        .iter()
        .zip(instances::<S, NX, NU, NY, NSP, NSB, NIC, N, N1>(&doc))
    {
        let id = read.id;
        let d = S::ocp_data(&read.params);
        let v = &inst["values"];
        assert_eq!(floats(&v["Q"]), d.q, "{id}: Q");
        assert_eq!(floats(&v["R"]), d.r, "{id}: R");
        assert_eq!(floats(&v["P"]), d.p_term, "{id}: P");
        assert_eq!(floats(&v["u_ref"]), d.u_ref, "{id}: u_ref");
        assert_eq!(bounds(&v["u_lb"], f64::NEG_INFINITY), d.u_lb, "{id}: u_lb");
        assert_eq!(bounds(&v["u_ub"], f64::INFINITY), d.u_ub, "{id}: u_ub");
        let r = v["rows"].as_array().expect("rows");
        assert_eq!(r.len(), NSB, "{id}: one entry per bounded row");
        for (i, row) in r.iter().enumerate() {
            assert_eq!(
                bound(&row["lb"], f64::NEG_INFINITY),
                d.x_lb[i],
                "{id}: row {i} lb"
            );
            assert_eq!(
                bound(&row["ub"], f64::INFINITY),
                d.x_ub[i],
                "{id}: row {i} ub"
            );
            assert_eq!(row["soft"].as_bool(), Some(d.soft[i]), "{id}: row {i} soft");
            if d.soft[i] {
                assert_eq!(row["c1"].as_f64(), Some(d.soft_l1[i]), "{id}: row {i} c1");
                assert_eq!(row["c2"].as_f64(), Some(d.soft_l2[i]), "{id}: row {i} c2");
            }
            let (first, last) = S::BOUND_STAGES[i];
            let last = if last == usize::MAX { N } else { last };
            // A mixed row holds on its stages alone (from stage 0).
            let mixed = !S::PLAIN_BOUNDS && S::MIXED_ROWS[i];
            assert_eq!(row["mixed"].as_bool(), Some(mixed), "{id}: row {i} mixed");
            let first = if mixed {
                first
            } else {
                first.max(d.first_bounded_stage)
            };
            assert_eq!(
                row["first"].as_u64(),
                Some(first as u64),
                "{id}: row {i} first stage"
            );
            assert_eq!(
                row["last"].as_u64(),
                Some(last as u64),
                "{id}: row {i} last stage"
            );
        }
        // The affine input rows: D, e and the bounds.
        let ic = S::input_constraints(&read.params);
        let r = v["input_rows"].as_array().expect("input_rows");
        assert_eq!(r.len(), NIC, "{id}: one entry per input row");
        for (j, row) in r.iter().enumerate() {
            assert_eq!(floats(&row["d"]), ic.rows[j], "{id}: input row {j}'s D");
            assert_eq!(
                row["e"].as_f64(),
                Some(ic.offset[j]),
                "{id}: input row {j}'s e"
            );
            assert_eq!(
                bound(&row["lb"], f64::NEG_INFINITY),
                d.ic_lb[j],
                "{id}: input row {j} lb"
            );
            assert_eq!(
                bound(&row["ub"], f64::INFINITY),
                d.ic_ub[j],
                "{id}: input row {j} ub"
            );
        }
        // The initial guess is the solver's cold start: u_ref in the box.
        for u in &read.guess {
            for i in 0..NU {
                assert_eq!(
                    u[i],
                    d.u_ref[i].clamp(d.u_lb[i], d.u_ub[i]),
                    "{id}: the cold start"
                );
            }
        }
    }
}

/// The stored solution under the generated model functions: the stored
/// states are the stored inputs' rollout, the stored rows the generated
/// `path_constraints`, the stored cost the declaration's objective (slacks
/// at their optimum) and the hard rows hold.
fn stored_solution_is_the_declarations<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    name: &str,
) {
    let (doc, _) = files(name);
    for inst in instances::<S, NX, NU, NY, NSP, NSB, NIC, N, N1>(&doc) {
        let id = inst.id;
        let u: [[f64; NU]; N] = inst.u.clone().try_into().expect("N inputs");
        let (x, j) = objective::<S, NX, NU, NY, NSP, NSB, NIC, N, N1>(
            &inst.params,
            &inst.x0,
            &u,
            &inst.reference,
            &inst.stage,
        );
        assert!(max_abs_diff(&x, &inst.x) <= 1e-9, "{id}: rollout");
        let d = S::ocp_data(&inst.params);
        for k in 0..N1 {
            // The instances' rows are of the states; at N the solver passes
            // the last stage's input and stage parameters.
            let kk = k.min(N - 1);
            let (c, _, _) = S::path_constraints(&x[k], &u[kk], &inst.stage[kk], &inst.params);
            for i in 0..NSB {
                assert!(
                    (c[i] - inst.rows[k][i]).abs() <= 1e-9 * (1.0 + c[i].abs()),
                    "{id}: row {i} at {k}"
                );
                if !d.soft[i] && active::<S, NX, NU, NY, NSP, NSB, NIC, N, N1>(&d, k, i) {
                    assert!(
                        c[i] >= d.x_lb[i] - 1e-8 && c[i] <= d.x_ub[i] + 1e-8,
                        "{id}: hard row {i} at {k}"
                    );
                }
            }
        }
        // The affine input rows D u_k + e, within their bounds.
        let ic = S::input_constraints(&inst.params);
        for k in 0..N {
            for r in 0..NIC {
                let g: f64 = (0..NU).map(|j| ic.rows[r][j] * u[k][j]).sum::<f64>() + ic.offset[r];
                assert!(
                    (g - inst.input_rows[k][r]).abs() <= 1e-9 * (1.0 + g.abs()),
                    "{id}: input row {r} at {k}"
                );
                assert!(
                    g >= d.ic_lb[r] - 1e-8 && g <= d.ic_ub[r] + 1e-8,
                    "{id}: input row {r} at {k} holds"
                );
            }
        }
        assert!(
            (j - inst.cost).abs() <= 1e-9 * inst.cost,
            "{id}: cost {j} vs stored {}",
            inst.cost
        );
    }
}

/// Whether bounded row `i` holds at stage `k`: on its `BOUND_STAGES`, from
/// the first bounded stage unless it is a mixed row (solver.rs's `bound_on`).
fn active<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    d: &dnmpc_solver::OcpData<NU, NY, NSB, NIC>,
    k: usize,
    i: usize,
) -> bool {
    let (first, last) = S::BOUND_STAGES[i];
    let mixed = !S::PLAIN_BOUNDS && S::MIXED_ROWS[i];
    (mixed || k >= d.first_bounded_stage) && k >= first && (last == usize::MAX || k <= last)
}

/// The states along `u` and the objective the solver reports: the outputs'
/// and inputs' least squares plus the soft rows' penalties at the optimal
/// slacks (the violations).
fn objective<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    p: &S::Params,
    x0: &[f64; NX],
    u: &[[f64; NU]; N],
    reference: &[[f64; NY]; N1],
    stage: &[[f64; NSP]; N],
) -> (Vec<[f64; NX]>, f64) {
    let d = S::ocp_data(p);
    let mut x = vec![*x0];
    let mut j = 0.0;
    for k in 0..N {
        let (y, _, _) = S::output(&x[k], &u[k], &stage[k], p);
        j += (0..NY)
            .map(|i| d.q[i] * (y[i] - reference[k][i]).powi(2))
            .sum::<f64>();
        j += (0..NU)
            .map(|i| d.r[i] * (u[k][i] - d.u_ref[i]).powi(2))
            .sum::<f64>();
        x.push(S::discrete(&x[k], &u[k], &stage[k], p));
    }
    let (y, _) = S::terminal_output(&x[N], p);
    j += (0..NY)
        .map(|i| d.p_term[i] * (y[i] - reference[N][i]).powi(2))
        .sum::<f64>();
    for k in 0..N1 {
        let kk = k.min(N - 1);
        let (c, _, _) = S::path_constraints(&x[k], &u[kk], &stage[kk], p);
        for i in 0..NSB {
            if d.soft[i] && active::<S, NX, NU, NY, NSP, NSB, NIC, N, N1>(&d, k, i) {
                let v = (d.x_lb[i] - c[i]).max(c[i] - d.x_ub[i]).max(0.0);
                j += d.soft_l1[i] * v + d.soft_l2[i] * v * v;
            }
        }
    }
    (x, j)
}

/// Every instance: the generated solver's cold solve converges to Ipopt's
/// cost (gap at most `GAP`), passes the KKT check and lands on Ipopt's
/// inputs and states.
fn reaches_ipopts_optimum<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1> + Send + 'static,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    name: &'static str,
    checks: Checks,
) where
    S::Params: Send,
{
    // The solver's working arrays are large for the test harness's stack.
    std::thread::Builder::new()
        .stack_size(32 << 20)
        .spawn(move || {
            let (doc, _) = files(name);
            for inst in instances::<S, NX, NU, NY, NSP, NSB, NIC, N, N1>(&doc) {
                let id = inst.id;
                let mut options: Options = S::default_options();
                options.max_sqp_iterations = checks.max_sqp;
                options.lifted_iterations = checks.lifted;
                let mut solver =
                    S::boxed_with_data(inst.params, S::ocp_data(&inst.params), options);
                let report = solver.solve(&inst.x0, &inst.reference, &inst.stage);
                assert_eq!(report.status, Status::Converged, "{name} {id}: {report:?}");
                let (cost, u, x) = (inst.cost, &inst.u, &inst.x);
                let gap_to = (report.cost - cost) / cost;
                println!(
                    "{name} {id}: cost {:.12} Ipopt {:.12} gap {gap_to:.2e}, {} QPs, {} QP iterations",
                    report.cost, cost, report.sqp_iterations, report.qp_iterations
                );
                assert!(gap_to <= GAP, "{name} {id}: cost {} against Ipopt's {cost} (gap {gap_to:e})", report.cost);
                let (st, fe, co) = common::kkt_check(&*solver, &inst.x0, &inst.reference, &inst.stage, &inst.params);
                let (a, b, c) = checks.kkt;
                assert!(st <= a && fe <= b && co <= c, "{name} {id}: KKT {st:e} {fe:e} {co:e}");
                // The instance exercises its constraints: a bounded row, an
                // input box or an input row active.
                let active = solver.state_bound_multipliers().iter().flatten()
                    .chain(solver.input_multipliers().iter().flatten())
                    .chain(solver.input_constraint_multipliers().iter().flatten())
                    .filter(|l| **l != 0.0).count();
                assert!(active > 0, "{name} {id}: no constraint active");
                let du = max_abs_diff(solver.inputs(), u);
                let dx = max_abs_diff(solver.states(), x);
                println!("{name} {id}: max |u - u*| {du:.2e}, |x - x*| {dx:.2e}");
                assert!(du <= checks.trajectory && dx <= checks.trajectory, "{name} {id}: |u - u*| {du:e}, |x - x*| {dx:e}");
                active_sets_agree(&*solver, &inst, name);
            }
        })
        .expect("thread")
        .join()
        .expect("no panic");
}

/// Ipopt's multipliers above this are strongly active constraints: the
/// active set there does not hang on rounding.
const STRONG: f64 = 1e-4;

/// The active sets agree where they are robust: every bounded row, input
/// box and input row with Ipopt's |multiplier| > `STRONG` has the solver's
/// of the same sign (and so is active in both); prints the largest
/// difference of the multipliers there.
fn active_sets_agree<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    solver: &S,
    inst: &Instance<S, NX, NU, NY, NSP, NSB, NIC, N, N1>,
    name: &str,
) {
    let (rows, inputs, input_rows) = &inst.multipliers;
    let mut strong = 0;
    let mut worst = 0.0f64;
    let mut agree = |what: &str, k: usize, i: usize, ours: f64, ipopt: f64| {
        if ipopt.abs() > STRONG {
            strong += 1;
            worst = worst.max((ours - ipopt).abs() / (1.0 + ipopt.abs()));
            assert!(
                ours * ipopt > 0.0,
                "{name} {}: {what} {i} at {k}: multiplier {ours:e}, Ipopt's {ipopt:e}",
                inst.id
            );
        }
    };
    for k in 0..N1 {
        for i in 0..NSB {
            agree(
                "row",
                k,
                i,
                solver.state_bound_multipliers()[k][i],
                rows[k][i],
            );
        }
    }
    for k in 0..N {
        for i in 0..NU {
            agree(
                "input",
                k,
                i,
                solver.input_multipliers()[k][i],
                inputs[k][i],
            );
        }
        for i in 0..NIC {
            agree(
                "input row",
                k,
                i,
                solver.input_constraint_multipliers()[k][i],
                input_rows[k][i],
            );
        }
    }
    println!(
        "{name} {}: {strong} strongly active constraints agree, multipliers within {worst:.1e} (relative)",
        inst.id
    );
    assert!(
        worst <= 1e-6,
        "{name} {}: multipliers {worst:e} from Ipopt's",
        inst.id
    );
}

/// The three checks of one instance file for its model module.
macro_rules! instance_file {
    ($m:ident, $checks:expr) => {
        mod $m {
            use super::*;
            type S = super::models::$m::Solver;
            use super::models::$m::{N, NIC, NSB, NSP, NU, NX, NY};
            const N1: usize = N + 1;

            #[test]
            fn file_matches_the_declaration() {
                super::file_matches_the_declaration::<S, NX, NU, NY, NSP, NSB, NIC, N, N1>(
                    stringify!($m),
                );
            }

            #[test]
            fn stored_solution_is_the_declarations() {
                super::stored_solution_is_the_declarations::<S, NX, NU, NY, NSP, NSB, NIC, N, N1>(
                    stringify!($m),
                );
            }

            #[test]
            fn reaches_ipopts_optimum() {
                super::reaches_ipopts_optimum::<S, NX, NU, NY, NSP, NSB, NIC, N, N1>(
                    stringify!($m),
                    $checks,
                );
            }
        }
    };
}

instance_file!(
    keep_out,
    Checks {
        trajectory: 1e-6,
        kkt: (1e-6, 1e-8, 1e-8),
        max_sqp: 200,
        lifted: 0
    }
);
instance_file!(
    planar_quadrotor,
    Checks {
        trajectory: 1e-6,
        kkt: (1e-6, 1e-8, 1e-8),
        max_sqp: 200,
        lifted: 0
    }
);
instance_file!(
    cart_pole_tip,
    Checks {
        trajectory: 1e-6,
        kkt: (1e-6, 1e-8, 1e-8),
        max_sqp: 300,
        lifted: 30
    }
);
instance_file!(
    power_limited,
    Checks {
        trajectory: 1e-6,
        kkt: (1e-6, 1e-8, 1e-8),
        max_sqp: 200,
        lifted: 0
    }
);
instance_file!(
    cart_pole_swing_up,
    Checks {
        trajectory: 1e-6,
        kkt: (1e-6, 1e-8, 1e-8),
        max_sqp: 300,
        lifted: 30
    }
);

/// `Options::soft_rows_after` on `keep_out` instance 0: off (0) and the
/// declaration's `soft_rows_after: 3`, its default options' value. Ipopt and
/// the solver start from the same point (u = 0 and its rollout, at rest at
/// the origin; the dynamics are linear, so there is no lifted phase). Every
/// Ipopt iterate (the file's `iterates_u`, mu_init = 0.1) keeps the point
/// mass on or above the x axis, to 223.020251. The plain cold start's first
/// QP, both discs linearised at the origin, takes it below the axis (the soft
/// disc's centre is above it), where it stays: Ipopt's mu_init = 1e-6
/// optimum, 223.296333 (the file's `same_start`). Without the soft rows in
/// its first QPs the route is the hard disc's (its centre is below the axis:
/// above it), and the solve ends at Ipopt's default optimum. Both ends pass
/// the KKT check; a warm solve is the same with and without the option; the
/// declared penalties are back after a solve that stops while they are off.
#[test]
fn keep_out_soft_rows_after() {
    use models::keep_out::{N, NIC, NSB, NSP, NU, NX, NY};
    type S = models::keep_out::Solver;
    const N1: usize = N + 1;
    std::thread::Builder::new()
        .stack_size(32 << 20)
        .spawn(|| {
            let (doc, _) = files("keep_out");
            let inst = &instances::<S, NX, NU, NY, NSP, NSB, NIC, N, N1>(&doc)[0];
            assert!(inst.guess.iter().all(|u| *u == [0.0; NU]), "the cold start");
            let lowest = |u: &[[f64; NU]]| {
                let mut x = inst.x0;
                let mut py = f64::INFINITY;
                for k in 0..N {
                    x = S::discrete(&x, &u[k], &inst.stage[k], &inst.params);
                    py = py.min(x[1]);
                }
                py
            };
            let iterates = doc["instances"][0]["solution"]["iterates_u"]
                .as_array()
                .expect("Ipopt's iterates");
            for (i, u) in iterates.iter().enumerate() {
                let py = lowest(&rows::<NU>(u));
                assert!(py >= -1e-9, "Ipopt's iterate {i} goes below the axis: {py}");
            }
            let declared = models::keep_out::SOFT_ROWS_AFTER;
            assert_eq!(declared, 3);
            assert_eq!(S::default_options().soft_rows_after, declared);
            // A declaration without the field keeps the option off.
            assert_eq!(
                models::planar_quadrotor::Solver::default_options().soft_rows_after,
                0
            );
            let solver = |after: usize, its: usize| {
                let mut options = S::default_options();
                options.max_sqp_iterations = its;
                options.soft_rows_after = after;
                let mut solver =
                    S::boxed_with_data(inst.params, S::ocp_data(&inst.params), options);
                let report = solver.solve(&inst.x0, &inst.reference, &inst.stage);
                (solver, report)
            };
            let kkt = |s: &S| {
                let (st, fe, co) =
                    common::kkt_check(s, &inst.x0, &inst.reference, &inst.stage, &inst.params);
                assert!(
                    st <= 1e-6 && fe <= 1e-8 && co <= 1e-8,
                    "KKT {st:e} {fe:e} {co:e}"
                );
            };
            let below = inst
                .same_start
                .first()
                .expect("Ipopt from the same start, mu_init = 1e-6")
                .0;
            for after in [0, declared] {
                let (first, _) = solver(after, after.max(1));
                let py_first = lowest(first.inputs());
                let (s, report) = solver(after, 200);
                assert_eq!(report.status, Status::Converged, "{report:?}");
                let py = lowest(s.inputs());
                println!(
                    "keep_out 0, soft_rows_after {after}: lowest y {py_first:.4} after {} QPs, \
                     {py:.4} at the end; cost {:.9} in {} QPs, {} QP iterations",
                    after.max(1),
                    report.cost,
                    report.sqp_iterations,
                    report.qp_iterations
                );
                kkt(&s);
                if after == 0 {
                    assert!(
                        py_first < -0.2 && py < -0.5,
                        "below the axis: {py_first} {py}"
                    );
                    assert!(
                        (report.cost - below).abs() <= 1e-9 * below,
                        "{} against {below}",
                        report.cost
                    );
                } else {
                    assert!(
                        py_first >= -1e-9 && py >= -1e-9,
                        "above the axis: {py_first} {py}"
                    );
                    assert!(
                        (report.cost - inst.cost).abs() <= GAP * inst.cost,
                        "{} against {}",
                        report.cost,
                        inst.cost
                    );
                    assert!(below - report.cost > 1e-3 * inst.cost);
                    // A warm solve (the shifted solution) is not a cold one:
                    // the same with the option off.
                    let mut on = s.clone();
                    let mut off = s.clone();
                    let mut o = *s.options();
                    o.soft_rows_after = 0;
                    off.set_options(o);
                    let (a, b) = (
                        on.solve(&inst.x0, &inst.reference, &inst.stage),
                        off.solve(&inst.x0, &inst.reference, &inst.stage),
                    );
                    assert_eq!(
                        (a.cost.to_bits(), a.sqp_iterations, a.qp_iterations),
                        (b.cost.to_bits(), b.sqp_iterations, b.qp_iterations)
                    );
                    assert_eq!(on.inputs(), off.inputs());
                }
            }
            // A solve stopped (at its iteration limit) while the soft rows are
            // off leaves the declared penalties in the data.
            let (s, report) = solver(declared, 1);
            assert_eq!(report.status, Status::MaxIterations);
            // Its cost is the declared one, soft penalties included.
            let u = *s.inputs();
            let (_, j) = objective::<S, NX, NU, NY, NSP, NSB, NIC, N, N1>(
                &inst.params,
                &inst.x0,
                &u,
                &inst.reference,
                &inst.stage,
            );
            assert!(
                report.slack_penalty > 0.0 && (report.cost - j).abs() <= 1e-9 * j,
                "{} against {j}",
                report.cost
            );
            let declared = S::ocp_data(&inst.params);
            assert_eq!(
                (s.data().soft_l1, s.data().soft_l2),
                (declared.soft_l1, declared.soft_l2)
            );
            assert!(declared.soft_l1.iter().any(|c| *c > 0.0));
        })
        .expect("thread")
        .join()
        .expect("no panic");
}

/// `cart_pole_end`: terminal outputs apart (`NYE = 4` states against `NY =
/// 2` tip coordinates), so its reference's last row has `NYE` entries (the
/// solver's `set_terminal_reference`) and the checks above, written for
/// `NYE = NY`, are repeated here on the module's own functions.
mod cart_pole_end {
    use super::models::cart_pole_end::{self as m, N, NSB, NU, NX, NY, NYE};
    use super::*;

    /// The instances: parameters, x0, r_0 .. r_{N-1}, r_N, Ipopt's u, x and cost.
    #[allow(clippy::type_complexity)]
    fn read() -> Vec<(
        m::Params,
        [f64; NX],
        Vec<[f64; NY]>,
        [f64; NYE],
        Vec<[f64; NU]>,
        Vec<[f64; NX]>,
        f64,
    )> {
        let (doc, ocp) = files("cart_pole_end");
        assert_eq!(
            doc["model"]["declaration_text"].as_str(),
            Some(ocp.as_str()),
            "stale file"
        );
        assert_eq!(
            doc["model"]["terminal_outputs"].as_array().map(Vec::len),
            Some(NYE)
        );
        let list = doc["instances"].as_array().expect("instances");
        list.iter()
            .map(|inst| {
                let values: Vec<f64> = m::PARAM_NAMES
                    .iter()
                    .map(|n| inst["params"][*n].as_f64().expect("a parameter"))
                    .collect();
                let p = m::Params::from_slice(&values).expect("every parameter");
                let refs = inst["ref"].as_array().expect("ref");
                assert_eq!(refs.len(), N + 1);
                let r: Vec<[f64; NY]> = refs[..N]
                    .iter()
                    .map(|r| floats(r).try_into().expect("NY"))
                    .collect();
                let r_n: [f64; NYE] = floats(&refs[N]).try_into().expect("r_N of NYE entries");
                let sol = &inst["solution"];
                assert_eq!(sol["status"], "Solve_Succeeded");
                assert_eq!(floats(&inst["values"]["P"]), m::ocp_data(&p).p_term, "P");
                let x0 = floats(&inst["x0"]).try_into().expect("x0");
                (
                    p,
                    x0,
                    r,
                    r_n,
                    rows(&sol["u"]),
                    rows(&sol["x"]),
                    sol["cost"].as_f64().expect("cost"),
                )
            })
            .collect()
    }

    /// The objective along `u` through the generated functions (soft rows at
    /// their optimal slacks).
    fn objective(
        p: &m::Params,
        x0: &[f64; NX],
        u: &[[f64; NU]],
        r: &[[f64; NY]],
        r_n: &[f64; NYE],
    ) -> f64 {
        let d = m::ocp_data(p);
        let (mut x, mut j) = (*x0, 0.0);
        for k in 0..=N {
            let c = m::path_constraints(&x, &u[k.min(N - 1)], &[], p, &mut [[0.0; NX + NU]; NSB]);
            for i in 0..NSB {
                let v = (d.x_lb[i] - c[i]).max(c[i] - d.x_ub[i]).max(0.0);
                j += d.soft_l1[i] * v + d.soft_l2[i] * v * v;
            }
            if k == N {
                let y = m::terminal_output(&x, p);
                j += (0..NYE)
                    .map(|i| d.p_term[i] * (y[i] - r_n[i]).powi(2))
                    .sum::<f64>();
                break;
            }
            let y = m::output(&x, &u[k], &[], p);
            j += (0..NY)
                .map(|i| d.q[i] * (y[i] - r[k][i]).powi(2))
                .sum::<f64>();
            j += (0..NU)
                .map(|i| d.r[i] * (u[k][i] - d.u_ref[i]).powi(2))
                .sum::<f64>();
            x = m::discrete(&x, &u[k], &[], p);
        }
        j
    }

    #[test]
    fn stored_cost_is_the_declarations() {
        for (p, x0, r, r_n, u, _, cost) in read() {
            let j = objective(&p, &x0, &u, &r, &r_n);
            assert!((j - cost).abs() <= 1e-9 * cost, "cost {j} vs stored {cost}");
        }
    }

    /// The cold solve with the terminal reference set reaches Ipopt's cost
    /// (gap at most `GAP`), passes the KKT check and lands on its inputs and
    /// states; the two instances differ in r_N only.
    #[test]
    fn reaches_ipopts_optimum() {
        std::thread::Builder::new()
            .stack_size(32 << 20)
            .spawn(|| {
                for (id, (p, x0, r, r_n, u, x, cost)) in read().into_iter().enumerate() {
                    let mut options = m::default_options();
                    options.max_sqp_iterations = 300;
                    options.lifted_iterations = 30;
                    let mut solver = m::Solver::boxed_with_data(p, m::ocp_data(&p), options);
                    assert!(solver.set_terminal_reference(&r_n));
                    let mut reference = [[0.0; NY]; N + 1];
                    reference[..N].copy_from_slice(&r);
                    // Row N is unused with terminal outputs apart.
                    reference[N] = [f64::NAN; NY];
                    let report = solver.solve(&x0, &reference, &[[]; N]);
                    assert_eq!(report.status, Status::Converged, "{id}: {report:?}");
                    let gap = (report.cost - cost) / cost;
                    println!(
                        "cart_pole_end {id}: cost {:.12} Ipopt {cost:.12} gap {gap:.2e}",
                        report.cost
                    );
                    assert!(gap <= GAP, "{id}: gap {gap:e}");
                    let (st, fe, co) = common::kkt_check(&*solver, &x0, &reference, &[[]; N], &p);
                    assert!(
                        st <= 1e-6 && fe <= 1e-8 && co <= 1e-8,
                        "{id}: KKT {st:e} {fe:e} {co:e}"
                    );
                    let active = solver
                        .state_bound_multipliers()
                        .iter()
                        .flatten()
                        .filter(|l| **l != 0.0)
                        .count();
                    assert!(active > 0, "{id}: no bounded row active");
                    let (du, dx) = (
                        max_abs_diff(solver.inputs(), &u),
                        max_abs_diff(solver.states(), &x),
                    );
                    assert!(
                        du <= 1e-6 && dx <= 1e-6,
                        "{id}: |u - u*| {du:e}, |x - x*| {dx:e}"
                    );
                }
            })
            .expect("thread")
            .join()
            .expect("no panic");
    }
}
