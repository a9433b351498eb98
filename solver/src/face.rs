//! The face hot start: primal-dual active-set steps on the shifted
//! working set's face, before the dual iterations.

use crate::linalg::*;
use crate::qp::Kind;
use crate::state::Validity;
use crate::tol::{DUAL_STEP_EPS, SCHUR_PIVOT_MIN, VIOLATION_TOL};
use crate::{FACE_COST_RATIO, FACE_STEPS};

/// The face hot start's reduced factor U' D U = H_FF + l I on the free inputs of a box face, and the state rows' transformed normals and Schur complement; kept for the next call on the same face (the second-order correction's re-solve).
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct FaceCache<const NV: usize, const NRB: usize> {
    /// Whether the factor is that of H's (stale when H is factored again).
    factor: Validity,
    /// The box face: 0 free, +1 upper, -1 lower bound.
    pub(crate) side: [i8; NV],
    /// The damping l of the factor.
    pub(crate) l: f64,
    /// Free inputs.
    pub(crate) nf: usize,
    /// The free inputs, in descending order.
    pub(crate) free: [usize; NV],
    /// The unit upper factor U.
    pub(crate) c: [[f64; NV]; NV],
    /// 1 / D.
    pub(crate) dinv: [f64; NV],
    /// y_r = U^{-T} c_r,F of state row r (sigma = +1), zero before `y_st[r]`.
    pub(crate) y: [[f64; NV]; NRB],
    /// First nonzero entry of `y[r]`.
    pub(crate) y_st: [usize; NRB],
    /// Whether `y[r]` is that of the factor and the rows.
    y_state: [Validity; NRB],
    /// The rows' Schur complement Y' D^{-1} Y + Gamma (upper triangle), then its factor.
    pub(crate) s: [[f64; NRB]; NRB],
}

impl<const NV: usize, const NRB: usize> FaceCache<NV, NRB> {
    /// H was factored again: the reduced factor is to be made anew.
    pub(crate) fn invalidate_factor(&mut self) {
        self.factor.invalidate();
    }

    /// The rows or the face changed: the rows' `y` are to be made anew.
    pub(crate) fn invalidate_rows(&mut self) {
        self.y_state = [Validity::Stale; NRB];
    }
}

