//! The generated condensed QP, solved by the solver's dual active-set method,
//! against Clarabel on random instances: same optimum to 1e-7 relative.
#![allow(clippy::needless_range_loop, clippy::reversed_empty_ranges)]
mod common;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use std::marker::PhantomData;

use common::{nl2, roll_agent, x_agent, z_agent, Ocp, Rng};

dnmpc_codegen_macro::ocp! {
    /// A point mass in the plane kept out of a disc by a nonlinear path
    /// constraint (soft or hard) and under a speed limit from stage 2.
    name: PointMass,
    states: [px, py, vx, vy],
    inputs: [ax, ay],
    params: [ts, xo, yo, ro, big, c1, c2],
    dynamics: { d(px)/dt = vx; d(py)/dt = vy; d(vx)/dt = ax; d(vy)/dt = ay; },
    discretization: euler(ts),
    horizon: 12,
    outputs: [px, py],
    cost: { q: [1.0, 1.0], r: [0.05, 0.05], p: [5.0, 5.0] },
    bounds: { ax: [-2.0, 2.0], ay: [-2.0, 2.0] },
    constraints: {
        keep_out: soft [ro * ro, big] penalty(c1, c2) = powi(px - xo, 2) + powi(py - yo, 2),
        speed: [0.0, 2.0] = vx * vx + vy * vy at 2..=N,
    },
}
dnmpc_codegen_macro::ocp! {
    /// A point mass under a speed-dependent thrust limit (a mixed row of
    /// the inputs and states, from stage 0) and a power limit.
    name: MixedMass,
    states: [px, py, vx, vy],
    inputs: [ax, ay],
    params: [ts, kv, a_max, p_max, c1, c2],
    stage_params: [drag],
    dynamics: { d(px)/dt = vx; d(py)/dt = vy; d(vx)/dt = ax; d(vy)/dt = ay; },
    discretization: euler(ts),
    horizon: 10,
    outputs: [px, py],
    cost: { q: [1.0, 1.0], r: [0.05, 0.05], p: [5.0, 5.0] },
    bounds: { ax: [-2.0, 2.0], ay: [-2.0, 2.0] },
    constraints: {
        thrust: soft [0.0, a_max * a_max] penalty(c1, c2)
            = ax * ax + ay * ay + kv * drag * (vx * vx + vy * vy),
        power: [-p_max, p_max] = ax * vx + ay * vy,
    },
}
dnmpc_codegen_macro::ocp! {
    /// Two integrators pulled beyond the corner (1, 1) of their input set,
    /// with input rows through that corner (each off until a test sets its
    /// bounds; `s` scales every row, as the per-rotor rows' ~3e4).
    name: Corner,
    states: [x1, x2],
    inputs: [u1, u2],
    params: [ts, s],
    dynamics: { d(x1)/dt = u1; d(x2)/dt = u2; },
    discretization: euler(ts),
    horizon: 6,
    outputs: [x1, x2],
    cost: { q: [1.0, 1.0], r: [0.01, 0.01], p: [5.0, 5.0] },
    bounds: { u1: [-1.0, 1.0], u2: [-1.0, 1.0] },
    constraints: {
        sum: off [-2.0 * s, 2.0 * s] = s * (u1 + u2),
        sum_again: off [-2.0 * s, 2.0 * s] = s * (u1 + u2),
        diag1: off [-3.0 * s, 3.0 * s] = s * (2.0 * u1 + u2),
        diag2: off [-3.0 * s, 3.0 * s] = s * (u1 + 2.0 * u2),
    },
}
use dnmpc_solver::{FlatQp, Mode, OcpData, Options, Status};

/// A condensed QP copied out of a solver (model independent).
struct Qp {
    h: Vec<Vec<f64>>,
    g: Vec<f64>,
    du_lb: Vec<f64>,
    du_ub: Vec<f64>,
    rows: Vec<Vec<f64>>,
    row_lb: Vec<f64>,
    row_ub: Vec<f64>,
    enabled: Vec<bool>,
    soft: Vec<bool>,
    c1: Vec<f64>,
    c2: Vec<f64>,
    objective: f64,
    du: Vec<f64>,
}

