//! Outputs that are expressions (`outputs: [tip_x = ..., ...]`) and a
//! terminal output list of their own (`terminal: { outputs, p }`): the
//! generated Jacobians and second-order terms against central finite
//! differences at random points, and the solver's optimum against an
//! independent KKT check (`common::kkt_check`, through the generated output
//! Jacobians); the same
//! problem with plain state outputs written as expressions reaches the
//! optimum of the state-output solver.
#![allow(clippy::needless_range_loop)]

dnmpc_codegen_macro::ocp! {
    /// A pendulum on a cart whose tip position is tracked; the stage
    /// parameter `w` weights an output of the input.
    name: TipPendulum,
    states: [p, theta, v, omega],
    inputs: [F],
    params: [l, g, ts, q_tip, q_v, r_f, p_tip, p_v],
    stage_params: [w],
    dynamics: {
        d(p)/dt = v;
        d(theta)/dt = omega;
        d(v)/dt = F;
        d(omega)/dt = -g / l * sin(theta) - F / l * cos(theta);
    },
    discretization: rk4(ts),
    horizon: 20,
    outputs: [tip_x = p + l * sin(theta), tip_y = -l * cos(theta), v, push = w * F * F],
    terminal: {
        outputs: [tip_x = p + l * sin(theta), tip_y = -l * cos(theta), v, omega],
        p: [p_tip, p_tip, p_v, p_v],
    },
    cost: { q: [q_tip, q_tip, q_v, q_v], r: [r_f] },
    bounds: { F: [-6.0, 6.0] },
}

dnmpc_codegen_macro::ocp! {
    /// A double integrator tracked through its states.
    name: StateTracked,
    states: [a, b],
    inputs: [f],
    params: [ts, qa, qb, rf],
    dynamics: { d(a)/dt = b; d(b)/dt = f - 0.3 * b * b; },
    discretization: euler(ts),
    horizon: 15,
    outputs: [a, b],
    cost: { q: [qa, qb], r: [rf], p: [qa, qb] },
    bounds: { f: [-1.0, 1.0] },
}

dnmpc_codegen_macro::ocp! {
    /// `StateTracked` with its outputs written as expressions: the solver's
    /// path for outputs that are expressions, on the same problem.
    name: ExprTracked,
    states: [a, b],
    inputs: [f],
    params: [ts, qa, qb, rf],
    dynamics: { d(a)/dt = b; d(b)/dt = f - 0.3 * b * b; },
    discretization: euler(ts),
    horizon: 15,
    outputs: [ya = a, yb = 1.0 * b],
    cost: { q: [qa, qb], r: [rf], p: [qa, qb] },
    bounds: { f: [-1.0, 1.0] },
}

mod common;

use tip_pendulum as tp;

fn params() -> tp::Params {
    tp::Params {
        l: 0.8,
        g: 9.81,
        ts: 0.05,
        q_tip: 10.0,
        q_v: 0.1,
        r_f: 0.01,
        p_tip: 50.0,
        p_v: 1.0,
    }
}

