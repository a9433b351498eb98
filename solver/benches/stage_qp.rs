//! `cargo bench -p dnmpc-solver --bench stage_qp`: the stage-structured QP
//! (`dnmpc_solver::riccati`) at CNMPC-F's sizes (12 states, 4 inputs,
//! N = 40, 10 bounded states) on random QPs whose input boxes are active in
//! about 30 % of the inputs, cold, and warm from the solution of a
//! neighbouring QP (the data moved by up to 1 %, as between an SQP's
//! subproblems). Criterion reports the time per solve; the lines before it
//! give each QP's iterations, its active bounds and the median per solve
//! and per interior-point iteration over repeated solves, in the thread's
//! CPU time (on a shared machine wall-clock medians move with the load).

use cpu_time::ThreadTime;

use criterion::{black_box, Criterion};
use dnmpc_solver::{StageQp, StageQpOptions, StageQpSolver, StageQpStatus};

const NX: usize = 12;
const NU: usize = 4;
const NSB: usize = 10;
const N: usize = 40;
type Qp = StageQp<NX, NU, NSB, 0, N, { N + 1 }>;
type Ws = StageQpSolver<NX, NU, NSB, 0, N, { N + 1 }>;

/// splitmix64.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// A random QP: A near the identity, B, c random; positive definite stage
/// blocks; input boxes at +/- the 70th percentile of the unconstrained
/// inputs' magnitudes (so ~30 % of them bind); state bounds at +/- 1.5 times
/// the unconstrained states' largest magnitude, soft on half the states
/// (mostly inactive, as in closed loop).
fn random_qp(rng: &mut Rng, ws: &mut Ws) -> Box<Qp> {
    let mut b = Box::<Qp>::new_uninit();
    StageQp::init_in(&mut b);
    // SAFETY: `init_in` initialised every field.
    let mut qp = unsafe { b.assume_init() };
    let nz = NX + NU;
    for k in 0..=N {
        let g: Vec<Vec<f64>> = (0..nz)
            .map(|_| (0..nz).map(|_| rng.uniform(-1.0, 1.0)).collect())
            .collect();
        let w = |i: usize, j: usize| {
            (0..nz).map(|l| g[i][l] * g[j][l]).sum::<f64>() / nz as f64
                + if i == j { 0.1 } else { 0.0 }
        };
        for i in 0..NX {
            for j in 0..NX {
                qp.q[k][i][j] = w(i, j);
            }
            qp.q_lin[k][i] = rng.uniform(-1.0, 1.0);
        }
        if k < N {
            for i in 0..NU {
                for j in 0..NU {
                    qp.r[k][i][j] = w(NX + i, NX + j);
                }
                for j in 0..NX {
                    qp.s[k][i][j] = w(NX + i, j);
                }
                qp.r_lin[k][i] = rng.uniform(-1.0, 1.0);
            }
            for i in 0..NX {
                for j in 0..NX {
                    qp.a[k][i][j] = if i == j { 0.95 } else { 0.0 } + rng.uniform(-0.15, 0.15);
                }
                for j in 0..NU {
                    qp.b[k][i][j] = rng.uniform(-1.0, 1.0);
                }
                qp.c[k][i] = rng.uniform(-0.1, 0.1);
            }
        }
    }
    for i in 0..NX {
        qp.x0[i] = rng.uniform(-1.0, 1.0);
    }
    for i in 0..NSB {
        qp.x_idx[i] = i + 2 * (i >= 6) as usize;
        qp.soft[i] = i % 2 == 0;
        qp.soft_l1[i] = 1.0;
        qp.soft_l2[i] = 1.0;
    }
    assert_eq!(ws.solve(&qp).status, StageQpStatus::Optimal);
    let mut mags: Vec<f64> = ws.inputs().as_flattened().iter().map(|v| v.abs()).collect();
    mags.sort_by(f64::total_cmp);
    let w = mags[mags.len() * 7 / 10];
    for k in 0..N {
        qp.u_lb[k] = [-w; NU];
        qp.u_ub[k] = [w; NU];
    }
    for i in 0..NSB {
        let c = qp.x_idx[i];
        let m = (1..=N).map(|k| ws.states()[k][c].abs()).fold(0.0, f64::max);
        for k in 1..=N {
            qp.x_lb[k][i] = -1.5 * m;
            qp.x_ub[k][i] = 1.5 * m;
        }
    }
    qp
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let mut slot = Box::<Ws>::new_uninit();
    StageQpSolver::init_in(&mut slot, StageQpOptions::default());
    // SAFETY: `init_in` initialised every field.
    let mut ws = unsafe { slot.assume_init() };
    let mut rng = Rng(40);
    let qps: Vec<Box<Qp>> = (0..5).map(|_| random_qp(&mut rng, &mut ws)).collect();
    for (i, qp) in qps.iter().enumerate() {
        let rep = ws.solve(qp);
        assert_eq!(rep.status, StageQpStatus::Optimal);
        let active = (0..N)
            .flat_map(|k| (0..NU).map(move |j| (k, j)))
            .filter(|&(k, j)| (ws.inputs()[k][j].abs() - qp.u_ub[k][j]).abs() < 1e-6)
            .count();
        let times: Vec<f64> = (0..200)
            .map(|_| {
                let t = ThreadTime::now();
                black_box(ws.solve(black_box(qp)));
                t.elapsed().as_secs_f64() * 1e6
            })
            .collect();
        let m = median(times);
        println!(
            "QP {i}: {} iterations, {active} of {} inputs at a bound; median {m:.1} us per solve, {:.2} us per iteration",
            rep.iterations,
            N * NU,
            m / rep.iterations as f64
        );
    }
    // Neighbouring QPs, as an SQP's consecutive subproblems: linear terms,
    // x0 and the upper bounds moved by up to 1 %.
    let neighbours: Vec<Box<Qp>> = qps
        .iter()
        .map(|qp| {
            let mut q = qp.clone();
            for v in q
                .q_lin
                .as_flattened_mut()
                .iter_mut()
                .chain(q.r_lin.as_flattened_mut())
            {
                *v += 0.01 * rng.uniform(-1.0, 1.0);
            }
            for v in q.x0.iter_mut() {
                *v += 0.01 * rng.uniform(-1.0, 1.0);
            }
            for v in q.u_ub.as_flattened_mut() {
                *v += 0.01 * rng.uniform(0.0, 1.0);
            }
            q
        })
        .collect();
    for (i, (qp, nb)) in qps.iter().zip(&neighbours).enumerate() {
        ws.solve(qp);
        let mut iters = 0;
        let times: Vec<f64> = (0..200)
            .map(|r| {
                let q = if r & 1 == 0 { nb } else { qp };
                let t = ThreadTime::now();
                let rep = black_box(ws.solve_warm(black_box(q)));
                let dt = t.elapsed().as_secs_f64() * 1e6;
                assert_eq!(rep.status, StageQpStatus::Optimal);
                iters += rep.iterations;
                dt
            })
            .collect();
        println!(
            "QP {i}, warm from its neighbour's solution: {:.1} iterations, median {:.1} us per solve",
            iters as f64 / 200.0,
            median(times)
        );
    }
    let mut c = Criterion::default().configure_from_args();
    c.bench_function("stage_qp 12x4 N=40 (5 random QPs, per solve)", |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % qps.len();
            black_box(ws.solve(black_box(&qps[i])))
        })
    });
    c.bench_function(
        "stage_qp 12x4 N=40 warm (neighbouring QPs alternately)",
        |b| {
            // A QP and its neighbour alternately; the pair changes every 64
            // solves (only that solve starts from an unrelated QP's solution).
            let mut i = 0usize;
            b.iter(|| {
                i += 1;
                let pair = (i / 64) % qps.len();
                let q = if i & 1 == 0 {
                    &qps[pair]
                } else {
                    &neighbours[pair]
                };
                black_box(ws.solve_warm(black_box(q)))
            })
        },
    );
    c.final_summary();
}
