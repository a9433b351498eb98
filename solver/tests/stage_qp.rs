//! Tests of the stage-structured QP (`dnmpc_solver::riccati`): the KKT
//! conditions of the returned solution checked directly, agreement with an
//! independent dense solution of the condensed QP, degenerate and
//! infeasible problems, invalid data.

// Dense reference arithmetic reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

use dnmpc_solver::{StageQp, StageQpOptions, StageQpReport, StageQpSolver, StageQpStatus};
use rand::{RngExt, SeedableRng};

/// The global allocator, counting this thread's allocations (to check that
/// a solve allocates nothing).
struct Counting;

thread_local! {
    static ALLOCATIONS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

// SAFETY: forwards to the system allocator; the counter is a plain
// thread-local cell without a destructor.
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { std::alloc::System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

/// rand's `XorShiftRng`, seeded, as every test of the workspace draws.
struct Rng(rand_xorshift::XorShiftRng);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(rand_xorshift::XorShiftRng::seed_from_u64(seed))
    }

    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.0.random::<f64>()
    }

    /// True with probability p.
    fn chance(&mut self, p: f64) -> bool {
        self.uniform(0.0, 1.0) < p
    }
}

type Qp<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
> = StageQp<NX, NU, NSB, NIC, N, N1>;
type Ws<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
> = StageQpSolver<NX, NU, NSB, NIC, N, N1>;

fn new_qp<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>() -> Box<Qp<NX, NU, NSB, NIC, N, N1>> {
    let mut b = Box::<Qp<NX, NU, NSB, NIC, N, N1>>::new_uninit();
    StageQp::init_in(&mut b);
    // SAFETY: `init_in` initialised every field.
    unsafe { b.assume_init() }
}

fn new_solver<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>() -> Box<Ws<NX, NU, NSB, NIC, N, N1>> {
    with_options(StageQpOptions::default())
}

/// Options for comparing primal solutions: at a weakly active constraint
/// (multiplier and slack both zero at the solution) an interior point's
/// primal error is of the order sqrt(mu), so the complementarity tolerance
/// is 1e-12 for an agreement of u to ~1e-6.
const TIGHT: StageQpOptions = StageQpOptions {
    max_iterations: 50,
    tol_stationarity: 1e-10,
    tol_feasibility: 1e-10,
    tol_complementarity: 1e-12,
};

fn with_options<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    o: StageQpOptions,
) -> Box<Ws<NX, NU, NSB, NIC, N, N1>> {
    let mut b = Box::<Ws<NX, NU, NSB, NIC, N, N1>>::new_uninit();
    StageQpSolver::init_in(&mut b, o);
    // SAFETY: `init_in` initialised every field.
    unsafe { b.assume_init() }
}