/// The condensed QP of a solver, copied out.
fn copy_qp(q: FlatQp<'_>) -> Qp {
    let nv = q.nv.max(1);
    Qp {
        h: q.h.chunks(nv).take(q.nv).map(|r| r.to_vec()).collect(),
        g: q.g.to_vec(),
        du_lb: q.du_lb.to_vec(),
        du_ub: q.du_ub.to_vec(),
        rows: q.rows.chunks(nv).take(q.nr).map(|r| r.to_vec()).collect(),
        row_lb: q.row_lb.to_vec(),
        row_ub: q.row_ub.to_vec(),
        enabled: q.row_enabled.to_vec(),
        soft: q.row_soft.to_vec(),
        c1: q.slack_l1.to_vec(),
        c2: q.slack_l2.to_vec(),
        objective: q.objective,
        du: q.du.to_vec(),
    }
}

/// Dense column-major data to CSC; `upper` keeps only the upper triangle.
fn csc(m: usize, n: usize, a: &dyn Fn(usize, usize) -> f64, upper: bool) -> CscMatrix<f64> {
    let mut colptr = vec![0];
    let mut rowval = vec![];
    let mut nzval = vec![];
    for j in 0..n {
        for i in 0..m {
            if upper && i > j {
                continue;
            }
            let v = a(i, j);
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// Solve the QP with Clarabel: Some(objective) or None if infeasible.
fn clarabel_solve(qp: &Qp) -> Option<(f64, Vec<f64>)> {
    let nv = qp.g.len();
    let slack_rows: Vec<usize> = (0..qp.soft.len()).filter(|&r| qp.soft[r]).collect();
    let ns = slack_rows.len();
    let n = nv + ns;
    // Objective 1/2 z' P z + q' z, z = (du, s).
    let pm = |i: usize, j: usize| -> f64 {
        if i < nv && j < nv {
            qp.h[i][j]
        } else if i == j {
            2.0 * qp.c2[slack_rows[i - nv]]
        } else {
            0.0
        }
    };
    let p = csc(n, n, &pm, true);
    let mut q = qp.g.clone();
    for &r in &slack_rows {
        q.push(qp.c1[r]);
    }
    // Constraints A z + s = b, s >= 0, one row per finite one-sided bound.
    let mut arows: Vec<Vec<f64>> = vec![];
    let mut b = vec![];
    for v in 0..nv {
        if qp.du_ub[v].is_finite() {
            let mut row = vec![0.0; n];
            row[v] = 1.0;
            arows.push(row);
            b.push(qp.du_ub[v]);
        }
        if qp.du_lb[v].is_finite() {
            let mut row = vec![0.0; n];
            row[v] = -1.0;
            arows.push(row);
            b.push(-qp.du_lb[v]);
        }
    }
    for r in 0..qp.rows.len() {
        if !qp.enabled[r] {
            continue;
        }
        let si = slack_rows.iter().position(|&x| x == r);
        for (sign, bound) in [(1.0, qp.row_ub[r]), (-1.0, -qp.row_lb[r])] {
            if !bound.is_finite() {
                continue;
            }
            let mut row: Vec<f64> = qp.rows[r].iter().map(|c| sign * c).collect();
            row.resize(n, 0.0);
            if let Some(si) = si {
                row[nv + si] = -1.0;
            }
            arows.push(row);
            b.push(bound);
        }
        if let Some(si) = si {
            let mut row = vec![0.0; n];
            row[nv + si] = -1.0;
            arows.push(row);
            b.push(0.0);
        }
    }
    let m = arows.len();
    let am = |i: usize, j: usize| arows[i][j];
    let a = csc(m, n, &am, false);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .max_iter(400)
        .build()
        .expect("settings");
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &[NonnegativeConeT(m)], settings);
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            Some((solver.solution.obj_val, solver.solution.x[..nv].to_vec()))
        }
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => None,
        s => panic!("Clarabel status {s:?}"),
    }
}

/// Compare one QP; returns whether it was feasible.
fn compare(label: &str, qp: &Qp, ours_infeasible: bool) -> bool {
    let cl = clarabel_solve(qp);
    match cl {
        None => {
            assert!(ours_infeasible, "{label}: Clarabel infeasible, ours not");
            false
        }
        Some((obj, du)) => {
            assert!(
                !ours_infeasible,
                "{label}: ours infeasible, Clarabel solved"
            );
            let gap = (qp.objective - obj).abs() / obj.abs().max(1.0);
            let dmax = qp
                .du
                .iter()
                .zip(&du)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                gap <= 1e-7,
                "{label}: objective {} vs Clarabel {} (rel {gap:e}), max |du diff| {dmax:e}",
                qp.objective,
                obj
            );
            true
        }
    }
}

