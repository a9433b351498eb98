//! Globalisation: the backtracking line search on the exact merit function
//! (monotone or against the last iterates' merits), the second-order
//! corrections of a rejected full step and the expansion of a step taken
//! where the exact Hessian had negative curvature.

use crate::linalg::*;
use crate::options::MERIT_MEMORY_MAX;
use crate::qp::QpStatus;
use crate::tol::{ARMIJO, MAX_STEP_EXPANSIONS, MIN_PREDICTED_DECREASE};

impl_solver! {
    /// The second-order correction also corrects the outputs' linearisation
    /// error (outputs that are states; not on the constant-A path, whose
    /// trials overwrite the linearisation's Jacobians).
    const OUTPUT_CORRECTION: bool = M::STATE_OUTPUTS && !Self::ACF;

    /// `OUTPUT_CORRECTION`, and no input-constraint row on: with CNMPC-F's
    /// per-rotor rows it raised the failed solves (docs/benchmarks.md).
    fn output_correction(&self) -> bool {
        Self::OUTPUT_CORRECTION && !self.ic_on
    }

    /// Backtracking line search on the merit function
    ///   phi(u) = J(u) + sum_soft (c1 v+ + c2 v+^2) + mu sum_hard v+,
    /// Armijo condition phi(u + a du) <= phi_ref - 1e-4 a pred, phi_ref the
    /// largest merit of the last `Options::nonmonotone_memory` iterates (phi(u)
    /// with a memory of 1), with the model decrease
    ///   pred = -(g' du + 1/2 du' H du) + [soft/hard penalty of the linearised
    ///          violations at du=0] - [the same at du],
    /// which is >= 0 for the QP step once mu >= max lambda_hard. A full step
    /// that decreases the merit after the exact Hessian was projected for its
    /// negative curvature is expanded (`expand_step`).
    pub(crate) fn line_search(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
        mu: &mut f64,
    ) -> f64 {
        self.ls_merit = f64::NAN;
        let d = self.data;
        *mu = fmax(*mu, self.hard_penalty_from_multipliers());
        // Model decrease: g' du + 1/2 du' H du of the QP just solved.
        let lin = self.qp.quad;
        let (pen0, pen1) = self.linearised_penalties(*mu);
        let pred = -lin + pen0 - pen1;
        let ic_rows = self.ic;
        let ic = self.ic_on.then_some(&ic_rows);
        let (j0, s0, h0, _) = Self::trajectory_cost(&d, &self.x, &self.u, reference, ic, (&self.params, stage, &self.sw));
        let phi_now = j0 + s0 + *mu * h0;
        // Near a solution the decrease is at round-off level: take the full step
        // (expanded where the projected model missed negative curvature: there
        // the iterate is near a saddle, not a solution).
        if pred.is_nan() || pred <= MIN_PREDICTED_DECREASE * (1.0 + fabs(phi_now)) {
            if !pred.is_nan() && self.expandable() {
                if let Some(phi1) = self.trial_merit(1.0, x0, reference, stage, *mu) {
                    if phi1 < phi_now {
                        return self.expand_step(phi1, x0, reference, stage, *mu);
                    }
                }
            }
            return 1.0;
        }
        // The Armijo test's reference: the largest merit of the last
        // `nonmonotone_memory` iterates (this one included).
        let phi0 = self.merits.push_and_reference(phi_now, self.opts.nonmonotone_memory);
        let mut alpha = 1.0;
        for it in 0..self.opts.max_line_search.max(1) {
            if let Some(phi1) = self.trial_merit(alpha, x0, reference, stage, *mu) {
                if phi1 <= phi0 - ARMIJO * alpha * pred {
                    self.ls_merit = phi1;
                    if it == 0 && self.expandable() {
                        return self.expand_step(phi1, x0, reference, stage, *mu);
                    }
                    return alpha;
                }
                if it == 0 && self.second_order_correction(x0, reference, stage, *mu, phi0, pred) {
                    return 1.0;
                }
            }
            alpha *= 0.5;
        }
        alpha
    }

    /// A full step may be expanded (`expand_step`): the exact Hessian was
    /// projected for its negative curvature, and no input-constraint row is
    /// on (a longer step, clipped to the input box only, leaves their
    /// polytope: CNMPC-F's per-rotor rows then failed more QPs).
    fn expandable(&self) -> bool {
        self.exact.negative_curvature() && !self.ic_on
    }

    /// The full step, accepted with merit `phi1`, doubled up to
    /// `MAX_STEP_EXPANSIONS` times while the merit keeps falling; the step
    /// length taken, its trial left in `ut`, `xt`. Only after the exact
    /// Hessian (and its working-set augmentation) failed to factor and its
    /// W_k were projected: the projection drops the negative curvature, so the
    /// model's step is too short along it (CNMPC-F's free yaw, whose iterates
    /// otherwise creep along the flat heading direction).
    fn expand_step(
        &mut self,
        phi1: f64,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
        mu: f64,
    ) -> f64 {
        let (mut best, mut phi_best) = (1.0, phi1);
        let mut last = 1.0;
        for _ in 0..MAX_STEP_EXPANSIONS {
            last = 2.0 * best;
            match self.trial_merit(last, x0, reference, stage, mu) {
                Some(phi) if phi < phi_best => {
                    best = last;
                    phi_best = phi;
                }
                _ => break,
            }
        }
        if last != best {
            // The last trial was rejected: put the accepted one back.
            let _ = self.trial_merit(best, x0, reference, stage, mu);
        }
        self.ls_merit = phi_best;
        best
    }

    /// The penalty parameter of the hard bounds and rows that the QP just
    /// solved asks for: 2 max lambda_hard (the merits never lower it).
    pub(crate) fn hard_penalty_from_multipliers(&self) -> f64 {
        let d = &self.data;
        let first = d.first_bounded_stage;
        let mut lmax: f64 = 0.0;
        for k in Self::first_row_stage(first)..=N {
            for i in 0..NSB {
                if !d.soft[i] {
                    let r = k * NSB + i;
                    lmax = fmax(lmax, self.qp.lam[2 * NV + r]);
                    lmax = fmax(lmax, self.qp.lam[2 * NV + NRB + r]);
                }
            }
        }
        if self.ic_on {
            for l in &self.qp.lam[Self::NCON_SB..] {
                lmax = fmax(lmax, *l);
            }
        }
        2.0 * lmax
    }

    /// The bounds' and hard input rows' penalties (soft: c1 v+ + c2 v+^2,
    /// hard: mu v+) of their linearisation at du = 0 and at the QP step du.
    pub(crate) fn linearised_penalties(&self, mu: f64) -> (f64, f64) {
        let d = &self.data;
        let first = d.first_bounded_stage;
        let mut pen0 = 0.0;
        let mut pen1 = 0.0;
        for k in Self::first_row_stage(first)..=N {
            for i in 0..NSB {
                if !Self::bound_on(k, i, first) {
                    continue;
                }
                let r = k * NSB + i;
                let xv = self.bound_value(k, i);
                let e = Self::row_cols(r).1;
                let xl = xv + dot(&self.qp.rows[r][..e], &self.qp.du[..e]);
                let v0 = violation(xv, d.x_lb[i], d.x_ub[i]);
                let v1 = violation(xl, d.x_lb[i], d.x_ub[i]);
                if d.soft[i] {
                    pen0 += d.soft_l1[i] * v0 + d.soft_l2[i] * v0 * v0;
                    pen1 += d.soft_l1[i] * v1 + d.soft_l2[i] * v1 * v1;
                } else {
                    pen0 += mu * v0;
                    pen1 += mu * v1;
                }
            }
        }
        if self.ic_on {
            // Hard input-constraint rows: linear, so the linearised violation
            // at du is the exact one, c(u_k + du_k) = D (u_k + du_k) + e.
            for k in 0..N {
                for j in 0..NIC {
                    if !self.ic_row_on[j] {
                        continue;
                    }
                    let c0 = dot(&self.ic.rows[j], &self.u[k]) + self.ic.offset[j];
                    let c1 = c0 + dot(&self.ic.rows[j], &self.qp.du[k * NU..(k + 1) * NU]);
                    pen0 += mu * violation(c0, d.ic_lb[j], d.ic_ub[j]);
                    pen1 += mu * violation(c1, d.ic_lb[j], d.ic_ub[j]);
                }
            }
        }
        (pen0, pen1)
    }

    /// Merit of the trial u + alpha du (clipped to the input box) in `ut`,
    /// `xt`; None if its rollout is not finite.
    pub(crate) fn trial_merit(
        &mut self,
        alpha: f64,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
        mu: f64,
    ) -> Option<f64> {
        let d = self.data;
        for k in 0..N {
            for i in 0..NU {
                let v = self.u[k][i] + alpha * self.qp.du[k * NU + i];
                self.ut[k][i] = fmin(fmax(v, d.u_lb[i]), d.u_ub[i]);
            }
        }
        // Constant-A fast path: the trial's Jacobians too (the next
        // linearisation, at the accepted trial, reuses them).
        let ok = if Self::ACF {
            self.lin.set_trial(false);
            self.xt[0] = *x0;
            for k in 0..N {
                self.xt[k + 1] = M::discrete_jacobians(
                    &self.xt[k],
                    &self.ut[k],
                    &stage[k],
                    &self.params,
                    &mut self.lin.a[k],
                    &mut self.lin.b[k],
                );
            }
            let f = self.xt.iter().all(|x| x.iter().all(|v| v.is_finite()));
            self.lin.set_trial(f);
            f
        } else {
            Self::rollout(&self.params, x0, &self.ut, stage, &mut self.xt)
        };
        if !ok {
            return None;
        }
        let ic_rows = self.ic;
        let ic = self.ic_on.then_some(&ic_rows);
        let (j1, s1, h1, _) = Self::trajectory_cost(&d, &self.xt, &self.ut, reference, ic, (&self.params, stage, &self.sw));
        Some(j1 + s1 + mu * h1)
    }

    /// Second-order correction of the rejected full step in `xt` (see
    /// `Options::second_order_correction`): true if the corrected step, left
    /// in `dz` with its QP's multipliers, passes the Armijo test of the
    /// original step's predicted decrease `pred`; otherwise the QP solution is
    /// restored.
    pub(crate) fn second_order_correction(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
        mu: f64,
        phi0: f64,
        pred: f64,
    ) -> bool {
        if self.opts.second_order_corrections == 0 || NSB == 0 || (M::A_CONSTANT && M::B_CONSTANT) || !M::PLAIN_BOUNDS {
            return false;
        }
        let mut shift = [0.0; NRB];
        // The states' linearisation error along the trajectory, and the QP's
        // gradient, which the correction of the outputs' error changes.
        let mut err = [[0.0; NX]; N1];
        if !self.grow_corrections(&mut shift, &mut err) {
            return false;
        }
        let g = self.lin.g;
        // The QP solution and working set, to restore on rejection.
        let (dz, ds, lam_con, lam_slack) = (self.qp.du, self.qp.slack, self.qp.lam, self.qp.lam_slack);
        let (qp_obj, qp_quad) = (self.qp.obj, self.qp.quad);
        let (w_id, w_soft, w_len, in_w) = (self.ws.id, self.ws.soft, self.ws.len, self.ws.member);
        // Up to `second_order_corrections` re-solves, each with the shift
        // grown by the last corrected step's own linearisation error
        // (e <- e + x(u + d) - x(u) - C d), while the merit rejects the step.
        for round in 0..self.opts.second_order_corrections {
            for r in 0..NRB {
                self.qp.row_lb[r] -= shift[r];
                self.qp.row_ub[r] -= shift[r];
            }
            if self.output_correction() {
                self.lin.g = g;
                self.add_output_error_gradient(&err);
            }
            // Same Hessian and working set as the QP just solved: its Gram factor holds.
            self.qp.request_resolve();
            let (qs, _) = self.qp_solve();
            self.lin.g = g;
            for r in 0..NRB {
                self.qp.row_lb[r] += shift[r];
                self.qp.row_ub[r] += shift[r];
            }
            if qs != QpStatus::Optimal {
                break;
            }
            let Some(phi1) = self.trial_merit(1.0, x0, reference, stage, mu) else {
                break;
            };
            if phi1 <= phi0 - ARMIJO * pred {
                self.ls_merit = phi1;
                return true;
            }
            if round + 1 == self.opts.second_order_corrections || !self.grow_corrections(&mut shift, &mut err) {
                break;
            }
        }
        self.qp.du = dz;
        self.qp.slack = ds;
        self.qp.lam = lam_con;
        self.qp.lam_slack = lam_slack;
        self.qp.obj = qp_obj;
        self.qp.quad = qp_quad;
        self.ws.id = w_id;
        self.ws.soft = w_soft;
        self.ws.len = w_len;
        self.ws.member = in_w;
        false
    }

    /// Grows the corrections by the trial's linearisation errors: the rows'
    /// (`grow_correction`) and, with `output_correction`, the states'
    /// (`grow_state_error`); false if there is nothing to correct or a value
    /// is not finite.
    fn grow_corrections(&self, shift: &mut [f64; NRB], err: &mut [[f64; NX]; N1]) -> bool {
        let rows = self.grow_correction(shift);
        if !self.output_correction() {
            return rows;
        }
        self.grow_state_error(err) && shift.iter().all(|v| v.is_finite())
    }

    /// Adds to `err` the states' linearisation error at the trial in `xt`,
    /// x_k(u + d) - x_k(u) - dx_k with dx_{k+1} = A_k dx_k + B_k d_k, dx_0 = 0
    /// (d the QP step in `du`); false if none is non-zero or one is not finite.
    fn grow_state_error(&self, err: &mut [[f64; NX]; N1]) -> bool {
        let mut dx = [0.0; NX];
        let mut any = false;
        for k in 0..N {
            let (a, b) = (&self.lin.a[k], &self.lin.b[k]);
            let du = &self.qp.du[k * NU..(k + 1) * NU];
            let mut next = [0.0; NX];
            for r in 0..NX {
                next[r] = dot(&a[r], &dx) + dot(&b[r], du);
            }
            dx = next;
            for r in 0..NX {
                let e = self.xt[k + 1][r] - self.x[k + 1][r] - dx[r];
                err[k + 1][r] += e;
                any |= e != 0.0;
            }
        }
        any && err.iter().all(|e| e.iter().all(|v| v.is_finite()))
    }

    /// The correction of the outputs' linearisation error `err` in the QP's
    /// gradient: g += sum_k (dy_k/du)' 2 Qbar_k C err_k, by the adjoint
    /// recursion of `gradient_adjoint` with the error in place of the
    /// residual. The corrected QP's model of the outputs then passes through
    /// their value at the trial, as the shifted rows' do.
    fn add_output_error_gradient(&mut self, err: &[[f64; NX]; N1]) {
        let mut mu = [0.0; NX];
        for j in (0..N).rev() {
            let k = j + 1;
            let mut nm = if k < N {
                mul_transposed(&self.lin.a[k], &mu)
            } else {
                [0.0; NX]
            };
            for i in 0..NY {
                let o = M::OUTPUT_INDEX[i];
                nm[o] += 2.0 * self.wq(k, i) * err[k][o];
            }
            mu = nm;
            let b = &self.lin.b[j];
            for c in 0..NU {
                let mut t = 0.0;
                for r in 0..NX {
                    t += b[r][c] * mu[r];
                }
                self.lin.g[j * NU + c] += t;
            }
        }
    }

    /// Adds to `shift` each bounded row's linearisation error at the trial
    /// in `xt` (x_r(u + d) - x_r(u) - C_r d, d the QP step in `du`); false if
    /// none is non-zero or one is not finite.
    fn grow_correction(&self, shift: &mut [f64; NRB]) -> bool {
        let mut any = false;
        for k in self.data.first_bounded_stage..=N {
            for i in 0..NSB {
                let r = k * NSB + i;
                let b = M::BOUNDED_STATES[i];
                let lin = self.x[k][b] + dot(&self.qp.rows[r][..k * NU], &self.qp.du[..k * NU]);
                let e = self.xt[k][b] - lin;
                shift[r] += e;
                any |= e != 0.0;
            }
        }
        any && shift.iter().all(|v| v.is_finite())
    }
}

/// The merits of a solve's last iterates, for the nonmonotone Armijo test.
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct MeritMemory {
    /// The last merits, oldest first.
    values: [f64; MERIT_MEMORY_MAX],
    /// How many are held.
    len: usize,
}

impl MeritMemory {
    /// Forget the merits (a new solve).
    pub(crate) fn clear(&mut self) {
        self.len = 0;
    }

    /// Record `phi` and return the largest of the last `memory` merits (at
    /// least `phi` itself; `memory` is capped at `MERIT_MEMORY_MAX`).
    pub(crate) fn push_and_reference(&mut self, phi: f64, memory: usize) -> f64 {
        if self.len == MERIT_MEMORY_MAX {
            self.values.copy_within(1.., 0);
            self.len -= 1;
        }
        self.values[self.len] = phi;
        self.len += 1;
        let m = memory.clamp(1, MERIT_MEMORY_MAX).min(self.len);
        self.values[self.len - m..self.len]
            .iter()
            .fold(phi, |a, &b| fmax(a, b))
    }
}