/// Random dynamics (A near the identity, B, c), positive definite stage
/// blocks [Q S'; S R], linear terms, x0, rows D and the bounded states;
/// no bounds yet.
fn random_qp<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    rng: &mut Rng,
) -> Box<Qp<NX, NU, NSB, NIC, N, N1>> {
    let mut qp = new_qp::<NX, NU, NSB, NIC, N, N1>();
    let nz = NX + NU;
    for k in 0..N1 {
        // W = G G' / nz + 0.1 I, G random nz x nz.
        let g: Vec<Vec<f64>> = (0..nz)
            .map(|_| (0..nz).map(|_| rng.uniform(-1.0, 1.0)).collect())
            .collect();
        let mut w = vec![vec![0.0; nz]; nz];
        for i in 0..nz {
            for j in 0..nz {
                w[i][j] = (0..nz).map(|l| g[i][l] * g[j][l]).sum::<f64>() / nz as f64;
            }
            w[i][i] += 0.1;
        }
        for i in 0..NX {
            for j in 0..NX {
                qp.q[k][i][j] = w[i][j];
            }
            qp.q_lin[k][i] = rng.uniform(-1.0, 1.0);
        }
        if k < N {
            for i in 0..NU {
                for j in 0..NU {
                    qp.r[k][i][j] = w[NX + i][NX + j];
                }
                for j in 0..NX {
                    qp.s[k][i][j] = w[NX + i][j];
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
    for r in 0..NIC {
        for i in 0..NU {
            qp.d[r][i] = rng.uniform(-1.0, 1.0);
        }
    }
    for i in 0..NSB {
        qp.x_idx[i] = (i * 7 + 3) % NX;
        qp.soft_l1[i] = rng.uniform(0.5, 2.0);
        qp.soft_l2[i] = rng.uniform(0.5, 2.0);
    }
    qp
}

/// Bounds around the unconstrained solution (x_unc, u_unc) so that some are
/// active, yet with the feasible point (x_f, u_f) strictly inside: each
/// bound sits at +/- max(|unconstrained value| times a factor in [0.4, 2),
/// |feasible value| + 0.05) (or is absent with probability `p_off`); soft
/// with probability `p_soft`. The feasible point is the trajectory of
/// u_f = u_unc / 4.
fn add_bounds<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    rng: &mut Rng,
    qp: &mut Qp<NX, NU, NSB, NIC, N, N1>,
    x_unc: &[[f64; NX]; N1],
    u_unc: &[[f64; NU]; N],
    p_off: f64,
    p_soft: f64,
) {
    let mut u_f = *u_unc;
    for v in u_f.as_flattened_mut() {
        *v *= 0.25;
    }
    let mut x_f = [[0.0; NX]; N1];
    x_f[0] = qp.x0;
    for k in 0..N {
        for i in 0..NX {
            x_f[k + 1][i] = qp.c[k][i]
                + (0..NX).map(|j| qp.a[k][i][j] * x_f[k][j]).sum::<f64>()
                + (0..NU).map(|j| qp.b[k][i][j] * u_f[k][j]).sum::<f64>();
        }
    }
    let bound = |rng: &mut Rng, v: f64, f: f64| -> (f64, f64) {
        let w = (v.abs() * rng.uniform(0.4, 2.0)).max(f.abs() + 0.05);
        let lo = if rng.chance(p_off) {
            f64::NEG_INFINITY
        } else {
            -w
        };
        let hi = if rng.chance(p_off) { f64::INFINITY } else { w };
        (lo, hi)
    };
    for k in 0..N {
        for j in 0..NU {
            (qp.u_lb[k][j], qp.u_ub[k][j]) = bound(rng, u_unc[k][j], u_f[k][j]);
        }
        for r in 0..NIC {
            let g: f64 = (0..NU).map(|i| qp.d[r][i] * u_unc[k][i]).sum();
            let gf: f64 = (0..NU).map(|i| qp.d[r][i] * u_f[k][i]).sum();
            (qp.d_lb[k][r], qp.d_ub[k][r]) = bound(rng, g, gf);
        }
    }
    for k in 1..N1 {
        for i in 0..NSB {
            let c = qp.x_idx[i];
            (qp.x_lb[k][i], qp.x_ub[k][i]) = bound(rng, x_unc[k][c], x_f[k][c]);
        }
    }
    for i in 0..NSB {
        qp.soft[i] = rng.chance(p_soft);
    }
}

/// The KKT conditions of the solution in `ws`, evaluated here from the
/// data: (stationarity, primal infeasibility, dual infeasibility,
/// complementarity), infinity norms.
fn kkt<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    qp: &Qp<NX, NU, NSB, NIC, N, N1>,
    ws: &Ws<NX, NU, NSB, NIC, N, N1>,
) -> [f64; 4] {
    let (x, u, s, pi) = (ws.states(), ws.inputs(), ws.slacks(), ws.costates());
    let (lul, luu) = ws.input_bound_multipliers();
    let (lxl, lxu) = ws.state_bound_multipliers();
    let (ldl, ldu) = ws.row_multipliers();
    let ls = ws.slack_multipliers();
    let (mut stat, mut prim, mut dual, mut comp) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    // x_0 is the given one.
    for i in 0..NX {
        prim = prim.max((x[0][i] - qp.x0[i]).abs());
    }
    // One inequality lo <= g (+ s), g <= hi (+ s) with multipliers.
    let mut side = |g: f64, lo: f64, hi: f64, sl: f64, ml: f64, mu: f64| {
        for (v, m, on) in [
            (g - lo + sl, ml, lo.is_finite()),
            (hi - g + sl, mu, hi.is_finite()),
        ] {
            if on {
                prim = prim.max(-v);
                comp = comp.max((m * v).abs());
            } else {
                // An absent bound has no multiplier.
                dual = dual.max(m.abs());
            }
            dual = dual.max(-m);
        }
    };
    for k in 0..N {
        for j in 0..NU {
            side(
                u[k][j],
                qp.u_lb[k][j],
                qp.u_ub[k][j],
                0.0,
                lul[k][j],
                luu[k][j],
            );
        }
        for r in 0..NIC {
            let g: f64 = (0..NU).map(|i| qp.d[r][i] * u[k][i]).sum();
            side(g, qp.d_lb[k][r], qp.d_ub[k][r], 0.0, ldl[k][r], ldu[k][r]);
        }
    }
    for k in 1..N1 {
        for i in 0..NSB {
            let sl = if qp.soft[i] { s[k][i] } else { 0.0 };
            side(
                x[k][qp.x_idx[i]],
                qp.x_lb[k][i],
                qp.x_ub[k][i],
                sl,
                lxl[k][i],
                lxu[k][i],
            );
        }
    }
    // Dynamics.
    for k in 0..N {
        for i in 0..NX {
            let mut v = qp.c[k][i] - x[k + 1][i];
            for j in 0..NX {
                v += qp.a[k][i][j] * x[k][j];
            }
            for j in 0..NU {
                v += qp.b[k][i][j] * u[k][j];
            }
            prim = prim.max(v.abs());
        }
    }
    // Slacks: s >= 0, stationarity c1 + 2 c2 s - lam_l - lam_u - lam_s = 0,
    // lam_s s = 0 (no slack where the bound is hard or absent).
    for k in 0..N1 {
        for i in 0..NSB {
            let on =
                k >= 1 && qp.soft[i] && (qp.x_lb[k][i].is_finite() || qp.x_ub[k][i].is_finite());
            if on {
                prim = prim.max(-s[k][i]);
                dual = dual.max(-ls[k][i]);
                comp = comp.max((ls[k][i] * s[k][i]).abs());
                let g = qp.soft_l1[i] + 2.0 * qp.soft_l2[i] * s[k][i]
                    - lxl[k][i]
                    - lxu[k][i]
                    - ls[k][i];
                stat = stat.max(g.abs());
            } else {
                prim = prim.max(s[k][i].abs());
                dual = dual.max(ls[k][i].abs());
            }
        }
    }
    // Gradient of the Lagrangian in x_k (k >= 1) and u_k.
    for k in 1..N1 {
        let mut g = [0.0; NX];
        for i in 0..NX {
            g[i] = qp.q_lin[k][i] - pi[k - 1][i];
            for j in 0..NX {
                g[i] += qp.q[k][i][j] * x[k][j];
            }
            if k < N {
                for j in 0..NU {
                    g[i] += qp.s[k][j][i] * u[k][j];
                }
                for l in 0..NX {
                    g[i] += qp.a[k][l][i] * pi[k][l];
                }
            }
        }
        for i in 0..NSB {
            g[qp.x_idx[i]] -= lxl[k][i] - lxu[k][i];
        }
        for v in g {
            stat = stat.max(v.abs());
        }
    }
    for k in 0..N {
        for i in 0..NU {
            let mut g = qp.r_lin[k][i] - (lul[k][i] - luu[k][i]);
            for j in 0..NU {
                g += qp.r[k][i][j] * u[k][j];
            }
            for j in 0..NX {
                g += qp.s[k][i][j] * x[k][j];
            }
            for l in 0..NX {
                g += qp.b[k][l][i] * pi[k][l];
            }
            for r in 0..NIC {
                g -= qp.d[r][i] * (ldl[k][r] - ldu[k][r]);
            }
            stat = stat.max(g.abs());
        }
    }
    [stat, prim, dual, comp]
}

/// Solves and asserts an optimal status and the KKT conditions to `tol`.
fn solve_checked<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    qp: &Qp<NX, NU, NSB, NIC, N, N1>,
    ws: &mut Ws<NX, NU, NSB, NIC, N, N1>,
    tol: f64,
    what: &str,
) -> StageQpReport {
    let rep = ws.solve(qp);
    assert_eq!(rep.status, StageQpStatus::Optimal, "{what}: {rep:?}");
    let r = kkt(qp, ws);
    assert!(
        r.iter().all(|v| *v <= tol),
        "{what}: KKT (stat, prim, dual, comp) = {r:?}, {rep:?}"
    );
    rep
}

/// Number of active bound sides (value within 1e-7 of a finite bound).
fn active_sides<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    qp: &Qp<NX, NU, NSB, NIC, N, N1>,
    ws: &Ws<NX, NU, NSB, NIC, N, N1>,
) -> (usize, usize, usize) {
    let (x, u) = (ws.states(), ws.inputs());
    let near = |v: f64, b: f64| b.is_finite() && (v - b).abs() < 1e-7;
    let mut nu = 0;
    let mut nx = 0;
    let mut nr = 0;
    for k in 0..N {
        for j in 0..NU {
            nu += near(u[k][j], qp.u_lb[k][j]) as usize + near(u[k][j], qp.u_ub[k][j]) as usize;
        }
        for r in 0..NIC {
            let g: f64 = (0..NU).map(|i| qp.d[r][i] * u[k][i]).sum();
            nr += near(g, qp.d_lb[k][r]) as usize + near(g, qp.d_ub[k][r]) as usize;
        }
    }
    for k in 1..N1 {
        for i in 0..NSB {
            let v = x[k][qp.x_idx[i]] + if qp.soft[i] { ws.slacks()[k][i] } else { 0.0 };
            let w = x[k][qp.x_idx[i]] - if qp.soft[i] { ws.slacks()[k][i] } else { 0.0 };
            nx += near(w, qp.x_ub[k][i]) as usize + near(v, qp.x_lb[k][i]) as usize;
        }
    }
    (nu, nx, nr)
}

// ---------------------------------------------------------------------------
// The dense reference: states eliminated, variables w = (u, slacks).
// ---------------------------------------------------------------------------

/// The condensed QP min 1/2 w' H w + g' w s.t. a_i' w <= b_i, in plain
/// dense arithmetic; `nv` inputs first, then one slack per soft bound.
struct Dense {
    nv: usize,
    h: Vec<Vec<f64>>,
    g: Vec<f64>,
    a: Vec<Vec<f64>>,
    b: Vec<f64>,
}