/// Instance data of a random QP: OCP data, initial state, reference, stage parameters.
type Instance<
    const NU: usize,
    const NY: usize,
    const NSB: usize,
    const NIC: usize,
    const NX: usize,
    const NSP: usize,
    const N: usize,
    const N1: usize,
> = (
    OcpData<NU, NY, NSB, NIC>,
    [f64; NX],
    [[f64; NY]; N1],
    [[f64; NSP]; N],
);

/// `count` random condensed QPs of the solver `S`, each linearised at a
/// random initial guess (one real-time SQP iteration from `make`'s data),
/// solved by the dual active-set method and compared with Clarabel.
fn random_qps<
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
    solver: PhantomData<S>,
    name: &str,
    seed: u64,
    count: usize,
    make: impl FnMut(&mut Rng) -> Instance<NU, NY, NSB, NIC, NX, NSP, N, N1>,
) where
    S::Params: Default,
{
    random_qps_with(solver, S::Params::default(), name, seed, count, make)
}

/// [`random_qps`] with the set-up parameters `params`.
fn random_qps_with<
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
    _solver: PhantomData<S>,
    params: S::Params,
    name: &str,
    seed: u64,
    count: usize,
    mut make: impl FnMut(&mut Rng) -> Instance<NU, NY, NSB, NIC, NX, NSP, N, N1>,
) {
    let mut rng = Rng::new(seed);
    let mut feasible = 0;
    let mut active = 0;
    for inst in 0..count {
        let (data, x0, reference, stage) = make(&mut rng);
        let options = Options {
            mode: Mode::RealTime,
            ..S::default_options()
        };
        let mut s = S::boxed_with_data(params, data, options);
        s.set_initial_guess(&random_guess(&mut rng, &data.u_lb, &data.u_ub));
        let rep = s.solve(&x0, &reference, &stage);
        assert!(
            matches!(
                rep.status,
                Status::Converged | Status::MaxIterations | Status::Infeasible
            ),
            "{rep:?}"
        );
        let qp = copy_qp(s.condensed_qp_flat());
        if compare(
            &format!("{name} #{inst}"),
            &qp,
            rep.status == Status::Infeasible,
        ) {
            feasible += 1;
            active += usize::from(s.working_set_size() > 0);
        }
    }
    println!("{name}: {feasible}/{count} feasible QPs matched Clarabel, {active} with active constraints");
    assert!(feasible > 0);
}

#[test]
fn z_agent_qp_matches_clarabel() {
    {
        use z_agent::*;
        random_qps(
            PhantomData::<z_agent::Solver>,
            "Z",
            11,
            30,
            |rng: &mut Rng| {
                let mut d = ocp_data(&Params::default());
                d.q[0] = rng.uniform(1.0, 100.0);
                d.p_term[0] = rng.uniform(1.0, 100.0);
                d.r[0] = rng.uniform(0.01, 1.0);
                let x0 = [rng.uniform(0.0, 8.0), rng.uniform(-3.0, 3.0)];
                let mut r = [[0.0]; N + 1];
                let level = rng.uniform(0.0, 8.0);
                for (k, rk) in r.iter_mut().enumerate() {
                    rk[0] = level + rng.uniform(-1.0, 1.0) * (k as f64 * 0.1).sin();
                }
                (d, x0, r, [[]; N])
            },
        );
    }
}

#[test]
fn x_agent_qp_matches_clarabel() {
    {
        use x_agent::*;
        random_qps(
            PhantomData::<x_agent::Solver>,
            "X",
            12,
            30,
            |rng: &mut Rng| {
                let d = ocp_data(&Params::default());
                let x0 = [rng.uniform(-3.0, 3.0), rng.uniform(-2.0, 2.0)];
                let mut r = [[0.0]; N + 1];
                let level = rng.uniform(-6.0, 6.0);
                for rk in r.iter_mut() {
                    rk[0] = level;
                }
                let mut sp = [[0.0]; N];
                for t in sp.iter_mut() {
                    t[0] = rng.uniform(4.0, 9.0);
                }
                (d, x0, r, sp)
            },
        );
    }
}

