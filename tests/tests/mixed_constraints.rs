//! Path constraints of the states, inputs and stage parameters together
//! (`c(x_k, u_k, sp_k)`, mixed rows: a speed-dependent thrust limit
//! `|a|^2 + kv s_k |v|^2 <= a_max^2`, a power limit `a . v`, a ceiling
//! `py <= ymax_k` from a stage parameter): the generated Jacobians in x and
//! u and the second-order terms (x, u and cross) against central finite
//! differences at random points; the solver's optimum, hard and soft, with
//! Gauss-Newton and the exact Hessian, against the independent KKT check
//! (`common::kkt_check`, input columns included); a constraint written in
//! the inputs alone as a path constraint reaches the optimum of the same
//! linear input row; closed-loop solves allocate nothing.
#![allow(clippy::needless_range_loop)]

dnmpc_codegen_macro::ocp! {
    /// A point mass in the plane with a speed-dependent thrust limit.
    name: Thrust,
    states: [px, py, vx, vy],
    inputs: [ax, ay],
    params: [ts, kv, a_max, p_max, big, c1, c2],
    stage_params: [drag, ymax],
    dynamics: {
        d(px)/dt = vx;
        d(py)/dt = vy;
        d(vx)/dt = ax;
        d(vy)/dt = ay;
    },
    discretization: euler(ts),
    horizon: 20,
    outputs: [px, py],
    cost: { q: [1.0, 1.0], r: [0.01, 0.01], p: [5.0, 5.0] },
    bounds: { ax: [-3.0, 3.0], ay: [-3.0, 3.0] },
    constraints: {
        /// The thrust left over by the speed's drag.
        thrust: soft [0.0, a_max * a_max] penalty(c1, c2)
            = ax * ax + ay * ay + kv * drag * (vx * vx + vy * vy),
        /// Mechanical power per unit mass.
        power: [-p_max, p_max] = ax * vx + ay * vy at 1..=19,
        /// A ceiling given per stage.
        ceiling: [-big, 0.0] = py - ymax,
    },
}

dnmpc_codegen_macro::ocp! {
    /// A damped mass with a linear input row.
    name: InputRow,
    states: [s, v],
    inputs: [f, g],
    params: [ts, lim],
    dynamics: { d(s)/dt = v; d(v)/dt = f + 0.5 * g - 0.2 * v * v; },
    discretization: euler(ts),
    horizon: 15,
    outputs: [s],
    cost: { q: [1.0], r: [0.01, 0.02], p: [5.0] },
    bounds: { f: [-3.0, 3.0], g: [-3.0, 3.0] },
    constraints: { sum: [-lim, lim] = f + g },
}

dnmpc_codegen_macro::ocp! {
    /// `InputRow` with the row written as a path constraint (`at`).
    name: InputPath,
    states: [s, v],
    inputs: [f, g],
    params: [ts, lim],
    dynamics: { d(s)/dt = v; d(v)/dt = f + 0.5 * g - 0.2 * v * v; },
    discretization: euler(ts),
    horizon: 15,
    outputs: [s],
    cost: { q: [1.0], r: [0.01, 0.02], p: [5.0] },
    bounds: { f: [-3.0, 3.0], g: [-3.0, 3.0] },
    constraints: { sum: [-lim, lim] = f + g at 0..=14 },
}

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use thrust as th;

/// Counts the allocations of the threads that set `COUNTING`.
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
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const NZ: usize = th::NX + th::NU;

fn params() -> th::Params {
    th::Params {
        ts: 0.1,
        kv: 0.5,
        a_max: 1.5,
        p_max: 1.2,
        big: 1e6,
        c1: 1.0,
        c2: 10.0,
    }
}

/// Stage parameters: the drag factor and the ceiling per stage.
fn stages() -> [[f64; th::NSP]; th::N] {
    core::array::from_fn(|k| [1.0 + 0.02 * k as f64, 0.6 - 0.01 * k as f64])
}