/// Condenses the QP: x_k = x^0_k + G_k u by simulating the dynamics (from
/// u = 0 and along each input's unit vector), then the cost and the
/// constraints in w. Returns also the order of the constraints as
/// (group, side, stage, index): group 0 input box, 1 state bound, 2 row, 3 s >= 0.
fn condense<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    qp: &Qp<NX, NU, NSB, NIC, N, N1>,
) -> (Dense, Vec<(usize, usize, usize, usize)>) {
    let nv = N * NU;
    let simulate = |u: &[f64], affine: bool| -> Vec<Vec<f64>> {
        let mut xs = vec![vec![0.0; NX]; N1];
        if affine {
            xs[0] = qp.x0.to_vec();
        }
        for k in 0..N {
            for i in 0..NX {
                let mut v = if affine { qp.c[k][i] } else { 0.0 };
                for j in 0..NX {
                    v += qp.a[k][i][j] * xs[k][j];
                }
                for j in 0..NU {
                    v += qp.b[k][i][j] * u[k * NU + j];
                }
                xs[k + 1][i] = v;
            }
        }
        xs
    };
    let x0s = simulate(&vec![0.0; nv], true);
    // gcol[v][k] = dx_k / du_v.
    let gcol: Vec<Vec<Vec<f64>>> = (0..nv)
        .map(|v| {
            let mut e = vec![0.0; nv];
            e[v] = 1.0;
            simulate(&e, false)
        })
        .collect();
    // Slack variables.
    let mut slack_of = vec![vec![usize::MAX; NSB]; N1];
    let mut nw = nv;
    for k in 1..N1 {
        for i in 0..NSB {
            if qp.soft[i] && (qp.x_lb[k][i].is_finite() || qp.x_ub[k][i].is_finite()) {
                slack_of[k][i] = nw;
                nw += 1;
            }
        }
    }
    let mut h = vec![vec![0.0; nw]; nw];
    let mut g = vec![0.0; nw];
    // Stage k: z_k = [x_k; u_k] = z0 + M u, cost 1/2 z' W z + w' z.
    for k in 1..N1 {
        // dz/du columns (only x part for k = N).
        let nz = if k < N { NX + NU } else { NX };
        let m: Vec<Vec<f64>> = (0..nz)
            .map(|i| {
                (0..nv)
                    .map(|v| {
                        if i < NX {
                            gcol[v][k][i]
                        } else {
                            (v == k * NU + i - NX) as u8 as f64
                        }
                    })
                    .collect()
            })
            .collect();
        let z0: Vec<f64> = (0..nz)
            .map(|i| if i < NX { x0s[k][i] } else { 0.0 })
            .collect();
        let wm = |i: usize, j: usize| -> f64 {
            match (i < NX, j < NX) {
                (true, true) => qp.q[k][i][j],
                (false, false) => qp.r[k][i - NX][j - NX],
                (false, true) => qp.s[k][i - NX][j],
                (true, false) => qp.s[k][j - NX][i],
            }
        };
        let wl = |i: usize| {
            if i < NX {
                qp.q_lin[k][i]
            } else {
                qp.r_lin[k][i - NX]
            }
        };
        // W M and the gradient W z0 + w.
        let mut wmm = vec![vec![0.0; nv]; nz];
        let mut gz = vec![0.0; nz];
        for i in 0..nz {
            gz[i] = wl(i);
            for j in 0..nz {
                let wij = wm(i, j);
                gz[i] += wij * z0[j];
                for v in 0..nv {
                    wmm[i][v] += wij * m[j][v];
                }
            }
        }
        for a in 0..nv {
            for i in 0..nz {
                if m[i][a] != 0.0 {
                    for bb in 0..nv {
                        h[a][bb] += m[i][a] * wmm[i][bb];
                    }
                    g[a] += m[i][a] * gz[i];
                }
            }
        }
    }
    // Stage 0: x_0 fixed; [x0; u_0]: R_0 and S_0 x0 + r_0.
    for i in 0..NU {
        for j in 0..NU {
            h[i][j] += qp.r[0][i][j];
        }
        g[i] += qp.r_lin[0][i];
        for j in 0..NX {
            g[i] += qp.s[0][i][j] * qp.x0[j];
        }
    }
    for k in 1..N1 {
        for i in 0..NSB {
            let sv = slack_of[k][i];
            if sv != usize::MAX {
                h[sv][sv] = 2.0 * qp.soft_l2[i];
                g[sv] = qp.soft_l1[i];
            }
        }
    }
    let mut a = Vec::new();
    let mut b = Vec::new();
    let mut ids = Vec::new();
    let mut push = |row: Vec<f64>, rhs: f64, id: (usize, usize, usize, usize)| {
        a.push(row);
        b.push(rhs);
        ids.push(id);
    };
    for k in 0..N {
        for j in 0..NU {
            let v = k * NU + j;
            if qp.u_lb[k][j].is_finite() {
                let mut row = vec![0.0; nw];
                row[v] = -1.0;
                push(row, -qp.u_lb[k][j], (0, 0, k, j));
            }
            if qp.u_ub[k][j].is_finite() {
                let mut row = vec![0.0; nw];
                row[v] = 1.0;
                push(row, qp.u_ub[k][j], (0, 1, k, j));
            }
        }
        for r in 0..NIC {
            if qp.d_lb[k][r].is_finite() {
                let mut row = vec![0.0; nw];
                for i in 0..NU {
                    row[k * NU + i] = -qp.d[r][i];
                }
                push(row, -qp.d_lb[k][r], (2, 0, k, r));
            }
            if qp.d_ub[k][r].is_finite() {
                let mut row = vec![0.0; nw];
                for i in 0..NU {
                    row[k * NU + i] = qp.d[r][i];
                }
                push(row, qp.d_ub[k][r], (2, 1, k, r));
            }
        }
    }
    for k in 1..N1 {
        for i in 0..NSB {
            let c = qp.x_idx[i];
            let sv = slack_of[k][i];
            if qp.x_lb[k][i].is_finite() {
                // -(x0 + G u) - s <= -lo
                let mut row: Vec<f64> = (0..nw)
                    .map(|v| if v < nv { -gcol[v][k][c] } else { 0.0 })
                    .collect();
                if sv != usize::MAX {
                    row[sv] = -1.0;
                }
                push(row, x0s[k][c] - qp.x_lb[k][i], (1, 0, k, i));
            }
            if qp.x_ub[k][i].is_finite() {
                let mut row: Vec<f64> = (0..nw)
                    .map(|v| if v < nv { gcol[v][k][c] } else { 0.0 })
                    .collect();
                if sv != usize::MAX {
                    row[sv] = -1.0;
                }
                push(row, qp.x_ub[k][i] - x0s[k][c], (1, 1, k, i));
            }
            if sv != usize::MAX {
                let mut row = vec![0.0; nw];
                row[sv] = -1.0;
                push(row, 0.0, (3, 0, k, i));
            }
        }
    }
    (Dense { nv, h, g, a, b }, ids)
}

/// Solves M z = r by Gaussian elimination with partial pivoting; None if singular.
fn dense_solve(mut m: Vec<Vec<f64>>, mut r: Vec<f64>) -> Option<Vec<f64>> {
    let n = r.len();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))?;
        if m[p][c].abs() < 1e-13 {
            return None;
        }
        m.swap(c, p);
        r.swap(c, p);
        for i in c + 1..n {
            let f = m[i][c] / m[c][c];
            if f != 0.0 {
                for j in c..n {
                    m[i][j] -= f * m[c][j];
                }
                r[i] -= f * r[c];
            }
        }
    }
    let mut z = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|j| m[i][j] * z[j]).sum();
        z[i] = (r[i] - s) / m[i][i];
    }
    Some(z)
}

