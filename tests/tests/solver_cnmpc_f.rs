//! CNMPC-F (12 states, 4 inputs): the paper's full model declared with the
//! `ocp!` macro (the same declaration as `generated/models/cnmpc_f.ocp`,
//! without its `anderson: 0`: the option A/B tests start from the solver's
//! defaults), so that it runs the current solver template. Its ocp-examples reach Ipopt's
//! optimum; an ignored test times it along a closed-loop run:
//!   cargo test -p dnmpc-tests --release --test solver_cnmpc_f -- --ignored --nocapture
#![allow(clippy::needless_range_loop, clippy::reversed_empty_ranges)]
#[macro_use]
mod common;

use serde_json::Value;
use std::path::PathBuf;

/// The expansion (its token spans all point into this file) trips clippy's
/// `possible_missing_comma` on the model's unary minus signs.
#[allow(clippy::possible_missing_comma)]
mod model {
    dnmpc_codegen_macro::ocp! {
    /// CNMPC-F's prediction model: the full dynamics (4) with drag and the
    /// gyroscopic term, angle kinematics as in (15). The gyroscopic rotor speed
    /// sum `wT = -w1 + w2 - w3 + w4` is a stage parameter (held at its measured
    /// value over the horizon); `gyro_p`, `gyro_q` are the signs of the
    /// gyroscopic terms (standard: -1 and +1; as printed: -1 and -1).
    /// The yaw angle is an output with weight `q_psi` (0 in the paper).
    name: CnmpcF,
    states: [x, y, z, U, V, W, phi, theta, psi, P, Q, R],
    inputs: [T, Mphi, Mtheta, Mpsi],
    params: [
        g, m, Ax, Ay, Az, Ar, Jr, Ixx, Iyy, Izz, gyro_p, gyro_q, ts,
        q_x, q_y, q_z, q_psi, p_x, p_y, p_z, p_psi, r_T, r_Mphi, r_Mtheta, r_Mpsi, T_ref,
        T_min, T_max, M_max, Mpsi_max, tilt_max, c1, c2,
    ],
    stage_params: [wT],
    dynamics: {
        /// (15)
        d(x)/dt = U;
        /// (15)
        d(y)/dt = V;
        /// (15)
        d(z)/dt = W;
        /// (4)
        d(U)/dt = (sin(phi) * sin(psi) + cos(phi) * sin(theta) * cos(psi)) * T / m - Ax * U / m;
        /// (4)
        d(V)/dt = (-sin(phi) * cos(psi) + cos(phi) * sin(theta) * sin(psi)) * T / m - Ay * V / m;
        /// (4)
        d(W)/dt = -g + cos(phi) * cos(theta) * T / m - Az * W / m;
        /// (15)
        d(phi)/dt = P;
        /// (15)
        d(theta)/dt = Q;
        /// (15)
        d(psi)/dt = R;
        /// (4)
        d(P)/dt = ((Iyy - Izz) * Q * R + gyro_p * Jr * wT * Q + Mphi - Ar * P) / Ixx;
        /// (4)
        d(Q)/dt = ((Izz - Ixx) * P * R + gyro_q * Jr * wT * P + Mtheta - Ar * Q) / Iyy;
        /// (4)
        d(R)/dt = ((Ixx - Iyy) * P * Q + Mpsi - Ar * R) / Izz;
    },
    discretization: euler(ts),
    horizon: 40,
    hessian: exact,
    outputs: [x, y, z, psi],
    cost: {
        q: [q_x, q_y, q_z, q_psi],
        r: [r_T, r_Mphi, r_Mtheta, r_Mpsi],
        p: [p_x, p_y, p_z, p_psi],
        u_ref: [T_ref, 0.0, 0.0, 0.0],
    },
    bounds: {
        T: [T_min, T_max],
        Mphi: [-M_max, M_max],
        Mtheta: [-M_max, M_max],
        Mpsi: [-Mpsi_max, Mpsi_max],
        phi: soft [-tilt_max, tilt_max] penalty(c1, c2),
        theta: soft [-tilt_max, tilt_max] penalty(c1, c2),
    },
    }
}

use model::cnmpc_f::*;

fn f(v: &Value) -> f64 {
    v.as_f64().expect("number")
}

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(f).collect()
}

