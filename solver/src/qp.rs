//! The dual active-set QP (in the style of DAQP): constraint ids, the
//! working set and the LDL' factor of its Gram matrix.

use crate::linalg::*;
use crate::state::Validity;
use crate::tol::{DUAL_STEP_EPS, GRAM_PIVOT_MIN, HESSIAN_PIVOT_MIN, VIOLATION_TOL};
use crate::SLACK_C2_MIN;

/// Internal QP outcome.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum QpStatus {
    Optimal,
    MaxIterations,
    Infeasible,
    Numerical,
}

/// Constraint kinds of the one-sided QP constraints n' du <= b (+ s).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    /// du_v <= ub_v - u_v (sigma = +1) or -du_v <= u_v - lb_v (sigma = -1).
    Box,
    /// c_r du - s_r <= ub - xbar (sigma = +1) or -c_r du - s_r <= xbar - lb (sigma = -1);
    /// input-constraint rows (r >= NRB) alike, with D_j in u_k's columns, never soft.
    Row,
}

/// The dual active-set QP's working set and the LDL' factor of its Gram matrix.
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct WorkingSet<const NACT: usize, const NCON: usize, const NLDL: usize> {
    /// Constraint ids of the members, in order.
    pub(crate) id: [usize; NACT],
    /// A member row in soft mode (its slack free).
    pub(crate) soft: [bool; NACT],
    /// Right-hand sides of the members.
    pub(crate) d: [f64; NACT],
    /// Multipliers of the members.
    pub(crate) lam: [f64; NACT],
    /// Work: the members' step.
    pub(crate) lst: [f64; NACT],
    /// Members.
    pub(crate) len: usize,
    /// Whether a constraint id is a member.
    pub(crate) member: [bool; NCON],
    /// Unit lower triangle L of the Gram factor, packed by rows.
    pub(crate) ldl_l: [f64; NLDL],
    /// Diagonal D of the Gram factor.
    pub(crate) ldl_d: [f64; NACT],
}

/// Transformed constraint normals y = U^{-T} n of the boxes and rows (computed when first needed after a factorisation), with D^{-1} y beside them so that Gram entries are plain dots.
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct NormalCache<const NV: usize, const NR: usize> {
    /// y of the box normals e_v.
    pub(crate) box_y: [[f64; NV]; NV],
    /// D^{-1} y of the box normals.
    pub(crate) box_z: [[f64; NV]; NV],
    /// Whether `box_y[v]` is that of the factor.
    box_state: [Validity; NV],
    /// y of the row normals.
    pub(crate) row_y: [[f64; NV]; NR],
    /// D^{-1} y of the row normals.
    pub(crate) row_z: [[f64; NV]; NR],
    /// Whether `row_y[r]` is that of the factor and the rows.
    row_state: [Validity; NR],
}

/// The condensed QP in the increments: its bounds, rows, gradient and penalties, and its solution with multipliers.
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct QpData<const NV: usize, const NR: usize, const NCON: usize> {
    /// The QP's gradient: the linearisation's, minus the augmentation's linear term.
    pub(crate) g: [f64; NV],
    /// Lower bounds of the increments.
    pub(crate) du_lb: [f64; NV],
    /// Upper bounds of the increments.
    pub(crate) du_ub: [f64; NV],
    /// State-bound rows C_k (bounded rows of the sensitivities), then the input-constraint rows.
    pub(crate) rows: [[f64; NV]; NR],
    /// Row lower bounds.
    pub(crate) row_lb: [f64; NR],
    /// Row upper bounds.
    pub(crate) row_ub: [f64; NR],
    /// Whether a row belongs to the QP.
    pub(crate) row_on: [bool; NR],
    /// Whether a row has a slack.
    pub(crate) row_soft: [bool; NR],
    /// Linear slack penalty per row.
    pub(crate) c1: [f64; NR],
    /// Quadratic slack penalty per row.
    pub(crate) c2: [f64; NR],
    /// U^{-T} of the unconstrained minimiser's right-hand side (`primal_from_lambda`).
    pub(crate) du_free: [f64; NV],
    /// Solution: the increments.
    pub(crate) du: [f64; NV],
    /// Solution: the slacks.
    pub(crate) slack: [f64; NR],
    /// Multipliers of the one-sided constraints.
    pub(crate) lam: [f64; NCON],
    /// Multipliers of the slacks' nonnegativity.
    pub(crate) lam_slack: [f64; NR],
    /// Objective at the solution.
    pub(crate) obj: f64,
    /// Its quadratic part.
    pub(crate) quad: f64,
    /// The next `qp_solve` re-solves the last QP with moved bounds only.
    resolve: bool,
    /// Whether the Gram factor is that of the working set (not after `qp_face`, which finds the solution without it).
    gram: Validity,
}

impl<const NV: usize, const NR: usize> NormalCache<NV, NR> {
    /// The factor changed: every transformed normal is to be made anew.
    pub(crate) fn invalidate(&mut self) {
        self.box_state = [Validity::Stale; NV];
        self.row_state = [Validity::Stale; NR];
    }

    /// The rows changed: the rows' transformed normals are to be made anew.
    pub(crate) fn invalidate_rows(&mut self) {
        self.row_state = [Validity::Stale; NR];
    }
}

impl<const NV: usize, const NR: usize, const NCON: usize> QpData<NV, NR, NCON> {
    /// The next `qp_solve` re-solves this QP with moved bounds only (if the
    /// Gram factor is the working set's).
    pub(crate) fn request_resolve(&mut self) {
        self.resolve = true;
    }

    /// Whether a re-solve was requested and can be done; clears the request.
    pub(crate) fn take_resolve(&mut self) -> bool {
        core::mem::take(&mut self.resolve) && self.gram.is_current()
    }

    /// The Gram factor in store is not the working set's (`qp_face` found
    /// the solution without it).
    pub(crate) fn gram_dropped(&mut self) {
        self.gram.invalidate();
    }
}