/// The solution of the dense QP on the active set `act` by its KKT system
/// [H A'; A 0] (w, y) = (-g, b), verified to be optimal (A w <= b, y >= 0,
/// to `tol`): with H positive definite that point is the unique minimiser,
/// whichever method proposed the set.
fn dense_on_active_set(d: &Dense, act: &[usize], tol: f64) -> Vec<f64> {
    let nw = d.g.len();
    let n = nw + act.len();
    let mut m = vec![vec![0.0; n]; n];
    let mut r = vec![0.0; n];
    for i in 0..nw {
        m[i][..nw].copy_from_slice(&d.h[i]);
        r[i] = -d.g[i];
    }
    for (p, &c) in act.iter().enumerate() {
        for i in 0..nw {
            m[nw + p][i] = d.a[c][i];
            m[i][nw + p] = d.a[c][i];
        }
        r[nw + p] = d.b[c];
    }
    let z = dense_solve(m, r).expect("the active set's KKT matrix is regular");
    for (p, _) in act.iter().enumerate() {
        assert!(
            z[nw + p] >= -tol,
            "dense reference: negative multiplier {}",
            z[nw + p]
        );
    }
    for c in 0..d.b.len() {
        let v: f64 = (0..nw).map(|i| d.a[c][i] * z[i]).sum();
        assert!(
            v <= d.b[c] + tol,
            "dense reference: constraint {c} violated by {}",
            v - d.b[c]
        );
    }
    z[..nw].to_vec()
}

/// The dense reference solution of the QP in `ws`'s solution's active set
/// (constraints whose multiplier exceeds their slack), verified, compared
/// with `ws`'s inputs; returns the largest difference.
fn compare_with_dense<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    qp: &Qp<NX, NU, NSB, NIC, N, N1>,
    ws: &Ws<NX, NU, NSB, NIC, N, N1>,
) -> f64 {
    let (d, ids) = condense(qp);
    let (lul, luu) = ws.input_bound_multipliers();
    let (lxl, lxu) = ws.state_bound_multipliers();
    let (ldl, ldu) = ws.row_multipliers();
    let ls = ws.slack_multipliers();
    // w of the stage solution.
    let mut w = vec![0.0; d.g.len()];
    for k in 0..N {
        w[k * NU..(k + 1) * NU].copy_from_slice(&ws.inputs()[k]);
    }
    let mut next = d.nv;
    for k in 1..N1 {
        for i in 0..NSB {
            if qp.soft[i] && (qp.x_lb[k][i].is_finite() || qp.x_ub[k][i].is_finite()) {
                w[next] = ws.slacks()[k][i];
                next += 1;
            }
        }
    }
    let mut act = Vec::new();
    for (c, &(grp, side, k, j)) in ids.iter().enumerate() {
        let lam = match (grp, side) {
            (0, 0) => lul[k][j],
            (0, _) => luu[k][j],
            (1, 0) => lxl[k][j],
            (1, _) => lxu[k][j],
            (2, 0) => ldl[k][j],
            (2, _) => ldu[k][j],
            _ => ls[k][j],
        };
        let slack = d.b[c] - (0..w.len()).map(|i| d.a[c][i] * w[i]).sum::<f64>();
        if lam > slack {
            act.push(c);
        }
    }
    let wref = dense_on_active_set(&d, &act, 1e-8);
    (0..d.nv)
        .map(|v| (wref[v] - w[v]).abs())
        .fold(0.0, f64::max)
}

// ---------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------

/// The unconstrained solution (no bounds) of a random QP, for placing bounds.
fn unconstrained<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    qp: &Qp<NX, NU, NSB, NIC, N, N1>,
    ws: &mut Ws<NX, NU, NSB, NIC, N, N1>,
) -> ([[f64; NX]; N1], [[f64; NU]; N]) {
    let rep = ws.solve(qp);
    assert_eq!(rep.status, StageQpStatus::Optimal);
    (*ws.states(), *ws.inputs())
}

#[test]
fn unconstrained_matches_the_dense_solve() {
    let mut rng = Rng::new(11);
    let mut ws = new_solver::<5, 3, 0, 0, 12, 13>();
    for trial in 0..5 {
        let qp = random_qp::<5, 3, 0, 0, 12, 13>(&mut rng);
        let rep = solve_checked(&qp, &mut ws, 1e-9, "unconstrained");
        assert_eq!(
            rep.iterations, 1,
            "one Newton step solves an equality-constrained QP"
        );
        let (d, ids) = condense(&qp);
        assert!(ids.is_empty());
        let u = dense_solve(d.h.clone(), d.g.iter().map(|v| -v).collect()).unwrap();
        let err = (0..d.nv)
            .map(|v| (u[v] - ws.inputs()[v / 3][v % 3]).abs())
            .fold(0.0, f64::max);
        eprintln!("unconstrained trial {trial}: |u - u_dense| = {err:.2e}");
        assert!(err < 1e-10, "trial {trial}: {err}");
    }
}

#[test]
fn random_small_qps_satisfy_kkt() {
    let mut rng = Rng::new(2024);
    let mut ws = new_solver::<3, 2, 2, 1, 6, 7>();
    let mut iters = Vec::new();
    let mut active = 0;
    for trial in 0..200 {
        let mut qp = random_qp::<3, 2, 2, 1, 6, 7>(&mut rng);
        let (xu, uu) = unconstrained(&qp, &mut ws);
        add_bounds(&mut rng, &mut qp, &xu, &uu, 0.2, 0.4);
        let rep = solve_checked(&qp, &mut ws, 1e-7, &format!("trial {trial}"));
        let (a, b, c) = active_sides(&qp, &ws);
        active += a + b + c;
        iters.push(rep.iterations);
    }
    iters.sort();
    eprintln!(
        "small random QPs: iterations min {} median {} max {}, {} active sides",
        iters[0],
        iters[iters.len() / 2],
        iters[iters.len() - 1],
        active
    );
    assert!(active > 200, "the bounds should be active in places");
}

#[test]
fn random_qps_agree_with_the_dense_condensed_qp() {
    let mut rng = Rng::new(77);
    let mut ws = with_options::<4, 2, 3, 1, 10, 11>(TIGHT);
    let mut worst: f64 = 0.0;
    let mut iters = Vec::new();
    for trial in 0..200 {
        let mut qp = random_qp::<4, 2, 3, 1, 10, 11>(&mut rng);
        let (xu, uu) = unconstrained(&qp, &mut ws);
        add_bounds(&mut rng, &mut qp, &xu, &uu, 0.2, 0.4);
        let rep = solve_checked(&qp, &mut ws, 1e-7, &format!("trial {trial}"));
        iters.push(rep.iterations);
        let err = compare_with_dense(&qp, &ws);
        if err > 1e-7 {
            eprintln!("trial {trial}: {rep:?} err {err:.2e}");
        }
        worst = worst.max(err);
        assert!(err < 1e-6, "trial {trial}: |u - u_dense| = {err}");
    }
    iters.sort();
    eprintln!(
        "dense agreement: max |u - u_dense| = {worst:.2e}; iterations median {} max {}",
        iters[iters.len() / 2],
        iters[iters.len() - 1]
    );
}

