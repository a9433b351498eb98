//! Converged NLP solutions of the hand-written models satisfy the KKT
//! conditions (checked independently, by an adjoint recursion over the model's
//! own Jacobians), closed-loop runs converge at every step, warm start reduces
//! the QP iterations, and failures are statuses, never panics.
#![allow(clippy::needless_range_loop, clippy::reversed_empty_ranges)]
#[macro_use]
mod common;

use common::{nl2, roll_agent, x_agent, z_agent, Ocp};
use dnmpc_solver::Status;

/// Closed loop on the model itself: `steps` warm-started solves of
/// `solver`, each converged and KKT-checked; returns the total QP iterations
/// (`.0`), the total SQP iterations and the final state.
fn closed_loop<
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
    solver: &mut S,
    x0: [f64; NX],
    refn: impl Fn(usize) -> [f64; NY],
    stagefn: impl Fn(usize) -> [f64; NSP],
    steps: usize,
) -> (usize, usize, [f64; NX])
where
    S::Params: Default,
{
    let params = S::Params::default();
    let mut x = x0;
    let mut qp = 0;
    let mut sqp = 0;
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    for t in 0..steps {
        let mut reference = [[0.0; NY]; N1];
        let mut stage = [[0.0; NSP]; N];
        for k in 0..=N {
            reference[k] = refn(t + k);
        }
        for k in 0..N {
            stage[k] = stagefn(t + k);
        }
        let rep = solver.solve(&x, &reference, &stage);
        assert_eq!(rep.status, Status::Converged, "step {t}: {rep:?}");
        let (st, fe, co) = common::kkt_check(solver, &x, &reference, &stage, &params);
        assert!(
            st <= 1e-8 && fe <= 1e-8 && co <= 1e-8,
            "step {t}: KKT {st:e} {fe:e} {co:e}, {rep:?}"
        );
        worst = (worst.0.max(st), worst.1.max(fe), worst.2.max(co));
        qp += rep.qp_iterations;
        sqp += rep.sqp_iterations;
        x = S::discrete(&x, &solver.inputs()[0], &stage[0], &params);
    }
    println!(
        "{}: {steps} steps, {sqp} SQP / {qp} QP iterations, worst KKT (independent) {:.1e} {:.1e} {:.1e}",
        S::NAME,
        worst.0,
        worst.1,
        worst.2
    );
    (qp, sqp, x)
}

fn opts(warm: bool) -> z_agent::Options {
    z_agent::Options {
        warm_start: warm,
        ..z_agent::default_options()
    }
}

#[test]
fn z_agent_closed_loop_kkt() {
    {
        let d = z_agent::ocp_data(&z_agent::Params::default());
        let warm = closed_loop(
            &mut *z_agent::Solver::boxed_with_data(z_agent::Params::default(), d, opts(true)),
            [0.0, 0.0],
            |t: usize| [if t < 60 { 4.0 } else { 1.0 }],
            |_t| [],
            120,
        )
        .0;
        let cold = closed_loop(
            &mut *z_agent::Solver::boxed_with_data(z_agent::Params::default(), d, opts(false)),
            [0.0, 0.0],
            |t: usize| [if t < 60 { 4.0 } else { 1.0 }],
            |_t| [],
            120,
        )
        .0;
        println!("Z: QP iterations warm {warm}, cold {cold}");
        assert!(warm < cold);
    }
}

