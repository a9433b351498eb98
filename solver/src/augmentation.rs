//! The working-set augmentation (`Options::working_set_augmentation`) as
//! terms of the stages: sum_W rho_i a_i a_i' enters the Riccati recursion's
//! stage blocks, so the augmented Hessian is factored without forming H.

use crate::linalg::*;
use crate::qp::Kind;

/// sum_W rho_i a_i a_i' by stages. A box on u_k[i] has a = e_(k,i): rho on
/// D_k's (i, i). An input-constraint row of stage k has a = d on u_k: rho d d'
/// on D_k. A state-bound row of stage k has a = c' dz_k/du, c its normal in
/// z_k = (x_k, u_k): rho c c' added to stage k's second-order block.
#[derive(Clone, Copy)]
pub(crate) struct StageTerms<const NU: usize, const NSB: usize, const N: usize, const N1: usize> {
    /// rho of the boxes on u_k[i].
    boxes: [[f64; NU]; N],
    /// sum rho d d' of the input-constraint rows of stage k.
    inputs: [[[f64; NU]; NU]; N],
    /// Some input-constraint row has a rho (else `inputs` is not read).
    any_input: bool,
    /// rho of the state-bound rows of stage k (row k NSB + i).
    rows: [[f64; NSB]; N1],
    /// Some row has a rho (else `rows` is not read).
    any_row: bool,
}

/// The working-set augmentation factored both ways by
/// [`crate::Solver::augmented_factors`] (diagnostics, for tests).
#[derive(Clone, Copy, Debug)]
pub struct AugmentedFactors<const NV: usize> {
    /// Members of the working set augmented (boxes, input-constraint rows and
    /// state-bound rows).
    pub members: usize,
    /// Of them state-bound rows.
    pub rows: usize,
    /// Of them input-constraint rows.
    pub input_rows: usize,
    /// By the stage recursion (what the solver factors): 1/D of
    /// H_aug = L' D L, x = H_aug^{-1} b, and the backward error of x
    /// against the dense H_aug (`backward_error`); None where the
    /// recursion finds H_aug not positive definite.
    pub riccati: Option<FactorSolve<NV>>,
    /// The same by the dense factor of the explicitly formed H_aug.
    pub dense: Option<FactorSolve<NV>>,
}

/// One factor of [`AugmentedFactors`] and its solve.
#[derive(Clone, Copy, Debug)]
pub struct FactorSolve<const NV: usize> {
    /// 1/D of the factor L' D L (eliminated from the last input).
    pub dinv: [f64; NV],
    /// The solution of H_aug x = b by the factor.
    pub x: [f64; NV],
    /// |H_aug x - b|_inf / (|H_aug|_inf |x|_inf + |b|_inf), H_aug formed densely.
    pub backward_error: f64,
}

