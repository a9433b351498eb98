//! Nonlinear path constraints of the states (`constraints: { keep_out: soft
//! [lo, hi] penalty(c1, c2) = ..., speed: [lo, hi] = ... at 2..=N }`): the
//! generated Jacobians and second-order terms against central finite
//! differences at random points; the solver's optimum, hard and soft, in
//! Gauss-Newton and exact-Hessian mode, against the independent KKT check
//! (`common::kkt_check`, through the generated constraint Jacobians); a state bound written as a path
//! constraint reaches the optimum of the plain state bound.
#![allow(clippy::needless_range_loop)]

dnmpc_codegen_macro::ocp! {
    /// A point mass in the plane steered around a disc.
    name: PointMass,
    states: [px, py, vx, vy],
    inputs: [ax, ay],
    params: [ts, xo, yo, ro, q, rw, big, c1, c2, v_max],
    dynamics: {
        d(px)/dt = vx;
        d(py)/dt = vy;
        d(vx)/dt = ax;
        d(vy)/dt = ay;
    },
    discretization: euler(ts),
    horizon: 30,
    outputs: [px, py],
    cost: { q: [q, q], r: [rw, rw], p: [q, q] },
    bounds: { ax: [-2.0, 2.0], ay: [-2.0, 2.0], vx: [-v_max, v_max] },
    constraints: {
        /// Outside the disc of radius ro about (xo, yo).
        keep_out: soft [ro * ro, big] penalty(c1, c2) = powi(px - xo, 2) + powi(py - yo, 2),
        speed: [0.0, 4.0] = vx * vx + vy * vy at 2..=N,
    },
}

dnmpc_codegen_macro::ocp! {
    /// A damped mass with a plain speed bound.
    name: PlainBound,
    states: [s, v],
    inputs: [f],
    params: [ts, v_max],
    dynamics: { d(s)/dt = v; d(v)/dt = f - 0.2 * v * v; },
    discretization: euler(ts),
    horizon: 20,
    outputs: [s],
    cost: { q: [1.0], r: [0.01], p: [5.0] },
    bounds: { f: [-3.0, 3.0], v: [-v_max, v_max] },
}

dnmpc_codegen_macro::ocp! {
    /// `PlainBound` with the speed bound written as a path constraint.
    name: PathBound,
    states: [s, v],
    inputs: [f],
    params: [ts, v_max],
    dynamics: { d(s)/dt = v; d(v)/dt = f - 0.2 * v * v; },
    discretization: euler(ts),
    horizon: 20,
    outputs: [s],
    cost: { q: [1.0], r: [0.01], p: [5.0] },
    bounds: { f: [-3.0, 3.0] },
    constraints: { speed: [-v_max, v_max] = 1.0 * v },
}

mod common;

use point_mass as pm;

fn params() -> pm::Params {
    pm::Params {
        ts: 0.1,
        xo: 2.0,
        yo: 0.05,
        ro: 0.8,
        q: 1.0,
        rw: 0.01,
        big: 1e6,
        c1: 100.0,
        c2: 1000.0,
        v_max: 1.5,
    }
}

#[test]
fn generated_constraint_jacobians_and_hessians_match_finite_differences() {
    let p = params();
    let mut rng = common::Rng::new(11);
    let h = 1e-6;
    for _ in 0..20 {
        let x: [f64; pm::NX] = core::array::from_fn(|_| 3.0 * rng.next());
        let wt: [f64; pm::NSB] = core::array::from_fn(|_| rng.next());
        let u: [f64; pm::NU] = core::array::from_fn(|_| rng.next());
        let mut jac = [[0.0; pm::NX + pm::NU]; pm::NSB];
        let c = pm::path_constraints(&x, &u, &[], &p, &mut jac);
        let expect = [
            x[2],
            (x[0] - p.xo).powi(2) + (x[1] - p.yo).powi(2),
            x[2] * x[2] + x[3] * x[3],
        ];
        for i in 0..pm::NSB {
            assert!((c[i] - expect[i]).abs() < 1e-12);
        }
        let mut hess = [[0.0; pm::NX + pm::NU]; pm::NX + pm::NU];
        pm::path_constraint_hessian(&x, &u, &[], &p, &wt, &mut hess);
        let grad = |x: &[f64; pm::NX]| {
            let mut j = [[0.0; pm::NX + pm::NU]; pm::NSB];
            let c = pm::path_constraints(x, &u, &[], &p, &mut j);
            let g: [f64; pm::NX] =
                core::array::from_fn(|col| (0..pm::NSB).map(|i| wt[i] * j[i][col]).sum());
            (c, g)
        };
        for col in 0..pm::NX {
            let (mut xp, mut xm) = (x, x);
            xp[col] += h;
            xm[col] -= h;
            let ((cp, gp), (cm, gm)) = (grad(&xp), grad(&xm));
            for i in 0..pm::NSB {
                let fd = (cp[i] - cm[i]) / (2.0 * h);
                assert!(
                    (fd - jac[i][col]).abs() < 1e-6,
                    "dc{i}/dx{col}: {fd} vs {}",
                    jac[i][col]
                );
            }
            for r in 0..pm::NX {
                let fd = (gp[r] - gm[r]) / (2.0 * h);
                assert!(
                    (fd - hess[r][col]).abs() < 1e-6,
                    "d2c[{r}][{col}]: {fd} vs {}",
                    hess[r][col]
                );
            }
        }
        // The input rows and columns stay zero.
        for r in 0..pm::NX + pm::NU {
            for col in pm::NX..pm::NX + pm::NU {
                for i in 0..pm::NSB {
                    assert_eq!(jac[i][col], 0.0);
                }
                assert_eq!(hess[r][col], 0.0);
                assert_eq!(hess[col][r], 0.0);
            }
        }
    }
}

