//! Terminal outputs of their own count (`terminal: { outputs: [...] }` with
//! `NYE != NY`): the generated terminal Jacobian and second-order term
//! against central finite differences, the solver's optimum against the
//! independent KKT check (`common::kkt_check`) in both Hessians, the same
//! problem with its terminal outputs padded to `NY` (a zero weight) solved
//! alike, `NYE = 0` (no terminal cost), and the terminal reference's API.
#![allow(clippy::needless_range_loop)]

dnmpc_codegen_macro::ocp! {
    /// A pendulum on a cart: its tip's x tracked along the path, the tip,
    /// an energy and the cart's speed at the end.
    name: TipEnd,
    states: [p, theta, v, omega],
    inputs: [F],
    params: [l, g, ts, q_tip, r_f, p_tip, p_e, p_v],
    dynamics: {
        d(p)/dt = v;
        d(theta)/dt = omega;
        d(v)/dt = F;
        d(omega)/dt = -g / l * sin(theta) - F / l * cos(theta);
    },
    discretization: rk4(ts),
    horizon: 20,
    outputs: [tip_x = p + l * sin(theta)],
    terminal: {
        outputs: [tip_x = p + l * sin(theta), tip_y = -l * cos(theta),
                  energy = 0.5 * powi(omega, 2) - g / l * cos(theta), v],
        p: [p_tip, p_tip, p_e, p_v],
    },
    cost: { q: [q_tip], r: [r_f] },
    bounds: { F: [-6.0, 6.0] },
}

dnmpc_codegen_macro::ocp! {
    /// A double integrator with drag, both states tracked, `a` alone at the
    /// end (NYE = 1).
    name: OneAtEnd,
    states: [a, b],
    inputs: [f],
    params: [ts, qa, qb, rf, pa],
    dynamics: { d(a)/dt = b; d(b)/dt = f - 0.3 * b * b; },
    discretization: euler(ts),
    horizon: 15,
    outputs: [a, b],
    terminal: { outputs: [a], p: [pa] },
    cost: { q: [qa, qb], r: [rf] },
    bounds: { f: [-1.0, 1.0] },
}

dnmpc_codegen_macro::ocp! {
    /// `OneAtEnd` with `b` at the end too, weighted 0 (NYE = NY = 2: r_N is
    /// row N of the reference).
    name: BothAtEnd,
    states: [a, b],
    inputs: [f],
    params: [ts, qa, qb, rf, pa],
    dynamics: { d(a)/dt = b; d(b)/dt = f - 0.3 * b * b; },
    discretization: euler(ts),
    horizon: 15,
    outputs: [a, b],
    terminal: { outputs: [a, b], p: [pa, 0.0] },
    cost: { q: [qa, qb], r: [rf] },
    bounds: { f: [-1.0, 1.0] },
}

dnmpc_codegen_macro::ocp! {
    /// `OneAtEnd` without terminal outputs (NYE = 0, no terminal cost).
    name: NoneAtEnd,
    states: [a, b],
    inputs: [f],
    params: [ts, qa, qb, rf],
    dynamics: { d(a)/dt = b; d(b)/dt = f - 0.3 * b * b; },
    discretization: euler(ts),
    horizon: 15,
    outputs: [a, b],
    terminal: { outputs: [] },
    cost: { q: [qa, qb], r: [rf] },
    bounds: { f: [-1.0, 1.0] },
}

mod common;

use dnmpc_solver::Status;
use tip_end as te;

fn tip_params() -> te::Params {
    te::Params {
        l: 0.8,
        g: 9.81,
        ts: 0.05,
        q_tip: 10.0,
        r_f: 0.01,
        p_tip: 50.0,
        p_e: 5.0,
        p_v: 1.0,
    }
}

#[test]
fn sizes_are_the_declarations() {
    assert_eq!((te::NY, te::NYE), (1, 4));
    assert_eq!(
        (one_at_end::NYE, both_at_end::NYE, none_at_end::NYE),
        (1, 2, 0)
    );
    assert_eq!(te::ocp_data(&tip_params()).p_term, [50.0, 50.0, 5.0, 1.0]);
}