/// Random QPs at CNMPC-F's sizes (12 states, 4 inputs, N = 40, 10 bounded
/// states) with `NIC` input rows: the KKT conditions with the default
/// options, the agreement with the dense condensed QP with `TIGHT`.
fn cnmpc_f_trials<const NIC: usize>(seed: u64, trials: usize) {
    let mut rng = Rng::new(seed);
    let mut ws = new_solver::<12, 4, 10, NIC, 40, 41>();
    let mut tight = with_options::<12, 4, 10, NIC, 40, 41>(TIGHT);
    for trial in 0..trials {
        let mut qp = random_qp::<12, 4, 10, NIC, 40, 41>(&mut rng);
        for i in 0..10 {
            qp.x_idx[i] = i + 2 * (i >= 6) as usize;
        }
        let (xu, uu) = unconstrained(&qp, &mut ws);
        add_bounds(&mut rng, &mut qp, &xu, &uu, 0.3, 0.5);
        let rep = solve_checked(&qp, &mut ws, 1e-7, &format!("trial {trial}"));
        let (a, b, c) = active_sides(&qp, &ws);
        assert!(
            a > 0 && b > 0 && (NIC == 0 || c > 0),
            "trial {trial}: active inputs {a}, states {b}, rows {c}"
        );
        let rep_t = solve_checked(&qp, &mut tight, 1e-9, &format!("tight, trial {trial}"));
        let err = compare_with_dense(&qp, &tight);
        eprintln!(
            "CNMPC-F sizes, {NIC} rows, trial {trial}: {} iterations ({} tight), {a} input, {b} state and {c} row bound sides active, |u - u_dense| = {err:.2e}",
            rep.iterations, rep_t.iterations
        );
        assert!(err < 1e-6, "trial {trial}: {err}");
    }
}

#[test]
fn cnmpc_f_sizes() {
    cnmpc_f_trials::<0>(12_440, 8);
}

#[test]
fn cnmpc_f_sizes_with_input_rows() {
    cnmpc_f_trials::<4>(4_412, 4);
}

/// Q_k positive semidefinite and singular (weights on 4 of the 12 states
/// only, no cross terms), as a Gauss-Newton Hessian of outputs gives.
#[test]
fn singular_state_weights() {
    let mut rng = Rng::new(31);
    let mut ws = new_solver::<12, 4, 10, 0, 40, 41>();
    let mut tight = with_options::<12, 4, 10, 0, 40, 41>(TIGHT);
    for trial in 0..4 {
        let mut qp = random_qp::<12, 4, 10, 0, 40, 41>(&mut rng);
        for k in 0..41 {
            qp.q[k] = [[0.0; 12]; 12];
            for i in [0, 1, 2, 8] {
                qp.q[k][i][i] = rng.uniform(0.5, 2.0);
            }
            if k < 40 {
                qp.s[k] = [[0.0; 12]; 4];
            }
        }
        for i in 0..10 {
            qp.x_idx[i] = i + 2 * (i >= 6) as usize;
        }
        let (xu, uu) = unconstrained(&qp, &mut ws);
        add_bounds(&mut rng, &mut qp, &xu, &uu, 0.3, 0.5);
        let rep = solve_checked(&qp, &mut ws, 1e-7, &format!("trial {trial}"));
        solve_checked(&qp, &mut tight, 1e-9, &format!("tight, trial {trial}"));
        let err = compare_with_dense(&qp, &tight);
        eprintln!(
            "singular Q trial {trial}: {} iterations, |u - u_dense| = {err:.2e}",
            rep.iterations
        );
        assert!(err < 1e-6, "trial {trial}: {err}");
    }
}

/// A corner with more active constraints than inputs: the box u in [-1, 1]^2
/// and the rows u_1 + u_2 <= 2, u_1 - u_2 <= 0 all active at (1, 1), where a
/// strong linear cost pushes the inputs; the same inputs as with the box alone.
#[test]
fn corner_with_more_active_constraints_than_inputs() {
    let mut rng = Rng::new(17);
    let mut ws = with_options::<3, 2, 0, 2, 6, 7>(TIGHT);
    let mut ws_box = with_options::<3, 2, 0, 0, 6, 7>(TIGHT);
    for trial in 0..10 {
        let base = random_qp::<3, 2, 0, 0, 6, 7>(&mut rng);
        let mut boxed = base.clone();
        for k in 0..6 {
            boxed.u_lb[k] = [-1.0; 2];
            boxed.u_ub[k] = [1.0; 2];
            boxed.r_lin[k] = [-60.0, -50.0];
        }
        solve_checked(&*boxed, &mut ws_box, 1e-9, &format!("box, trial {trial}"));
        let mut rows = new_qp::<3, 2, 0, 2, 6, 7>();
        rows.a = boxed.a;
        rows.b = boxed.b;
        rows.c = boxed.c;
        rows.q = boxed.q;
        rows.s = boxed.s;
        rows.r = boxed.r;
        rows.q_lin = boxed.q_lin;
        rows.r_lin = boxed.r_lin;
        rows.x0 = boxed.x0;
        rows.u_lb = boxed.u_lb;
        rows.u_ub = boxed.u_ub;
        rows.d = [[1.0, 1.0], [1.0, -1.0]];
        for k in 0..6 {
            rows.d_ub[k] = [2.0, 0.0];
        }
        let rep = solve_checked(&*rows, &mut ws, 1e-9, &format!("rows, trial {trial}"));
        let (a, _, c) = active_sides(&*rows, &ws);
        let err = (0..6)
            .flat_map(|k| (0..2).map(move |j| (k, j)))
            .map(|(k, j)| (ws.inputs()[k][j] - ws_box.inputs()[k][j]).abs())
            .fold(0.0, f64::max);
        if trial < 3 {
            eprintln!(
                "corner trial {trial}: {} iterations, {a} box and {c} row sides active, |u - u_box| = {err:.2e}",
                rep.iterations
            );
        }
        assert!(
            a == 12 && c == 12,
            "trial {trial}: {a} box, {c} rows active"
        );
        assert!(err < 1e-6, "trial {trial}: {err}");
    }
}

/// x_1[0] = u_0[0] (row 0 of A_0 and c_0 zero, B_0 row 0 = e_0): a state
/// bound at stage 1 on x[0] and the input box of u_0[0] at the same value.
fn coupled_qp(rng: &mut Rng) -> Box<Qp<3, 2, 1, 0, 5, 6>> {
    let mut qp = random_qp::<3, 2, 1, 0, 5, 6>(rng);
    qp.a[0][0] = [0.0; 3];
    qp.b[0][0] = [1.0, 0.0];
    qp.c[0][0] = 0.0;
    qp.x_idx[0] = 0;
    qp
}