impl_solver! {
    /// Decode a constraint id into (kind, index, sigma).
    #[inline]
    pub(crate) fn con_info(id: usize) -> (Kind, usize, f64) {
        if id < NV {
            (Kind::Box, id, 1.0)
        } else if id < 2 * NV {
            (Kind::Box, id - NV, -1.0)
        } else if id < 2 * NV + NRB {
            (Kind::Row, id - 2 * NV, 1.0)
        } else if id < Self::NCON_SB {
            (Kind::Row, id - 2 * NV - NRB, -1.0)
        } else if id < Self::NCON_SB + NRI {
            (Kind::Row, NRB + id - Self::NCON_SB, 1.0)
        } else {
            (Kind::Row, NRB + id - Self::NCON_SB - NRI, -1.0)
        }
    }

    /// The id of the other side of a row constraint (upper <-> lower).
    #[inline]
    pub(crate) fn other_side(id: usize) -> usize {
        if id < 2 * NV + NRB {
            id + NRB
        } else if id < Self::NCON_SB {
            id - NRB
        } else if id < Self::NCON_SB + NRI {
            id + NRI
        } else {
            id - NRI
        }
    }

    /// The columns `[start, end)` where row r can be nonzero: a state-bound row of
    /// stage k depends on u_0 .. u_{k-1} (with mixed rows, `Self::MIXED`, on
    /// u_k too), an input-constraint row of stage k on u_k.
    #[inline]
    pub(crate) fn row_cols(r: usize) -> (usize, usize) {
        if r < NRB {
            let k = r / NSB.max(1) + usize::from(Self::MIXED);
            (0, (k * NU).min(NV))
        } else {
            let k = (r - NRB) / NIC.max(1);
            (k * NU, (k + 1) * NU)
        }
    }

    /// The QP's gradient `qgrad`: `grad`, or with the augmentation's linear
    /// term -sum_W rho_i b_i a_i at the current bounds b_i (the side of a_i'
    /// du <= b_i in the working set).
    pub(crate) fn build_qgrad(&mut self) {
        self.qp.g = self.lin.g;
        if !self.aug.is_on() {
            return;
        }
        for q in 0..self.aug.len {
            let (kind, idx, sigma) = Self::con_info(self.aug.id[q]);
            let rho = self.aug.rho[q];
            let b = self.working_bound(kind, idx, sigma);
            match kind {
                Kind::Box => self.qp.g[idx] -= rho * b,
                Kind::Row => {
                    let (a, e) = Self::row_cols(idx);
                    axpy(-rho * b, &self.qp.rows[idx][a..e], &mut self.qp.g[a..e]);
                }
            }
        }
    }

    /// The bound b_i of box or row `idx` on the side `sigma` the working set
    /// holds (upper for sigma > 0).
    fn working_bound(&self, kind: Kind, idx: usize, sigma: f64) -> f64 {
        match (kind, sigma > 0.0) {
            (Kind::Box, true) => self.qp.du_ub[idx],
            (Kind::Box, false) => self.qp.du_lb[idx],
            (Kind::Row, true) => self.qp.row_ub[idx],
            (Kind::Row, false) => self.qp.row_lb[idx],
        }
    }

    /// Factor the current `hess`; true (and the factor usable) if it is positive definite.
    pub(crate) fn ldl_factor(&mut self) -> bool {
        // H = L' D L (`ldl_factor_rev`): L unit lower in the strict lower
        // part of `l`, 1/D in `dinv`.
        self.hfac.state.discard();
        self.face.invalidate_factor();
        self.hfac.l = self.lin.h;
        let mut dref = [0.0; NV];
        for v in 0..NV {
            dref[v] = self.lin.h[v][v];
            self.hfac.l[v][v] += self.lm.now;
        }
        if !ldl_factor_rev(&mut self.hfac.l, NV, &mut self.hfac.dinv, &dref, HESSIAN_PIVOT_MIN) {
            return false;
        }
        self.hfac.state.factored();
        true
    }

    /// QP bounds at the current iterate: du in [u_lb - u, u_ub - u]; rows
    /// x_lb - xbar <= C du (+/- s) <= x_ub - xbar for k >= first_bounded_stage;
    /// input-constraint rows when one is on.
    pub(crate) fn build_qp_bounds(&mut self) {
        for k in 0..N {
            for i in 0..NU {
                let v = k * NU + i;
                self.qp.du_lb[v] = self.data.u_lb[i] - self.u[k][i];
                self.qp.du_ub[v] = self.data.u_ub[i] - self.u[k][i];
            }
        }
        for k in 0..=N {
            for i in 0..NSB {
                let r = k * NSB + i;
                let xv = self.bound_value(k, i);
                self.qp.row_on[r] = Self::bound_on(k, i, self.data.first_bounded_stage);
                self.qp.row_soft[r] = self.qp.row_on[r] && self.data.soft[i];
                self.qp.row_lb[r] = self.data.x_lb[i] - xv;
                self.qp.row_ub[r] = self.data.x_ub[i] - xv;
                self.qp.c1[r] = self.data.soft_l1[i];
                self.qp.c2[r] = fmax(self.data.soft_l2[i], SLACK_C2_MIN);
            }
        }
        if self.ic_on {
            // Input-constraint rows (hard): c_kj = D_j u_k + e_j,
            //   ic_lb_j - c_kj <= D_j du_k <= ic_ub_j - c_kj.
            for k in 0..N {
                for j in 0..NIC {
                    let r = NRB + k * NIC + j;
                    let c = dot(&self.ic.rows[j], &self.u[k]) + self.ic.offset[j];
                    self.qp.row_on[r] = self.ic_row_on[j];
                    self.qp.row_soft[r] = false;
                    self.qp.row_lb[r] = self.data.ic_lb[j] - c;
                    self.qp.row_ub[r] = self.data.ic_ub[j] - c;
                    self.qp.c1[r] = 0.0;
                    self.qp.c2[r] = SLACK_C2_MIN;
                }
            }
        }
    }

    // ----------------------------------------------------------------------
    // Dual active-set QP solver (DAQP style) with soft rows handled in the dual.
    //
    // QP in du: min 1/2 du' H du + g' du + sum_r (c1 s_r + c2 s_r^2) subject to
    // the one-sided constraints n_i' du <= b_i (+ s_r for the soft rows), s >= 0.
    // With H = L' D L = R' R (R = D^(1/2) L), v = R (du - du_unc), du_unc = -H^{-1} g,
    // it becomes the least-distance problem  min 1/2 ||v||^2  s.t.  m_i' v <= d_i,
    //     m_i = R^{-T} n_i = D^(-1/2) y_i,  y_i = L^{-T} n_i,   d_i = b_i - n_i' du_unc,
    // whose dual is  min_{lambda >= 0} 1/2 lambda' M M' lambda + d' lambda
    //                 + sum_soft gamma_r^2 (lambda_r - c1_r)_+^2 / 2 (gamma_r^2 = 1/(2 c2_r))
    // (the slacks eliminated: min_{s >= 0} c1 s + c2 s^2 - lambda s). A soft row in
    // the working set W is in "hard mode" while lambda_r <= c1_r (s_r = 0, the
    // multiplier of s_r >= 0 is c1_r - lambda_r) and in "soft mode" beyond
    // (s_r = gamma_r^2 (lambda_r - c1_r) > 0: Gram diagonal + gamma_r^2, d_r - c1_r gamma_r^2).
    // Every iteration solves (L_W D_W L_W') lambda* = -d_W for the current modes:
    //   * lambda* dual feasible (>= 0, <= c1 in hard mode, >= c1 in soft mode):
    //     lambda = lambda*, primal du = du_unc - L^{-1} D^{-1} sum_W lambda_i y_i; add the
    //     most violated constraint (slack b_i - n_i' du (+ s) most negative) or stop;
    //     a linearly dependent one (zero pivot) gives p = (-L^{-T} l, 1), M_W' p = 0:
    //     lambda += t p until a multiplier reaches zero (removed); no such
    //     component means the QP is infeasible;
    //   * else lambda += a (lambda* - lambda) up to the first breakpoint: a
    //     multiplier reaching 0 (constraint removed) or a soft row's reaching c1
    //     (mode switched: removed and re-appended with the other mode).
    // Normals: box v: y = sigma L^{-T} e_v, zero after v; row r: y = sigma L^{-T} c_r,
    // zero from the end of its columns on (L is eliminated from the last input, so a
    // stage's normal does not reach later inputs); Gram entries
    // m_a' m_b = y_a' D^{-1} y_b (no square roots anywhere). The y are computed
    // lazily and cached until the Hessian changes (never, for linear models).
    // The LDL' factor is updated by appending (forward substitution) and by
    // removing (rank-one update of the trailing block), O(|W|^2) each.
    // Hot start: the previous working set (shifted between solves) with its modes,
    // lambda = 0 (hard) or c1 (soft), refactored from scratch, dependent members dropped.
    // ----------------------------------------------------------------------

    /// Compute the cached y = L^{-T} n (sigma = +1) of a constraint.
    pub(crate) fn ensure_m(&mut self, id: usize) {
        if self.m_cached(id) {
            return;
        }
        let mut y = [0.0; NV];
        let end = self.normal_seed(id, &mut y);
        lt_solve(&self.hfac.l, &mut y, end);
        self.store_m(id, &y, end);
    }

    /// The normal n of constraint `id` (sigma = +1) into the zeroed `y`;
    /// returns the end of the columns that can be nonzero, in n and in
    /// L^{-T} n: `idx + 1` for a box, the end of `row_cols` for a row (c_r
    /// is zero outside them: after its stage's inputs for a state row,
    /// outside u_k's for an input row).
    pub(crate) fn normal_seed(&self, id: usize, y: &mut [f64; NV]) -> usize {
        let (kind, idx, _) = Self::con_info(id);
        match kind {
            Kind::Box => y[idx] = 1.0,
            Kind::Row => {
                let (a, b) = Self::row_cols(idx);
                y[a..b].copy_from_slice(&self.qp.rows[idx][a..b]);
            }
        }
        Self::normal_end(id)
    }

    /// The end of the columns where L^{-T} n of constraint `id` can be nonzero.
    #[inline]
    pub(crate) fn normal_end(id: usize) -> usize {
        let (kind, idx, _) = Self::con_info(id);
        match kind {
            Kind::Box => idx + 1,
            Kind::Row => Self::row_cols(idx).1,
        }
    }

    /// Caches y = L^{-T} n of constraint `id` (zero from `end` on) and D^{-1} y.
    pub(crate) fn store_m(&mut self, id: usize, y: &[f64; NV], end: usize) {
        let mut z = [0.0; NV];
        for j in 0..end {
            z[j] = y[j] * self.hfac.dinv[j];
        }
        let (kind, idx, _) = Self::con_info(id);
        match kind {
            Kind::Box => {
                self.normals.box_y[idx] = *y;
                self.normals.box_z[idx] = z;
                self.normals.box_state[idx].mark_current();
            }
            Kind::Row => {
                self.normals.row_y[idx] = *y;
                self.normals.row_z[idx] = z;
                self.normals.row_state[idx].mark_current();
            }
        }
    }

    /// Whether the transformed normal of constraint `id` is cached.
    pub(crate) fn m_cached(&self, id: usize) -> bool {
        let (kind, idx, _) = Self::con_info(id);
        match kind {
            Kind::Box => self.normals.box_state[idx].is_current(),
            Kind::Row => self.normals.row_state[idx].is_current(),
        }
    }

    /// `ensure_m` for up to four constraints at once: the back
    /// substitutions y_r[..j] -= y_r[j] L[j, ..j] share each row of L.
    pub(crate) fn ensure_m_block(&mut self, ids: &[usize; 4], n: usize) {
        let mut y = [[0.0; NV]; 4];
        let mut st = [0; 4];
        for r in 0..n {
            st[r] = self.normal_seed(ids[r], &mut y[r]);
        }
        let e0 = st.iter().copied().max().unwrap_or(0);
        // y_r[j] is final when row j is reached (zero from y_r's end on).
        let [y0, y1, y2, y3] = &mut y;
        for j in (1..e0).rev() {
            let lrow = &self.hfac.l[j][..j];
            let (a0, a1, a2, a3) = (y0[j], y1[j], y2[j], y3[j]);
            if a0 == 0.0 && a1 == 0.0 && a2 == 0.0 && a3 == 0.0 {
                continue;
            }
            for ((((u, v0), v1), v2), v3) in lrow
                .iter()
                .zip(&mut y0[..j])
                .zip(&mut y1[..j])
                .zip(&mut y2[..j])
                .zip(&mut y3[..j])
            {
                *v0 -= a0 * u;
                *v1 -= a1 * u;
                *v2 -= a2 * u;
                *v3 -= a3 * u;
            }
        }
        for r in 0..n {
            self.store_m(ids[r], &y[r], st[r]);
        }
    }

    /// Gram entry m_a' m_b of two different constraints (u-parts cached).
    pub(crate) fn gram(&self, a: usize, b: usize) -> f64 {
        let (ka, ia, sa) = Self::con_info(a);
        let (kb, ib, sb) = Self::con_info(b);
        let g = match (ka, kb) {
            (Kind::Box, Kind::Box) if self.hfac.hinv_current() => self.hfac.hinv[ia][ib],
            (Kind::Box, Kind::Box) => {
                let e = if ia < ib { ia } else { ib } + 1;
                dot(&self.normals.box_y[ia][..e], &self.normals.box_z[ib][..e])
            }
            (Kind::Box, Kind::Row) | (Kind::Row, Kind::Box) => {
                let (bi, ri) = if ka == Kind::Box { (ia, ib) } else { (ib, ia) };
                let e = (bi + 1).min(Self::row_cols(ri).1);
                dot(&self.normals.box_y[bi][..e], &self.normals.row_z[ri][..e])
            }
            (Kind::Row, Kind::Row) => {
                // y = L^{-T} c is zero after the last column of c.
                let e = Self::row_cols(ia).1.min(Self::row_cols(ib).1);
                dot(&self.normals.row_y[ia][..e], &self.normals.row_z[ib][..e])
            }
        };
        g * sa * sb
    }

    /// Soft row index of a constraint, if it is a row of a soft bound.
    #[inline]
    pub(crate) fn soft_row(&self, id: usize) -> Option<usize> {
        let (kind, idx, _) = Self::con_info(id);
        if kind == Kind::Row && self.qp.row_soft[idx] {
            Some(idx)
        } else {
            None
        }
    }

    /// Slack b_i - n_i' du (+ s_r for soft rows) of constraint `id`.
    #[inline]
    pub(crate) fn con_slack(&self, id: usize, du: &[f64; NV], s: &[f64; NR]) -> f64 {
        let (kind, idx, sigma) = Self::con_info(id);
        let sr = if kind == Kind::Row && self.qp.row_soft[idx] {
            s[idx]
        } else {
            0.0
        };
        self.slack_of(kind, idx, sigma, du, sr)
    }

    /// Slack b_i - n_i' du (+ `sr` for a soft row) of constraint `id`.
    #[inline]
    pub(crate) fn con_slack_with(&self, id: usize, du: &[f64; NV], sr: f64) -> f64 {
        let (kind, idx, sigma) = Self::con_info(id);
        self.slack_of(kind, idx, sigma, du, sr)
    }

    /// Slack of the decoded constraint (kind, idx, sigma), row slack `sr`.
    #[inline]
    pub(crate) fn slack_of(&self, kind: Kind, idx: usize, sigma: f64, du: &[f64; NV], sr: f64) -> f64 {
        match kind {
            Kind::Box => {
                if sigma > 0.0 {
                    self.qp.du_ub[idx] - du[idx]
                } else {
                    du[idx] - self.qp.du_lb[idx]
                }
            }
            Kind::Row => {
                let (a, b) = Self::row_cols(idx);
                let cz = dot(&self.qp.rows[idx][a..b], &du[a..b]);
                if sigma > 0.0 {
                    self.qp.row_ub[idx] - cz + sr
                } else {
                    cz + sr - self.qp.row_lb[idx]
                }
            }
        }
    }

    /// Scale of constraint `id`'s violation test (`VIOLATION_TOL` times it):
    /// 1 for a box, `max(1, max |c_r|)` for a row, so that a row with large
    /// coefficients is not found violated by its own round-off.
    #[inline]
    pub(crate) fn con_scale(&self, id: usize) -> f64 {
        let (kind, idx, _) = Self::con_info(id);
        match kind {
            Kind::Box => 1.0,
            Kind::Row => {
                let (a, b) = Self::row_cols(idx);
                self.qp.rows[idx][a..b].iter().fold(1.0, |m, c| fmax(m, fabs(*c)))
            }
        }
    }

    /// Least-distance right-hand side d = b - n' du_unc, minus c1 gamma^2 in soft mode.
    pub(crate) fn con_d(&self, id: usize, soft: bool) -> f64 {
        let d = self.con_slack_with(id, &self.qp.du_free, 0.0);
        match self.soft_row(id) {
            Some(r) if soft => d - self.qp.c1[r] / (2.0 * self.qp.c2[r]),
            _ => d,
        }
    }

    /// Whether constraint `id` is part of the current QP.
    pub(crate) fn con_enabled(&self, id: usize) -> bool {
        let (kind, idx, _) = Self::con_info(id);
        match kind {
            Kind::Box => true,
            Kind::Row => self.qp.row_on[idx],
        }
    }

    /// Append `id` (mode `soft`) to the LDL' factor: l = D^{-1} L^{-1} G_{W,id},
    /// d_new = G_{id,id} - l' D l. Returns false (factor unchanged, l left in
    /// `work_a`) if the pivot is (numerically) zero.
    pub(crate) fn ldl_append(&mut self, id: usize, soft: bool) -> bool {
        self.ensure_m(id);
        let m = self.ws.len;
        if m >= NACT {
            return false;
        }
        for p in 0..m {
            self.work_a[p] = self.gram(self.ws.id[p], id);
        }
        let (kind, idx, _) = Self::con_info(id);
        let e = Self::normal_end(id);
        let mut gjj = match kind {
            Kind::Box => dot(&self.normals.box_y[idx][..e], &self.normals.box_z[idx][..e]),
            Kind::Row => dot(&self.normals.row_y[idx][..e], &self.normals.row_z[idx][..e]),
        };
        let gu = gjj;
        if let (true, Some(r)) = (soft, self.soft_row(id)) {
            gjj += 1.0 / (2.0 * self.qp.c2[r]);
        }
        // Forward substitution with the unit lower L, by rows (contiguous in
        // the packed storage): y_p = col_p - L[p, ..p] y[..p]; then
        // l = D^{-1} y, d_new = gjj - sum y_p l_p. The leading zeros of col
        // (constraints it does not couple with) are skipped.
        let mut first = m;
        for p in 0..m {
            if self.work_a[p] != 0.0 {
                first = p;
                break;
            }
        }
        for p in (first + 1)..m {
            let base = lidx(p, 0);
            let s = dot(&self.ws.ldl_l[base + first..base + p], &self.work_a[first..p]);
            self.work_a[p] -= s;
        }
        let mut dnew = gjj;
        for c in first..m {
            let y = self.work_a[c];
            let l = y / self.ws.ldl_d[c];
            dnew -= y * l;
            self.work_a[c] = l;
        }
        if dnew.is_nan() || dnew <= GRAM_PIVOT_MIN * gu.max(1e-300) || !dnew.is_finite() {
            return false;
        }
        let base = lidx(m, 0);
        for p in 0..m {
            self.ws.ldl_l[base + p] = self.work_a[p];
        }
        self.ws.ldl_l[base + m] = 1.0;
        self.ws.ldl_d[m] = dnew;
        self.ws.id[m] = id;
        self.ws.soft[m] = soft;
        self.ws.lam[m] = 0.0;
        self.ws.lst[m] = 0.0;
        self.ws.member[id] = true;
        self.ws.len = m + 1;
        self.ws.d[m] = self.con_d(id, soft);
        true
    }

    /// Remove position q from the working set: rank-one update of the trailing
    /// block (L22 D2 L22' + D_q l l', l = L[q+1.., q]), then compaction.
    pub(crate) fn ldl_remove(&mut self, q: usize) {
        let m = self.ws.len;
        if q >= m {
            return;
        }
        for r in (q + 1)..m {
            self.work_p[r] = self.ws.ldl_l[lidx(r, q)];
        }
        let mut alpha = self.ws.ldl_d[q];
        for j in (q + 1)..m {
            let pj = self.work_p[j];
            if pj == 0.0 {
                continue;
            }
            let dj = self.ws.ldl_d[j];
            let dn = dj + alpha * pj * pj;
            let beta = pj * alpha / dn;
            alpha = dj * alpha / dn;
            self.ws.ldl_d[j] = dn;
            for r in (j + 1)..m {
                self.work_p[r] -= pj * self.ws.ldl_l[lidx(r, j)];
                self.ws.ldl_l[lidx(r, j)] += beta * self.work_p[r];
            }
        }
        // Compaction: row r > q becomes row r - 1 without column q.
        for r in (q + 1)..m {
            for c in 0..=r {
                if c == q {
                    continue;
                }
                let nc = if c < q { c } else { c - 1 };
                self.ws.ldl_l[lidx(r - 1, nc)] = self.ws.ldl_l[lidx(r, c)];
            }
        }
        let id = self.ws.id[q];
        if id < NCON {
            self.ws.member[id] = false;
        }
        for p in q..(m - 1) {
            self.ws.ldl_d[p] = self.ws.ldl_d[p + 1];
            self.ws.id[p] = self.ws.id[p + 1];
            self.ws.soft[p] = self.ws.soft[p + 1];
            self.ws.d[p] = self.ws.d[p + 1];
            self.ws.lam[p] = self.ws.lam[p + 1];
            self.ws.lst[p] = self.ws.lst[p + 1];
        }
        self.ws.len = m - 1;
    }

    /// Primal point du = du_unc - L^{-1} D^{-1} sum_W lambda sigma y into `dz`; slacks
    /// s_r = gamma_r^2 (lambda_r - c1_r) of soft-mode rows into `ds`.
    pub(crate) fn primal_from_lambda(&mut self) {
        self.work_v = [0.0; NV];
        // Only soft rows (state-bound rows) have slacks; the rest stay 0.
        for v in self.qp.slack[..NRB].iter_mut() {
            *v = 0.0;
        }
        let mut any = false;
        for p in 0..self.ws.len {
            let lam = self.ws.lam[p];
            let id = self.ws.id[p];
            if self.ws.soft[p] {
                if let Some(r) = self.soft_row(id) {
                    self.qp.slack[r] = fmax(0.0, (lam - self.qp.c1[r]) / (2.0 * self.qp.c2[r]));
                }
            }
            if lam == 0.0 {
                continue;
            }
            let (kind, idx, sigma) = Self::con_info(id);
            let ls = lam * sigma;
            any = true;
            let e = Self::normal_end(id);
            let row = match kind {
                Kind::Box => &self.normals.box_z[idx],
                Kind::Row => &self.normals.row_z[idx],
            };
            axpy(-ls, &row[..e], &mut self.work_v[..e]);
        }
        // du = du_unc + L^{-1} D^{-1} w, w = -sum lambda sigma L^{-T} n (in work_v).
        if !any {
            self.qp.du = self.qp.du_free;
            return;
        }
        // (the rows are D^{-1} y already: work_v = D^{-1} w)
        l_solve(&self.hfac.l, &mut self.work_v, NV);
        for j in 0..NV {
            self.qp.du[j] = self.qp.du_free[j] + self.work_v[j];
        }
    }

    /// Solve the condensed QP; returns (status, active-set iterations).
    pub(crate) fn qp_solve(&mut self) -> (QpStatus, usize) {
        self.ensure_rows();
        // Unconstrained minimiser du_unc = -H^{-1} g (two triangular solves).
        self.build_qgrad();
        for j in 0..NV {
            self.qp.du_free[j] = -self.qp.g[j];
        }
        lt_solve(&self.hfac.l, &mut self.qp.du_free, NV);
        for j in 0..NV {
            self.qp.du_free[j] *= self.hfac.dinv[j];
        }
        l_solve(&self.hfac.l, &mut self.qp.du_free, NV);
        self.clear_multipliers();

        // Hot start: refactor the previous working set with its modes; the dual
        // start lambda = 0 (hard mode) or c1 (soft mode, on its breakpoint) is
        // dual feasible. A re-solve with the same Hessian and working set (the
        // second-order correction: only the bounds moved) keeps the Gram
        // factor of the last QP and renews only the right-hand sides d.
        // (Not after `qp_face`, which leaves no Gram factor.)
        if self.qp.take_resolve() {
            for p in 0..self.ws.len {
                let id = self.ws.id[p];
                let soft = self.ws.soft[p];
                self.ws.d[p] = self.con_d(id, soft);
                self.ws.lam[p] = match self.soft_row(id) {
                    Some(r) if soft => self.qp.c1[r],
                    _ => 0.0,
                };
                self.ws.lst[p] = 0.0;
            }
            return self.qp_iterate();
        }
        let old = self.ws.len;
        self.ws.len = 0;
        for p in 0..old {
            let id = self.ws.id[p];
            if id < NCON {
                self.ws.member[id] = false;
            }
        }
        if self.qp_face(old) {
            return (QpStatus::Optimal, 1);
        }
        self.qp.gram.mark_current();
        // The transformed normals of the members, four at a time in one pass
        // over the factor (`ensure_m_block`), in the order of their first
        // nonzero (so that a block's substitutions start together);
        // `ldl_append` then finds them cached.
        let mut pend = [(0usize, 0usize); NACT];
        let mut np = 0;
        for p in 0..old {
            let id = self.ws.id[p];
            if id >= NCON || !self.con_enabled(id) || self.m_cached(id) {
                continue;
            }
            let end = Self::normal_end(id);
            // insertion by end, last first
            let mut at = np;
            while at > 0 && pend[at - 1].0 < end {
                pend[at] = pend[at - 1];
                at -= 1;
            }
            pend[at] = (end, id);
            np += 1;
        }
        let mut q = 0;
        while q < np {
            let n = (np - q).min(4);
            let mut ids = [0usize; 4];
            for r in 0..n {
                ids[r] = pend[q + r].1;
            }
            self.ensure_m_block(&ids, n);
            q += n;
        }
        for p in 0..old {
            // `w_id[p]`, `w_soft[p]` with p >= w_len are not overwritten before they are read.
            let id = self.ws.id[p];
            let was_soft = self.ws.soft[p];
            if id >= NCON || self.ws.member[id] || !self.con_enabled(id) {
                continue;
            }
            if let (Kind::Row, _, _) = Self::con_info(id) {
                // Never both sides of one row.
                let other = Self::other_side(id);
                if other < NCON && self.ws.member[other] {
                    continue;
                }
            }
            match self.soft_row(id) {
                Some(r) if was_soft => {
                    if self.ldl_append(id, true) {
                        let q = self.ws.len - 1;
                        self.ws.lam[q] = self.qp.c1[r];
                    }
                }
                _ => {
                    let _ = self.ldl_append(id, false);
                }
            }
        }

        self.qp_iterate()
    }

    /// The dual active-set iterations of `qp_solve` from the working set and
    /// Gram factor in place.
    pub(crate) fn qp_iterate(&mut self) -> (QpStatus, usize) {
        let max_it = self.opts.max_qp_iterations.max(1);
        let mut it = 0;
        loop {
            it += 1;
            if it > max_it {
                return (QpStatus::MaxIterations, it - 1);
            }
            let m = self.ws.len;
            // lambda* from (L D L') lambda* = -d_W.
            for p in 0..m {
                self.ws.lst[p] = -self.ws.d[p];
            }
            // By rows of the packed L (contiguous): y_p -= L[p, ..p] y[..p],
            // then y /= D, then for r = m-1 .. 0: y[..r] -= y_r L[r, ..r].
            for p in 1..m {
                let base = lidx(p, 0);
                let s = dot(&self.ws.ldl_l[base..base + p], &self.ws.lst[..p]);
                self.ws.lst[p] -= s;
            }
            for p in 0..m {
                self.ws.lst[p] /= self.ws.ldl_d[p];
            }
            for r in (1..m).rev() {
                let y = self.ws.lst[r];
                if y != 0.0 {
                    let base = lidx(r, 0);
                    axpy(-y, &self.ws.ldl_l[base..base + r], &mut self.ws.lst[..r]);
                }
            }
            let mut scale: f64 = 1.0;
            for p in 0..m {
                scale = fmax(scale, fabs(self.ws.lst[p]));
            }
            if !scale.is_finite() {
                return (QpStatus::Numerical, it);
            }
            let eps_d = DUAL_STEP_EPS * scale;
            // Dual feasibility of lambda* and, if violated, the first breakpoint
            // along lambda + a (lambda* - lambda).
            let mut a_min = f64::INFINITY;
            let mut blk = usize::MAX;
            for p in 0..m {
                let ls = self.ws.lst[p];
                let l = self.ws.lam[p];
                let c1 = match self.soft_row(self.ws.id[p]) {
                    Some(r) => Some(self.qp.c1[r]),
                    None => None,
                };
                let mut consider = |a: f64| {
                    let a = fmin(fmax(a, 0.0), 1.0);
                    if a < a_min {
                        a_min = a;
                        blk = p;
                    }
                };
                match (c1, self.ws.soft[p]) {
                    (Some(c1), true) => {
                        // Soft mode needs lambda >= c1.
                        if ls < c1 - eps_d {
                            consider((l - c1) / (l - ls));
                        }
                    }
                    (Some(c1), false) => {
                        if ls < -eps_d {
                            consider(l / (l - ls));
                        } else if ls > c1 + eps_d {
                            consider((c1 - l) / (ls - l));
                        }
                    }
                    (None, _) => {
                        if ls < -eps_d {
                            consider(l / (l - ls));
                        }
                    }
                }
            }
            if blk == usize::MAX {
                for p in 0..m {
                    self.ws.lam[p] = fmax(self.ws.lst[p], 0.0);
                }
                self.primal_from_lambda();
                // Most violated constraint outside W (the input-constraint
                // rows only when one is on: they are the ids from Self::NCON_SB).
                let mut best = usize::MAX;
                let mut best_val = 0.0;
                let ncand = if self.ic_on { NCON } else { Self::NCON_SB };
                // Each enabled row's c_r du once for both of its sides.
                let mut cdu = [0.0; NR];
                let nrows = if self.ic_on { NR } else { NRB };
                for r in 0..nrows {
                    if self.qp.row_on[r] {
                        let (a, b) = Self::row_cols(r);
                        cdu[r] = dot(&self.qp.rows[r][a..b], &self.qp.du[a..b]);
                    }
                }
                for id in 0..ncand {
                    if self.ws.member[id] || !self.con_enabled(id) {
                        continue;
                    }
                    let sl = match Self::con_info(id) {
                        (Kind::Row, r, sigma) => {
                            let sr = if self.qp.row_soft[r] { self.qp.slack[r] } else { 0.0 };
                            if sigma > 0.0 {
                                self.qp.row_ub[r] - cdu[r] + sr
                            } else {
                                cdu[r] + sr - self.qp.row_lb[r]
                            }
                        }
                        _ => self.con_slack(id, &self.qp.du, &self.qp.slack),
                    };
                    if sl.is_nan() {
                        return (QpStatus::Numerical, it);
                    }
                    if sl < -VIOLATION_TOL && sl < best_val && sl < -VIOLATION_TOL * self.con_scale(id) {
                        let (kind, _, _) = Self::con_info(id);
                        if kind == Kind::Row {
                            let other = Self::other_side(id);
                            if self.ws.member[other] {
                                continue;
                            }
                        }
                        best_val = sl;
                        best = id;
                    }
                }
                if best == usize::MAX {
                    self.store_qp_solution();
                    return (QpStatus::Optimal, it);
                }
                if !self.ldl_append(best, false) {
                    // Dependent: p_W = -L^{-T} l (l in work_a), p_best = 1.
                    for p in (0..m).rev() {
                        let mut s = -self.work_a[p];
                        for r in (p + 1)..m {
                            s -= self.ws.ldl_l[lidx(r, p)] * self.work_p[r];
                        }
                        self.work_p[p] = s;
                    }
                    let mut t = f64::INFINITY;
                    let mut blk = usize::MAX;
                    // Whether `blk` is a soft row of W in hard mode whose growing
                    // multiplier reaches its breakpoint c1 first (it then switches
                    // to soft mode, which removes the dependency).
                    let mut blk_to_soft = false;
                    for p in 0..m {
                        let pp = self.work_p[p];
                        if pp < -DUAL_STEP_EPS {
                            let tt = self.ws.lam[p] / -pp;
                            if tt < t {
                                t = tt;
                                blk = p;
                                blk_to_soft = false;
                            }
                        } else if pp > DUAL_STEP_EPS && !self.ws.soft[p] {
                            if let Some(r) = self.soft_row(self.ws.id[p]) {
                                let tt = fmax((self.qp.c1[r] - self.ws.lam[p]) / pp, 0.0);
                                if tt < t {
                                    t = tt;
                                    blk = p;
                                    blk_to_soft = true;
                                }
                            }
                        }
                    }
                    // A soft row's multiplier reaches its breakpoint c1 at t = c1:
                    // there it switches to soft mode, which is never singular.
                    let soft_c1 = match self.soft_row(best) {
                        Some(r) => self.qp.c1[r],
                        None => f64::INFINITY,
                    };
                    if blk_to_soft && !(soft_c1.is_finite() && soft_c1 <= t) {
                        // Step to the breakpoint of W's soft row `blk`, switch it
                        // to soft mode (lambda = c1), then add `best` with lambda t.
                        for p in 0..m {
                            self.ws.lam[p] = fmax(self.ws.lam[p] + t * self.work_p[p], 0.0);
                        }
                        let id = self.ws.id[blk];
                        let c1 = match self.soft_row(id) {
                            Some(r) => self.qp.c1[r],
                            None => self.ws.lam[blk],
                        };
                        self.ldl_remove(blk);
                        if !self.ldl_append(id, true) {
                            return (QpStatus::Numerical, it);
                        }
                        self.ws.lam[self.ws.len - 1] = c1;
                        if !self.ldl_append(best, false) {
                            return (QpStatus::Numerical, it);
                        }
                        self.ws.lam[self.ws.len - 1] = t;
                        continue;
                    }
                    if soft_c1.is_finite() && soft_c1 <= t {
                        for p in 0..m {
                            self.ws.lam[p] = fmax(self.ws.lam[p] + soft_c1 * self.work_p[p], 0.0);
                        }
                        if !self.ldl_append(best, true) {
                            return (QpStatus::Numerical, it);
                        }
                        self.ws.lam[self.ws.len - 1] = soft_c1;
                        continue;
                    }
                    if blk == usize::MAX {
                        return (QpStatus::Infeasible, it);
                    }
                    for p in 0..m {
                        self.ws.lam[p] = fmax(self.ws.lam[p] + t * self.work_p[p], 0.0);
                    }
                    self.ws.lam[blk] = 0.0;
                    self.ldl_remove(blk);
                    if !self.ldl_append(best, false) {
                        return (QpStatus::Numerical, it);
                    }
                    self.ws.lam[self.ws.len - 1] = t;
                }
            } else {
                // Step to the breakpoint, then remove or switch the mode of `blk`.
                let a = a_min;
                for p in 0..m {
                    let l = self.ws.lam[p];
                    self.ws.lam[p] = fmax(l + a * (self.ws.lst[p] - l), 0.0);
                }
                let id = self.ws.id[blk];
                let soft = self.ws.soft[blk];
                let lam = self.ws.lam[blk];
                let to_zero = match self.soft_row(id) {
                    Some(r) => !soft && self.ws.lst[blk] < self.qp.c1[r],
                    None => true,
                };
                self.ldl_remove(blk);
                if !to_zero {
                    // Mode switch at lambda = c1: re-append with the other mode.
                    let c1 = match self.soft_row(id) {
                        Some(r) => self.qp.c1[r],
                        None => lam,
                    };
                    if self.ldl_append(id, !soft) {
                        let q = self.ws.len - 1;
                        self.ws.lam[q] = c1;
                    } else if !soft {
                        // Soft mode is never singular.
                        return (QpStatus::Numerical, it);
                    } else {
                        // Back to hard mode, but the row's normal depends on W:
                        // p = (-L^{-T} l, 1) has M' p = 0, and moving along -p
                        // (lambda_row = c1 - t) keeps the primal point. Stop where
                        // a multiplier reaches zero: the row's (it leaves W) or
                        // another's (removed, then the row is appended).
                        let m2 = self.ws.len;
                        for p in (0..m2).rev() {
                            let mut s = -self.work_a[p];
                            for r in (p + 1)..m2 {
                                s -= self.ws.ldl_l[lidx(r, p)] * self.work_p[r];
                            }
                            self.work_p[p] = s;
                        }
                        let mut t = c1;
                        let mut blk2 = usize::MAX;
                        for p in 0..m2 {
                            let pp = self.work_p[p];
                            if pp > DUAL_STEP_EPS {
                                let tt = self.ws.lam[p] / pp;
                                if tt < t {
                                    t = tt;
                                    blk2 = p;
                                }
                            }
                        }
                        for p in 0..m2 {
                            self.ws.lam[p] = fmax(self.ws.lam[p] - t * self.work_p[p], 0.0);
                        }
                        if blk2 < m2 {
                            self.ws.lam[blk2] = 0.0;
                            self.ldl_remove(blk2);
                            if !self.ldl_append(id, false) {
                                return (QpStatus::Numerical, it);
                            }
                            let q = self.ws.len - 1;
                            self.ws.lam[q] = fmax(c1 - t, 0.0);
                        }
                    }
                }
            }
        }
    }

    /// Zero the constraint and slack multipliers (the input-constraint part only
    /// when one is on: it stays 0 otherwise, see `refresh_input_rows`).
    pub(crate) fn clear_multipliers(&mut self) {
        let n = if self.ic_on { NCON } else { Self::NCON_SB };
        for l in self.qp.lam[..n].iter_mut() {
            *l = 0.0;
        }
        for l in self.qp.lam_slack[..NRB].iter_mut() {
            *l = 0.0;
        }
    }

    /// Multipliers per constraint and the QP objective at (dz, ds).
    pub(crate) fn store_qp_solution(&mut self) {
        self.clear_multipliers();
        // Slack nonnegativity multipliers: c1 for rows outside W, c1 - lambda in
        // hard mode, 0 in soft mode.
        for r in 0..NRB {
            self.qp.lam_slack[r] = if self.qp.row_soft[r] { self.qp.c1[r] } else { 0.0 };
        }
        for p in 0..self.ws.len {
            let id = self.ws.id[p];
            if id < NCON {
                self.qp.lam[id] = self.ws.lam[p];
                if let Some(r) = self.soft_row(id) {
                    self.qp.lam_slack[r] = if self.ws.soft[p] {
                        0.0
                    } else {
                        fmax(0.0, self.qp.c1[r] - self.ws.lam[p])
                    };
                }
            }
        }
        // g' du + 1/2 du' H du, kept for the line search. At the QP's solution
        // H du = -g - sum_W lambda sigma n (both the dual iterations' and the
        // face's du), so du' H du = -g' du - sum_W lambda sigma n' du: O(NV)
        // plus the members' rows, not the O(NV^2) product with the factor.
        let gdu = dot(&self.qp.g, &self.qp.du);
        let mut ndu = 0.0;
        for p in 0..self.ws.len {
            let (id, lam) = (self.ws.id[p], self.ws.lam[p]);
            if id >= NCON || lam == 0.0 {
                continue;
            }
            let (kind, idx, sigma) = Self::con_info(id);
            let t = match kind {
                Kind::Box => self.qp.du[idx],
                Kind::Row => {
                    let (a, e) = Self::row_cols(idx);
                    dot(&self.qp.rows[idx][a..e], &self.qp.du[a..e])
                }
            };
            ndu += lam * sigma * t;
        }
        let mut quad = 0.5 * (gdu - ndu);
        let mut obj = quad;
        // The line search's model is the QP's without the augmentation: remove
        // sum_W rho_i (1/2 (a_i' du)^2 - b_i a_i' du), which `build_qgrad` and
        // the augmented factor add (a constant -1/2 rho_i b_i^2 on the face).
        if self.aug.is_on() {
            for q in 0..self.aug.len {
                let (kind, idx, sigma) = Self::con_info(self.aug.id[q]);
                let b = self.working_bound(kind, idx, sigma);
                let t = match kind {
                    Kind::Box => self.qp.du[idx],
                    Kind::Row => {
                        let (a, e) = Self::row_cols(idx);
                        dot(&self.qp.rows[idx][a..e], &self.qp.du[a..e])
                    }
                };
                quad -= self.aug.rho[q] * (0.5 * t * t - b * t);
            }
        }
        self.qp.quad = quad;
        for r in 0..NRB {
            if self.qp.row_soft[r] {
                obj += self.qp.c1[r] * self.qp.slack[r] + self.qp.c2[r] * self.qp.slack[r] * self.qp.slack[r];
            }
        }
        self.qp.obj = obj;
    }
}