#[test]
fn roll_agent_qp_matches_clarabel() {
    {
        use roll_agent::*;
        random_qps(
            PhantomData::<roll_agent::Solver>,
            "roll soft",
            13,
            30,
            |rng: &mut Rng| {
                let mut d = ocp_data(&Params::default());
                d.soft_l1[0] = rng.uniform(10.0, 1e4);
                d.soft_l2[0] = rng.uniform(10.0, 1e4);
                let x0 = [rng.uniform(-0.25, 0.25), rng.uniform(-1.0, 1.0)];
                let mut r = [[0.0]; N + 1];
                let level = rng.uniform(-0.6, 0.6);
                for rk in r.iter_mut() {
                    rk[0] = level;
                }
                (d, x0, r, [[]; N])
            },
        );
        random_qps(
            PhantomData::<roll_agent::Solver>,
            "roll hard",
            14,
            30,
            |rng: &mut Rng| {
                let mut d = ocp_data(&Params::default());
                d.soft = [false];
                d.first_bounded_stage = 1 + rng.below(2);
                let x0 = [rng.uniform(-0.25, 0.25), rng.uniform(-1.5, 1.5)];
                let mut r = [[0.0]; N + 1];
                let level = rng.uniform(-0.6, 0.6);
                for rk in r.iter_mut() {
                    rk[0] = level;
                }
                (d, x0, r, [[]; N])
            },
        );
    }
}

#[test]
fn nl2_qp_matches_clarabel() {
    {
        use nl2::*;
        random_qps(
            PhantomData::<nl2::Solver>,
            "nl2",
            15,
            30,
            |rng: &mut Rng| {
                let d = ocp_data(&Params::default());
                let x0 = [rng.uniform(-1.0, 1.0), rng.uniform(-1.2, 1.2)];
                let mut r = [[0.0]; N + 1];
                let level = rng.uniform(-2.0, 2.0);
                for rk in r.iter_mut() {
                    rk[0] = level;
                }
                (d, x0, r, [[]; N])
            },
        );
    }
}

#[test]
fn path_constraint_qp_matches_clarabel() {
    use point_mass::*;
    let params = Params {
        ts: 0.1,
        xo: 1.0,
        yo: 0.0,
        ro: 0.5,
        big: 100.0,
        c1: 10.0,
        c2: 100.0,
    };
    // The hard disc further out: a random initial guess that drives the
    // mass into it leaves no feasible QP.
    let far = Params { xo: 2.2, ..params };
    for (label, seed, soft, params) in [
        ("disc soft", 16, true, params),
        ("disc hard", 17, false, far),
    ] {
        random_qps_with(
            PhantomData::<point_mass::Solver>,
            params,
            label,
            seed,
            30,
            |rng: &mut Rng| {
                let mut d = ocp_data(&params);
                d.soft[0] = soft;
                let x0 = [
                    rng.uniform(-0.5, 0.2),
                    rng.uniform(-0.3, 0.3),
                    rng.uniform(0.0, 1.0),
                    0.0,
                ];
                (d, x0, [[2.0, rng.uniform(-0.2, 0.2)]; N + 1], [[]; N])
            },
        );
    }
}

#[test]
fn mixed_constraint_qp_matches_clarabel() {
    use mixed_mass::*;
    let params = Params {
        ts: 0.1,
        kv: 0.5,
        a_max: 1.2,
        p_max: 1.5,
        c1: 10.0,
        c2: 100.0,
    };
    for (label, seed, soft) in [("mixed soft", 18, true), ("mixed hard", 19, false)] {
        random_qps_with(
            PhantomData::<mixed_mass::Solver>,
            params,
            label,
            seed,
            30,
            |rng: &mut Rng| {
                let mut d = ocp_data(&params);
                d.soft[0] = soft;
                let x0 = [0.0, 0.0, rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)];
                let stage = core::array::from_fn(|_| [rng.uniform(0.5, 1.5)]);
                (d, x0, [[2.0, rng.uniform(-1.0, 1.0)]; N + 1], stage)
            },
        );
    }
}