/// The primal-dual active-set hot start on the input box
/// (`Options::face_hot_start`): the Z agent's climb from the ground at full
/// thrust, where the shifted working set leaves few inputs free. Every
/// solve of both loops passes the independent KKT check, both end in the
/// same state, and the face steps take fewer QP iterations than the dual
/// iterations alone.
#[test]
fn z_agent_face_hot_start_closed_loop_kkt() {
    {
        let d = z_agent::ocp_data(&z_agent::Params::default());
        let o = |face: bool| z_agent::Options {
            face_hot_start: face,
            ..z_agent::default_options()
        };
        let r = |t: usize| [if t < 60 { 4.0 } else { 1.0 }];
        let (face, _, x_face) = closed_loop(
            &mut *z_agent::Solver::boxed_with_data(z_agent::Params::default(), d, o(true)),
            [0.0, 0.0],
            r,
            |_t| [],
            120,
        );
        let (dual, _, x_dual) = closed_loop(
            &mut *z_agent::Solver::boxed_with_data(z_agent::Params::default(), d, o(false)),
            [0.0, 0.0],
            r,
            |_t| [],
            120,
        );
        println!("Z, 120 steps: QP iterations with the face hot start {face}, dual only {dual}");
        for i in 0..2 {
            assert!(
                (x_face[i] - x_dual[i]).abs() <= 1e-9,
                "{x_face:?} vs {x_dual:?}"
            );
        }
        assert!(face < dual, "face {face} vs dual {dual}");
    }
}

#[test]
fn x_agent_closed_loop_kkt() {
    {
        use x_agent::*;
        let d = ocp_data(&Params::default());
        let o = |w: bool| Options {
            warm_start: w,
            ..default_options()
        };
        let r = |t: usize| {
            [
                4.0 * (2.0 * std::f64::consts::PI * t as f64 * 0.05 / 20.0).sin()
                    + if t > 30 { 3.0 } else { 0.0 },
            ]
        };
        let thrust = |t: usize| [6.3739 + 2.0 * (t as f64 * 0.1).sin()];
        let warm = closed_loop(
            &mut *x_agent::Solver::boxed_with_data(x_agent::Params::default(), d, o(true)),
            [0.0, 0.0],
            r,
            thrust,
            120,
        )
        .0;
        let cold = closed_loop(
            &mut *x_agent::Solver::boxed_with_data(x_agent::Params::default(), d, o(false)),
            [0.0, 0.0],
            r,
            thrust,
            120,
        )
        .0;
        println!("X: QP iterations warm {warm}, cold {cold}");
        assert!(warm < cold);
    }
}

/// The constant-A path's exact Hessian (the X/Y declarations' `hessian:
/// exact`), whose W_uu,k are formed only where Gauss-Newton's Hessian would
/// be factored and lag by design (`Options::exact_hessian`): on the first 12
/// steps of the benchmark's infinity reference from rest, where the pitch
/// saturates, every solve passes the independent KKT check as with
/// Gauss-Newton, both loops end in the same state, and the exact one takes
/// at most 3/4 of the SQP iterations (47 against 69).
#[test]
fn x_agent_exact_hessian_closed_loop_kkt() {
    {
        use x_agent::*;
        let d = ocp_data(&Params::default());
        let o = |exact: bool| Options {
            exact_hessian: exact,
            ..default_options()
        };
        let r = |t: usize| [4.0 * (2.0 * std::f64::consts::PI * t as f64 * 0.05 / 20.0).sin()];
        let thrust = |_t: usize| [common::paper().mass * common::paper().g];
        let (_, exact, x_exact) = closed_loop(
            &mut *x_agent::Solver::boxed_with_data(x_agent::Params::default(), d, o(true)),
            [0.0, 0.0],
            r,
            thrust,
            12,
        );
        let (_, gn, x_gn) = closed_loop(
            &mut *x_agent::Solver::boxed_with_data(x_agent::Params::default(), d, o(false)),
            [0.0, 0.0],
            r,
            thrust,
            12,
        );
        println!("X, 12 steps: SQP iterations exact {exact}, Gauss-Newton {gn}");
        for i in 0..NX {
            assert!(
                (x_exact[i] - x_gn[i]).abs() <= 1e-7,
                "{x_exact:?} vs {x_gn:?}"
            );
        }
        assert!(4 * exact <= 3 * gn, "exact {exact} vs Gauss-Newton {gn}");
    }
}