#[test]
fn terminal_jacobian_and_hessian_match_finite_differences() {
    let p = tip_params();
    let mut rng = common::Rng::new(11);
    let h = 1e-6;
    for _ in 0..20 {
        let x: [f64; te::NX] = core::array::from_fn(|_| 2.0 * rng.next());
        let wt: [f64; te::NYE] = core::array::from_fn(|_| rng.next());
        let mut jt = [[0.0; te::NX + te::NU]; te::NYE];
        let y = te::terminal_output_jacobian(&x, &p, &mut jt);
        assert_eq!(y, te::terminal_output(&x, &p));
        let mut ht = [[0.0; te::NX + te::NU]; te::NX + te::NU];
        te::terminal_output_hessian(&x, &p, &wt, &mut ht);
        // The weighted gradient sum_i wt_i dy_N,i/dx, for the second-order term.
        let grad = |x: &[f64; te::NX]| -> [f64; te::NX] {
            let mut j = [[0.0; te::NX + te::NU]; te::NYE];
            te::terminal_output_jacobian(x, &p, &mut j);
            core::array::from_fn(|c| (0..te::NYE).map(|i| wt[i] * j[i][c]).sum())
        };
        for c in 0..te::NX {
            let (mut xp, mut xm) = (x, x);
            xp[c] += h;
            xm[c] -= h;
            let (yp, ym) = (te::terminal_output(&xp, &p), te::terminal_output(&xm, &p));
            for i in 0..te::NYE {
                let fd = (yp[i] - ym[i]) / (2.0 * h);
                assert!(
                    (fd - jt[i][c]).abs() < 1e-7,
                    "dyN{i}/dx{c}: {fd} vs {}",
                    jt[i][c]
                );
                assert_eq!(jt[i][te::NX], 0.0, "no input column");
            }
            let (gp, gm) = (grad(&xp), grad(&xm));
            for r in 0..te::NX {
                let fd = (gp[r] - gm[r]) / (2.0 * h);
                assert!(
                    (fd - ht[r][c]).abs() < 1e-6,
                    "d2yN[{r}][{c}]: {fd} vs {}",
                    ht[r][c]
                );
            }
        }
        assert!(ht[te::NX].iter().all(|v| *v == 0.0), "no input row");
    }
}

/// The tip toward x = 0.4 and a terminal state of its own (the tip there,
/// hanging, the energy of rest, the cart at rest): converged and KKT in
/// both Hessians; r_N is the solver's, row N of the reference unused (NaN).
#[test]
fn the_optimum_passes_the_kkt_check_in_both_hessians() {
    let p = tip_params();
    let x0 = [0.0, 0.3, 0.0, 0.0];
    let mut r = [[0.4]; te::N + 1];
    r[te::N] = [f64::NAN];
    let r_n = [0.4, -0.8, -9.81 / 0.8, 0.0];
    for exact in [false, true] {
        let mut o = te::default_options();
        o.exact_hessian = exact;
        o.max_sqp_iterations = 200;
        let mut s = te::Solver::boxed(p, o);
        assert!(s.set_terminal_reference(&r_n));
        assert_eq!(s.terminal_reference(), Some(&r_n));
        let report = s.solve(&x0, &r, &[[]; te::N]);
        assert_eq!(
            report.status,
            Status::Converged,
            "exact {exact}: {report:?}"
        );
        let (stat, feas, comp) = common::kkt_check(&*s, &x0, &r, &[[]; te::N], &p);
        assert!(
            stat < 1e-6 && feas < 1e-9 && comp < 1e-9,
            "exact {exact}: KKT {stat:e} {feas:e} {comp:e}"
        );
        // The terminal reference is the problem's: another one moves the optimum.
        let u = *s.inputs();
        assert!(
            u.iter().any(|f| f[0].abs() < 5.9),
            "not all inputs at their bounds"
        );
        assert!(s.set_terminal_reference(&[0.2, -0.8, -9.81 / 0.8, 0.0]));
        assert_eq!(s.solve(&x0, &r, &[[]; te::N]).status, Status::Converged);
        let moved = s
            .inputs()
            .iter()
            .zip(&u)
            .map(|(a, b)| (a[0] - b[0]).abs())
            .fold(0.0, f64::max);
        assert!(
            moved > 1e-3,
            "exact {exact}: r_N moved the inputs by {moved:e}"
        );
    }
}