/// The SPEC defaults (Table 1, Table 2, default input box, soft tilt bound).
fn spec_params() -> Params {
    Params {
        g: 9.806,
        m: 0.65,
        Ax: 1e-14,
        Ay: 1e-14,
        Az: 1e-14,
        Ar: 1e-14,
        Jr: 4e-4,
        Ixx: 7.5e-3,
        Iyy: 7.5e-3,
        Izz: 1.3e-2,
        gyro_p: -1.0,
        gyro_q: 1.0,
        ts: 0.05,
        q_x: 15.0,
        q_y: 15.0,
        q_z: 150.0,
        q_psi: 0.0,
        p_x: 15.0,
        p_y: 15.0,
        p_z: 150.0,
        p_psi: 0.0,
        r_T: 0.5,
        r_Mphi: 8.0,
        r_Mtheta: 8.0,
        r_Mpsi: 0.01,
        T_ref: 0.0,
        T_min: 3.18695,
        T_max: 9.56085,
        M_max: 0.295749,
        Mpsi_max: 0.041720,
        tilt_max: 0.2618,
        c1: 1e4,
        c2: 1e4,
    }
}

#[test]
fn cnmpc_f_instances_reach_ipopt_optimum() {
    {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/ocp-examples");
        let path = dir.join("CNMPC-F.json");
        if !path.exists() {
            println!("skipping: {} not found", path.display());
            return;
        }
        let doc: Value =
            serde_json::from_str(&std::fs::read_to_string(&path).expect("read")).expect("parse");
        let m = &doc["model"];
        let pj = &m["params"];
        let (q, pt, r) = (vecf(&m["Q"]), vecf(&m["P"]), vecf(&m["R"]));
        let (u_lb, u_ub, u_ref) = (vecf(&m["u_lb"]), vecf(&m["u_ub"]), vecf(&m["u_ref"]));
        let params = Params {
            g: f(&pj["g"]),
            m: f(&pj["m"]),
            Ax: f(&pj["Ax"]),
            Ay: f(&pj["Ay"]),
            Az: f(&pj["Az"]),
            Ar: f(&pj["Ar"]),
            Jr: f(&pj["Jr"]),
            Ixx: f(&pj["Ixx"]),
            Iyy: f(&pj["Iyy"]),
            Izz: f(&pj["Izz"]),
            gyro_p: f(&pj["gyro_sign_p"]),
            gyro_q: f(&pj["gyro_sign_q"]),
            ts: f(&m["Ts"]),
            ..spec_params()
        };
        let mut data = ocp_data(&params);
        data.q[..3].copy_from_slice(&q[..3]);
        data.p_term[..3].copy_from_slice(&pt[..3]);
        data.q[3] = 0.0;
        data.p_term[3] = 0.0;
        data.r.copy_from_slice(&r);
        data.u_ref.copy_from_slice(&u_ref);
        data.u_lb.copy_from_slice(&u_lb);
        data.u_ub.copy_from_slice(&u_ub);
        data.x_lb = [f(&m["state_bounds"]["lb"]); NSB];
        data.x_ub = [f(&m["state_bounds"]["ub"]); NSB];
        data.soft = [false; NSB];
        data.first_bounded_stage = 1;
        // CNMPC-F is a large-residual problem: Gauss-Newton converges only
        // linearly, and the solver switches to the exact (per-stage
        // convexified) Hessian after `exact_hessian_after` iterations.
        let options = Options {
            max_sqp_iterations: 200,
            ..default_options()
        };
        let mut solver = Solver::boxed_with_data(params, data, options);
        for inst in doc["instances"].as_array().expect("instances") {
            let id = inst["id"].as_u64().unwrap_or(0);
            let mut x0 = [0.0; NX];
            x0.copy_from_slice(&vecf(&inst["x0"]));
            let mut reference = [[0.0; NY]; N + 1];
            for (k, rk) in inst["ref"].as_array().expect("ref").iter().enumerate() {
                let v = vecf(rk);
                reference[k][..3].copy_from_slice(&v[..3]);
            }
            let stage = [[f(&inst["wT"])]; N];
            let j_star = f(&inst["solution"]["cost"]);
            // Initial guess: hover thrust, zero moments.
            solver.reset();
            solver.set_initial_guess(&[[params.m * params.g, 0.0, 0.0, 0.0]; N]);
            let rep = solver.solve(&x0, &reference, &stage);
            assert_eq!(rep.status, Status::Converged, "#{id}: {rep:?}");
            let gap = (rep.cost - j_star) / j_star;
            let mut worst: f64 = 0.0;
            for u in solver.inputs() {
                for i in 0..NU {
                    worst = worst.max(u[i] - u_ub[i]).max(u_lb[i] - u[i]);
                }
            }
            for x in &solver.states()[1..] {
                for (i, &b) in BOUNDED_STATES.iter().enumerate() {
                    worst = worst.max(x[b] - data.x_ub[i]).max(data.x_lb[i] - x[b]);
                }
            }
            println!(
                "CNMPC-F #{id}: J = {:.12}, J* = {j_star:.12}, gap {gap:+.3e}, worst bound violation \
                 {worst:.1e}, {} SQP / {} QP iterations",
                rep.cost, rep.sqp_iterations, rep.qp_iterations
            );
            assert!(gap <= 1e-6, "#{id}: gap {gap:e}");
            assert!(worst <= 1e-8, "#{id}: bound violation {worst:e}");
        }
    }
}

