//! `cargo bench -p dnmpc-tests --bench stage_qp_cnmpc_f`: the stage QP
//! (`dnmpc_solver::riccati`) on the QPs CNMPC-F's SQP hands over, built from
//! the generated model's own `discrete_jacobians` (Euler and RK4) along the
//! climb from the ground and points of the infinity shape (SPEC.md's
//! scenarios): Gauss-Newton Hessians of the tracked outputs (Q, P on x, y, z;
//! R diagonal), the input box and the soft tilt bounds (c1 = c2 = 1e4) from
//! stage `FIRST_BOUNDED_STAGE` on, all in the increments about a
//! single-shooting iterate. Each instance is a few Gauss-Newton SQP steps
//! (full steps, re-simulated); their QPs are solved cold and warm (each from
//! the previous SQP iteration's QP solution). Prints the median per solve
//! and per interior-point iteration of each group, in the thread's CPU time
//! (on a shared machine wall-clock medians move with the load; criterion
//! times a solve in wall-clock time).

#![allow(clippy::needless_range_loop)]

use cpu_time::ThreadTime;
use criterion::{black_box, Criterion};
use dnmpc_generated::{cnmpc_f, cnmpc_f_rk4};
use dnmpc_solver::{Model, StageQp, StageQpOptions, StageQpSolver, StageQpStatus};

const NX: usize = cnmpc_f::NX;
const NU: usize = cnmpc_f::NU;
const NSB: usize = cnmpc_f::NSB;
const N: usize = cnmpc_f::N;
type Qp = StageQp<NX, NU, NSB, 0, N, { N + 1 }>;
type Ws = StageQpSolver<NX, NU, NSB, 0, N, { N + 1 }>;
/// Gauss-Newton SQP iterations per instance (one QP each).
const SQP_STEPS: usize = 4;
/// Timed repetitions of each solve.
const REPS: usize = 100;

/// Table 1's quadrotor with SPEC.md's CNMPC-F weights and default input box.
macro_rules! params {
    ($m:ident) => {
        $m::Params {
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
            b: 1.131035e-4,
            l: 0.232,
            d_m: 7.403140e-6,
            w2_max: 2.0 * 118.696 * 118.696,
        }
    };
}

/// The position reference at time t: z at 4 m, x and y the infinity shape.
fn reference(t: f64) -> [f64; 3] {
    use std::f64::consts::PI;
    [
        4.0 * (2.0 * PI * t / 20.0).sin(),
        2.0 * (4.0 * PI * t / 20.0).sin(),
        4.0,
    ]
}

/// The starting points: at rest on the ground (the climb), and on the
/// infinity shape at t0 (position and velocity of the reference, hovering).
fn start_state(t0: f64) -> [f64; NX] {
    let mut x = [0.0; NX];
    if t0 > 0.0 {
        let (r, r2) = (reference(t0), reference(t0 + 1e-3));
        for i in 0..3 {
            x[i] = r[i];
            x[3 + i] = (r2[i] - r[i]) / 1e-3;
        }
    }
    x
}