#[test]
fn generated_mixed_jacobians_and_hessians_match_finite_differences() {
    let p = params();
    let mut rng = common::Rng::new(23);
    let h = 1e-6;
    for _ in 0..20 {
        let z: [f64; NZ] = core::array::from_fn(|_| 2.0 * rng.next());
        let sp: [f64; th::NSP] = [rng.uniform(0.5, 1.5), rng.next()];
        let wt: [f64; th::NSB] = core::array::from_fn(|_| rng.next());
        let split = |z: &[f64; NZ]| -> ([f64; th::NX], [f64; th::NU]) {
            (
                core::array::from_fn(|i| z[i]),
                core::array::from_fn(|i| z[th::NX + i]),
            )
        };
        let (x, u) = split(&z);
        let mut jac = [[0.0; NZ]; th::NSB];
        let c = th::path_constraints(&x, &u, &sp, &p, &mut jac);
        let expect = [
            u[0] * u[0] + u[1] * u[1] + p.kv * sp[0] * (x[2] * x[2] + x[3] * x[3]),
            u[0] * x[2] + u[1] * x[3],
            x[1] - sp[1],
        ];
        for i in 0..th::NSB {
            assert!(
                (c[i] - expect[i]).abs() < 1e-12,
                "c{i}: {} vs {}",
                c[i],
                expect[i]
            );
        }
        let mut hess = [[0.0; NZ]; NZ];
        th::path_constraint_hessian(&x, &u, &sp, &p, &wt, &mut hess);
        let grad = |z: &[f64; NZ]| {
            let (x, u) = split(z);
            let mut j = [[0.0; NZ]; th::NSB];
            let c = th::path_constraints(&x, &u, &sp, &p, &mut j);
            let g: [f64; NZ] =
                core::array::from_fn(|col| (0..th::NSB).map(|i| wt[i] * j[i][col]).sum());
            (c, g)
        };
        for col in 0..NZ {
            let (mut zp, mut zm) = (z, z);
            zp[col] += h;
            zm[col] -= h;
            let ((cp, gp), (cm, gm)) = (grad(&zp), grad(&zm));
            for i in 0..th::NSB {
                let fd = (cp[i] - cm[i]) / (2.0 * h);
                assert!(
                    (fd - jac[i][col]).abs() < 1e-6,
                    "dc{i}/dz{col}: {fd} vs {}",
                    jac[i][col]
                );
            }
            for r in 0..NZ {
                let fd = (gp[r] - gm[r]) / (2.0 * h);
                assert!(
                    (fd - hess[r][col]).abs() < 1e-6,
                    "d2c[{r}][{col}]: {fd} vs {}",
                    hess[r][col]
                );
            }
        }
        // The rows' input parts and the curvature's cross terms are there.
        assert!(jac[0][th::NX] != 0.0 && jac[1][th::NX + 1] != 0.0);
        assert!(hess[2][th::NX] != 0.0 || wt[1] == 0.0);
    }
}

#[test]
fn the_mixed_declaration_is_what_the_solver_reads() {
    assert_eq!(th::MIXED_ROWS, [true, true, false]);
    // The mixed rows from stage 0 (x_0 fixed, u_0 free) to N - 1; the
    // ceiling, of the states and a stage parameter, to N - 1 too.
    assert_eq!(th::BOUND_STAGES, [(0, 19), (1, 19), (0, 19)]);
    assert_eq!(input_path::BOUND_STAGES, [(0, 14)]);
}

#[test]
fn the_optimum_under_the_thrust_limit_passes_the_kkt_check() {
    let p = params();
    let sp = stages();
    let x0 = [0.0, 0.0, 0.8, 0.0];
    let r = [[3.0, 1.0]; th::N + 1];
    let mut costs = Vec::new();
    for hard in [false, true] {
        for exact in [false, true] {
            let mut o = th::default_options();
            o.exact_hessian = exact;
            o.max_sqp_iterations = 200;
            let mut data = th::ocp_data(&p);
            data.soft[0] = !hard;
            let mut s = th::Solver::boxed_with_data(p, data, o);
            let rep = s.solve(&x0, &r, &sp);
            assert_eq!(
                rep.status,
                th::Status::Converged,
                "hard {hard}, exact {exact}: {rep:?}"
            );
            let (stat, feas, comp) = common::kkt_check(&*s, &x0, &r, &sp, &p);
            let what = format!("hard {hard}, exact {exact}");
            assert!(comp < 1e-8, "{what}: complementarity {comp}");
            assert!(stat < 1e-6, "{what}: stationarity {stat}");
            assert!(feas < 1e-8, "{what}: feasibility {feas}");
            // The thrust limit binds, at stage 0 too (where only u_0 moves
            // it), and the ceiling somewhere.
            let lam = s.state_bound_multipliers();
            assert!(lam[0][0] != 0.0, "{what}: the thrust limit at stage 0");
            assert!(
                (1..th::N).filter(|&k| lam[k][0] != 0.0).count() > 2,
                "{what}: thrust"
            );
            assert!((1..th::N).any(|k| lam[k][2] != 0.0), "{what}: the ceiling");
            assert!(lam[th::N].iter().all(|&l| l == 0.0), "no row holds at N");
            // Hard: the limit holds; soft (c1 below the multiplier the hard
            // limit needs): it is exceeded, by the slacks.
            let (u, x) = (s.inputs(), s.states());
            let mut over: f64 = 0.0;
            for k in 0..th::N {
                let a2 = u[k][0] * u[k][0] + u[k][1] * u[k][1];
                let v2 = x[k][2] * x[k][2] + x[k][3] * x[k][3];
                let c = a2 + p.kv * sp[k][0] * v2;
                over = over.max(c - p.a_max * p.a_max);
                assert!((s.slacks()[k][0] - (c - p.a_max * p.a_max).max(0.0)).abs() < 1e-8);
            }
            if hard {
                assert!(over < 1e-8, "{what}: thrust over by {over}");
            } else {
                assert!(over > 1e-3, "{what}: thrust over by {over}");
            }
            costs.push(rep.cost);
        }
    }
    // Gauss-Newton and the exact Hessian find the same optimum.
    assert!((costs[0] - costs[1]).abs() <= 1e-7 * costs[0], "{costs:?}");
    assert!((costs[2] - costs[3]).abs() <= 1e-7 * costs[2], "{costs:?}");
    // The hard limit costs more than the soft one.
    assert!(costs[2] > costs[0], "{costs:?}");
}