/// The infinity scenario's references (SPEC.md) over the horizon from step t.
fn infinity_reference(t: usize, ts: f64) -> [[f64; NY]; N + 1] {
    let mut reference = [[0.0; NY]; N + 1];
    for (k, r) in reference.iter_mut().enumerate() {
        let tt = (t + k) as f64 * ts;
        *r = [
            4.0 * (2.0 * std::f64::consts::PI * tt / 20.0).sin(),
            2.0 * (4.0 * std::f64::consts::PI * tt / 20.0).sin(),
            4.0,
            0.0,
        ];
    }
    reference
}

/// Trying the unprojected exact Hessian (`Projection::IfIndefinite`) reaches
/// the same solutions as projecting every stage, in fewer SQP iterations, on
/// the infinity closed loop from hover at 4 m.
#[test]
fn unprojected_hessian_saves_iterations() {
    {
        let p = spec_params();
        let mut iterations = [0usize; 2];
        let mut last_inputs = [[[0.0; NU]; N]; 2];
        for (m, projection) in [Projection::Always, Projection::IfIndefinite]
            .into_iter()
            .enumerate()
        {
            let mut solver = Solver::boxed(
                p,
                Options {
                    projection,
                    exact_hessian: true,
                    max_sqp_iterations: 200,
                    ..default_options()
                },
            );
            solver.set_initial_guess(&[[p.m * p.g, 0.0, 0.0, 0.0]; N]);
            let mut x = [0.0; NX];
            x[2] = 4.0;
            for t in 0..60 {
                let rep = solver.solve(&x, &infinity_reference(t, p.ts), &[[0.0]; N]);
                assert_eq!(
                    rep.status,
                    Status::Converged,
                    "{projection:?}, step {t}: {rep:?}"
                );
                iterations[m] += rep.sqp_iterations;
                x = discrete(&x, &solver.inputs()[0], &[0.0], &p);
            }
            last_inputs[m] = *solver.inputs();
        }
        println!(
            "SQP iterations over 60 solves: projected {}, if indefinite {}",
            iterations[0], iterations[1]
        );
        assert!(iterations[1] < iterations[0], "{iterations:?}");
        let mut diff: f64 = 0.0;
        for k in 0..N {
            for i in 0..NU {
                diff = diff.max((last_inputs[0][k][i] - last_inputs[1][k][i]).abs());
            }
        }
        assert!(diff <= 1e-5, "the two closed loops part: {diff:e}");
    }
}

/// The take-off of the infinity scenario (from the ground, tilt bounds
/// active, the yaw free): the full SQP step is rejected at the curved tilt
/// bounds (the Maratos effect); with the second-order correction the solve
/// converges to the KKT tolerances.
#[test]
fn take_off_converges_with_second_order_correction() {
    {
        let p = spec_params();
        let mut solver = Solver::boxed(
            p,
            Options {
                max_sqp_iterations: 400,
                exact_hessian: true,
                ..default_options()
            },
        );
        let rep = solver.solve(&[0.0; NX], &infinity_reference(0, p.ts), &[[0.0]; N]);
        println!("take-off: {rep:?}");
        assert_eq!(rep.status, Status::Converged, "{rep:?}");
        assert!(rep.stationarity <= 1e-8 && rep.complementarity <= 1e-8);
    }
}