#[test]
fn generated_output_jacobians_and_hessians_match_finite_differences() {
    let p = params();
    let mut rng = common::Rng::new(7);
    let h = 1e-6;
    for _ in 0..20 {
        let x: [f64; tp::NX] = core::array::from_fn(|_| 2.0 * rng.next());
        let u: [f64; tp::NU] = [3.0 * rng.next()];
        let s: [f64; tp::NSP] = [1.0 + rng.next()];
        let wt: [f64; tp::NY] = core::array::from_fn(|_| rng.next());
        let mut jac = [[0.0; tp::NX + tp::NU]; tp::NY];
        let y = tp::output_jacobian(&x, &u, &s, &p, &mut jac);
        assert_eq!(y, tp::output(&x, &u, &s, &p));
        let mut jt = [[0.0; tp::NX + tp::NU]; tp::NY];
        let yt = tp::terminal_output_jacobian(&x, &p, &mut jt);
        assert_eq!(yt, tp::terminal_output(&x, &p));
        let mut hess = [[0.0; tp::NX + tp::NU]; tp::NX + tp::NU];
        tp::output_hessian(&x, &u, &s, &p, &wt, &mut hess);
        let mut ht = [[0.0; tp::NX + tp::NU]; tp::NX + tp::NU];
        tp::terminal_output_hessian(&x, &p, &wt, &mut ht);
        let at = |z: &[f64; tp::NX + tp::NU]| {
            let xz: [f64; tp::NX] = core::array::from_fn(|i| z[i]);
            let uz = [z[tp::NX]];
            (tp::output(&xz, &uz, &s, &p), tp::terminal_output(&xz, &p))
        };
        // Weighted gradients, for the second-order terms.
        let grad = |z: &[f64; tp::NX + tp::NU]| {
            let xz: [f64; tp::NX] = core::array::from_fn(|i| z[i]);
            let uz = [z[tp::NX]];
            let (mut j, mut jn) = (
                [[0.0; tp::NX + tp::NU]; tp::NY],
                [[0.0; tp::NX + tp::NU]; tp::NY],
            );
            tp::output_jacobian(&xz, &uz, &s, &p, &mut j);
            tp::terminal_output_jacobian(&xz, &p, &mut jn);
            let g: [f64; tp::NX + tp::NU] =
                core::array::from_fn(|c| (0..tp::NY).map(|i| wt[i] * j[i][c]).sum());
            let gn: [f64; tp::NX + tp::NU] =
                core::array::from_fn(|c| (0..tp::NY).map(|i| wt[i] * jn[i][c]).sum());
            (g, gn)
        };
        let z: [f64; tp::NX + tp::NU] =
            core::array::from_fn(|i| if i < tp::NX { x[i] } else { u[0] });
        for c in 0..tp::NX + tp::NU {
            let (mut zp, mut zm) = (z, z);
            zp[c] += h;
            zm[c] -= h;
            let ((yp, tp_), (ym, tm)) = (at(&zp), at(&zm));
            let ((gp, gnp), (gm, gnm)) = (grad(&zp), grad(&zm));
            for i in 0..tp::NY {
                let fd = (yp[i] - ym[i]) / (2.0 * h);
                assert!(
                    (fd - jac[i][c]).abs() < 1e-7,
                    "dy{i}/dz{c}: {fd} vs {}",
                    jac[i][c]
                );
                let fdt = (tp_[i] - tm[i]) / (2.0 * h);
                assert!(
                    (fdt - jt[i][c]).abs() < 1e-7,
                    "dyN{i}/dz{c}: {fdt} vs {}",
                    jt[i][c]
                );
            }
            for r in 0..tp::NX + tp::NU {
                let fd = (gp[r] - gm[r]) / (2.0 * h);
                assert!(
                    (fd - hess[r][c]).abs() < 1e-6,
                    "d2y[{r}][{c}]: {fd} vs {}",
                    hess[r][c]
                );
                let fdn = (gnp[r] - gnm[r]) / (2.0 * h);
                assert!(
                    (fdn - ht[r][c]).abs() < 1e-6,
                    "d2yN[{r}][{c}]: {fdn} vs {}",
                    ht[r][c]
                );
            }
        }
    }
}

#[test]
fn the_optimum_passes_the_kkt_check_in_both_hessians() {
    let p = params();
    let x0 = [0.0, 0.3, 0.0, 0.0];
    // Tip at (0.5, -0.8) at rest, no push.
    let r = [[0.5, -0.8, 0.0, 0.0]; tp::N + 1];
    let sp: [[f64; 1]; tp::N] = core::array::from_fn(|k| [0.05 * (1.0 + k as f64 / 10.0)]);
    for exact in [false, true] {
        let mut o = tp::default_options();
        o.exact_hessian = exact;
        o.max_sqp_iterations = 200;
        let mut s = tp::Solver::boxed(p, o);
        let rep = s.solve(&x0, &r, &sp);
        assert_eq!(
            rep.status,
            tp::Status::Converged,
            "exact = {exact}: {rep:?}"
        );
        let (stat, feas, comp) = common::kkt_check(&*s, &x0, &r, &sp, &p);
        assert!(
            stat < 1e-6 && feas < 1e-9 && comp < 1e-9,
            "exact = {exact}: stationarity {stat}, feasibility {feas}, complementarity {comp}"
        );
    }
}

#[test]
fn state_outputs_written_as_expressions_reach_the_same_optimum() {
    let ps = state_tracked::Params {
        ts: 0.1,
        qa: 4.0,
        qb: 0.5,
        rf: 0.2,
    };
    let pe = expr_tracked::Params {
        ts: 0.1,
        qa: 4.0,
        qb: 0.5,
        rf: 0.2,
    };
    const { assert!(state_tracked::SOLVER_BYTES < expr_tracked::SOLVER_BYTES) };
    let mut o = state_tracked::default_options();
    o.max_sqp_iterations = 100;
    let mut a = state_tracked::Solver::boxed(ps, o);
    let mut b = expr_tracked::Solver::boxed(pe, o);
    let reference = [[1.0, 0.0]; 16];
    for x0 in [[0.0, 0.0], [2.0, -0.5], [-1.0, 1.0]] {
        let ra = a.solve(&x0, &reference, &[[]; 15]);
        let rb = b.solve(&x0, &reference, &[[]; 15]);
        assert_eq!(ra.status, state_tracked::Status::Converged);
        assert_eq!(rb.status, expr_tracked::Status::Converged);
        assert!(
            (ra.cost - rb.cost).abs() <= 1e-9 * (1.0 + ra.cost),
            "{} vs {}",
            ra.cost,
            rb.cost
        );
        for k in 0..15 {
            assert!(
                (a.inputs()[k][0] - b.inputs()[k][0]).abs() < 1e-6,
                "stage {k}"
            );
        }
    }
}