#[test]
fn an_input_row_written_as_a_path_constraint_reaches_the_same_optimum() {
    let mut o = input_row::default_options();
    o.max_sqp_iterations = 100;
    let pa = input_row::Params { ts: 0.1, lim: 1.2 };
    let pb = input_path::Params { ts: 0.1, lim: 1.2 };
    let mut a = input_row::Solver::boxed(pa, o);
    let mut b = input_path::Solver::boxed(pb, o);
    let reference = [[3.0]; 16];
    for x0 in [[0.0, 0.0], [1.0, 0.5], [-2.0, -0.7]] {
        let ra = a.solve(&x0, &reference, &[[]; 15]);
        let rb = b.solve(&x0, &reference, &[[]; 15]);
        assert_eq!(ra.status, input_row::Status::Converged);
        assert_eq!(rb.status, input_path::Status::Converged);
        assert!(
            (ra.cost - rb.cost).abs() <= 1e-9 * (1.0 + ra.cost),
            "{} vs {}",
            ra.cost,
            rb.cost
        );
        let (stat, feas, comp) = common::kkt_check(&*b, &x0, &reference, &[[]; 15], &pb);
        assert!(
            stat < 1e-6 && feas < 1e-8 && comp < 1e-8,
            "{stat} {feas} {comp}"
        );
        let mut active = 0;
        for k in 0..15 {
            for i in 0..2 {
                assert!(
                    (a.inputs()[k][i] - b.inputs()[k][i]).abs() < 1e-6,
                    "stage {k}"
                );
            }
            let (la, lb) = (
                a.input_constraint_multipliers()[k][0],
                b.state_bound_multipliers()[k][0],
            );
            assert!(
                (la - lb).abs() < 1e-6 * (1.0 + la.abs()),
                "multiplier at {k}: {la} vs {lb}"
            );
            active += usize::from(la != 0.0);
        }
        assert!(active > 0, "the row is active somewhere");
    }
}

#[test]
fn closed_loop_solves_with_mixed_rows_allocate_nothing() {
    let p = params();
    let sp = stages();
    for (mode, exact) in [
        (th::Mode::Converged, false),
        (th::Mode::RealTime, false),
        (th::Mode::Converged, true),
    ] {
        let mut o = th::default_options();
        o.mode = mode;
        o.exact_hessian = exact;
        let mut s = th::Solver::boxed_with_data(p, th::ocp_data(&p), o);
        let r = [[3.0, 1.0]; th::N + 1];
        let mut x = [0.0, 0.0, 0.8, 0.0];
        COUNTING.with(|c| c.set(true));
        let before = ALLOCS.load(Ordering::SeqCst);
        let mut converged = 0;
        for _ in 0..30 {
            let rep = s.solve(&x, &r, &sp);
            converged += usize::from(rep.status == th::Status::Converged);
            x = th::discrete(&x, &s.inputs()[0], &sp[0], &p);
        }
        let allocs = ALLOCS.load(Ordering::SeqCst) - before;
        COUNTING.with(|c| c.set(false));
        // The probe: the counter does count this thread.
        COUNTING.with(|c| c.set(true));
        drop(std::hint::black_box(vec![1u8; 16]));
        COUNTING.with(|c| c.set(false));
        assert!(
            ALLOCS.load(Ordering::SeqCst) > before + allocs,
            "counting allocator inactive"
        );
        assert_eq!(allocs, 0, "{mode:?}, exact {exact}");
        if mode == th::Mode::Converged {
            assert_eq!(converged, 30, "{mode:?}, exact {exact}");
        }
    }
}