/// A linear model (`dnmpc_solver::linear_path`) takes the QP's full step
/// without a line search: from a random guess, one SQP iteration reaches the
/// optimum. Checked against Clarabel twice: the converged inputs are the
/// guess plus Clarabel's step on the first QP, and the QP linearised at them
/// has Clarabel's step 0 (nothing left to gain).
fn linear_one_qp<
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
    _solver: PhantomData<S>,
    name: &str,
    seed: u64,
    count: usize,
    mut make: impl FnMut(&mut Rng) -> Instance<NU, NY, NSB, NIC, NX, NSP, N, N1>,
) where
    S::Params: Default,
{
    let mut rng = Rng::new(seed);
    let mut active = 0;
    for inst in 0..count {
        let (data, x0, reference, stage) = make(&mut rng);
        let mut s = S::boxed_with_data(S::Params::default(), data, S::default_options());
        let guess = random_guess(&mut rng, &data.u_lb, &data.u_ub);
        s.set_initial_guess(&guess);
        let rep = s.solve(&x0, &reference, &stage);
        assert_eq!(rep.status, Status::Converged, "{name} #{inst}: {rep:?}");
        assert_eq!(rep.sqp_iterations, 1, "{name} #{inst}: {rep:?}");
        active += usize::from(s.working_set_size() > 0);
        let first = copy_qp(s.condensed_qp_flat());
        let (_, du) = clarabel_solve(&first).expect("a feasible QP");
        let u = *s.inputs();
        for k in 0..N {
            for i in 0..NU {
                let want = guess[k][i] + du[k * NU + i];
                assert!(
                    (u[k][i] - want).abs() <= 1e-6 * (1.0 + want.abs()),
                    "{name} #{inst}: u[{k}][{i}] = {} against the guess plus Clarabel's step {want}",
                    u[k][i]
                );
            }
        }
        s.set_initial_guess(&u);
        let again = s.solve(&x0, &reference, &stage);
        assert_eq!(again.status, Status::Converged, "{name} #{inst}: {again:?}");
        assert!((again.cost - rep.cost).abs() <= 1e-9 * (1.0 + rep.cost.abs()));
        let (_, du) = clarabel_solve(&copy_qp(s.condensed_qp_flat())).expect("a feasible QP");
        let dmax = du.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        let umax = u.iter().flatten().fold(1.0f64, |m, v| m.max(v.abs()));
        assert!(
            dmax <= 1e-6 * umax,
            "{name} #{inst}: Clarabel's step at the solution {dmax:e}"
        );
    }
    println!("{name}: {count} one-QP solves at the optimum, {active} with active constraints");
    assert!(active > 0, "{name}: no instance with an active constraint");
}

#[test]
fn linear_models_take_the_full_step_to_the_optimum() {
    use dnmpc_solver::{linear_path, Model};
    {
        use z_agent::*;
        linear_one_qp(
            PhantomData::<z_agent::Solver>,
            "Z one QP",
            21,
            20,
            |rng: &mut Rng| {
                let d = ocp_data(&Params::default());
                let x0 = [rng.uniform(0.0, 8.0), rng.uniform(-3.0, 3.0)];
                (d, x0, [[rng.uniform(0.0, 8.0)]; N + 1], [[]; N])
            },
        );
    }
    {
        use roll_agent::*;
        linear_one_qp(
            PhantomData::<roll_agent::Solver>,
            "roll one QP",
            22,
            20,
            |rng: &mut Rng| {
                let d = ocp_data(&Params::default());
                let x0 = [rng.uniform(-0.25, 0.25), rng.uniform(-1.0, 1.0)];
                (d, x0, [[rng.uniform(-0.6, 0.6)]; N + 1], [[]; N])
            },
        );
    }
    // The classification: the generated Z agent is linear, the X agent
    // (sin(theta) T) is not, so it keeps the line search.
    type Z = dnmpc_generated::z_agent::Problem;
    type X = dnmpc_generated::x_agent::Problem;
    assert!(linear_path(
        <Z as Model<2, 1, 1, 1, 0, 0, 3>>::A_CONSTANT,
        <Z as Model<2, 1, 1, 1, 0, 0, 3>>::B_CONSTANT,
        <Z as Model<2, 1, 1, 1, 0, 0, 3>>::STATE_OUTPUTS,
        <Z as Model<2, 1, 1, 1, 0, 0, 3>>::PLAIN_BOUNDS,
    ));
    assert!(!linear_path(
        <X as Model<2, 1, 1, 2, 0, 0, 3>>::A_CONSTANT,
        <X as Model<2, 1, 1, 2, 0, 0, 3>>::B_CONSTANT,
        <X as Model<2, 1, 1, 2, 0, 0, 3>>::STATE_OUTPUTS,
        <X as Model<2, 1, 1, 2, 0, 0, 3>>::PLAIN_BOUNDS,
    ));
}

