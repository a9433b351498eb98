//! Per-stage weights (`stage_weights: true`): set for one stage at run time
//! without re-creating the solver; the optimum then passes the independent
//! KKT check (`common::kkt_check`, with the stage's weights); left at the
//! data's weights the solver reaches the optimum of the same problem
//! declared without them (there on the constant-A path); the linear path
//! recomputes its Hessian when a stage's weight changes.
#![allow(clippy::needless_range_loop)]
mod common;

dnmpc_codegen_macro::ocp! {
    /// A mass pushed by the square of its input (A constant, B varying).
    name: SquarePush,
    states: [s, v],
    inputs: [f],
    params: [ts],
    dynamics: { d(s)/dt = v; d(v)/dt = f * f - 0.5; },
    discretization: euler(ts),
    horizon: 20,
    outputs: [s],
    cost: { q: [1.0], r: [0.1], p: [10.0], u_ref: [0.7] },
    bounds: { f: [0.0, 2.0] },
}

dnmpc_codegen_macro::ocp! {
    /// `SquarePush` with per-stage weights.
    name: SquarePushStaged,
    states: [s, v],
    inputs: [f],
    params: [ts],
    dynamics: { d(s)/dt = v; d(v)/dt = f * f - 0.5; },
    discretization: euler(ts),
    horizon: 20,
    outputs: [s],
    cost: { q: [1.0], r: [0.1], p: [10.0], u_ref: [0.7] },
    stage_weights: true,
    bounds: { f: [0.0, 2.0] },
}

dnmpc_codegen_macro::ocp! {
    /// A double integrator with per-stage weights (the linear path).
    name: LinearStaged,
    states: [s, v],
    inputs: [f],
    params: [ts],
    dynamics: { d(s)/dt = v; d(v)/dt = f; },
    discretization: euler(ts),
    horizon: 20,
    outputs: [s, v],
    cost: { q: [1.0, 0.1], r: [0.1], p: [10.0, 1.0] },
    stage_weights: true,
    bounds: { f: [-1.0, 1.0] },
}

const X0: [f64; 2] = [0.0, 0.0];

#[test]
fn the_data_weights_at_every_stage_give_the_optimum_without_stage_weights() {
    let o = square_push::default_options();
    let mut a = square_push::Solver::boxed(square_push::Params { ts: 0.1 }, o);
    let mut b = square_push_staged::Solver::boxed(square_push_staged::Params { ts: 0.1 }, o);
    // The per-stage weights in place of the constant-A path's tables.
    const { assert!(square_push::SOLVER_BYTES != square_push_staged::SOLVER_BYTES) };
    let reference = [[2.0]; 21];
    let ra = a.solve(&X0, &reference, &[[]; 20]);
    let rb = b.solve(&X0, &reference, &[[]; 20]);
    assert_eq!(ra.status, square_push::Status::Converged);
    assert_eq!(rb.status, square_push_staged::Status::Converged);
    assert!(
        (ra.cost - rb.cost).abs() <= 1e-9 * ra.cost,
        "{} vs {}",
        ra.cost,
        rb.cost
    );
    for k in 0..20 {
        assert!(
            (a.inputs()[k][0] - b.inputs()[k][0]).abs() < 1e-6,
            "stage {k}"
        );
    }
}

#[test]
fn one_stage_weighted_at_run_time_passes_the_kkt_check() {
    let p = square_push_staged::Params { ts: 0.1 };
    let mut o = square_push_staged::default_options();
    o.max_sqp_iterations = 100;
    let mut s = square_push_staged::Solver::boxed(p, o);
    let reference = [[2.0]; 21];
    let uniform = s.solve(&X0, &reference, &[[]; 20]);
    assert_eq!(uniform.status, square_push_staged::Status::Converged);
    let err10 = (s.states()[10][0] - 2.0).abs();
    // Stage 10's output weighted 200 times, stage 3's input reference moved.
    assert!(s.set_stage_weights(10, &[200.0], &[0.1], &[0.7]));
    assert!(s.set_stage_weights(3, &[1.0], &[0.5], &[1.5]));
    assert_eq!(s.stage_weights(10), Some(([200.0], [0.1], [0.7])));
    assert_eq!(s.stage_weights(3), Some(([1.0], [0.5], [1.5])));
    assert_eq!(s.stage_weights(20).map(|w| w.0), Some([10.0]));
    // Refused: beyond the horizon, a negative weight.
    assert!(!s.set_stage_weights(21, &[1.0], &[0.1], &[0.0]));
    assert!(!s.set_stage_weights(4, &[-1.0], &[0.1], &[0.0]));
    let rep = s.solve(&X0, &reference, &[[]; 20]);
    assert_eq!(rep.status, square_push_staged::Status::Converged, "{rep:?}");
    let (stat, feas, comp) = common::kkt_check(&*s, &X0, &reference, &[[]; 20], &p);
    assert!(
        stat < 1e-6 && feas < 1e-9 && comp < 1e-9,
        "{stat} {feas} {comp}"
    );
    let weighted10 = (s.states()[10][0] - 2.0).abs();
    assert!(
        weighted10 < 0.8 * err10,
        "stage 10 error {weighted10} vs {err10} uniform"
    );
    // set_data puts every stage back to the data's weights.
    s.set_data(square_push_staged::ocp_data(&p));
    assert_eq!(s.stage_weights(10), Some(([1.0], [0.1], [0.7])));
    let again = s.solve(&X0, &reference, &[[]; 20]);
    assert!((again.cost - uniform.cost).abs() <= 1e-9 * uniform.cost);
}

#[test]
fn the_linear_path_follows_a_stage_weight() {
    let p = linear_staged::Params { ts: 0.1 };
    let mut s = linear_staged::Solver::boxed(p, linear_staged::default_options());
    let reference = [[1.0, 0.0]; 21];
    let before = s.solve(&X0, &reference, &[[]; 20]);
    assert_eq!(before.status, linear_staged::Status::Converged);
    for k in 5..=20 {
        assert!(s.set_stage_weights(k, &[50.0, 0.1], &[0.1], &[0.0]));
    }
    let rep = s.solve(&X0, &reference, &[[]; 20]);
    assert_eq!(rep.status, linear_staged::Status::Converged, "{rep:?}");
    let (stat, feas, comp) = common::kkt_check(&*s, &X0, &reference, &[[]; 20], &p);
    assert!(
        stat < 1e-6 && feas < 1e-9 && comp < 1e-9,
        "{stat} {feas} {comp}"
    );
    assert!(rep.cost > before.cost);
}