#[test]
fn lifted_phase_on_the_take_off() {
    // The lifted phase (`Options::lifted_iterations`) on the take-off, whose
    // hard tilt bounds the QPs meet: the same optimum, at a price in
    // iterations (docs/benchmarks.md), which is why it is off by default.
    let p = spec_params();
    let reference = infinity_reference(0, p.ts);
    let mut reports = Vec::new();
    for lifted in [0, 30] {
        let mut solver = Solver::boxed(
            p,
            Options {
                max_sqp_iterations: 400,
                exact_hessian: true,
                lifted_iterations: lifted,
                ..default_options()
            },
        );
        let rep = solver.solve(&[0.0; NX], &reference, &[[0.0]; N]);
        println!("take-off, lifted_iterations {lifted}: {rep:?}");
        assert_eq!(rep.status, Status::Converged, "{rep:?}");
        let (st, fe, co) = common::kkt_check(&*solver, &[0.0; NX], &reference, &[[0.0]; N], &p);
        assert!(
            st <= 1e-8 && fe <= 1e-8 && co <= 1e-8,
            "KKT {st:e} {fe:e} {co:e}"
        );
        reports.push(rep);
    }
    let (a, b) = (reports[0].cost, reports[1].cost);
    assert!((a - b).abs() <= 1e-9 * a, "{a} vs {b}");
}

/// The two reports of one problem of `twin_solves`.
struct Twin {
    with: SolveReport,
    without: SolveReport,
}

/// `f` summed over the runs' reports: [with, without].
fn twin_sum(runs: &[Twin], f: impl Fn(&SolveReport) -> usize) -> [usize; 2] {
    [
        runs.iter().map(|r| f(&r.with)).sum(),
        runs.iter().map(|r| f(&r.without)).sum(),
    ]
}

/// The infinity scenario's first `steps` closed-loop problems from the
/// ground, flown with `options`; each is also solved by a clone of the
/// solver (the same warm start) with `without`. Every converged solution
/// passes the independent KKT check (`common::kkt_check`) to 1e-8; where both
/// converge they must reach the same optimum.
fn twin_solves(options: Options, without: Options, steps: usize) -> Vec<Twin> {
    let p = spec_params();
    let mut solver = Solver::boxed(p, options);
    let mut x = [0.0; NX];
    let mut out = Vec::with_capacity(steps);
    let stage = [[0.0]; N];
    for t in 0..steps {
        let reference = infinity_reference(t, p.ts);
        let mut twin = solver.clone_boxed();
        twin.set_options(without);
        let b = twin.solve(&x, &reference, &stage);
        let a = solver.solve(&x, &reference, &stage);
        for (s, rep) in [(&solver, &a), (&twin, &b)] {
            if rep.status == Status::Converged {
                let (st, fe, co) = common::kkt_check(&**s, &x, &reference, &stage, &p);
                assert!(
                    st <= 1e-8 && fe <= 1e-8 && co <= 1e-8,
                    "step {t}: KKT {st:e} {fe:e} {co:e}, {rep:?}"
                );
            }
        }
        if a.status == Status::Converged && b.status == Status::Converged {
            assert!(
                (a.cost - b.cost).abs() <= 1e-9 * a.cost.abs(),
                "step {t}: cost {} against {}",
                a.cost,
                b.cost
            );
            let mut diff: f64 = 0.0;
            for k in 0..N {
                for i in 0..NU {
                    diff = diff.max((solver.inputs()[k][i] - twin.inputs()[k][i]).abs());
                }
            }
            assert!(diff <= 1e-4, "step {t}: the plans part by {diff:e}");
        }
        out.push(Twin {
            with: a,
            without: b,
        });
        x = discrete(&x, &solver.inputs()[0], &[0.0], &p);
    }
    out
}

/// The working-set augmentation (`Options::working_set_augmentation`) on the
/// climb of the infinity scenario from the ground, A/B on the same warm
/// starts (`twin_solves`): the same optima, fewer SQP iterations with it
/// (measured: 484 against 757).
#[test]
fn working_set_augmentation_saves_iterations_on_the_climb() {
    {
        let options = Options {
            exact_hessian: true,
            ..default_options()
        };
        assert!(options.working_set_augmentation > 0.0);
        let without = Options {
            working_set_augmentation: 0.0,
            ..options
        };
        let runs = twin_solves(options, without, 40);
        let [with_its, without_its] = twin_sum(&runs, |r| r.sqp_iterations);
        let converged = twin_sum(&runs, |r| usize::from(r.status == Status::Converged));
        let both = runs
            .iter()
            .filter(|r| r.with.status == Status::Converged && r.without.status == Status::Converged)
            .count();
        println!(
            "climb, 40 solves: {with_its} SQP iterations with the augmentation, {without_its} \
             without; converged {} / {}; {both} compared",
            converged[0], converged[1]
        );
        assert!(both >= 20, "{both}");
        // Measured: 37 / 36 converged (the take-off's solves may reach the
        // iteration limit either way; one fewer is allowed).
        assert!(converged[0] + 1 >= converged[1], "{converged:?}");
        assert!(
            4 * with_its <= 3 * without_its,
            "{with_its} against {without_its}"
        );
    }
}