/// Degenerate working sets at the corner (1, 1) of `Corner`'s input set, each
/// once cold (one QP from u = 0, against Clarabel) and in a converged
/// closed loop of warm-started solves (the shifted degenerate working set
/// as hot start): the solution is the corner at every stage, reached in few
/// QP iterations, with the KKT conditions met.
fn corner_case(label: &str, rows: &[usize], wide_box: bool, s: f64) {
    use corner::*;
    let params = Params { ts: 0.1, s };
    let mut d = ocp_data(&params);
    for &j in rows {
        let c = if j < 2 { 2.0 } else { 3.0 };
        d.ic_lb[j] = -c * s;
        d.ic_ub[j] = c * s;
    }
    if wide_box {
        d.u_lb = [-5.0; NU];
        d.u_ub = [5.0; NU];
    }
    let reference = [[10.0, 10.0]; N + 1];
    // One QP from u = 0 (real-time mode), against Clarabel.
    let rt = Options {
        mode: Mode::RealTime,
        ..default_options()
    };
    let mut q = Solver::boxed_with_data(params, d, rt);
    let rep = q.solve(&[0.0, 0.0], &reference, &[[]; N]);
    assert_ne!(rep.status, Status::Infeasible, "{label}: {rep:?}");
    assert!(rep.qp_iterations <= 3 * N * NU, "{label}: {rep:?}");
    let qp = copy_qp(q.condensed_qp_flat());
    assert!(compare(label, &qp, false));
    // Converged, warm-started solves along a closed loop.
    let mut sv = Solver::boxed_with_data(params, d, default_options());
    let mut x = [0.0, 0.0];
    for step in 0..5 {
        let rep = sv.solve(&x, &reference, &[[]; N]);
        assert_eq!(
            rep.status,
            Status::Converged,
            "{label} step {step}: {rep:?}"
        );
        assert!(
            rep.qp_iterations <= 3 * N * NU,
            "{label} step {step}: {rep:?}"
        );
        assert!(
            rep.stationarity <= 1e-8 * s.max(1.0)
                && rep.primal_feasibility <= 1e-8 * s.max(1.0)
                && rep.complementarity <= 1e-8 * s.max(1.0),
            "{label} step {step}: {rep:?}"
        );
        for (k, u) in sv.inputs().iter().enumerate() {
            assert!(
                (u[0] - 1.0).abs() <= 1e-9 && (u[1] - 1.0).abs() <= 1e-9,
                "{label} step {step}: u_{k} = {u:?}, not the corner"
            );
        }
        x = [x[0] + params.ts * 1.0, x[1] + params.ts * 1.0];
    }
}

#[test]
fn box_and_row_active_together_at_a_corner() {
    // u1 <= 1, u2 <= 1 and u1 + u2 <= 2: three constraints through (1, 1)
    for s in [1.0, 3e4] {
        corner_case(&format!("box and row, s = {s}"), &[0], false, s);
    }
}

#[test]
fn three_rows_through_one_vertex() {
    // u1 + u2 <= 2, 2 u1 + u2 <= 3, u1 + 2 u2 <= 3 (the box far away), and
    // with the box at (1, 1) too: five constraints through one vertex.
    for s in [1.0, 3e4] {
        corner_case(&format!("three rows, s = {s}"), &[0, 2, 3], true, s);
        corner_case(
            &format!("three rows and box, s = {s}"),
            &[0, 2, 3],
            false,
            s,
        );
    }
}

#[test]
fn duplicated_row() {
    // u1 + u2 <= 2 twice (the box far away), then with the box at (1, 1).
    for s in [1.0, 3e4] {
        corner_case(&format!("duplicated row, s = {s}"), &[0, 1], true, s);
        corner_case(
            &format!("duplicated row and box, s = {s}"),
            &[0, 1],
            false,
            s,
        );
    }
}

/// Inputs drawn uniformly within the input box, stage by stage.
fn random_guess<const NU: usize, const N: usize>(
    rng: &mut Rng,
    lb: &[f64; NU],
    ub: &[f64; NU],
) -> [[f64; NU]; N] {
    let mut guess = [[0.0; NU]; N];
    for g in guess.iter_mut() {
        for i in 0..NU {
            g[i] = rng.uniform(lb[i], ub[i]);
        }
    }
    guess
}
