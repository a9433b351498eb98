//! The lifted (multiple-shooting) Gauss-Newton phase of a cold start: the
//! states are carried as iterates of their own, each QP condensed with the
//! dynamics' defects (acados' condensed SQP on the multiple-shooting OCP,
//! Albersmeyer and Diehl's lifted Newton method).

use crate::linalg::*;
use crate::qp::QpStatus;
use crate::tol::{ARMIJO, MIN_PREDICTED_DECREASE};

impl_solver! {
    /// Up to `Options::lifted_iterations` Gauss-Newton QPs at the lifted
    /// iterate (u, xl), xl_0 = x0, from xl = x(u) (the rollout of the initial
    /// guess). At each, with F_k = F(xl_k, u_k, sp_k) and A_k, B_k there, the
    /// defects d_k = F_k - xl_{k+1} enter the condensed QP through the
    /// predicted trajectory
    ///   xbar_0 = x0,  xbar_{k+1} = F_k + A_k (xbar_k - xl_k),
    /// which takes the place of x(u) in the gradient and the rows' bounds;
    /// the step is (du, dx), dx_k = xbar_k + S_k du - xl_k, its length from a
    /// backtracking line search on the exact penalty merit
    ///   phi(u, xl) = J + soft penalties + mu sum_hard v+ + nu sum_k |d_k|_1
    /// (`lifted_line_search`). Hands over after a step
    /// max |a du| <= `Options::lifted_step_tol` * max(1, max |u|) whose
    /// defects are at most the same fraction of max(1, max |xl|), or when the
    /// line search finds no decrease.
    /// Returns (QPs solved, active-set iterations, whether the phase holds):
    /// it does not where a value is not finite or a QP fails, and the caller
    /// then starts single shooting from its initial guess. `xt` holds xl.
    pub(crate) fn lifted_phase(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
    ) -> (usize, usize, bool) {
        let (mut qps, mut qp_its) = (0, 0);
        if !Self::rollout(&self.params, x0, &self.u, stage, &mut self.xt) {
            return (qps, qp_its, false);
        }
        self.exact.start_solve(false);
        self.lm.lambda = 0.0;
        // The merit's penalty parameters: hard bounds (mu) and defects (nu).
        let (mut mu, mut nu): (f64, f64) = (0.0, 0.0);
        for _ in 0..self.opts.lifted_iterations {
            // Linearise at the lifted iterate; the predicted trajectory xbar.
            self.x[0] = *x0;
            let mut defects = 0.0;
            for k in 0..N {
                let f = M::discrete_jacobians(
                    &self.xt[k],
                    &self.u[k],
                    &stage[k],
                    &self.params,
                    &mut self.lin.a[k],
                    &mut self.lin.b[k],
                );
                let mut e = [0.0; NX];
                for r in 0..NX {
                    e[r] = self.x[k][r] - self.xt[k][r];
                    defects += fabs(f[r] - self.xt[k + 1][r]);
                }
                let ae: [f64; NX] = core::array::from_fn(|r| dot(&self.lin.a[k][r], &e));
                for r in 0..NX {
                    self.x[k + 1][r] = f[r] + ae[r];
                }
            }
            let fin = self.x.iter().all(|x| x.iter().all(|v| v.is_finite()))
                && self.lin.a.iter().all(|a| a.iter().all(|r| r.iter().all(|v| v.is_finite())))
                && self.lin.b.iter().all(|b| b.iter().all(|r| r.iter().all(|v| v.is_finite())));
            if !fin {
                return (qps, qp_its, false);
            }
            self.hfac.state.hessian_changed();
            self.normals.invalidate_rows();
            self.face.invalidate_rows();
            self.lin.set_condensed(false);
            self.gradient_adjoint(reference);
            if !self.lin.g.iter().all(|v| v.is_finite()) {
                return (qps, qp_its, false);
            }
            self.prepare_qp(stage);
            self.factor();
            if !self.hfac.state.is_usable() {
                return (qps, qp_its, false);
            }
            self.build_qp_bounds();
            let (qs, qit) = self.qp_solve();
            qps += 1;
            qp_its += qit;
            if qs != QpStatus::Optimal {
                return (qps, qp_its, false);
            }
            let Some((alpha, step, defect_max)) =
                self.lifted_line_search(x0, reference, stage, defects, &mut mu, &mut nu)
            else {
                return (qps, qp_its, false);
            };
            if alpha == 0.0 {
                break;
            }
            let mut umax: f64 = 1.0;
            for u in &self.u {
                for v in u {
                    umax = fmax(umax, fabs(*v));
                }
            }
            let mut xmax: f64 = 1.0;
            for x in &self.xt {
                for v in x {
                    xmax = fmax(xmax, fabs(*v));
                }
            }
            let tol = self.opts.lifted_step_tol;
            if step <= tol * umax && defect_max <= tol * xmax {
                break;
            }
        }
        (qps, qp_its, true)
    }

    /// The lifted step's length: the full step's states xbar + S du into
    /// `x`, the current xl kept in `lin.adj` (its adjoint is spent once the
    /// QP is solved; the next linearisation rewrites it), trials
    /// (u + a du, xl + a dx) in `ut`, `xt`, a halved from 1 until
    ///   phi(trial) <= phi(u, xl) - 1e-4 a pred,
    ///   pred = phi(u, xl) - [J(xbar, u) + g' du + 1/2 du' H du + the
    ///          linearised penalties at du],
    /// the model's defects being 0. mu >= 2 max lambda_hard and nu, never
    /// lowered, with pred >= nu sum |d|_1 / 10 (Nocedal and Wright's rule
    /// (18.36)), so that the step descends on phi. The accepted trial becomes
    /// the iterate (`u`, `xt`). Returns (a, max |a du|, the trial's max |d|),
    /// a = 0 with the iterate unchanged if no trial decreases phi, or None if
    /// a value is not finite.
    fn lifted_line_search(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
        defects: f64,
        mu: &mut f64,
        nu: &mut f64,
    ) -> Option<(f64, f64, f64)> {
        // The share of the defects' penalty the predicted decrease keeps.
        const RHO: f64 = 0.1;
        let d = self.data;
        let ic_rows = self.ic;
        let ic = self.ic_on.then_some(&ic_rows);
        let sp = (&self.params, stage, &self.sw);
        *mu = fmax(*mu, self.hard_penalty_from_multipliers());
        let (_, pen1) = self.linearised_penalties(*mu);
        let (jbar, _, _, _) = Self::trajectory_cost(&d, &self.x, &self.u, reference, ic, sp);
        let model = jbar + self.qp.quad + pen1;
        let (j0, s0, h0, _) = Self::trajectory_cost(&d, &self.xt, &self.u, reference, ic, sp);
        let gain = j0 + s0 + *mu * h0 - model;
        if defects > 0.0 {
            *nu = fmax(*nu, -gain / ((1.0 - RHO) * defects));
        }
        let phi0 = gain + model + *nu * defects;
        let pred = gain + *nu * defects;
        if !(phi0.is_finite() && pred.is_finite()) {
            return None;
        }
        // The full step's states: xbar_k + S_k du by the linearised dynamics.
        self.lin.adj = self.xt;
        let mut p = [0.0; NX];
        for k in 0..N {
            for r in 0..NX {
                self.x[k][r] += p[r];
            }
            let du: [f64; NU] = core::array::from_fn(|i| {
                let v = self.u[k][i] + self.qp.du[k * NU + i];
                fmin(fmax(v, d.u_lb[i]), d.u_ub[i]) - self.u[k][i]
            });
            let mut np: [f64; NX] = core::array::from_fn(|r| dot(&self.lin.a[k][r], &p));
            for r in 0..NX {
                np[r] += dot(&self.lin.b[k][r], &du);
            }
            p = np;
        }
        for r in 0..NX {
            self.x[N][r] += p[r];
        }
        // Near a solution the decrease is at round-off level: the full step.
        let full = pred <= MIN_PREDICTED_DECREASE * (1.0 + fabs(phi0));
        let mut alpha = 1.0;
        for _ in 0..self.opts.max_line_search.max(1) {
            let (phi1, dmax) = self.lifted_trial(alpha, x0, reference, stage, *mu, *nu)?;
            if full || phi1 <= phi0 - ARMIJO * alpha * pred {
                let mut step: f64 = 0.0;
                for k in 0..N {
                    for i in 0..NU {
                        step = fmax(step, fabs(self.ut[k][i] - self.u[k][i]));
                    }
                }
                self.u = self.ut;
                return Some((alpha, step, dmax));
            }
            alpha *= 0.5;
        }
        self.xt = self.lin.adj;
        Some((0.0, 0.0, 0.0))
    }

    /// The merit phi and the largest defect |F(xl_k, u_k) - xl_{k+1}| of the
    /// trial u + a du (clipped to the input box), xl + a dx, left in `ut`,
    /// `xt`; None if a value is not finite.
    fn lifted_trial(
        &mut self,
        alpha: f64,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
        mu: f64,
        nu: f64,
    ) -> Option<(f64, f64)> {
        let d = self.data;
        for k in 0..N {
            for i in 0..NU {
                let v = self.u[k][i] + alpha * self.qp.du[k * NU + i];
                self.ut[k][i] = fmin(fmax(v, d.u_lb[i]), d.u_ub[i]);
            }
        }
        self.xt[0] = *x0;
        for k in 1..N1 {
            for r in 0..NX {
                let xl = self.lin.adj[k][r];
                self.xt[k][r] = xl + alpha * (self.x[k][r] - xl);
            }
        }
        let (mut defects, mut dmax): (f64, f64) = (0.0, 0.0);
        for k in 0..N {
            let f = M::discrete(&self.xt[k], &self.ut[k], &stage[k], &self.params);
            for r in 0..NX {
                let e = fabs(f[r] - self.xt[k + 1][r]);
                defects += e;
                dmax = fmax(dmax, e);
            }
        }
        let ic_rows = self.ic;
        let ic = self.ic_on.then_some(&ic_rows);
        let (j, s, h, _) =
            Self::trajectory_cost(&d, &self.xt, &self.ut, reference, ic, (&self.params, stage, &self.sw));
        let phi = j + s + mu * h + nu * defects;
        phi.is_finite().then_some((phi, dmax))
    }
}