/// The face hot start (`Options::face_hot_start`) on the climb of the
/// infinity scenario, A/B on the same warm starts (`twin_solves`): there
/// about 60 input boxes and 37 tilt rows are active, and the QP is solved
/// on the shifted working set's face without the Gram factor of those
/// members. The same optima where both converge, as many converged solves,
/// and fewer QP iterations with it (each face solution counts one).
#[test]
fn face_hot_start_on_the_climb() {
    {
        let options = default_options();
        assert!(options.face_hot_start);
        let without = Options {
            face_hot_start: false,
            ..options
        };
        let runs = twin_solves(options, without, 40);
        let qp = twin_sum(&runs, |r| r.qp_iterations);
        let converged = twin_sum(&runs, |r| usize::from(r.status == Status::Converged));
        println!(
            "climb, 40 solves: QP iterations with the face hot start {}, dual only {}; \
             converged {} / {}",
            qp[0], qp[1], converged[0], converged[1]
        );
        assert!(converged[0] >= converged[1], "{converged:?}");
        assert!(4 * qp[0] <= 3 * qp[1], "{qp:?}");
    }
}

/// The Levenberg-Marquardt damping (`Options::damping`) at the take-off of
/// the infinity scenario, A/B on the same warm starts (`twin_solves`): fewer
/// solves at the SQP iteration limit with it (measured: 3 against 6), the
/// same optima where both converge.
#[test]
fn damping_takes_the_take_off_off_the_iteration_limit() {
    {
        let options = Options {
            exact_hessian: true,
            ..default_options()
        };
        assert!(options.damping > 0.0);
        let without = Options {
            damping: 0.0,
            ..options
        };
        let runs = twin_solves(options, without, 20);
        let at_limit = twin_sum(&runs, |r| usize::from(r.status == Status::MaxIterations));
        println!(
            "take-off, 20 solves at the iteration limit: {} with the damping, {} without",
            at_limit[0], at_limit[1]
        );
        assert!(at_limit[0] < at_limit[1], "{at_limit:?}");
    }
}

/// The globalisation's iterated second-order corrections and nonmonotone
/// Armijo reference (`Options::second_order_corrections`,
/// `Options::nonmonotone_memory`) against no correction and the monotone
/// test, on the climb of the infinity scenario from the ground, A/B on the
/// same warm starts (`twin_solves`): the same optima where both converge,
/// no more solves at the iteration limit and fewer SQP iterations with them.
/// (Against one correction and the monotone test they no longer save
/// iterations here since the correction includes the outputs' error.)
#[test]
fn iterated_corrections_and_nonmonotone_test_on_the_climb() {
    let options = default_options();
    assert!(options.second_order_corrections > 1 && options.nonmonotone_memory > 1);
    let without = Options {
        second_order_corrections: 0,
        nonmonotone_memory: 1,
        ..options
    };
    let runs = twin_solves(options, without, 40);
    let its = twin_sum(&runs, |r| r.sqp_iterations);
    let at_limit = twin_sum(&runs, |r| usize::from(r.status == Status::MaxIterations));
    println!(
        "climb, 40 solves: SQP iterations {} with, {} without; at the iteration limit {} / {}",
        its[0], its[1], at_limit[0], at_limit[1]
    );
    assert!(at_limit[0] <= at_limit[1], "{at_limit:?}");
    assert!(its[0] < its[1], "{its:?}");
}

/// Anderson acceleration (`Options::anderson_depth`, default 3) on the climb
/// of the infinity scenario against none, A/B on the same warm starts
/// (`twin_solves`): the same optima (KKT to 1e-8) where both converge, and
/// as many converged solves within one.
#[test]
fn anderson_acceleration_reaches_the_same_optima_on_the_climb() {
    let options = default_options();
    assert!(options.anderson_depth > 0);
    let without = Options {
        anderson_depth: 0,
        ..options
    };
    let runs = twin_solves(options, without, 40);
    let both = runs
        .iter()
        .filter(|r| r.with.status == Status::Converged && r.without.status == Status::Converged)
        .count();
    let converged = twin_sum(&runs, |r| usize::from(r.status == Status::Converged));
    let its = twin_sum(&runs, |r| r.sqp_iterations);
    println!(
        "climb, 40 solves: converged {} with Anderson depth 3, {} without; {both} compared; SQP iterations {} / {}",
        converged[0], converged[1], its[0], its[1]
    );
    assert!(both >= 30, "{both}");
    assert!(converged[0] + 1 >= converged[1], "{converged:?}");
}
