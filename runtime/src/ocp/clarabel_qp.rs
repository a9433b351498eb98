//! Clarabel as the general reference QP solver: the condensed QP a
//! generated solver builds, handed to Clarabel's interior-point method.
//!
//! The generated dual active-set solver is specialised to the problem's sizes
//! and structure; Clarabel is general-purpose and sparse. Tests compare the
//! two optima, and `cargo bench` times both, which shows what specialisation
//! buys.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};

/// A condensed QP in the increments `du` and the slacks `s`:
///
/// ```text
/// min 1/2 du' H du + g' du + sum_{soft rows r} (c1_r s_r + c2_r s_r^2)
/// s.t. du_lb <= du <= du_ub,
///      row_lb_r - s_r <= rows_r du <= row_ub_r + s_r  (enabled rows; s_r = 0 when hard),
///      s_r >= 0.
/// ```
#[derive(Clone, Debug, Default)]
pub struct DenseQp {
    /// Hessian, row-major `nv x nv`.
    pub h: Vec<f64>,
    /// Linear term (`nv`).
    pub g: Vec<f64>,
    /// Lower bounds of the increments.
    pub du_lb: Vec<f64>,
    /// Upper bounds of the increments.
    pub du_ub: Vec<f64>,
    /// Constraint rows, each `nv` long.
    pub rows: Vec<Vec<f64>>,
    /// Row lower bounds.
    pub row_lb: Vec<f64>,
    /// Row upper bounds.
    pub row_ub: Vec<f64>,
    /// Whether a row is part of the problem.
    pub row_enabled: Vec<bool>,
    /// Whether a row has a slack.
    pub row_soft: Vec<bool>,
    /// Linear slack penalty per row.
    pub slack_l1: Vec<f64>,
    /// Quadratic slack penalty per row.
    pub slack_l2: Vec<f64>,
}

/// Clarabel's answer.
#[derive(Clone, Debug)]
pub struct ClarabelSolution {
    /// Whether Clarabel solved it (to its tolerances).
    pub solved: bool,
    /// Whether Clarabel found it infeasible.
    pub infeasible: bool,
    /// Objective `1/2 du' H du + g' du + slack penalties`.
    pub objective: f64,
    /// The increments.
    pub du: Vec<f64>,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Dense to CSC; `upper` keeps the upper triangle only (Clarabel's `P`).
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

/// The problem in Clarabel's form: `min 1/2 z'Pz + q'z, Az + s = b, s >= 0`
/// with `z = (du, slacks of the soft rows)`.
pub struct ClarabelQp {
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    nv: usize,
}

impl ClarabelQp {
    /// Translates a dense condensed QP.
    pub fn new(qp: &DenseQp) -> Self {
        let nv = qp.g.len();
        let slack_rows: Vec<usize> = (0..qp.rows.len())
            .filter(|&r| qp.row_enabled[r] && qp.row_soft[r])
            .collect();
        let n = nv + slack_rows.len();
        let pm = |i: usize, j: usize| -> f64 {
            if i < nv && j < nv {
                qp.h[i * nv + j]
            } else if i == j {
                2.0 * qp.slack_l2[slack_rows[i - nv]]
            } else {
                0.0
            }
        };
        let p = csc(n, n, &pm, true);
        let mut q = qp.g.clone();
        q.extend(slack_rows.iter().map(|&r| qp.slack_l1[r]));
        let mut arows: Vec<Vec<f64>> = vec![];
        let mut b = vec![];
        for v in 0..nv {
            for (sign, bound) in [(1.0, qp.du_ub[v]), (-1.0, -qp.du_lb[v])] {
                if bound.is_finite() {
                    let mut row = vec![0.0; n];
                    row[v] = sign;
                    arows.push(row);
                    b.push(bound);
                }
            }
        }
        for (r, coeffs) in qp.rows.iter().enumerate() {
            if !qp.row_enabled[r] {
                continue;
            }
            let si = slack_rows.iter().position(|&x| x == r);
            for (sign, bound) in [(1.0, qp.row_ub[r]), (-1.0, -qp.row_lb[r])] {
                if !bound.is_finite() {
                    continue;
                }
                let mut row: Vec<f64> = coeffs.iter().map(|c| sign * c).collect();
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
        let a = csc(arows.len(), n, &|i, j| arows[i][j], false);
        ClarabelQp { p, q, a, b, nv }
    }

    /// Solves it (tolerances 1e-10).
    pub fn solve(&self) -> ClarabelSolution {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .max_iter(400)
            .build();
        let Ok(settings) = settings else {
            return ClarabelSolution {
                solved: false,
                infeasible: false,
                objective: f64::NAN,
                du: vec![f64::NAN; self.nv],
                iterations: 0,
            };
        };
        let m = self.b.len();
        let mut solver = DefaultSolver::new(
            &self.p,
            &self.q,
            &self.a,
            &self.b,
            &[NonnegativeConeT(m)],
            settings,
        );
        solver.solve();
        let s = &solver.solution;
        ClarabelSolution {
            solved: matches!(s.status, SolverStatus::Solved | SolverStatus::AlmostSolved),
            infeasible: matches!(
                s.status,
                SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
            ),
            objective: s.obj_val,
            du: s.x[..self.nv].to_vec(),
            iterations: s.iterations,
        }
    }
}