#[test]
fn roll_agent_closed_loop_kkt() {
    {
        use roll_agent::*;
        let soft = ocp_data(&Params::default());
        let mut hard = soft;
        hard.soft = [false];
        let o = |w: bool| Options {
            warm_start: w,
            ..default_options()
        };
        let r = |t: usize| [if t % 80 < 40 { 0.5 } else { -0.4 }];
        let warm = closed_loop(
            &mut *roll_agent::Solver::boxed_with_data(roll_agent::Params::default(), soft, o(true)),
            [0.0, 0.0],
            r,
            |_t| [],
            120,
        )
        .0;
        let cold = closed_loop(
            &mut *roll_agent::Solver::boxed_with_data(
                roll_agent::Params::default(),
                soft,
                o(false),
            ),
            [0.0, 0.0],
            r,
            |_t| [],
            120,
        )
        .0;
        println!("roll soft: QP iterations warm {warm}, cold {cold}");
        assert!(warm < cold);
        let warm = closed_loop(
            &mut *roll_agent::Solver::boxed_with_data(roll_agent::Params::default(), hard, o(true)),
            [0.0, 0.0],
            r,
            |_t| [],
            120,
        )
        .0;
        let cold = closed_loop(
            &mut *roll_agent::Solver::boxed_with_data(
                roll_agent::Params::default(),
                hard,
                o(false),
            ),
            [0.0, 0.0],
            r,
            |_t| [],
            120,
        )
        .0;
        println!("roll hard: QP iterations warm {warm}, cold {cold}");
        assert!(warm < cold);
    }
}

#[test]
fn nl2_closed_loop_kkt() {
    {
        use nl2::*;
        let d = ocp_data(&Params::default());
        let o = |w: bool| Options {
            warm_start: w,
            ..default_options()
        };
        let r = |t: usize| [if t % 60 < 30 { 1.5 } else { -1.0 }];
        let warm = closed_loop(
            &mut *nl2::Solver::boxed_with_data(nl2::Params::default(), d, o(true)),
            [0.0, 0.0],
            r,
            |_t| [],
            100,
        )
        .0;
        let cold = closed_loop(
            &mut *nl2::Solver::boxed_with_data(nl2::Params::default(), d, o(false)),
            [0.0, 0.0],
            r,
            |_t| [],
            100,
        )
        .0;
        println!("nl2: QP iterations warm {warm}, cold {cold}");
        assert!(warm < cold);
    }
}

#[test]
fn infeasible_hard_bound_is_a_status() {
    {
        use roll_agent::*;
        let mut d = ocp_data(&Params::default());
        d.soft = [false];
        d.first_bounded_stage = 1;
        let mut s = Solver::boxed_with_data(Params::default(), d, default_options());
        // phi_1 = phi_0 + Ts P_0 = 0.30 > 0.2618 whatever the input.
        let rep = s.solve(&[0.25, 1.0], &[[0.0]; N + 1], &[[]; N]);
        assert_eq!(rep.status, Status::Infeasible, "{rep:?}");
        // The soft version of the same problem is feasible.
        let mut s2 = Solver::boxed(Params::default(), default_options());
        let mut d2 = *s2.data();
        d2.first_bounded_stage = 1;
        s2.set_data(d2);
        let rep = s2.solve(&[0.25, 1.0], &[[0.0]; N + 1], &[[]; N]);
        assert_eq!(rep.status, Status::Converged, "{rep:?}");
        assert!(s2.slacks()[1][0] > 0.03);
        // Inconsistent input bounds.
        let mut d3 = d;
        d3.u_lb = [1.0];
        d3.u_ub = [-1.0];
        let mut s3 = Solver::boxed_with_data(Params::default(), d3, default_options());
        assert_eq!(
            s3.solve(&[0.0, 0.0], &[[0.0]; N + 1], &[[]; N]).status,
            Status::Infeasible
        );
        // And the solver recovers on a feasible problem.
        let rep = s.solve(&[0.0, 0.0], &[[0.1]; N + 1], &[[]; N]);
        assert_eq!(rep.status, Status::Converged, "{rep:?}");
    }
}