/// The QPs of `SQP_STEPS` Gauss-Newton SQP iterations of CNMPC-F's OCP from
/// `x0` at time t0, starting at hover thrust.
fn sqp_qps<M: Model<NX, NU, 4, 4, NSB, 4, { NX + NU }>>(
    p: &M::Params,
    data: &dnmpc_solver::OcpData<NU, 4, NSB, 4>,
    ts: f64,
    x0: [f64; NX],
    t0: f64,
    ws: &mut Ws,
) -> Vec<Box<Qp>> {
    let wt = [0.0; 4];
    let mut u = [[6.3739, 0.0, 0.0, 0.0]; N];
    let mut qps = Vec::new();
    for _ in 0..SQP_STEPS {
        let mut b = Box::<Qp>::new_uninit();
        StageQp::init_in(&mut b);
        // SAFETY: `init_in` initialised every field.
        let mut qp = unsafe { b.assume_init() };
        let mut x = [[0.0; NX]; N + 1];
        x[0] = x0;
        for k in 0..N {
            x[k + 1] = M::discrete_jacobians(&x[k], &u[k], &wt, p, &mut qp.a[k], &mut qp.b[k]);
        }
        for k in 0..=N {
            let r = reference(t0 + k as f64 * ts);
            let w = if k == N { data.p_term } else { data.q };
            if k > 0 {
                for i in 0..3 {
                    let j = M::OUTPUT_INDEX[i];
                    qp.q[k][j][j] = 2.0 * w[i];
                    qp.q_lin[k][j] = 2.0 * w[i] * (x[k][j] - r[i]);
                }
            }
            if k < N {
                for j in 0..NU {
                    qp.r[k][j][j] = 2.0 * data.r[j];
                    qp.r_lin[k][j] = 2.0 * data.r[j] * (u[k][j] - data.u_ref[j]);
                    qp.u_lb[k][j] = data.u_lb[j] - u[k][j];
                    qp.u_ub[k][j] = data.u_ub[j] - u[k][j];
                }
            }
            if k >= M::FIRST_BOUNDED_STAGE {
                for i in 0..NSB {
                    let v = x[k][M::BOUNDED_STATES[i]];
                    qp.x_lb[k][i] = data.x_lb[i] - v;
                    qp.x_ub[k][i] = data.x_ub[i] - v;
                }
            }
        }
        for i in 0..NSB {
            qp.x_idx[i] = M::BOUNDED_STATES[i];
            qp.soft[i] = data.soft[i];
            qp.soft_l1[i] = data.soft_l1[i];
            qp.soft_l2[i] = data.soft_l2[i];
        }
        let rep = ws.solve(&qp);
        assert_eq!(rep.status, StageQpStatus::Optimal, "{rep:?}");
        for k in 0..N {
            for j in 0..NU {
                u[k][j] += ws.inputs()[k][j];
            }
        }
        qps.push(qp);
    }
    qps
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Medians over the group: per solve and per iteration (µs), mean iterations.
fn time_group(ws: &mut Ws, qps: &[Box<Qp>], warm: bool) -> (f64, f64, f64) {
    let (mut per_solve, mut per_iter, mut iters) = (Vec::new(), Vec::new(), 0usize);
    for (i, qp) in qps.iter().enumerate() {
        if warm && i == 0 {
            continue;
        }
        let mut times = Vec::with_capacity(REPS);
        let mut it = 0;
        for _ in 0..REPS {
            let rep = if warm {
                ws.solve(&qps[i - 1]);
                let t = ThreadTime::now();
                let rep = black_box(ws.solve_warm(black_box(qp)));
                times.push(t.elapsed().as_secs_f64() * 1e6);
                rep
            } else {
                let t = ThreadTime::now();
                let rep = black_box(ws.solve(black_box(qp)));
                times.push(t.elapsed().as_secs_f64() * 1e6);
                rep
            };
            assert_eq!(rep.status, StageQpStatus::Optimal);
            it = rep.iterations;
        }
        let m = median(times);
        per_solve.push(m);
        per_iter.push(m / it as f64);
        iters += it;
    }
    let n = per_solve.len() as f64;
    (median(per_solve), median(per_iter), iters as f64 / n)
}

fn main() {
    let mut slot = Box::<Ws>::new_uninit();
    StageQpSolver::init_in(&mut slot, StageQpOptions::default());
    // SAFETY: `init_in` initialised every field.
    let mut ws = unsafe { slot.assume_init() };
    let starts = [0.0, 5.0, 12.5];
    let pe = params!(cnmpc_f);
    let pr = params!(cnmpc_f_rk4);
    let mut groups: Vec<(&str, Vec<Vec<Box<Qp>>>)> = Vec::new();
    let (de, dr) = (cnmpc_f::ocp_data(&pe), cnmpc_f_rk4::ocp_data(&pr));
    groups.push((
        "Euler",
        starts
            .iter()
            .map(|&t0| sqp_qps::<cnmpc_f::Problem>(&pe, &de, pe.ts, start_state(t0), t0, &mut ws))
            .collect(),
    ));
    groups.push((
        "RK4",
        starts
            .iter()
            .map(|&t0| {
                sqp_qps::<cnmpc_f_rk4::Problem>(&pr, &dr, pr.ts, start_state(t0), t0, &mut ws)
            })
            .collect(),
    ));
    println!("| model | start | cold µs/solve | cold µs/iter | cold iters | warm µs/solve | warm µs/iter | warm iters |");
    println!("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |");
    for (name, insts) in &groups {
        for (qps, t0) in insts.iter().zip(starts) {
            let c = time_group(&mut ws, qps, false);
            let w = time_group(&mut ws, qps, true);
            let start = if t0 == 0.0 {
                "climb".to_string()
            } else {
                format!("infinity t = {t0} s")
            };
            println!(
                "| {name} | {start} | {:.1} | {:.2} | {:.1} | {:.1} | {:.2} | {:.1} |",
                c.0, c.1, c.2, w.0, w.1, w.2
            );
        }
    }
    let all: Vec<&Qp> = groups
        .iter()
        .flat_map(|(_, g)| g.iter().flatten().map(|b| &**b))
        .collect();
    let mut c = Criterion::default().configure_from_args();
    c.bench_function("stage_qp CNMPC-F (Euler and RK4 SQP QPs, cold)", |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % all.len();
            black_box(ws.solve(black_box(all[i])))
        })
    });
    c.final_summary();
}