#[test]
fn state_bound_and_input_box_active_together() {
    let mut rng = Rng::new(5);
    let mut ws = new_solver::<3, 2, 1, 0, 5, 6>();
    for trial in 0..10 {
        let mut qp = coupled_qp(&mut rng);
        qp.u_ub[0][0] = 0.5;
        qp.x_ub[1][0] = 0.5;
        qp.r_lin[0][0] = -50.0; // pushes u_0[0] up
        let rep = solve_checked(&qp, &mut ws, 1e-7, &format!("trial {trial}"));
        let u00 = ws.inputs()[0][0];
        let x10 = ws.states()[1][0];
        assert!(
            (u00 - 0.5).abs() < 1e-7 && (x10 - 0.5).abs() < 1e-7,
            "{u00} {x10}"
        );
        let (_, luu) = ws.input_bound_multipliers();
        let (_, lxu) = ws.state_bound_multipliers();
        // The two multipliers share the load; their sum is determined.
        eprintln!(
            "box and state bound together (trial {trial}): {} iterations, lam_u {:.3}, lam_x {:.3}",
            rep.iterations, luu[0][0], lxu[1][0]
        );
        assert!(luu[0][0] + lxu[1][0] > 1.0);
        assert_eq!(
            ws.signed_input_multipliers()[0][0],
            luu[0][0] - ws.input_bound_multipliers().0[0][0]
        );
        assert_eq!(
            ws.signed_state_bound_multipliers()[1][0],
            lxu[1][0] - ws.state_bound_multipliers().0[1][0]
        );
    }
}

#[test]
fn duplicated_and_dependent_constraints() {
    let mut rng = Rng::new(99);
    let mut ws = with_options::<4, 2, 2, 2, 8, 9>(TIGHT);
    let mut ws1 = with_options::<4, 2, 1, 0, 8, 9>(TIGHT);
    for trial in 0..100 {
        // The reference: one state bound on x[1], the input box.
        let mut one = random_qp::<4, 2, 1, 0, 8, 9>(&mut rng);
        one.x_idx = [1];
        one.soft = [false];
        let (xu, uu) = unconstrained(&one, &mut ws1);
        add_bounds(&mut rng, &mut one, &xu, &uu, 0.0, 0.0);
        solve_checked(&one, &mut ws1, 1e-7, &format!("single, trial {trial}"));
        // The same QP with the state bound twice and the rows D = I with the
        // input box's bounds (every active input bound appears twice).
        let mut two = new_qp::<4, 2, 2, 2, 8, 9>();
        two.a = one.a;
        two.b = one.b;
        two.c = one.c;
        two.q = one.q;
        two.s = one.s;
        two.r = one.r;
        two.q_lin = one.q_lin;
        two.r_lin = one.r_lin;
        two.x0 = one.x0;
        two.u_lb = one.u_lb;
        two.u_ub = one.u_ub;
        two.x_idx = [1, 1];
        for k in 0..9 {
            two.x_lb[k] = [one.x_lb[k][0]; 2];
            two.x_ub[k] = [one.x_ub[k][0]; 2];
        }
        two.d = [[1.0, 0.0], [0.0, 1.0]];
        two.d_lb = one.u_lb;
        two.d_ub = one.u_ub;
        let rep = solve_checked(&*two, &mut ws, 1e-7, &format!("doubled, trial {trial}"));
        let err = (0..8)
            .flat_map(|k| (0..2).map(move |j| (k, j)))
            .map(|(k, j)| (ws.inputs()[k][j] - ws1.inputs()[k][j]).abs())
            .fold(0.0, f64::max);
        let (a, b, c) = active_sides(&*two, &ws);
        if trial < 3 {
            eprintln!(
                "doubled constraints trial {trial}: {} iterations, {a}+{c} input and {b} state sides active, |u - u_single| = {err:.2e}",
                rep.iterations
            );
        }
        assert!(err < 1e-6, "trial {trial}: {err}");
    }
}

#[test]
fn fixed_inputs_by_equal_bounds() {
    let mut rng = Rng::new(3);
    let mut ws = new_solver::<3, 2, 1, 0, 6, 7>();
    let mut qp = random_qp::<3, 2, 1, 0, 6, 7>(&mut rng);
    for k in 0..6 {
        qp.u_lb[k][1] = 0.25;
        qp.u_ub[k][1] = 0.25;
    }
    solve_checked(&qp, &mut ws, 1e-7, "fixed");
    for k in 0..6 {
        assert!((ws.inputs()[k][1] - 0.25).abs() < 1e-8);
    }
}

#[test]
fn infeasible_hard_bounds_are_a_status() {
    let mut rng = Rng::new(8);
    let mut ws = new_solver::<3, 2, 1, 0, 5, 6>();
    // x_1[0] = u_0[0] <= 1 but x_1[0] >= 2.
    let mut qp = coupled_qp(&mut rng);
    qp.u_lb[0][0] = -1.0;
    qp.u_ub[0][0] = 1.0;
    qp.x_lb[1][0] = 2.0;
    qp.x_ub[1][0] = 3.0;
    let rep = ws.solve(&qp);
    eprintln!("infeasible: {rep:?}");
    assert_eq!(rep.status, StageQpStatus::Infeasible, "{rep:?}");
    // Made soft, the same bounds are satisfied with a slack of 1.
    qp.soft[0] = true;
    solve_checked(&qp, &mut ws, 1e-7, "soft");
    assert!(ws.slacks()[1][0] > 1.0 - 1e-7);
    // Crossed hard bounds: infeasible without iterating.
    qp.soft[0] = false;
    qp.x_lb[1][0] = 3.5;
    let rep = ws.solve(&qp);
    assert_eq!((rep.status, rep.iterations), (StageQpStatus::Infeasible, 0));
    qp.x_lb[1][0] = 2.0;
    qp.u_lb[2][1] = f64::INFINITY;
    assert_eq!(ws.solve(&qp).status, StageQpStatus::Infeasible);
}

#[test]
fn invalid_data_is_a_status() {
    let mut rng = Rng::new(21);
    let mut ws = new_solver::<3, 2, 1, 1, 5, 6>();
    let base = random_qp::<3, 2, 1, 1, 5, 6>(&mut rng);
    type Spoil = fn(&mut Qp<3, 2, 1, 1, 5, 6>);
    let cases: [(&str, Spoil); 7] = [
        ("NaN in A", |q| q.a[2][1][0] = f64::NAN),
        ("infinite Q", |q| q.q[3][0][0] = f64::INFINITY),
        ("NaN in x0", |q| q.x0[1] = f64::NAN),
        ("NaN bound", |q| q.u_ub[1][0] = f64::NAN),
        ("NaN state bound", |q| q.x_lb[2][0] = f64::NAN),
        ("negative penalty", |q| q.soft_l2[0] = -1.0),
        ("index out of range", |q| q.x_idx[0] = 3),
    ];
    for (what, spoil) in cases {
        let mut qp = base.clone();
        spoil(&mut qp);
        let rep = ws.solve(&qp);
        assert_eq!(
            (rep.status, rep.iterations),
            (StageQpStatus::InvalidData, 0),
            "{what}"
        );
    }
    // An indefinite R_k: the Riccati factorisation fails, reported as a status.
    let mut qp = base.clone();
    qp.r[2] = [[-1.0, 0.0], [0.0, -1.0]];
    qp.b[2] = [[0.0; 2]; 3];
    let rep = ws.solve(&qp);
    assert_eq!(rep.status, StageQpStatus::NumericalFailure, "{rep:?}");
}