#[test]
fn the_optimum_around_the_disc_passes_the_kkt_check() {
    let p = params();
    let x0 = [0.0, 0.0, 0.0, 0.0];
    let r = [[4.0, 0.0]; pm::N + 1];
    let mut costs = Vec::new();
    for hard in [false, true] {
        for exact in [false, true] {
            let mut o = pm::default_options();
            o.exact_hessian = exact;
            o.max_sqp_iterations = 200;
            let mut data = pm::ocp_data(&p);
            data.soft[1] = !hard;
            let mut s = pm::Solver::boxed_with_data(p, data, o);
            let rep = s.solve(&x0, &r, &[[]; pm::N]);
            assert_eq!(
                rep.status,
                pm::Status::Converged,
                "hard {hard}, exact {exact}: {rep:?}"
            );
            let (stat, feas, comp) = common::kkt_check(&*s, &x0, &r, &[[]; pm::N], &p);
            assert!(
                comp < 1e-8,
                "hard {hard}, exact {exact}: complementarity {comp}"
            );
            assert!(
                stat < 1e-6,
                "hard {hard}, exact {exact}: stationarity {stat}"
            );
            assert!(
                feas < 1e-8,
                "hard {hard}, exact {exact}: feasibility {feas}"
            );
            // The path goes around the disc, not through it.
            let x = s.states();
            let mut jac = [[0.0; pm::NX + pm::NU]; pm::NSB];
            let closest = (2..=pm::N)
                .map(|k| pm::path_constraints(&x[k], &[0.0; 2], &[], &p, &mut jac)[1].sqrt())
                .fold(f64::INFINITY, f64::min);
            assert!(
                closest > p.ro - if hard { 1e-6 } else { 0.05 },
                "closest {closest}"
            );
            assert!(
                x[pm::N][0] > 2.5,
                "the mass stayed behind the disc: {:?}",
                x[pm::N]
            );
            let active = (0..=pm::N)
                .filter(|&k| s.state_bound_multipliers()[k][1] != 0.0)
                .count();
            assert!(active > 0, "the disc constraint is active somewhere");
            costs.push(rep.cost);
        }
    }
    // Gauss-Newton and the exact Hessian find the same optimum.
    assert!((costs[0] - costs[1]).abs() <= 1e-7 * costs[0], "{costs:?}");
    assert!((costs[2] - costs[3]).abs() <= 1e-7 * costs[2], "{costs:?}");
}

#[test]
fn a_state_bound_written_as_a_path_constraint_reaches_the_same_optimum() {
    let mut o = plain_bound::default_options();
    o.max_sqp_iterations = 100;
    let mut a = plain_bound::Solver::boxed(
        plain_bound::Params {
            ts: 0.1,
            v_max: 0.8,
        },
        o,
    );
    let mut b = path_bound::Solver::boxed(
        path_bound::Params {
            ts: 0.1,
            v_max: 0.8,
        },
        o,
    );
    assert_eq!(
        plain_bound::FIRST_BOUNDED_STAGE,
        path_bound::FIRST_BOUNDED_STAGE
    );
    let reference = [[3.0]; 21];
    for x0 in [[0.0, 0.0], [1.0, 0.5], [-2.0, -0.7]] {
        let ra = a.solve(&x0, &reference, &[[]; 20]);
        let rb = b.solve(&x0, &reference, &[[]; 20]);
        assert_eq!(ra.status, plain_bound::Status::Converged);
        assert_eq!(rb.status, path_bound::Status::Converged);
        assert!(
            (ra.cost - rb.cost).abs() <= 1e-9 * (1.0 + ra.cost),
            "{} vs {}",
            ra.cost,
            rb.cost
        );
        let active = (0..=20)
            .filter(|&k| a.state_bound_multipliers()[k][0] != 0.0)
            .count();
        assert!(active > 0, "the speed bound is active somewhere");
        for k in 0..20 {
            assert!(
                (a.inputs()[k][0] - b.inputs()[k][0]).abs() < 1e-6,
                "stage {k}"
            );
            let (la, lb) = (
                a.state_bound_multipliers()[k][0],
                b.state_bound_multipliers()[k][0],
            );
            assert!(
                (la - lb).abs() < 1e-6 * (1.0 + la.abs()),
                "multiplier at {k}: {la} vs {lb}"
            );
        }
    }
}