#[test]
fn terminal_reference_is_refused_where_row_n_is_it_or_not_finite() {
    let p = tip_params();
    let mut s = te::Solver::boxed(p, te::default_options());
    assert_eq!(
        s.terminal_reference(),
        Some(&[0.0; te::NYE]),
        "zero at set-up"
    );
    assert!(!s.set_terminal_reference(&[0.0, f64::NAN, 0.0, 0.0]));
    assert_eq!(s.terminal_reference(), Some(&[0.0; te::NYE]), "unchanged");
    let b = both_at_end::Solver::boxed(pair_params(), both_at_end::default_options());
    let mut b = b;
    assert!(
        !b.set_terminal_reference(&[1.0, 0.0]),
        "NYE == NY: r_N is row N"
    );
    assert_eq!(b.terminal_reference(), None);
}

fn pair_params() -> both_at_end::Params {
    both_at_end::Params {
        ts: 0.1,
        qa: 1.0,
        qb: 0.1,
        rf: 0.05,
        pa: 20.0,
    }
}

/// `OneAtEnd` (NYE = 1, r_N set apart) and `BothAtEnd` (NYE = NY, `b`
/// weighted 0, r_N row N) state one problem: the same optimum.
#[test]
fn terminal_outputs_apart_solve_as_padded_ones() {
    let pb = pair_params();
    let po = one_at_end::Params {
        ts: pb.ts,
        qa: pb.qa,
        qb: pb.qb,
        rf: pb.rf,
        pa: pb.pa,
    };
    let x0 = [0.0, 0.0];
    let mut r = [[1.0, 0.0]; both_at_end::N + 1];
    r[both_at_end::N] = [1.5, 7.0];
    let mut b = both_at_end::Solver::boxed(pb, both_at_end::default_options());
    let rb = b.solve(&x0, &r, &[[]; both_at_end::N]);
    let mut o = one_at_end::Solver::boxed(po, one_at_end::default_options());
    assert!(o.set_terminal_reference(&[1.5]));
    let ro = o.solve(&x0, &r, &[[]; one_at_end::N]);
    assert_eq!(
        (rb.status, ro.status),
        (Status::Converged, Status::Converged)
    );
    assert!(
        (rb.cost - ro.cost).abs() <= 1e-9 * rb.cost,
        "{} vs {}",
        rb.cost,
        ro.cost
    );
    let du = b
        .inputs()
        .iter()
        .zip(o.inputs())
        .map(|(a, c)| (a[0] - c[0]).abs())
        .fold(0.0, f64::max);
    assert!(du <= 1e-7, "|u_b - u_o| {du:e}");
    let (stat, feas, comp) = common::kkt_check(&*o, &x0, &r, &[[]; one_at_end::N], &po);
    assert!(
        stat < 1e-6 && feas < 1e-9 && comp < 1e-9,
        "KKT {stat:e} {feas:e} {comp:e}"
    );
}

/// No terminal outputs: x_N is not in the cost, so the last input, which
/// moves only x_N, stays at its reference (0) while the others track.
#[test]
fn no_terminal_outputs_leave_the_last_input_at_its_reference() {
    let p = none_at_end::Params {
        ts: 0.1,
        qa: 1.0,
        qb: 0.1,
        rf: 0.05,
    };
    let x0 = [0.0, 0.0];
    let r = [[1.0, 0.0]; none_at_end::N + 1];
    let mut s = none_at_end::Solver::boxed(p, none_at_end::default_options());
    let report = s.solve(&x0, &r, &[[]; none_at_end::N]);
    assert_eq!(report.status, Status::Converged, "{report:?}");
    let u = s.inputs();
    assert!(
        u[none_at_end::N - 1][0].abs() < 1e-9,
        "u_(N-1) = {}",
        u[none_at_end::N - 1][0]
    );
    assert!(u[0][0] > 0.1, "the first input tracks: {}", u[0][0]);
    let (stat, feas, comp) = common::kkt_check(&*s, &x0, &r, &[[]; none_at_end::N], &p);
    assert!(
        stat < 1e-6 && feas < 1e-9 && comp < 1e-9,
        "KKT {stat:e} {feas:e} {comp:e}"
    );
}