#[test]
fn a_solve_does_not_allocate() {
    let mut rng = Rng::new(1);
    let mut ws = new_solver::<12, 4, 10, 4, 40, 41>();
    let mut qp = random_qp::<12, 4, 10, 4, 40, 41>(&mut rng);
    let (xu, uu) = unconstrained(&qp, &mut ws);
    add_bounds(&mut rng, &mut qp, &xu, &uu, 0.3, 0.5);
    let mut bad = qp.clone();
    bad.a[3][2][1] = f64::NAN;
    let mut crossed = qp.clone();
    crossed.u_lb[5][0] = crossed.u_ub[5][0] + 1.0;
    let before = allocations();
    let statuses = [
        ws.solve(&qp).status,
        ws.solve(&bad).status,
        ws.solve(&crossed).status,
    ];
    let after = allocations();
    assert_eq!(
        statuses,
        [
            StageQpStatus::Optimal,
            StageQpStatus::InvalidData,
            StageQpStatus::Infeasible
        ]
    );
    assert_eq!(after - before, 0, "allocations during the solves");
    // The counter does count.
    drop(std::hint::black_box(Box::new(after)));
    assert!(allocations() > after);
}

/// A warm start from the previous QP's solution, on a QP perturbed as an
/// SQP's next one is (linear terms, x0 and bounds moved slightly): the same
/// solution as a cold start.
#[test]
fn warm_start_from_a_neighbouring_qp() {
    let mut rng = Rng::new(404);
    let mut cold = with_options::<12, 4, 10, 0, 40, 41>(TIGHT);
    let mut warm = with_options::<12, 4, 10, 0, 40, 41>(TIGHT);
    let (mut n_cold, mut n_warm) = (0, 0);
    for trial in 0..4 {
        let mut qp = random_qp::<12, 4, 10, 0, 40, 41>(&mut rng);
        for i in 0..10 {
            qp.x_idx[i] = i + 2 * (i >= 6) as usize;
        }
        let (xu, uu) = unconstrained(&qp, &mut cold);
        add_bounds(&mut rng, &mut qp, &xu, &uu, 0.3, 0.5);
        solve_checked(&qp, &mut warm, 1e-9, "first");
        for step in 0..3 {
            let scale = 0.02 / (1 + step) as f64;
            for v in qp
                .q_lin
                .as_flattened_mut()
                .iter_mut()
                .chain(qp.r_lin.as_flattened_mut())
            {
                *v += scale * rng.uniform(-1.0, 1.0);
            }
            for v in qp.x0.iter_mut() {
                *v += scale * rng.uniform(-1.0, 1.0);
            }
            for v in qp
                .u_ub
                .as_flattened_mut()
                .iter_mut()
                .chain(qp.x_ub.as_flattened_mut())
            {
                *v += scale * rng.uniform(0.0, 1.0);
            }
            let rc = solve_checked(&qp, &mut cold, 1e-9, "cold");
            let rw = warm.solve_warm(&qp);
            assert_eq!(rw.status, StageQpStatus::Optimal, "{rw:?}");
            let r = kkt(&qp, &warm);
            assert!(r.iter().all(|v| *v <= 1e-9), "warm: KKT {r:?}");
            let err = (0..40)
                .flat_map(|k| (0..4).map(move |j| (k, j)))
                .map(|(k, j)| (cold.inputs()[k][j] - warm.inputs()[k][j]).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-6, "trial {trial}, step {step}: {err}");
            eprintln!(
                "warm start trial {trial} step {step}: {} iterations cold, {} warm",
                rc.iterations, rw.iterations
            );
            n_cold += rc.iterations;
            n_warm += rw.iterations;
        }
    }
    eprintln!("warm start: {n_cold} iterations cold, {n_warm} warm");
}

/// The cost scaled by 1e-3 and by 1e3 (multipliers and gradients scale
/// with it; the tolerances are absolute): still optimal, and the same
/// inputs to the accuracy the absolute tolerances give (relatively 1000
/// times looser at 1e-3, where the complementarity tolerance allows an
/// error of the order sqrt(1e-9 / 1e-3) at weakly active bounds).
#[test]
fn scaled_costs() {
    let mut rng = Rng::new(6);
    let mut ws = with_options::<12, 4, 10, 0, 40, 41>(TIGHT);
    let mut ws_s = new_solver::<12, 4, 10, 0, 40, 41>();
    for trial in 0..3 {
        let mut qp = random_qp::<12, 4, 10, 0, 40, 41>(&mut rng);
        for i in 0..10 {
            qp.x_idx[i] = i + 2 * (i >= 6) as usize;
        }
        let (xu, uu) = unconstrained(&qp, &mut ws);
        add_bounds(&mut rng, &mut qp, &xu, &uu, 0.3, 0.5);
        solve_checked(&qp, &mut ws, 1e-9, "unscaled");
        for scale in [1e-3, 1e3] {
            let mut sq = qp.clone();
            for v in
                sq.q.as_flattened_mut()
                    .as_flattened_mut()
                    .iter_mut()
                    .chain(sq.s.as_flattened_mut().as_flattened_mut())
                    .chain(sq.r.as_flattened_mut().as_flattened_mut())
                    .chain(sq.q_lin.as_flattened_mut())
                    .chain(sq.r_lin.as_flattened_mut())
                    .chain(sq.soft_l1.iter_mut())
                    .chain(sq.soft_l2.iter_mut())
            {
                *v *= scale;
            }
            let rep = ws_s.solve(&sq);
            assert_eq!(rep.status, StageQpStatus::Optimal, "scale {scale}: {rep:?}");
            let r = kkt(&sq, &ws_s);
            assert!(
                r.iter().all(|v| *v <= 1e-7 * scale.max(1.0)),
                "scale {scale}: KKT {r:?}"
            );
            let err = (0..40)
                .flat_map(|k| (0..4).map(move |j| (k, j)))
                .map(|(k, j)| (ws.inputs()[k][j] - ws_s.inputs()[k][j]).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "scaled costs trial {trial}, scale {scale:e}: {} iterations, |u - u_unscaled| = {err:.2e}",
                rep.iterations
            );
            assert!(err < 1e-3, "scale {scale}: {err}");
        }
    }
}

#[test]
fn iteration_limit_is_a_status() {
    let mut rng = Rng::new(13);
    let mut ws = new_solver::<4, 2, 3, 1, 10, 11>();
    let mut qp = random_qp::<4, 2, 3, 1, 10, 11>(&mut rng);
    let (xu, uu) = unconstrained(&qp, &mut ws);
    add_bounds(&mut rng, &mut qp, &xu, &uu, 0.2, 0.4);
    ws.set_options(StageQpOptions {
        max_iterations: 2,
        ..StageQpOptions::default()
    });
    let rep = ws.solve(&qp);
    assert_eq!(
        (rep.status, rep.iterations),
        (StageQpStatus::MaxIterations, 2),
        "{rep:?}"
    );
    assert!(rep.residuals.stationarity.is_finite() && rep.residuals.stationarity > 1e-9);
    // From there, a warm start finishes the solve.
    ws.set_options(StageQpOptions::default());
    let rep = ws.solve_warm(&qp);
    assert_eq!(rep.status, StageQpStatus::Optimal, "{rep:?}");
    let r = kkt(&qp, &ws);
    assert!(r.iter().all(|v| *v <= 1e-7), "{r:?}");
}