impl_solver! {
    /// The augmentation in store (`aug`, its members and rho_i) by stages.
    pub(crate) fn stage_terms(&self) -> StageTerms<NU, NSB, N, N1> {
        let mut t = StageTerms {
            boxes: [[0.0; NU]; N],
            inputs: [[[0.0; NU]; NU]; N],
            any_input: false,
            rows: [[0.0; NSB]; N1],
            any_row: false,
        };
        for q in 0..self.aug.len {
            let (kind, idx, _) = Self::con_info(self.aug.id[q]);
            let rho = self.aug.rho[q];
            match kind {
                Kind::Box => t.boxes[idx / NU][idx % NU] += rho,
                Kind::Row if idx >= NRB => {
                    let (a, _) = Self::row_cols(idx);
                    let d = &self.qp.rows[idx][a..a + NU];
                    let uu = &mut t.inputs[(idx - NRB) / NIC.max(1)];
                    for r in 0..NU {
                        axpy(rho * d[r], d, &mut uu[r]);
                    }
                    t.any_input = true;
                }
                Kind::Row => {
                    t.rows[idx / NSB.max(1)][idx % NSB.max(1)] += rho;
                    t.any_row = true;
                }
            }
        }
        t
    }

    /// The terms of stage N in P_N (`stage_recursion`): rho c_x c_x'.
    pub(crate) fn augment_terminal(&self, t: &StageTerms<NU, NSB, N, N1>, p: &mut [[f64; NX]; NX]) {
        if t.any_row {
            let mut kk = [[0.0; NU]; NX];
            let mut dd = [[0.0; NU]; NU];
            self.augment_rows(t, N, p, &mut kk, &mut dd);
        }
    }

    /// The terms of stage k < N in P_k (k >= 1), K_k and D_k
    /// (`stage_recursion`).
    pub(crate) fn augment_stage(
        &self,
        t: &StageTerms<NU, NSB, N, N1>,
        k: usize,
        np: &mut [[f64; NX]; NX],
        kk: &mut [[f64; NU]; NX],
        dd: &mut [[f64; NU]; NU],
    ) {
        for c in 0..NU {
            dd[c][c] += t.boxes[k][c];
        }
        if t.any_input {
            for (row, add) in dd.iter_mut().zip(&t.inputs[k]) {
                axpy(1.0, add, row);
            }
        }
        if t.any_row {
            self.augment_rows(t, k, np, kk, dd);
        }
    }

    /// rho c c' of stage k's state-bound rows, c = (c_x, c_u) their normal
    /// as `sweep` forms the rows: c_x in x_k (k >= 1; x_0 is fixed), c_u in
    /// u_k (mixed rows, k < N).
    fn augment_rows(
        &self,
        t: &StageTerms<NU, NSB, N, N1>,
        k: usize,
        pxx: &mut [[f64; NX]; NX],
        kxu: &mut [[f64; NU]; NX],
        duu: &mut [[f64; NU]; NU],
    ) {
        for i in 0..NSB {
            let rho = t.rows[k][i];
            if rho == 0.0 {
                continue;
            }
            if M::PLAIN_BOUNDS {
                if k > 0 {
                    let j = M::BOUNDED_STATES[i];
                    pxx[j][j] += rho;
                }
                continue;
            }
            let cj = &self.lin.cj[k][i];
            for r in 0..NX {
                let f = rho * cj[r];
                if f == 0.0 {
                    continue;
                }
                if k > 0 {
                    axpy(f, &cj[..NX], &mut pxx[r]);
                }
                if Self::MIXED && k < N {
                    axpy(f, &cj[NX..], &mut kxu[r]);
                }
            }
            if Self::MIXED && k < N {
                for r in 0..NU {
                    let f = rho * cj[NX + r];
                    if f != 0.0 {
                        axpy(f, &cj[NX..], &mut duu[r]);
                    }
                }
            }
        }
    }

    /// The augmented Hessian H + sum_W rho_i a_i a_i' (+ the damping) factored
    /// by the Riccati recursion (`riccati_factor_with`); true if positive definite.
    pub(crate) fn riccati_augmented_factor(&mut self) -> bool {
        let t = self.stage_terms();
        self.riccati_factor_with(Some(&t))
    }

    /// The augmentation of `aug` added to the formed `hess` (lower triangle,
    /// then mirrored; a row's a is zero outside `row_cols`) and factored
    /// densely: the constant-A path's, whose H comes from its tables.
    pub(crate) fn dense_augmented_factor(&mut self) -> bool {
        for q in 0..self.aug.len {
            let (kind, idx, _) = Self::con_info(self.aug.id[q]);
            let rho = self.aug.rho[q];
            match kind {
                Kind::Box => self.lin.h[idx][idx] += rho,
                Kind::Row => {
                    let (a, b) = Self::row_cols(idx);
                    for i in a..b {
                        let f = rho * self.qp.rows[idx][i];
                        if f != 0.0 {
                            axpy(f, &self.qp.rows[idx][a..=i], &mut self.lin.h[i][a..=i]);
                        }
                    }
                }
            }
        }
        self.mirror_hessian();
        self.ldl_factor()
    }

    /// Diagnostics (tests): the working-set augmentation of the current
    /// linearisation's Hessian (as `Options::working_set_augmentation`
    /// chooses it on the last QP's working set), factored by the stage
    /// recursion, as the solver does, and densely from the explicit
    /// H + sum_W rho_i a_i a_i'; each factor applied to `b`. Afterwards the
    /// factor in store is the recursion's (if it succeeded). None on the
    /// constant-A path (dense only), for a linear model or with the
    /// augmentation off.
    pub fn augmented_factors(&mut self, b: &[f64; NV]) -> Option<AugmentedFactors<NV>> {
        let sigma = self.opts.working_set_augmentation;
        if Self::LINEAR || (Self::ACF && self.acf.is_active()) || sigma.is_nan() || sigma <= 0.0 {
            return None;
        }
        // The rows anew at the current Jacobians.
        self.condense(self.lin.h_exact);
        self.select_augmentation(sigma);
        let row_of = |q: usize| match Self::con_info(self.aug.id[q]) {
            (Kind::Row, idx, _) => Some(idx),
            _ => None,
        };
        let rows = (0..self.aug.len).filter(|&q| row_of(q).is_some_and(|i| i < NRB)).count();
        let input_rows = (0..self.aug.len).filter(|&q| row_of(q).is_some_and(|i| i >= NRB)).count();
        self.form_hessian();
        let dense = self.dense_augmented_factor();
        let dense = dense.then(|| self.factor_solve(b));
        let riccati = self.riccati_augmented_factor();
        let riccati = riccati.then(|| self.factor_solve(b));
        self.lin.h_formed = false;
        self.aug.on = riccati.is_some();
        Some(AugmentedFactors { members: self.aug.len, rows, input_rows, riccati, dense })
    }

    /// x = (L' D L)^{-1} b by the factor in store, and its backward error
    /// against the formed `hess` (+ the damping).
    fn factor_solve(&self, b: &[f64; NV]) -> FactorSolve<NV> {
        let mut x = *b;
        lt_solve(&self.hfac.l, &mut x, NV);
        for (v, d) in x.iter_mut().zip(&self.hfac.dinv) {
            *v *= d;
        }
        l_solve(&self.hfac.l, &mut x, NV);
        let (mut res, mut hn, mut xn, mut bn): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
        for v in 0..NV {
            let r = dot(&self.lin.h[v], &x) + self.lm.now * x[v] - b[v];
            let row: f64 = self.lin.h[v].iter().map(|h| fabs(*h)).sum::<f64>() + fabs(self.lm.now);
            res = fmax(res, fabs(r));
            hn = fmax(hn, row);
            xn = fmax(xn, fabs(x[v]));
            bn = fmax(bn, fabs(b[v]));
        }
        FactorSolve { dinv: self.hfac.dinv, x, backward_error: res / (hn * xn + bn) }
    }
}