#[test]
fn nan_inputs_are_numerical_failures() {
    {
        use x_agent::*;
        let mut s = Solver::boxed(Params::default(), default_options());
        let r = [[1.0]; N + 1];
        let sp = [[6.0]; N];
        assert_eq!(
            s.solve(&[f64::NAN, 0.0], &r, &sp).status,
            Status::NumericalFailure
        );
        let mut rn = r;
        rn[7][0] = f64::NAN;
        assert_eq!(
            s.solve(&[0.0, 0.0], &rn, &sp).status,
            Status::NumericalFailure
        );
        let mut spn = sp;
        spn[3][0] = f64::INFINITY;
        assert_eq!(
            s.solve(&[0.0, 0.0], &r, &spn).status,
            Status::NumericalFailure
        );
        let mut d = *s.data();
        d.q[0] = f64::NAN;
        let mut s2 = Solver::boxed_with_data(Params::default(), d, default_options());
        assert_eq!(
            s2.solve(&[0.0, 0.0], &r, &sp).status,
            Status::NumericalFailure
        );
        // A model that produces NaN (zero mass) is a failure, not a panic.
        let mut s3 = Solver::boxed(
            Params {
                m: 0.0,
                ..Params::default()
            },
            default_options(),
        );
        assert_eq!(
            s3.solve(&[0.0, 0.0], &r, &sp).status,
            Status::NumericalFailure
        );
        // Recovers afterwards.
        assert_eq!(s.solve(&[0.0, 0.0], &r, &sp).status, Status::Converged);
    }
}

#[test]
fn real_time_mode_is_one_iteration() {
    {
        use x_agent::*;
        let o = Options {
            mode: Mode::RealTime,
            ..default_options()
        };
        let mut s = Solver::boxed(Params::default(), o);
        let mut x = [0.0, 0.0];
        let r = [[2.0]; N + 1];
        let sp = [[6.3739]; N];
        let mut last = f64::INFINITY;
        for _ in 0..200 {
            let rep = s.solve(&x, &r, &sp);
            assert_eq!(rep.sqp_iterations, 1);
            assert!(matches!(
                rep.status,
                Status::Converged | Status::MaxIterations
            ));
            last = rep.stationarity;
            x = discrete(&x, &s.inputs()[0], &sp[0], &Params::default());
        }
        // RTI along a settled closed loop: the one iteration is nearly optimal.
        println!("RTI: last stationarity {last:e}, x {x:?}");
        assert!(last < 1e-3, "{last}");
        assert!((x[0] - 2.0).abs() < 0.05, "{x:?}");
    }
}

#[test]
fn solver_sizes() {
    println!(
        "size_of Solver: Z {} B, X {} B, roll {} B, nl2 {} B, CNMPC-R {} B",
        core::mem::size_of::<z_agent::Solver>(),
        core::mem::size_of::<x_agent::Solver>(),
        core::mem::size_of::<roll_agent::Solver>(),
        core::mem::size_of::<nl2::Solver>(),
        core::mem::size_of::<common::cnmpc_r::Solver>()
    );
}

#[test]
fn exact_hessian_closed_loop_kkt() {
    {
        use nl2::*;
        let d = ocp_data(&Params::default());
        let o = Options {
            exact_hessian: true,
            ..default_options()
        };
        let r = |t: usize| [if t % 60 < 30 { 1.5 } else { -1.0 }];
        let qp = closed_loop(
            &mut *nl2::Solver::boxed_with_data(nl2::Params::default(), d, o),
            [0.0, 0.0],
            r,
            |_t| [],
            100,
        )
        .0;
        assert!(qp > 0);
    }
}