/// The heap constructors (feature `alloc`): the same solution as `init_in`'s.
#[cfg(feature = "alloc")]
#[test]
fn boxed_constructors() {
    let mut rng = Rng::new(2);
    let qp = random_qp::<3, 2, 1, 0, 5, 6>(&mut rng);
    let mut copy = StageQp::<3, 2, 1, 0, 5, 6>::boxed();
    *copy = (*qp).clone();
    let mut ws = StageQpSolver::<3, 2, 1, 0, 5, 6>::boxed(StageQpOptions::default());
    let mut ws_ref = new_solver::<3, 2, 1, 0, 5, 6>();
    assert_eq!(ws.solve(&copy).status, StageQpStatus::Optimal);
    assert_eq!(ws_ref.solve(&qp).status, StageQpStatus::Optimal);
    assert_eq!(ws.inputs(), ws_ref.inputs());
}

/// After an infeasible solve (diverged multipliers) a warm start starts cold.
#[test]
fn warm_start_after_a_failed_solve_is_cold() {
    let mut rng = Rng::new(8);
    let mut ws = new_solver::<3, 2, 1, 0, 5, 6>();
    let mut fresh = new_solver::<3, 2, 1, 0, 5, 6>();
    let mut qp = coupled_qp(&mut rng);
    qp.u_lb[0][0] = -1.0;
    qp.u_ub[0][0] = 1.0;
    qp.x_lb[1][0] = 2.0;
    qp.x_ub[1][0] = 3.0;
    assert_eq!(ws.solve_warm(&qp).status, StageQpStatus::Infeasible);
    qp.soft[0] = true;
    let warm = ws.solve_warm(&qp);
    let cold = fresh.solve(&qp);
    assert_eq!(warm, cold);
    assert_eq!(ws.inputs(), fresh.inputs());
}

/// Zeros entries of A_k (its diagonal kept) and B_k with the stage's
/// probability `p_zero(k)`, and makes Q_k, R_k diagonal, S_k zero (the
/// structure of a quadrotor's Euler Jacobians and output weights).
fn sparsify<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    rng: &mut Rng,
    qp: &mut Qp<NX, NU, NSB, NIC, N, N1>,
    p_zero: impl Fn(usize) -> f64,
) {
    for k in 0..N {
        let p = p_zero(k);
        for i in 0..NX {
            for j in 0..NX {
                if i != j && rng.chance(p) {
                    qp.a[k][i][j] = 0.0;
                }
            }
            for j in 0..NU {
                if rng.chance(p) {
                    qp.b[k][i][j] = 0.0;
                }
            }
        }
        qp.s[k] = [[0.0; NX]; NU];
        for i in 0..NU {
            for j in 0..NU {
                if i != j {
                    qp.r[k][i][j] = 0.0;
                }
            }
        }
    }
    for k in 0..N1 {
        for i in 0..NX {
            for j in 0..NX {
                if i != j {
                    qp.q[k][i][j] = 0.0;
                }
            }
        }
    }
}

/// Largest difference of two arrays relative to the larger's largest entry (at least 1).
fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().chain(b).fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// Solves with the index lists and with the dense loops: both optimal with
/// the KKT conditions to 1e-7, and the same primal-dual iterate to 1e-10
/// relative after the same iterations; returns the stages that took the index lists.
fn structured_against_dense<
    const NX: usize,
    const NU: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    qp: &Qp<NX, NU, NSB, NIC, N, N1>,
    what: &str,
) -> usize {
    let mut sparse = new_solver::<NX, NU, NSB, NIC, N, N1>();
    let mut dense = new_solver::<NX, NU, NSB, NIC, N, N1>();
    dense.set_exploit_sparsity(false);
    solve_checked(qp, &mut sparse, 1e-7, what);
    let rd = solve_checked(qp, &mut dense, 1e-7, what);
    assert_eq!(dense.sparse_stages(), 0, "{what}");
    // Rounding may move the stopping test by an iteration: compare the
    // iterates after the dense solve's iteration count (no stopping test).
    let fixed = StageQpOptions {
        max_iterations: rd.iterations,
        tol_stationarity: 0.0,
        ..StageQpOptions::DEFAULT
    };
    sparse.set_options(fixed);
    dense.set_options(fixed);
    let rs = sparse.solve(qp);
    let rd = dense.solve(qp);
    assert_eq!(rs.status, StageQpStatus::MaxIterations, "{what}: {rs:?}");
    assert_eq!(rd.status, StageQpStatus::MaxIterations, "{what}: {rd:?}");
    let pairs: [(&[f64], &[f64], &str); 6] = [
        (
            sparse.states().as_flattened(),
            dense.states().as_flattened(),
            "x",
        ),
        (
            sparse.inputs().as_flattened(),
            dense.inputs().as_flattened(),
            "u",
        ),
        (
            sparse.costates().as_flattened(),
            dense.costates().as_flattened(),
            "pi",
        ),
        (
            sparse.slacks().as_flattened(),
            dense.slacks().as_flattened(),
            "s",
        ),
        (
            sparse.input_bound_multipliers().1.as_flattened(),
            dense.input_bound_multipliers().1.as_flattened(),
            "input multipliers",
        ),
        (
            sparse.state_bound_multipliers().0.as_flattened(),
            dense.state_bound_multipliers().0.as_flattened(),
            "state multipliers",
        ),
    ];
    for (a, b, name) in pairs {
        let d = rel_diff(a, b);
        assert!(d <= 1e-10, "{what}: {name} differ by {d:.2e} (relative)");
    }
    sparse.sparse_stages()
}

/// Sparse random QPs at CNMPC-F's sizes (70 % of A's off-diagonal and of
/// B's entries zero, diagonal Q and R): every stage takes the index lists
/// and the solution is the dense loops'.
#[test]
fn structured_products_match_the_dense_loops() {
    let mut rng = Rng::new(1_414);
    let mut ws = new_solver::<12, 4, 10, 0, 40, 41>();
    for trial in 0..3 {
        let mut qp = random_qp::<12, 4, 10, 0, 40, 41>(&mut rng);
        for i in 0..10 {
            qp.x_idx[i] = i + 2 * (i >= 6) as usize;
        }
        sparsify(&mut rng, &mut qp, |_| 0.7);
        let (xu, uu) = unconstrained(&qp, &mut ws);
        add_bounds(&mut rng, &mut qp, &xu, &uu, 0.3, 0.5);
        let n = structured_against_dense(&qp, &format!("trial {trial}"));
        assert_eq!(n, 40, "trial {trial}");
    }
}

/// A zero pattern that changes from stage to stage: dense stages, sparse
/// ones, an A_k without off-diagonal entries and a stage where an input
/// does not act (a zero column of B_k); the solution is the dense loops'.
#[test]
fn zero_pattern_changing_between_stages() {
    let mut rng = Rng::new(2_718);
    let mut ws = new_solver::<6, 3, 3, 2, 12, 13>();
    for trial in 0..4 {
        let mut qp = random_qp::<6, 3, 3, 2, 12, 13>(&mut rng);
        sparsify(&mut rng, &mut qp, |k| [0.0, 0.9, 0.5, 1.0][k % 4]);
        for i in 0..6 {
            qp.b[5][i][1] = 0.0;
        }
        let (xu, uu) = unconstrained(&qp, &mut ws);
        add_bounds(&mut rng, &mut qp, &xu, &uu, 0.3, 0.5);
        let n = structured_against_dense(&qp, &format!("trial {trial}"));
        // k % 4 == 1, 3 sparse, == 0 dense, == 2 (half the entries zero) either.
        assert!((6..=9).contains(&n), "trial {trial}: {n} sparse stages");
    }
}