impl_solver! {
    /// Hot start on a face: the previous working set (its first `old`
    /// entries of `w_id`: input boxes A, state-bound rows R with their
    /// modes) is taken as the QP's active set and the QP is solved in
    /// primal form on it, each step on the current face:
    ///   du_A at its bounds,
    ///   (H_FF + l I) du_F = r0 - N_F lambda_R,  r0 = -(g_F + H_FA du_A)  (reduced factor U' D U),
    ///   (Y' D^{-1} Y + Gamma) lambda_R = Y' D^{-1} y0 + N_A' du_A - b_R + Gamma c1
    ///     (Y = U^{-T} N_F, y0 = U^{-T} r0),
    ///   lambda_i = -sigma_i ((H + l I) du + g + N_R lambda_R)_i  (i in A),
    /// with H, g and the damping l of the QP, Gamma = 1 / (2 c2) for the
    /// rows in soft mode (their slack is Gamma (lambda - c1)), 0 in hard
    /// mode. Then, as a primal-dual active-set step (Hintermueller, Ito and
    /// Kunisch): members with a negative multiplier leave, a hard-mode soft
    /// row above c1 switches to soft mode and a soft-mode row below c1 back,
    /// free inputs outside their bounds and violated rows join. Where
    /// nothing changes (to the dual iterations' tolerances) the KKT
    /// conditions of the strictly convex QP hold: that is its solution,
    /// found without the Gram factor of the working set (the Gram state is
    /// stale). The free inputs are ordered last to first, so that y_r of a
    /// row of stage k (columns before u_k) is zero on the free inputs of
    /// stages k and later, which come first. The reduced factor and the y_r are kept for the next
    /// call on the same face (the second-order correction's re-solve, which
    /// moves only the bounds). It is tried only where it is cheaper than the
    /// Gram factor (`FACE_COST_RATIO`), and without input-constraint rows;
    /// after `FACE_STEPS` steps nothing is changed and it returns false: the
    /// dual iterations take over.
    pub(crate) fn qp_face(&mut self, old: usize) -> bool {
        if !self.opts.face_hot_start || (NRI > 0 && self.ic_on) || old == 0 {
            return false;
        }
        // side[v]: 0 free, +1 at the upper bound, -1 at the lower; the rows
        // of the face as (id, soft mode), one side per row (`rside`).
        let mut side = [0i8; NV];
        let mut rows = [(0usize, false); NRB];
        let mut rside = [0i8; NRB];
        let mut nr = 0;
        let mut gram_cost = 0;
        for p in 0..old {
            let id = self.ws.id[p];
            if id >= Self::NCON_SB || !self.con_enabled(id) {
                return false;
            }
            let (kind, idx, sigma) = Self::con_info(id);
            let sg = if sigma > 0.0 { 1 } else { -1 };
            match kind {
                Kind::Box => {
                    if side[idx] != 0 {
                        return false;
                    }
                    side[idx] = sg;
                    gram_cost += (NV - idx) * (NV - idx) / 2;
                }
                Kind::Row => {
                    if rside[idx] != 0 {
                        return false;
                    }
                    rside[idx] = sg;
                    rows[nr] = (id, self.ws.soft[p] && self.qp.row_soft[idx]);
                    nr += 1;
                    gram_cost += NV * NV / 2;
                }
            }
        }
        // The Gram entries (box-box ones are read from H^{-1} where it is
        // stored) and the factor of the working set.
        let pairs = if self.hfac.hinv_current() {
            old * old - (old - nr) * (old - nr)
        } else {
            old * old
        };
        gram_cost += pairs * NV / 4 + old * old * old / 6;
        let l = self.lm.now;
        let mut du = [0.0; NV];
        let mut lam = [0.0; NV];
        let mut lam_r = [0.0; NRB];
        // Multiply-adds of a step: the reduced factor and the rows' y_r (on a
        // new face), H du, the substitutions, S and its factor.
        let mut spent = 0;
        for step in 0..FACE_STEPS {
            // y_r of a row of stage k has the length m_r of the free inputs
            // before u_k (free_before).
            let mut free_before = [0usize; NV];
            let mut nf = 0;
            for v in 0..NV {
                free_before[v] = nf;
                nf += usize::from(side[v] == 0);
            }
            let (mut m1, mut m2) = (0, 0);
            for &(id, _) in &rows[..nr] {
                let end = Self::row_cols(Self::con_info(id).1).1;
                let m = if end < NV { free_before[end] } else { nf };
                m1 += m;
                m2 += m * m;
            }
            let refactor = !(self.face.factor.is_current() && self.face.l == l && self.face.side == side);
            let mut cost = NV * NV + nf * nf + nr * m1 / 2 + nr * nr * nr / 6;
            if refactor {
                cost += nf * nf * nf / 6 + m2 / 2;
            }
            spent += cost;
            // Tried if FACE_COST_RATIO steps cost at most the Gram factor;
            // continued while the steps together cost at most
            // FACE_COST_RATIO times it.
            if (step == 0 && FACE_COST_RATIO * cost > gram_cost)
                || spent > FACE_COST_RATIO * gram_cost
            {
                return false;
            }
            // (The cached factor is for this face: its `face_nf` is nf.)
            if refactor && !self.face_factor(&side, l) {
                return false;
            }
            // du_A at the bounds, zero on F; y0 = U^{-T} r0.
            for v in 0..NV {
                du[v] = match side[v] {
                    0 => 0.0,
                    1 => self.qp.du_ub[v],
                    _ => self.qp.du_lb[v],
                };
            }
            // (H + l I) du from the factor (du is zero on F).
            let hdu = self.factor_product(&du);
            let mut y0 = [0.0; NV];
            for p in 0..nf {
                let v = self.face.free[p];
                y0[p] = -(self.qp.g[v] + hdu[v]);
            }
            ut_solve(&self.face.c, &mut y0, 0, nf);
            // The rows: y_r, S = Y' D^{-1} Y + Gamma (upper triangle) and its
            // right-hand side.
            let mut rhs = [0.0; NRB];
            let (mut sref, mut sdinv) = ([0.0; NRB], [0.0; NRB]);
            for a in 0..nr {
                let (id, soft) = rows[a];
                let (_, ra, sa) = Self::con_info(id);
                self.ensure_face_y(ra);
                let sta = self.face.y_st[ra];
                let ya = &self.face.y[ra];
                let dv = &self.face.dinv;
                for b in 0..a {
                    let (_, rb, sb) = Self::con_info(rows[b].0);
                    let st = sta.max(self.face.y_st[rb]);
                    self.face.s[b][a] =
                        sa * sb * dotw(&ya[st..nf], &self.face.y[rb][st..nf], &dv[st..nf]);
                }
                let mut saa = dotw(&ya[sta..nf], &ya[sta..nf], &dv[sta..nf]);
                // N_A' du_A - b = -(slack of du_A alone).
                let mut r = sa * dotw(&ya[sta..nf], &y0[sta..nf], &dv[sta..nf])
                    - self.con_slack_with(id, &du, 0.0);
                if soft {
                    let gamma = 1.0 / (2.0 * self.qp.c2[ra]);
                    saa += gamma;
                    r += gamma * self.qp.c1[ra];
                }
                self.face.s[a][a] = saa;
                sref[a] = saa;
                rhs[a] = r;
            }
            // U_S' D_S U_S lambda_R = rhs (the Gram factor's pivot tolerance).
            if !udu_factor(&mut self.face.s, nr, &mut sdinv, &sref, SCHUR_PIVOT_MIN) {
                return false;
            }
            ut_solve(&self.face.s, &mut rhs, 0, nr);
            for a in 0..nr {
                rhs[a] *= sdinv[a];
            }
            u_solve(&self.face.s, &mut rhs, nr);
            lam_r[..nr].copy_from_slice(&rhs[..nr]);
            // du_F = U^{-1} D^{-1} (y0 - sum sigma_a lambda_a y_a); N_R lambda_R in `nl`.
            let mut nl = [0.0; NV];
            for a in 0..nr {
                let (_, ra, sa) = Self::con_info(rows[a].0);
                let sta = self.face.y_st[ra];
                axpy(-sa * lam_r[a], &self.face.y[ra][sta..nf], &mut y0[sta..nf]);
                let (c0, c1) = Self::row_cols(ra);
                axpy(sa * lam_r[a], &self.qp.rows[ra][c0..c1], &mut nl[c0..c1]);
            }
            for p in 0..nf {
                y0[p] *= self.face.dinv[p];
            }
            u_solve(&self.face.c, &mut y0, nf);
            for p in 0..nf {
                du[self.face.free[p]] = y0[p];
            }
            // Multipliers on A; dual feasibility as `qp_iterate` tests it,
            // primal feasibility as it tests slacks.
            let mut scale: f64 = 1.0;
            let hdu = self.factor_product(&du);
            for v in 0..NV {
                if side[v] != 0 {
                    let r = self.qp.g[v] + hdu[v] + nl[v];
                    lam[v] = -f64::from(side[v]) * r;
                    scale = fmax(scale, fabs(lam[v]));
                }
            }
            for a in 0..nr {
                scale = fmax(scale, fabs(lam_r[a]));
            }
            if !scale.is_finite() || lam_r[..nr].iter().any(|v| v.is_nan()) {
                return false;
            }
            let eps_d = DUAL_STEP_EPS * scale;
            let mut changed = false;
            for v in 0..NV {
                if side[v] != 0 {
                    if lam[v] < -eps_d {
                        side[v] = 0;
                        changed = true;
                    }
                } else if du[v].is_nan() {
                    return false;
                } else if self.qp.du_ub[v] - du[v] < -VIOLATION_TOL {
                    side[v] = 1;
                    changed = true;
                } else if du[v] - self.qp.du_lb[v] < -VIOLATION_TOL {
                    side[v] = -1;
                    changed = true;
                }
            }
            let mut a = 0;
            let mut kept = 0;
            while a < nr {
                let (id, soft) = rows[a];
                let (_, r, _) = Self::con_info(id);
                let lr = lam_r[a];
                let c1 = if self.qp.row_soft[r] {
                    self.qp.c1[r]
                } else {
                    f64::INFINITY
                };
                if soft && lr < c1 - eps_d {
                    rows[a].1 = false;
                    changed = true;
                } else if !soft && lr > c1 + eps_d {
                    rows[a].1 = true;
                    changed = true;
                } else if !soft && lr < -eps_d {
                    rside[r] = 0;
                    changed = true;
                    a += 1;
                    continue;
                }
                rows[kept] = rows[a];
                lam_r[kept] = lr;
                kept += 1;
                a += 1;
            }
            nr = kept;
            for r in 0..NRB {
                if rside[r] != 0 || !self.qp.row_on[r] {
                    continue;
                }
                for id in [2 * NV + r, 2 * NV + NRB + r] {
                    let sl = self.con_slack_with(id, &du, 0.0);
                    if sl.is_nan() {
                        return false;
                    }
                    if sl < -VIOLATION_TOL && rside[r] == 0 && sl < -VIOLATION_TOL * self.con_scale(id) {
                        rside[r] = if id < 2 * NV + NRB { 1 } else { -1 };
                        rows[nr] = (id, false);
                        nr += 1;
                        changed = true;
                    }
                }
            }
            if changed {
                continue;
            }
            // The solution: the working set is A (in input order), then R.
            for v in self.qp.slack[..NRB].iter_mut() {
                *v = 0.0;
            }
            let mut m = 0;
            for v in 0..NV {
                if side[v] != 0 {
                    let id = if side[v] > 0 { v } else { NV + v };
                    self.face_member(m, id, false, lam[v]);
                    m += 1;
                }
            }
            for a in 0..nr {
                let (id, soft) = rows[a];
                self.face_member(m, id, soft, lam_r[a]);
                if soft {
                    let (_, r, _) = Self::con_info(id);
                    self.qp.slack[r] = fmax(0.0, (lam_r[a] - self.qp.c1[r]) / (2.0 * self.qp.c2[r]));
                }
                m += 1;
            }
            self.ws.len = m;
            self.qp.du = du;
            self.qp.gram_dropped();
            self.store_qp_solution();
            return true;
        }
        false
    }

    /// Working-set entry m of `qp_face`'s solution: constraint `id` in mode
    /// `soft` with multiplier `lam`.
    pub(crate) fn face_member(&mut self, m: usize, id: usize, soft: bool, lam: f64) {
        self.ws.member[id] = true;
        self.ws.id[m] = id;
        self.ws.soft[m] = soft;
        self.ws.lam[m] = fmax(lam, 0.0);
        self.ws.lst[m] = lam;
        self.ws.d[m] = self.con_d(id, soft);
    }

    /// (H + l I) x from the factor in store (`ldl_rev_product`): the QP's
    /// Hessian without forming it.
    pub(crate) fn factor_product(&self, x: &[f64; NV]) -> [f64; NV] {
        ldl_rev_product(&self.hfac.l, &self.hfac.dinv, x, NV)
    }

    /// `qp_face`'s reduced factor for the face `side`: the free inputs last
    /// to first, U' D U = H_FF + l I, from the factor in store H + l I =
    /// L' D L without forming H_FF (`ldl_rev_restrict`: a rank-one update
    /// per bound input). False if a pivot is not positive.
    pub(crate) fn face_factor(&mut self, side: &[i8; NV], l: f64) -> bool {
        self.face.invalidate_factor();
        self.face.invalidate_rows();
        let mut nf = 0;
        for v in (0..NV).rev() {
            if side[v] == 0 {
                self.face.free[nf] = v;
                nf += 1;
            }
        }
        self.face.nf = nf;
        let free = self.face.free;
        if !ldl_rev_restrict(&self.hfac.l, &self.hfac.dinv, NV, &free[..nf], &mut self.face.c, &mut self.face.dinv) {
            return false;
        }
        self.face.side = *side;
        self.face.l = l;
        self.face.factor.mark_current();
        true
    }

    /// Caches y_r = U^{-T} c_r,F of state-bound row r on the current face:
    /// c_r is zero from the inputs of its stage on, which come first.
    pub(crate) fn ensure_face_y(&mut self, r: usize) {
        if self.face.y_state[r].is_current() {
            return;
        }
        let end = Self::row_cols(r).1;
        let nf = self.face.nf;
        let mut y = [0.0; NV];
        let mut st = nf;
        for p in 0..nf {
            let v = self.face.free[p];
            if v < end {
                if st == nf {
                    st = p;
                }
                y[p] = self.qp.rows[r][v];
            }
        }
        ut_solve(&self.face.c, &mut y, st, nf);
        self.face.y[r] = y;
        self.face.y_st[r] = st;
        self.face.y_state[r].mark_current();
    }
}