#[test]
fn hand_written_hessians_match_jacobian_differences() {
    // The models' `discrete_hessian` against central differences of their
    // Jacobians contracted with a random adjoint.
    macro_rules! check {
        ($m:ident, $x:expr, $u:expr, $sp:expr) => {{
            use $m::*;
            let p = Params::default();
            let (x, u, sp): ([f64; NX], [f64; NU], [f64; NSP]) = ($x, $u, $sp);
            let mut adj = [0.0; NX];
            for (i, a) in adj.iter_mut().enumerate() {
                *a = 0.3 + 0.7 * i as f64;
            }
            let mut w = [[0.0; NX + NU]; NX + NU];
            discrete_hessian(&x, &u, &sp, &p, &adj, &mut w);
            let mut worst: f64 = 0.0;
            for j in 0..NX + NU {
                let h = 1e-6;
                let (mut xp, mut up, mut xm, mut um) = (x, u, x, u);
                if j < NX {
                    xp[j] += h;
                    xm[j] -= h;
                } else {
                    up[j - NX] += h;
                    um[j - NX] -= h;
                }
                let (mut ap, mut bp, mut am, mut bm) = (
                    [[0.0; NX]; NX],
                    [[0.0; NU]; NX],
                    [[0.0; NX]; NX],
                    [[0.0; NU]; NX],
                );
                let _ = discrete_jacobians(&xp, &up, &sp, &p, &mut ap, &mut bp);
                let _ = discrete_jacobians(&xm, &um, &sp, &p, &mut am, &mut bm);
                for c in 0..NX + NU {
                    let mut fd = 0.0;
                    for i in 0..NX {
                        let d = if c < NX {
                            ap[i][c] - am[i][c]
                        } else {
                            bp[i][c - NX] - bm[i][c - NX]
                        };
                        fd += adj[i] * d / (2.0 * h);
                    }
                    worst = worst.max((fd - w[c][j]).abs());
                }
            }
            assert!(worst < 1e-6, "{}: {worst:e}", stringify!($m));
        }};
    }
    check!(z_agent, [1.0, 0.5], [7.0], []);
    check!(x_agent, [1.0, 0.5], [0.2], [6.5]);
    check!(roll_agent, [0.1, 0.5], [0.1], []);
    check!(nl2, [0.3, 0.8], [1.2, 0.3], []);
    use common::cnmpc_r;
    check!(
        cnmpc_r,
        [1.0, 0.2, -0.5, 0.3, 2.0, 0.1, 0.15, 0.2, -0.1, 0.3],
        [7.0, 0.1, -0.05],
        []
    );
}

/// The hand-written models bind names and parameters as a generated module
/// does: `PARAM_NAMES` in `Params` order, `params_from_slice` and
/// `params_to_slice` inverse of each other and refusing a wrong length.
#[test]
fn hand_written_models_name_and_round_trip_their_parameters() {
    use common::cnmpc_r as r;
    use dnmpc_solver::Model;
    assert_eq!(
        <r::Problem as Model<10, 3, 3, 0, 2, 0, 13>>::PARAM_NAMES,
        ["g", "m", "ax", "ay", "az", "ar", "ixx", "iyy", "ts"]
    );
    assert_eq!(
        <r::Problem as Model<10, 3, 3, 0, 2, 0, 13>>::STATE_NAMES[6],
        "phi"
    );
    assert_eq!(
        <r::Problem as Model<10, 3, 3, 0, 2, 0, 13>>::INPUT_NAMES,
        ["T", "Mphi", "Mtheta"]
    );
    assert_eq!(
        <x_agent::Problem as Model<2, 1, 1, 1, 0, 0, 3>>::STAGE_PARAM_NAMES,
        ["T"]
    );
    let p = r::Params::default();
    let mut values = [0.0; 9];
    assert!(<r::Problem as Model<10, 3, 3, 0, 2, 0, 13>>::params_to_slice(&p, &mut values));
    assert_eq!((values[0], values[8]), (p.g, p.ts));
    let back = <r::Problem as Model<10, 3, 3, 0, 2, 0, 13>>::params_from_slice(&values)
        .expect("nine values");
    assert_eq!((back.ixx, back.iyy, back.ts), (p.ixx, p.iyy, p.ts));
    assert!(
        <r::Problem as Model<10, 3, 3, 0, 2, 0, 13>>::params_from_slice(&values[..8]).is_none()
    );
    assert!(!<r::Problem as Model<10, 3, 3, 0, 2, 0, 13>>::params_to_slice(&p, &mut [0.0; 10]));
    let z = z_agent::Params::default();
    let zb = <z_agent::Problem as Model<2, 1, 1, 0, 0, 0, 3>>::params_from_slice(&[
        z.g, z.m, z.az, z.ts,
    ])
    .expect("four values");
    assert_eq!((zb.g, zb.m, zb.az, zb.ts), (z.g, z.m, z.az, z.ts));
}
